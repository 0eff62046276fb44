"""Sequential causality assignment procedure (SCAP, Karnopp/Rosenberg) on a bond graph.

SCAP walks the graph's elements and bonds directly (a work queue of elements whose ports
changed, port causalities in a dict keyed by :class:`~pbc_bond.graph.PortRef`); the graph's
networkx view is ``graph.nx``, and networkx does the cycle analysis (algebraic loops) in
:mod:`pbc_bond.equations`.

Order: fixed-causality ports (sources, fixed laws) and propagation; storages in preferred
(integral) causality and propagation, a storage already forced the other way becoming
*derivative*; free resistor ports and propagation; any bond still free (pure junction
structures) arbitrarily and propagation.  The result is a pure value, :class:`Causality`.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

from ._gc import gc_paused
from .element import EFFORT_OUT, CausalConflict, Element, opposite
from .errors import CausalityError, ConnectionError_
from .graph import Bond, BondGraph, PortRef


@dataclass
class Causality:
    """A causal assignment: for every bond, the port that imposes its effort.

    Attributes
    ----------
    effort_setter : dict
        ``bond name -> PortRef`` of the end that outputs the effort (the other end carries
        the causal stroke).
    derivative : list of str
        Storages left in derivative causality.
    arbitrary : list of str
        Bonds whose causality was chosen freely (resistors, junction loops): the origin of
        algebraic loops.
    """

    effort_setter: dict[str, PortRef] = field(default_factory=dict)
    derivative: list[str] = field(default_factory=list)
    arbitrary: list[str] = field(default_factory=list)

    def of(self, graph: BondGraph, ref: PortRef) -> str:
        """Causality of port ``ref`` from its element's point of view."""
        b = graph.bond_at(ref)
        setter = self.effort_setter[b.name]
        return EFFORT_OUT if setter == ref else opposite(EFFORT_OUT)

    def stroke_end(self, bond: Bond) -> PortRef:
        """The end of ``bond`` carrying the causal stroke (the element receiving the effort)."""
        s = self.effort_setter[bond.name]
        return bond.head if s == bond.tail else bond.tail


def check_connected(graph: BondGraph) -> None:
    """Raise a :class:`ConnectionError_` naming every unconnected port, or a junction with
    no bonds at all."""
    n_ports, lonely = 0, []
    for el in graph.elements.values():  # (one pass: a large ladder has 50 000 elements)
        k = len(el.ports)
        if k:
            n_ports += k
        elif el.family.is_junction:
            lonely.append(el.name)
    if lonely:
        raise ConnectionError_(
            f"junction(s) {', '.join(repr(n) for n in lonely)} of graph '{graph.name}' have no bonds; "
            "connect each to the elements it joins (or remove it)")
    if n_ports == len(graph.connections):  # every connected port is a distinct, existing one
        return
    free = graph.unconnected_ports()
    if free:
        names = ", ".join(str(r) for r in free)
        raise ConnectionError_(
            f"unconnected port(s): {names}; connect each to a junction or element "
            "(or remove the element)"
        )


def assign_causality(graph: BondGraph) -> Causality:
    """Run SCAP on ``graph`` (remembered until the graph changes: adding an element or a bond).

    Raises
    ------
    BondConnectionError
        If a port is unconnected.
    CausalityError
        If the graph is over-constrained (e.g. two effort sources on one 0-junction); the
        message names the elements and bonds involved.

    Examples
    --------
    >>> from pbc_bond import BondGraph
    >>> from pbc_bond.components.generic import Se, R, C, One
    >>> g = BondGraph("rc").add(Se("V", e=5.0), R("R", r=1e3), C("C", c=1e-6), One("j"))
    >>> for a, b in (("V", "j"), ("j", "R"), ("j", "C")):
    ...     _ = g.connect(a, b)
    >>> from pbc_bond import assign_causality
    >>> caus = assign_causality(g)
    >>> caus.of(g, g.port_ref("C"))     # the capacitor in integral causality: it imposes the effort
    'effort_out'
    >>> caus.derivative, caus.arbitrary
    ([], [])
    """
    def build() -> Causality:
        with gc_paused():
            return _scap(graph)
    return graph.derived("causality", build)


_HOOKS = ("fixed_causality", "preferred_causality", "arbitrary_causality", "propagate")
_CLASS_HOOKS: dict[type, tuple[bool, ...]] = {}


def _with_hooks(elements) -> dict[str, list[Element]]:
    """For each SCAP hook, the elements (in graph order) whose class overrides the
    :class:`Element` default (the defaults return nothing: those elements need no visit)."""
    out: dict[str, list[Element]] = {h: [] for h in _HOOKS}
    lists = [out[h] for h in _HOOKS]
    for el in elements:
        cls = type(el)
        flags = _CLASS_HOOKS.get(cls)
        if flags is None:
            flags = _CLASS_HOOKS[cls] = (cls.fixed_causality is not Element.fixed_causality,
                                         cls.preferred_causality is not Element.preferred_causality,
                                         cls.arbitrary_causality is not Element.arbitrary_causality,
                                         cls.propagate is not Element.propagate)
        for want, lst in zip(flags, lists):
            if want:
                lst.append(el)
    return out


