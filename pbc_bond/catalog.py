"""User-facing names of a simulation's series, their units, and the aliases a reader types.

A :class:`~pbc_bond.result.Result` holds bond-level series (``"<bond>.e"``, ``"<bond>.f"``),
element states (``"C1.q"``), element outputs (``"V.p"``), powers (``"R1.P_in"``), stored
energies (``"C1.E"``) and ledger quadratures (``"R1.dissipated"``).  This module gives each a
unit and adds the aliases a reader expects:

* every one-port element: its effort and flow under the domain's symbol -- ``C1.v``/``L1.i``
  in a circuit (volts, amperes), ``X.F``/``X.v`` in translation, ``X.tau``/``X.omega`` in
  rotation, ``X.p``/``X.Q`` in a volume-flow graph, ``X.e``/``X.f`` in the generic domain.
  Passive elements use the power-in convention (current *into* the element through its port);
  sources (role ``"source"``) the power-out convention (the current a source *delivers*).
* every node of a :class:`~pbc_bond.components.electrical.Circuit`: ``v(<node>)``, the node's
  voltage against ground.

An alias never hides a series of the same name (a gas volume's output ``p`` stays the
pressure).  Units come from the domains (bond variables, aliases), from the generic storage
rules (a one-port storage's state ``q`` is the time integral of its flow, ``p`` of its effort)
and from an element's optional ``SERIES_UNITS`` class attribute (``{"p": "Pa", "T": "K"}``)
for its other states and outputs.  A name whose unit nobody declares has unit ``"?"``.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

#: domain name -> (effort symbol, flow symbol) of the one-port aliases
DOMAIN_SYMBOLS: dict[str, tuple[str, str]] = {
    "electrical": ("v", "i"),
    "mechanical_translation": ("F", "v"),
    "mechanical_rotation": ("tau", "omega"),
    "volume_flow": ("p", "Q"),
    "generic": ("e", "f"),
}

#: "<unit> s" -> the named unit of a time integral
_INTEGRATED = {"A": "C", "V": "Wb", "m/s": "m", "rad/s": "rad", "m^3/s": "m^3", "kg/s": "kg",
               "W": "J", "1": "s", "N": "N s", "N m": "N m s", "Pa": "Pa s"}

UNKNOWN_UNIT = "?"


@dataclass(frozen=True)
class SeriesInfo:
    """One named series: its unit, what it is, and (for an alias) how it is computed."""

    name: str
    unit: str
    description: str
    compute: Callable[[object], np.ndarray] | None = None  # result -> array, for aliases


def integrated(unit: str) -> str:
    """The unit of the time integral of a quantity in ``unit`` (``"A"`` -> ``"C"``)."""
    return _INTEGRATED.get(unit, f"{unit} s")


def _port_domain(graph, element: str, port: str):
    for p in graph.element(element).port_list():
        if p.name == port:
            return p.domain
    return None


def _bond_domain(graph, bond):
    tail = _port_domain(graph, bond.tail.element, bond.tail.port)
    head = _port_domain(graph, bond.head.element, bond.head.port)
    if tail is None or tail.name == "generic":
        return head or tail
    return tail


def _bond_units(graph, names: set[str]) -> dict[str, SeriesInfo]:
    out: dict[str, SeriesInfo] = {}
    for bond in graph.bonds:
        dom = _bond_domain(graph, bond)
        if dom is None:
            continue
        where = f"bond {bond.tail} -> {bond.head}"
        for k in range(dom.dim):
            for var, labels, units in (("e", dom.efforts, dom.effort_units), ("f", dom.flows, dom.flow_units)):
                keys = (f"{bond.name}.{var}", f"{bond.name}.{var}0") if dom.dim == 1 else (f"{bond.name}.{var}{k}",)
                for key in keys:
                    if key in names:
                        out[key] = SeriesInfo(key, units[k], f"{labels[k]} on {where}")
    return out


def _element_units(graph, el) -> dict[str, tuple[str, str]]:
    """``{short name: (unit, description)}`` an element's states and outputs are known to have."""
    known: dict[str, tuple[str, str]] = {}
    ports = el.port_list()
    if len(ports) == 1 and el.role == "storage":
        dom = ports[0].domain
        if dom.dim == 1:
            known["q"] = (integrated(dom.flow_units[0]), f"time integral of {dom.flows[0]} (state)")
            known["p"] = (integrated(dom.effort_units[0]), f"time integral of {dom.efforts[0]} (state)")
    for short, unit in getattr(type(el), "SERIES_UNITS", {}).items():
        known[short] = (unit, known.get(short, ("", short))[1])
    return known


