"""Export a bond graph as an FMI 3.0 Model-Exchange FMU (casadi's ``DaeBuilder``).

Why FMI 3.0: casadi 3.8's ``DaeBuilder.export_fmu`` generates FMI 3.0 only (its sources,
``modelDescription.xml`` and wrapper follow the 3.0 API); FMPy, OpenModelica, Dymola and
Simulink (FMI Kit) import 3.0 Model-Exchange FMUs.  Model Exchange (not Co-Simulation)
because casadi ships no solver inside the FMU: the importing tool integrates it.

What the FMU carries, and how
-----------------------------
* **Parameters**: every parameter of the graph becomes a *tunable* FMU parameter with its
  SI unit, bounds (``min``/``max`` where finite) and one-line description.  Start values are
  the graph's values, overridden by ``params`` (validated exactly as ``simulate`` does).
* **States**: every state of the DAE, named ``state(<name>)``.  casadi's FMU ignores initial
  equations (``set_init``; tested), so a state whose initial value depends on parameters
  (a gas mass ``p0 V0 / (R T0)``) is carried as its deviation from that initial value,
  ``<name> = x0(parameters) + state(<name>)``, with ``state(<name>)`` starting at 0: a tuned
  parameter then moves the initial state exactly as ``simulate`` would.  The ledger
  quadratures (``<source>.supplied``, ``<R>.dissipated``, integrals) are states too (casadi's
  FMU export does not support quadratures).
* **Outputs**: the names of the columns of :meth:`pbc_bond.result.Result.to_csv` (states,
  bond efforts and flows, powers, stored and dissipated energies, element outputs and the
  aliases of :mod:`pbc_bond.series`), with units; ``outputs`` selects some.
* **Events** (``ctx.event`` state resets, e.g. a floor impact): ``DaeBuilder.when`` with
  ``reinit``, for indicators crossing downwards (``direction=-1``) or upwards (``+1``); the
  condition also asks the indicator to be moving in the crossing direction, so that a reset
  fires once (see :func:`_events`).  An
  event on either crossing (``direction=0``) raises :class:`FMUExportError` naming the element:
  a when-clause fires on one sign change only.  The energy a reset removes is not an FMU
  output (the Result books it in the ledger as ``<element>.event``).
* **Algebraic unknowns** (a tear variable or a storage in derivative causality): the
  generated FMU does not solve ``0 = g(x, z)`` (an algebraic current stays at its start
  value; tested), so a DAE with algebraic unknowns raises :class:`FMUExportError` naming the
  bonds and elements, and the remedy (a compliance or resistance that makes it an ODE).

casadi calls its FMU export experimental; the tests (tests/engine/test_fmu.py) run every
exported model in FMPy and compare it with :func:`pbc_bond.simulate`.  The generated
``modelDescription.xml`` is completed before packing so that FMPy's validation passes: flat
variable naming (casadi's helper variables are not legal structured names), unit
definitions in SI base units, the default experiment, and the continuous states among the
initial unknowns.
"""
from __future__ import annotations

import json
import math
import os
import re
import shutil
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import casadi as cs
import numpy as np

from .series import SeriesInfo, series_catalog
from .errors import FMUExportError


# ----------------------------------------------------------------------------- units
#: pint's base units -> the attributes of an FMI ``<BaseUnit>``
_FMI_BASE = {"kilogram": "kg", "meter": "m", "second": "s", "ampere": "A", "kelvin": "K", "mole": "mol",
             "candela": "cd", "radian": "rad"}
_DIMENSIONLESS = {"1", "ratio", ""}


def si_base_exponents(unit: str) -> dict[str, int] | None:
    """SI base-unit exponents of a coherent SI unit (``"J/(kg K)"``, ``"m^3/s"``, ``"N s/m"``),
    through the units layer (pint).

    Returns ``None`` for a string that is not a unit, or not a coherent SI one (``"?"``,
    ``"effort"``, ``"mm"``); ``{}`` for a dimensionless unit.
    """
    text = unit.strip()
    if text in _DIMENSIONLESS:
        return {}
    from .units import _registry
    try:
        q = _registry().Quantity(1.0, text.replace("^", "**")).to_base_units()
    except Exception:  # pint raises several kinds (UndefinedUnitError, DefinitionSyntaxError...)
        return None
    items = dict(q.unit_items())
    if not math.isclose(q.magnitude, 1.0, rel_tol=1e-12) or not set(items) <= set(_FMI_BASE):
        return None
    return {_FMI_BASE[b]: int(round(e)) for b, e in items.items() if round(e)}