def _scap(graph: BondGraph) -> Causality:
    check_connected(graph)
    port_c: dict[PortRef, str] = {}
    #: bond -> (what set it, element name, element kind): formatted only for an error message
    origin: dict[str, tuple[str, str, str]] = {}
    result = Causality()
    queue: deque[str] = deque()
    pending: set[str] = set()
    elements = graph.elements
    hooked = _with_hooks(elements.values())
    ruled = {el.name for el in hooked["propagate"]}
    bond_at = graph.connections
    setter = result.effort_setter

    def set_port(ref: tuple[str, str], c: str, why: tuple[str, str, str]) -> None:
        """Give port ``ref`` (a PortRef or a plain ``(element, port)`` tuple) causality ``c``."""
        bond = bond_at[ref]
        mine, other = (bond.tail, bond.head) if ref == bond.tail else (bond.head, bond.tail)
        have = port_c.get(mine)
        if have is not None:
            if have != c:
                raise CausalityError(
                    f"causality conflict on bond '{bond.name}': {_describe(why)} wants port '{mine}' to be {c}, "
                    f"but {_describe(origin[bond.name])} already made it {have}. The graph is over-constrained "
                    "(e.g. two effort sources on one 0-junction, or two flow sources on one 1-junction): "
                    "remove one source or put a resistor between them"
                )
            return
        port_c[mine] = c
        port_c[other] = opposite(c)
        origin[bond.name] = why
        setter[bond.name] = mine if c == EFFORT_OUT else other
        for name in (mine.element, other.element):
            if name in ruled and name not in pending:  # (once in the queue is enough: it sees all
                pending.add(name)                       #  assignments made before its turn)
                queue.append(name)

    def propagate() -> None:
        while queue:
            name = queue.popleft()
            pending.discard(name)
            el = elements[name]
            assigned = {p: port_c.get((name, p)) for p in el.ports}  # (PortRef is a tuple)
            try:
                forced = el.propagate(assigned)
            except CausalConflict as exc:
                raise _rule_conflict(graph, el, exc) from None
            if forced:
                why = ("rule", name, el.kind)
                for p, c in forced.items():
                    set_port((name, p), c, why)

    _run_phases(graph, hooked, port_c, result, set_port, propagate)
    # No final pass over the rules is needed: every assignment queues the ruled elements at
    # both ends, and the queue is drained after each one, so each rule has seen its complete
    # assignment (and raised on a conflict).
    _check_derivative(graph, result)
    return result


def _run_phases(graph: BondGraph, hooked: dict[str, list[Element]], port_c: dict[PortRef, str],
                result: Causality, set_port, propagate) -> None:
    """SCAP's four passes, each assignment followed by its propagation: fixed causalities,
    storages in integral causality (one already forced the other way is *derivative*),
    free resistor ports, and any bond still free (loops of junctions, TF, GY)."""
    # 1. fixed causalities
    for el in hooked["fixed_causality"]:
        for p, c in el.fixed_causality().items():
            set_port(PortRef(el.name, p), c, ("fixed", el.name, el.kind))
            propagate()
    propagate()
    # 2. storages, preferred integral causality
    for el in hooked["preferred_causality"]:
        pref = el.preferred_causality()
        for p, c in pref.items():
            ref = PortRef(el.name, p)
            if ref in port_c:
                if port_c[ref] != c and el.name not in result.derivative:
                    result.derivative.append(el.name)
                continue
            set_port(ref, c, ("storage", el.name, el.kind))
            propagate()
    # 3. resistors
    for el in hooked["arbitrary_causality"]:
        for p, c in el.arbitrary_causality().items():
            ref = PortRef(el.name, p)
            if ref not in port_c:
                set_port(ref, c, ("resistor", el.name, el.kind))
                result.arbitrary.append(graph.bond_at(ref).name)
                propagate()
    # 4. anything left (loops of junctions/TF/GY)
    for b in graph.bonds:
        if b.name not in result.effort_setter:
            set_port(b.tail, EFFORT_OUT, ("free", b.name, ""))
            result.arbitrary.append(b.name)
            propagate()


def _describe(why: tuple[str, str, str]) -> str:
    """What set a bond's causality, for a conflict message."""
    step, name, kind = why
    return {"fixed": f"source/fixed law '{name}' ({kind})", "rule": f"the rule of '{name}' ({kind})",
            "storage": f"storage '{name}' (integral causality)",
            "resistor": f"resistor '{name}' (free choice)"}.get(step, "free choice")


def _rule_conflict(graph: BondGraph, el: Element, exc: CausalConflict) -> CausalityError:
    """The error for a propagation rule (junction, TF, GY) that refused an assignment."""
    bonds = [graph.bond_at(PortRef(el.name, p)).name for p in el.ports]
    return CausalityError(
        f"causality conflict at '{el.name}' ({el.kind}): {exc}; bonds involved: {bonds}. "
        "The graph is over-constrained: remove a source, or add a compliance (C) or a "
        "resistor (R) where two elements impose the same variable")


def _check_derivative(graph: BondGraph, result: Causality) -> None:
    """Refuse storages left in derivative causality whose law cannot be inverted."""
    for name in result.derivative:
        el = graph.elements[name]
        if not el.accepts_derivative():
            raise CausalityError(
                f"storage '{name}' ({el.kind}) is forced into derivative causality "
                f"(bonds {[graph.bond_at(PortRef(name, p)).name for p in el.ports]}) and its law cannot be "
                "inverted; add a compliance (C) or a resistor (R) next to it"
            )
