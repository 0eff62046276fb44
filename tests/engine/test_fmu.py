"""FMI 2.0 and 3.0 Model-Exchange export: each FMU passes FMPy's validation, runs in FMPy with
its defaults (``simulate_fmu(F)``: the default experiment's stop time and tolerance) and
agrees with ``simulate``.

Agreement: final values within 1e-3 relative, trajectories within 1e-2 of range,
both at the same relative tolerance.  Series that are round-off zeros (a junction's power
in, 1e-13 W against watts elsewhere) are left out: below 1e-9 of the largest series of the
same unit, neither their final value nor their range means anything.  A final value that
has decayed below 1e-3 of the series' peak (an inductor voltage at 1e-9 V after a 5 V step)
is compared relative to 1e-3 of that peak: the integrators control errors relative to a
state's magnitude, not to a value that passes through zero.
"""
from __future__ import annotations

import zipfile
import xml.etree.ElementTree as ET

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
from fmpy.validation import validate_fmu  # noqa: E402

from pbc_bond import BondGraph, Model, simulate  # noqa: E402
from pbc_bond.components.electrical import Capacitor, Circuit, Inductor, Resistor, VoltageSource  # noqa: E402
from pbc_bond.components.generic import C, One, R, Se, Zero  # noqa: E402
from pbc_bond.components.mechanical import Mass  # noqa: E402
from pbc_bond.domains import ELECTRICAL  # noqa: E402
from pbc_bond.errors import OutputPathError  # noqa: E402
from pbc_bond.fmi import FMUExportError, export_fmu, si_base_exponents  # noqa: E402

VERSIONS = pytest.mark.parametrize("version", [2, 3])


def _meaningful(r, names):
    """Names whose values are not round-off: above 1e-9 of the largest series of their unit."""
    peak = {}
    for n in names:
        u = r.unit(n)
        peak[u] = max(peak.get(u, 0.0), float(np.max(np.abs(r[n]))))
    return [n for n in names if float(np.max(np.abs(r[n]))) > 1e-9 * peak[r.unit(n)]]


def _compare(model, path, t_end, rtol, version=2, params=None, names=None, interval=None):
    """Export, validate, run in FMPy (its defaults unless ``interval``), compare with simulate;
    returns (result, fmpy result)."""
    out = export_fmu(model, path, params=params, t_end=t_end, tolerance=rtol, fmi_version=version)
    assert validate_fmu(str(out)) == []
    res = fmpy.simulate_fmu(str(out), output=names, output_interval=interval)
    assert res["time"][-1] == pytest.approx(t_end)
    # the engine on FMPy's output grid: trajectories compared point by point
    r = simulate(model, t_end, t_grid=np.unique(res["time"]), params=params, rtol=rtol, atol=rtol)
    names = _meaningful(r, names or [n for n in r.names if n not in model.dae.p_names])
    # a sample at a reset instant holds the value before or after it, whichever side each run took
    resets = np.array([e["t"] for e in r.event_log])
    away = np.array([not resets.size or np.min(np.abs(resets - t)) > 1e-6 * t_end for t in r.t])
    for n in names:
        ours, theirs = r[n], np.interp(r.t, res["time"], res[n])
        scale = max(abs(ours[-1]), 1e-3 * float(np.max(np.abs(ours))))
        assert abs(theirs[-1] - ours[-1]) <= 1e-3 * scale, (n, theirs[-1], ours[-1])
        dev = np.max(np.abs(theirs - ours)[away])
        assert dev <= 1e-2 * max(np.ptp(ours), 1e-9 * float(np.max(np.abs(ours)))), (n, dev, np.ptp(ours))
    return r, res


def _rc(v0=0.2):
    c = Circuit("rc")
    c.place(VoltageSource("V1", 1.0), "in", "0")
    c.place(Resistor("R1", 1e3), "in", "out")
    c.place(Capacitor("C1", 1e-6, v0=v0), "out", "0")
    return c


def _ladder(n=3):
    c = Circuit("rlc_ladder")
    c.place(VoltageSource("V1", 5.0), "n0", "0")
    for k in range(1, n + 1):
        c.place(Resistor(f"R{k}", 2.0 * k), f"n{k-1}", f"m{k}")
        c.place(Inductor(f"L{k}", 1e-3 * k), f"m{k}", f"n{k}")
        c.place(Capacitor(f"C{k}", 1e-4 / k), f"n{k}", "0")
    c.place(Resistor("R_load", 20.0), f"n{n}", "0")
    return c