def _one_port_aliases(graph, el, names: set[str]) -> dict[str, SeriesInfo]:
    ports = el.port_list()
    if len(ports) != 1 or graph.bond_at(_ref(el.name, ports[0].name)) is None:
        return {}
    dom = ports[0].domain
    if dom.dim != 1 or dom.name not in DOMAIN_SYMBOLS:
        return {}
    e_sym, f_sym = DOMAIN_SYMBOLS[dom.name]
    port = ports[0].name
    sign = -1.0 if el.role == "source" else 1.0
    conv = "delivered by" if el.role == "source" else "into"
    out = {}
    for sym, unit, what, fn in (
            (e_sym, dom.effort_units[0], f"{dom.efforts[0]} across", lambda r, n=el.name: r.effort(n, port)),
            (f_sym, dom.flow_units[0], f"{dom.flows[0]} {conv}",
             lambda r, n=el.name, s=sign: s * r.flow(n, port))):
        key = f"{el.name}.{sym}"
        if key not in names:
            out[key] = SeriesInfo(key, unit, f"{what} {el.kind} '{el.name}' (alias)", fn)
    return out


def _ref(element: str, port: str):
    from .graph import PortRef
    return PortRef(element, port)


def _node_aliases(graph, names: set[str]) -> dict[str, SeriesInfo]:
    nodes = getattr(graph, "nodes", None)
    if not isinstance(nodes, dict):
        return {}
    out = {}
    for node, junction in nodes.items():
        key = f"v({node})"
        if key in names or junction not in graph.elements:
            continue
        port = graph.element(junction).port_list()[0].name
        out[key] = SeriesInfo(key, "V", f"voltage of node '{node}' against ground (alias)",
                              lambda r, j=junction, p=port: r.effort(j, p))
    return out


def catalog(graph, names: list[str]) -> dict[str, SeriesInfo]:
    """Every series of a result (``names``) and every alias, with units, in that order.

    Parameters
    ----------
    graph : BondGraph or None
        The simulated graph; without it only the suffix rules (``.P_in``, ``.E``, ...) apply.
    names : list of str
        The result's series names.
    """
    have = set(names)
    info: dict[str, SeriesInfo] = {}
    bond_info = _bond_units(graph, have) if graph is not None else {}
    elements = graph.elements if graph is not None else {}
    element_units = {n: _element_units(graph, el) for n, el in elements.items()}
    for name in names:
        if name in bond_info:
            info[name] = bond_info[name]
            continue
        owner, _, short = name.rpartition(".")
        info[name] = _element_series(name, owner, short, element_units.get(owner))
    if graph is not None:
        for el in elements.values():
            info.update(_one_port_aliases(graph, el, have))
        info.update(_node_aliases(graph, have))
    return info


_SUFFIX_UNITS = {"P_in": ("W", "power in"), "E": ("J", "stored energy"),
                 "supplied": ("J", "energy supplied since t0"),
                 "dissipated": ("J", "energy dissipated since t0")}


def _element_series(name: str, owner: str, short: str,
                    known: dict[str, tuple[str, str]] | None) -> SeriesInfo:
    if known and short in known:
        unit, what = known[short]
        return SeriesInfo(name, unit, f"{what} of '{owner}'")
    if short in _SUFFIX_UNITS:
        unit, what = _SUFFIX_UNITS[short]
        return SeriesInfo(name, unit, f"{what} of '{owner}'")
    return SeriesInfo(name, UNKNOWN_UNIT, f"'{short}' of '{owner}'")
