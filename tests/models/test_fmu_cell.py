"""The PBC cell as an FMU component: the prototype's inlet orifice, ball-in-tube cell and check
valve cut out of the full model (:func:`pbc_bond.fmi.ports.subsystem`), its ports exposed
(``exhaust``: the inlet orifice's upstream end, where tubing 2 was; ``tank``: the check valve's
downstream end; ``tank_wall``: the valve disk's back face, which pushes on the tank's gas),
exported with those ports as inputs, and driven by plain ``fmpy.simulate_fmu(F, input=...)``
(FMPy's defaults otherwise) with the full model's efforts there reproduces the full model's
reclaimed mass (the mass the check valve passed).

The boundary is the full run's output at 40001 instants (10 us), given to FMPy held at its mean
over each of 4000 intervals of 100 us (:func:`pbc_bond.fmi.signals.held_input`: a step at each
interval boundary, which FMPy treats as an input event).  FMPy's Model-Exchange driver sets the
inputs only in CVode's root function (and at communication points), not in the right-hand side:
a linearly interpolated table makes the right-hand side jump between the evaluations of a step,
and CVode stops with mxstep (at t = 0.14 ms from the same 40001, 4001 or 401 samples; with a
repeated time point at every sample, an input event there but linear in between, at the valve's
opening, t = 37.6 ms, also with a 10 us output interval).  Held over 100 us the mass is 1.9e-6
off, over 200 us 1.9e-5, over 50 us 3.3e-5 (each step restarts CVode); holding each sample's
value instead of the mean gives 2.7e-4; holds of 400 us or 1 ms stop at the valve's opening.
"""
from __future__ import annotations

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
from fmpy.validation import validate_fmu  # noqa: E402

from pbc_bond import BondGraph, simulate  # noqa: E402
from pbc_bond.components.generic import C, One, R, Zero  # noqa: E402
from pbc_bond.components.compounds import ball_tube_cell  # noqa: E402
from pbc_bond.domains import ELECTRICAL  # noqa: E402
from pbc_bond.errors import FMUExportError  # noqa: E402
from pbc_bond.fmi import export_fmu  # noqa: E402
from pbc_bond.fmi.ports import close_ports, subsystem  # noqa: E402
from pbc_bond.fmi.signals import held_input  # noqa: E402
from pbc_bond.models import pbc_prototype as pp  # noqa: E402

OPTIONS = pp.PrototypeOptions()  # (the dynamic check valve)
T_END = 0.4
SAMPLES = 40001
PORTS = {"exhaust": "inlet.a", "tank": "cv.outlet", "tank_wall": "cv.face_out"}
#: hold intervals of the drive (100 us; :func:`pbc_bond.fmi.signals.held_input`)
HOLDS = 4000


def _cell() -> BondGraph:
    return subsystem(pp.build(OPTIONS), ["inlet", "cell.", "cv."], PORTS, "pbc_cell")


def _boundary(full) -> dict[str, np.ndarray]:
    """The full run's efforts at the cut: tubing 2's gas at the inlet orifice, the tank's at the valve and disk."""
    return {"exhaust.pressure": full["tubing2.p"], "exhaust.temperature": full["tubing2.T"],
            "tank.pressure": full["tank.p"], "tank.temperature": full["tank.T"], "tank_wall.pressure": full["tank.p"]}


@pytest.fixture(scope="module")
def full():
    return simulate(pp.model(OPTIONS), T_END, n_out=SAMPLES, rtol=1e-9, atol=1e-9)


def test_the_cells_ports_take_the_effort_of_the_outside():
    """The fluid ports are orifice ends (fixed flow causality): the outside imposes pressure and
    temperature there, and the tank's pressure on the disk (its inertia takes an effort); a port
    on a gas volume (the bare cell's V1 inlet) takes a flow."""
    _, names, imposed = close_ports(_cell(), list(PORTS))
    assert names == list(PORTS) and imposed == {"exhaust": "effort", "tank": "effort", "tank_wall": "effort"}
    bare = ball_tube_cell("cell", face=False)
    _, _, imposed = close_ports(bare, ["inlet", "outlet"])
    assert imposed == {"inlet": "flow", "outlet": "flow"}


