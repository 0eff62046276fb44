"""Fitting: recovery of known parameters with valid intervals, both shooting methods, exact
3-parameter Jacobians (casadi issue #4383), non-convergence reported."""
import casadi as cs
import numpy as np
import pytest

from pbc_bond import Model, ParameterError, SolverError
from pbc_bond.components.electrical import Capacitor, Circuit, Inductor, Resistor, VoltageSource
from pbc_bond.fit import Experiment, Measurement, fit, residual_function


def _rlc():
    c = Circuit("rlc")
    c.add(VoltageSource("V", 1.0), "a", "0")
    c.add(Resistor("R", 2.0), "a", "b")
    c.add(Inductor("L", 1.0), "b", "c")
    c.add(Capacitor("C", 0.5), "c", "0")
    return Model(c)


TS = np.linspace(0.2, 10.0, 40)


def _data(m, truth, noise, seed):
    from pbc_bond import simulate
    res = simulate(m, 10.0, t_grid=np.concatenate([[0.0], TS]), params=truth, rtol=1e-10, atol=1e-12)
    rng = np.random.default_rng(seed)
    return res["C.q"][1:] + rng.normal(0, noise, TS.size)


@pytest.mark.parametrize("method", ["single_shooting", "multiple_shooting"])
def test_fit_recovers_two_parameters(method):
    m = _rlc()
    truth = {"R.r": 1.3, "C.c": 0.4}
    y = _data(m, truth, 1e-3, 0)
    exps = [Experiment("step", {}, 10.0, [Measurement("C.q", y, 1e-3, "series", TS)])]
    r = fit(m, {"R.r": (2.0, 0.1, 10.0), "C.c": (0.5, 0.05, 5.0)}, exps, method=method, sigma_known=True,
            rtol=1e-9, atol=1e-11).require_success()
    for k, name in enumerate(r.names):
        assert r.ci95[k, 0] < truth[name] < r.ci95[k, 1]
        assert r.std_error[k] < 0.05 * truth[name]
    assert r.correlation.shape == (2, 2) and abs(r.correlation[0, 1]) < 1


def test_recovery_intervals_cover_the_truth_in_90_percent_of_trials():
    m = _rlc()
    truth = {"R.r": 1.3, "L.m": 0.8}
    hits = {n: 0 for n in truth}
    for seed in range(50):
        y = _data(m, truth, 2e-3, seed)
        exps = [Experiment("step", {}, 10.0, [Measurement("C.q", y, 2e-3, "series", TS)])]
        r = fit(m, {"R.r": (2.0, 0.1, 10.0), "L.m": (1.0, 0.05, 5.0)}, exps, sigma_known=True,
                rtol=1e-9, atol=1e-11).require_success()
        for k, n in enumerate(r.names):
            hits[n] += r.ci95[k, 0] < truth[n] < r.ci95[k, 1]
    # each parameter's 95 % interval holds its true value in >= 90 % of the trials (expect ~47.5)
    assert min(hits.values()) >= 45, hits


def test_three_parameter_jacobian_matches_finite_differences():
    m = _rlc()
    exps = [Experiment("step", {}, 10.0, [Measurement("C.q", np.zeros(TS.size), 1.0, "series", TS)])]
    R, _, _ = residual_function(m, ["R.r", "L.m", "C.c"], exps, rtol=1e-11, atol=1e-13)
    th = cs.MX.sym("th", 3)
    J = np.array(cs.Function("J", [th], [cs.jacobian(R(th), th)])([1.3, 0.8, 0.4]))
    base = np.array([1.3, 0.8, 0.4])
    for k in range(3):
        h = 1e-5 * base[k]
        e = np.eye(3)[k] * h
        fd = (np.array(R(base + e)) - np.array(R(base - e))).ravel() / (2 * h)
        assert np.max(np.abs(J[:, k] - fd)) < 1e-5 * np.max(np.abs(fd))


def test_non_convergence_is_reported_not_returned_as_estimate():
    m = _rlc()
    y = _data(m, {"R.r": 1.3}, 1e-3, 1)
    exps = [Experiment("step", {}, 10.0, [Measurement("C.q", y, 1e-3, "series", TS)])]
    r = fit(m, {"R.r": (5.0, 0.1, 10.0)}, exps, max_iter=1)
    assert not r.success and "Maximum_Iterations" in r.status
    with pytest.raises(SolverError, match="did not converge"):
        r.require_success()
    late = fit(m, {"R.r": (5.0, 0.1, 10.0)}, exps, max_wall_s=1e-9)
    assert not late.success and "WallTime" in late.status


def test_fit_rejects_unknown_parameter_and_bad_bounds():
    m = _rlc()
    exps = [Experiment("e", {}, 1.0, [Measurement("C.q", 0.0, 1.0)])]
    with pytest.raises(ParameterError, match="R.nope"):
        fit(m, {"R.nope": (1.0, 0.0, 2.0)}, exps)
    with pytest.raises(ParameterError, match="within bounds"):
        fit(m, {"R.r": (5.0, 0.0, 2.0)}, exps)
    with pytest.raises(ParameterError, match="outside its allowed range"):
        fit(m, {"R.r": (1.0, -1.0, 2.0)}, exps)


