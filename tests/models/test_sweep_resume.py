"""``pbc-bond sweep ... --resume CHECKPOINT``: a sweep killed with SIGKILL mid-way and restarted
from its checkpoint ends with the same points as an uninterrupted one."""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from pbc_bond.cli import main

ARGS = ["sweep", "pbc_lossless", "--param", "L2=0.05:0.15:12", "--json", "--quiet"]


def _points(text):
    d = json.loads(text)
    return [[p[k] for k in sorted(p)] for p in d["points"]], d


def test_sigkill_then_resume_gives_the_uninterrupted_result(tmp_path, capsys):
    assert main(ARGS) == 0
    whole, _ = _points(capsys.readouterr().out)
    ckpt = tmp_path / "sweep.json"
    proc = subprocess.Popen([sys.executable, "-m", "pbc_bond.cli", *ARGS, "--resume", str(ckpt)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=tmp_path)
    done = 0
    t0 = time.monotonic()
    while proc.poll() is None and time.monotonic() - t0 < 300:
        try:
            done = len(json.loads(ckpt.read_text())["done"])  # an atomic rewrite: never half a file
        except FileNotFoundError:
            pass
        if done >= 4:
            proc.send_signal(signal.SIGKILL)
            break
        time.sleep(0.02)
    proc.wait(timeout=60)
    assert proc.returncode == -signal.SIGKILL, "the sweep finished before it could be killed"
    kept = json.loads(ckpt.read_text())
    assert 4 <= len(kept["done"]) < 12
    assert [p.name for p in tmp_path.iterdir()] == ["sweep.json"]  # no temporary file left
    assert main([*ARGS, "--resume", str(ckpt)]) == 0
    resumed, d = _points(capsys.readouterr().out)
    assert np.array_equal(np.array(resumed), np.array(whole))  # bit for bit, point for point
    assert d["failed"] == [] and len(json.loads(ckpt.read_text())["done"]) == 12


def test_a_checkpoint_of_another_sweep_is_refused(tmp_path, capsys):
    ckpt = tmp_path / "sweep.json"
    assert main(["sweep", "pbc_lossless", "--param", "L2=0.05:0.15:2", "--quiet", "--resume", str(ckpt)]) == 0
    capsys.readouterr()
    assert main(["sweep", "pbc_lossless", "--param", "L2=0.05:0.15:3", "--quiet", "--resume", str(ckpt)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("pbc-bond: error: --resume") and "another sweep" in err
    (tmp_path / "junk.json").write_text("{")
    assert main(["sweep", "pbc_lossless", "--param", "L2=0.05:0.15:2", "--quiet", "--resume",
                 str(tmp_path / "junk.json")]) == 2
