"""What an FMU of a bond graph contains: its variables and the casadi Functions of its equations.

One :class:`FmuContent` serves both FMI versions: the model description
(:mod:`pbc_bond.fmi.description`) lists its variables, and the C code generated from its
Functions (:mod:`pbc_bond.fmi.build`) runs behind the wrapper ``wrapper.c``.

* **Parameters**: every parameter of the graph, tunable, with its unit (``Parameter.unit``
  through :meth:`~pbc_bond.graph.BondGraph.parameter_table`), bounds and description.
* **States**: the DAE's states (named ``state(<name>)``), then its ledger quadratures
  (``<source>.supplied``, ``<R>.dissipated``, integrals) starting at 0.  A state whose
  initial value depends on parameters is ``initial="calculated"``: the FMU computes it from
  the parameters as :func:`pbc_bond.simulate` does; the others start at their value and may
  be set.  An importer's absolute tolerance of a state is ``rtol * nominal``; each state's
  nominal is its peak magnitude over a pilot run, but never below the engine's nominal
  (:func:`state_nominal`), and each quadrature's is its peak.
* **Outputs**: the columns of :meth:`pbc_bond.result.Result.to_csv` (or a selection).
* **State events** (``ctx.event``): an event indicator each, with its reset.
* **Relations** of the right-hand side (the ``x <= 0`` and ``x < width`` of a piecewise law:
  a contact's onset, a diode's knee, choked flow) are event indicators without a reset, as a
  Modelica tool makes every relation a zero-crossing function: the importer's integrator
  stops at each breakpoint and restarts past it instead of stepping across the kink.  The
  relations are evaluated as they are (not frozen between events), so the FMU's equations
  are exactly the engine's.
* **Time events**: the clock edges the elements declare (:attr:`pbc_bond.element.Element.time_events`),
  and the stop parameter's time (a catalogued model's ``t_end``), at which the FMU requests
  termination unless the importer's own stop time comes first.
* **Inputs** (a subsystem as a component): the values a boundary source imposes (a
  reservoir's pressure and temperature, an effort or flow source's value, or the boundary
  source :func:`pbc_bond.fmi.ports.close_ports` puts on an exposed port) become FMU inputs
  (:func:`port_inputs`); the conjugate variables at its port (the bond's flows or efforts) are
  outputs.  The source keeps its causality, so the boundary causality is the one SCAP gave the
  closed model: no derivative causality or algebraic loop appears inside.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import casadi as cs
import numpy as np

from ..errors import FMUExportError
from ..series import SeriesInfo, series_catalog
from .units import fmi_unit


@dataclass
class Variable:
    """One FMU variable (a Float64 / Real)."""

    name: str
    description: str = ""
    unit: str | None = None
    start: float | None = None
    min: float | None = None
    max: float | None = None
    nominal: float | None = None
    calculated: bool = False  # a state computed from the parameters at initialisation


@dataclass
class FmuContent:
    """The variables (in value-reference order after ``time``) and the equations of an FMU."""

    ident: str
    parameters: list[Variable]
    inputs: list[Variable]
    states: list[Variable]
    outputs: list[Variable]
    indicators: list[Variable]
    directions: list[int]  # of the events with a reset (the first ones of ``indicators``)
    clock_phases: list[int]
    functions: list[cs.Function]
    aliases: dict[str, str] = field(default_factory=dict)
    #: index in :attr:`parameters` of the stop parameter (the FMU requests termination at its
    #: value: :class:`pbc_bond.fmi.aliases.Alias` ``stop``), -1 if none
    stop: int = -1
    #: per parameter, the index of the parameter whose value it takes unless the importer sets
    #: it (:attr:`pbc_bond.fmi.aliases.Alias.follows`), -1 for none
    follows: list[int] = field(default_factory=list)

    @property
    def units(self) -> set[str]:
        """Every unit a variable uses (``"s"``: time)."""
        return {"s"} | {v.unit for v in (*self.parameters, *self.inputs, *self.states, *self.outputs) if v.unit}


def series_names(dae) -> list[str]:
    """The series names of a Result of ``dae``, in its order (states, algebraic unknowns and
    quadratures first, an output of the same name replacing a state; then the outputs)."""
    y = set(dae.y_names)
    eager = [n for n in dae.x_names if n not in y]
    eager += [n for n in dae.z_names if n not in y and n not in eager]
    eager += [n for n in dae.q_names if n not in eager]
    return eager + [n for n in dae.y_names if n not in eager]


def check_exportable(model) -> None:
    """Refuse algebraic unknowns and two-sided events, naming the elements."""
    d, g = model.dae, model.graph
    if d.z.numel():
        bonds = {n.rsplit(".", 1)[0] for n in d.z_names}
        who = sorted({end.element for b in g.bonds if b.name in bonds for end in (b.tail, b.head)})
        raise FMUExportError(
            f"cannot export '{g.name}' as an FMU: algebraic unknowns {d.z_names[:4]} (elements "
            f"{', '.join(who)}); the FMU does not solve algebraic equations: add a small "
            "compliance (C) or resistance (R) so that every storage is in integral causality")
    for e in d.events:
        if e.direction == 0:
            raise FMUExportError(
                f"cannot export '{g.name}' as an FMU: event '{e.name}' of element '{e.element}' fires on "
                "either crossing, and the FMU's event condition is one-sided; give it direction -1 or +1")


def select_outputs(model, outputs: Sequence[str] | None) -> list[SeriesInfo]:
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


def parameter_info(model) -> dict[str, tuple[str, str, tuple[float, float]]]:
    """``{parameter: (unit, doc, bounds)}`` from the graph's parameter table and the DAE's checks."""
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


def _finite(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def relations(expr: cs.SX, limit: int = 5000) -> list[cs.SX]:
    """The distinct relations ``a <= b``, ``a < b`` in ``expr``, each as ``a - b`` (a relation
    ``a > b`` is casadi's ``b < a``); at most ``limit``."""
    seen, found = set(), []
    stack = [expr[i] for i in range(expr.numel())]
    while stack:
        x = stack.pop()
        h = x.element_hash()
        if h in seen or x.is_leaf():
            continue
        seen.add(h)
        if x.op() in (cs.OP_LE, cs.OP_LT):
            diff = x.dep(0) - x.dep(1)
            if not any(cs.is_equal(diff, f, 64) for f in found):
                found.append(diff)
                if len(found) > limit:
                    break
        stack.extend(x.dep(k) for k in range(x.n_dep()))
    return [cs.SX(f) for f in found]


def port_inputs(model, ports: Sequence[str]) -> tuple[list[str], list[str]]:
    """The DAE parameters a boundary source of each of ``ports`` imposes (the FMU's inputs) and
    the series of its bond (the outputs conjugate to them).

    A port is named by its source element (role ``source``, one port of fixed causality: a
    reservoir, an effort or a flow source).  A value given as a graph-level parameter (the
    supply's ``p = p_supply``) makes that parameter the input; it must not set an initial state.
    """
    from ..element import Role
    d, g = model.dae, model.graph
    index = {n: k for k, n in enumerate(d.p_names)}
    inputs, conjugates = [], []
    for name in ports:
        el = g.elements.get(name)
        if el is None or el.role != Role.SOURCE or len(el.ports) != 1 or not el.fixed_causality():
            sources = sorted(n for n, e in g.elements.items() if e.role == Role.SOURCE and len(e.ports) == 1)
            raise FMUExportError(f"port '{name}' of '{g.name}': name an exposed port or a boundary source element (a "
                                 f"reservoir, an effort or flow source); this graph's sources: "
                                 f"{', '.join(sources) or '(none)'}, exposed ports: {', '.join(sorted(g.exposed)) or '(none)'}")
        for prm in el.PARAMS:
            value = el.values.get(prm.name, prm.default)
            key = f"{name}.{prm.name}"
            if isinstance(value, cs.SX):
                if not value.is_symbolic():
                    raise FMUExportError(f"port '{name}': its {prm.name} is an expression ({str(value)[:60]}), "
                                         "not one parameter: it cannot be an input")
                key = value.name()
            if key not in index:
                continue
            if cs.jacobian_sparsity(d.x0, d.p[index[key]]).nnz():
                raise FMUExportError(f"port '{name}': {key} also sets an initial state; it cannot be an input")
            if key not in inputs:
                inputs.append(key)
        (port,) = el.ports
        bond = g.connections[(name, port)]
        conjugates.append(bond.name)
    return inputs, conjugates


def _clock_function(model, p: cs.SX) -> tuple[cs.SX, list[int]]:
    """The elements' time events as one vector ``[period, phase, phase, ..., period, ...]``."""
    parts, phases = [], []
    for el in model.graph.elements.values():
        for ev in el.time_events:
            parts += [ev.period, *ev.phases]
            phases.append(len(ev.phases))
    expr = cs.vertcat(*[cs.SX(v) if not isinstance(v, cs.SX) else v for v in parts]) if parts else cs.SX(0, 1)
    free = [s for s in cs.symvar(expr) if not any(cs.is_equal(s, q) for q in cs.symvar(p))] if parts else []
    if free:
        raise FMUExportError(f"cannot export '{model.graph.name}': a clock's time events depend on {free[:3]}, "
                             "which are not parameters of the graph")
    return expr, phases


def _of_fmu_parameters(f: cs.Function, p_of_P: cs.SX, P: cs.SX, fmu_args: list, seed: cs.SX) -> cs.Function:
    """``f`` with its graph-parameter argument ``p`` replaced by the FMU's parameters ``P``."""
    names = f.name_in()
    ins = [P if n == "p" else {"x": fmu_args[0], "t": fmu_args[2], "u": fmu_args[3], "seed": seed}[n] for n in names]
    call = [p_of_P if n == "p" else a for n, a in zip(names, ins)]
    return cs.Function(f.name(), ins, f.call(call), names, f.name_out())


def state_nominal(peak: float | None, engine: float) -> float:
    """The FMU nominal of a state: its pilot-run ``peak`` magnitude, but not below the engine's
    nominal ``engine`` (the scale :func:`pbc_bond.simulate` integrates it at).

    A state that stays near zero for most of the run and moves only in brief excursions that
    the pilot's sampling may miss (a check-valve disk's momentum: 5e-10 sampled at 201 instants,
    against ``m * 1 m/s`` = 3e-8 and peaks of 8e-7 and 1.7e-6 sampled at 20001 and 40001) would
    otherwise get an absolute tolerance at round-off level (``rtol * peak``), where the
    importer's integrator chases the noise of the disk's stiff seat mode into mxstep or
    error-test failures; the engine's own absolute tolerance there is ``atol * engine``, so the
    FMU is never asked for more.
    """
    scale = abs(engine) if math.isfinite(engine) else 0.0
    if peak is not None and math.isfinite(peak):
        scale = max(scale, abs(peak))
    return scale or 1.0


def build_content(model, values: np.ndarray, outputs: list[SeriesInfo], nominals: dict[str, float],
                  ident: str, aliases: Sequence = (), inputs: Sequence[str] = ()) -> FmuContent:
    """The FMU's variables and equations (see the module docstring).

    ``aliases`` (:class:`pbc_bond.fmi.aliases.Alias`): model parameters that replace the graph
    parameters they set; the FMU's parameters are these, then the graph's others.  ``inputs``:
    DAE parameters that are FMU inputs instead (:func:`port_inputs`).
    """
    d = model.dae
    info = parameter_info(model)
    nq = d.quad.numel()
    q = cs.SX.sym("q", nq)
    u = cs.SX.sym("u", len(inputs))
    x_full = cs.vertcat(d.x, q)
    ode_full = cs.vertcat(d.ode, d.quad)

    index = {n: k for k, n in enumerate(d.p_names)}
    aliases = [a for a in aliases if all(t in index for t in a.targets)]
    driven = {t: k for k, a in enumerate(aliases) for t in a.targets}
    fed = {n: j for j, n in enumerate(inputs)}
    if set(fed) & set(driven):
        raise FMUExportError(f"export_fmu: {sorted(set(fed) & set(driven))} cannot be both an input and a parameter")
    ins = []
    for n in inputs:
        unit, doc, _ = info.get(n, ("1", "", None))
        ins.append(Variable(n, doc or f"input {n}", fmi_unit(unit), float(values[index[n]])))
    params = []
    stop = -1
    for a in aliases:
        lo, hi = a.bounds
        start = float(values[index[a.targets[0]]]) if a.targets else float(a.value)
        if a.stop:
            if stop >= 0:
                raise FMUExportError(f"export_fmu: two stop parameters, {params[stop].name} and {a.name}")
            stop = len(params)
        params.append(Variable(a.name, a.doc or f"parameter {a.name}", fmi_unit(a.unit), start, _finite(lo), _finite(hi)))
    own = [k for k, n in enumerate(d.p_names) if n not in driven and n not in fed]
    for k in own:
        n, v = d.p_names[k], values[k]
        unit, doc, (lo, hi) = info.get(n, ("1", "", (-math.inf, math.inf)))
        params.append(Variable(n, doc or f"parameter {n}", fmi_unit(unit), float(v), _finite(lo), _finite(hi)))
    at = {v.name: k for k, v in enumerate(params)}
    follows = [at.get(a.follows, -1) if a.follows else -1 for a in aliases] + [-1] * (len(params) - len(aliases))
    P = cs.SX.sym("P", len(params))
    slot = {k: len(aliases) + j for j, k in enumerate(own)}
    p_of_P = cs.vertcat(*[P[driven[n]] if n in driven else u[fed[n]] if n in fed else P[slot[k]]
                          for k, n in enumerate(d.p_names)]) if d.p_names else cs.SX(0, 1)

    cat = series_catalog(model.graph, series_names(d))
    x0f = cs.Function("x0", [d.p], [d.x0, d.x_nominal])
    x0_num, nom = (np.array(v).ravel() for v in x0f(values))
    dep_rows = set(cs.jacobian_sparsity(d.x0, d.p).row()) if d.p.numel() else set()
    states = []
    for i, n in enumerate(d.x_names):
        unit = fmi_unit(cat[n].unit) if n in cat else None
        scale = state_nominal(nominals.get(n), float(nom[i]))
        states.append(Variable(f"state({n})", f"state {n}", unit, float(x0_num[i]), nominal=scale,
                               calculated=i in dep_rows))
    for n in d.q_names:
        unit = fmi_unit(cat[n].unit) if n in cat else None
        states.append(Variable(f"state({n})", f"{n} (integral from t = 0)", unit, 0.0, nominal=nominals.get(n, 1.0)))

    values_of: dict[str, cs.SX] = {}
    for i, n in enumerate(d.x_names):
        values_of[n] = d.x[i]
    for i, n in enumerate(d.q_names):
        values_of[n] = q[i]
    for i, n in enumerate(d.y_names):  # an output of the same name wins, as in a Result
        values_of[n] = d.y[i]
    param_index = {n: i for i, n in enumerate(d.p_names)}
    outs, out_exprs = [], []
    for s in outputs:
        if s.name in param_index:
            k = param_index[s.name]
            if s.name in d.y_names and not cs.is_equal(d.y[d.y_names.index(s.name)], d.p[k], 2):
                raise FMUExportError(f"cannot export: output '{s.name}' differs from the parameter of the same "
                                     "name; an FMU needs distinct names: rename the element's output")
            continue  # the tunable parameter of that name carries the value
        out_exprs.append(values_of[s.name] if s.source is None else s.sign * values_of[s.source])
        outs.append(Variable(s.name, s.description, fmi_unit(s.unit)))
    y = cs.vertcat(*out_exprs) if out_exprs else cs.SX(0, 1)

    indicators, directions, resets, ind = [], [], [], []
    index = {n: i for i, n in enumerate(d.x_names)}
    for e in d.events:
        indicators.append(Variable(f"indicator({e.name})", f"event indicator of {e.element} ({e.name})"))
        directions.append(int(e.direction))
        ind.append(e.indicator)
        after = [d.x[i] for i in range(d.x.numel())]
        for k, val in e.reset.items():
            after[index[k]] = val
        resets.append(cs.vertcat(*after, q))
    g = cs.vertcat(*ind) if ind else cs.SX(0, 1)
    rate = (cs.jtimes(g, d.x, d.ode) + cs.jacobian(g, d.t)) if ind else cs.SX(0, 1)
    kinks = relations(d.ode)
    for k, r in enumerate(kinks):
        indicators.append(Variable(f"indicator(relation {k})", f"breakpoint of a piecewise law: {str(r)[:120]}"))
    g = cs.vertcat(g, *kinks)
    clock, phases = _clock_function(model, d.p)

    args = [x_full, d.p, d.t, u]
    names = ["x", "p", "t", "u"]
    fmu_args = [x_full, P, d.t, u]
    dense = cs.densify
    seed = cs.SX.sym("seed", x_full.numel() + u.numel())
    rhs_y = cs.vertcat(ode_full, y)
    fns = [
        cs.Function("pbc_eval", args, [dense(ode_full), dense(y), dense(cs.vertcat(g, rate))], names,
                    ["dx", "y", "z"]),
        cs.Function("pbc_reset", args, [dense(cs.vertcat(*resets)) if resets else cs.SX(0, 1)], names, ["x_after"]),
        cs.Function("pbc_x0", [d.p], [dense(cs.vertcat(d.x0, cs.SX.zeros(nq)))], ["p"], ["x0"]),
        cs.Function("pbc_jvp", [*args, seed], [dense(cs.jtimes(rhs_y, cs.vertcat(x_full, u), seed))],
                    [*names, "seed"], ["jv"]),
        cs.Function("pbc_clock", [d.p], [dense(clock)], ["p"], ["clock"]),
    ]
    # the same functions of the FMU's parameters (the model's aliases, then the graph's others)
    fns = [_of_fmu_parameters(f, p_of_P, P, fmu_args, seed) for f in fns]
    return FmuContent(ident, params, ins, states, outs, indicators, directions, phases, fns,
                      {t: a.name for a in aliases for t in a.targets}, stop, follows)
