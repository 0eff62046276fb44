"""Sweeps on executors: serial, a process pool, a user's Executor and a dask LocalCluster give
the same values in grid order; failed points are recorded and do not stop the sweep."""
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pytest

from pbc_bond import ParameterError, simulate
from pbc_bond.sweep import sweep

from ._circuits import rc as _rc

R = np.array([1e-3, 1e3, 2e3, 1e-2, 5e3, 700.0, 1.0])
FAILS = [0, 3, 6]  # R <= 10 ohm needs > 200 steps at these tolerances (CV_TOO_MUCH_WORK)
KW = dict(max_num_steps=200, rtol=1e-10, atol=1e-12, quiet=True)


def _exact(r):
    return 1e-6 * (1 - np.exp(-1e-3 / (r * 1e-6)))


def _check(res):
    assert [i for i, _, _ in res.failed] == FAILS
    assert all("CV_TOO_MUCH_WORK" in e and p == {"R.r": R[i]} for i, p, e in res.failed)
    ok = res.ok
    assert np.all(np.isnan(res.values[~ok, 0]))
    assert np.allclose(res.values[ok, 0], _exact(R[ok]), rtol=1e-7)


@pytest.mark.parametrize("executor", [None, "serial", "processes"])
def test_failed_points_are_recorded_and_the_rest_keep_grid_order(executor):
    res = sweep(_rc(), {"R.r": R}, 1e-3, ["C.q"], executor=executor, workers=2, chunk_size=2, **KW)
    _check(res)
    assert res.mode == ("processes" if executor == "processes" else "thread")


def test_a_users_process_pool_and_trajectories_on_request():
    m = _rc()
    r = np.linspace(500, 2000, 9)
    with ProcessPoolExecutor(2) as pool:
        res = sweep(m, {"R.r": r}, 1e-3, ["C.q", "V.supplied"], executor=pool, chunk_size=4, trajectories=True,
                    n_out=5, rtol=1e-10, atol=1e-12, quiet=True)
    assert res.mode == "executor" and res.trajectories.shape == (9, 2, 5)
    sim = simulate(m, 1e-3, n_out=5, params={"R.r": r[4]}, rtol=1e-10, atol=1e-12)
    assert np.allclose(res.trajectories[4, 0], sim["C.q"], rtol=1e-7, atol=1e-15)
    assert np.allclose(res.values[:, 0], _exact(r), rtol=1e-7)
    df = res.dataframe()
    assert list(df.columns) == ["R.r", "C.q", "V.supplied", "error"] and df["error"].isna().all()


def test_thread_pools_and_unknown_executors_are_refused_by_name():
    m = _rc()
    with ThreadPoolExecutor(2) as pool, pytest.raises(ParameterError, match="ThreadPoolExecutor"):
        sweep(m, {"R.r": [1e3]}, 1e-3, ["C.q"], executor=pool)
    with pytest.raises(ParameterError, match="executor must be"):
        sweep(m, {"R.r": [1e3]}, 1e-3, ["C.q"], executor="gpu")


def test_a_dask_local_cluster_gives_the_same_values():
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl, \
            distributed.Client(cl) as client:
        res = sweep(_rc(), {"R.r": R}, 1e-3, ["C.q"], executor=client, chunk_size=2, **KW)
    assert res.mode == "dask" and res.workers == 2
    _check(res)


def test_progress_bar_goes_to_stderr_and_quiet_silences_it(capsys):
    from pbc_bond.executors import Progress
    bar = Progress(10, after_s=0.0)
    for _ in range(10):
        bar(1)
    bar.close()
    out = capsys.readouterr()
    assert out.out == "" and "sweep: 10/10 points" in out.err
    quiet = Progress(10, quiet=True, after_s=0.0)
    quiet(10)
    quiet.close()
    assert capsys.readouterr().err == ""
