"""Small circuits shared by the engine tests (compiled models)."""
from pbc_bond import Model
from pbc_bond.components.electrical import Capacitor, Circuit, Inductor, Resistor, VoltageSource


def rc(R: float = 1e3, C: float = 1e-6) -> Model:
    """1 V source, R, C in series: q(t) = C (1 - exp(-t / RC))."""
    c = Circuit("rc")
    c.add(VoltageSource("V", 1.0), "a", "0")
    c.add(Resistor("R", R), "a", "b")
    c.add(Capacitor("C", C), "b", "0")
    return Model(c)


def lc(L: float = 1.0, C: float = 1.0) -> Model:
    """1 V source, L, C in series: q(t) = C (1 - cos(t / sqrt(LC)))."""
    c = Circuit("lc")
    c.add(VoltageSource("V", 1.0), "a", "0")
    c.add(Inductor("L", L), "a", "b")
    c.add(Capacitor("C", C), "b", "0")
    return Model(c)