def _fmi_unit(unit: str) -> str | None:
    """The unit name to write into the FMU (``"1"`` for dimensionless), or None if not SI."""
    if si_base_exponents(unit) is None:
        return None
    return "1" if unit.strip() in _DIMENSIONLESS else unit.strip()


# ----------------------------------------------------------------------------- the model
@dataclass
class _Spec:
    """What goes into the FMU: numeric parameter values and the chosen outputs."""

    model: object  # pbc_bond.simulate.Model
    values: np.ndarray
    outputs: list[SeriesInfo]
    param_info: dict[str, tuple[str, str, tuple[float, float]]]  # name -> (unit, doc, bounds)
    nominals: dict[str, float]  # state or quadrature name -> nominal magnitude


def _check_parameter_output(d, name: str, k: int) -> None:
    """An output named like a parameter must be that parameter (an orifice's constant area)."""
    if name in d.y_names and not cs.is_equal(d.y[d.y_names.index(name)], d.p[k], 2):
        raise FMUExportError(f"cannot export: output '{name}' differs from the parameter of the same name; "
                             "an FMU needs distinct names: rename the element's output")


def series_names(dae) -> list[str]:
    """The series names of a Result of ``dae``, in its order (states, algebraic unknowns and
    quadratures first, an output of the same name replacing a state; then the outputs)."""
    y = set(dae.y_names)
    eager = [n for n in dae.x_names if n not in y]
    eager += [n for n in dae.z_names if n not in y and n not in eager]
    eager += [n for n in dae.q_names if n not in eager]
    return eager + [n for n in dae.y_names if n not in eager]


def _as_model(model_or_graph):
    from .graph import BondGraph
    from .simulate import Model
    if isinstance(model_or_graph, Model):
        return model_or_graph
    if isinstance(model_or_graph, BondGraph):
        return Model(model_or_graph)
    raise TypeError(f"export_fmu: expected a Model or a BondGraph, not {type(model_or_graph).__name__}")


def _parameter_info(model) -> dict[str, tuple[str, str, tuple[float, float]]]:
    table = model.graph.parameter_table()
    info = {}
    for names, _, bounds, unit in model.dae.param_checks:
        for n in names:
            doc = table[n][1].doc if n in table else ""
            info[n] = (unit, doc, bounds)
    for n in model.dae.p_names:
        if n not in info and n in table:
            spec = table[n][1]
            info[n] = (spec.unit, spec.doc, spec.bounds)
    return info


def pilot_run(model, values: np.ndarray, t_end: float, tolerance: float) -> tuple[dict[str, float], int]:
    """Nominal magnitudes of the states and quadratures (their largest ``|value|`` over a pilot
    ``simulate`` to ``t_end``), and the number of integrator steps the pilot took (0 if it
    failed).

    An FMU importer sets the absolute tolerance of each state to ``rtol * nominal`` (FMPy
    does); the engine's nominals come from initial values (a capacitor starting empty gets its
    capacitance) and a ledger quadrature has none, which leaves the dissipated energy of an RC
    circuit 2e-3 off.  Without a successful pilot run the engine's nominals are used.
    """
    from .errors import SolverError
    from .simulate import simulate
    d = model.dae
    try:
        r = simulate(model, t_end, n_out=201, params=dict(zip(d.p_names, values)), rtol=tolerance,
                     atol=tolerance)
    except SolverError:
        return {}, 0
    out = {}
    for n in (*d.x_names, *d.q_names):
        if n in r.series:
            peak = float(np.max(np.abs(r.series[n])))
            if np.isfinite(peak) and peak > 0:
                out[n] = peak
    return out, int(r.stats.get("nsteps", 0))


def output_interval_for(t_end: float, pilot_steps: int) -> float:
    """The output interval an importer should use: FMPy's CVode takes at most 500 steps per
    output interval, and its finite-difference Jacobian needs several times the engine's steps
    where the model is locally stiff (the boost converter's switching edge fails with
    ``t_end/8000`` after 308 000 pilot steps; the prototype's ball contact near 40 ms with
    ``t_end/1000`` after a few thousand): ``t_end / max(40000, steps / 8)``."""
    return t_end / max(40_000, math.ceil(pilot_steps / 8))


