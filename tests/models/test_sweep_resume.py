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


def test_a_full_disk_mid_sweep_keeps_the_last_checkpoint_and_the_previous_results(tmp_path, capsys, monkeypatch):
    """The disk fills after a few checkpoint writes (the fourth fsync): the command stops with one line (exit 2), the
    checkpoint holds its last whole version, the previous --out file is untouched, no temporary
    file is left; with space again, --resume finishes with the uninterrupted points."""
    import os
    import pbc_bond.io as pio
    ckpt, out = tmp_path / "sweep.json", tmp_path / "points.csv"
    out.write_text("previous results\n")
    assert main(ARGS) == 0
    whole, _ = _points(capsys.readouterr().out)
    real, calls = os.fsync, []

    def filling(fd):
        calls.append(fd)
        if len(calls) > 3:
            raise OSError(28, "No space left on device")
        real(fd)

    monkeypatch.setattr(pio.os, "fsync", filling)
    assert main([*ARGS, "--resume", str(ckpt), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--resume" in err[0] and "No space left on device" in err[0]
    kept = len(json.loads(ckpt.read_text())["done"])  # a whole file, as last written
    assert 1 <= kept < 12 and out.read_text() == "previous results\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["points.csv", "sweep.json"]
    monkeypatch.setattr(pio.os, "fsync", real)
    assert main([*ARGS, "--resume", str(ckpt), "--out", str(out)]) == 0
    resumed, _ = _points(capsys.readouterr().out)
    assert np.array_equal(np.array(resumed), np.array(whole)) and out.read_text().startswith("# provenance")
