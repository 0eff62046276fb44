"""Analogues: the same bond graph in another energy domain.

The effort/flow analogy maps a one-dimensional power domain onto another (voltage <-> force <->
pressure, current <-> velocity <-> volume flow).  :func:`analogue` works in three passes:

1. **Reflection through transformers** (only for graphs with elements that carry their own
   rule, such as gas volumes, or with ``reflect=True``).  A mechanical part that meets the
   rest of the graph only through transformers of one modulus ``A`` (a ball on its bore area,
   a valve disk on its face) is moved to the other side: the transformers disappear and each
   element of the part is replaced by :meth:`~pbc_bond.element.Element.reflected`: mass
   ``m -> m/A^2`` (the PBC's "inductor"), damper ``b -> b/A^2``, spring ``c -> c A^2``,
   force ``F -> F/A``.
2. **Elements with their own rule** (thermofluid elements; any multibond element must have
   one) are replaced by the one-dimensional sub-graph their
   :meth:`~pbc_bond.element.Element.analogue_part` hook returns;
   the rules live with the components: gas volume -> capacitance ``V/(gamma p)`` at its
   operating point (or the adiabatic law with that slope); orifice -> behavioural resistor
   with the same flow law (so a vent whose area follows the ball position becomes a switch
   driven by the integral of the inductor current, and a check valve a diode); gas column ->
   inductance ``rho l / A``; reservoir -> effort source.  Operating points default to each
   element's state at t = 0 and can be overridden (``operating_point={"cell.V2": (p, T)}``,
   ``volumes={...}``).
3. **Domain substitution**: every element is copied into the target domain
   (:meth:`~pbc_bond.element.Element.copy` with ``domain=``, which replaces the attributes its
   class lists in :attr:`~pbc_bond.element.Element.DOMAIN_ATTRIBUTES`) and keeps its law and
   parameters, every bond its
   direction (except where a replaced two-port needs its ports oriented through it; only
   bonds whose other end does not care are flipped), so linear graphs give identical
   responses in both domains.

An element with no rule is refused by name.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Mapping

import networkx as nx

from .domains import ALL_DOMAINS, TRANSLATION, VOLUME_FLOW, Domain
from .element import Element, Family
from .errors import BondGraphError
from .graph import BondGraph, PortRef

#: the default error bound of an analogue's validity ranges (relative)
VALIDITY_BOUND = 0.01


def ratio_range(error: Callable[[float], float], bound: float, lo: float = 1e-6, hi: float = 1e6) -> tuple[float, float]:
    """The interval ``[r_lo, r_hi]`` around 1 on which ``error(r) <= bound`` (``error(1) = 0``,
    growing away from 1), found by bisection in ``log r``; an end that never reaches the
    bound is ``lo`` or ``hi``."""
    def edge(far: float) -> float:
        if error(far) <= bound:
            return far
        a, b = 0.0, math.log(far)  # error(exp(a)) <= bound < error(exp(b))
        for _ in range(80):
            m = 0.5 * (a + b)
            a, b = (m, b) if error(math.exp(m)) <= bound else (a, m)
        return math.exp(a)
    return edge(lo), edge(hi)


@dataclass(frozen=True)
class Linearisation:
    """Where one element's analogue rule holds.

    Attributes
    ----------
    element : str
        The element of the original graph.
    rule : str
        What it became (``"capacitor, isentropic law"``).
    held : str
        What the rule holds at the operating point (a temperature, a reference density).
    operating_point : dict
        ``{"p": Pa, "T": K}`` of that point.
    error : str
        The error that is bounded, as a function of ``p / p_op``.
    ratio_range : tuple
        ``(lo, hi)`` of ``p / p_op`` over which that error is at most ``bound``.
    bound : float
        The relative error bound.
    """

    element: str
    rule: str
    held: str
    operating_point: dict
    error: str
    ratio_range: tuple[float, float]
    bound: float

    @property
    def pressure_range(self) -> tuple[float, float]:
        """The range of pressures (Pa) over which the error is at most ``bound``."""
        p = self.operating_point["p"]
        return p * self.ratio_range[0], p * self.ratio_range[1]

    def holds_at(self, p: float) -> bool:
        lo, hi = self.pressure_range
        return lo <= p <= hi

    def as_dict(self) -> dict:
        lo, hi = self.pressure_range
        return {"element": self.element, "rule": self.rule, "held": self.held,
                "operating_point": dict(self.operating_point), "error": self.error,
                "bound": self.bound, "p_min_Pa": lo, "p_max_Pa": hi}


@dataclass
class AnalogueValidity:
    """What an analogue linearised, and where (``graph.validity`` of :func:`analogue`'s result).

    ``exact`` is True when no rule linearised anything (a linear graph mapped between
    one-dimensional domains responds identically)."""

    linearisations: list[Linearisation] = field(default_factory=list)
    bound: float = VALIDITY_BOUND
    #: conditions an exact rule needs (``law="exact"``), one sentence each
    conditions: list[str] = field(default_factory=list)

    @property
    def exact(self) -> bool:
        return not self.linearisations

    def outside(self, pressures: Mapping[str, object]) -> dict[str, list[float]]:
        """``{element: [pressures outside its range]}`` for ``pressures = {element: p or array}``
        (the original graph's element names, e.g. the pneumatic model's ``result[f"{el}.p"]``)."""
        import numpy as np
        out: dict[str, list[float]] = {}
        for rec in self.linearisations:
            if rec.element in pressures:
                p = np.atleast_1d(np.asarray(pressures[rec.element], float))
                lo, hi = rec.pressure_range
                bad = p[(p < lo) | (p > hi)]
                if bad.size:
                    out.setdefault(rec.element, []).extend(float(x) for x in bad)
        return out

    def table(self) -> str:
        """One line per linearised element."""
        if self.exact:
            return "\n".join(["exact: no element was linearised", *(f"exact while {c}" for c in self.conditions)])
        lines = [f"exact while {c}" for c in self.conditions]
        for r in self.linearisations:
            lo, hi = r.pressure_range
            lines.append(f"{r.element}: {r.rule}; holds {r.held} (p = {r.operating_point['p'] / 1e3:.4g} kPa, "
                         f"T = {r.operating_point['T']:.4g} K); {r.error} <= {100 * r.bound:g} % for "
                         f"p in [{lo / 1e3:.4g}, {hi / 1e3:.4g}] kPa")
        return "\n".join(lines)


class PartContext:
    """What an element's :meth:`~pbc_bond.element.Element.analogue_part` hook may ask:
    operating points of the graph; and where it tells what its rule linearised
    (:meth:`linearised`)."""

    def __init__(self, graph: BondGraph, points: Mapping[str, tuple], volumes: Mapping[str, object],
                 capacitance: str = "isentropic", bound: float = VALIDITY_BOUND, law: str = "linearised") -> None:
        if law not in ("linearised", "exact"):
            raise BondGraphError(f"analogue: law must be 'linearised' or 'exact', not {law!r}")
        self.g, self._points, self._volumes = graph, dict(points), dict(volumes)
        #: "linearised" (flow = volume flow at a reference density, default) or "exact" (flow =
        #: enthalpy flow: a rigid gas volume is exactly the capacitor V/(gamma-1))
        self.law = law
        #: "linear" (small-signal V/(gamma p)) or "isentropic" (the same slope, adiabatic law)
        self.capacitance = capacitance
        #: the relative error bound of the validity ranges
        self.bound = bound
        self.validity = AnalogueValidity(bound=bound)

    def number(self, value) -> float:
        """A value of the graph as a number (graph parameters at their values)."""
        import casadi as cs
        if isinstance(value, (cs.SX, cs.MX, cs.DM)):
            gp = list(self.g.params.values())
            if gp:
                value = cs.substitute(cs.SX(value), cs.vertcat(*[q.symbol for q in gp]),
                                      cs.vertcat(*[cs.SX(q.value) for q in gp]))
            return float(cs.evalf(value))
        return float(value)

    def condition(self, text: str) -> None:
        """Record a condition an exact rule needs (one sentence, e.g. "'t1' only lets gas out")."""
        self.validity.conditions.append(text)

    def linearised(self, element: str, rule: str, held: str, point: tuple, error: str,
                   error_of_ratio: Callable[[float], float]) -> None:
        """Record that ``element``'s rule holds ``held`` at ``point = (p, T)``; its relative
        error as a function of ``p / p_op`` is ``error_of_ratio`` (described by ``error``)."""
        p, T = (self.number(x) for x in point)
        self.validity.linearisations.append(Linearisation(
            element, rule, held, {"p": p, "T": T}, error, ratio_range(error_of_ratio, self.bound), self.bound))

    def operating_point(self, element: str) -> tuple:
        """(p, T) of ``element`` (override, else its own ``operating_point()``)."""
        if element in self._points:
            return self._points[element]
        point = self.g.elements[element].operating_point()
        if point is None:
            raise BondGraphError(f"analogue: element '{element}' has no operating point; give one with "
                                 f"operating_point={{'{element}': (p, T)}}")
        return point

    def operating_volume(self, element: str, default):
        return self._volumes.get(element, default)

    def operating_point_at(self, element: str, port: str) -> tuple:
        """(p, T) at ``element.port``: an override given for ``element`` itself, else the
        operating point of the element bonded to that port (through 0-junctions)."""
        if element in self._points:
            return self._points[element]
        seen = {element}
        ref = PortRef(element, port)
        frontier = [ref]
        while frontier:
            r = frontier.pop()
            b = self.g.bond_at(r)
            other = b.head if b.tail == r else b.tail
            el = self.g.elements[other.element]
            if other.element in self._points:
                return self._points[other.element]
            point = el.operating_point()
            if point is not None:
                return point
            if el.family is Family.ZERO and other.element not in seen:
                seen.add(other.element)
                frontier += [PortRef(other.element, p) for p in el.ports if p != other.port]
        raise BondGraphError(f"analogue: no operating point next to '{element}.{port}'; give one with "
                             "operating_point={...}")


def analogue(graph: BondGraph, domain: Domain | str, name: str | None = None, *,
             reflect: bool | None = None, operating_point: Mapping[str, tuple] | None = None,
             volumes: Mapping[str, object] | None = None, capacitance: str = "isentropic",
             bound: float = VALIDITY_BOUND, law: str = "linearised") -> BondGraph:
    """The analogue of ``graph`` in the one-dimensional ``domain`` (see the module docstring).

    Parameters
    ----------
    graph : BondGraph
    domain : Domain or str
        e.g. ``"electrical"``, ``"volume_flow"``, ``"mechanical_translation"``.
    reflect : bool, optional
        Reflect mechanical parts through their transformers (default: only if the graph has
        multibond elements).
    operating_point : dict, optional
        ``element -> (p, T)`` overriding the t = 0 operating points of gas volumes/reservoirs.
    volumes : dict, optional
        ``gas volume -> V`` overriding the volume at which its capacitance is taken.
    capacitance : {"isentropic", "linear"}
        Gas volumes as capacitors with the adiabatic law ``p = p_op (V/(V - q))^gamma``
        (default; its small-signal capacitance is ``V/(gamma p)``) or as the linear
        capacitance ``V/(gamma p)`` itself, which loses validity when the ball sweeps a large
        part of a volume (the pressure of a linear capacitor can go negative).
    bound : float
        The relative error bound of the validity ranges (default 1 %).
    law : {"linearised", "exact"}
        ``"linearised"`` (default): flows are volume flows at each element's reference density
        and the rules linearise as ``validity`` says.  ``"exact"``: the flow variable is the
        enthalpy flow ``H_dot`` (effort still the pressure), so a rigid adiabatic gas volume is
        exactly the linear capacitor ``V/(gamma - 1)`` (its charge ``U = p V/(gamma-1)``, eq
        27) and an orifice the nonlinear resistor ``H_dot = m_dot(p_a, T_a, p_b, T_b) c_p
        T_up`` (eq 9-12) with each side's temperature on the isentrope through its volume's
        initial state: exact while every volume that lets gas out has only let gas out (the
        conditions are in ``validity.conditions``).  Its "power" ``p H_dot`` is not a power,
        so the analogue's energy ledger means nothing; volumes with a moving wall are refused.

    Returns
    -------
    BondGraph
        The analogue; its ``validity`` (:class:`AnalogueValidity`) lists every element whose
        rule linearised something, at what operating point, and the pressure range over
        which that linearisation's error stays below ``bound`` (empty: the analogue is exact).

    Raises
    ------
    BondGraphError
        Naming each element that has no analogue rule.

    Examples
    --------
    >>> from pbc_bond import BondGraph
    >>> from pbc_bond.analogue import analogue
    >>> from pbc_bond.components.generic import I, One, R, Se
    >>> from pbc_bond.domains import TRANSLATION
    >>> g = BondGraph("cart").add(Se("F", TRANSLATION, e=1.0), I("m", TRANSLATION, m=2.0),
    ...                           R("b", TRANSLATION, r=0.5), One("j", TRANSLATION))
    >>> for a, b in (("F", "j"), ("j", "m"), ("j", "b")):
    ...     _ = g.connect(a, b)
    >>> e = analogue(g, "electrical")        # force -> voltage, mass -> inductance, damper -> resistance
    >>> sorted({p.domain.name for el in e.elements.values() for p in el.port_list()})
    ['electrical']
    >>> e.element("m").value_of("m"), e.element("b").value_of("r")
    (2.0, 0.5)
    """
    target = ALL_DOMAINS[domain] if isinstance(domain, str) else domain
    if target.dim != 1:
        raise BondGraphError(f"analogue: target domain '{target.name}' is not a one-dimensional power domain")
    ruled = [el for el in graph.elements.values() if _needs_rule(el)]
    g = graph
    if reflect or (reflect is None and ruled):
        g = _reflect_mechanics(g)
    ctx = PartContext(graph, operating_point or {}, volumes or {}, capacitance, bound, law)
    if ruled:
        g = _replace_multibond(g, ctx)
    out = _substitute_domain(g, target, name or f"{graph.name}_{target.name}")
    out.validity = ctx.validity
    return out


def _needs_rule(el: Element) -> bool:
    """Elements replaced in pass 2: those with multibond ports or their own analogue rule."""
    return type(el).analogue_part is not Element.analogue_part or any(p.domain.dim != 1 for p in el.port_list())


# ----------------------------------------------------------------------------- pass 1
def _is_tf_to_volume_flow(el: Element) -> bool:
    """A constant transformer from translation (p1) to volume flow (p2): a piston face."""
    ports = el.port_list()
    return (el.family is Family.TRANSFORMER and len(ports) == 2 and ports[0].domain is TRANSLATION
            and ports[1].domain is VOLUME_FLOW and el.constant_modulus() is not None)


def _reflect_mechanics(graph: BondGraph) -> BondGraph:
    """Move every mechanical part behind equal-modulus transformers into the volume-flow domain."""
    mech = nx.Graph()
    for el in graph.elements.values():
        if not _is_tf_to_volume_flow(el) and all(p.domain is TRANSLATION for p in el.port_list()):
            mech.add_node(el.name)
    for b in graph.bonds:
        if b.tail.element in mech and b.head.element in mech:
            mech.add_edge(b.tail.element, b.head.element)
    replace: dict[str, object] = {}
    drop: set[str] = set()
    merged: dict[str, tuple] = {}  # TF name -> (island-side bond, other-side bond)
    for island in nx.connected_components(mech):
        tfs, other = [], []
        for name in island:
            for p in graph.elements[name].ports:
                b = graph.bond_at(PortRef(name, p))
                far = b.head if b.tail.element == name else b.tail
                if far.element in island:
                    continue
                (tfs if _is_tf_to_volume_flow(graph.elements[far.element]) and far.port == "p1" else other).append(far)
        if not tfs:
            continue
        if other:
            raise BondGraphError(
                f"analogue: mechanical part {sorted(island)} meets {[str(o) for o in other]} other than "
                "through transformers to the volume-flow domain; it cannot be reflected")
        moduli = [graph.elements[t.element].constant_modulus() for t in tfs]
        A = moduli[0]
        if any(str(m) != str(A) for m in moduli[1:]):
            raise BondGraphError(f"analogue: mechanical part {sorted(island)} sits behind transformers of "
                                 f"different moduli {[str(m) for m in moduli]}; it cannot be reflected as one")
        for name in island:
            el = graph.elements[name]
            try:
                replace[name] = el.reflected(A, VOLUME_FLOW)
            except NotImplementedError as exc:
                raise BondGraphError(f"analogue: {exc}") from None
        for t in tfs:
            drop.add(t.element)
            merged[t.element] = (graph.bond_at(PortRef(t.element, "p1")), graph.bond_at(PortRef(t.element, "p2")))
    if not drop:
        return graph
    out = BondGraph(graph.name)
    out.params = dict(graph.params)
    for el in graph.elements.values():
        if el.name not in drop:
            out.add(replace.get(el.name) or el.copy())
    skip = {b.name for pair in merged.values() for b in pair}
    for b in graph.bonds:
        if b.name not in skip:
            out.connect(b.tail, b.head, name=b.name)
    for tf, (b1, b2) in merged.items():
        near = b1.head if b1.tail.element == tf else b1.tail  # island side
        far = b2.head if b2.tail.element == tf else b2.tail
        if b1.tail.element == near.element:  # power from the island into the TF: keep it that way
            out.connect(near, far, name=b1.name)
        else:
            out.connect(far, near, name=b1.name)
    out.aliases = {k: v for k, v in graph.aliases.items() if v.element not in drop}
    out.exposed = {k: v for k, v in graph.exposed.items() if v.element not in drop}
    return out


# ----------------------------------------------------------------------------- pass 2
def _replace_multibond(graph: BondGraph, ctx: PartContext) -> BondGraph:
    out = BondGraph(graph.name)
    out.params = dict(graph.params)
    hints: dict[PortRef, str] = {}
    replaced: set[str] = set()
    missing = []
    for el in graph.elements.values():
        if not _needs_rule(el):
            out.add(el.copy())
            continue
        rule = el.analogue_part(ctx)
        if rule is None:
            missing.append(f"{el.name} ({el.kind})")
            continue
        part, orient = rule
        before = set(out.elements)
        out.add(part)
        for new in set(out.elements) - before:  # the part's laws may use the element's own scope
            out.elements[new].scope = (*out.elements[new].scope, *el.scope)
        for port, way in orient.items():
            hints[PortRef(el.name, port)] = way
        replaced.add(el.name)
    if missing:
        raise BondGraphError("analogue: no rule for elements with multibond ports: " + "; ".join(missing))

    def resolve(ref: PortRef) -> PortRef:
        return out.aliases[f"{ref.element}.{ref.port}"] if ref.element in replaced else ref

    for b in graph.bonds:
        tail, head = b.tail, b.head
        flip = hints.get(tail) == "in" or hints.get(head) == "out"
        if flip:
            keep = hints.get(tail) == "out" or hints.get(head) == "in"
            fixed = [r for r in (tail, head) if r not in hints]
            if keep or any(graph.elements[r.element].family is Family.ONE for r in fixed):
                raise BondGraphError(f"analogue: bond '{b.name}' would have to be reversed for its analogue "
                                     "but a 1-junction or another element needs its direction; insert a 0-junction")
            tail, head = head, tail
        out.connect(resolve(tail), resolve(head), name=b.name)
    for k, v in graph.aliases.items():
        out.aliases.setdefault(k, resolve(v))
    out.exposed = {k: resolve(v) for k, v in graph.exposed.items()}
    return out


# ----------------------------------------------------------------------------- pass 3
def _substitute_domain(graph: BondGraph, target: Domain, name: str) -> BondGraph:
    out = BondGraph(name)
    out.params = dict(graph.params)
    for el in graph.elements.values():
        new = el.copy(domain=target)
        if any(p.domain is not target for p in new.port_list()):
            raise BondGraphError(f"analogue: element '{el.name}' ({el.kind}) keeps its domain in a way "
                                 "this mapping cannot change; list the attributes that hold its ports' "
                                 "domains in its class's DOMAIN_ATTRIBUTES")
        out.add(new)
    for b in graph.bonds:
        out.connect(b.tail, b.head, name=b.name)
    out.aliases = dict(graph.aliases)
    out.exposed = dict(graph.exposed)
    return out