def test_progress_is_reported_and_the_statistical_stop_agrees_with_a_full_ipopt_run():
    m = _rlc()
    truth = {"R.r": 1.3, "C.c": 0.4}
    y = _data(m, truth, 1e-3, 3)
    exps = [Experiment("step", {}, 10.0, [Measurement("C.q", y, 1e-3, "series", TS)])]
    spec = {"R.r": (2.0, 0.1, 10.0), "C.c": (0.5, 0.05, 5.0)}
    seen = []
    quick = fit(m, spec, exps, sigma_known=True, rtol=1e-9, atol=1e-11,
                progress=lambda k, values, obj, ratio: seen.append((k, values, obj, ratio))).require_success()
    full = fit(m, spec, exps, sigma_known=True, rtol=1e-9, atol=1e-11, stop_step_se=0).require_success()
    assert seen and [s[0] for s in seen] == list(range(len(seen)))
    assert set(seen[-1][1]) == {"R.r", "C.c"} and seen[-1][3] < 0.01
    # stopping at 0.01 standard errors moves the estimate by at most about that much
    assert np.all(np.abs(quick.estimate - full.estimate) < 0.02 * full.std_error)


def test_optimum_on_a_bound_is_reported_as_such():
    """A bound that cuts off the truth: IPOPT converges onto it, and the diagnostics say that the
    estimate is the bound and that the data disagree (chi^2, autocorrelated residuals)."""
    m = _rlc()
    y = _data(m, {"R.r": 1.3, "C.c": 0.4}, 1e-3, 4)
    exps = [Experiment("step", {}, 10.0, [Measurement("C.q", y, 1e-3, "series", TS)])]
    r = fit(m, {"R.r": (2.0, 1.5, 10.0), "C.c": (0.5, 0.05, 5.0)}, exps, sigma_known=True, rtol=1e-9,
            atol=1e-11)
    assert r.estimate[0] == pytest.approx(1.5, abs=1e-4 * (10.0 - 1.5))  # "at a bound" as fit defines it
    assert not r.success and "diagnostics failed" in r.status and "at a bound: R.r" in r.status
    assert {c.name for c in r.diagnostics.failed} == {"bounds", "chi2", "autocorrelation"}
    assert any(w.startswith("bounds:") for w in r.warnings)
    assert r.newton_step_over_se[0] == 0.0  # held at its bound, not counted as an unfinished step
    with pytest.raises(SolverError, match="diagnostics"):
        r.require_success()


def test_segment_adds_restart_points_and_leaves_the_residuals_unchanged():
    """``segment``: output points at least every ``segment`` seconds (the integrator restarts
    there); the measured values are the same to the integration tolerance."""
    from pbc_bond.fit import _grid
    e = Experiment("e", {}, 10.0, [Measurement("C.q", 0.3, 0.01, "delta")])
    assert _grid(e).tolist() == [0.0, 10.0]
    g = _grid(e, segment=3.0)
    assert g[0] == 0.0 and g[-1] == 10.0 and np.max(np.diff(g)) <= 3.0 + 1e-12
    m = _rlc()
    with pytest.raises(ParameterError, match="residual_function: 'R' is not a parameter"):
        residual_function(m, ["R"], [e])
    r0, _, _ = residual_function(m, ["R.r"], [e], rtol=1e-10, atol=1e-12)
    r1, _, _ = residual_function(m, ["R.r"], [e], rtol=1e-10, atol=1e-12, segment=0.5)
    assert float(r1([2.0])) == pytest.approx(float(r0([2.0])), rel=1e-6)


def test_an_integrator_failure_is_repeated_once_in_other_segments_and_recorded():
    """The least-squares oracle repeats a failed evaluation with its fallback (the same
    residuals integrated in other segments) and records it; a second failure is raised."""
    from pbc_bond.fit import _LeastSquaresOracle

    def failing(th):
        raise RuntimeError("CVode returned \"CV_ERR_FAILURE\"")

    r = lambda th: np.array([1.0, 2.0]) * th[0]
    rj = lambda th: (r(th), np.array([[1.0], [2.0]]))
    o = _LeastSquaresOracle(failing, failing, fallback=lambda: (r, rj))
    assert o.r(np.array([2.0])).tolist() == [2.0, 4.0]
    rr, J = o.rj(np.array([3.0]))
    assert rr.tolist() == [3.0, 6.0] and J.shape == (2, 1)
    assert len(o.repeated) == 2 and "CV_ERR_FAILURE" in o.repeated[0] and o.repeated[1].startswith("sensitivities")
    both = _LeastSquaresOracle(failing, failing, fallback=lambda: (failing, failing))
    with pytest.raises(RuntimeError):
        both.r(np.array([1.0]))
    with pytest.raises(RuntimeError):
        _LeastSquaresOracle(failing, failing).rj(np.array([1.0]))


