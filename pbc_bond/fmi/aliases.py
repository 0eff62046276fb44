"""A catalogued model's parameters (``pbc-bond params MODEL``) as the FMU's parameters.

A model's builder turns its parameters (``V_in``, ``L``, ``duty``...) into the graph's: a
graph-level parameter of the same name (``L2`` of the PBC), or an element parameter that
takes the value as it is (``V_in`` -> ``V_in.e``, ``L`` -> ``L.m``, or both inductors of a
Cuk converter).  :func:`registry_aliases` finds which, by building the graph again with each
parameter moved by a relative 1e-3 and reading which graph parameters moved to exactly that
value; the FMU then has one tunable parameter under the model's name, unit, bounds and doc,
driving those graph parameters.

Every numeric parameter of ``params`` is an FMU parameter:

* ``t_end`` (the simulated time) is the FMU's *stop parameter*: the default experiment's
  ``stopTime``, and a time event at which the FMU requests termination when the importer
  integrates past it (:attr:`Alias.stop`).
* A parameter the model's equations do not contain in the structure built (the prototype's
  exhaust piston ``m_piston``/``b_piston`` with ``exhaust=fixed``; the Cuk coupling capacitor
  ``C1`` of ``buck_boost``) is an *inert* parameter: tunable, changing nothing, its description
  saying which option value would use it (:func:`used_with`).  Inert means checked: the
  model compiled with the value moved has the same equations (:func:`_same_equations`).
* A parameter whose default follows another one (the prototype's ``p_tank0``, by default
  ``p_supply``) follows it in the FMU too, unless the importer sets it (:func:`follower`).
* A parameter whose graph parameters are derived from it (a geometry), or that is built into a
  law, cannot be tuned without rebuilding the model: it is reported, fixed at the export.

The options (choice parameters: ``exhaust``, ``check_valve``, ``set``...) select the
structure the FMU is built from; they are no FMU variables: the FMU records them
(:func:`structure`) in its description, annotations and provenance.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

STEP = 1e-3


@dataclass(frozen=True)
class Alias:
    """A model parameter the FMU carries, and the graph parameters it sets (SI values).

    ``targets`` empty: the parameter sets no graph parameter: the stop parameter
    (``stop``: the FMU requests termination at that time) or an inert one, starting at
    ``value``.
    """

    name: str
    unit: str
    doc: str
    bounds: tuple[float, float]
    targets: tuple[str, ...]
    value: float | None = None
    stop: bool = False
    #: the FMU parameter whose value this one takes unless the importer sets it (a default that
    #: follows another parameter: the prototype's ``p_tank0`` follows ``p_supply``)
    follows: str | None = None


@dataclass
class RegistryParameters:
    """The model's parameters sorted by what the FMU can do with them."""

    aliases: list[Alias] = field(default_factory=list)
    #: ``{name: why}``: numeric parameters fixed at the export
    fixed: dict[str, str] = field(default_factory=dict)
    #: ``{option: value}``: the choices the FMU's structure was built with
    structure: dict[str, str] = field(default_factory=dict)

    @property
    def inert(self) -> list[str]:
        """The parameters that are FMU parameters but change nothing in this structure."""
        return [a.name for a in self.aliases if not a.targets and not a.stop]


def _numeric(table) -> dict[str, float]:
    return {n: float(v) for n, (v, _) in table.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}


def structure(entry, values: dict) -> dict[str, str]:
    """``{option: value}`` of ``entry``'s choice parameters in ``values``."""
    return {p.name: str(values[p.name]) for p in entry.parameters.values() if p.choices}


def used_with(entry, values: dict, name: str) -> list[str]:
    """The ``option=value`` settings (one option changed from ``values``) whose graph declares
    a parameter ``name``."""
    found = []
    for p in entry.parameters.values():
        for choice in p.choices:
            if choice != values[p.name] and name in entry.builder({**values, p.name: choice}).params:
                found.append(f"{p.name}={choice}")
    return found


