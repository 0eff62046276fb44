"""Global fitting: Latin-hypercube starts screened on worker processes, IPOPT or Nelder-Mead
polish, every local optimum reported; identifiability profiles.  The rugged test problem is an
LC ring-up whose frequency 1/sqrt(LC) is fitted from 30 s of samples: the objective in L has
a local minimum every few tenths, and IPOPT from L = 4 stops in one of them."""
import time

import numpy as np
import pytest

from pbc_bond import ParameterError
from pbc_bond.fit import Experiment, Measurement, fit
from pbc_bond.fit.multistart import latin_hypercube, nelder_mead, profile

from ._circuits import lc as _lc

TS = np.linspace(0.25, 30.0, 120)
KW = dict(rtol=1e-9, atol=1e-10)


def _ring(noise=0.0, seed=0):
    y = 1 - np.cos(TS) + np.random.default_rng(seed).normal(0, noise, TS.size)  # L = C = 1
    return [Experiment("ring", {}, 30.0, [Measurement("C.q", y, 0.01, "series", TS)])]


def test_latin_hypercube_fills_every_stratum_inside_the_bounds():
    lo, hi = np.array([0.0, -2.0]), np.array([1.0, 2.0])
    X = latin_hypercube(10, lo, hi, seed=3)
    assert X.shape == (10, 2) and np.all(X >= lo) and np.all(X <= hi)
    for j in range(2):
        strata = np.floor((X[:, j] - lo[j]) / (hi[j] - lo[j]) * 10).astype(int)
        assert sorted(strata) == list(range(10))
    assert np.array_equal(X, latin_hypercube(10, lo, hi, seed=3))


def test_nelder_mead_finds_the_minimum_of_a_kinked_function_in_the_box():
    f = lambda x: abs(x[0] - 0.3) + 2 * abs(x[1] + 0.2) + 0.02 * np.floor(8 * abs(x[0] - 0.3))  # kinks, jumps
    x, fx, n, why = nelder_mead(f, np.array([0.9, 0.9]), np.array([0.0, -1.0]), np.array([1.0, 1.0]), 400)
    assert why == "converged" and n <= 400
    assert x == pytest.approx([0.3, -0.2], abs=1e-4) and fx == pytest.approx(0.0, abs=1e-4)


def test_multistart_finds_the_global_optimum_that_a_single_start_misses():
    # noisy data: the residuals of noiseless data are integration error, which the diagnostics
    # rightly flag as autocorrelated (a systematic misfit), so such a fit is no success
    m, exps = _lc(), _ring(noise=0.01, seed=2)
    spec = {"L.m": (4.0, 0.2, 5.0)}
    single = fit(m, spec, exps, **KW)
    assert single.objective > 1e3 and abs(single.estimate[0] - 1.0) > 0.5  # a local minimum
    t0 = time.perf_counter()
    g = fit(m, spec, exps, strategy="multistart", starts=12, workers=2, max_wall_s=120, **KW)
    assert time.perf_counter() - t0 < 120
    assert g.success and g.ci95[0, 0] < 1.0 < g.ci95[0, 1] and g.std_error[0] < 1e-3
    objs = [o.objective for o in g.local_optima]
    assert len(objs) >= 2 and objs == sorted(objs) and objs[0] == pytest.approx(g.objective)
    assert g.local_optima[0].method == "ipopt"
    assert len(g.starts_objective) == 13 and g.as_dict()["local_optima"][0]["estimate"]["L.m"] == g.estimate[0]


def test_multistart_is_bounded_by_its_wall_time():
    """20 polishes would take far longer than the budget; the run stops within it, give or take
    one local fit's set-up in casadi's C++ (which cannot be cut short: allowed on top)."""
    m, exps = _lc(), _ring()
    spec = {"L.m": (4.0, 0.2, 5.0), "C.c": (0.5, 0.2, 5.0)}
    t0 = time.perf_counter()
    fit(m, spec, exps, max_iter=1, **KW)
    one_fit = time.perf_counter() - t0
    t0 = time.perf_counter()
    g = fit(m, spec, exps, strategy="multistart", starts=200, workers=2, max_wall_s=3.0, polish=20, **KW)
    wall = time.perf_counter() - t0
    assert wall <= 3.0 * 1.1 + one_fit, (wall, one_fit)
    assert len(g.local_optima) < 20


def test_profile_and_correlation_show_what_the_data_determine():
    m, exps = _lc(), _ring(noise=0.01, seed=1)
    spec = {"L.m": (1.1, 0.5, 2.0), "C.c": (0.9, 0.5, 2.0)}
    r = fit(m, spec, exps, sigma_known=True, **KW).require_success()
    assert r.correlation.shape == (2, 2) and abs(r.correlation[0, 1]) < 1
    L = np.array([0.9, 0.97, 1.0, 1.03, 1.1])
    prof = profile(m, spec, exps, "L.m", L, sigma_known=True, **KW)
    assert np.all(np.isfinite(prof)) and int(np.argmin(prof)) == 2
    assert prof[0] > r.objective and prof[-1] > r.objective
    with pytest.raises(ParameterError, match="'R.r' is not among the estimated"):
        profile(m, spec, exps, "R.r", [1.0])
