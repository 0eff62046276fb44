"""Analogues: an RLC in the mechanical and pneumatic domains responds identically; the round
trip returns the same graph; multibond elements are refused by name."""
import numpy as np
import pytest

from pbc_bond import BondGraphError, simulate
from pbc_bond.analogue import analogue
from pbc_bond.components.electrical import Capacitor, Circuit, Inductor, Resistor, VoltageSource
from pbc_bond import BondGraph
from pbc_bond.components.generic import GY, TF, C, One, R, Se, Zero
from pbc_bond.components.mechanical import Damper, Mass
from pbc_bond.components.pneumatic import GasVolume, PressureSource
from pbc_bond.domains import ELECTRICAL, TRANSLATION, VOLUME_FLOW


def _rlc():
    c = Circuit("rlc")
    c.add(VoltageSource("V", 1.0), "a", "0")
    c.add(Resistor("R", 0.5), "a", "b")
    c.add(Inductor("L", 1.0), "b", "c")
    c.add(Capacitor("C", 1.0), "c", "0")
    return c


@pytest.mark.parametrize("domain", [TRANSLATION, VOLUME_FLOW], ids=["mechanical", "pneumatic"])
def test_linear_analogue_responds_identically(domain):
    g = _rlc()
    a = analogue(g, domain)
    assert all(p.domain is domain for el in a.elements.values() for p in el.port_list())
    r1 = simulate(g, 20.0, n_out=201, rtol=1e-10, atol=1e-12)
    r2 = simulate(a, 20.0, n_out=201, rtol=1e-10, atol=1e-12)
    assert np.allclose(r1["C.q"], r2["C.q"], rtol=0, atol=1e-12)
    assert np.allclose(r1["L.p"], r2["L.p"], rtol=0, atol=1e-12)


def test_round_trip_returns_the_same_graph():
    g = _rlc()
    back = analogue(analogue(g, VOLUME_FLOW), ELECTRICAL)
    sig = lambda h: (sorted((e.name, e.kind, tuple((p.name, p.domain.name) for p in e.port_list()),
                             tuple(sorted(e.values.items()))) for e in h.elements.values()),
                     [(b.name, str(b.tail), str(b.head)) for b in h.bonds])
    assert sig(back) == sig(g)


def test_elements_without_a_rule_are_refused_by_name():
    from pbc_bond.domains import THERMOFLUID
    from pbc_bond.element import Element, Port

    class Plug(Element):  # a thermofluid one-port with no analogue rule
        kind = "plug"

        def port_list(self):
            return [Port("p", THERMOFLUID)]

    g = BondGraph("plugged")
    g.add(PressureSource("src", p=2e5), Plug("plug"))
    g.connect("src", "plug")
    with pytest.raises(BondGraphError, match="plug"):
        analogue(g, ELECTRICAL)


def _piston(reflect_target=None):
    """A mass on a piston of area A against a hydraulic compliance and a pressure source."""
    A = 2e-4
    g = BondGraph("piston")
    g.add(Se("P", VOLUME_FLOW, e=3e5), Zero("n", VOLUME_FLOW), C("Ch", VOLUME_FLOW, c=1e-11),
          R("Rh", VOLUME_FLOW, r=1e8), One("r", VOLUME_FLOW),
          TF("area", TRANSLATION, VOLUME_FLOW, m=A), One("j", TRANSLATION), Mass("body", m=0.05, g=9.81),
          Damper("b", 0.4), C("spring", TRANSLATION, c=1 / 2e4), Se("F", TRANSLATION, e=-1.5))
    g.connect("P", "r"); g.connect("r", "Rh"); g.connect("r", "n"); g.connect("n", "Ch")
    g.connect("n", "area.p2"); g.connect("area.p1", "j")
    for el in ("body", "b", "spring", "F"):
        g.connect("j", el)
    return g, A