def test_t_quantile_matches_scipy_without_importing_it_at_run_time():
    import subprocess
    import sys
    from scipy.stats import t

    from pbc_bond.fit import t_quantile
    for dof in (1, 2, 3, 5.5, 10, 30, 200, 1e5):
        for q in (0.6, 0.9, 0.975, 0.995, 0.9999, 0.025):
            assert t_quantile(q, dof) == pytest.approx(float(t.ppf(q, dof)), rel=1e-9, abs=1e-12)
    assert t_quantile(0.975, float("inf")) == pytest.approx(1.959963984540054, rel=1e-12)
    code = ("import sys; import pbc_bond.fit as f; f.t_quantile(0.975, 7); "
            "print('scipy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_a_fit_that_did_not_converge_has_no_statistics_and_says_why():
    m = _rlc()
    y = _data(m, {"R.r": 1.3}, 1e-3, 1)
    exps = [Experiment("step", {}, 10.0, [Measurement("C.q", y, 1e-3, "series", TS)])]
    r = fit(m, {"R.r": (5.0, 0.1, 10.0)}, exps, max_iter=1)
    assert not r.success
    assert r.std_error is None and r.ci95 is None and r.correlation is None
    assert "Maximum_Iterations" in r.statistics_note
    d = r.as_dict()
    assert d["ci95"] is None and d["std_error"] is None and "Maximum_Iterations" in d["statistics_note"]
    ok = fit(m, {"R.r": (2.0, 0.1, 10.0)}, exps, sigma_known=True, rtol=1e-9, atol=1e-11).require_success()
    assert ok.statistics_note is None and ok.ci95.shape == (1, 2)


def test_progress_callback_prints_reach_the_user_while_ipopt_log_is_captured(capsys):
    m = _rlc()
    y = _data(m, {"R.r": 1.3}, 1e-3, 2)
    exps = [Experiment("step", {}, 10.0, [Measurement("C.q", y, 1e-3, "series", TS)])]
    r = fit(m, {"R.r": (2.0, 0.1, 10.0)}, exps, sigma_known=True, rtol=1e-9, atol=1e-11,
            progress=lambda k, values, obj, ratio: print(f"iteration {k}: R = {values['R.r']:.4f}"))
    out = capsys.readouterr().out
    assert "iteration 0: R =" in out
    assert "EXIT" not in out and "EXIT" in r.log  # IPOPT's own log stays in FitResult.log


def test_max_wall_s_bounds_the_whole_fit():
    """Set-up, IPOPT and the covariance run all count; an integration running when the budget
    is spent is aborted.  A long experiment on a fine grid makes each evaluation slow (the fit
    takes longer than the budget on this machine).  What casadi builds in C++ (the integrator
    and its forward sensitivities, the fit's own Functions: ~0.3-0.8 s here) cannot be cut
    short: the integrators are cached on the Model, so a first fit builds them, and the time
    the C++ set-up of the timed fit takes (measured: a fit with a tiny budget returns right
    after it) is allowed on top of the 10 %."""
    import time
    m = _rlc()
    ts = np.linspace(0.01, 4000.0, 20000)
    exps = [Experiment("long", {}, 4000.0, [Measurement("C.q", np.full(ts.size, 0.5), 1e-3, "series", ts)])]
    spec = {"R.r": (5.0, 0.1, 10.0), "L.m": (1.0, 0.05, 5.0), "C.c": (0.5, 0.05, 5.0)}
    fit(m, spec, exps, rtol=1e-12, atol=1e-12, max_wall_s=3.0)  # builds the integrators (see above)
    t0 = time.perf_counter()
    tiny = fit(m, spec, exps, rtol=1e-12, atol=1e-12, max_wall_s=1e-3)
    setup = time.perf_counter() - t0
    assert "during set-up" in tiny.status and tiny.ci95 is None
    budget = 2.0
    t0 = time.perf_counter()
    r = fit(m, spec, exps, rtol=1e-12, atol=1e-12, max_wall_s=budget)
    wall = time.perf_counter() - t0
    assert wall <= 1.1 * budget + setup, (wall, setup)
    if not r.success:  # (a fast machine may finish the fit within the budget)
        assert "WallTime" in r.status and r.ci95 is None


def test_ctrl_c_during_a_fit_is_a_keyboard_interrupt():
    import os
    import signal
    import threading
    m = _rlc()
    ts = np.linspace(0.01, 400.0, 4000)
    exps = [Experiment("long", {}, 400.0, [Measurement("C.q", np.full(ts.size, 0.5), 1e-3, "series", ts)])]
    timer = threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            fit(m, {"R.r": (5.0, 0.1, 10.0), "L.m": (1.0, 0.05, 5.0)}, exps, rtol=1e-12, atol=1e-12, max_iter=1000)
    finally:
        timer.cancel()
