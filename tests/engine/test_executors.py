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


def _kill_when_checkpointed(ckpt, pid: int, after: int = 2):
    """A started thread that SIGKILLs ``pid`` once the sweep's checkpoint holds ``after`` points;
    its ``killed`` list gets the number of points done at that moment."""
    import json
    import os
    import signal
    import threading
    import time
    killed: list[int] = []

    def watch():
        t0 = time.monotonic()
        while time.monotonic() - t0 < 120:
            try:
                done = len(json.loads(ckpt.read_text())["done"])
                if done >= after:
                    os.kill(pid, signal.SIGKILL)
                    killed.append(done)
                    return
            except (FileNotFoundError, ValueError):
                pass
            time.sleep(0.01)

    thread = threading.Thread(target=watch)
    thread.killed = killed
    thread.start()
    return thread


def test_a_dask_worker_killed_mid_sweep_the_sweep_completes_with_the_same_values(tmp_path):
    """SIGKILL of one worker process once the checkpoint shows finished points: dask reschedules
    its tasks and the sweep ends with the serial values (or, had the tasks been given up, would
    list exactly the lost points)."""
    import json
    import os
    distributed = pytest.importorskip("dask.distributed")
    m = _rc()
    r = np.linspace(500, 2000, 16)
    kw = dict(rtol=1e-12, atol=1e-14, max_step=2e-8, quiet=True)  # ~0.1 s a point: the kill lands mid-sweep
    serial = sweep(m, {"R.r": r}, 1e-3, ["C.q"], executor=None, **kw)
    ckpt = tmp_path / "ck.json"
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl, \
            distributed.Client(cl) as client:
        pids = sorted(client.run(os.getpid).values())
        watcher = _kill_when_checkpointed(ckpt, pids[0])
        res = sweep(m, {"R.r": r}, 1e-3, ["C.q"], executor=client, chunk_size=1, checkpoint=ckpt, **kw)
        watcher.join()
    assert watcher.killed and watcher.killed[0] < 12, f"no worker was killed mid-sweep ({watcher.killed})"
    lost = [i for i, _, e in res.failed if e.startswith("lost:")]
    assert [i for i, _, _ in res.failed] == lost  # nothing else failed
    ok = res.ok
    assert np.array_equal(res.values[ok], serial.values[ok])
    assert not lost, f"dask gave up on points {lost}"
    assert len(json.loads(ckpt.read_text())["done"]) == 16


def test_a_broken_process_pool_reports_exactly_the_points_it_lost(tmp_path):
    """A process pool does not survive a killed worker: the points of the chunks it had not
    returned are listed as lost, every other point keeps its value, and a resume runs only them."""
    import json
    import multiprocessing as mp
    import os
    m = _rc()
    r = np.linspace(500, 2000, 16)
    kw = dict(rtol=1e-12, atol=1e-14, max_step=2e-8, quiet=True)
    serial = sweep(m, {"R.r": r}, 1e-3, ["C.q"], executor=None, **kw)
    ckpt = tmp_path / "ck.json"
    with ProcessPoolExecutor(2, mp_context=mp.get_context("fork")) as pool:
        pool.submit(os.getpid).result()
        victim = next(iter(pool._processes))
        watcher = _kill_when_checkpointed(ckpt, victim)
        res = sweep(m, {"R.r": r}, 1e-3, ["C.q"], executor=pool, chunk_size=1, checkpoint=ckpt, **kw)
        watcher.join()
    assert watcher.killed and watcher.killed[0] < 12, f"no worker was killed mid-sweep ({watcher.killed})"
    lost = [i for i, _, e in res.failed if e.startswith("lost:")]
    assert lost and [i for i, _, _ in res.failed] == lost
    ok = res.ok
    assert ok.sum() + len(lost) == 16
    assert np.array_equal(res.values[ok], serial.values[ok]) and np.all(np.isnan(res.values[lost]))
    assert sorted(int(k) for k in json.loads(ckpt.read_text())["done"]) == list(np.flatnonzero(ok))
    again = sweep(m, {"R.r": r}, 1e-3, ["C.q"], executor=None, checkpoint=ckpt, **kw)  # only the lost ones run
    assert again.failed == [] and np.array_equal(again.values, serial.values)
