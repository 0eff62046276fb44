"""Catalogued models exported with `pbc-bond export MODEL --fmu F [--fmi 2|3]` run in FMPy with
its defaults (``fmpy.simulate_fmu(F)``, nothing else) and end where `pbc-bond run MODEL --csv
--all-series` ends (the columns the FMU's outputs are named after): the final value of every
output the two share within 1e-3 of that signal's range.

Series that are round-off zeros (below 1e-9 of the largest series of the same unit: a
junction's power in, 1e-15 W against kilowatts) are left out: neither their final value nor
their range means anything.  The switching converters take about a minute each (export, FMPy,
`run`); the default run keeps the lossless PBC and the prototype in both versions, and
``PBC_BOND_FMU_ALL=1`` runs the whole matrix (timings: docs/benchmarks.md).
"""
from __future__ import annotations

import csv
import json
import os

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
from fmpy.validation import validate_fmu  # noqa: E402

from pbc_bond.cli import main  # noqa: E402

ALL = bool(os.environ.get("PBC_BOND_FMU_ALL"))
DEFAULT_RUN = {("pbc_lossless", 2), ("pbc_lossless", 3), ("pbc_prototype", 2), ("pbc_prototype", 3)}


def _csv(path):
    rows = [r for r in csv.reader(open(path)) if r and not r[0].startswith("#")]
    head = [h.rsplit(" [", 1) for h in rows[0]]
    return [h[0] for h in head], [h[1].rstrip("]") if len(h) > 1 else "" for h in head], np.array(rows[1:], float)


def _disagreements(fmu_result, csv_path) -> tuple[int, list]:
    names, units, data = _csv(csv_path)
    peak: dict[str, float] = {}
    for k, u in enumerate(units[1:], start=1):
        peak[u] = max(peak.get(u, 0.0), float(np.max(np.abs(data[:, k]))))
    shared, bad = 0, []
    for k, n in enumerate(names[1:], start=1):
        if n not in fmu_result.dtype.names:
            continue
        col = data[:, k]
        if float(np.max(np.abs(col))) <= 1e-9 * peak[units[k]]:
            continue  # a round-off zero
        shared += 1
        dev = abs(fmu_result[n][-1] - col[-1]) / max(np.ptp(col), 1e-300)
        if dev > 1e-3:
            bad.append((n, float(fmu_result[n][-1]), float(col[-1]), dev))
    return shared, bad


@pytest.mark.parametrize("model,version", [(m, v) for m in ("pbc_lossless", "pbc_prototype", "buck_boost", "boost")
                                           for v in (2, 3)])
