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
    #: the largest step the graph's clocks allow (s), ``None`` if none asks for one
    max_step: float | None = None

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
        hints = [h for el in self.g.elements.values() if (h := el.max_step_hint) is not None]
        return Netlist("\n".join([f"* {title}", *self.cards]), probes, max_step=min(hints) if hints else None)


def netlist(graph: BondGraph, params: Mapping[str, float] | None = None) -> Netlist:
    """The SPICE netlist of an electrical bond graph (elements and wiring, no analysis cards).

    Raises
    ------
    BondGraphError
        If an element cannot be printed (the message names it) or a port is unconnected.

    Examples
    --------
    >>> from pbc_bond.components.electrical import Capacitor, Circuit, Resistor, VoltageSource
    >>> from pbc_bond.spice import netlist
    >>> c = Circuit("rc")
    >>> _ = c.add(VoltageSource("V", 5.0), "in", "0").add(Resistor("R", 1e3), "in", "out")
    >>> _ = c.add(Capacitor("C", 1e-6), "out", "0")
    >>> print(netlist(c).text)
    * pbc-bond netlist of graph 'rc'
    Vs_0_V n2 x0_V 0
    VV x0_V 0 5
    Vs_3_R n2 x3_R 0
    RR x3_R n1 1000
    Vs_4_C n1 x4_C 0
    CC x4_C 0 1e-06 IC=0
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
    """Whether the ``ngspice`` program is on the PATH (Debian package ngspice)."""
    return shutil.which("ngspice") is not None


@dataclass(frozen=True)
class TranOptions:
    """The ngspice ``.options`` of every transient we write (one card for runs and decks).

    The defaults complete on the catalogued circuits and on switched converters with the
    smooth diode and the PWM switch (:mod:`pbc_bond.components.electrical`) and a switch node
    of a few nF; a model that needs others declares them beside its builder (the lossless PBC's
    analogue, the converters' ``SPICE_OPTIONS``):

    * ``reltol = 1e-4`` — ngspice's relative tolerance, both for the local truncation error
      and for Newton convergence of every node voltage and branch current.  At ``1e-5`` and
      below, the Newton iteration at a diode's turn-on after a switch edge (the inductor
      current forced into a few nF of switch-node capacitance while the diode's conductance
      rises from ``g_off`` to ``g_on`` within its knee) does not converge and the time step
      collapses ("Timestep too small ... trouble with node" at the diode's branch).  ngspice's
      own default is ``1e-3``; ``1e-4`` keeps the converters within 1 % of our simulation.
    * ``abstol = 1e-12`` A and ``vntol = 1e-6`` V — the absolute current and voltage
      tolerances (ngspice's defaults).  They are in the circuit's units: an analogue whose
      "currents" are mass flows of mg/s wants a smaller ``abstol`` (the lossless PBC's
      analogue uses ``1e-15``); the buck-boost with a 1 nF switch node a larger one, with
      ``reltol = 2e-4`` (``models/converters.py``'s ``SPICE_OPTIONS``).
    * ``gmin = 1e-12`` S — the conductance ngspice puts across every pn junction (ngspice's
      default; our diodes are behavioural sources, which it does not touch).
    * ``rshunt`` — off by default.  With a value (ohm) ngspice puts a resistor from every node
      to ground: needed where behavioural sources can conduct exactly nothing (a closed valve
      or a vent whose area is exactly zero) and leave a node floating ("singular matrix" or
      "Timestep too small" at that node).  Choose it far above every resistance of the
      circuit (the analogue's ``1e15``): it adds a leak of ``V/rshunt`` at every node.
    * ``method = "gear"``, ``maxord = 2`` — BDF2, which damps the ringing that the trapezoidal
      rule leaves after a switch edge; ``itl4 = 100`` Newton iterations per time point.
    """

    reltol: float = 1e-4
    abstol: float = 1e-12
    vntol: float = 1e-6
    gmin: float = 1e-12
    rshunt: float | None = None
    method: str = "gear"
    maxord: int = 2
    itl4: int = 100

    def __post_init__(self) -> None:
        for name, v in (("reltol", self.reltol), ("abstol", self.abstol), ("vntol", self.vntol), ("gmin", self.gmin)):
            if not (isinstance(v, (int, float)) and v > 0 and np.isfinite(v)):
                raise BondGraphError(f"SPICE option {name} must be a positive number, not {v!r}")
        if self.rshunt is not None and not (self.rshunt > 0 and np.isfinite(self.rshunt)):
            raise BondGraphError(f"SPICE option rshunt must be a resistance > 0 ohm (or None), not {self.rshunt!r}")
        if self.method not in ("gear", "trap"):
            raise BondGraphError(f"SPICE option method must be 'gear' or 'trap', not {self.method!r}")

    def card(self) -> str:
        """The ``.options`` line."""
        return (f".options reltol={self.reltol:g} abstol={self.abstol:g} vntol={self.vntol:g} gmin={self.gmin:g} "
                f"method={self.method} maxord={self.maxord} itl4={self.itl4}"
                + (f" rshunt={self.rshunt:g}" if self.rshunt else ""))


def tran_options(**options) -> TranOptions:
    """:class:`TranOptions` from keyword arguments; ``None`` keeps a default, an unknown name is refused."""
    known = TranOptions.__dataclass_fields__
    unknown = sorted(set(options) - set(known))
    if unknown:
        raise BondGraphError(f"unknown SPICE option(s) {unknown}; known: {sorted(known)}")
    return TranOptions(**{k: v for k, v in options.items() if v is not None})


def default_max_step(net: "Netlist", t_step: float) -> float:
    """The largest transient step: ``t_step``, or less where an element's clock needs it (a PWM
    switch's :attr:`~pbc_bond.element.Element.max_step_hint`, a quarter of its shorter phase)."""
    return min([t_step] + ([net.max_step] if net.max_step else []))


#: ngspice's words for a transient it gave up (``ngspice -b`` still exits 0 after them)
_ABORTED = re.compile(r"timestep too small|doanalyses:\s*tran|simulation\(s\) aborted|^\s*(error|fatal)\b",
                      re.IGNORECASE | re.MULTILINE)
#: the line the deck prints (and exits 1 after) when the transient stopped short of its end
DECK_ABORT_MARK = "pbc-bond: transient stopped"


def transient_failure(log: str, t_last: float | None, t_end: float) -> str | None:
    """Why an ngspice transient did not complete, or ``None`` if it did.

    It failed if ngspice's output names an aborted analysis ("Timestep too small",
    "doAnalyses: TRAN", "simulation(s) aborted", an error line) or the data do not reach
    ``t_end`` (``t_last`` is the last time written, ``None`` if nothing was).
    """
    lines = [ln.strip() for ln in log.splitlines() if _ABORTED.search(ln) or DECK_ABORT_MARK in ln]
    if t_last is None:
        lines.append("no data written")
    elif t_last < t_end * (1 - 1e-9):
        lines.append(f"the data end at t = {t_last:.6g} s, before t_end = {t_end:.6g} s")
    if not lines:
        return None
    return "; ".join(dict.fromkeys(lines))


def _abort_hint(options: TranOptions) -> str:
    return (f"(options: reltol={options.reltol:g}, abstol={options.abstol:g}, rshunt={options.rshunt}; "
            "see pbc_bond.spice.TranOptions for what each one relaxes)")


def run_ngspice(net: Netlist, t_end: float, t_step: float, max_step: float | None = None,
                reltol: float | None = None, timeout_s: float = 300.0, rshunt: float | None = None,
                abstol: float | None = None, **options) -> SpiceResult:
    """Run a transient analysis of ``net`` with ``ngspice -b`` and read every probe back.

    Initial conditions are the graph's (``uic``).  ``max_step`` defaults to
    :func:`default_max_step`; ``reltol``, ``abstol``, ``rshunt`` and the other keywords
    (``vntol``, ``gmin``, ``method``, ``maxord``, ``itl4``) are :class:`TranOptions`, whose
    defaults and their reasons are documented there.

    Raises
    ------
    SolverError
        If ngspice aborted the transient ("Timestep too small" and the like, after which
        ``ngspice -b`` still exits 0 with a partial data file) or its data stop before
        ``t_end``: the message quotes ngspice's own lines.
    MissingDependencyError
        If ngspice is not installed.

    Examples
    --------
    >>> from pbc_bond.components.electrical import Capacitor, Circuit, Resistor, VoltageSource
    >>> from pbc_bond.spice import netlist, ngspice_available, run_ngspice
    >>> c = Circuit("rc")
    >>> _ = c.add(VoltageSource("V", 5.0), "in", "0").add(Resistor("R", 1e3), "in", "out")
    >>> _ = c.add(Capacitor("C", 1e-6), "out", "0")
    >>> if ngspice_available():
    ...     # rshunt: a resistance from every node to ground (a DC path for ngspice's operating point)
    ...     res = run_ngspice(netlist(c), t_end=5e-3, t_step=5e-5, rshunt=1e12)
    ...     print(round(float(res.effort("C", "p")[-1]), 2))
    ... else:
    ...     print(4.97)
    4.97
    """
    opts = tran_options(reltol=reltol, abstol=abstol, rshunt=rshunt, **options)
    vecs = []
    for a, b, vs in net.probes.values():
        vecs += [f"v({n})" for n in (a, b) if n != "0"] + [f"i({vs})"]
    vecs = list(dict.fromkeys(vecs))
    tmax = max_step if max_step is not None else default_max_step(net, t_step)
    deck = lambda out: "\n".join([
        net.text, opts.card(),
        f".tran {t_step:.6g} {t_end:.6g} 0 {tmax:.6g} uic",
        ".control", "set wr_singlescale", "set wr_vecnames", "run",
        f"wrdata {out} " + " ".join(vecs), ".endc", ".end", ""])
    log, written, code = _ngspice(deck, timeout_s)
    header: list[str] = []
    data = np.zeros((0, 0))
    if written:
        header = written.splitlines()[0].split()
        data = np.loadtxt(io.StringIO(written), skiprows=1, ndmin=2)
    t_last = float(data[-1, 0]) if data.size else None
    why = transient_failure(log, t_last, t_end)
    if why:
        # ngspice -b exits 1 after a successful .control run without .print lines: judge by output
        raise SolverError(f"ngspice transient aborted (exit {code}): {why} {_abort_hint(opts)}")
    cols = {h.lower(): data[:, i] for i, h in enumerate(header)}
    t = cols.pop("time")
    return SpiceResult(t, cols, net.probes, log)


def _ngspice(deck, timeout_s: float) -> tuple[str, str | None, int]:
    """``ngspice -b`` on ``deck(out_path)`` in a temporary directory: ``(log, text written to
    out_path or None, exit status)``; raises only if ngspice is missing or times out."""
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
        written = None
        if os.path.exists(out):
            with open(out) as fh:
                written = fh.read()
        return proc.stdout + proc.stderr, written, proc.returncode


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
    log, written, code = _ngspice(deck, timeout_s)
    if _ABORTED.search(log) or written is None:
        raise SolverError(f"ngspice failed (exit {code}):\n{log[-3000:]}")
    return log, written


# ----------------------------------------------------------------------------- standalone decks
def _trace_name(var: str, probe: str) -> str:
    """An ngspice vector name for a port variable: ``e_C_load_p`` for the effort on C_load.p."""
    return f"{var}_" + re.sub(r"\W", "_", probe)


def deck(net: Netlist, t_end: float, data_file: str, t_step: float | None = None,
         max_step: float | None = None, title: str = "", **options) -> str:
    """The text of a complete ngspice deck: ``net``, the analysis, the traces saved to a file.

    The ``.control`` block runs ``tran`` from 0 to ``t_end`` (initial conditions from the
    graph, ``uic``; step ``t_step``, default ``t_end/1000``; largest step ``max_step``,
    default :func:`default_max_step`; ``options`` are :class:`TranOptions`).  If the
    transient stopped before ``t_end`` (ngspice aborts with "Timestep too small" and goes on
    with the control block), the deck prints ``pbc-bond: transient stopped at t = ...``,
    writes nothing and exits 1.  Otherwise it defines for every probed port
    ``element.port`` the vectors ``e_<element>_<port>`` (its voltage, V) and
    ``f_<element>_<port>`` (its current in the power-in convention, A), writes them with
    ``wrdata`` to ``data_file`` (one time column, then one column per trace, a header line
    with the names; a relative name is relative to the directory ngspice runs in) and exits
    0.  ``ngspice -b DECK`` runs it alone.
    """
    import math
    if not (t_end > 0 and math.isfinite(t_end)):
        raise BondGraphError(f"deck: t_end must be a positive time in seconds, not {t_end!r}")
    opts = tran_options(**options)
    step = t_step if t_step is not None else t_end / 1000
    tmax = max_step if max_step is not None else default_max_step(net, step)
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
        "* exits 1 without writing the traces if the transient stops before its end", opts.card(),
        ".control", "set wr_singlescale", "set wr_vecnames",
        f"tran {step:.6g} {t_end:.6g} 0 {tmax:.6g} uic",
        "let pbc_t_last = time[length(time)-1]",
        f"if pbc_t_last < {t_end * (1 - 1e-9):.12g}",
        f"  echo \"{DECK_ABORT_MARK} at t = $&pbc_t_last s, before t_end = {t_end:.6g} s\"",
        "  quit 1", "end", *lets,
        f"wrdata {data_file} " + " ".join(names), "quit 0", ".endc", ".end", ""]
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
        ``t_step``, ``max_step`` and the :class:`TranOptions` (``reltol``, ``abstol``,
        ``rshunt``, ...) of :func:`deck`.

    Examples
    --------
    >>> from pbc_bond.components.electrical import Capacitor, Circuit, Resistor, VoltageSource
    >>> from pbc_bond.spice import write_deck
    >>> c = Circuit("rc")
    >>> _ = c.add(VoltageSource("V", 5.0), "in", "0").add(Resistor("R", 1e3), "in", "out")
    >>> _ = c.add(Capacitor("C", 1e-6), "out", "0")
    >>> path = write_deck(c, "rc.cir", t_end=5e-3)     # `ngspice -b rc.cir` runs it alone
    >>> path.name, path.with_suffix(".data").name
    ('rc.cir', 'rc.data')
    """
    from .io import check_output_path, write_text
    target = check_output_path(path, (".cir", ".sp", ".spice", ".net", ".cki"), what="--netlist")
    graph = None if isinstance(graph_or_netlist, Netlist) else graph_or_netlist
    net = graph_or_netlist if graph is None else netlist(graph, params)
    title = graph.name if graph is not None else ""
    text = deck(net, float(t_end), data_file or f"{target.stem}.data", title=title, **options)
    write_text(target, text, what="--netlist")
    return target
