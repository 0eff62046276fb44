"""The catalogue's commands end to end: params, run --csv/--params-file, export, analogue --netlist,
sweep (serial, processes, dask) and mc."""
from __future__ import annotations

import csv
import json
import subprocess

import numpy as np
import pytest

from pbc_bond.cli import main


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def _csv(path):
    rows = [r for r in csv.reader(open(path)) if r and not r[0].startswith("#")]
    return rows[0], np.array(rows[1:], float)


def test_params_lists_name_value_unit_bounds_doc(capsys):
    d = _json(capsys, ["params", "pbc_prototype", "--json"])
    p = {r["name"]: r for r in d["parameters"]}
    assert p["L2"]["unit"] == "m" and p["L2"]["value"] == pytest.approx(0.09144) and p["L2"]["doc"]
    assert p["body"]["choices"] == ["ball", "slug"]
    assert p["p_tank0"]["value"] == p["p_supply"]["value"]  # a default that follows p_supply


def test_run_csv_header_and_provenance(tmp_path, capsys):
    path = tmp_path / "cuk.csv"
    d = _json(capsys, ["run", "cuk", "--param", "t_end=1ms", "--csv", str(path), "--json"])
    assert d["provenance"]["parameters"]["t_end"] == pytest.approx(1e-3)
    head, data = _csv(path)
    assert head[0] == "t [s]" and "C_out.v [V]" in head and "v(out) [V]" in head
    assert data[-1, 0] == pytest.approx(1e-3)
    first = open(path).readline()
    assert first.startswith("# provenance: ") and json.loads(first[len("# provenance: "):])["model"] == "cuk"


def test_params_file_in_the_parameter_file_format(tmp_path, capsys):
    f = tmp_path / "mine.toml"
    f.write_text('[geometry]\nL2 = { value = 120, unit = "mm", doc = "longer tube" }\n'
                 'p_supply = { value = 70, unit = "psig" }\nbody = "slug"\n')
    d = _json(capsys, ["run", "pbc_prototype", "--params-file", str(f), "--param", "t_end=0.05", "--json"])
    par = d["provenance"]["parameters"]
    assert par["L2"] == pytest.approx(0.12) and par["body"] == "slug"
    assert par["p_supply"] == pytest.approx((70 + 14.7) * 6894.75729) and par["p_tank0"] == par["p_supply"]