def test_reflection_through_a_piston_is_exact():
    g, A = _piston()
    a = analogue(g, ELECTRICAL, reflect=True)
    assert "area" not in a.elements and a.elements["body"].port_list()[0].domain is ELECTRICAL
    r1 = simulate(g, 0.2, n_out=401, rtol=1e-11, atol=1e-12)
    r2 = simulate(a, 0.2, n_out=401, rtol=1e-11, atol=1e-12)
    for key in ("body.z", "body.v", "Ch.q"):
        assert np.max(np.abs(r1[key] - r2[key])) < 1e-8 * max(1.0, np.max(np.abs(r1[key])))
    # the reflected inertance is m/A^2: the current through the body is A v
    assert np.allclose(r2.flow("body", "p"), A * r1["body.v"], rtol=0, atol=1e-12)


def _gas_spring(v0=20.0):
    """A ball thrown up into a closed gas volume above it (adiabatic), held up by a force that
    balances the gas and its weight at rest: it compresses the gas and bounces back."""
    A, m, p0 = 1.27e-4, 0.0085, 1.0135e5
    g = BondGraph("gas_spring")
    g.add(One("j", TRANSLATION), Mass("ball", m=m, g=9.81, v0=v0), TF("area", TRANSLATION, VOLUME_FLOW, m=A),
          GasVolume("V", fluid_ports=(), wall=True, V0=A * 0.03, p0=p0, T0=293.0),
          Se("lift", TRANSLATION, e=p0 * A + m * 9.81))
    g.connect("j", "ball"); g.connect("j", "area.p1"); g.connect("area.p2", "V.wall"); g.connect("lift", "j")
    return g


def test_isentropic_capacitance_is_exact_for_a_closed_volume():
    g = _gas_spring()
    r1 = simulate(g, 0.004, n_out=401, rtol=1e-11, atol=1e-12)
    r2 = simulate(analogue(g, ELECTRICAL), 0.004, n_out=401, rtol=1e-11, atol=1e-12)
    assert np.max(r1["V.p"]) > 10 * 1.0135e5 and r1["ball.v"][-1] < -15  # it compressed and bounced
    assert np.max(np.abs(r1["ball.z"] - r2["ball.z"])) < 1e-8
    assert np.max(np.abs(r1["V.p"] - r2.effort("V.C", "p"))) < 1e-5 * np.max(r1["V.p"])


def test_linear_capacitance_is_v_over_gamma_p():
    g = _gas_spring()
    a = analogue(g, ELECTRICAL, capacitance="linear")
    c = a.elements["V.C"].value_of("c")
    assert c == pytest.approx(1.27e-4 * 0.03 / (1.4 * 1.0135e5), rel=1e-12)
    # a small throw about equilibrium: the linear analogue oscillates like the gas spring,
    # with the period 2 pi sqrt(m c)/A of the linearised eq 7
    for graph in (g, a):
        graph.elements["ball"].set(v0=0.05)
    T = 2 * np.pi * np.sqrt(0.0085 * c) / 1.27e-4
    r1 = simulate(g, T, n_out=201, rtol=1e-11, atol=1e-13)
    r2 = simulate(a, T, n_out=201, rtol=1e-11, atol=1e-13)
    amp = np.max(np.abs(r1["ball.z"]))
    assert abs(r2["ball.z"][-1]) < 1e-6 * amp and abs(r2["ball.v"][-1] - 0.05) < 1e-6
    assert np.max(np.abs(r1["ball.z"] - r2["ball.z"])) < 0.01 * amp


def test_mechanics_meeting_other_parts_directly_are_not_reflected():
    g, _ = _piston()
    g.add(GY("motor", TRANSLATION, ELECTRICAL, r=0.1), R("coil", ELECTRICAL, r=1.0))
    g.connect("j", "motor.p1"); g.connect("motor.p2", "coil")
    with pytest.raises(BondGraphError, match="motor"):
        analogue(g, VOLUME_FLOW, reflect=True)


# ------------------------------------------------------------------ where an analogue holds
GAS = {"gamma": 1.4, "R": 287.0, "cp": 1004.5}


def _tanks(p2):
    """A 1 L tank at 600 kPa discharging through a 2 mm^2 orifice into a second 1 L volume at ``p2``."""
    from pbc_bond.components.pneumatic import Orifice
    g = BondGraph("tanks")
    g.add(GasVolume("t1", V0=1e-3, p0=600e3, T0=293.0, **GAS), Orifice("orf", area=2e-6, cd=1.0, **GAS),
          GasVolume("t2", V0=1e-3, p0=p2, T0=293.0, **GAS))
    g.connect("t1.fluid", "orf.a")
    g.connect("orf.b", "t2.fluid")
    return g


