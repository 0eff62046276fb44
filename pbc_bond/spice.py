"""SPICE netlists from electrical bond graphs, and ngspice runs read back.

Any bond graph whose elements can print themselves (the hooks
:meth:`~pbc_bond.element.Element.spice`, :meth:`~pbc_bond.element.Element.spice_state` and,
for junctions, :meth:`~pbc_bond.element.Element.spice_wiring`) becomes a circuit by the port
construction:

* every bond ``k`` is a terminal pair ``(P_k, N_k)`` with effort ``e = V(P_k) - V(N_k)`` and
  flow = the current that enters the element's side at ``P_k`` (the engine's power-in
  convention for both ends);
* a 0-junction joins all its ``P`` terminals and all its ``N`` terminals (parallel);
* a 1-junction strings its ports into one series loop: with ``(a, b) = (P, N)`` for a bond
  that points into the junction and ``(N, P)`` for one that points out, it wires
  ``b_i`` to ``a_{i+1}`` cyclically, so that ``sum(sign_i e_i) = 0`` and the current is common;
* every element port gets a 0 V sense source in series at ``P`` so that its current is a
  SPICE branch current; each galvanically separate part of the circuit is tied to ground at
  one node (one wire between separate parts carries no current).

Nonlinear laws are printed from the same casadi expressions we simulate
(:mod:`pbc_bond.infix`), as ngspice B sources.
"""
from __future__ import annotations

import io
import os
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import casadi as cs
import numpy as np

from .element import Element, Role
from .errors import BondGraphError, MissingDependencyError, SolverError
from .graph import BondGraph, PortRef
from .infix import to_infix
from .names import RefKind, candidates


class _UnionFind:
    def __init__(self) -> None:
        self.parent: dict = {}

    def find(self, a):
        self.parent.setdefault(a, a)
        while self.parent[a] != a:
            self.parent[a] = self.parent[self.parent[a]]
            a = self.parent[a]
        return a

    def union(self, a, b) -> None:
        ra, rb = self.find(a), self.find(b)
        if ra != rb:
            self.parent[rb] = ra


@dataclass
class Netlist:
    """A SPICE netlist and how to read the graph's port variables out of its results.

    Attributes
    ----------
    text : str
        The netlist (ngspice dialect).
    probes : dict
        ``"element.port" -> (node_plus, node_minus, sense_source)``.
    """

    text: str
    probes: dict[str, tuple[str, str, str]] = field(default_factory=dict)
    t_end: float = 0.0

    def write(self, path: str) -> None:
        from .io import write_text
        write_text(path, self.text, what="--netlist")


class SpiceContext:
    """What an element's :meth:`~pbc_bond.element.Element.spice` hook may use to print itself."""

    def __init__(self, emitter: "_Emitter", element) -> None:
        self._em, self.el = emitter, element

    @property
    def name(self) -> str:
        """A SPICE-safe name of the element."""
        return re.sub(r"[^A-Za-z0-9_]", "_", self.el.name)

    def nodes(self, port: str) -> tuple[str, str]:
        """``(plus, minus)`` nodes of a port, after its sense source."""
        return self._em.port_nodes(self.el.name, port)

    def sense(self, port: str) -> str:
        """Name of the 0 V source whose current is the port's power-in flow."""
        return self._em.sense_name(self.el.name, port)

    def param(self, name: str) -> float:
        return self._em.param_value(self.el, name)

    def e(self, port: str) -> cs.SX:
        """Symbol of the port's effort ``V(plus, minus)``."""
        a, b = self.nodes(port)
        return self._em.symbol(f"V({a},{b})" if b != "0" else f"V({a})")

    def f(self, port: str) -> cs.SX:
        """Symbol of the port's power-in flow ``I(sense)``."""
        return self._em.symbol(f"I({self.sense(port)})")

    def ref(self, name: str) -> cs.SX:
        return self._em.ref(name, self.el)

    def node_voltage(self, node: str) -> cs.SX:
        """Symbol of ``V(node)`` of an auxiliary node the element prints itself (an integrator)."""
        return self._em.symbol(f"V({node})")

    def print(self, expr) -> str:
        """The expression in B-source syntax."""
        return to_infix(cs.substitute(cs.SX(expr), self._em.param_syms, self._em.param_vals),
                        self._em.names)

    def card(self, line: str) -> None:
        self._em.cards.append(line)


