"""Batching: elements of one class, causality, bond orientations and parameter kinds
share one vectorised law call (:meth:`~pbc_bond.element.Element.batch_signature`)."""
from __future__ import annotations

from collections.abc import Hashable
from typing import TYPE_CHECKING

import casadi as cs
import numpy as np

from ..element import EFFORT_OUT, FLOW_OUT, Bounds, Element
from .context import ElementContext, NotBatchable, Setters, StateBlock
from .variables import broadcast

if TYPE_CHECKING:
    from .collect import Collector

#: groups of identical elements at least this large have their law called once, on vectors
BATCH_MIN = 2


class BatchContext(Setters):
    """The law context of ``k`` elements of one batch: ports, parameters and states are
    ``k``-vectors.  Everything is staged and handed to the builder only if the law finishes;
    a request that cannot be vectorised raises :class:`NotBatchable`."""

    def __init__(self, builder: "Collector", els: list[Element], tag: str,
                 slots: list[tuple] | None = None) -> None:
        self.b = builder
        self.els = els
        self.first = els[0]
        self.names = [el.name for el in els]
        self.k = len(els)
        self.t = builder.t
        self.tag = tag
        self._params: dict[str, cs.SX] = {}
        self._idx_cache: dict[tuple[str, str], list[int]] = {}
        self._first: dict[int, tuple[str, str]] | None = None
        self._idx_arrays: dict[tuple[str, str], np.ndarray] = {}
        if slots is not None:  # port_slot entries per element, in port order (from batch_key)
            for i, pname in enumerate(self.first.ports):
                column = [sl[i] for sl in slots]
                self._idx_cache[(pname, "e")] = [c[0] for c in column]
                self._idx_cache[(pname, "f")] = [c[1] for c in column]
        self.staged_defs: list[tuple[list[int], cs.SX, bool]] = []
        self.staged_states: list[StateBlock] = []
        self.staged_energy: list[cs.SX] = []
        self.staged_params: list[tuple[cs.SX | None, list[str], list[float], tuple, str, cs.SX]] = []

    def _idx(self, port: str, var: str) -> list[int]:
        key = (port, var)
        hit = self._idx_cache.get(key)
        if hit is None:
            ps, j = self.b.port_slot, 0 if var == "e" else 1
            hit = self._idx_cache[key] = [ps[(n, port)][j] for n in self.names]
        return hit

    def causality(self, port: str) -> str:
        return self.b.causality_of(self.first.name, port)

    def sign(self, port: str) -> int:
        return self.b.port_slot[(self.first.name, port)][2]

    def e(self, port: str) -> cs.SX:
        return self.b.vars.W[self._idx(port, "e")]

    def f(self, port: str) -> cs.SX:
        f = self.b.vars.W[self._idx(port, "f")]
        return f if self.sign(port) > 0 else -f

    def _assign(self, port: str, var: str, expr, derivative: bool = False) -> None:
        want = EFFORT_OUT if var == "e" else FLOW_OUT
        if self.causality(port) != want:
            raise NotBatchable  # the element-by-element call raises the proper error
        x = cs.SX(expr)
        if x.numel() not in (1, self.k):
            raise NotBatchable
        x = broadcast(x, self.k)
        if var == "f" and self.sign(port) < 0:
            x = -x
        self.staged_defs.append((self._idx(port, var), x, derivative))

    def param(self, name: str, bounds: Bounds | None = None) -> cs.SX:
        expr = self._param(name)
        if bounds is not None:  # a range this law needs: one more check on the same rows
            names = [f"{el.name}.{name}" for el in self.els]
            self.staged_params.append((None, names, [], Bounds.of(bounds), self.first.parameters[name].unit, expr))
        return expr

    def _param(self, name: str) -> cs.SX:
        if name in self._params:
            return self._params[name]
        if name not in self.first.parameters:
            raise NotBatchable
        spec = self.first.parameters[name]
        default = spec.default
        values = [el.values.get(name, default) for el in self.els]
        if default is None and any(v is None for v in values):
            values = [el.value_of(name) for el in self.els]  # raises, naming the element
        names = [f"{el.name}.{name}" for el in self.els]
        kinds = {type(v) for v in values}
        if kinds <= {int, float} or all(isinstance(v, (int, float)) for v in values):
            expr = cs.SX.sym(f"{self.tag}.{name}", self.k)
            self.staged_params.append((expr, names, [float(v) for v in values], spec.bounds, spec.unit, expr))
        elif all(isinstance(v, (cs.SX, cs.MX)) for v in values):
            expr = cs.vertcat(*[cs.SX(v) for v in values])
            self.staged_params.append((None, names, [], spec.bounds, spec.unit, expr))
        else:
            raise NotBatchable
        self._params[name] = expr
        return expr

    def state(self, name: str, initial, nominal=None) -> cs.SX:
        names = [f"{el.name}.{name}" for el in self.els]
        if any(n in self.b.state_at for n in names):
            raise NotBatchable
        sym = cs.SX.sym(f"{self.tag}.{name}", self.k)
        init = broadcast(initial, self.k)
        nom = broadcast(nominal, self.k) if nominal is not None else cs.fmax(cs.fabs(init), 1e-300)
        self.staged_states.append(StateBlock(names, sym, init, nom, [el.name for el in self.els]))
        return sym

    def der(self, name: str, expr) -> None:
        for blk in self.staged_states:
            if blk.names[0] == f"{self.first.name}.{name}":
                blk.derivative = broadcast(expr, self.k)
                return
        raise NotBatchable

    def energy(self, expr) -> None:
        self.staged_energy.append(broadcast(expr, self.k))

    def _refuse(self, *args, **kwargs):
        raise NotBatchable

    ref = dissipation = integral = output = event = _refuse

    def _dependencies(self, idx: list[int], x: cs.SX) -> tuple[np.ndarray, np.ndarray] | None:
        """Edges (defining variable, defined variable) of the definitions ``W[idx] = x``.

        A batched law is elementwise and reads only its own elements' ports, so row ``j``
        depends on element ``j``'s port variables exactly as row 0 does on element 0's: the
        bond variables in row 0's expression give the pattern for all ``k`` rows.  None if
        row 0 reads a variable that is not one of element 0's (then the Jacobian sparsity of
        the block is used)."""
        cols = self.b.vars.indices_in(x[0])
        if not cols:
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        if self._first is None:  # element 0's variable -> (port, var), and the index arrays
            self._first = {lst[0]: key for key, lst in self._idx_cache.items()}
            self._idx_arrays = {key: np.asarray(lst, dtype=np.int64) for key, lst in self._idx_cache.items()}
        keys = [self._first.get(c) for c in cols]
        if None in keys:
            return None
        src = np.concatenate([self._idx_arrays[key] for key in keys])
        return src, np.tile(np.asarray(idx, dtype=np.int64), len(keys))

    def commit(self) -> None:
        b = self.b
        for idx, x, derivative in self.staged_defs:
            if b.status[idx].any():
                raise NotBatchable
        for sym, names, defaults, bounds, unit, expr in self.staged_params:
            if sym is not None:
                b.p_syms.append(sym)
                b.p_names += names
                b.p_default += defaults
            b.param_checks.append((names, expr, bounds, unit))
        who = [el.name for el in self.els]
        for idx, x, derivative in self.staged_defs:
            b.add_definition(idx, x, who, derivative, None if derivative else self._dependencies(idx, x))
        for blk in self.staged_states:
            b.add_states(blk)
        for x in self.staged_energy:
            b.energy.append((who, x))


