"""SCAP results, algebraic loops, derivative causality, and the error for each bad input."""
import numpy as np
import pytest

from pbc_bond import (BondConnectionError, BondGraph, CausalityError, ParameterError, assign_causality,
                      simulate)
from pbc_bond.components.generic import C, I, One, R, Se, Sf, Zero
from pbc_bond.domains import ELECTRICAL, TRANSLATION


def rc_ladder_loop():
    """Se - 1(R1) - 0(R2) - 1(R3, C): R1/R2 form an algebraic loop."""
    g = BondGraph("loop")
    g.add(Se("V", e=1.0), R("R1", r=1.0), R("R2", r=2.0), R("R3", r=3.0), C("C", c=1.0),
          One("j1"), Zero("n1"), One("j2"))
    g.connect("V", "j1"); g.connect("j1", "R1"); g.connect("j1", "n1"); g.connect("n1", "R2")
    g.connect("n1", "j2"); g.connect("j2", "R3"); g.connect("j2", "C")
    return g


def test_algebraic_loop_is_an_index1_dae_matching_thevenin():
    g = rc_ladder_loop()
    res = simulate(g, 10.0, n_out=101, rtol=1e-11, atol=1e-11)
    assert res.stats["solver"] == "idas"
    # hand-reduced graph: Thevenin source 2/3 V behind 2/3 + 3 ohm
    h = BondGraph("thevenin")
    h.add(Se("V", e=2 / 3), R("R", r=2 / 3 + 3), C("C", c=1.0), One("j"))
    h.connect("V", "j"); h.connect("j", "R"); h.connect("j", "C")
    ref = simulate(h, 10.0, n_out=101, rtol=1e-11, atol=1e-11)
    assert np.max(np.abs(res["C.q"] - ref["C.q"])) < 1e-8
    assert res.ledger().relative_closure < 1e-6


def test_derivative_causality_two_capacitors_on_a_zero_junction():
    g = BondGraph("dc")
    g.add(Se("V", e=1.0), R("R", r=1e3), C("C1", c=1e-6), C("C2", c=3e-6), One("j"), Zero("n"))
    g.connect("V", "j"); g.connect("j", "R"); g.connect("j", "n"); g.connect("n", "C1"); g.connect("n", "C2")
    caus = assign_causality(g)
    assert caus.derivative == ["C2"]
    res = simulate(g, 0.02, n_out=101, rtol=1e-11, atol=1e-11)
    h = BondGraph("merged")
    h.add(Se("V", e=1.0), R("R", r=1e3), C("C", c=4e-6), One("j"))
    h.connect("V", "j"); h.connect("j", "R"); h.connect("j", "C")
    ref = simulate(h, 0.02, n_out=101, rtol=1e-11, atol=1e-11)
    assert np.max(np.abs(res.effort("C2", "p") - ref.effort("C", "p"))) < 1e-8
    led = res.ledger()
    assert led.relative_closure < 1e-6
    assert led.stored["C2"] == pytest.approx(0.75 * ref.ledger().stored["C"], rel=1e-6)


def test_derivative_causality_rigidly_tied_masses():
    """Two masses on one 1-junction move as one of their summed mass."""
    g = BondGraph("masses")
    g.add(Se("F", TRANSLATION, e=2.0), I("m1", TRANSLATION, m=1.0), I("m2", TRANSLATION, m=3.0),
          R("b", TRANSLATION, r=0.5), One("j", TRANSLATION))
    for el in ("F", "m1", "m2", "b"):
        g.connect(el, "j") if el == "F" else g.connect("j", el)
    res = simulate(g, 5.0, n_out=51, rtol=1e-11, atol=1e-11)
    v = 2.0 / 0.5 * (1 - np.exp(-0.5 / 4.0 * res.t))
    assert np.max(np.abs(res["m1.p"] / 1.0 - v)) < 1e-7


def test_unconnected_port_is_named():
    g = BondGraph()
    g.add(Se("V", e=1.0), R("R1", r=1.0), One("j"))
    g.connect("V", "j")
    with pytest.raises(BondConnectionError, match=r"R1\.p"):
        assign_causality(g)


def test_port_connected_twice_is_named():
    g = BondGraph()
    g.add(Se("V", e=1.0), R("R1", r=1.0), R("R2", r=1.0))
    g.connect("V", "R1")
    with pytest.raises(BondConnectionError, match=r"V\.p.*already connected"):
        g.connect("V", "R2")


