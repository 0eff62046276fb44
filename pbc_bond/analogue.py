"""Analogues: the same bond graph in another energy domain, element by element.

The effort/flow analogy maps a one-dimensional power domain onto another (voltage <-> force <->
pressure, current <-> velocity <-> volume flow): every element keeps its law and parameters
(a capacitance stays a capacitance, ``c`` in the target's units), every bond its direction and
causality, so linear graphs give identical responses in both domains.

Rules for nonlinear, multi-dimensional elements (the thermofluid gas volume -> a capacitance
V/(gamma P) at an operating point, the ball on area A -> an inductance m/A^2, the check valve ->
a diode, the position-switched vent -> a switch driven by the integral of the inductor current)
are not implemented yet: such an element is refused with its name.
"""
from __future__ import annotations

import copy

from .domains import ALL_DOMAINS, Domain
from .errors import BondGraphError
from .graph import BondGraph

_DOMAIN_ATTRS = ("domain", "d1", "d2")


def analogue(graph: BondGraph, domain: Domain | str, name: str | None = None) -> BondGraph:
    """A copy of ``graph`` with every one-dimensional power domain replaced by ``domain``.

    Raises
    ------
    BondGraphError
        Naming each element that has no analogue rule (e.g. a thermofluid multibond port).
    """
    target = ALL_DOMAINS[domain] if isinstance(domain, str) else domain
    if target.dim != 1:
        raise BondGraphError(f"analogue: target domain '{target.name}' is not a one-dimensional power domain")
    bad = [f"{el.name} ({el.kind}, port {p.name}: {p.domain.name})"
           for el in graph.elements.values() for p in el.port_list() if p.domain.dim != 1]
    if bad:
        raise BondGraphError("analogue: no rule for elements with multibond ports yet: " + "; ".join(bad))
    out = BondGraph(name or f"{graph.name}_{target.name}")
    out.params = dict(graph.params)
    for el in graph.elements.values():
        new = copy.copy(el)
        new.values = dict(el.values)
        if hasattr(el, "_ports"):
            new._ports = list(el._ports)
        for attr in _DOMAIN_ATTRS:
            if isinstance(getattr(el, attr, None), Domain):
                setattr(new, attr, target)
        if any(p.domain is not target for p in new.port_list()):
            raise BondGraphError(f"analogue: element '{el.name}' ({el.kind}) keeps its domain in a way "
                                 "this mapping cannot change; give it a 'domain' attribute")
        out.add(new)
    for b in graph.bonds:
        out.connect(b.tail, b.head, name=b.name)
    out.aliases = dict(graph.aliases)
    out.exposed = dict(graph.exposed)
    return out