def batch_key(c: "Collector", el: Element) -> tuple[Hashable, tuple] | None:
    """``(key, slots)``: elements with equal keys can share one vectorised law call, and
    ``slots`` are the element's ``port_slot`` entries in port order (None: never batch)."""
    cls = type(el)
    ok = _BATCHABLE.get(cls)
    if ok is None:
        ok = _batchable_class(cls)
    if not ok:
        return None
    sig = el.batch_signature()
    if sig is None:
        return None
    name, ps, eo = el.name, c.port_slot, c.effort_out
    ports, slots = [], []
    for pname, port in el.ports.items():
        pk = (name, pname)
        slot = ps.get(pk)
        # (a scalar port's bond is scalar: only its own or the generic domain bonds to it)
        if slot is None or not port.domain.scalar:
            return None
        ports.append((id(port), pk in eo, slot[2]))  # (ports are shared objects: see element.port)
        slots.append(slot)
    values = el.values
    kinds = tuple([_value_kind(values.get(p.name, p.default)) for p in el.PARAMS])
    return (cls, sig, tuple(ports), kinds), tuple(slots)


def run_laws(c: "Collector", batch: bool) -> None:
    """Call the law of every element of ``c``'s graph: once per batch of at least
    :data:`BATCH_MIN` elements with equal :func:`batch_key`, element by element otherwise
    (and for a batch whose law asks for something it cannot vectorise)."""
    elements = list(c.g.elements.values())
    n = len(elements)
    groups: dict[Hashable, list[int]] = {}  # key -> element indices
    group_slots: dict[Hashable, list[tuple]] = {}
    key_of: list[Hashable | None] = [None] * n
    if batch:
        for i, el in enumerate(elements):
            hit = batch_key(c, el)
            if hit is not None:
                key, slots = hit
                if key in groups:
                    groups[key].append(i)
                    group_slots[key].append(slots)
                else:
                    groups[key], group_slots[key] = [i], [slots]
                key_of[i] = key
    done = bytearray(n)
    for i, el in enumerate(elements):
        if done[i]:
            continue
        key = key_of[i]
        members = groups[key] if key is not None else ()
        if len(members) >= BATCH_MIN:
            group = [elements[j] for j in members]
            ctx = BatchContext(c, group, f"batch{len(c.state_blocks)}_{el.name}", group_slots[key])
            try:
                el.law(ctx)
                ctx.commit()
                for j in members:
                    done[j] = 1
                continue
            except NotBatchable:
                for j in members:  # element by element, never again as a batch
                    key_of[j] = None
        el.law(ElementContext(c, el))
        done[i] = 1


def _value_kind(v) -> str:
    """How a parameter value enters a batch: absent, a number, or an expression."""
    return "none" if v is None else "num" if isinstance(v, (int, float)) else "expr"


_BATCHABLE: dict[type, bool] = {}


def _batchable_class(cls: type) -> bool:
    """Whether ``cls`` declares a batch signature for its own law (a subclass that overrides
    :meth:`law` is never batched through its parent's signature)."""
    if cls not in _BATCHABLE:
        owner = next(c for c in cls.__mro__ if "batch_signature" in c.__dict__)
        _BATCHABLE[cls] = owner is not Element and cls.law is owner.law
    return _BATCHABLE[cls]

