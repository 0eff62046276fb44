"""Electrical parts: diode law and its ideal limit, PWM clock, switch in either causality."""
import casadi as cs
import numpy as np
import pytest

from pbc_bond import simulate
from pbc_bond.components.electrical import (Capacitor, Circuit, Diode, Inductor, Resistor, Switch,
                                            VoltageSource, diode_current, pwm)


def test_diode_tends_to_the_ideal_diode():
    v = np.linspace(-2, 2, 401)
    ideal = np.where(v > 0.3, 1e3 * (v - 0.3), 0.0)
    smooth = np.array([float(diode_current(x, 1e3, 1e-9, 0.3, 1e-6)) for x in v])
    assert np.max(np.abs(smooth - ideal)) < 1e-3
    # C1 with exact derivative: slope at the knee is half the on-conductance
    x = cs.SX.sym("x")
    d = cs.Function("d", [x], [cs.jacobian(diode_current(x, 1e3, 0.0, 0.3, 1e-2), x)])
    assert float(d(0.3)) == pytest.approx(500.0, rel=1e-9)


def test_pwm_duty_and_period():
    s = pwm(1e-3, 0.3, 1e-6)
    t = np.linspace(0, 5e-3, 200001)
    vals = np.array(cs.Function("s", [ts := cs.SX.sym("t")], [s(lambda n: ts)]).map(len(t))(t)).ravel()
    assert np.mean(vals) == pytest.approx(0.3, abs=1e-3)
    on = vals > 0.5
    rises = np.flatnonzero(~on[:-1] & on[1:])
    assert np.allclose(np.diff(t[rises]), 1e-3, rtol=1e-3)


def test_pwm_rejects_bad_duty():
    from pbc_bond.errors import ParameterError
    with pytest.raises(ParameterError, match="duty"):
        pwm(1e-3, 1.2, 1e-6)


def test_switch_in_series_with_inductor_takes_impedance_causality():
    """Node with an inductor and a switch only: the switch must impose the voltage."""
    c = Circuit("rl_switch")
    c.add(VoltageSource("V", 10.0), "a", "0")
    c.add(Inductor("L", 1e-3), "a", "b")
    c.add(Switch("S", pwm(1e-3, 0.5, 1e-7), r_on=1.0, r_off=1e3), "b", "0")
    res = simulate(c, 0.5e-3, n_out=201, rtol=1e-10, atol=1e-12)
    # switch closed in the first half-period: i = V/R (1 - exp(-R t / L)) with R = 1 ohm
    k = res.t < 0.2e-3
    exact = 10.0 * (1 - np.exp(-res.t[k] / 1e-3))
    assert np.max(np.abs(res.flow("L", "p")[k] - exact)) < 1e-3 * 10


def test_pwm_pulses_are_not_stepped_over():
    """A 1 % duty clock on a resistor: the average current is duty * V / R, which a solver
    taking steps longer than a pulse would miss; the switch's max-step hint prevents it.

    The edge (1 ns) is 1e-4 of the pulse: a resistive load sees the geometric conductance blend
    switch near the top of each edge, which shortens every pulse by ~1.5 edges (measured 0.4 %
    with 10 ns edges), an effect of the edge, not of the stepping this test is about."""
    c = Circuit("short_pulses")
    c.add(VoltageSource("V", 1.0), "a", "0")
    c.add(Switch("S", pwm(1e-3, 0.01, 1e-9), r_on=1.0, r_off=1e9), "a", "b")
    c.add(Capacitor("Cint", 1.0), "b", "0")  # integrates the charge passed (V stays ~0)
    res = simulate(c, 0.1, n_out=11, rtol=1e-8, atol=1e-12)
    assert res["Cint.q"][-1] == pytest.approx(0.01 * 0.1, rel=2e-3)


def test_circuit_refuses_shorted_element():
    c = Circuit("bad")
    with pytest.raises(ValueError, match="both terminals"):
        c.add(Resistor("R", 1.0), "a", "a")


def test_diode_rectifier_charges_to_peak():
    c = Circuit("rect")
    c.add(VoltageSource("V", law=lambda v: 5.0 * cs.sin(2 * cs.pi * 50 * v("t"))), "a", "0")
    c.add(Diode("D", g_on=100.0, g_off=1e-9, v_f=0.0, width=1e-3), "a", "b")
    c.add(Capacitor("C", 1e-3), "b", "0")
    c.add(Resistor("R", 1e6), "b", "0")
    res = simulate(c, 0.04, n_out=401)
    assert res.effort("C", "p")[-1] == pytest.approx(5.0, rel=0.01)
    assert res.effort("C", "p").min() > -1e-3


def _buck_boost_without_switch_node_capacitance(**circuit_options):
    c = Circuit("bb_bare", **circuit_options)
    c.add(VoltageSource("V_in", 12.0), "in", "0")
    c.add(Switch("SW", pwm(20e-6, 0.5, 20e-9), r_on=1e-2, r_off=1e6), "in", "sw")
    c.add(Inductor("L", 100e-6), "sw", "0")
    c.add(Diode("D", g_on=1e3, g_off=1e-6, v_f=0.0, width=1e-2), "out", "sw")
    c.add(Capacitor("C_out", 100e-6), "out", "0")
    c.add(Resistor("R_load", 10.0), "out", "0")
    return c


def test_a_switch_into_a_bare_node_fails_with_the_remedy_in_the_message():
    from pbc_bond.errors import SolverError
    with pytest.raises(SolverError, match=r"fails between t=.*Switch 'SW' switches a node with no "
                                          r"capacitance.*switch_capacitance="):
        simulate(_buck_boost_without_switch_node_capacitance(), 1e-4, n_out=11, rtol=1e-8, atol=1e-8)


def test_circuit_switch_capacitance_option_makes_it_integrate():
    c = _buck_boost_without_switch_node_capacitance(switch_capacitance=10e-9)
    assert c.branches["C_SW"] == ("in", "sw") and c.element("C_SW").value_of("c") == 10e-9
    res = simulate(c, 1e-4, n_out=11, rtol=1e-8, atol=1e-8)
    assert res.effort("C_out", "p")[-1] < -1.0  # the inverting output builds up
    with pytest.raises(ValueError, match="switch_capacitance"):
        Circuit("bad", switch_capacitance=0.0)