def _check_exportable(model) -> None:
    d, g = model.dae, model.graph
    if d.z.numel():
        bonds = {n.rsplit(".", 1)[0] for n in d.z_names}
        who = sorted({end.element for b in g.bonds if b.name in bonds for end in (b.tail, b.head)})
        raise FMUExportError(
            f"cannot export '{g.name}' as an FMU: algebraic unknowns {d.z_names[:4]} (elements "
            f"{', '.join(who)}); casadi's FMU does not solve algebraic equations: add a small "
            "compliance (C) or resistance (R) so that every storage is in integral causality")
    for e in d.events:
        if e.direction == 0:
            raise FMUExportError(
                f"cannot export '{g.name}' as an FMU: event '{e.name}' of element '{e.element}' fires on "
                "either crossing, and an FMU when-clause fires on one sign change; give it direction -1 or +1")


def _select_outputs(model, outputs: Sequence[str] | None) -> list[SeriesInfo]:
    import difflib
    cat = series_catalog(model.graph, series_names(model.dae))
    if outputs is None:
        return list(cat.values())
    chosen = []
    for n in outputs:
        if n not in cat:
            close = difflib.get_close_matches(n, list(cat), n=3)
            raise FMUExportError(f"export_fmu: no series '{n}' in '{model.graph.name}'; close names: {close}")
        chosen.append(cat[n])
    return chosen


def _build(spec: _Spec, name: str, t_end: float, tolerance: float) -> cs.DaeBuilder:
    """The DaeBuilder of a validated model (see the module docstring for the mapping)."""
    d = spec.model.dae
    dae = cs.DaeBuilder(name)
    t = dae.add("t", "independent")
    P = []
    for n, v in zip(d.p_names, spec.values):
        unit, doc, (lo, hi) = spec.param_info.get(n, ("1", "", (-math.inf, math.inf)))
        opts = {"start": float(v), "description": doc or f"parameter {n}"}
        opts.update({"min": float(lo)} if math.isfinite(lo) else {})
        opts.update({"max": float(hi)} if math.isfinite(hi) else {})
        if _fmi_unit(unit):
            opts["unit"] = _fmi_unit(unit)
        P.append(dae.add(n, "parameter", "tunable", opts))
    Pv = cs.vertcat(*P) if P else cs.MX(0, 1)
    x_mx, dx_names, scales, shifted = _states(dae, spec, Pv)
    f = cs.Function("f", [d.x, d.p, d.t], [d.ode, d.quad, d.y])
    ode, quad, y = f(x_mx, Pv, t)
    for k, n in enumerate(dx_names):
        dae.eq(dae.der(dae.var(n)), ode[k] / scales[k])
    q_mx = _quadratures(dae, d, quad, spec.nominals)
    values = _named_values(d, x_mx, q_mx, y)
    param_index = {n: i for i, n in enumerate(d.p_names)}
    for info in spec.outputs:
        if info.name in param_index:
            _check_parameter_output(d, info.name, param_index[info.name])
            continue  # the tunable parameter of that name carries the value
        expr = values[info.name] if info.source is None else info.sign * values[info.source]
        opts = {"description": info.description}
        if _fmi_unit(info.unit):
            opts["unit"] = _fmi_unit(info.unit)
        dae.eq(dae.add(info.name, "output", opts), expr)
    _events(dae, d, x_mx, Pv, t, dx_names, scales, shifted)
    dae.set_start_time(0.0)
    dae.set_stop_time(float(t_end))
    dae.set_tolerance(float(tolerance))
    return dae


