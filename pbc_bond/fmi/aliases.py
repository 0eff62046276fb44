"""A catalogued model's parameters (``pbc-bond params MODEL``) as the FMU's parameters.

A model's builder turns its parameters (``V_in``, ``L``, ``duty``...) into the graph's: a
graph-level parameter of the same name (``L2`` of the PBC), or an element parameter that
takes the value as it is (``V_in`` -> ``V_in.e``, ``L`` -> ``L.m``, or both inductors of a
Cuk converter).  :func:`registry_aliases` finds which, by building the graph again with each
parameter moved by a relative 1e-3 and reading which graph parameters moved to exactly that
value; the FMU then has one tunable parameter under the model's name, unit, bounds and doc,
driving those graph parameters.  A parameter that moves no graph parameter (a clock's period
built into its law) or moves one to another value (a derived geometry) cannot be tuned in the
FMU without rebuilding the model: it is reported, with its value fixed at the export.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

STEP = 1e-3


@dataclass(frozen=True)
class Alias:
    """A model parameter the FMU carries, and the graph parameters it sets (SI values)."""

    name: str
    unit: str
    doc: str
    bounds: tuple[float, float]
    targets: tuple[str, ...]


@dataclass
class RegistryParameters:
    """The model's parameters sorted by what the FMU can do with them."""

    aliases: list[Alias] = field(default_factory=list)
    #: ``{name: why}``: numeric parameters fixed at the export
    fixed: dict[str, str] = field(default_factory=dict)


def _numeric(table) -> dict[str, float]:
    return {n: float(v) for n, (v, _) in table.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}


def registry_aliases(entry, values: dict, graph) -> RegistryParameters:
    """Which of ``entry``'s numeric parameters the FMU of ``graph`` (built from ``values``) can
    tune, and which graph parameters each one sets (see the module docstring)."""
    out = RegistryParameters()
    base = _numeric(graph.parameter_table())
    for p in entry.parameters.values():
        if p.choices:
            continue
        if p.name == "t_end":
            out.fixed[p.name] = "the default experiment's stop time"
            continue
        v = float(values[p.name])
        if p.name in graph.params:
            out.aliases.append(Alias(p.name, p.unit, p.doc, p.bounds, (p.name,)))
            continue
        moved = v * (1 + STEP) if v else STEP
        try:
            p.check(moved, entry.name)
        except Exception:
            moved = v * (1 - STEP) if v else -STEP
        other = _numeric(entry.builder({**values, p.name: moved}).parameter_table())
        changed = {n: other.get(n) for n in set(base) | set(other) if base.get(n) != other.get(n)}
        if not changed:
            out.fixed[p.name] = "it sets no graph parameter: unused by this structure, or built into a law (a clock's)"
        elif all(base.get(n) == v and w is not None and math.isclose(w, moved, rel_tol=1e-15, abs_tol=0.0)
                 for n, w in changed.items()):
            out.aliases.append(Alias(p.name, p.unit, p.doc, p.bounds, tuple(sorted(changed))))
        else:
            out.fixed[p.name] = f"the graph parameters it sets are derived from it ({', '.join(sorted(changed)[:3])})"
    return out