class _Emitter:
    def __init__(self, graph: BondGraph, params: Mapping[str, float] | None) -> None:
        self.g = graph
        self.cards: list[str] = []
        self.names: dict[str, str] = {}
        self._syms: dict[str, cs.SX] = {}
        self.t = self.symbol("time")
        self.overrides = dict(params or {})
        unknown = [k for k in self.overrides if k not in graph.parameter_table()]
        if unknown:
            raise BondGraphError(f"unknown parameter(s) {unknown} for the netlist of graph '{graph.name}'")
        gp = [(gp.symbol, self.overrides.get(n, gp.value)) for n, gp in graph.params.items()]
        self.param_syms = cs.vertcat(*[s for s, _ in gp]) if gp else cs.SX(0, 1)
        self.param_vals = cs.vertcat(*[cs.SX(v) for _, v in gp]) if gp else cs.SX(0, 1)
        self._wire()

    # ------------------------------------------------------------ symbols
    def symbol(self, text: str) -> cs.SX:
        if text not in self._syms:
            s = cs.SX.sym(f"__sp{len(self._syms)}")
            self._syms[text] = s
            self.names[s.name()] = text
        return self._syms[text]

    def param_value(self, el, name: str) -> float:
        key = f"{el.name}.{name}"
        if key in self.overrides:
            return float(self.overrides[key])
        v = el.value_of(name)
        if isinstance(v, (cs.SX, cs.MX)):
            v = cs.evalf(cs.substitute(cs.SX(v), self.param_syms, self.param_vals))
        return float(v)

    def ref(self, name: str, who: Element):
        """The SPICE value or symbol of graph variable ``name`` referred to by ``who``'s law
        (:func:`pbc_bond.names.candidates`: in its scope first; a state through the
        owner's :meth:`~pbc_bond.element.Element.spice_state`)."""
        for hit in candidates(self.g, name, who.scope):
            kind = hit.kind
            if kind is RefKind.TIME:
                return self.t
            if kind is RefKind.GRAPH_PARAM:
                return float(self.overrides.get(hit.name, self.g.params[hit.name].value))
            if kind is RefKind.ELEMENT_PARAM:
                return self.param_value(self.g.elements[hit.element], hit.item)
            if kind is RefKind.PORT:
                if hit.element in self.junctions:
                    return self._junction_port(hit.element, hit.item, hit.var)
                sp = SpiceContext(self, self.g.elements[hit.element])
                return sp.e(hit.item) if hit.var == "e" else sp.f(hit.item)
            el = self.g.elements[hit.element]
            out = el.spice_state(hit.item, SpiceContext(self, el))
            if out is not None:
                return out
        raise BondGraphError(
            f"element '{who.name}' refers to '{name}', which has no SPICE equivalent; a netlist can "
            "use time, parameters, port efforts/flows and the states of C and I elements")

    def _junction_port(self, el: str, port: str, var: str) -> cs.SX:
        """Effort or power-in flow at a junction's port (junction ports have no sense source:
        the effort is the bond's terminal voltage, the flow minus the other end's)."""
        ref = PortRef(el, port)
        b = self.g.bond_at(ref)
        k = self.bond_index[b.name]
        if var == "e":
            a, n = self.node(("P", k)), self.node(("N", k))
            return self.symbol(f"V({a},{n})" if n != "0" else f"V({a})")
        other = b.head if b.tail == ref else b.tail
        if other.element in self.junctions:
            raise BondGraphError(f"the flow at '{el}.{port}' joins two junctions: no SPICE branch carries it; "
                                 "refer to a port of an element instead")
        return -SpiceContext(self, self.g.elements[other.element]).f(other.port)

    # ------------------------------------------------------------ topology
    def _wire(self) -> None:
        g = self.g
        if g.unconnected_ports():
            raise BondGraphError(f"cannot write a netlist: unconnected ports {[str(r) for r in g.unconnected_ports()]}")
        uf = _UnionFind()
        self.bond_index = {b.name: k for k, b in enumerate(g.bonds)}
        for k in range(len(g.bonds)):
            uf.find(("P", k)), uf.find(("N", k))
        self.junctions = set()
        for el in g.elements.values():
            wiring = el.spice_wiring()
            if wiring is None:
                continue
            self.junctions.add(el.name)
            ports = list(el.ports)
            ks = [self.bond_index[g.bond_at(PortRef(el.name, p)).name] for p in ports]
            if wiring == "parallel":
                for k in ks[1:]:
                    uf.union(("P", ks[0]), ("P", k))
                    uf.union(("N", ks[0]), ("N", k))
            elif wiring == "series":
                ab = []
                for p, k in zip(ports, ks):
                    into = g.bond_at(PortRef(el.name, p)).head == PortRef(el.name, p)
                    ab.append((("P", k), ("N", k)) if into else (("N", k), ("P", k)))
                for i in range(len(ab)):
                    uf.union(ab[i][1], ab[(i + 1) % len(ab)][0])
            else:
                raise BondGraphError(f"element '{el.name}': unknown SPICE wiring {wiring!r}")
        # galvanic parts: each element port joins its two terminals
        conn = _UnionFind()
        for k in range(len(g.bonds)):
            conn.union(uf.find(("P", k)), uf.find(("N", k)))
        roots = {uf.find(t) for k in range(len(g.bonds)) for t in (("P", k), ("N", k))}
        ground: dict = {}
        sources = [k for k, b in enumerate(g.bonds)
                   if g.elements[b.tail.element].role == Role.SOURCE
                   or g.elements[b.head.element].role == Role.SOURCE]
        for k in sources + list(range(len(g.bonds))):
            part = conn.find(uf.find(("N", k)))
            ground.setdefault(part, uf.find(("N", k)))
        names: dict = {}
        for r in sorted(roots, key=str):
            if ground.get(conn.find(r)) == r:
                names[r] = "0"
        i = 0
        for r in sorted(roots, key=lambda x: (x[1], x[0])):
            if r not in names:
                i += 1
                names[r] = f"n{i}"
        self.node = lambda term: names[uf.find(term)]

    def _port_bond(self, el: str, port: str) -> int:
        return self.bond_index[self.g.bond_at(PortRef(el, port)).name]

    def sense_name(self, el: str, port: str) -> str:
        return f"Vs_{self._port_bond(el, port)}_{re.sub(r'[^A-Za-z0-9_]', '_', el)}"

    def port_nodes(self, el: str, port: str) -> tuple[str, str]:
        k = self._port_bond(el, port)
        return f"x{k}_{re.sub(r'[^A-Za-z0-9_]', '_', el)}", self.node(("N", k))

    def emit(self, title: str) -> Netlist:
        probes: dict[str, tuple[str, str, str]] = {}
        for el in self.g.elements.values():
            if el.name in self.junctions:
                continue
            if type(el).spice is Element.spice:
                raise BondGraphError(
                    f"element '{el.name}' ({el.kind}) has no SPICE equivalent; netlists cover "
                    "Se, Sf, C, I, R (linear or with a law), TF, GY and junctions")
            for p in el.ports:
                k = self._port_bond(el.name, p)
                x, _ = self.port_nodes(el.name, p)
                vs = self.sense_name(el.name, p)
                self.cards.append(f"{vs} {self.node(('P', k))} {x} 0")
                probes[f"{el.name}.{p}"] = (self.node(("P", k)), self.node(("N", k)), vs)
            try:
                el.spice(SpiceContext(self, el))
            except NotImplementedError as exc:
                raise BondGraphError(f"element '{el.name}' ({el.kind}) cannot be written as SPICE: {exc}") from None
        return Netlist("\n".join([f"* {title}", *self.cards]), probes)