@VERSIONS
def test_rc_circuit_agrees_and_exposes_the_csv_columns(tmp_path, version):
    m = Model(_rc())
    r, res = _compare(m, tmp_path / "rc.fmu", 5e-3, 1e-10, version)
    assert r["C1.v"][-1] == pytest.approx(1 - 0.8 * np.exp(-5), rel=1e-8)  # the reference is right
    z = zipfile.ZipFile(tmp_path / "rc.fmu")
    md = ET.fromstring(z.read("modelDescription.xml"))
    assert md.get("fmiVersion") == f"{version}.0" and md.find("ModelExchange") is not None
    platform = {2: "linux64", 3: "x86_64-linux"}[version]
    assert f"binaries/{platform}/rc.so" in z.namelist()
    assert {"sources/model_functions.c", "sources/wrapper.c", "sources/model_data.h"} <= set(z.namelist())
    desc = fmpy.read_model_description(str(tmp_path / "rc.fmu"))
    variables = {v.name: v for v in desc.modelVariables}
    outputs = [v.name for v in desc.modelVariables if v.causality == "output"]
    assert outputs == [n for n in r.names if n not in m.dae.p_names]  # the CSV columns, in order
    assert variables["C1.v"].unit == "V" and variables["v(out)"].unit == "V"
    c = variables["C1.c"]
    assert (c.causality, c.variability, c.unit) == ("parameter", "tunable", "F")
    assert c.description and float(c.start) == 1e-6
    units = {u.name: u.baseUnit for u in desc.unitDefinitions}
    assert (units["V"].kg, units["V"].m, units["V"].s, units["V"].A) == (1, 2, -3, -1)
    assert desc.defaultExperiment.stopTime == "0.005" and float(desc.defaultExperiment.tolerance) == 1e-10
    flag = "providesDirectionalDerivative" + ("s" if version == 3 else "")
    assert md.find("ModelExchange").get(flag) == "true"


@VERSIONS
def test_directional_derivatives_are_the_exact_jacobian(tmp_path, version):
    """d(der(C1.q))/d(C1.q) = -1/(R C) and d(C1.v)/d(C1.q) = 1/C from the FMU's API."""
    from fmpy import extract, instantiate_fmu
    from fmpy.model_description import read_model_description
    out = export_fmu(_rc(), tmp_path / "rc.fmu", t_end=5e-3, fmi_version=version)
    md = read_model_description(str(out))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzip = extract(str(out))
    fmu = instantiate_fmu(unzip, md, "ModelExchange")
    if version == 2:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
    else:
        fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    known, unknown = [vr["state(C1.q)"]], [vr["der(state(C1.q))"], vr["C1.v"]]
    d = fmu.getDirectionalDerivative(unknown, known, [1.0])
    assert d[0] == pytest.approx(-1 / (1e3 * 1e-6), rel=1e-12) and d[1] == pytest.approx(1e6, rel=1e-12)
    fmu.terminate()
    fmu.freeInstance()


def test_tuned_parameters_move_the_fmu_like_simulate(tmp_path):
    """A parameter that sets an initial state (C1.q0) and one in the ODE (R1.r), tuned in FMPy."""
    m = Model(_rc())
    out = export_fmu(m, tmp_path / "rc.fmu", t_end=5e-3, tolerance=1e-10)
    tuned = {"C1.q0": 6e-7, "R1.r": 500.0}
    r = simulate(m, 5e-3, n_out=101, params=tuned, rtol=1e-10, atol=1e-10)
    res = fmpy.simulate_fmu(str(out), start_values=tuned, output=["C1.v", "R1.dissipated"])
    assert res["C1.v"][0] == pytest.approx(0.6, rel=1e-12)
    for n in ("C1.v", "R1.dissipated"):
        assert res[n][-1] == pytest.approx(r[n][-1], rel=1e-6)


@VERSIONS
def test_rlc_ladder_agrees(tmp_path, version):
    _compare(Model(_ladder()), tmp_path / "ladder.fmu", 0.02, 1e-9, version)