def _signal(full) -> np.ndarray:
    """The boundary as FMPy's input table, held at its means over :data:`HOLDS` intervals."""
    return held_input(full.t, _boundary(full), HOLDS)


@pytest.mark.parametrize("version", [2, 3])
def test_the_cell_driven_by_the_full_models_boundary_reclaims_its_mass(tmp_path, full, version):
    start = {k: float(v[0]) for k, v in _boundary(full).items()}  # (the drive's initial values)
    path = export_fmu(_cell(), tmp_path / "cell.fmu", ports=list(PORTS), params=start, t_end=T_END, tolerance=1e-8,
                      fmi_version=version)
    assert validate_fmu(str(path)) == []
    md = fmpy.read_model_description(str(path))
    inputs = {v.name: v.unit for v in md.modelVariables if v.causality == "input"}
    assert inputs == {"exhaust.pressure": "Pa", "exhaust.temperature": "K", "tank.pressure": "Pa",
                      "tank.temperature": "K", "tank_wall.pressure": "Pa"}
    outputs = {v.name: v.unit for v in md.modelVariables if v.causality == "output"}
    assert outputs["tank.mass_flow"] == "kg/s" and outputs["exhaust.enthalpy_flow"] == "W"
    res = fmpy.simulate_fmu(str(path), input=_signal(full),
                            output=["cv.orifice.m_passed", "cv.orifice.mdot", "tank.mass_flow"])
    reclaimed, ours = float(full["cv.orifice.m_passed"][-1]), float(res["cv.orifice.m_passed"][-1])
    assert reclaimed > 1e-6  # (an event that reclaims: 10 mg)
    assert ours == pytest.approx(reclaimed, rel=1e-3)
    # the conjugate output is the mass flow into the cell at the port: the valve's, reversed
    flow, valve = res["tank.mass_flow"], res["cv.orifice.mdot"]
    assert np.max(valve) > 1e-4 and np.max(np.abs(flow + valve)) <= 1e-9 * np.max(np.abs(valve))


def test_export_cli_makes_the_cell_of_a_model_file_a_component(tmp_path, capsys, full):
    """`pbc-bond export cell.py:build --fmu F --ports exhaust,tank,tank_wall`: the model file
    returns the open cell; its FMU (the export's defaults: inputs starting at atmosphere, the
    user-model tolerance 1e-9) driven so by plain ``simulate_fmu`` reclaims the full model's mass."""
    from pbc_bond.cli import main
    model = tmp_path / "cell.py"
    model.write_text(
        "from pbc_bond.fmi.ports import subsystem\n"
        "from pbc_bond.models import pbc_prototype as pp\n\n\n"
        "def build():\n"
        "    \"\"\"The prototype's cell with its inlet orifice and check valve.\"\"\"\n"
        f"    g = subsystem(pp.build(), ['inlet', 'cell.', 'cv.'], {PORTS!r}, 'pbc_cell')\n"
        f"    g.meta['t_end'] = {T_END!r}\n"
        "    return g\n")
    fmu = tmp_path / "cell.fmu"
    assert main(["export", f"{model}:build", "--fmu", str(fmu), "--ports", ",".join(PORTS)]) == 0
    printed = capsys.readouterr().out
    assert ("inputs (the ports' imposed values): exhaust.pressure [Pa], exhaust.temperature [K], tank.pressure [Pa], "
            "tank.temperature [K], tank_wall.pressure [Pa]") in printed
    res = fmpy.simulate_fmu(str(fmu), input=_signal(full), output=["cv.orifice.m_passed"])
    assert res["cv.orifice.m_passed"][-1] == pytest.approx(full["cv.orifice.m_passed"][-1], rel=1e-3)


