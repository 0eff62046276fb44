"""A user's own model file is a first-class model: every model command takes FILE.py:FUNCTION."""
import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from pbc_bond.cli import main
from pbc_bond.registry import catalog

RC = textwrap.dedent('''
    """An RC charging circuit."""
    from pbc_bond.components.electrical import Capacitor, Circuit, Resistor, VoltageSource


    def build():
        """RC charging from 5 V (tau = R C = 1 ms)."""
        g = Circuit("rc")
        g.add(VoltageSource("V", 5.0), "in", "0")
        g.add(Resistor("R", 1e3), "in", "out")
        g.add(Capacitor("C", 1e-6), "out", "0")
        g.meta["t_end"] = 5e-3
        return g


    def not_a_model():
        return 42
''')


@pytest.fixture
def rc_file(tmp_path):
    path = tmp_path / "rc_model.py"
    path.write_text(RC)
    return f"{path}:build"


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def _charge(r, c=1e-6, v=5.0, t=5e-3):
    return c * v * (1 - math.exp(-t / (r * c)))


def test_params_lists_the_graph_parameters_with_units_and_bounds(rc_file, capsys):
    d = _json(capsys, ["params", rc_file, "--json"])
    p = {r["name"]: r for r in d["parameters"]}
    assert p["R.r"]["value"] == 1e3 and p["R.r"]["unit"] == "ohm" and p["R.r"]["bounds"] == [0.0, None]
    assert p["C.c"]["open_bounds"] == [True, False] and p["t_end"]["value"] == 5e-3
    assert main(["params", rc_file]) == 0
    assert "R.r" in capsys.readouterr().out


def test_run_csv_is_the_simulation_and_shows_element_series_first(rc_file, tmp_path, capsys):
    out = tmp_path / "rc.csv"
    d = _json(capsys, ["run", rc_file, "--param", "R.r=2kohm", "--csv", str(out), "--json"])
    assert d["C.q"] == pytest.approx(_charge(2e3), rel=1e-6)
    head = [line for line in out.read_text().splitlines() if not line.startswith("#")][0].split(",")
    assert head[:2] == ["t [s]", "C.q [C]"] and not any(">" in h for h in head)
    assert main(["run", rc_file, "--csv", str(out), "--all-series"]) == 0
    assert any(">" in h for h in out.read_text().splitlines()[1].split(","))


def test_sweep_varies_an_element_parameter_without_recompiling(rc_file, capsys):
    d = _json(capsys, ["sweep", rc_file, "--param", "R.r=100:1000:4", "--json"])
    assert [p["R.r"] for p in d["points"]] == [100.0, 400.0, 700.0, 1000.0]
    for p in d["points"]:
        assert p["C.q"] == pytest.approx(_charge(p["R.r"]), rel=1e-6)
    assert d["failed"] == [] and d["provenance"]["model"] == rc_file


def test_mc_and_optimise_run_on_a_model_file(rc_file, capsys):
    d = _json(capsys, ["mc", rc_file, "--dist", "R.r=normal(1000,100)", "--samples", "6", "--json"])
    assert d["statistics"]["C.q"]["n"] == 6
    d = _json(capsys, ["optimise", rc_file, "--design", "R.r=500:3000", "--objective", "C.q", "--minimise",
                       "--starts", "2", "--workers", "1", "--json"])
    assert d["design"]["R.r"] == pytest.approx(3000, rel=1e-3) and "R.r" in d["on_bound"]


def test_export_draw_and_analogue_take_a_model_file(rc_file, tmp_path, capsys):
    fmpy = pytest.importorskip("fmpy")
    fmu = tmp_path / "rc.fmu"
    assert main(["export", rc_file, "--fmu", str(fmu)]) == 0
    out = capsys.readouterr().out
    assert "at rtol 1e-09" in out and "000000" not in out
    res = fmpy.simulate_fmu(str(fmu), output=["C.q"])  # the importer's defaults
    assert res["C.q"][-1] == pytest.approx(_charge(1e3), rel=1e-4)
    assert main(["draw", rc_file, "--out", str(tmp_path / "rc.png")]) == 0
    assert main(["analogue", rc_file, "--netlist", str(tmp_path / "rc.cir")]) == 0
    assert (tmp_path / "rc.png").stat().st_size > 0 and "R" in (tmp_path / "rc.cir").read_text()