def test_a_linear_analogue_says_it_is_exact():
    v = analogue(_rlc(), VOLUME_FLOW).validity
    assert v.exact and "exact" in v.table()


def test_validity_names_each_linearisation_and_its_range():
    v = analogue(_tanks(101.325e3), ELECTRICAL).validity
    rec = {r.element: r for r in v.linearisations}
    assert set(rec) == {"t1", "orf", "t2"} and v.bound == 0.01
    assert rec["t1"].operating_point == {"p": 600e3, "T": 293.0}
    lo, hi = rec["t1"].pressure_range
    assert 500e3 < lo < 600e3 < hi < 700e3
    assert "T = 293 K" in rec["orf"].held and "isentropic" in rec["orf"].error
    assert "t2" in v.table() and "kPa" in v.table()


@pytest.mark.parametrize("p2, swing", [(101.325e3, "large"), (580e3, "small")])
def test_the_analogue_error_is_inside_its_bound_where_it_says_it_holds(p2, swing):
    g = _tanks(p2)
    T = 1.0
    pn = simulate(g, T, n_out=201, rtol=1e-9, atol=1e-9)
    # the pneumatic model's own check: adiabatic volumes and an isenthalpic orifice keep p1 V1 + p2 V2
    assert np.allclose(pn["t1.p"] + pn["t2.p"], 600e3 + p2, rtol=1e-7)
    a = analogue(g, ELECTRICAL)
    an = simulate(a, T, n_out=201, rtol=1e-9, atol=1e-9)
    err = {el: np.max(np.abs(an[f"{el}.C.v"] - pn[f"{el}.p"]) / pn[f"{el}.p"]) for el in ("t1", "t2")}
    outside = a.validity.outside({"t1": pn["t1.p"], "t2": pn["t2.p"], "orf": pn["t1.p"]})
    if swing == "small":
        assert outside == {} and max(err.values()) < a.validity.bound
    else:  # 600 -> 365 kPa and 101 -> 336 kPa in 1 s: far outside, and the error says so
        assert set(outside) == {"t1", "t2", "orf"}
        assert err["t1"] > 0.1 and err["t2"] > 0.4


def test_the_exact_analogue_reproduces_the_large_swing_and_runs_in_ngspice():
    """law="exact": enthalpy flow through the orifice, rigid volumes as V/(gamma-1)."""
    from pbc_bond.spice import netlist, ngspice_available, run_ngspice
    g = _tanks(101.325e3)
    T = 1.0
    pn = simulate(g, T, n_out=201, rtol=1e-10, atol=1e-10)
    a = analogue(g, ELECTRICAL, law="exact")
    assert a.validity.exact and "isentrope" in a.validity.table()
    an = simulate(a, T, n_out=201, rtol=1e-10, atol=1e-10)
    for el in ("t1", "t2"):
        assert np.max(np.abs(an[f"{el}.C.v"] - pn[f"{el}.p"]) / pn[f"{el}.p"]) < 1e-6
    if ngspice_available():
        sr = run_ngspice(netlist(a), T, T / 1000)
        for el in ("t1", "t2"):
            theirs = np.interp(pn.t, sr.t, sr.effort(f"{el}.C", "p"))
            assert np.max(np.abs(theirs - pn[f"{el}.p"]) / pn[f"{el}.p"]) < 0.01


def test_the_exact_analogue_refuses_a_moving_wall_by_name():
    g = BondGraph("piston")
    g.add(GasVolume("V", wall=True, V0=1e-4, p0=2e5, T0=293.0, **GAS), R("d", VOLUME_FLOW, r=1.0))
    g.connect("V.wall", "d")
    with pytest.raises(BondGraphError, match="'V' has a moving wall"):
        analogue(g, ELECTRICAL, law="exact")
    with pytest.raises(BondGraphError, match="law must be"):
        analogue(_rlc(), ELECTRICAL, law="exactly")