def test_domain_mismatch_needs_a_transducer():
    g = BondGraph()
    g.add(Se("V", ELECTRICAL, e=1.0), I("m", TRANSLATION, m=1.0))
    with pytest.raises(BondConnectionError, match=r"V\.p.*m\.p.*transducer"):
        g.connect("V", "m")


def test_two_effort_sources_on_a_zero_junction_is_over_constrained():
    g = BondGraph()
    g.add(Se("V1", e=1.0), Se("V2", e=2.0), C("C", c=1.0), Zero("n"))
    g.connect("V1", "n"); g.connect("V2", "n"); g.connect("n", "C")
    with pytest.raises(CausalityError, match=r"V2") as exc:
        assign_causality(g)
    assert "n" in str(exc.value) and "over-constrained" in str(exc.value)


def test_two_flow_sources_on_a_one_junction_is_over_constrained():
    g = BondGraph()
    g.add(Sf("I1", f=1.0), Sf("I2", f=2.0), R("R", r=1.0), One("j"))
    g.connect("I1", "j"); g.connect("I2", "j"); g.connect("j", "R")
    with pytest.raises(CausalityError, match=r"I2"):
        assign_causality(g)


def test_unknown_parameter_names_element_and_lists_valid_ones():
    with pytest.raises(ParameterError, match=r"'R1'.*no parameter 'rr'.*r"):
        R("R1", rr=3.0)
    g = rc_ladder_loop()
    with pytest.raises(ParameterError, match=r"unknown parameter 'R1.rr'"):
        simulate(g, 1.0, params={"R1.rr": 1.0})


def test_out_of_range_parameter_names_range():
    g = rc_ladder_loop()
    with pytest.raises(ParameterError, match=r"'C.c' = -1.*allowed range"):
        simulate(g, 1.0, params={"C.c": -1.0})


def test_derivative_causality_of_a_nonlinear_storage_is_refused_with_advice():
    g = BondGraph()
    g.add(Se("V", e=1.0), C("C1", c=1.0), C("C2", law=lambda q, p: q**3, energy=lambda q, p: q**4 / 4),
          R("R", r=1.0), One("j"), Zero("n"))
    g.connect("V", "j"); g.connect("j", "R"); g.connect("j", "n"); g.connect("n", "C1"); g.connect("n", "C2")
    with pytest.raises(CausalityError, match=r"C2.*derivative causality.*compliance"):
        assign_causality(g)


def test_causal_strokes_are_exposed_on_every_bond():
    g = rc_ladder_loop()
    caus = assign_causality(g)
    assert set(caus.effort_setter) == {b.name for b in g.bonds}
    # the source imposes its effort; the storage is in integral causality
    vb = g.bond_at(g.port_ref("V.p"))
    assert caus.effort_setter[vb.name].element == "V"
    cb = g.bond_at(g.port_ref("C.p"))
    assert caus.effort_setter[cb.name].element == "C"


def test_solver_failure_says_when_and_in_which_state():
    """A capacitor whose law blows up in finite time: the error names the time and the state."""
    from pbc_bond import SolverError
    g = BondGraph("blowup")
    g.add(Sf("I", f=1.0), C("C", law=lambda q, p: -1.0 / (1.0 - q), energy=lambda q, p: q), R("R", r=1e6),
          Zero("n"))
    g.connect("I", "n"); g.connect("n", "C"); g.connect("n", "R")
    with pytest.raises(SolverError, match=r"failed between t=.*state at t=.*C\.q="):
        simulate(g, 2.0, n_out=21)


def test_a_symbol_the_graph_does_not_declare_is_named_with_its_element():
    import casadi as cs
    stray = cs.SX.sym("k_spring")  # created by hand instead of g.param(...)
    g = BondGraph("stray")
    g.add(Se("V", e=1.0), R("R", r=2.0 * stray), C("C", c=1.0), One("j"))
    g.connect("V", "j"); g.connect("j", "R"); g.connect("j", "C")
    with pytest.raises(ParameterError, match=r"'k_spring' \(used by R\).*graph.param"):
        simulate(g, 1.0)


def _rc(**over):
    g = BondGraph("rc")
    g.add(Se("V", e=1.0), R("R", r=over.get("r", 1.0)), C("C", c=over.get("c", 1.0)), One("j"))
    g.connect("V", "j"); g.connect("j", "R"); g.connect("j", "C")
    return g


