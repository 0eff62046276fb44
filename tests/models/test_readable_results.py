"""Results a reader can read: one unit per column, numbers no longer than they need, element
series before bond-level ones, SUNDIALS' own lines kept off a successful run's stderr."""
import csv
import os
import re

import pytest

from pbc_bond.cli import main
from pbc_bond.native_log import native_stderr, show


def _table(path):
    return list(csv.reader(line for line in open(path) if not line.startswith("#")))


def _shortest(text: str) -> bool:
    """``text`` is the shortest decimal that reads back as its float (Python's ``repr`` is)."""
    return text == repr(float(text))


def test_buck_boost_csv_one_unit_per_header_and_short_numbers(tmp_path, capsys):
    path = tmp_path / "bb.csv"
    assert main(["run", "buck_boost", "--param", "t_end=0.2ms", "--csv", str(path)]) == 0
    rows = _table(path)
    head = rows[0]
    assert all(len(re.findall(r"\[[^\]]*\]", h)) == 1 for h in head), [h for h in head if h.count("[") != 1]
    assert not any(">" in h for h in head)  # bond-level variables only with --all-series
    assert head[:4] == ["t [s]", "L.p [Wb]", "C_sw.q [C]", "C_out.q [C]"]  # states first
    bad = [v for r in rows[1:] for v in r if not _shortest(v)]
    assert not bad, bad[:5]
    assert rows[4][0] == "3e-07"  # the time grid prints as the decimals it stands for
    assert main(["run", "buck_boost", "--param", "t_end=0.2ms", "--csv", str(path), "--all-series"]) == 0
    assert any(">" in h for h in _table(path)[0])


def test_sweep_csv_headers_carry_one_unit(tmp_path, capsys):
    out = tmp_path / "sweep.csv"
    assert main(["sweep", "pbc_lossless", "--param", "L1=0.2:0.3:2", "--param", "L2=30mm", "--out", str(out),
                 "--quiet"]) == 0
    head = _table(out)[0]
    assert "E_exhaust [J]" in head and "efficiency [%]" in head and "L1 [m]" in head
    assert all(h.count("[") == 1 for h in head)


def test_sundials_lines_are_kept_and_shown_only_on_request(capfd):
    line = b"[IDAS ERROR]  IDASolve\n  At t = 0.5, mxstep steps taken before reaching tout.\n"
    with native_stderr() as log:
        os.write(2, line + b"an unrelated line\n")
    assert len(log.lines) == 2 and "mxstep" in log.summary()
    err = capfd.readouterr().err
    assert "an unrelated line" in err and "mxstep" not in err
    show(True)
    try:
        with native_stderr():
            os.write(2, line)
    finally:
        show(False)
    assert "mxstep" in capfd.readouterr().err


def test_mc_progress_bar_is_labelled_mc(monkeypatch, capsys):
    from pbc_bond import executors
    labels = []
    original = executors.Progress.__init__

    def spy(self, total, quiet=False, after_s=2.0, label="sweep"):
        labels.append(label)
        original(self, total, quiet, after_s, label)
    monkeypatch.setattr(executors.Progress, "__init__", spy)
    assert main(["mc", "pbc_lossless", "--dist", "L1=normal(0.25,0.01)", "--samples", "2", "--quiet"]) == 0
    assert labels == ["mc"]


@pytest.mark.parametrize("text", ["0.04", "1.5e-05", "0.11986192442758235", "-12.0"])
def test_shortest_accepts_repr(text):
    assert _shortest(text)


def test_shortest_refuses_padding():
    assert not _shortest("0.040000000000000001") and not _shortest("1.50")


def test_concurrent_captures_leave_stderr_usable(capfd):
    import threading
    def work():
        for _ in range(20):
            with native_stderr():
                os.write(2, b"[CVODES WARNING] mxstep\n")
    threads = [threading.Thread(target=work) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    capfd.readouterr()
    os.write(2, b"still here\n")
    assert "still here" in capfd.readouterr().err


def test_a_failed_run_quotes_what_sundials_said(monkeypatch):
    import importlib
    sim = importlib.import_module("pbc_bond.simulate")  # (the package attribute is the function)
    from pbc_bond import BondGraph, SolverError, simulate
    from pbc_bond.components.generic import C, One, R, Se

    def failing(*args):
        os.write(2, b"[IDAS ERROR]  IDASolve\n  At t = 0.25, mxstep steps taken before reaching tout.\n")
        raise SolverError("idas failed between t=0.2 s and t=0.3 s")
    monkeypatch.setattr(sim, "_simulate", failing)
    g = BondGraph("rc").add(Se("V", e=1.0), R("R", r=1.0), C("C", c=1.0), One("j"))
    for a, b in (("V", "j"), ("j", "R"), ("j", "C")):
        g.connect(a, b)
    with pytest.raises(SolverError, match=r"idas failed .*\[SUNDIALS said \(2 lines\): At t = 0.25, mxstep"):
        simulate(g, 1.0)