def test_analogue_netlist_is_a_deck_ngspice_runs_alone(tmp_path, capsys):
    deck = tmp_path / "pbc.cir"
    assert main(["analogue", "pbc_lossless", "--to", "electrical", "--netlist", str(deck)]) == 0
    out = subprocess.run(["ngspice", "-b", deck.name], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout[-2000:]
    data = np.loadtxt(tmp_path / "pbc.data", skiprows=1)
    assert data[-1, 0] == pytest.approx(0.025, rel=1e-3)
    assert np.ptp(data[:, 1]) > 0  # the ball's effort moved


def test_export_fmu_runs_in_fmpy_and_agrees_with_run_csv(tmp_path, capsys):
    fmpy = pytest.importorskip("fmpy")
    fmu, table = tmp_path / "lossless.fmu", tmp_path / "lossless.csv"
    assert main(["export", "pbc_lossless", "--fmu", str(fmu), "--output-interval", "6.25e-5"]) == 0
    assert fmpy.validation.validate_fmu(str(fmu)) == []
    assert main(["run", "pbc_lossless", "--csv", str(table)]) == 0
    head, data = _csv(table)
    names = [h.rsplit(" [", 1)[0] for h in head]
    outputs = [v.name for v in fmpy.read_model_description(str(fmu)).modelVariables if v.causality == "output"]
    shared = [n for n in ("cell.ball.z", "cell.V1.p", "cell.V2.p", "cv.orifice.H_passed", "cell.ball.E") if n in outputs]
    assert len(shared) >= 4
    res = fmpy.simulate_fmu(str(fmu), output=shared, output_interval=6.25e-5)
    assert res["time"][-1] == pytest.approx(data[-1, 0])
    for n in shared:
        col = data[:, names.index(n)]
        assert res[n][-1] == pytest.approx(col[-1], rel=1e-3, abs=1e-3 * np.max(np.abs(col))), n


def test_sweep_processes_and_serial_give_the_same_points(capsys):
    argv = ["sweep", "pbc_lossless", "--param", "L1=0.2:0.3:3", "--param", "L2=30mm", "--json"]
    one = _json(capsys, argv + ["--workers", "1"])
    two = _json(capsys, argv + ["--workers", "2"])
    assert one["points"] == two["points"] and len(one["points"]) == 3 and two["workers"] == 2
    assert one["outputs"] == ["E_exhaust_J", "E_reclaimed_J", "efficiency_pct"] and one["failed"] == []
    assert {"points", "wall_s", "workers", "failed", "outputs", "provenance"} <= set(one)


def test_sweep_on_a_dask_local_cluster(capsys):
    distributed = pytest.importorskip("dask.distributed")
    argv = ["sweep", "pbc_lossless", "--param", "L2=0.025:0.035:3", "--json"]
    serial = _json(capsys, argv)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as lc:
        on_dask = _json(capsys, argv + ["--dask", lc.scheduler_address])
    assert on_dask["points"] == serial["points"] and on_dask["executor"] == "dask"


def test_mc_is_reproducible_with_its_seed(capsys):
    argv = ["mc", "pbc_lossless", "--dist", "L2=normal(30mm,2mm)", "--samples", "6", "--seed", "3", "--json"]
    a, b = _json(capsys, argv), _json(capsys, argv)
    assert a["points"] == b["points"]
    s = a["statistics"]["E_reclaimed_J"]
    assert s["n"] == 6 and s["p5"] <= s["p50"] <= s["p95"] and sum(s["histogram"]["counts"]) == 6
    other = _json(capsys, argv[:-3] + ["--seed", "4", "--json"])
    assert other["points"] != a["points"]


@pytest.mark.parametrize("argv,named", [
    (["sweep", "boost", "--param", "duty=0.1:0.5:3"], "runs one point at a time"),
    (["sweep", "pbc_prototype", "--param", "body=ball:slug:2"], "'body' is an option"),
    (["sweep", "pbc_lossless", "--param", "L1=0.2:0.3"], "START:STOP:N"),
    (["sweep", "pbc_lossless", "--param", "L1=0.2:0.3:x"], "START:STOP:N"),
    (["sweep", "pbc_lossless", "--param", "L1=0.2:5:3"], "allowed range"),
    (["sweep", "pbc_lossless"], "at least one --param"),
    (["sweep", "pbc_lossless", "--param", "L1=0.2:0.3:2", "--workers", "0"], "--workers"),
    (["sweep", "pbc_lossless", "--param", "L1=0.2:0.3:2", "--out", "/nonexistent/x.csv"], "does not exist"),
    (["mc", "pbc_lossless", "--dist", "L2=gauss(1,2)"], "normal(MEAN,SD)"),
    (["mc", "pbc_lossless", "--dist", "L2=normal(30mm,-1mm)"], "standard deviation"),
    (["mc", "pbc_lossless", "--dist", "L2=uniform(40mm,30mm)"], "LO < HI"),
    (["mc", "pbc_lossless", "--dist", "geometry=normal(1,1)"], "option"),
    (["mc", "pbc_lossless"], "at least one --dist"),
    (["mc", "pbc_lossless", "--dist", "L2=normal(30mm,1mm)", "--samples", "0"], "--samples"),
    (["export", "pbc_lossless", "--fmu", "/nonexistent/x.fmu"], "does not exist"),
    (["export", "pbc_lossless", "--fmu", "x.zip"], "unsupported file type"),
])
def test_study_and_export_slips_are_named(argv, named, capsys):
    try:
        rc = main(argv)
    except SystemExit as exc:
        rc = exc.code
    err = capsys.readouterr().err
    assert rc == 2 and named in err and "Traceback" not in err, err


def test_table33_json_carries_provenance(tmp_path, capsys):
    d = _json(capsys, ["table33", "--json", "--quiet", "--plot", str(tmp_path / "t.png")])
    assert {"pbc_bond", "casadi", "python", "model", "parameters"} <= set(d["provenance"])
    assert len(d["rows"]) == 12


def test_ctrl_c_is_interrupted_exit_130_and_writes_nothing(tmp_path):
    """SIGINT once the command is computing (its progress line for the third of 100 events)."""
    import signal
    import sys
    plot = tmp_path / "t.png"
    proc = subprocess.Popen([sys.executable, "-m", "pbc_bond.cli", "simulate", "--actuations", "100",
                             "--plot", str(plot)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    seen = []
    for line in proc.stderr:  # "  actuation k/100: ..." per event
        seen.append(line)
        if "actuation 3/100" in line:
            proc.send_signal(signal.SIGINT)
            break
    out, err = proc.communicate(timeout=120)
    err = "".join(seen) + err
    assert proc.returncode == 130, err
    assert "pbc-bond: interrupted" in err and "Traceback" not in err
    assert not plot.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".t.png")]