@pytest.mark.parametrize("suffix, message", [
    (":nope", "defines no 'nope'; its functions: build, not_a_model"),
    (":not_a_model", "returned a int; a model function returns a BondGraph"),
])
def test_a_bad_reference_is_one_line_naming_it(rc_file, suffix, message, capsys):
    ref = rc_file.rsplit(":", 1)[0] + suffix
    assert main(["run", ref]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_a_missing_file_and_a_command_that_does_not_apply(tmp_path, capsys):
    assert main(["run", f"{tmp_path / 'none.py'}:build"]) == 2
    assert "no file" in capsys.readouterr().err
    assert main(["sweep", "boost", "--param", "duty=0.2:0.4:2"]) == 2
    err = capsys.readouterr().err
    assert "runs one point at a time" in err and "`sweep` does not apply" in err and len(err.splitlines()) == 1


def test_list_models_says_which_commands_each_model_supports(capsys):
    d = _json(capsys, ["list-models", "--json"])
    by = {m["name"]: m["commands"] for m in d["models"]}
    assert "sweep" in by["pbc_lossless"] and "sweep" not in by["boost"] and "export" in by["boost"]
    assert "fit" in by["pbc_lossless"] and "fit" not in by["boost"]


def test_an_entry_point_registers_a_model(tmp_path):
    (tmp_path / "rc_plugin.py").write_text(RC)
    dist = tmp_path / "rc_plugin-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: rc-plugin\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[pbc_bond.models]\nrc_plugin = rc_plugin:build\nbroken = rc_plugin:nope\n")
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    exe = Path(sys.executable).with_name("pbc-bond")
    ls = subprocess.run([str(exe), "list-models", "--json"], capture_output=True, text=True, env=env, timeout=300)
    d = json.loads(ls.stdout)
    assert "rc_plugin" in [m["name"] for m in d["models"]] and "broken" in d["broken"]
    run = subprocess.run([str(exe), "run", "rc_plugin", "--json"], capture_output=True, text=True, env=env, timeout=300)
    assert run.returncode == 0, run.stderr
    assert json.loads(run.stdout)["C.q"] == pytest.approx(_charge(1e3), rel=1e-6)
    bad = subprocess.run([str(exe), "run", "broken"], capture_output=True, text=True, env=env, timeout=300)
    assert bad.returncode == 2 and "entry point 'broken'" in bad.stderr


def test_module_reference_and_the_registry_lookup(tmp_path, monkeypatch):
    (tmp_path / "rc_mod.py").write_text(RC)
    monkeypatch.syspath_prepend(str(tmp_path))
    entry = catalog().get("rc_mod:build")
    assert entry.name == "rc_mod:build" and "R.r" in entry.parameters
    run = entry.run({"C.c": "2uF", "t_end": "2ms"})
    assert run.summary["C.q"] == pytest.approx(_charge(1e3, c=2e-6, t=2e-3), rel=1e-6)
    assert np.isfinite(run.summary["ledger_relative_closure"])


def test_fit_a_model_file_to_its_own_csv(rc_file, tmp_path, capsys):
    clean = tmp_path / "clean.csv"
    assert main(["run", rc_file, "--param", "R.r=1500", "--vars", "C.q", "--csv", str(clean)]) == 0
    capsys.readouterr()
    lines = clean.read_text().splitlines()
    head = [ln for ln in lines if ln.startswith("#") or ln.startswith("t ")]
    rows = np.array([[float(x) for x in ln.split(",")] for ln in lines[len(head):]])
    col = head[-1].split(",").index("C.q [C]")
    rows[1:, col] += np.random.default_rng(7).normal(0.0, 1e-8, len(rows) - 1)  # measured with 10 nC noise
    data = tmp_path / "measured.csv"
    data.write_text("\n".join(head + [",".join(repr(float(x)) for x in r) for r in rows]) + "\n")
    d = _json(capsys, ["fit", rc_file, "--data", str(data), "--estimate", "R.r=200:10000", "--sigma", "1e-8",
                       "--json"])
    assert d["success"], d["status"]
    est, se = d["estimate"]["R.r"], d["std_error"]["R.r"]
    assert abs(est - 1500) < 4 * se and se < 0.01 * 1500   # the truth within 4 standard errors
    bad = tmp_path / "bad.csv"
    bad.write_text("t [s],C.v [V]\n0,0\n1e-3,1\n")
    assert main(["fit", rc_file, "--data", str(bad), "--estimate", "R.r=200:10000"]) == 2
    assert "--data column 'C.v'" in capsys.readouterr().err


def test_sweep_csv_of_a_model_file_names_the_state_units(rc_file, tmp_path, capsys):
    out = tmp_path / "sweep.csv"
    assert main(["sweep", rc_file, "--param", "R.r=100:1000:2", "--out", str(out), "--quiet"]) == 0
    head = [line for line in out.read_text().splitlines() if not line.startswith("#")][0]
    assert head == "R.r [ohm],C.q [C]"