def _states(dae, spec: _Spec, Pv) -> tuple[cs.MX, list[str], dict[int, float], set[int]]:
    """Add one FMU state per DAE state; return the DAE's state vector in FMU variables, the FMU
    states' names, their scales and the indices of the states carried as deviations from x0(p).

    An FMU state is ``(x - x0(p)) / scale`` (or ``x / scale`` when x0 is a constant), the scale
    being the state's nominal magnitude: casadi's FMU reports every nominal as 1, and an
    importer's absolute tolerance is ``rtol * nominal``.
    """
    d = spec.model.dae
    x0f = cs.Function("x0", [d.p], [d.x0, d.x_nominal])
    x0_num, nom = (np.array(v).ravel() for v in x0f(spec.values))
    dep_rows = set(cs.jacobian_sparsity(d.x0, d.p).row()) if d.p.numel() else set()
    x0_mx = x0f(Pv)[0] if d.p.numel() else cs.MX(x0_num)
    xs, names, scales = [], [], {}
    for i, n in enumerate(d.x_names):
        fmu_name = f"state({n})"
        scale = scales[i] = spec.nominals.get(n, float(abs(nom[i])) or 1.0)
        shifted = i in dep_rows
        v = dae.add(fmu_name, {"start": 0.0 if shifted else float(x0_num[i]) / scale, "description":
                               f"({n} - its initial value) / {scale:.6g}" if shifted else f"{n} / {scale:.6g}"})
        xs.append(x0_mx[i] + scale * v if shifted else scale * v)
        names.append(fmu_name)
    return (cs.vertcat(*xs) if xs else cs.MX(0, 1)), names, scales, dep_rows


def _quadratures(dae, d, quad, nominals: dict[str, float]) -> cs.MX:
    """The ledger quadratures as scaled FMU states starting at 0."""
    qs = []
    for k, n in enumerate(d.q_names):
        scale = nominals.get(n, 1.0)
        v = dae.add(f"state({n})", {"start": 0.0, "description": f"{n} / {scale:.6g} (integral from t = 0)"})
        dae.eq(dae.der(v), quad[k] / scale)
        qs.append(scale * v)
    return cs.vertcat(*qs) if qs else cs.MX(0, 1)


def _named_values(d, x_mx, q_mx, y) -> dict[str, cs.MX]:
    values: dict[str, cs.MX] = {}
    for i, n in enumerate(d.x_names):
        values[n] = x_mx[i]
    for i, n in enumerate(d.q_names):
        values[n] = q_mx[i]
    for i, n in enumerate(d.y_names):  # an output of the same name wins, as in a Result
        values[n] = y[i]
    return values


def _events(dae, d, x_mx, Pv, t, dx_names, scales: dict[int, float], shifted: set[int]) -> None:
    """Each DAE event as a when-clause re-initialising the FMU states it resets.

    casadi's FMU re-evaluates a when-condition at every event iteration, so a reset that
    leaves the indicator on the far side of zero (a floor impact: ``z`` is still -1e-14 after
    ``p := -e p``) would fire again at the same instant (tested: the ball came back with
    ``e**2 p``).  The condition is therefore "indicator past zero *and* still moving in the
    crossing direction": ``max(g, dg/dt) < 0`` for ``direction=-1`` (``min(g, dg/dt) > 0`` for
    +1), which fires once at a transversal crossing, as the engine's events do, and not again
    after the reset has reversed ``dg/dt``.
    """
    if not d.events:
        return
    index = {n: i for i, n in enumerate(d.x_names)}
    x0 = cs.Function("x0", [d.p], [d.x0])(Pv) if d.p.numel() else cs.MX(cs.DM(d.x0))
    for e in d.events:
        keys = list(e.reset)
        rate = cs.jtimes(e.indicator, d.x, d.ode) + cs.jacobian(e.indicator, d.t)
        fn = cs.Function("ev", [d.x, d.p, d.t], [e.indicator, rate, *[e.reset[k] for k in keys]])
        ind, dind, *new = fn(x_mx, Pv, t)
        eqs = []
        for k, val in zip(keys, new):
            i = index[k]
            eqs.append(dae.reinit(dx_names[i], ((val - x0[i]) if i in shifted else val) / scales[i]))
        dae.when(cs.fmax(ind, dind) < 0 if e.direction < 0 else cs.fmin(ind, dind) > 0, eqs)


# ----------------------------------------------------------------------------- files
def fmi_headers() -> str:
    """The directory holding the FMI 3.0 C headers (FMPy's ``c-code``)."""
    try:
        import fmpy
    except ImportError:
        raise FMUExportError("export_fmu needs the FMI 3.0 headers that ship with FMPy: pip install fmpy") from None
    d = os.path.join(os.path.dirname(fmpy.__file__), "c-code")
    if not os.path.isfile(os.path.join(d, "fmi3Functions.h")):
        raise FMUExportError(f"no fmi3Functions.h in {d}: reinstall fmpy (>= 0.3.20)")
    return d