def netlist(graph: BondGraph, params: Mapping[str, float] | None = None) -> Netlist:
    """The SPICE netlist of an electrical bond graph (elements and wiring, no analysis cards).

    Raises
    ------
    BondGraphError
        If an element cannot be printed (the message names it) or a port is unconnected.
    """
    return _Emitter(graph, params).emit(f"pbc-bond netlist of graph '{graph.name}'")


@dataclass
class SpiceResult:
    """Waveforms of an ngspice transient run, by graph port (power-in convention)."""

    t: np.ndarray
    vectors: dict[str, np.ndarray]
    probes: dict[str, tuple[str, str, str]]
    log: str = ""

    def _v(self, node: str) -> np.ndarray:
        return np.zeros_like(self.t) if node == "0" else self.vectors[f"v({node})".lower()]

    def effort(self, element: str, port: str) -> np.ndarray:
        a, b, _ = self.probes[f"{element}.{port}"]
        return self._v(a) - self._v(b)

    def flow(self, element: str, port: str) -> np.ndarray:
        _, _, vs = self.probes[f"{element}.{port}"]
        return self.vectors[f"i({vs})".lower()]


def ngspice_available() -> bool:
    return shutil.which("ngspice") is not None


def run_ngspice(net: Netlist, t_end: float, t_step: float, max_step: float | None = None,
                reltol: float = 1e-6, timeout_s: float = 300.0, rshunt: float | None = None,
                abstol: float = 1e-12) -> SpiceResult:
    """Run a transient analysis of ``net`` with ``ngspice -b`` and read every probe back.

    Initial conditions are the graph's (``uic``).  ``rshunt`` adds ngspice's resistor from
    every node to ground (for circuits whose behavioural sources can conduct exactly nothing,
    e.g. a closed valve, which leaves a node floating); ``abstol`` is the absolute current
    tolerance, to be scaled with the circuit's units.  Raises :class:`SolverError` with
    ngspice's log if it fails, and a clear error if ngspice is not installed.
    """
    vecs = []
    for a, b, vs in net.probes.values():
        vecs += [f"v({n})" for n in (a, b) if n != "0"] + [f"i({vs})"]
    vecs = list(dict.fromkeys(vecs))
    tmax = max_step if max_step is not None else t_step
    deck = lambda out: "\n".join([
        net.text,
        f".options reltol={reltol} abstol={abstol:g} vntol=1e-9 method=gear maxord=2 itl4=100"
        + (f" rshunt={rshunt:g}" if rshunt else ""),
        f".tran {t_step:.6g} {t_end:.6g} 0 {tmax:.6g} uic",
        ".control", "set wr_singlescale", "set wr_vecnames", "run",
        f"wrdata {out} " + " ".join(vecs), ".endc", ".end", ""])
    log, written = ngspice_batch(deck, timeout_s)
    header = written.splitlines()[0].split()
    data = np.loadtxt(io.StringIO(written), skiprows=1, ndmin=2)
    cols = {h.lower(): data[:, i] for i, h in enumerate(header)}
    t = cols.pop("time")
    return SpiceResult(t, cols, net.probes, log)


