"""The acausal bond graph: elements as networkx nodes, bonds as edges, and four verbs.

Verbs (after BondGraphTools): :meth:`BondGraph.add`, :meth:`BondGraph.connect`,
:meth:`BondGraph.expose`, :meth:`BondGraph.param`.  A BondGraph with exposed ports is a
*compound component*: adding it to another graph flattens it (its elements are copied with
the prefix ``"<name>."``; its exposed ports become ports of the parent named
``"<name>.<port>"``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Iterable, Mapping, NamedTuple, TypeVar, Union

import casadi as cs
import networkx as nx

from .domains import compatible
from .element import Element, Parameter
from .errors import ConnectionError_, ParameterError


class PortRef(NamedTuple):
    """A port of an element in a graph (a named tuple: hashing it is cheap, and SCAP hashes
    port references a million times on a 10 000-section graph)."""

    element: str
    port: str

    def __str__(self) -> str:
        return f"{self.element}.{self.port}"


@dataclass(slots=True)
class Bond:
    """A power bond from ``tail`` to ``head`` (power positive in that direction).

    ``dim`` is the number of effort (and flow) components, ``scalar`` whether both ends'
    domains have one of each with power ``e * f`` (set by :meth:`BondGraph.connect`).
    """

    name: str
    tail: PortRef
    head: PortRef
    dim: int = 1
    scalar: bool = True


@dataclass
class GraphParameter:
    """A graph-level (shared) parameter: a casadi symbol with a value, unit and range."""

    symbol: cs.SX
    spec: Parameter
    value: float


PortLike = Union[str, Element, tuple, PortRef]
T = TypeVar("T")


class BondGraph:
    """An acausal bond graph.

    Parameters
    ----------
    name : str
        Name of the graph; used as the prefix when it is added to another graph.

    Attributes
    ----------
    meta : dict
        Quantities a model builder derives while assembling the graph and that its users need
        afterwards (the prototype's tank volume, the parameter values a circuit was built with,
        ...), SI.  The engine never reads it; it is not copied into a parent graph.

    Examples
    --------
    >>> from pbc_bond import BondGraph
    >>> from pbc_bond.components.generic import Se, C, R, One
    >>> g = BondGraph("rc")
    >>> g.add(Se("V", e=1.0), R("R", r=1e3), C("C", c=1e-6), One("j"))     # add returns the graph
    BondGraph('rc', 4 elements, 0 bonds)
    >>> g.connect("V", "j").name                                          # connect returns the bond
    'V.p>j.p1'
    >>> _ = g.connect("j", "R"); _ = g.connect("j", "C")
    >>> sorted(g.parameter_table())
    ['C.c', 'C.q0', 'R.r', 'V.e']
    """

    def __init__(self, name: str = "graph") -> None:
        self.name = name
        self.elements: dict[str, Element] = {}
        self.bonds: list[Bond] = []
        self.exposed: dict[str, PortRef] = {}
        self.aliases: dict[str, PortRef] = {}
        self.params: dict[str, GraphParameter] = {}
        self.meta: dict[str, object] = {}
        self._connected: dict[PortRef, Bond] = {}
        self._bond_names: set[str] = set()
        self._version = 0
        self._derived: dict[str, tuple[int, object]] = {}

    def named_nodes(self) -> dict[str, str]:
        """``{node: junction element}`` of the graph's named nodes (a node-based builder such as
        :class:`~pbc_bond.components.electrical.Circuit` overrides this); results alias each
        node's effort as ``v(<node>)``.  A plain bond graph has none."""
        return {}

    # ------------------------------------------------------------------ verbs
    def add(self, *items: Union[Element, "BondGraph"]) -> "BondGraph":
        """Add elements, or compound components (other BondGraphs, flattened with a prefix)."""
        for item in items:
            if isinstance(item, BondGraph):
                self._add_compound(item)
            elif isinstance(item, Element):
                if item.name in self.elements:
                    raise ConnectionError_(f"graph '{self.name}' already has an element named '{item.name}'")
                self.elements[item.name] = item
            else:
                raise TypeError(f"cannot add {item!r} to a BondGraph: expected an Element or a BondGraph")
        self._version += 1
        return self

    def connect(self, tail: PortLike, head: PortLike, name: str | None = None) -> Bond:
        """Bond ``tail`` to ``head``; power is positive from tail to head.

        A port may be given as ``"element.port"``, ``"element"`` or an Element (if it has one
        free port: junctions grow a new port on each connection), ``(element, "port")``, or an
        exposed port of an added compound, ``"compound.port"``.
        """
        t = self._resolve(tail)
        h = self._resolve(head)
        for r in (t, h):
            if r in self._connected:
                raise ConnectionError_(
                    f"port '{r}' is already connected (bond '{self._connected[r].name}'); "
                    "a port takes one bond: add a junction to branch"
                )
        dt = self.elements[t.element].ports[t.port].domain
        dh = self.elements[h.element].ports[h.port].domain
        if dt is not dh and not compatible(dt, dh):
            raise ConnectionError_(
                f"cannot bond '{t}' ({dt.name}) to '{h}' ({dh.name}): different domains; "
                "insert a transducer (TF/GY) between them"
            )
        bond = Bond(name or f"{t.element}.{t.port}>{h.element}.{h.port}", t, h,
                    dt.dim if dt.dim >= dh.dim else dh.dim, dt.scalar and dh.scalar)
        if bond.name in self._bond_names:
            raise ConnectionError_(f"a bond named '{bond.name}' already exists")
        self.bonds.append(bond)
        self._bond_names.add(bond.name)
        self._connected[t] = bond
        self._connected[h] = bond
        self._version += 1
        return bond

    def expose(self, port: PortLike, name: str) -> None:
        """Make an inner port available as a port of this graph when used as a component."""
        self.exposed[name] = self._resolve(port)
        self._version += 1

    def param(self, name: str, value: float, unit: str = "1",
              bounds: tuple[float, float] = (-math.inf, math.inf), doc: str = "") -> cs.SX:
        """Declare a graph-level parameter and return its symbol, for use in element parameters."""
        if name in self.params:
            raise ParameterError(f"graph parameter '{name}' is declared twice")
        sym = cs.SX.sym(name)
        self.params[name] = GraphParameter(sym, Parameter(name, value, unit, bounds, doc), float(value))
        self._version += 1
        return sym

    # ------------------------------------------------------------------ queries
    @property
    def version(self) -> int:
        """A counter that changes whenever the graph does (an element, bond, exposed port or
        parameter added, a parameter value set)."""
        return self._version

    @property
    def connections(self) -> Mapping[PortRef, Bond]:
        """``{port: bond}`` of every connected port (read only; a plain ``(element, port)``
        tuple looks a port up too)."""
        return self._connected

    def derived(self, key: str, build: Callable[[], T]) -> T:
        """A value derived from the graph (its causality, its networkx view), built by
        ``build()`` on first use and kept until the graph changes (:attr:`version`)."""
        hit = self._derived.get(key)
        if hit is None or hit[0] != self._version:
            hit = self._derived[key] = (self._version, build())
        return hit[1]

    @property
    def nx(self) -> nx.MultiDiGraph:
        """The graph as a networkx multigraph: elements are nodes (attribute ``element``),
        bonds are edges tail -> head keyed by bond name (attribute ``bond``).  Built when asked
        for and kept until the graph changes."""
        def build() -> nx.MultiDiGraph:
            G = nx.MultiDiGraph()
            G.add_nodes_from((n, {"element": el}) for n, el in self.elements.items())
            G.add_edges_from((b.tail.element, b.head.element, b.name, {"bond": b}) for b in self.bonds)
            return G
        return self.derived("nx", build)

    def element(self, name: str) -> Element:
        try:
            return self.elements[name]
        except KeyError:
            raise ConnectionError_(f"graph '{self.name}' has no element '{name}'") from None

    def bond_at(self, ref: PortRef) -> Bond | None:
        return self._connected.get(ref)

    def port_ref(self, port: PortLike) -> PortRef:
        """Resolve a port designation (as :meth:`connect` accepts it)."""
        return self._resolve(port)

    def parameter_table(self) -> dict[str, tuple[object, Parameter]]:
        """All parameters: ``{"elem.p" or "graph_param": (value, Parameter)}``."""
        out: dict[str, tuple[object, Parameter]] = {}
        for name, gp in self.params.items():
            out[name] = (gp.value, gp.spec)
        for el in self.elements.values():
            for p in el.parameters.values():  # units resolved for the element's port domains
                out[f"{el.name}.{p.name}"] = (el.values.get(p.name, p.default), p)
        return out

    def set_param(self, name: str, value: float) -> None:
        """Change a parameter's stored value (graph-level ``name`` or ``"element.param"``)."""
        if name in self.params:
            self.params[name].value = float(value)
        else:
            el, _, p = name.rpartition(".")
            if el not in self.elements:
                raise ParameterError(f"no parameter '{name}' in graph '{self.name}'")
            self.elements[el].set(**{p: value})
        self._version += 1

    # ------------------------------------------------------------------ internals
    def _resolve(self, port: PortLike) -> PortRef:
        if isinstance(port, str):
            if port in self.elements and port not in self.aliases:
                return self._single_port(port)  # (a port it grew or its only port: valid)
            if port in self.aliases:
                ref = self.aliases[port]
            else:
                el, _, p = port.rpartition(".")
                if el in self.elements:
                    ref = PortRef(el, p)
                else:
                    raise ConnectionError_(
                        f"'{port}' names no element, port or exposed port of graph '{self.name}'; "
                        f"elements: {', '.join(sorted(self.elements)) or '(none)'}"
                    )
        elif isinstance(port, PortRef):
            ref = port
        elif isinstance(port, Element):
            ref = self._single_port(port.name)
        elif isinstance(port, tuple):
            el, p = port
            ref = PortRef(el.name if isinstance(el, Element) else el, p)
        else:
            raise TypeError(f"cannot interpret {port!r} as a port")
        if ref.element not in self.elements:
            raise ConnectionError_(f"graph '{self.name}' has no element '{ref.element}'")
        el = self.elements[ref.element]
        if ref.port not in el.ports:
            raise ConnectionError_(
                f"element '{el.name}' ({el.kind}) has no port '{ref.port}'; its ports: {', '.join(el.ports)}"
            )
        return ref

    def _single_port(self, name: str) -> PortRef:
        el = self.elements[name]
        grown = el.grow_port()
        if grown is not None:
            return PortRef(name, grown)
        if len(el.ports) == 1:
            return PortRef(name, next(iter(el.ports)))
        if not el.ports:
            raise ConnectionError_(f"element '{name}' ({el.kind}) has no ports: it cannot be bonded")
        raise ConnectionError_(
            f"element '{name}' has ports {list(el.ports)}; name one, e.g. '{name}.{next(iter(el.ports))}'"
        )

    def _add_compound(self, sub: "BondGraph") -> None:
        prefix = sub.name + "."
        for pname, gp in sub.params.items():
            mine = self.params.get(pname)
            if mine is None:
                self.params[pname] = gp
            elif not cs.is_equal(mine.symbol, gp.symbol):
                raise ParameterError(
                    f"compound '{sub.name}' declares a parameter '{pname}' that clashes with this graph's "
                    "own; pass the parent's symbol into the compound instead of declaring it twice"
                )
        mapping: dict[str, str] = {}
        for el in sub.elements.values():
            new = el.copy(prefix=prefix)
            mapping[el.name] = new.name
            self.add(new)
        for b in sub.bonds:
            t = PortRef(mapping[b.tail.element], b.tail.port)
            h = PortRef(mapping[b.head.element], b.head.port)
            self.connect(t, h, name=prefix + b.name)
        for alias, ref in {**sub.aliases}.items():
            self.aliases[prefix + alias] = PortRef(mapping[ref.element], ref.port)
        for ename, ref in sub.exposed.items():
            self.aliases[prefix + ename] = PortRef(mapping[ref.element], ref.port)

    def unconnected_ports(self) -> list[PortRef]:
        # every key of _connected is a distinct, existing port: equal counts mean none is free
        if sum(len(el.ports) for el in self.elements.values()) == len(self._connected):
            return []
        out = []
        for el in self.elements.values():
            for p in el.ports:
                r = PortRef(el.name, p)
                if r not in self._connected:
                    out.append(r)
        return out

    def __repr__(self) -> str:
        return f"BondGraph({self.name!r}, {len(self.elements)} elements, {len(self.bonds)} bonds)"


def new(name: str = "graph") -> BondGraph:
    """Create an empty bond graph (BondGraphTools-style verb).

    Examples
    --------
    >>> from pbc_bond import new
    >>> new("rc")
    BondGraph('rc', 0 elements, 0 bonds)
    """
    return BondGraph(name)


def connect_chain(graph: BondGraph, ports: Iterable[PortLike]) -> list[Bond]:
    """Bond consecutive ports of ``ports`` (a convenience for series chains)."""
    ps = list(ports)
    return [graph.connect(a, b) for a, b in zip(ps, ps[1:])]