def test_fmu_runs_with_fmpy_defaults_and_ends_where_run_csv_ends(tmp_path, capsys, model, version):
    if (model, version) not in DEFAULT_RUN and not ALL:
        pytest.skip("about a minute: PBC_BOND_FMU_ALL=1 runs it")
    fmu, table = tmp_path / f"{model}.fmu", tmp_path / f"{model}.csv"
    assert main(["export", model, "--fmu", str(fmu), "--fmi", str(version)]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert f"FMI {version}.0 Model Exchange" in first and "cannot" not in first
    assert validate_fmu(str(fmu)) == []
    res = fmpy.simulate_fmu(str(fmu))
    assert main(["run", model, "--csv", str(table), "--all-series"]) == 0
    shared, bad = _disagreements(res, table)
    assert shared >= 50 and bad == [], bad[:5]


#: the parameters of `params MODEL --json` that the default structure's equations do not contain
#: (the exhaust piston's, of option exhaust=piston; the Cuk coupling capacitor): tunable, inert
INERT = {"pbc_prototype": {"m_piston", "b_piston"}, "buck_boost": {"C1"}}


def _annotated_structure(fmu) -> dict[str, str]:
    """The options the FMU records in its annotation of tool pbc-bond (FMI 2.0 VendorAnnotations,
    FMI 3.0 Annotations)."""
    import xml.etree.ElementTree as ET
    import zipfile
    md = ET.fromstring(zipfile.ZipFile(fmu).read("modelDescription.xml"))
    found = md.findall("VendorAnnotations/Tool[@name='pbc-bond']/Structure/Option")
    found += md.findall("Annotations/Annotation[@type='pbc-bond']/Structure/Option")
    return {o.get("name"): o.get("value") for o in found}


@pytest.mark.parametrize("model,version", [(m, v) for m in ("boost", "buck_boost", "pbc_lossless", "pbc_prototype")
                                           for v in (2, 3)])
def test_tunable_parameters_are_every_numeric_parameter_of_params(tmp_path, capsys, model, version):
    """Every numeric parameter of `pbc-bond params MODEL --json` is a tunable FMU parameter with
    the same unit and start value: t_end too (the stop parameter: the default experiment's stop
    time), and those the default structure's equations do not contain (:data:`INERT`: their
    description says which option uses them and that setting them changes nothing).

    The options (rows with ``choices``: ``set``, ``geometry``, ``exhaust``, ``check_valve``...)
    select the equations the FMU is built from, so they are *not* FMU variables; each is checked
    to be recorded, with its value, in the FMU's description and its pbc-bond annotation."""
    fmu = tmp_path / f"{model}.fmu"
    assert main(["params", model, "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["parameters"]
    assert main(["export", model, "--fmu", str(fmu), "--fmi", str(version)]) == 0
    printed = capsys.readouterr().out
    assert "fixed at its exported value" not in printed
    assert validate_fmu(str(fmu)) == []
    md = fmpy.read_model_description(str(fmu))
    variables = {v.name: v for v in md.modelVariables}
    tunable = {n: v for n, v in variables.items() if v.causality == "parameter" and v.variability == "tunable"}
    numeric = [r for r in rows if "choices" not in r]
    options = [r for r in rows if "choices" in r]
    assert len(numeric) >= 6 and "t_end" in {r["name"] for r in numeric}
    for r in numeric:
        assert r["name"] in tunable, r["name"]
        v = tunable[r["name"]]
        assert (v.unit or "1") == r["unit"], (r["name"], v.unit, r["unit"])
        assert float(v.start) == pytest.approx(r["value"], rel=1e-15), r["name"]
    inert = {n for n, v in tunable.items() if "setting it changes nothing" in (v.description or "")}
    assert inert == INERT.get(model, set())
    for n in inert:
        assert f"tunable but inert in this structure: {n} (" in printed
    if model == "pbc_prototype":
        assert "used only with exhaust=piston (this FMU: exhaust=fixed)" in tunable["b_piston"].description
    # the options: recorded, not variables
    assert bool(options) == (model != "buck_boost"), model  # (buck_boost has no options)
    recorded = _annotated_structure(fmu)
    assert recorded == {r["name"]: r["value"] for r in options}
    for r in options:
        assert r["name"] not in variables
        assert f"{r['name']}={r['value']}" in md.description
    assert float(md.defaultExperiment.stopTime) == next(r["value"] for r in rows if r["name"] == "t_end")


@pytest.mark.parametrize("version", [2, 3])
def test_t_end_set_in_fmpy_is_where_the_fmu_stops(tmp_path, capsys, version):
    """``start_values={'t_end': T}`` with a longer ``stop_time``: the FMU requests termination at T
    (a time event) and FMPy's result ends there, where `run --param t_end=T --csv` ends."""
    fmu, table = tmp_path / "lossless.fmu", tmp_path / "short.csv"
    assert main(["export", "pbc_lossless", "--fmu", str(fmu), "--fmi", str(version)]) == 0
    stop = float(fmpy.read_model_description(str(fmu)).defaultExperiment.stopTime)
    t_end = 0.1234
    res = fmpy.simulate_fmu(str(fmu), start_values={"t_end": t_end}, stop_time=stop)
    assert res["time"][-1] == pytest.approx(t_end, rel=1e-9) and stop > 2 * t_end - 0.01
    assert main(["run", "pbc_lossless", "--param", f"t_end={t_end}", "--csv", str(table), "--all-series"]) == 0
    shared, bad = _disagreements(res, table)
    assert shared >= 50 and bad == [], bad[:5]
    # and with the default t_end, the default experiment runs to its stop time
    assert fmpy.simulate_fmu(str(fmu), output=["cv.orifice.m_passed"])["time"][-1] == pytest.approx(stop)


def test_inert_parameters_change_nothing(tmp_path, capsys):
    """The default prototype (exhaust=fixed) carries the piston's parameters; setting them in FMPy
    leaves every output as it was, bit for bit."""
    fmu = tmp_path / "proto.fmu"
    assert main(["export", "pbc_prototype", "--fmu", str(fmu)]) == 0
    base = fmpy.simulate_fmu(str(fmu))
    tuned = fmpy.simulate_fmu(str(fmu), start_values={"m_piston": 1.0, "b_piston": 5.0})
    for n in base.dtype.names:
        assert np.array_equal(base[n], tuned[n]), n


@pytest.mark.parametrize("version", [2, 3])
def test_piston_parameters_tuned_in_fmpy_move_it_as_run_does(tmp_path, capsys, version):
    """`export pbc_prototype --param exhaust=piston`: the piston's mass and friction are working
    tunables (no longer inert); set in FMPy (its defaults otherwise) each ends where `run
    --param exhaust=piston --param NAME=VALUE --csv` ends, and moved the result."""
    fmu = tmp_path / "piston.fmu"
    assert main(["export", "pbc_prototype", "--param", "exhaust=piston", "--fmu", str(fmu), "--fmi", str(version)]) == 0
    printed = capsys.readouterr().out
    assert "inert" not in printed and "exhaust=piston" in printed
    md = fmpy.read_model_description(str(fmu))
    desc = {v.name: v.description for v in md.modelVariables}
    assert "changes nothing" not in desc["m_piston"] + desc["b_piston"]
    assert _annotated_structure(fmu)["exhaust"] == "piston"
    base = fmpy.simulate_fmu(str(fmu), output=["tank.p"])
    for name, value in (("b_piston", 5.0), ("m_piston", 0.5)):
        table = tmp_path / f"{name}.csv"
        res = fmpy.simulate_fmu(str(fmu), start_values={name: value})
        assert main(["run", "pbc_prototype", "--param", "exhaust=piston", "--param", f"{name}={value}",
                     "--csv", str(table), "--all-series"]) == 0
        shared, bad = _disagreements(res, table)
        assert shared >= 150 and bad == [], (name, bad[:5])
        names, _, data = _csv(table)
        rise = data[:, names.index("tank.p")]
        moved = abs(res["tank.p"][-1] - base["tank.p"][-1]) / np.ptp(rise)
        assert moved > 0.01, (name, moved)  # the tuned value mattered (> 10x the agreement)


@pytest.mark.parametrize("version", [2, 3])
def test_prototype_runs_in_fmpy_at_every_output_interval(tmp_path, capsys, version):
    """The prototype's check-valve disk rests on its stiff seat most of the run and opens for about
    1 ms; FMPy's CVode (BDF5, 500 steps per output interval) runs it whatever the output interval
    (its default 1 ms and the 2 ms to 0.1 ms around it, which an absolute tolerance at the disk
    momentum's round-off level made fail or pass by chance), and ends where `run` ends."""
    fmu, table = tmp_path / "proto.fmu", tmp_path / "proto.csv"
    assert main(["export", "pbc_prototype", "--fmu", str(fmu), "--fmi", str(version)]) == 0
    assert "cannot" not in capsys.readouterr().out
    assert main(["run", "pbc_prototype", "--csv", str(table), "--all-series"]) == 0
    for interval in (2e-3, 5e-4, 2.5e-4, 1e-4):
        res = fmpy.simulate_fmu(str(fmu), output_interval=interval)
        assert res["time"][-1] == pytest.approx(0.4)
        shared, bad = _disagreements(res, table)
        assert shared >= 150 and bad == [], (interval, bad[:5])


def test_prototype_tuned_in_fmpy_runs_with_its_defaults_and_agrees_with_run(tmp_path, capsys):
    """Tuned to the ends of its design bounds (L2 over Table 3-3's range, the check valve's
    largest opening), the prototype FMU still runs under FMPy's defaults and ends where `run
    --param` ends: its nominals are scales of the states, not the exported run's sampled peaks.
    The supply pressure tuned alone moves the initial tank pressure with it, as `run` does
    (``p_tank0``'s default is ``p_supply``; the FMU's p_tank0 takes p_supply's value unless set)."""
    fmu = tmp_path / "proto.fmu"
    assert main(["export", "pbc_prototype", "--fmu", str(fmu)]) == 0
    desc = {v.name: v.description for v in fmpy.read_model_description(str(fmu)).modelVariables}
    assert desc["p_tank0"].endswith("takes p_supply's value unless set")
    for name, value in (("L2", 0.0533), ("L2", 0.1422), ("A_cv_max", 2e-6), ("p_supply", 585000.0)):
        table = tmp_path / f"{name}_{value}.csv"
        res = fmpy.simulate_fmu(str(fmu), start_values={name: value})
        assert main(["run", "pbc_prototype", "--param", f"{name}={value}", "--csv", str(table), "--all-series"]) == 0
        shared, bad = _disagreements(res, table)
        assert shared >= 150 and bad == [], (name, value, bad[:5])


@pytest.mark.parametrize("version", [2, 3])
def test_lossless_pbc_as_a_component_driven_by_its_supply_pressure(tmp_path, capsys, version):
    """`export pbc_lossless --ports supply`: the supply reservoir's pressure and temperature are
    inputs; driven in FMPy by the full model's supply it reclaims the full model's mass (within
    1e-3), and at 1.1 times that pressure what simulate gives at that parameter."""
    from pbc_bond import Model, simulate
    from pbc_bond.registry import catalog
    fmu, table = tmp_path / "cell.fmu", tmp_path / "full.csv"
    assert main(["export", "pbc_lossless", "--fmu", str(fmu), "--fmi", str(version), "--ports", "supply"]) == 0
    printed = capsys.readouterr().out
    assert "inputs (the ports' imposed values): p_supply [Pa], supply.T [K]" in printed
    md = fmpy.read_model_description(str(fmu))
    causality = {v.name: v.causality for v in md.modelVariables}
    assert causality["p_supply"] == "input" and causality["cv.orifice.b>supply.p.f0"] == "output"
    entry = catalog().get("pbc_lossless")
    values = entry.values()
    t_end, p_supply = float(values["t_end"]), float(values["p_supply"])
    assert main(["run", "pbc_lossless", "--csv", str(table)]) == 0
    names, _, data = _csv(table)
    full = data[-1, names.index("cv.orifice.m_passed")]
    for factor in (1.0, 1.1):
        signal = np.array([(0.0, factor * p_supply, 293.0), (t_end, factor * p_supply, 293.0)],
                          dtype=[("time", float), ("p_supply", float), ("supply.T", float)])
        res = fmpy.simulate_fmu(str(fmu), input=signal, output=["cv.orifice.m_passed"])
        if factor == 1.0:
            assert res["cv.orifice.m_passed"][-1] == pytest.approx(full, rel=1e-3)
        else:
            ref = simulate(Model(entry.build(values)), t_end, n_out=11, params={"p_supply": factor * p_supply},
                           rtol=1e-9, atol=1e-9)["cv.orifice.m_passed"][-1]
            assert res["cv.orifice.m_passed"][-1] == pytest.approx(ref, rel=1e-3) and abs(ref / full - 1) > 0.01


def test_a_port_that_is_no_boundary_source_is_refused_by_name(tmp_path, capsys):
    assert main(["export", "pbc_lossless", "--fmu", str(tmp_path / "x.fmu"), "--ports", "cell.V1"]) == 2
    err = capsys.readouterr().err
    assert "port 'cell.V1'" in err and "supply" in err and "Traceback" not in err
    assert not (tmp_path / "x.fmu").exists()