@contextmanager
def _in_directory(path: str):
    """casadi writes the FMU sources into the working directory: work in a private one.
    (Changes the process's working directory for the duration: not thread-safe.)"""
    old = os.getcwd()
    os.chdir(path)
    try:
        yield
    finally:
        os.chdir(old)


def complete_model_description(xml_path: str, units: set[str], provenance: Mapping | None = None) -> None:
    """Make casadi's ``modelDescription.xml`` pass FMPy's validation (see the module docstring),
    name what generated it (``generationTool``, ``description``) and give the default
    experiment the output interval of the provenance's options (``stepSize``)."""
    tree = ET.parse(xml_path)
    root = tree.getroot()
    experiment = root.find("DefaultExperiment")
    if provenance and experiment is not None and provenance["options"].get("output_interval"):
        experiment.set("stepSize", repr(float(provenance["options"]["output_interval"])))
    root.set("variableNamingConvention", "flat")
    if provenance:
        root.set("generationTool", f"pbc-bond {provenance['pbc_bond']} (casadi {provenance['casadi']} DaeBuilder)")
        root.set("description", f"pbc-bond model '{provenance['model']}'; provenance: {PROVENANCE_FILE}")
    used = sorted(u for u in units if si_base_exponents(u) is not None)
    if used and root.find("UnitDefinitions") is None:
        defs = ET.Element("UnitDefinitions")
        for u in used:
            unit = ET.SubElement(defs, "Unit", {"name": u})
            ET.SubElement(unit, "BaseUnit", {b: str(e) for b, e in si_base_exponents(u).items()})
        me = root.find("ModelExchange")
        root.insert(list(root).index(me) + 1 if me is not None else 0, defs)
    variables = root.find("ModelVariables")
    structure = root.find("ModelStructure")
    states = {v.get("derivative") for v in variables if v.get("derivative")}
    listed = {u.get("valueReference") for u in structure.findall("InitialUnknown")}
    for v in variables:
        vr = v.get("valueReference")
        if vr in states and v.get("initial") == "calculated" and vr not in listed:
            structure.append(ET.Element("InitialUnknown", {"valueReference": vr}))
    order = {"Output": 0, "ContinuousStateDerivative": 1, "ClockedState": 2, "InitialUnknown": 3,
             "EventIndicator": 4}
    children = sorted(structure, key=lambda el: order.get(el.tag, 5))
    for el in list(structure):
        structure.remove(el)
    structure.extend(children)
    ET.indent(tree, space="    ")
    tree.write(xml_path, encoding="UTF-8", xml_declaration=True)


#: where in the FMU archive the provenance JSON (:func:`pbc_bond.io.provenance`) is stored
PROVENANCE_FILE = "extra/org.pbc-bond/provenance.json"


def _identifier(name: str) -> str:
    """``name`` as a casadi Function name: a letter, then letters, digits, single underscores."""
    ident = re.sub(r"_+", "_", re.sub(r"\W", "_", name)).strip("_")
    return ident if re.match(r"[A-Za-z]", ident) else f"m_{ident}".rstrip("_")


def _generate(dae: cs.DaeBuilder, ident: str, units: set[str], prov: Mapping) -> bytes:
    """Generate, complete, compile and pack the FMU in a private directory; its bytes."""
    work = tempfile.mkdtemp(prefix="pbc_bond_fmu_")
    try:
        with _in_directory(work):
            try:
                files = dae.export_fmu({"no_warning": True})
                complete_model_description(os.path.join(work, "modelDescription.xml"), units, prov)
                with open(os.path.join(work, "provenance.json"), "w") as fh:  # private scratch file
                    json.dump(prov, fh, indent=1)
                files["provenance.json"] = PROVENANCE_FILE
                files = dae.compile_fmu(files, {"include_dirs": [fmi_headers()]})
                packed = dae.pack_fmu(files, {"path": os.path.join(work, f"{ident}.fmu")})
            except RuntimeError as exc:
                raise FMUExportError(f"casadi could not build the FMU of '{prov['model']}': "
                                     f"{str(exc).strip().splitlines()[-1][:300]}") from None
        with open(packed, "rb") as fh:
            return fh.read()
    finally:
        shutil.rmtree(work, ignore_errors=True)


