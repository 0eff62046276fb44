"""periodic_steady_state with a finite-difference monodromy (pbc_bond.pss_fd): against the exact
sensitivities on a smooth model, through a relay's state events, and the conserved directions."""
from __future__ import annotations

import numpy as np
import pytest

from pbc_bond import Model, ParameterError, SolverError, periodic_steady_state, switched_response
from pbc_bond.components.electrical import Capacitor, Circuit, Diode, Resistor, VoltageSource, pwm
from pbc_bond.components.signals import Relay
from pbc_bond.pss_fd import FiniteDifferenceShooter, broyden_update

T, D, TAU, V = 1e-3, 0.3, 0.4e-3, 5.0


def _rectifier() -> Model:
    """A PWM source charging a node capacitor through R, a smooth diode into an RC load: two
    states, nonlinear (the diode conducts part of each period)."""
    c = Circuit("pwm_rectifier")
    c.add(VoltageSource("V", law=lambda v: V * pwm(T, D, 1e-6)(v)), "a", "0")
    c.add(Resistor("R", 100.0), "a", "b")
    c.add(Capacitor("C_b", 2e-6), "b", "0")
    c.add(Diode("Dio", g_on=0.1, g_off=1e-6, v_f=0.3, width=0.05), "b", "c")
    c.add(Capacitor("C", 10e-6), "c", "0")
    c.add(Resistor("R_load", 200.0), "c", "0")
    return Model(c)


def _relay_rc() -> Model:
    """The PWM-driven RC with a relay watching the capacitor voltage (off above 2 V, on below 1 V):
    the RC's periodic solution is closed form, the relay fires twice a period (state events)."""
    c = Circuit("pwm_rc_relay")
    c.add(VoltageSource("V", law=lambda v: V * pwm(T, D, 1e-9)(v)), "a", "0")
    c.add(Resistor("R", 1e3), "a", "b")
    c.add(Capacitor("C", TAU / 1e3), "b", "0")
    c.add(Relay("relay", lambda v: v("C.q") / (TAU / 1e3), low=1.0, high=2.0, s0=0.0))
    return Model(c)


def test_finite_difference_monodromy_agrees_with_the_exact_sensitivities():
    m = _rectifier()
    tight = {"tol": 1e-9, "rtol": 1e-11, "atol": 1e-11, "max_step": T / 100}  # no element hints the pulse
    exact = periodic_steady_state(m, T, t0=0.5 * T, monodromy="sensitivity", **tight)
    assert exact.converged and exact.monodromy_method == "sensitivity" and exact.newton_iterations >= 1
    x = np.array(list(exact.x0.values()))
    p = exact.params
    fd = FiniteDifferenceShooter(m, T, 0.5 * T, p, 1e-11, 1e-11, T / 100, step=1e-5)
    scale = np.maximum(np.abs(x), m.start(p)[1])
    M = fd.jacobian(x, fd.end(x, scale), scale, scale)
    assert fd.runs == 1 + m.nx
    Ms = lambda A: A * scale[None, :] / scale[:, None]
    assert np.max(np.abs(Ms(M) - Ms(exact.monodromy))) < 1e-4 * np.max(np.abs(Ms(exact.monodromy)))
    ev = lambda A: np.sort(np.abs(np.linalg.eigvals(A)))
    # the multipliers to the matrix's accuracy (the smaller one, 2e-9, is below it)
    assert ev(M) == pytest.approx(ev(exact.monodromy), abs=1e-4 * ev(exact.monodromy)[-1])
    # the whole shooting with it finds the same periodic state
    byfd = periodic_steady_state(m, T, t0=0.5 * T, monodromy="finite_difference", **tight)
    assert byfd.converged and byfd.monodromy_method == "finite_difference"
    for k, v in exact.x0.items():
        assert byfd.x0[k] == pytest.approx(v, rel=1e-7)
    assert byfd.mean("C.v") == pytest.approx(exact.mean("C.v"), rel=1e-7)


def test_broyden_update_maps_the_step_and_keeps_the_rest():
    rng = np.random.default_rng(1)
    M = rng.normal(size=(3, 3))
    s = np.array([1.0, 1e-3, 1e3])
    dx = np.array([0.1, 0.0, 0.0]) * s
    dxf = np.array([0.3, -0.2, 0.05]) * s
    M1 = broyden_update(M, dx, dxf, s)
    assert M1 @ dx == pytest.approx(dxf)
    e2 = np.array([0.0, 1.0, 0.0]) * s  # orthogonal to dx in the scaled states: unchanged
    assert M1 @ e2 == pytest.approx(M @ e2)


def test_state_events_shoot_by_finite_differences_through_the_relay():
    m = _relay_rc()
    r = periodic_steady_state(m, T, t0=0.0, tol=1e-8, rtol=1e-11, atol=1e-11)  # auto: the model has events
    assert r.monodromy_method == "finite_difference"
    a, b = np.exp(-D * T / TAU), np.exp(-(1 - D) * T / TAU)
    v0 = V * (1 - a) * b / (1 - a * b)
    assert r.converged and r.max_residual <= 1e-8
    assert r.x0["C.q"] / (TAU / 1e3) == pytest.approx(v0, rel=1e-5)  # as tests/engine/test_pss.py (the 1 ns edges)
    assert r.x0["relay.s"] == pytest.approx(1.0, abs=1e-9)  # v0 = 0.5 V < 1 V: the relay is on at t0, started off
    assert [e["event"] for e in r.result.event_log] == ["relay.off", "relay.on"]
    iq, i_s = (m.dae.x_names.index(n) for n in ("C.q", "relay.s"))
    assert r.monodromy[iq, iq] == pytest.approx(np.exp(-T / TAU), rel=1e-4)  # through both events
    assert abs(r.monodromy[i_s, i_s]) < 1e-6  # the reset sets s whatever it was
    assert r.mean("C.v") == pytest.approx(D * V, rel=1e-5)


def test_sensitivities_and_the_variational_response_refuse_state_events():
    m = _relay_rc()
    with pytest.raises(ParameterError, match="relay.*finite_difference"):
        periodic_steady_state(m, T, monodromy="sensitivity")
    with pytest.raises(ParameterError, match="monodromy must be one of"):
        periodic_steady_state(m, T, monodromy="exact")
    r = periodic_steady_state(m, T, tol=1e-6)
    with pytest.raises(SolverError, match="state events of relay"):
        switched_response(m, r, "V", ["C.v"], [10.0])