def follower(entry, values: dict, name: str) -> str | None:
    """The numeric parameter whose value ``name``'s default takes as it is (``p_tank0``:
    ``p_supply``), if ``name`` has such a default and is at it in ``values``; else None."""
    p = entry.parameters[name]
    if not callable(p.default) or p.default(values) != values[name]:
        return None
    for q in entry.parameters.values():
        if q.name == name or q.choices:
            continue
        v = float(values[q.name])
        moved = v * (1 + STEP) if v else STEP
        if p.default({**values, q.name: moved}) == moved:
            return q.name
    return None


def _same_equations(g1, g2) -> bool:
    """Whether two graphs compile to the same equations: the same states, parameters and outputs,
    and the same right-hand side and outputs at two points near the start."""
    import casadi as cs
    from ..simulate import Model
    d1, d2 = Model(g1).dae, Model(g2).dae
    if (d1.x_names, d1.p_names, d1.y_names, d1.q_names) != (d2.x_names, d2.p_names, d2.y_names, d2.q_names):
        return False
    if d1.z.numel() or d2.z.numel():
        return False
    p = np.asarray(Model(g1).parameters(), float)
    if not np.array_equal(p, np.asarray(Model(g2).parameters(), float)):
        return False
    out = []
    for d in (d1, d2):
        f = cs.Function("f", [d.x, d.p, d.t], [cs.vertcat(d.ode, d.quad, d.y)])
        x0 = np.array(cs.Function("x0", [d.p], [d.x0])(p)).ravel()
        out.append([np.array(f(x0 * s, p, t)).ravel() for s, t in ((1.0, 0.0), (1.01, 1e-3))])
    return all(np.array_equal(a, b, equal_nan=True) for a, b in zip(*out))


def registry_aliases(entry, values: dict, graph) -> RegistryParameters:
    """Which of ``entry``'s numeric parameters the FMU of ``graph`` (built from ``values``) can
    tune, and which graph parameters each one sets (see the module docstring)."""
    out = RegistryParameters(structure=structure(entry, values))
    base = _numeric(graph.parameter_table())
    for p in entry.parameters.values():
        if p.choices:
            continue
        v = float(values[p.name])
        if p.name == "t_end":
            out.aliases.append(Alias(p.name, p.unit, f"{p.doc}: the FMU requests termination at this time "
                                     "(the default experiment's stop time)", p.bounds, (), v, stop=True))
            continue
        lead = follower(entry, values, p.name)
        doc = f"{p.doc}; takes {lead}'s value unless set" if lead else p.doc
        if p.name in graph.params:
            out.aliases.append(Alias(p.name, p.unit, doc, p.bounds, (p.name,), follows=lead))
            continue
        moved = v * (1 + STEP) if v else STEP
        try:
            p.check(moved, entry.name)
        except Exception:
            moved = v * (1 - STEP) if v else -STEP
        other_graph = entry.builder({**values, p.name: moved})
        other = _numeric(other_graph.parameter_table())
        changed = {n: other.get(n) for n in set(base) | set(other) if base.get(n) != other.get(n)}
        if not changed and _same_equations(graph, other_graph):
            where = used_with(entry, values, p.name)
            use = f"used only with {' or '.join(where)}" if where else f"not used by {entry.name}'s equations"
            this = sorted({w.split("=")[0] for w in where})
            now = f" (this FMU: {', '.join(f'{k}={out.structure[k]}' for k in this)})" if this else ""
            out.aliases.append(Alias(p.name, p.unit, f"{p.doc}; {use}{now}: setting it changes nothing",
                                     p.bounds, (), v))
        elif not changed:
            out.fixed[p.name] = "it sets no graph parameter but changes the equations: built into a law (a clock's)"
        elif all(base.get(n) == v and w is not None and math.isclose(w, moved, rel_tol=1e-15, abs_tol=0.0)
                 for n, w in changed.items()):
            out.aliases.append(Alias(p.name, p.unit, doc, p.bounds, tuple(sorted(changed)), follows=lead))
        else:
            out.fixed[p.name] = f"the graph parameters it sets are derived from it ({', '.join(sorted(changed)[:3])})"
    return out
