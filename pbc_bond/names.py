"""Names of graph variables, resolved in one place for the DAE and the SPICE netlist.

A law (``ctx.ref(name)``, a modulus ``v(name)``) or a netlist refers to a graph variable by
name:

* ``"t"``: time;
* ``"p_supply"``: a graph-level parameter (:meth:`pbc_bond.graph.BondGraph.param`);
* ``"elem.param"``: a parameter of an element;
* ``"elem.port.e"`` / ``"elem.port.f"``: a port variable in the element's power-in
  convention, also through an exposed port of a flattened compound
  (``"compound.port.e"``, its alias);
* ``"elem.name"``, anything else of an element: a state or an output, which only the caller
  can resolve (the DAE once every law has run, a netlist through
  :meth:`~pbc_bond.element.Element.spice_state`).

Inside a flattened compound an element's names resolve in its
:attr:`~pbc_bond.element.Element.scope` first (innermost compound first), then at graph level.
"""
from __future__ import annotations

import enum
from typing import TYPE_CHECKING, Iterator, NamedTuple

if TYPE_CHECKING:
    from .graph import BondGraph


class RefKind(enum.Enum):
    """What a name designates."""

    TIME = "time"
    GRAPH_PARAM = "graph parameter"
    ELEMENT_PARAM = "element parameter"
    PORT = "port variable"
    MEMBER = "state or output"
    UNKNOWN = "unknown"


class Resolved(NamedTuple):
    """A name resolved in a graph.

    Attributes
    ----------
    kind : RefKind
    name : str
        The full name (with the scope that resolved it).
    element : str
        The element (``ELEMENT_PARAM``, ``PORT``, ``MEMBER``).
    item : str
        The parameter, port or member name.
    var : str
        ``"e"`` or ``"f"`` for a port variable.
    """

    kind: RefKind
    name: str
    element: str = ""
    item: str = ""
    var: str = ""


def classify(graph: "BondGraph", name: str) -> Resolved:
    """What ``name`` (a full name, no scope applied) designates in ``graph``."""
    if name == "t":
        return Resolved(RefKind.TIME, name)
    if name in graph.params:
        return Resolved(RefKind.GRAPH_PARAM, name)
    head, _, last = name.rpartition(".")
    el = graph.elements.get(head) if head else None
    if el is not None and last in el.parameters:
        return Resolved(RefKind.ELEMENT_PARAM, name, head, last)
    if last in ("e", "f"):
        alias = graph.aliases.get(head)
        pel, _, pport = head.rpartition(".")
        if alias is not None:  # an exposed port of a compound
            pel, pport = alias.element, alias.port
        owner = graph.elements.get(pel)
        if owner is not None and pport in owner.ports:
            return Resolved(RefKind.PORT, name, pel, pport, last)
    if el is not None:
        return Resolved(RefKind.MEMBER, name, head, last)
    return Resolved(RefKind.UNKNOWN, name)


def candidates(graph: "BondGraph", name: str, scope: tuple[str, ...] = ()) -> Iterator[Resolved]:
    """Every reading of ``name`` for an element of compound ``scope``, innermost scope
    first and the graph level last; names that designate nothing are skipped."""
    for prefix in scope:
        hit = classify(graph, prefix + name)
        if hit.kind is not RefKind.UNKNOWN:
            yield hit
    hit = classify(graph, name)
    if hit.kind is not RefKind.UNKNOWN:
        yield hit


def resolve(graph: "BondGraph", name: str, scope: tuple[str, ...] = ()) -> Resolved:
    """The first of :func:`candidates` (``UNKNOWN`` with the unscoped name if none)."""
    return next(candidates(graph, name, scope), Resolved(RefKind.UNKNOWN, name))
