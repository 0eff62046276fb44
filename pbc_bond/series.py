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
and from an element's ``SERIES_UNITS`` class attribute (``{"p": "Pa", "T": "K"}``)
for its other states and outputs.  A name whose unit nobody declares has unit ``"?"``.
"""
from __future__ import annotations

from dataclasses import dataclass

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
    """One named series: its unit, what it is and, for an alias, the series it is read from.

    An alias is ``sign * <source>``, ``source`` a bond-level series (so a Result computes it
    from its series and an FMU from the same symbolic output).
    """

    name: str
    unit: str
    description: str
    source: str | None = None
    sign: float = 1.0


def integrated(unit: str) -> str:
    """The unit of the time integral of a quantity in ``unit`` (``"A"`` -> ``"C"``)."""
    return _INTEGRATED.get(unit, f"{unit} s")


def _bond_units(graph, ports: dict[str, list], names: set[str]) -> dict[str, SeriesInfo]:
    domains = {(n, p.name): p.domain for n, pl in ports.items() for p in pl}
    out: dict[str, SeriesInfo] = {}
    for bond in graph.bonds:
        tail, head = domains.get(tuple(bond.tail)), domains.get(tuple(bond.head))
        dom = head or tail if tail is None or tail.name == "generic" else tail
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


def _element_units(el, ports: list) -> dict[str, tuple[str, str]]:
    """``{short name: (unit, description)}`` an element's states and outputs are known to have."""
    known: dict[str, tuple[str, str]] = {}
    if len(ports) == 1 and el.role == "storage":
        dom = ports[0].domain
        if dom.dim == 1:
            known["q"] = (integrated(dom.flow_units[0]), f"time integral of {dom.flows[0]} (state)")
            known["p"] = (integrated(dom.effort_units[0]), f"time integral of {dom.efforts[0]} (state)")
    for short, unit in el.SERIES_UNITS.items():
        known[short] = (unit, known.get(short, ("", short))[1])
    return known


def _bond_alias(graph, element: str, port: str, var: str, names: set[str]) -> tuple[str, float] | None:
    """``(bond series, sign)`` of the effort (``var="e"``) or power-in flow (``"f"``) at a port."""
    ref = _ref(element, port)
    bond = graph.bond_at(ref)
    if bond is None:
        return None
    key = f"{bond.name}.{var}"
    if key not in names:
        key = f"{bond.name}.{var}0"
    if key not in names:
        return None
    return key, 1.0 if var == "e" or bond.head == ref else -1.0


def _one_port_aliases(graph, el, ports: list, names: set[str]) -> dict[str, SeriesInfo]:
    if len(ports) != 1:
        return {}
    dom = ports[0].domain
    if dom.dim != 1 or dom.name not in DOMAIN_SYMBOLS:
        return {}
    e_sym, f_sym = DOMAIN_SYMBOLS[dom.name]
    port = ports[0].name
    source = el.role == "source"
    out = {}
    for var, sym, unit, what in (
            ("e", e_sym, dom.effort_units[0], f"{dom.efforts[0]} across"),
            ("f", f_sym, dom.flow_units[0], f"{dom.flows[0]} {'delivered by' if source else 'into'}")):
        key = f"{el.name}.{sym}"
        hit = _bond_alias(graph, el.name, port, var, names)
        if key in names or hit is None:
            continue
        sign = -hit[1] if source and var == "f" else hit[1]
        out[key] = SeriesInfo(key, unit, f"{what} {el.kind} '{el.name}' (alias)", hit[0], sign)
    return out


def _ref(element: str, port: str):
    from .graph import PortRef
    return PortRef(element, port)


def _node_aliases(graph, ports: dict[str, list], names: set[str]) -> dict[str, SeriesInfo]:
    nodes = graph.named_nodes()
    out = {}
    for node, junction in nodes.items():
        key = f"v({node})"
        if key in names or junction not in graph.elements:
            continue
        hit = _bond_alias(graph, junction, ports[junction][0].name, "e", names)
        if hit is not None:
            out[key] = SeriesInfo(key, "V", f"voltage of node '{node}' against ground (alias)", *hit)
    return out


def series_catalog(graph, names: list[str]) -> dict[str, SeriesInfo]:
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
    elements = graph.elements if graph is not None else {}
    ports = {n: el.port_list() for n, el in elements.items()}
    bond_info = _bond_units(graph, ports, have) if graph is not None else {}
    element_units = {n: _element_units(el, ports[n]) for n, el in elements.items()}
    for name in names:
        if name in bond_info:
            info[name] = bond_info[name]
            continue
        owner, _, short = name.rpartition(".")
        info[name] = _element_series(name, owner, short, element_units.get(owner))
    if graph is not None:
        for el in elements.values():
            info.update(_one_port_aliases(graph, el, ports[el.name], have))
        info.update(_node_aliases(graph, ports, have))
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


def _bond_names(graph) -> set[str]:
    return graph.derived("series.bond_names", lambda: {b.name for b in graph.bonds}) if graph is not None else set()


_LEDGER_SUFFIXES = ("E", "supplied", "dissipated")


def series_rank(graph, name: str, info: SeriesInfo, integrated_series: bool) -> int:
    """The group of a series in a reader's order (:meth:`pbc_bond.result.Result.series_names`):
    0 states (and other integrated series), 1 aliases, 2 element outputs, 3 energies,
    4 powers, :data:`BOND_RANK` bond-level variables."""
    owner, _, short = name.rpartition(".")
    if owner in _bond_names(graph):
        return BOND_RANK
    if short in _LEDGER_SUFFIXES:
        return 3
    if short == "P_in":
        return 4
    if integrated_series:
        return 0
    return 1 if info.source is not None else 2


BOND_RANK = 5
