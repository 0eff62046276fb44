"""linearise and equilibrium: named state-space systems against closed-form transfer functions."""
from __future__ import annotations

import numpy as np
import pytest

from pbc_bond import BondGraph, Model, SolverError, equilibrium, linearise
from pbc_bond.components.electrical import Capacitor, Circuit, Inductor, Resistor, VoltageSource, pwm
from pbc_bond.components.generic import C, I, One, R, Se
from pbc_bond.domains import TRANSLATION

F = np.logspace(0, 5, 31)


def _rlc(Rv=10.0, L=1e-3, Cv=1e-6):
    c = Circuit("rlc")
    c.add(VoltageSource("V", 5.0), "a", "0")
    c.add(Resistor("R", Rv), "a", "b")
    c.add(Inductor("L", L), "b", "c")
    c.add(Capacitor("C", Cv), "c", "0")
    return Model(c)


def test_series_rlc_transfer_functions_closed_form():
    Rv, L, Cv = 10.0, 1e-3, 1e-6
    ss = linearise(_rlc(Rv, L, Cv), inputs=["V"], outputs=["C.v", "L.i"])
    s = 2j * np.pi * F
    den = L * Cv * s**2 + Rv * Cv * s + 1
    np.testing.assert_allclose(ss.transfer("C.v", "V", F), 1 / den, rtol=1e-10)
    np.testing.assert_allclose(ss.transfer("L.i", "V", F), Cv * s / den, rtol=1e-10)
    assert ss.states == ["L.p", "C.q"] and ss.state_units == ["Wb", "C"]
    assert ss.input_units == ["V"] and ss.output_units == ["V", "A"]
    # the equilibrium: the capacitor charged to the source voltage, no current
    assert ss.operating_point()["C.v"] == pytest.approx(5.0) and abs(ss.operating_point()["L.i"]) < 1e-12
    np.testing.assert_allclose(np.sort_complex(ss.poles()), np.sort_complex(np.roots([L * Cv, Rv * Cv, 1])), rtol=1e-9)


def test_mass_spring_damper_closed_form():
    m, k, b = 2.0, 800.0, 6.0
    g = BondGraph("msd")
    g.add(Se("F", TRANSLATION, e=1.0), One("j", TRANSLATION), I("m", TRANSLATION, m=m),
          C("k", TRANSLATION, c=1 / k), R("b", TRANSLATION, r=b))
    g.connect("F", "j")
    for el in ("m", "k", "b"):
        g.connect("j", el)
    ss = linearise(Model(g), inputs=["F"], outputs=["k.q", "m.v"])
    s = 2j * np.pi * F
    den = m * s**2 + b * s + k
    np.testing.assert_allclose(ss.transfer("k.q", "F", F), 1 / den, rtol=1e-10)
    np.testing.assert_allclose(ss.transfer("m.v", "F", F), s / den, rtol=1e-10)
    assert ss.dc_gain()[0, 0] == pytest.approx(1 / k)
    assert ss.x_op[ss.states.index("k.q")] == pytest.approx(1.0 / k)  # static deflection F/k


def test_dae_with_algebraic_unknowns_is_linearised_through_them():
    # two capacitors on one node: one takes derivative causality (an algebraic unknown)
    c = Circuit("rcc")
    c.add(VoltageSource("V", 1.0), "a", "0")
    c.add(Resistor("R", 1e3), "a", "b")
    c.add(Capacitor("C1", 1e-6), "b", "0")
    c.add(Capacitor("C2", 3e-6), "b", "0")
    model = Model(c)
    assert model.nz >= 1
    ss = linearise(model, ["V"], ["C1.v", "C2.i"])
    s = 2j * np.pi * F
    tau = 1e3 * 4e-6
    np.testing.assert_allclose(ss.transfer("C1.v", "V", F), 1 / (1 + s * tau), rtol=1e-9)
    np.testing.assert_allclose(ss.transfer("C2.i", "V", F), 3e-6 * s / (1 + s * tau), rtol=1e-9)


def test_linearise_at_a_given_state():
    ss = linearise(_rlc(), ["V"], ["C.v"], at={"C.q": 2e-6, "L.p": 1e-3})
    assert ss.x_op.tolist() == [1e-3, 2e-6] and ss.y_op[0] == pytest.approx(2.0)


def test_equilibrium_refuses_a_clocked_model_and_a_free_integrator():
    c = Circuit("pwm_rc")
    c.add(VoltageSource("V", law=lambda v: 5 * pwm(1e-3, 0.5, 1e-7)(v)), "a", "0")
    c.add(Resistor("R", 1e3), "a", "b")
    c.add(Capacitor("C", 1e-6), "b", "0")
    with pytest.raises(SolverError, match="depends on time"):
        equilibrium(Model(c))
    g = BondGraph("free_mass")
    g.add(Se("F", TRANSLATION, e=0.0), I("m", TRANSLATION, m=1.0))
    g.connect("F", "m")
    with pytest.raises(SolverError, match="singular"):
        equilibrium(Model(g))


def test_unknown_input_and_output_are_named():
    from pbc_bond import ParameterError
    with pytest.raises(ParameterError, match="input 'Vx'"):
        linearise(_rlc(), ["Vx"], ["C.v"])
    with pytest.raises(ParameterError, match="output 'C.w'"):
        linearise(_rlc(), ["V"], ["C.w"])
