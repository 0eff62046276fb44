"""Fit diagnostics decide ``success``: a converged fit whose weights, residuals, bounds or Fisher
matrix say the estimate means nothing is no success, and its status names the check."""
import numpy as np
import pytest

from pbc_bond import Model, simulate
from pbc_bond.components.electrical import (Capacitor, Circuit, Diode, Inductor, Resistor, Switch,
                                            VoltageSource, pwm)
from pbc_bond.fit import Experiment, Measurement, fit
from pbc_bond.fit.diagnostics import Segment, diagnose
from pbc_bond.fit.statistics import chi2_quantile

L_H, R_TRUE, T_END = 50e-6, 0.25, 0.4e-3
TS = np.linspace(T_END / 80, T_END, 80)[:-1] + 3.3e-6


def _buck() -> Circuit:
    """A diode buck whose inductor current ripples down to (about) zero every period."""
    c = Circuit("buck", switch_capacitance=10e-9)
    c.add(VoltageSource("V_in", 12.0), "in", "0")
    c.add(Switch("SW", pwm(20e-6, 0.5, 20e-9), r_on=10e-3, r_off=1e6), "in", "sw")
    c.add(Diode("D", g_on=1e3, g_off=1e-6, v_f=0.0, width=1e-2), "0", "sw")
    c.add(Inductor("L", L_H), "sw", "m")
    c.add(Resistor("R_L", R_TRUE), "m", "out")
    c.add(Capacitor("C_out", 100e-6, v0=5.0), "out", "0")
    c.add(Resistor("R_load", 10.0), "out", "0")
    return c


def test_relative_sigma_on_an_inductor_momentum_through_zero_fails_and_absolute_sigma_succeeds():
    m = Model(_buck())
    p = simulate(m, T_END, t_grid=np.concatenate([[0.0], TS]), rtol=1e-9, atol=1e-9)["L.p"][1:]
    assert np.min(np.abs(p)) < 0.02 * np.max(np.abs(p))  # the momentum passes near zero
    noise = 0.01 * L_H  # 10 mA
    y = p + np.random.default_rng(0).normal(0, noise, TS.size)
    spec = {"R_L.r": (1.0, 0.01, 5.0)}
    kw = dict(rtol=1e-8, atol=1e-10)
    trap = fit(m, spec, [Experiment("buck", {}, T_END, [Measurement("L.p", y, 0.01, "series", TS, relative=True)])],
               **kw)
    assert trap.converged and not trap.success
    assert "diagnostics failed: weights" in trap.status and "relative sigma" in trap.status
    assert any(w.startswith("weights:") for w in trap.warnings)
    good = fit(m, spec, [Experiment("buck", {}, T_END, [Measurement("L.p", y, noise, "series", TS)])],
               sigma_known=True, **kw).require_success()
    assert good.ci95[0, 0] < R_TRUE < good.ci95[0, 1] and good.warnings == []
    assert good.diagnostics.as_dict()["chi2"]["passed"]


def test_chi2_quantile_matches_scipy():
    stats = pytest.importorskip("scipy.stats")
    for dof in (1, 3, 38, 400):
        for q in (1e-3, 0.5, 0.999):
            assert chi2_quantile(q, dof) == pytest.approx(stats.chi2.ppf(q, dof), rel=1e-10)


def _diag(r, J, sigma, sigma_known=True, est=(1.0,), lo=(0.0,), hi=(2.0,), relative=False):
    seg = [Segment("'y' of experiment 'e'", "y", 0, len(r), True, relative)]
    return diagnose(np.asarray(r, float), np.asarray(J, float), np.asarray(sigma, float), seg, np.array(est),
                    np.array(lo), np.array(hi), [f"p{i}" for i in range(len(est))], sigma_known)


def test_each_check_fails_on_its_own_defect_and_passes_white_noise():
    rng = np.random.default_rng(1)
    n = 200
    white, J = rng.normal(size=n), rng.normal(size=(n, 1))
    assert _diag(white, J, np.ones(n)).passed
    assert {c.name for c in _diag(3 * white, J, np.ones(n)).failed} == {"chi2"}
    low = _diag(0.1 * white, J, np.ones(n))
    assert low.passed and any(w.startswith("chi2:") for w in low.warnings)  # conservative sigmas: a warning
    sig = np.ones(n)
    sig[:3] = 1e-3
    assert [c.name for c in _diag(white, J, sig, relative=True).failed] == ["weights"]
    walk = np.cumsum(white) / np.sqrt(np.arange(1, n + 1))
    assert "autocorrelation" in {c.name for c in _diag(walk, J, np.ones(n), sigma_known=False).failed}
    assert [c.name for c in _diag(white, J, np.ones(n), est=(2.0,)).failed] == ["bounds"]
    J2 = np.column_stack([J[:, 0], J[:, 0] * (1 + 1e-6 * rng.normal(size=n))])
    d = _diag(white, J2, np.ones(n), est=(1.0, 1.0), lo=(0.0, 0.0), hi=(2.0, 2.0))
    assert [c.name for c in d.failed] == ["fisher"] and "not determined" in d.summary()