def ngspice_batch(deck, timeout_s: float = 300.0) -> tuple[str, str]:
    """Run ``ngspice -b`` on ``deck(out_path)`` (the deck's text, which writes its results to
    ``out_path``) in a temporary directory: ``(log, text written to out_path)``.

    Raises
    ------
    MissingDependencyError
        If ngspice is not installed.
    SolverError
        If ngspice fails or writes nothing (the end of its log in the message).
    """
    exe = shutil.which("ngspice")
    if exe is None:
        raise MissingDependencyError("ngspice is not installed: `apt-get install -y ngspice` (Debian package)")
    with tempfile.TemporaryDirectory() as d:
        out = os.path.join(d, "out.txt")
        cir = os.path.join(d, "circuit.cir")
        with open(cir, "w") as fh:
            fh.write(deck(out))
        try:
            proc = subprocess.run([exe, "-b", cir], capture_output=True, text=True, timeout=timeout_s)
        except subprocess.TimeoutExpired:
            raise SolverError(f"ngspice did not finish within {timeout_s} s") from None
        log = proc.stdout + proc.stderr
        # ngspice -b exits 1 after a successful .control run without .print lines: judge by output
        failed = re.search(r"^\s*(error|fatal)|simulation\(s\) aborted|timestep too small", log,
                           re.IGNORECASE | re.MULTILINE)
        if failed or not os.path.exists(out):
            raise SolverError(f"ngspice failed (exit {proc.returncode}):\n{log[-3000:]}")
        with open(out) as fh:
            return log, fh.read()