def test_lossless_pbc_agrees(tmp_path):
    from pbc_bond.models import pbc_lossless as pl
    _compare(pl.model(), tmp_path / "lossless.fmu", pl.value("t_end"), 1e-10, 2)


@VERSIONS
def test_event_reset_fires_once_per_impact(tmp_path, version):
    """A ball on an event floor (p := -e p): the FMU bounces as the engine does."""
    g = BondGraph("ball")
    g.add(Mass("ball", event_floor=True, m=0.1, g=9.81, z0=1.0, restitution=0.8), One("j"), R("air", r=0.0))
    g.connect("j", "ball"); g.connect("j", "air")
    r, res = _compare(Model(g), tmp_path / "ball.fmu", 2.5, 1e-10, version,
                      names=["ball.z", "ball.v", "ball.E", "ball.p"])
    assert len(r.event_log) >= 4 and np.min(res["ball.z"]) > -1e-6


def test_a_state_nominal_is_its_pilot_peak_but_not_below_the_engines(tmp_path):
    """A ball drifting slowly (g = 1e-6 m/s^2): its momentum peaks at 2.5e-8 kg m/s, far below the
    engine's nominal ``m * 1 m/s`` = 0.1, which the FMU keeps (an absolute tolerance at that
    peak would be round-off); its height peaks at 1 m, above the engine's 0.1 m, which it takes."""
    from pbc_bond.fmi.content import state_nominal
    g = BondGraph("drift")
    g.add(Mass("ball", m=0.1, g=1e-6, z0=1.0), One("j"), R("air", r=0.0))
    g.connect("j", "ball"); g.connect("j", "air")
    out = export_fmu(Model(g), tmp_path / "drift.fmu", t_end=0.25)
    nominal = {v.name: float(v.nominal) for v in fmpy.read_model_description(str(out)).modelVariables
               if v.name.startswith("state(")}
    assert nominal["state(ball.p)"] == pytest.approx(0.1)
    assert nominal["state(ball.z)"] == pytest.approx(1.0, rel=1e-6)
    assert state_nominal(None, 0.0) == 1.0 and state_nominal(2e-9, 3e-8) == 3e-8 and state_nominal(5.0, 3e-8) == 5.0


def test_algebraic_unknowns_are_refused_naming_the_elements(tmp_path):
    g = BondGraph("cc")
    g.add(Se("V", ELECTRICAL, e=1.0), One("j", ELECTRICAL), R("R", ELECTRICAL, r=1.0), Zero("n", ELECTRICAL),
          C("C1", ELECTRICAL, c=1.0), C("C2", ELECTRICAL, c=2.0))
    g.connect("V", "j"); g.connect("j", "R"); g.connect("j", "n"); g.connect("n", "C1"); g.connect("n", "C2")
    with pytest.raises(FMUExportError, match=r"algebraic unknowns.*C2.*compliance"):
        export_fmu(g, tmp_path / "cc.fmu")
    assert list(tmp_path.iterdir()) == []


def test_bad_path_unknown_output_and_bad_t_end_are_refused_first(tmp_path):
    with pytest.raises(OutputPathError, match=r"export_fmu\(path\).*does not exist"):
        export_fmu(_rc(), tmp_path / "missing" / "rc.fmu")
    with pytest.raises(OutputPathError, match=r"\.fmu"):
        export_fmu(_rc(), tmp_path / "rc.zip")
    with pytest.raises(FMUExportError, match=r"no series 'C1.vv'.*C1.v"):
        export_fmu(_rc(), tmp_path / "rc.fmu", outputs=["C1.vv"])
    with pytest.raises(FMUExportError, match="t_end"):
        export_fmu(_rc(), tmp_path / "rc.fmu", t_end=0.0)
    assert list(tmp_path.iterdir()) == []


def test_selected_outputs_only(tmp_path):
    out = export_fmu(_rc(), tmp_path / "rc.fmu", outputs=["v(out)", "R1.dissipated"], t_end=5e-3)
    md = ET.fromstring(zipfile.ZipFile(out).read("modelDescription.xml"))
    outputs = [v.get("name") for v in md.find("ModelVariables") if v.get("causality") == "output"]
    assert outputs == ["v(out)", "R1.dissipated"]