def export_fmu(model_or_graph, path, params: Mapping[str, float] | None = None,
               outputs: Sequence[str] | None = None, t_end: float = 1.0, tolerance: float = 1e-8,
               name: str | None = None, output_interval: float | None = None) -> Path:
    """Write an FMI 3.0 Model-Exchange FMU of a bond graph; returns its path.

    Parameters
    ----------
    model_or_graph : Model or BondGraph
    path : str or PathLike
        The ``.fmu`` file; checked before anything is built, written atomically.
    params : mapping, optional
        Parameter values (SI) overriding the graph's, validated as ``simulate`` does; they are
        the FMU parameters' start values (all stay tunable).
    outputs : sequence of str, optional
        Series to expose (names of ``Result.names``); default: all of them.
    t_end : float
        Stop time of the FMU's default experiment (s).
    tolerance : float
        Relative tolerance of the default experiment.
    name : str, optional
        Model identifier (default: the graph's name, made a C identifier).
    output_interval : float, optional
        The default experiment's ``stepSize`` (s): the output interval an importer should use
        (default: :func:`output_interval_for` the pilot run's steps).

    Notes
    -----
    The FMU carries its provenance (:func:`pbc_bond.io.provenance`: versions, model, options,
    the parameter values of the export) as JSON at :data:`PROVENANCE_FILE`, and names pbc-bond
    in ``generationTool``.

    Running it in FMPy: ``fmpy.simulate_fmu(path, output_interval=...)``.  FMPy's CVode takes
    at most 500 internal steps per output interval (fixed in fmpy 0.3) and uses a
    finite-difference Jacobian; a switching converter (the boost converter takes 388 000 steps
    in its 20 ms at rtol 1e-8) or the prototype's contact phases (more than 500 steps in
    200 us near t = 40.6 ms) need an output interval of about ``t_end / 40000``.

    Raises
    ------
    FMUExportError
        Algebraic unknowns, a two-sided event, an unknown output name, FMPy missing, or a
        casadi build failure (its message attached).
    OutputPathError
        A bad ``path``.

    Examples
    --------
    >>> from pbc_bond import BondGraph
    >>> from pbc_bond.components.generic import Se, R, C, One
    >>> g = BondGraph("rc").add(Se("V", e=5.0), R("R", r=1e3), C("C", c=1e-6), One("j"))
    >>> for a, b in (("V", "j"), ("j", "R"), ("j", "C")):
    ...     _ = g.connect(a, b)
    >>> from pbc_bond import export_fmu
    >>> path = export_fmu(g, "rc.fmu", t_end=5e-3)    # every parameter tunable, outputs as Result.names
    >>> import zipfile
    >>> "modelDescription.xml" in zipfile.ZipFile(path).namelist()
    True

    Run it with FMPy: ``fmpy.simulate_fmu("rc.fmu", output=["C.q"])``.
    """
    from .io import check_output_path, provenance, write_bytes
    target = check_output_path(path, (".fmu",), what="export_fmu(path)")
    if not (t_end > 0 and math.isfinite(t_end)):
        raise FMUExportError(f"export_fmu: t_end must be a positive number of seconds, not {t_end!r}")
    model = _as_model(model_or_graph)
    _check_exportable(model)
    values = np.asarray(model.parameters(params), float)
    nominals, steps = pilot_run(model, values, t_end, tolerance)
    spec = _Spec(model, values, _select_outputs(model, outputs), _parameter_info(model), nominals)
    interval = output_interval if output_interval is not None else output_interval_for(t_end, steps)
    ident = _identifier(name or model.graph.name)
    dae = _build(spec, ident, t_end, tolerance)
    units = {u for u in (_fmi_unit(i.unit) for i in spec.outputs) if u}
    units |= {u for u in (_fmi_unit(i[0]) for i in spec.param_info.values()) if u}
    prov = provenance(model.graph.name, {"t_end": t_end, "tolerance": tolerance, "output_interval": interval,
                                         "fmi": "3.0 model exchange"},
                      dict(zip(model.dae.p_names, values)))
    write_bytes(target, _generate(dae, ident, units, prov), what="export_fmu(path)")
    return target
