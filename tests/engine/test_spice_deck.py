"""Standalone SPICE decks: ``ngspice -b DECK`` runs them alone and writes the traces."""
from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest

from pbc_bond import BondGraphError, simulate
from pbc_bond.components.electrical import Capacitor, Circuit, Resistor, VoltageSource
from pbc_bond.errors import OutputPathError
from pbc_bond.spice import netlist, write_deck

pytestmark = pytest.mark.skipif(shutil.which("ngspice") is None, reason="ngspice is not installed")


def _run_alone(deck_path, cwd):
    """Run the deck with nothing but ngspice, from ``cwd``; return {column: array}."""
    proc = subprocess.run(["ngspice", "-b", str(deck_path)], cwd=cwd, capture_output=True, text=True,
                          timeout=600)
    data = cwd / f"{deck_path.stem}.data"
    assert data.exists(), proc.stdout[-2000:] + proc.stderr[-2000:]
    with open(data) as fh:
        header = fh.readline().split()
    values = np.loadtxt(data, skiprows=1, ndmin=2)
    return {h: values[:, i] for i, h in enumerate(header)}


def _dev(t, ours, st, theirs):
    return np.max(np.abs(np.interp(t, st, theirs) - ours)) / np.ptp(ours)


def test_rc_deck_runs_alone_and_matches(tmp_path):
    c = Circuit("rc")
    c.place(VoltageSource("V1", 1.0), "in", "0")
    c.place(Resistor("R1", 1e3), "in", "out")
    c.place(Capacitor("C1", 1e-6, v0=0.2), "out", "0")
    path = write_deck(c, tmp_path / "rc.cir", t_end=5e-3)
    text = path.read_text()
    assert ".control" in text and ".endc" in text and text.rstrip().endswith(".end")
    assert "wrdata rc.data" in text and "tran " in text
    cols = _run_alone(path, tmp_path)
    r = simulate(c, 5e-3, n_out=501, rtol=1e-10, atol=1e-12)
    assert cols["time"][-1] == pytest.approx(5e-3)
    assert _dev(r.t, r["C1.v"], cols["time"], cols["e_C1_p"]) < 0.01
    assert _dev(r.t, r["C1.i"], cols["time"], cols["f_C1_p"]) < 0.01


def test_boost_converter_deck_runs_alone(tmp_path):
    from pbc_bond.models import boost_converter as bc
    run = bc.run()
    v = run.graph.meta
    T = float(run.t[-1])
    path = write_deck(run.graph, tmp_path / "boost.cir", t_end=T, t_step=T / 4000,
                      max_step=v["period"] * min(v["duty"], 1 - v["duty"]) / 20)
    assert f"tran {T / 4000:.6g} {T:.6g}" in path.read_text()
    cols = _run_alone(path, tmp_path)
    assert cols["time"][-1] == pytest.approx(T)
    assert _dev(run.t, run.v_out, cols["time"], cols["e_C_load_p"]) < 0.01
    assert _dev(run.t, run.i_L, cols["time"], cols["f_L_p"]) < 0.01


def test_lossless_pbc_analogue_deck_runs_alone(tmp_path):
    from pbc_bond.models import pbc_lossless as pl
    g = pl.electrical_analogue()
    T = 0.025
    path = write_deck(g, tmp_path / "pbc.cir", t_end=T, t_step=T / 2000, max_step=1e-6, reltol=1e-5,
                      rshunt=1e15, abstol=1e-15)
    cols = _run_alone(path, tmp_path)
    r = simulate(g, T, n_out=2001, rtol=1e-10, atol=1e-10)
    assert cols["time"][-1] == pytest.approx(T)
    assert _dev(r.t, r.effort("cell.V2.C", "p"), cols["time"], cols["e_cell_V2_C_p"]) < 0.01
    assert _dev(r.t, r.flow("cell.ball", "p"), cols["time"], cols["f_cell_ball_p"]) < 0.01


def test_deck_refuses_bad_paths_and_a_missing_time_span(tmp_path):
    c = Circuit("rc")
    c.place(VoltageSource("V1", 1.0), "in", "0")
    c.place(Resistor("R1", 1e3), "in", "0")
    with pytest.raises(OutputPathError, match="--netlist .*does not exist"):
        write_deck(c, tmp_path / "no" / "rc.cir", t_end=1.0)
    with pytest.raises(OutputPathError, match="--netlist .*\\.cir"):
        write_deck(c, tmp_path / "rc.png", t_end=1.0)
    with pytest.raises(BondGraphError, match="t_end"):
        write_deck(c, tmp_path / "rc.cir", t_end=float("nan"))
    with pytest.raises(BondGraphError, match="t_end"):
        write_deck(netlist(c), tmp_path / "rc.cir", t_end=-1.0)
    assert list(tmp_path.iterdir()) == []
