"""Ctrl-C in the middle of a command: exit 130 with ``pbc-bond: interrupted`` within a couple of
seconds (the target is one; the test machine is shared), nothing written.

The signal is sent once the command has used some CPU time (so it lands in the computation,
past the imports), not after a fixed delay."""
from __future__ import annotations

import signal
import subprocess
import sys
import time

import psutil
import pytest

COMMANDS = {
    "simulate": (["simulate", "--actuations", "40", "--plot", "out.png", "--json"], 4.0),
    "table33": (["table33", "--plot", "out.png", "--quiet"], 4.0),
    "run": (["run", "pbc_prototype", "--param", "t_end=2", "--csv", "out.csv", "--json"], 1.8),
    "sweep": (["sweep", "pbc_prototype", "--param", "L2=0.06:0.14:40", "--out", "out.csv"], 3.0),
    "optimise": (["optimise", "pbc_lossless", "--design", "L2", "--json"], 4.0),
}


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_ctrl_c_stops_the_command_within_seconds_and_writes_nothing(name, tmp_path):
    argv, cpu_s = COMMANDS[name]
    proc = subprocess.Popen([sys.executable, "-m", "pbc_bond.cli", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    ps = psutil.Process(proc.pid)
    while proc.poll() is None:
        t = ps.cpu_times()
        if t.user + t.system >= cpu_s:
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the command ended before it could be interrupted"
    t0 = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    waited = time.perf_counter() - t0
    assert proc.returncode == 130, err[-2000:]
    assert err.strip().splitlines()[-1] == "pbc-bond: interrupted" and "Traceback" not in err
    assert waited < 2.5, f"{name} took {waited:.2f} s to stop"
    assert list(tmp_path.iterdir()) == []  # no output, no temporary file