@pytest.mark.parametrize("unit,expected", [
    ("V", {"kg": 1, "m": 2, "s": -3, "A": -1}), ("J/(kg K)", {"m": 2, "s": -2, "K": -1}),
    ("m^3/s", {"m": 3, "s": -1}), ("N s/m", {"kg": 1, "s": -1}), ("1", {}), ("Pa s/kg", {"m": -1, "s": -1}),
    ("?", None), ("effort", None), ("mm", None)])
def test_si_base_exponents(unit, expected):
    assert si_base_exponents(unit) == expected


def test_fmu_carries_its_provenance(tmp_path):
    import json
    from pbc_bond.fmi import PROVENANCE_FILE
    out = export_fmu(_rc(), tmp_path / "rc.fmu", t_end=5e-3, params={"R1.r": 2e3})
    z = zipfile.ZipFile(out)
    prov = json.loads(z.read(PROVENANCE_FILE))
    assert prov["model"] == "rc" and prov["parameters"]["R1.r"] == 2e3 and prov["options"]["t_end"] == 5e-3
    assert {"pbc_bond", "casadi", "python"} <= set(prov)
    md = ET.fromstring(z.read("modelDescription.xml"))
    assert md.get("generationTool").startswith("pbc-bond") and validate_fmu(str(out)) == []


def test_relay_events_switch_in_the_fmu_as_in_simulate(tmp_path):
    """Two gated when-clauses (relay on/off, hysteresis 4-6 V) through five switchings."""
    from pbc_bond.components.signals import Relay
    c = Circuit("thermostat")
    c.add(VoltageSource("V", law=lambda v: 10.0 * v("relay.s")), "a", "0")
    c.add(Resistor("R", 1e3), "a", "b")
    c.add(Capacitor("C", 1e-3), "b", "0")
    c.add(Relay("relay", lambda v: v("C.q") / 1e-3, low=4.0, high=6.0))
    r, res = _compare(Model(c), tmp_path / "thermostat.fmu", 5.0, 1e-10, 2,
                      names=["C.v", "C.q", "R.dissipated", "V.supplied"])
    assert len(r.event_log) >= 5
    late = res["time"] > 1.0
    assert res["C.v"][late].max() < 6.0 + 1e-6 and res["C.v"][late].min() > 4.0 - 1e-6


def _sawtooth_circuit(direction):
    """An RC with a port-less sawtooth element: x' = 1, reset x := 0 as x rises through 1."""
    from pbc_bond.element import Element, Parameter

    class Saw(Element):
        kind = "saw"
        role = "conserving"
        SERIES_UNITS = {"x": "s"}
        PARAMS = (Parameter("period", 1.0, "s", (1e-9, np.inf), "reset period"),)

        def port_list(self):
            return []

        def law(self, ctx):
            x = ctx.state("x", 0.0, nominal=1.0)
            ctx.der("x", 1 + 0 * x)
            ctx.event(x - ctx.param("period"), {"x": 0 * x}, direction=direction, name="saw.reset")

    c = _rc()
    c.add(Saw("saw", period=0.3))
    return c


@VERSIONS
def test_upward_event_fires_once_per_crossing(tmp_path, version):
    r, res = _compare(Model(_sawtooth_circuit(+1)), tmp_path / "saw.fmu", 1.0, 1e-10, version, names=["saw.x"])
    assert len(r.event_log) == 3 and res["saw.x"].max() < 0.3 + 1e-6
    assert res["saw.x"][-1] == pytest.approx(0.1, abs=1e-6)


def test_two_sided_event_is_refused_naming_the_element(tmp_path):
    with pytest.raises(FMUExportError, match=r"event 'saw.reset' of element 'saw'.*either crossing"):
        export_fmu(_sawtooth_circuit(0), tmp_path / "saw.fmu")


def _pwm_rc():
    """An RC charged through a PWM switch whose clock is graph parameters (tunable)."""
    from pbc_bond.components.electrical import Switch
    from pbc_bond.components.signals import clock_parameters, pwm
    c = Circuit("pwm_rc")
    clock = pwm(1e-3, 0.3, 1e-6, symbols=clock_parameters(c, 1e-3, 0.3, 1e-6))
    c.place(VoltageSource("V1", 10.0), "in", "0")
    c.place(Switch("SW", clock, r_on=1.0, r_off=1e6), "in", "out")
    c.place(Capacitor("C1", 1e-5), "out", "0")
    c.place(Resistor("R1", 100.0), "out", "0")
    return c


