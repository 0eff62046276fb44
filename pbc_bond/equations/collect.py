"""The collector of what the laws define, and the resolution of the names they refer to
(:mod:`pbc_bond.names`) into DAE symbols."""
from __future__ import annotations

from typing import Mapping

import casadi as cs
import numpy as np

from ..causality import Causality
from ..element import EFFORT_OUT, FLOW_OUT, Bounds, Element, EventSpec
from ..errors import ParameterError
from ..graph import Bond, BondGraph, PortRef
from ..names import RefKind, resolve
from .context import StateBlock
from .variables import BondVariables


class Collector:
    """What the laws of a graph define, collected as they run (through the contexts of
    :mod:`.context` and :mod:`.batching`): bond-variable definitions, states, parameters,
    energies, outputs, quadratures, events and deferred references to states."""

    def __init__(self, graph: BondGraph, caus: Causality) -> None:
        self.g = graph
        self.caus = caus
        self.t = cs.SX.sym("t")
        self.vars = BondVariables(graph)
        self.status = np.zeros(self.vars.n, dtype=np.int8)  # 0 undefined, 1 defined, 2 derivative-defined
        #: (element, port) -> its bond: the graph's own index of connected ports (read only here)
        self.port_bond: Mapping[tuple[str, str], Bond] = graph.connections
        self.def_idx: list[list[int]] = []
        self.def_expr: list[cs.SX] = []
        self.def_who: list[list[str]] = []
        #: per definition block, its dependency edges (defining variable, defined variable) in W
        #: when a batch knew them, else None (then the Jacobian sparsity finds them)
        self.def_deps: list[tuple[np.ndarray, np.ndarray] | None] = []
        self.deriv_idx: list[list[int]] = []
        self.deriv_expr: list[cs.SX] = []
        self.deriv_who: list[list[str]] = []
        self.state_blocks: list[StateBlock] = []
        self.state_at: dict[str, tuple[int, int]] = {}
        self.energy: list[tuple[list[str], cs.SX]] = []
        self.extra_outputs: dict[str, cs.SX] = {}
        self.dissipation: dict[str, cs.SX] = {}
        self.integrals: dict[str, cs.SX] = {}
        self.events: list[EventSpec] = []
        self.refs: dict[str, tuple[cs.SX, str]] = {}
        self.p_syms: list[cs.SX] = []
        self.p_names: list[str] = []
        self.p_default: list[float] = []
        self.param_checks: list[tuple[list[str], cs.SX, tuple[float, float], str]] = []
        self._param_cache: dict[tuple[str, str], cs.SX] = {}
        #: (element, port) -> (offset of the bond's effort in W, of its flow, +1 if the port is the head)
        self.port_slot: dict[tuple[str, str], tuple[int, int, int]] = {}
        psl, V = self.port_slot, self.vars
        for b, ea, d in zip(graph.bonds, V.offset, V.dim):
            psl[b.tail] = (ea, ea + d, -1)
            psl[b.head] = (ea, ea + d, 1)
        #: ports that impose their bond's effort (PortRef is a tuple: plain tuples look it up)
        self.effort_out: set = set(caus.effort_setter.values())
        for name, gp in graph.params.items():
            self.p_syms.append(gp.symbol)
            self.p_names.append(name)
            self.p_default.append(gp.value)
            self.param_checks.append(([name], gp.symbol, gp.spec.bounds, gp.spec.unit))

    def causality_of(self, element: str, port: str) -> str:
        return EFFORT_OUT if (element, port) in self.effort_out else FLOW_OUT

    def add_definition(self, idx: list[int], expr: cs.SX, who: list[str], derivative: bool,
                       deps: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        self.status[idx] = 2 if derivative else 1
        if derivative:
            self.deriv_idx.append(idx)
            self.deriv_expr.append(expr)
            self.deriv_who.append(who if len(who) == len(idx) else who * len(idx))
        else:
            self.def_idx.append(idx)
            self.def_expr.append(expr)
            self.def_who.append(who if len(who) == len(idx) else who * len(idx))
            self.def_deps.append(deps)

    def add_states(self, block: StateBlock) -> None:
        nb = len(self.state_blocks)
        for i, n in enumerate(block.names):
            self.state_at[n] = (nb, i)
        self.state_blocks.append(block)

    def param_expr(self, el: Element, name: str, bounds: Bounds | None = None) -> cs.SX:
        """The expression of ``el``'s parameter ``name``: a new DAE parameter for a number,
        the expression itself for an expression of graph parameters; checked against its
        declared bounds (and ``bounds``, a range the asking law needs) before integrating."""
        key = (el.name, name)
        expr = self._param_cache.get(key)
        if expr is None:
            expr = self._param_cache[key] = self._new_param(el, name)
        if bounds is not None:
            self.param_checks.append(([f"{el.name}.{name}"], expr, Bounds.of(bounds), el.parameters[name].unit))
        return expr

    def _new_param(self, el: Element, name: str) -> cs.SX:
        if name not in el.parameters:
            raise ParameterError(f"element '{el.name}' has no parameter '{name}' (its law asked for it)")
        spec = el.parameters[name]
        v = el.value_of(name)
        full = f"{el.name}.{name}"
        if isinstance(v, (cs.SX, cs.MX)):
            expr = cs.SX(v)
        elif isinstance(v, (int, float)):
            expr = cs.SX.sym(full)
            self.p_syms.append(expr)
            self.p_names.append(full)
            self.p_default.append(float(v))
        else:
            raise ParameterError(f"parameter '{full}' has value {v!r}: give a number (SI) or a casadi expression")
        self.param_checks.append(([full], expr, spec.bounds, spec.unit))
        return expr

    def ref(self, name: str, who: Element) -> cs.SX:
        """The symbol of graph variable ``name`` referred to by ``who``'s law (in its scope,
        :func:`pbc_bond.names.resolve`).  States and outputs are not known before every law
        has run: they get a placeholder symbol, substituted by the assembly."""
        hit = resolve(self.g, name, who.scope)
        kind = hit.kind
        if kind is RefKind.TIME:
            return self.t
        if kind is RefKind.GRAPH_PARAM:
            return self.g.params[hit.name].symbol
        if kind is RefKind.ELEMENT_PARAM:
            return self.param_expr(self.g.elements[hit.element], hit.item)
        if kind is RefKind.PORT:  # in the element's power-in convention
            ref = PortRef(hit.element, hit.item)
            b = self.port_bond[ref]
            s = self.vars.sym((b.name, hit.var))
            return -s if hit.var == "f" and b.tail == ref else s
        full = hit.name
        if full not in self.refs:
            self.refs[full] = (cs.SX.sym(f"ref[{full}]"), who.name)
        return self.refs[full][0]

    def run_laws(self, batch: bool) -> None:
        """Call every element's law (batched where possible: :func:`.batching.run_laws`)."""
        from .batching import run_laws
        run_laws(self, batch)
