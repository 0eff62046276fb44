"""Units by domain: every element's parameters take their units from the domain of their port,
so an electrical inductor's inertance is in H and a mechanical damper's resistance in N s/m;
no parameter anywhere is in "effort", "flow" or "ratio"."""
import itertools

import pytest

from pbc_bond.components import generic as g
from pbc_bond.components.electrical import Diode, Inductor, Switch, pwm
from pbc_bond.components.mechanical import Damper
from pbc_bond.domains import ALL_DOMAINS, ELECTRICAL, QUANTITIES, ROTATION, TRANSLATION
from pbc_bond.registry import catalog
from pbc_bond.units import dimension

SCALAR = [d for d in ALL_DOMAINS.values() if d.dim == 1]
PLACEHOLDERS = {"effort", "flow", "ratio", "momentum", "displacement"}


def _dim(unit: str) -> str:
    return dimension(unit)


def _quotient_dim(a: str, b: str) -> str:
    return dimension(f"({a})/({b})")


@pytest.mark.parametrize("domain", SCALAR, ids=lambda d: d.name)
def test_each_domain_declares_consistent_units(domain):
    u = {q: domain.unit(q) for q in QUANTITIES}
    assert _dim(u["momentum"]) == dimension(f"({u['effort']}) s")
    assert _dim(u["displacement"]) == dimension(f"({u['flow']}) s")
    assert _dim(u["resistance"]) == _quotient_dim(u["effort"], u["flow"])
    assert _dim(u["conductance"]) == _quotient_dim(u["flow"], u["effort"])
    assert _dim(u["capacitance"]) == _quotient_dim(u["displacement"], u["effort"])
    assert _dim(u["inertance"]) == _quotient_dim(u["momentum"], u["flow"])


def _one_ports(d):
    mod = lambda v: 1.0
    return [g.Se("Se", d), g.Sf("Sf", d), g.MSe("MSe", mod, d), g.MSf("MSf", mod, d), g.C("C", d), g.I("I", d),
            g.R("R", d), g.MR("MR", mod, d), g.Zero("z", d), g.One("o", d)]


def _expected(el, d, pname) -> str:
    by = {("Se", "e"): "effort", ("Sf", "f"): "flow", ("C", "c"): "capacitance", ("C", "q0"): "displacement",
          ("I", "m"): "inertance", ("I", "p0"): "momentum", ("R", "r"): "resistance"}
    return d.unit(by[(el.kind, pname)])


@pytest.mark.parametrize("domain", SCALAR, ids=lambda d: d.name)
def test_every_generic_element_takes_its_units_from_its_domain(domain):
    for el in _one_ports(domain):
        for p in el.parameters.values():
            assert p.unit == _expected(el, domain, p.name), (el.kind, p.name)
            dimension(p.unit)  # a unit pint knows
    for d1, d2 in itertools.product(SCALAR, repeat=2):
        for el, (a, b) in ((g.TF("tf", d1, d2), ("effort", "effort")), (g.GY("gy", d1, d2), ("effort", "flow")),
                           (g.MTF("mtf", lambda v: 1.0, d1, d2), ("effort", "effort"))):
            unit = el.parameters[next(iter(el.parameters))].unit
            assert _dim(unit) == _quotient_dim(d1.unit(a), d2.unit(b)), (el.kind, d1.name, d2.name, unit)
            assert unit not in PLACEHOLDERS


def test_inductor_in_henry_damper_in_newton_seconds_per_metre():
    L = Inductor("L", 1e-3)
    assert L.parameters["m"].unit == "H" and L.parameters["p0"].unit == "Wb"
    assert Damper("b", 0.3).parameters["r"].unit == "N s/m"
    assert g.R("rot", ROTATION).parameters["r"].unit == "N m s/rad"
    assert g.TF("same", TRANSLATION).parameters["m"].unit == "1"
    assert Diode("D").parameters["g_on"].unit == "S"
    assert Switch("S", pwm(1e-5, 0.5, 1e-8)).parameters["r_on"].unit == "ohm"
    # the engine's one table of parameters (params --elements, drawings, FMUs) carries the same
    from pbc_bond.components.electrical import Circuit, Resistor, VoltageSource
    c = Circuit("rl")
    c.add(VoltageSource("V", 1.0), "a", "0")
    c.add(Resistor("R", 1.0), "a", "b")
    c.add(Inductor("L", 1e-3), "b", "0")
    table = c.parameter_table()
    assert table["L.m"][1].unit == "H" and table["R.r"][1].unit == "ohm" and table["V.e"][1].unit == "V"
    assert ELECTRICAL.unit("inertance") == "H"


def test_no_parameter_of_any_catalogued_model_has_a_placeholder_unit():
    seen = 0
    for entry in catalog():
        graph = entry.build()
        for name, (_, spec) in graph.parameter_table().items():
            assert spec.unit not in PLACEHOLDERS and "{" not in spec.unit, (entry.name, name, spec.unit)
            dimension(spec.unit)
            seen += 1
    assert seen > 100


def test_the_fmu_declares_each_parameter_in_its_domain_unit(tmp_path):
    """A voltage-driven linear actuator (R, L | GY | mass, damper): the FMU's parameters carry
    H for the inductor and N s/m for the damper, read from the one parameter table."""
    from pbc_bond import BondGraph, export_fmu
    from pbc_bond.components.electrical import Resistor, VoltageSource
    from pbc_bond.domains import ELECTRICAL
    graph = BondGraph("actuator")
    graph.add(VoltageSource("V", 1.0), Resistor("R", 2.0), Inductor("L", 1e-3), g.One("je", ELECTRICAL),
              g.GY("motor", ELECTRICAL, TRANSLATION, r=5.0), g.I("mass", TRANSLATION, m=0.1),
              Damper("damper", 0.5), g.One("jm", TRANSLATION))
    for a, b in (("V", "je"), ("je", "R"), ("je", "L"), ("je", "motor.p1"), ("motor.p2", "jm"), ("jm", "mass"),
                 ("jm", "damper")):
        graph.connect(a, b)
    path = tmp_path / "actuator.fmu"
    export_fmu(graph, str(path), t_end=0.1)
    fmpy = pytest.importorskip("fmpy")
    units = {v.name: v.unit for v in fmpy.read_model_description(str(path)).modelVariables
             if v.causality == "parameter"}
    assert units["L.m"] == "H" and units["damper.r"] == "N s/m" and units["mass.m"] == "kg"
    assert units["V.e"] == "V" and _dim(units["motor.r"]) == _quotient_dim("V", "m/s")
    assert not set(units.values()) & PLACEHOLDERS
