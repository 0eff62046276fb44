"""periodic_steady_state: Newton shooting against the closed-form periodic solution of a PWM-driven RC."""
from __future__ import annotations

import numpy as np
import pytest

from pbc_bond import Model, ParameterError, periodic_steady_state
from pbc_bond.components.electrical import Capacitor, Circuit, Resistor, VoltageSource, pwm

T, D, TAU, V = 1e-3, 0.3, 0.4e-3, 5.0


def _pwm_rc() -> Model:
    c = Circuit("pwm_rc")
    c.add(VoltageSource("V", law=lambda v: V * pwm(T, D, 1e-9)(v)), "a", "0")
    c.add(Resistor("R", 1e3), "a", "b")
    c.add(Capacitor("C", TAU / 1e3), "b", "0")
    return Model(c)


def test_pwm_rc_periodic_state_matches_the_closed_form():
    r = periodic_steady_state(_pwm_rc(), T, t0=0.0, tol=1e-8, rtol=1e-11, atol=1e-11)
    a, b = np.exp(-D * T / TAU), np.exp(-(1 - D) * T / TAU)
    v0 = V * (1 - a) * b / (1 - a * b)  # v(0) at the start of the on-time, periodic
    assert r.converged and r.max_residual <= 1e-8
    assert r.x0["C.q"] / (TAU / 1e3) == pytest.approx(v0, rel=1e-5)
    # a linear periodic system: one Newton step from rest (and its check)
    assert r.newton_iterations <= 2 and r.periods_simulated <= 4
    assert r.mean("C.v") == pytest.approx(D * V, rel=1e-5)  # the mean of a first-order low pass: D V
    assert r.ripple("C.v") == pytest.approx(V * (1 - a) / (1 - a * b) - v0, rel=1e-4)
    assert np.all(np.abs(r.floquet_multipliers()) < 1)
    assert abs(r.floquet_multipliers()[0]) == pytest.approx(np.exp(-T / TAU), rel=1e-6)


def test_not_converged_is_reported_not_raised():
    r = periodic_steady_state(_pwm_rc(), T, tol=1e-14, max_iter=1, rtol=1e-6, atol=1e-6)
    assert not r.converged and r.max_residual > 1e-14 and r.newton_iterations == 1


def test_bad_period_is_named():
    with pytest.raises(ParameterError, match="period"):
        periodic_steady_state(_pwm_rc(), -1.0)