@pytest.mark.parametrize("build, params, culprit", [
    (lambda: _rc(c=0.0), None, "C.c"),
    (lambda: _rc(), {"C.c": 0.0}, "C.c"),
    (lambda: _rc(r=0.0), None, "R.r"),  # R is flow-out on this 1-junction: the law divides by r
])
def test_impossible_zeros_are_refused_before_integrating(build, params, culprit):
    with pytest.raises(ParameterError, match=rf"'{culprit}' = 0 .*outside its allowed range \(0, inf\]"):
        simulate(build(), 1.0, params=params)


def test_zero_inertance_transformer_modulus_and_temperature_are_refused_by_name():
    from pbc_bond.components.generic import GY, TF
    from pbc_bond.components.pneumatic import GasVolume, Orifice, PressureSource

    g = BondGraph("rl")
    g.add(Se("V", e=1.0), R("R", r=1.0), I("L", m=0.0), One("j"))
    g.connect("V", "j"); g.connect("j", "R"); g.connect("j", "L")
    with pytest.raises(ParameterError, match=r"'L.m' = 0 .*\(0, inf\]"):
        simulate(g, 1.0)
    for two_port in (TF("T", m=0.0), GY("T", r=0.0)):
        h = BondGraph("tf")
        h.add(Se("V", e=1.0), two_port, C("C", c=1.0), R("R", r=1.0), Zero("n"))
        h.connect("V", "T.p1"); h.connect("T.p2", "n"); h.connect("n", "C"); h.connect("n", "R")
        with pytest.raises(ParameterError, match=r"'T\.(m|r)' = 0 .*except 0"):
            simulate(h, 1.0)
    f = BondGraph("fluid")
    f.add(PressureSource("src", p=2e5, T=0.0), Orifice("o", area=1e-6),
          GasVolume("V", ("in",), V0=1e-6, p0=1e5, T0=293.0))
    f.connect("src", "o.a"); f.connect("o.b", "V.in")
    with pytest.raises(ParameterError, match=r"'src.T' = 0 K .*\(0, inf\]"):
        simulate(f, 1e-3)


def test_a_zero_resistance_that_no_law_divides_by_is_allowed():
    """On a 1-junction whose flow an inertance imposes, R is effort-out (e = r f): r = 0 is a
    short, not a division by zero."""
    from pbc_bond.element import EFFORT_OUT
    g = BondGraph("short")
    g.add(Se("V", e=1.0), R("R0", r=0.0), I("L", m=1.0), One("j"))
    g.connect("V", "j"); g.connect("j", "R0"); g.connect("j", "L")
    assert assign_causality(g).of(g, g.port_ref("R0.p")) == EFFORT_OUT
    res = simulate(g, 1.0, n_out=11, rtol=1e-10, atol=1e-12)
    assert np.allclose(res["L.p"], res.t, atol=1e-9)


def test_bounds_say_open_or_closed():
    from pbc_bond.element import NONZERO, POSITIVE, Bounds, Parameter
    assert str(POSITIVE) == "(0, inf]" and not POSITIVE.admits(0.0) and POSITIVE.admits(1e-300)
    assert str(Bounds(0, 1)) == "[0, 1]" and Bounds(0, 1).admits(0.0) and Bounds(0, 1).admits(1.0)
    assert not Bounds(0, 1, open=(False, True)).admits(1.0)
    assert not NONZERO.admits(0.0) and NONZERO.admits(-2.0) and str(NONZERO) == "[-inf, inf] except 0"
    assert not POSITIVE.admits(float("nan"))
    p = Parameter("x", 1.0, "m", (0.0, 2.0))
    assert isinstance(p.bounds, Bounds) and p.bounds.open == (False, False) and tuple(p.bounds) == (0.0, 2.0)


def test_a_junction_without_bonds_is_named():
    g = _rc()
    g.add(Zero("lonely"))
    with pytest.raises(BondConnectionError, match=r"'lonely'.*no bonds"):
        simulate(g, 1.0)


def test_an_empty_graph_is_named():
    from pbc_bond import BondGraphError
    with pytest.raises(BondGraphError, match=r"graph 'nothing' has no elements"):
        simulate(BondGraph("nothing"), 1.0)
