"""averaged() and switched_response() on a PWM buck built from parts: the ideal CCM buck's
control-to-output ``Vg / (L C s^2 + (L/R) s + 1)`` (both methods) and ngspice's .ac of the averaged model."""
from __future__ import annotations

import casadi as cs
import numpy as np
import pytest

from pbc_bond import Model, averaged, equilibrium, linearise, periodic_steady_state, switched_response
from pbc_bond.components.electrical import Capacitor, Circuit, Diode, Inductor, Resistor, Switch, VoltageSource, pwm
from pbc_bond.linear import system_of
from pbc_bond.spice import ngspice_available

VG, L, C, R, T, D = 10.0, 50e-6, 50e-6, 2.0, 10e-6, 0.4


def _buck(c_sw: float = 1e-9) -> Circuit:
    c = Circuit("buck")
    c.add(VoltageSource("V_in", VG), "in", "0")
    duty = c.param("duty", D, "1", (0.0, 1.0), "PWM duty")
    c.add(Switch("SW", pwm(T, D, 5e-9, symbols={"duty": duty}), r_on=1e-3, r_off=1e6), "in", "sw")
    c.add(Capacitor("C_sw", c_sw), "sw", "0")
    c.add(Diode("D", g_on=1e4, g_off=1e-6, v_f=0.0, width=1e-3), "0", "sw")
    c.add(Inductor("L", L), "sw", "out")
    c.add(Capacitor("C_out", C), "out", "0")
    c.add(Resistor("R_load", R), "out", "0")
    return c


def _ideal(f):
    s = 2j * np.pi * f
    return VG / (L * C * s**2 + (L / R) * s + 1)


F = np.logspace(np.log10(100), np.log10(0.1 / T), 9)


def test_averaged_buck_is_the_textbook_model():
    am = averaged(_buck())
    assert am.quasi_static == ["C_sw.q"] and am.duty == "duty" and am.period == T
    eq = equilibrium(am)
    ss = linearise(am, ["duty", "V_in"], ["C_out.v", "L.i"])
    assert ss.operating_point()["C_out.v"] == pytest.approx(D * VG, rel=2e-3)  # V = D Vg (conduction losses)
    H = ss.transfer("C_out.v", "duty", F)
    np.testing.assert_array_less(np.abs(20 * np.log10(np.abs(H / _ideal(F)))), 0.1)
    np.testing.assert_array_less(np.abs(np.degrees(np.angle(H / _ideal(F)))), 1.0)
    # line to output: D / (L C s^2 + ...)
    G = ss.transfer("C_out.v", "V_in", F)
    np.testing.assert_allclose(np.abs(G), D * np.abs(_ideal(F)) / VG, rtol=0.02)
    assert eq.iterations < 50


def test_averaged_equilibrium_does_not_depend_on_the_quasi_static_capacitance():
    """The switch node is quasi-static: its per-phase voltage, and so the averaged model's
    equilibrium and transfer function, are the same for any small ``C_sw``, although its charge,
    the algebraic unknown, scales with it (a Newton stopped on residuals in coulombs is not)."""
    H = []
    for c_sw in (1e-10, 1e-8):
        am = averaged(_buck(c_sw))
        s, eq = system_of(am), equilibrium(am)
        f, g = cs.Function("fg", [s.x, s.z, s.p, s.t], [s.ode, s.alg])(eq.x, eq.z, s.parameter_vector(None), 0.0)
        assert np.max(np.abs(np.array(f))) < 1e-9 and np.max(np.abs(np.array(g))) < 1e-9  # V and A
        H.append(linearise(am, ["duty"], ["C_out.v"]).transfer("C_out.v", "duty", F))
    np.testing.assert_allclose(H[0], H[1], rtol=1e-6)


def test_switched_buck_small_signal_about_its_pss():
    model = Model(_buck())
    pss = periodic_steady_state(model, T, t0=0.7 * T, tol=1e-7)
    assert pss.converged and pss.periods_simulated <= 10
    fr = switched_response(model, pss, "duty", ["C_out.v"], F)
    H = fr.of("C_out.v")
    np.testing.assert_array_less(np.abs(20 * np.log10(np.abs(H / _ideal(F)))), 1.0)
    np.testing.assert_array_less(np.abs(np.degrees(np.angle(H / _ideal(F)))), 5.0)


@pytest.mark.skipif(not ngspice_available(), reason="ngspice not installed")
def test_averaged_buck_in_ngspice_ac_matches_linearise():
    from pbc_bond.spice_ac import ngspice_ac
    am = averaged(_buck())
    f, H = ngspice_ac(am, "duty", ["C_out.v", "L.i"], (100.0, 1e4), 10)
    ss = linearise(am, ["duty"], ["C_out.v", "L.i"])
    ours = ss.frequency_response(f)[:, :, 0]
    np.testing.assert_allclose(H, ours, rtol=1e-4)