# ----------------------------------------------------------------------------- standalone decks
def _trace_name(var: str, probe: str) -> str:
    """An ngspice vector name for a port variable: ``e_C_load_p`` for the effort on C_load.p."""
    return f"{var}_" + re.sub(r"\W", "_", probe)


def deck(net: Netlist, t_end: float, data_file: str, t_step: float | None = None,
         max_step: float | None = None, reltol: float = 1e-6, abstol: float = 1e-12,
         rshunt: float | None = None, title: str = "") -> str:
    """The text of a complete ngspice deck: ``net``, the analysis, the traces saved to a file.

    The ``.control`` block runs ``.tran`` from 0 to ``t_end`` (initial conditions from the
    graph, ``uic``), defines for every probed port ``element.port`` the vectors
    ``e_<element>_<port>`` (its voltage, V) and ``f_<element>_<port>`` (its current in the
    power-in convention, A), and writes them with ``wrdata`` to ``data_file`` (one time
    column, then one column per trace, a header line with the names; a relative name is
    relative to the directory ngspice runs in).  ``ngspice -b DECK`` runs it alone.
    """
    import math
    if not (t_end > 0 and math.isfinite(t_end)):
        raise BondGraphError(f"deck: t_end must be a positive time in seconds, not {t_end!r}")
    step = t_step if t_step is not None else t_end / 1000
    tmax = max_step if max_step is not None else step
    lets, names, legend = [], [], []
    for probe, (a, b, vs) in net.probes.items():
        va = "0" if a == "0" else f"v({a})"
        vb = "" if b == "0" else f" - v({b})"
        e, f = _trace_name("e", probe), _trace_name("f", probe)
        lets += [f"let {e} = {va}{vb}", f"let {f} = i({vs})"]
        names += [e, f]
        legend.append(f"* {e} [V], {f} [A]: {probe}")
    lines = [
        net.text.rstrip("\n").removesuffix(".end").rstrip("\n"),
        f"* standalone deck{': ' + title if title else ''}; traces (power-in convention):", *legend,
        f".options reltol={reltol} abstol={abstol:g} vntol=1e-9 method=gear maxord=2 itl4=100"
        + (f" rshunt={rshunt:g}" if rshunt else ""),
        ".control", "set wr_singlescale", "set wr_vecnames",
        f"tran {step:.6g} {t_end:.6g} 0 {tmax:.6g} uic", *lets,
        f"wrdata {data_file} " + " ".join(names), "quit", ".endc", ".end", ""]
    return "\n".join(lines)


def write_deck(graph_or_netlist, path, t_end: float, data_file: str | None = None,
               params: Mapping[str, float] | None = None, **options) -> Path:
    """Write a standalone ngspice deck (:func:`deck`) atomically; returns its path.

    Parameters
    ----------
    graph_or_netlist : BondGraph or Netlist
        An electrical graph (its netlist is made with ``params``) or a netlist.
    path : str or PathLike
        The deck (``.cir``, ``.sp``, ``.spice``, ``.net``, ``.cki``); checked first.
    t_end : float
        End of the transient (s): the model's time span.
    data_file : str, optional
        Where ``wrdata`` writes the traces; default ``<deck name>.data`` beside the deck when
        ngspice runs in the deck's directory.
    **options
        ``t_step``, ``max_step``, ``reltol``, ``abstol``, ``rshunt`` of :func:`deck`.
    """
    from .io import check_output_path, write_text
    target = check_output_path(path, (".cir", ".sp", ".spice", ".net", ".cki"), what="--netlist")
    graph = None if isinstance(graph_or_netlist, Netlist) else graph_or_netlist
    net = graph_or_netlist if graph is None else netlist(graph, params)
    title = graph.name if graph is not None else ""
    text = deck(net, float(t_end), data_file or f"{target.stem}.data", title=title, **options)
    write_text(target, text, what="--netlist")
    return target
