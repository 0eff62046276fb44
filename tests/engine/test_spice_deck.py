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
                      max_step=v["period"] * min(v["duty"], 1 - v["duty"]) / 20, reltol=1e-6)
    # (the default reltol 1e-4 completes too but leaves the output 1.2 % of its range off)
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


# ------------------------------------------------------------------ a plain diode buck, aborted runs
def _buck():
    """A buck from the public API: switch in -> sw, diode 0 -> sw, L sw -> out, C || R at out."""
    from pbc_bond.components.electrical import Diode, Inductor, Switch, pwm
    c = Circuit("buck", switch_capacitance=10e-9)
    c.add(VoltageSource("V_in", 12.0), "in", "0")
    c.add(Switch("SW", pwm(20e-6, 0.4, 20e-9)), "in", "sw")
    c.add(Diode("D", width=1e-2), "0", "sw")
    c.add(Inductor("L", 100e-6), "sw", "out")
    c.add(Capacitor("C_out", 100e-6), "out", "0")
    c.add(Resistor("R_load", 10.0), "out", "0")
    return c


def test_diode_buck_completes_with_the_defaults_and_agrees_with_simulate(tmp_path):
    from pbc_bond.spice import run_ngspice
    c, T = _buck(), 2e-3
    r = simulate(c, T, n_out=2001, rtol=1e-9, atol=1e-11)
    sr = run_ngspice(netlist(c), T, T / 2000)  # every option at its default
    assert sr.t[-1] == pytest.approx(T)
    assert _dev(r.t, r.effort("C_out", "p"), sr.t, sr.effort("C_out", "p")) < 0.01
    assert _dev(r.t, r.flow("L", "p"), sr.t, sr.flow("L", "p")) < 0.01
    path = write_deck(c, tmp_path / "buck.cir", t_end=T)  # the deck alone, defaults too
    assert "tran 2e-06 0.002 0 2e-06 uic" in path.read_text()  # the PWM clock's step, not t_end/1000
    cols = _run_alone(path, tmp_path)
    assert cols["time"][-1] == pytest.approx(T)
    assert _dev(r.t, r.effort("C_out", "p"), cols["time"], cols["e_C_out_p"]) < 0.01


def test_an_aborted_transient_raises_with_ngspices_message_and_the_deck_exits_1(tmp_path):
    from pbc_bond.errors import SolverError
    from pbc_bond.spice import run_ngspice
    c, T = _buck(), 2e-3
    with pytest.raises(SolverError, match=r"Timestep too small.*before t_end = 0.002 s"):
        run_ngspice(netlist(c), T, T / 2000, reltol=1e-8)  # a tolerance the diode's turn-on cannot meet
    path = write_deck(c, tmp_path / "buck.cir", t_end=T, reltol=1e-8)
    proc = subprocess.run(["ngspice", "-b", str(path)], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 1
    assert "pbc-bond: transient stopped at t = " in proc.stdout
    assert not (tmp_path / "buck.data").exists()  # no partial traces


def test_transient_failure_reads_the_log_and_the_last_time():
    from pbc_bond.spice import transient_failure
    assert transient_failure("No. of Data Rows : 59\n", 1.0, 1.0) is None
    assert "timestep = 6.25e-18" in transient_failure(
        'doAnalyses: TRAN:  Timestep too small; time = 1.00866e-05, timestep = 6.25e-18: trouble with node "n1"\n'
        "tran simulation(s) aborted\n", 1.00866e-05, 0.01)
    assert "before t_end" in transient_failure("", 0.5, 1.0)  # silent, but short
    assert "no data" in transient_failure("", None, 1.0)


def test_spice_options_are_checked_by_name():
    from pbc_bond.spice import tran_options
    with pytest.raises(BondGraphError, match="reltol"):
        tran_options(reltol=0.0)
    with pytest.raises(BondGraphError, match="unknown SPICE option.*'reltoll'"):
        tran_options(reltoll=1e-3)
    assert "rshunt=1e+15" in tran_options(rshunt=1e15).card()