@VERSIONS
def test_pwm_edges_are_time_events_and_the_clock_is_tunable(tmp_path, version):
    """The FMU stops at each edge's start (EDGE_LEAD widths before it) and a tuned duty moves it
    as simulate moves; FMPy's defaults run it."""
    from pbc_bond.components.signals import EDGE_LEAD
    out = export_fmu(_pwm_rc(), tmp_path / "pwm.fmu", t_end=5e-3, tolerance=1e-9, fmi_version=version)
    assert validate_fmu(str(out)) == []
    res = fmpy.simulate_fmu(str(out), output=["C1.v"], record_events=True)
    times = res["time"]
    lead = EDGE_LEAD * 1e-6
    for edge in (1e-3 - lead, 1.3e-3 - lead, 2e-3 - lead):  # rising at k*T, falling at k*T + 0.3 T
        assert np.min(np.abs(times - edge)) < 1e-12, edge
    m = Model(_pwm_rc())
    for duty in (0.3, 0.6):
        tuned = fmpy.simulate_fmu(str(out), output=["C1.v"], start_values={"duty": duty})
        r = simulate(m, 5e-3, n_out=11, params={"duty": duty}, rtol=1e-9, atol=1e-9)
        assert tuned["C1.v"][-1] == pytest.approx(r["C1.v"][-1], rel=1e-4), duty
    assert r["C1.v"][-1] > 1.2 * simulate(m, 5e-3, n_out=11, rtol=1e-9, atol=1e-9)["C1.v"][-1]  # duty mattered


@VERSIONS
def test_a_stop_parameter_makes_the_fmu_request_termination_at_its_time(tmp_path, version):
    """An :class:`~pbc_bond.fmi.aliases.Alias` with ``stop``: a tunable parameter starting at
    ``t_end`` (the default experiment's stop time); set shorter in FMPy, with the importer's stop
    time beyond it, the FMU requests termination there and the result ends where simulate ends."""
    from pbc_bond.fmi.aliases import Alias
    stop = Alias("t_end", "s", "simulated time", (0.0, np.inf), (), stop=True)
    out = export_fmu(_rc(), tmp_path / "rc.fmu", t_end=5e-3, tolerance=1e-10, fmi_version=version, aliases=[stop])
    assert validate_fmu(str(out)) == []
    md = fmpy.read_model_description(str(out))
    t_end = next(v for v in md.modelVariables if v.name == "t_end")
    assert (t_end.causality, t_end.variability, t_end.unit, float(t_end.start)) == ("parameter", "tunable", "s", 5e-3)
    assert fmpy.simulate_fmu(str(out), output=["C1.v"])["time"][-1] == pytest.approx(5e-3)
    res = fmpy.simulate_fmu(str(out), start_values={"t_end": 2.1e-3}, stop_time=5e-3, output=["C1.v"])
    assert res["time"][-1] == pytest.approx(2.1e-3, rel=1e-9)
    r = simulate(Model(_rc()), 2.1e-3, n_out=11, rtol=1e-10, atol=1e-10)
    assert res["C1.v"][-1] == pytest.approx(r["C1.v"][-1], rel=1e-6)
    with pytest.raises(FMUExportError, match="two stop parameters"):
        export_fmu(_rc(), tmp_path / "two.fmu", aliases=[stop, Alias("t_stop", "s", "", (0.0, np.inf), (), stop=True)])


def test_held_input_holds_each_interval_mean():
    from pbc_bond.fmi.signals import held_input
    t = np.linspace(0.0, 1.0, 11)
    table = held_input(t, {"u": 3.0 * t, "w": np.ones_like(t)}, 4)
    assert table.dtype.names == ("time", "u", "w") and table.size == 8
    assert table["time"].tolist() == [0.0, 0.25, 0.25, 0.5, 0.5, 0.75, 0.75, 1.0]
    assert table["u"][0::2] == pytest.approx(3.0 * np.array([0.125, 0.375, 0.625, 0.875]), rel=1e-14)
    assert np.array_equal(table["u"][0::2], table["u"][1::2]) and np.all(table["w"] == 1.0)
    with pytest.raises(ValueError, match="increasing"):
        held_input(t[::-1], {"u": t}, 4)
