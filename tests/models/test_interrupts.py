"""Ctrl-C in the middle of a command: exit 130 with ``pbc-bond: interrupted`` within a couple of
seconds (the target is one; the test machine is shared), nothing written.

The signal is sent once the command has used some CPU time, its child processes' included (so
it lands in the computation, past the imports), not after a fixed delay; where a command reports
its progress on stderr, only after a given line (``fit`` and ``calibrate`` compile their model
first: casadi runs the compiler through ``system()``, which ignores SIGINT in the caller while it
waits, so a signal sent to the process alone would be lost there).  ``fit`` and
``calibrate`` spend it in single long casadi calls (an integration with forward sensitivities, a
batch of model evaluations), where no Python signal handler runs: the test makes sure these
stop too, their worker processes with them."""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time

import psutil
import pytest

CALIBRATE = ["calibrate", "--starts", "4", "--polish", "1", "--max-evals", "6", "--restart-evals", "4",
             "--checkpoint", "ck.json", "--out", "out.toml"]
COMMANDS = {
    "simulate": (["simulate", "--actuations", "40", "--plot", "out.png", "--json"], 4.0),
    "table33": (["table33", "--plot", "out.png", "--quiet"], 4.0),
    "run": (["run", "boost", "--param", "t_end=0.05", "--csv", "out.csv", "--json"], 2.5),
    "sweep": (["sweep", "pbc_prototype", "--param", "L2=0.06:0.14:40", "--out", "out.csv"], 3.0),
    "optimise": (["optimise", "pbc_lossless", "--design", "L2", "--json"], 4.0),
    "fit": (["fit", "--plot", "out.png"], 1.0),
    "calibrate": (CALIBRATE, 2.0),
    "calibrate --workers 2": ([*CALIBRATE, "--workers", "2"], 2.0),
}
#: the stderr line after which the CPU time is counted
READY = {"fit": "iteration  0:", "calibrate": "search:", "calibrate --workers 2": "search:"}
#: the checkpoint is written during the run by design (atomically): it may be there, whole
MAY_EXIST = {"ck.json"}


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_ctrl_c_stops_the_command_within_seconds_and_writes_nothing(name, tmp_path):
    argv, cpu_s = COMMANDS[name]
    proc = subprocess.Popen([sys.executable, "-m", "pbc_bond.cli", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    ps = psutil.Process(proc.pid)
    workers: list[psutil.Process] = []
    lines: list[str] = []
    if name in READY:  # wait for the line, then count the CPU time from there
        reader = threading.Thread(target=lambda: lines.extend(iter(proc.stderr.readline, "")), daemon=True)
        reader.start()
        while proc.poll() is None and not any(READY[name] in line for line in lines):
            time.sleep(0.05)
        t = ps.cpu_times()
        cpu_s += t.user + t.system + t.children_user + t.children_system
    while proc.poll() is None:
        try:
            workers = ps.children(recursive=True)
            t = ps.cpu_times()
            used = t.user + t.system + t.children_user + t.children_system
            used += sum(sum(w.cpu_times()[:2]) for w in workers)
        except psutil.Error:  # a child ended while it was being read
            continue
        if used >= cpu_s:
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the command ended before it could be interrupted"
    t0 = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    if name in READY:  # the reader thread has stderr
        proc.wait(timeout=120)
        waited = time.perf_counter() - t0
        proc.stdout.read()
        reader.join(5)
        err = "".join(lines)
    else:
        out, err = proc.communicate(timeout=120)
        waited = time.perf_counter() - t0
    print(f"{name}: exit {proc.returncode} {waited:.2f} s after SIGINT")
    assert proc.returncode == 130, err[-2000:]
    assert err.strip().splitlines()[-1] == "pbc-bond: interrupted" and "Traceback" not in err
    assert waited < 2.5, f"{name} took {waited:.2f} s to stop"
    left = {p.name for p in tmp_path.iterdir()}
    assert left <= MAY_EXIST, left  # no output, no temporary file
    for name_ in left:
        json.loads((tmp_path / name_).read_text())
    time.sleep(0.2)
    assert not [w for w in workers if w.is_running() and w.status() != psutil.STATUS_ZOMBIE], \
        "worker processes outlived the command"


def _integrate_with_sensitivities(p):
    import casadi as cs
    import numpy as np
    x, k = cs.MX.sym("x"), cs.MX.sym("k")
    F = cs.integrator("F", "cvodes", {"x": x, "p": k, "ode": -k * x * x}, 0.0, 3.0)
    xf = F(x0=1.0, p=k)["xf"]
    return np.array(cs.Function("g", [k], [xf, cs.jacobian(xf, k)])(p)[1])


def test_interruptible_gives_the_same_numbers_and_the_same_errors():
    """A call in the forked copy returns exactly what the call in-process returns, and raises
    what it raises (a RuntimeError keeps its message: callers' ``except RuntimeError`` hold)."""
    import numpy as np
    from pbc_bond.interrupt import interruptible, sigint_guard
    here = _integrate_with_sensitivities(0.7)
    with sigint_guard():
        there = interruptible(_integrate_with_sensitivities, 0.7)
        with pytest.raises(RuntimeError, match="no such thing"):
            interruptible(lambda: (_ for _ in ()).throw(RuntimeError("no such thing")))
    assert np.array_equal(here, there) and here.shape == (1, 1)


def test_a_sigint_stops_an_interruptible_call_at_once_and_ends_its_child():
    """The parent waits on a pipe (where Python handles the signal at once) and kills the child."""
    import os
    from pbc_bond.interrupt import interruptible, sigint_guard
    children: list[int] = []
    before = {c.pid for c in psutil.Process().children()}  # earlier tests' helpers (resource tracker, ...)
    t0 = time.perf_counter()

    def sigint_soon():
        time.sleep(0.5)
        children.extend(c.pid for c in psutil.Process().children() if c.pid not in before)
        os.kill(os.getpid(), signal.SIGINT)

    threading.Thread(target=sigint_soon, daemon=True).start()
    with pytest.raises(KeyboardInterrupt):
        with sigint_guard():
            interruptible(time.sleep, 30)
    assert time.perf_counter() - t0 < 2.5
    assert children and not any(psutil.pid_exists(pid) and psutil.Process(pid).status() != psutil.STATUS_ZOMBIE
                                for pid in children)


def test_a_guard_closed_unfinished_after_a_ctrl_c_closes_quietly():
    """A sigint_guard whose block was left by a Ctrl-C but never exited (its generator closed, as
    garbage collection does) ends without raising: the Ctrl-C has already reached the caller."""
    import os

    from pbc_bond.interrupt import sigint_guard
    gen = sigint_guard.__wrapped__()
    next(gen)  # inside the block, the guard's handler installed
    with pytest.raises(KeyboardInterrupt):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(1.0)  # the handler raises here
    try:
        gen.close()
    except KeyboardInterrupt:  # what it did before GeneratorExit was let through
        pytest.fail("closing the guard raised KeyboardInterrupt")
    assert signal.getsignal(signal.SIGINT) is not None