def test_a_port_set_without_an_integral_causal_inside_is_refused_naming_the_port():
    """Two capacitors on one 0-junction: one of them is in derivative causality whatever the
    port imposes."""
    g = BondGraph("two_caps").add(C("C1", ELECTRICAL, c=1e-6), C("C2", ELECTRICAL, c=1e-6), Zero("n", ELECTRICAL),
                                  R("R", ELECTRICAL, r=1.0))
    for el in ("C1", "C2", "R"):
        g.connect("n", el)
    g.expose(("n", g.elements["n"].grow_port()), "a")
    with pytest.raises(FMUExportError, match=r"port 'a' of 'two_caps' cannot be exported: .*effort imposed: .*flow "
                                             r"imposed: .*derivative causality") as info:
        close_ports(g, ["a"])
    assert "\n" not in str(info.value)


def test_a_port_whose_inside_keeps_an_algebraic_loop_is_refused():
    """A resistive ladder behind the port (no storage): SCAP's free resistor choices leave an
    algebraic loop whichever variable the port imposes, and an FMU solves no algebraic equation."""
    g = BondGraph("ladder").add(One("j1", ELECTRICAL), R("R1", ELECTRICAL, r=1.0), Zero("n", ELECTRICAL),
                                R("R2", ELECTRICAL, r=2.0), One("j2", ELECTRICAL), R("R3", ELECTRICAL, r=3.0),
                                R("R4", ELECTRICAL, r=4.0))
    for a, b in (("j1", "R1"), ("j1", "n"), ("n", "R2"), ("n", "j2"), ("j2", "R3"), ("j2", "R4")):
        g.connect(a, b)
    g.expose(("j1", g.elements["j1"].grow_port()), "a")
    with pytest.raises(FMUExportError, match=r"port 'a' of 'ladder' cannot be exported: .*effort imposed: algebraic "
                                             r"loop .*flow imposed: algebraic loop"):
        close_ports(g, ["a"])


def test_open_ports_left_out_and_bonded_ports_are_refused(tmp_path):
    with pytest.raises(FMUExportError, match=r"exposed port\(s\) tank, tank_wall are open; .*--ports exhaust,tank,tank_w"):
        export_fmu(_cell(), tmp_path / "x.fmu", ports=["exhaust"])
    with pytest.raises(FMUExportError, match=r"exposed port\(s\) exhaust, tank, tank_wall are open"):
        export_fmu(_cell(), tmp_path / "x.fmu")
    with pytest.raises(FMUExportError, match="bond 'cv.orifice.b>tank.in' is cut at 'cv.orifice.b'"):
        subsystem(pp.build(OPTIONS), ["inlet", "cell.", "cv."], {"exhaust": "inlet.a", "tank_wall": "cv.face_out"})
    assert not (tmp_path / "x.fmu").exists()


def test_export_cli_takes_the_exposed_ports_of_a_graph_file(tmp_path, capsys):
    from pbc_bond.cli import main
    model = tmp_path / "node.py"
    model.write_text(
        "from pbc_bond import BondGraph\n"
        "from pbc_bond.components.generic import C, R, Zero\n"
        "from pbc_bond.domains import ELECTRICAL\n\n\n"
        "def build():\n"
        "    g = BondGraph('node_rc').add(C('C', ELECTRICAL, c=1e-6), Zero('n', ELECTRICAL), R('R', ELECTRICAL, r=1e3))\n"
        "    g.connect('n', 'C'); g.connect('n', 'R')\n"
        "    g.expose(('n', g.elements['n'].grow_port()), 'a')\n"
        "    g.meta['t_end'] = 5e-3\n"
        "    return g\n")
    fmu = tmp_path / "node.fmu"
    assert main(["export", f"{model}:build", "--fmu", str(fmu), "--ports", "a"]) == 0
    assert "inputs (the ports' imposed values): a.current [A]" in capsys.readouterr().out
    signal = np.array([(0.0, 1e-3), (5e-3, 1e-3)], dtype=[("time", float), ("a.current", float)])
    res = fmpy.simulate_fmu(str(fmu), input=signal, output=["a.voltage"])
    assert res["a.voltage"][-1] == pytest.approx(1e3 * 1e-3 * (1 - np.exp(-5.0)), rel=1e-4)  # 1 mA into R || C
    assert main(["export", f"{model}:build", "--fmu", str(tmp_path / "y.fmu")]) == 2
    err = capsys.readouterr().err
    assert "exposed port(s) a are open" in err and "Traceback" not in err
