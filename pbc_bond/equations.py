"""From a causal bond graph to a semi-explicit index-1 casadi DAE.

Each element's law, called for the causality SCAP gave it, defines the output variable of
each of its ports as a casadi expression of its inputs.  Those definitions form a directed
graph over bond variables.  Its cycles are algebraic loops: they are torn (greedy
feedback-vertex choice) and the tear variables become algebraic unknowns ``z`` with residuals
``z - def(z) = 0``.  Storages in derivative causality get their output as an algebraic unknown
too, with the residual ``z - dQ/dt``, ``dQ/dt`` obtained by automatic differentiation
(``jtimes``) along the ODE; this is index 1 as long as ``Q`` depends on states only, and an
error naming the storage otherwise.  Everything else is resolved by sequential substitution
(``casadi.substitute_inplace``), so no expression is duplicated.

Generation is vectorised where it can be, because a casadi call from Python costs 5-25 us
and a graph of 10 000 sections has 10^5 bond variables:

* all bond variables are one symbol vector ``W``, and every element's power in, every bond
  variable as an output, and the dependency graph (the Jacobian sparsity of the definitions)
  are computed with a handful of casadi calls, not one per bond;
* elements that declare an :meth:`~pbc_bond.element.Element.batch_signature` (the linear
  generic elements) and share it, their causality, bond orientations and parameter kinds
  are *batched*: their law is called once, with vectors for ports, parameters and states.
  A law that asks a batch for something it cannot vectorise (a reference, an event, ...)
  is simply called element by element instead;
* because a batched law is elementwise and reads only its own elements' ports, the
  dependencies of a batch's definitions follow from the symbols of its first row; the
  Jacobian sparsity is computed only for the definitions made element by element.
"""
from __future__ import annotations

import difflib
from collections.abc import Hashable
from dataclasses import dataclass, field
from typing import Mapping

import casadi as cs
import networkx as nx
import numpy as np

from ._gc import gc_paused
from .causality import Causality, assign_causality
from .element import EFFORT_OUT, FLOW_OUT, Element, EventSpec
from .errors import BondGraphError, CausalityError, ParameterError
from .graph import Bond, BondGraph, PortRef

VarKey = tuple[str, str]  # (bond name, "e" | "f")

#: groups of identical elements at least this large have their law called once, on vectors
BATCH_MIN = 2


@dataclass
class DAE:
    """A symbolic semi-explicit DAE ``x' = f(x,z,p,t)``, ``0 = g(x,z,p,t)``, ``q' = l(x,z,p,t)``.

    All arrays are casadi SX column vectors; names are in the matching lists.
    ``param_checks`` holds ``(names, expression, bounds, unit)``: the expression has one row
    per name (a batch of elements shares one entry).
    """

    x: cs.SX
    z: cs.SX
    p: cs.SX
    t: cs.SX
    ode: cs.SX
    alg: cs.SX
    quad: cs.SX
    x0: cs.SX  # function of p
    x_nominal: cs.SX  # function of p
    y: cs.SX  # named outputs
    x_names: list[str]
    z_names: list[str]
    p_names: list[str]
    p_default: list[float]
    q_names: list[str]
    y_names: list[str]
    param_checks: list[tuple[list[str], cs.SX, tuple[float, float], str]]
    events: list[EventSpec]
    ledger: dict[str, list[str]]  # role -> element names
    energy_names: dict[str, str]  # element -> output name of its stored energy
    power_names: dict[str, str]  # element -> output name of its power in
    junctions: list[str] = field(default_factory=list)


@dataclass
class _StateBlock:
    """States declared by one law call: one state, or one per element of a batch."""

    names: list[str]
    symbol: cs.SX
    initial: cs.SX
    nominal: cs.SX
    elements: list[str]
    derivative: cs.SX | None = None


class _NotBatchable(Exception):
    """A batched law asked for something only the element-by-element context offers."""


def _broadcast(expr, k: int) -> cs.SX:
    """``expr`` as a column of ``k`` rows (a scalar is repeated)."""
    x = cs.SX(expr)
    if x.numel() == 1 and k != 1:
        return cs.repmat(x, k, 1)
    return cs.vec(x)


class _Vars:
    """All bond variables of a graph as one symbol vector, bond by bond, effort then flow.

    Per bond (in ``graph.bonds`` order): ``offset[i]`` of its effort in :attr:`W` (its flow
    follows at ``offset[i] + dim[i]``), ``dim[i]``, and whether both ends have the scalar
    product ``e * f`` as power (``scalar[i]``, the fast path of :func:`_powers`).
    """

    def __init__(self, graph: BondGraph) -> None:
        self.bond_index: dict[str, int] = {}
        self.offset: list[int] = []
        self.dim: list[int] = []
        self.scalar: list[bool] = []
        names: list[str] = []
        n = 0
        bi, off, dims, scalar = self.bond_index, self.offset, self.dim, self.scalar
        for i, b in enumerate(graph.bonds):
            nm, dim = b.name, b.dim
            bi[nm] = i
            off.append(n)
            dims.append(dim)
            scalar.append(b.scalar)
            if dim == 1:
                names += (nm + ".e", nm + ".f")
            else:
                names += [f"{nm}.{var}{k}" for var in ("e", "f") for k in range(dim)]
            n += 2 * dim
        self.names = names
        self.n = n
        self.W = cs.SX.sym("bondvar", n)
        self._prefix = "bondvar_"  # (casadi names the entries of W bondvar_0, bondvar_1, ...)
        self._cache: dict[VarKey, cs.SX] = {}

    def indices_in(self, expr: cs.SX) -> list[int]:
        """Indices in :attr:`W` of the bond variables ``expr`` depends on (from the names of its
        symbols, ``bondvar_<i>``: linear in the size of ``expr``, not of W)."""
        prefix = self._prefix
        return [int(n[len(prefix):]) for n in (v.name() for v in cs.symvar(expr)) if n.startswith(prefix)]

    def slot(self, key: VarKey) -> tuple[int, int]:
        """``(offset, dim)`` of one bond variable in :attr:`W`."""
        i = self.bond_index[key[0]]
        d = self.dim[i]
        return (self.offset[i] if key[1] == "e" else self.offset[i] + d), d

    def sym(self, key: VarKey) -> cs.SX:
        if key not in self._cache:
            a, d = self.slot(key)
            self._cache[key] = self.W[a] if d == 1 else self.W[a:a + d]
        return self._cache[key]

    def index(self, key: VarKey) -> list[int]:
        a, d = self.slot(key)
        return list(range(a, a + d))

    def key_of(self, i: int) -> VarKey:
        name = self.names[i]
        bond, _, var = name.rpartition(".")
        return bond, var[0]


class _Setters:
    """The four output setters of a law context, all through its ``_assign``."""

    def set_e(self, port: str, expr) -> None:
        self._assign(port, "e", expr)

    def set_f(self, port: str, expr) -> None:
        self._assign(port, "f", expr)

    def set_e_derivative(self, port: str, quantity) -> None:
        self._assign(port, "e", quantity, derivative=True)

    def set_f_derivative(self, port: str, quantity) -> None:
        self._assign(port, "f", quantity, derivative=True)


class _Context(_Setters):
    """The :class:`~pbc_bond.element.LawContext` handed to one element's law."""

    def __init__(self, builder: "_Builder", el: Element) -> None:
        self.b = builder
        self.el = el
        self.t = builder.t

    # ports --------------------------------------------------------------
    def _bond(self, port: str) -> Bond:
        try:
            return self.b.port_bond[(self.el.name, port)]
        except KeyError:
            raise BondGraphError(f"element '{self.el.name}' has no connected port '{port}'") from None

    def causality(self, port: str) -> str:
        self._bond(port)  # an unconnected port raises, naming the element
        return self.b.causality_of(self.el.name, port)

    def sign(self, port: str) -> int:
        bond = self._bond(port)
        return 1 if bond.head == PortRef(self.el.name, port) else -1

    def e(self, port: str) -> cs.SX:
        return self.b.vars.sym((self._bond(port).name, "e"))

    def f(self, port: str) -> cs.SX:
        f = self.b.vars.sym((self._bond(port).name, "f"))
        return f if self.sign(port) > 0 else -f  # (a Python int times SX costs ~25 us in casadi's wrapper)

    def _assign(self, port: str, var: str, expr, derivative: bool = False) -> None:
        bond = self._bond(port)
        want = EFFORT_OUT if var == "e" else FLOW_OUT
        if self.causality(port) != want:
            raise BondGraphError(
                f"element '{self.el.name}' tried to set the {var} of port '{port}', which its causality "
                f"({self.causality(port)}) makes an input"
            )
        key = (bond.name, var)
        idx = self.b.vars.index(key)
        if self.b.status[idx].any():
            raise BondGraphError(f"bond variable {key} defined twice (by '{self.el.name}')")
        x = cs.SX(expr)
        if x.numel() not in (1, len(idx)):
            raise BondGraphError(f"element '{self.el.name}' set the {var} of port '{port}' to an expression "
                                 f"of {x.numel()} entries; the bond carries {len(idx)}")
        x = _broadcast(x, len(idx))
        if var == "f" and self.sign(port) < 0:
            x = -x
        self.b.add_definition(idx, x, [self.el.name] * len(idx), derivative)

    # parameters, states, refs ------------------------------------------------
    def param(self, name: str) -> cs.SX:
        return self.b.param_expr(self.el, name)

    def state(self, name: str, initial, nominal=None) -> cs.SX:
        full = f"{self.el.name}.{name}"
        if full in self.b.state_at:
            raise BondGraphError(f"state '{full}' declared twice")
        sym = cs.SX.sym(full)
        init = cs.SX(initial)
        nom = cs.SX(nominal) if nominal is not None else cs.fmax(cs.fabs(init), 1e-300)
        self.b.add_states(_StateBlock([full], sym, init, nom, [self.el.name]))
        return sym

    def der(self, name: str, expr) -> None:
        block, _ = self.b.state_at[f"{self.el.name}.{name}"]
        self.b.state_blocks[block].derivative = cs.SX(expr)

    def ref(self, name: str) -> cs.SX:
        """A graph variable by name; inside a flattened compound, names resolve in its scope first."""
        for scope in self.el.scope:
            if self.b.knows(scope + name):
                return self.b.ref(scope + name, self.el.name)
        return self.b.ref(name, self.el.name)

    def energy(self, expr) -> None:
        self.b.energy.append(([self.el.name], cs.SX(expr)))

    def dissipation(self, expr) -> None:
        """Declare this element's internal dissipated power (a storage with losses)."""
        self.b.dissipation[self.el.name] = cs.SX(expr)

    def integral(self, name: str, expr) -> None:
        """Integrate ``expr`` as a quadrature of the DAE, reported as ``"<element>.<name>"``."""
        self.b.integrals[f"{self.el.name}.{name}"] = cs.SX(expr)

    def output(self, name: str, expr) -> None:
        self.b.extra_outputs[f"{self.el.name}.{name}"] = cs.SX(expr)

    def event(self, indicator, reset: Mapping[str, cs.SX], direction: int = -1, name: str = "") -> None:
        full = {f"{self.el.name}.{k}" if "." not in k else k: cs.SX(v) for k, v in reset.items()}
        self.b.events.append(EventSpec(name or f"{self.el.name}.event{len(self.b.events)}",
                                       cs.SX(indicator), full, direction, self.el.name))


class _BatchContext(_Setters):
    """The law context of ``k`` elements of one batch: ports, parameters and states are
    ``k``-vectors.  Everything is staged and handed to the builder only if the law finishes;
    a request that cannot be vectorised raises :class:`_NotBatchable`."""

    def __init__(self, builder: "_Builder", els: list[Element], tag: str,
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
        self.staged_states: list[_StateBlock] = []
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
            raise _NotBatchable  # the element-by-element call raises the proper error
        x = cs.SX(expr)
        if x.numel() not in (1, self.k):
            raise _NotBatchable
        x = _broadcast(x, self.k)
        if var == "f" and self.sign(port) < 0:
            x = -x
        self.staged_defs.append((self._idx(port, var), x, derivative))

    def param(self, name: str) -> cs.SX:
        if name in self._params:
            return self._params[name]
        if name not in self.first.parameters:
            raise _NotBatchable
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
            raise _NotBatchable
        self._params[name] = expr
        return expr

    def state(self, name: str, initial, nominal=None) -> cs.SX:
        names = [f"{el.name}.{name}" for el in self.els]
        if any(n in self.b.state_at for n in names):
            raise _NotBatchable
        sym = cs.SX.sym(f"{self.tag}.{name}", self.k)
        init = _broadcast(initial, self.k)
        nom = _broadcast(nominal, self.k) if nominal is not None else cs.fmax(cs.fabs(init), 1e-300)
        self.staged_states.append(_StateBlock(names, sym, init, nom, [el.name for el in self.els]))
        return sym

    def der(self, name: str, expr) -> None:
        for blk in self.staged_states:
            if blk.names[0] == f"{self.first.name}.{name}":
                blk.derivative = _broadcast(expr, self.k)
                return
        raise _NotBatchable

    def energy(self, expr) -> None:
        self.staged_energy.append(_broadcast(expr, self.k))

    def _refuse(self, *args, **kwargs):
        raise _NotBatchable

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
                raise _NotBatchable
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


class _Builder:
    def __init__(self, graph: BondGraph, caus: Causality) -> None:
        self.g = graph
        self.caus = caus
        self.t = cs.SX.sym("t")
        self.vars = _Vars(graph)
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
        self.state_blocks: list[_StateBlock] = []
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

    def add_states(self, block: _StateBlock) -> None:
        nb = len(self.state_blocks)
        for i, n in enumerate(block.names):
            self.state_at[n] = (nb, i)
        self.state_blocks.append(block)

    def param_expr(self, el: Element, name: str) -> cs.SX:
        key = (el.name, name)
        if key in self._param_cache:
            return self._param_cache[key]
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
        self._param_cache[key] = expr
        return expr

    def knows(self, name: str) -> bool:
        """Whether ``name`` could be a variable: its element prefix names an element."""
        head = name.rpartition(".")[0]
        return (head in self.g.elements or head.rpartition(".")[0] in self.g.elements
                or head in self.g.aliases)

    def ref(self, name: str, who: str) -> cs.SX:
        if name == "t":
            return self.t
        if name in self.g.params:
            return self.g.params[name].symbol
        el, _, last = name.rpartition(".")
        if el and el in self.g.elements:
            e = self.g.elements[el]
            if last in e.parameters:
                return self.param_expr(e, last)
        # port variables: "elem.port.e" / "elem.port.f" in the element's power-in convention
        head, _, var = name.rpartition(".")
        pel, _, pport = head.rpartition(".")
        if var in ("e", "f") and head in self.g.aliases:  # an exposed port of a compound
            pel, pport = self.g.aliases[head].element, self.g.aliases[head].port
        if var in ("e", "f") and (pel, pport) in self.port_bond:
            b = self.port_bond[(pel, pport)]
            s = self.vars.sym((b.name, var))
            if var == "f" and b.tail == PortRef(pel, pport):
                return -s
            return s
        if name not in self.refs:
            self.refs[name] = (cs.SX.sym(f"ref[{name}]"), who)
        return self.refs[name][0]

    # ------------------------------------------------------------ batching
    def batch_key(self, el: Element) -> tuple[Hashable, tuple] | None:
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
        name, ps, eo = el.name, self.port_slot, self.effort_out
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

    def run_laws(self, batch: bool) -> None:
        elements = list(self.g.elements.values())
        n = len(elements)
        groups: dict[Hashable, list[int]] = {}  # key -> element indices
        group_slots: dict[Hashable, list[tuple]] = {}
        key_of: list[Hashable | None] = [None] * n
        if batch:
            for i, el in enumerate(elements):
                hit = self.batch_key(el)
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
                ctx = _BatchContext(self, group, f"batch{len(self.state_blocks)}_{el.name}", group_slots[key])
                try:
                    el.law(ctx)
                    ctx.commit()
                    for j in members:
                        done[j] = 1
                    continue
                except _NotBatchable:
                    for j in members:  # element by element, never again as a batch
                        key_of[j] = None
            el.law(_Context(self, el))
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


def _check_free_symbols(b: _Builder, allowed: list, exprs: list) -> None:
    """Refuse symbols that are neither states, algebraic unknowns, parameters nor time.

    A compound built with its own ``cs.SX.sym`` (instead of a parameter the graph declares)
    would otherwise surface as a casadi "free variables" error naming no element.
    """
    exprs = [cs.vec(cs.SX(e)) for e in exprs if cs.SX(e).numel()]
    if not exprs:
        return
    check = cs.Function("free_check", allowed, exprs, {"allow_free": True})
    if not check.has_free():
        return
    stray = sorted({v.name() for v in check.free_sx()})
    users: dict[str, set] = {n: set() for n in stray}
    candidates = [(expr, who[0]) for expr, who in zip(b.def_expr, b.def_who)]
    candidates += [(e, n.rpartition(".")[0]) for n, e in b.extra_outputs.items()]
    candidates += [(e, who[0]) for who, e in b.energy]
    candidates += [(blk.derivative, blk.elements[0]) for blk in b.state_blocks if blk.derivative is not None]
    candidates += [(blk.initial, blk.elements[0]) for blk in b.state_blocks]
    for expr, who in candidates:
        names = {v.name() for v in cs.symvar(cs.SX(expr))}
        for n in stray:
            if n in names:
                users[n].add(str(who))
    detail = "; ".join(f"'{n}' (used by {', '.join(sorted(users[n])) or 'an unknown element'})" for n in stray)
    raise ParameterError(
        f"symbol(s) {detail} are no parameter, state or variable of graph '{b.g.name}': declare each "
        "with graph.param(name, value, unit) and pass that symbol in (a compound must take its parent's "
        "symbols rather than create its own)")


def _tear(graph: nx.DiGraph) -> list:
    """Greedy tearing: return nodes whose removal makes ``graph`` acyclic."""
    tears = []
    work = graph.copy()
    while True:
        cyclic = [c for c in nx.strongly_connected_components(work)
                  if len(c) > 1 or any(work.has_edge(n, n) for n in c)]
        if not cyclic:
            return tears
        for comp in cyclic:
            sub = work.subgraph(comp)
            best = max(comp, key=lambda n: (sub.in_degree(n) * sub.out_degree(n), str(n)))
            tears.append(best)
            work.remove_edges_from(list(work.in_edges(best)))


def _dependency_edges(vars_: _Vars, def_rows_var: np.ndarray, vdef: cs.SX,
                      blocks: list[tuple[list[int], cs.SX, tuple[np.ndarray, np.ndarray] | None]] | None = None,
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Edges (row it depends on, row) between the definitions ``W[def_rows_var] = vdef``.

    From the edges batches already know (``blocks``: per definition block its variables,
    expressions and edges or None) and the Jacobian sparsity of the other definitions (of all
    of them without ``blocks``).
    """
    row_of = np.full(vars_.n, -1, dtype=np.int64)
    row_of[def_rows_var] = np.arange(len(def_rows_var))
    srcs, dsts = [], []
    unknown = [(idx, x) for idx, x, deps in blocks if deps is None] if blocks is not None else None
    if blocks is not None:
        for _, _, deps in blocks:
            if deps is not None:
                srcs.append(row_of[deps[0]])
                dsts.append(row_of[deps[1]])
    if unknown is None or unknown:
        expr = vdef if unknown is None else _cat([x for _, x in unknown])
        var = def_rows_var if unknown is None else np.array([i for idx, _ in unknown for i in idx], dtype=np.int64)
        rows, cols = cs.jacobian_sparsity(expr, vars_.W).get_triplet()
        rows, cols = np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64)
        srcs.append(row_of[cols] if len(cols) else np.zeros(0, dtype=np.int64))
        dsts.append(row_of[var[rows]] if len(rows) else np.zeros(0, dtype=np.int64))
    src = np.concatenate(srcs) if srcs else np.zeros(0, dtype=np.int64)
    dst = np.concatenate(dsts) if dsts else np.zeros(0, dtype=np.int64)
    keep = src >= 0
    return src[keep], dst[keep]


def _substitution_order(vars_: _Vars, def_rows_var: np.ndarray, vdef: cs.SX,
                        blocks: list[tuple[list[int], cs.SX, tuple[np.ndarray, np.ndarray] | None]] | None = None,
                        ) -> tuple[list[int], list[int]]:
    """Rows of the definitions in an order where each depends only on earlier ones, and the
    rows torn out of algebraic loops.

    Kahn's algorithm on the :func:`_dependency_edges` settles every row that is not on or
    behind a cycle (all of them, in a graph without algebraic loops); the rest, usually few,
    are torn and sorted with networkx.
    """
    n_def = len(def_rows_var)
    if n_def == 0:
        return [], []
    src, dst = _dependency_edges(vars_, def_rows_var, vdef, blocks)
    order_e = np.argsort(src, kind="stable")
    succ = dst[order_e].tolist()
    ptr = np.concatenate([[0], np.cumsum(np.bincount(src, minlength=n_def))]).tolist()
    indeg = np.bincount(dst, minlength=n_def).tolist()
    stack = [i for i in range(n_def) if indeg[i] == 0]
    order: list[int] = []
    while stack:
        u = stack.pop()
        order.append(u)
        for j in range(ptr[u], ptr[u + 1]):
            v = succ[j]
            indeg[v] -= 1
            if indeg[v] == 0:
                stack.append(v)
    if len(order) == n_def:
        return order, []
    settled = np.zeros(n_def, dtype=bool)
    settled[order] = True
    rest = np.flatnonzero(~settled)
    dep = nx.DiGraph()
    label = {int(r): (*vars_.key_of(int(def_rows_var[r])), int(r)) for r in rest}
    dep.add_nodes_from(label.values())
    inner = ~settled[src] & ~settled[dst]
    dep.add_edges_from((label[int(s)], label[int(d)]) for s, d in zip(src[inner], dst[inner]))
    tears = _tear(dep)
    acyclic = dep.copy()
    for n in tears:
        acyclic.remove_edges_from(list(acyclic.in_edges(n)))
    tearset = set(tears)
    order += [n[2] for n in nx.topological_sort(acyclic) if n not in tearset]
    return order, [n[2] for n in tears]


def _powers(b: _Builder, elements: list[Element], el_row: dict[str, int]) -> cs.SX:
    """Every element's power in (the sum over its ports of e*f, power-in convention), as one
    vector.  A scalar bond's power ``e*f`` enters its head's row with + and its tail's with -
    (one sparse product for all of them); other bonds use their ports' domain power laws."""
    V = b.vars
    W = V.W
    n = len(elements)
    fast = np.flatnonzero(np.asarray(V.scalar, dtype=bool)) if V.scalar else np.zeros(0, dtype=np.int64)
    P = cs.SX(n, 1)
    bonds = b.g.bonds
    if fast.size:
        off = np.asarray(V.offset, dtype=np.int64)[fast]
        heads = [el_row[bonds[i].head[0]] for i in fast.tolist()]
        tails = [el_row[bonds[i].tail[0]] for i in fast.tolist()]
        m = fast.size
        cols = np.arange(m).tolist()
        S = cs.DM(cs.Sparsity.triplet(n, m, heads, cols), 1.0) - cs.DM(cs.Sparsity.triplet(n, m, tails, cols), 1.0)
        P = cs.mtimes(S, W[off.tolist()] * W[(off + 1).tolist()])
    other_rows, other = [], []
    for i, bond in enumerate(bonds):
        if V.scalar[i]:
            continue
        e, f = V.sym((bond.name, "e")), V.sym((bond.name, "f"))
        for ref, sign in ((bond.head, 1), (bond.tail, -1)):
            port = b.g.elements[ref.element].ports[ref.port]
            other_rows.append(el_row[ref.element])
            other.append(port.domain.power(e, f if sign > 0 else -f))
    if other:
        S = cs.DM(cs.Sparsity.triplet(n, len(other), other_rows, list(range(len(other)))), 1.0)
        P = P + cs.mtimes(S, cs.vertcat(*other))
    return P


def _cat(parts: list[cs.SX]) -> cs.SX:
    """The column concatenation of ``parts`` (each flattened column-major).

    Dense parts are written into one preallocated column by nonzero slices.  casadi's vertcat
    costs ~0.3 us per entry on a 10^5-entry SX, about 8x more."""
    parts = [p if p.size2() == 1 else cs.vec(p) for p in (cs.SX(q) if not isinstance(q, cs.SX) else q for q in parts)]
    if not parts:
        return cs.SX(0, 1)
    if len(parts) == 1:
        return parts[0]
    if not all(p.is_dense() for p in parts):
        return cs.vertcat(*parts)
    out = cs.SX(cs.Sparsity.dense(sum(p.size1() for p in parts), 1))
    a = 0
    for p in parts:
        n = p.size1()
        if n:
            out.nz[a:a + n] = p
        a += n
    return out


def build_dae(graph: BondGraph, caus: Causality | None = None, batch: bool = True) -> DAE:
    """Assign causality (if not given) and generate the DAE of ``graph``.

    Parameters
    ----------
    graph : BondGraph
    caus : Causality, optional
        A causal assignment; SCAP's if not given.
    batch : bool
        Call the laws of identical elements once, on vectors (see the module docstring).
        ``False`` calls every law element by element (same DAE, slower; for tests).

    Raises
    ------
    CausalityError
        For derivative causality that cannot be kept at index 1 (names the storage).
    ParameterError
        For missing or unknown parameters, or references to unknown variables.
    """
    caus = caus or assign_causality(graph)
    with gc_paused():
        return _generate(graph, caus, batch)


def _generate(graph: BondGraph, caus: Causality, batch: bool) -> DAE:
    b = _Builder(graph, caus)
    b.run_laws(batch)
    V = b.vars

    # every bond variable must be defined exactly once
    if not b.status.all():
        for bond in graph.bonds:
            for var in ("e", "f"):
                if not any(b.status[i] for i in V.index((bond.name, var))):
                    setter = caus.effort_setter[bond.name]
                    other = bond.head if setter == bond.tail else bond.tail
                    who = setter if var == "e" else other
                    raise BondGraphError(f"element '{who.element}' did not define the {var} of bond '{bond.name}'")

    # resolve references to states
    ref_from, ref_to = [], []
    for name, (sym, who) in b.refs.items():
        if name not in b.state_at:
            close = difflib.get_close_matches(name, list(b.state_at) + list(b.extra_outputs), n=3)
            raise ParameterError(
                f"element '{who}' refers to '{name}', which is no state, parameter or port variable "
                f"of the graph; did you mean {close or list(b.state_at)[:5]}?"
            )
        blk, i = b.state_at[name]
        ref_from.append(sym)
        ref_to.append(b.state_blocks[blk].symbol[i])

    # substitution order of the definitions; algebraic loops torn
    def_var = np.array([i for idx in b.def_idx for i in idx], dtype=np.int64)
    VDEF = _cat(b.def_expr)
    order, tear_rows = _substitution_order(V, def_var, VDEF, list(zip(b.def_idx, b.def_expr, b.def_deps)))

    # targets of the substitution
    for blk in b.state_blocks:
        if blk.derivative is None:
            raise BondGraphError(f"state '{blk.names[0]}' of element '{blk.elements[0]}' has no derivative")
    deriv_var = [i for idx in b.deriv_idx for i in idx]
    deriv_who = [w for who in b.deriv_who for w in who]
    DQ = _cat(b.deriv_expr)
    elements = list(graph.elements.values())
    el_row = {el.name: r for r, el in enumerate(elements)}
    P = _powers(b, elements, el_row)
    roles: dict[str, list[str]] = {"source": [], "storage": [], "dissipator": [], "conserving": []}
    for el in elements:
        roles.setdefault(el.role, []).append(el.name)
    for n in b.dissipation:  # storages with internal losses also appear among dissipators
        if n not in roles["dissipator"]:
            roles["dissipator"].append(n)
    plain = [n for n in roles["dissipator"] if n not in b.dissipation]
    lossy = [n for n in roles["dissipator"] if n in b.dissipation]
    quad_names = ([f"{n}.supplied" for n in roles["source"]] + [f"{n}.dissipated" for n in plain + lossy]
                  + list(b.integrals))
    quad = _cat([-P[[el_row[n] for n in roles["source"]]] if roles["source"] else cs.SX(0, 1),
                 P[[el_row[n] for n in plain]] if plain else cs.SX(0, 1),
                 *[b.dissipation[n] for n in lossy], *b.integrals.values()])

    power_names = {el.name: f"{el.name}.P_in" for el in elements}
    energy_names: dict[str, str] = {}
    for who, _ in b.energy:
        for n in who:
            energy_names[n] = f"{n}.E"
    y_names = V.names + list(power_names.values()) + [f"{n}.E" for who, _ in b.energy for n in who]
    y_names += list(b.extra_outputs)
    Y = _cat([V.W, P, *[e for _, e in b.energy], *b.extra_outputs.values()])

    ODE = _cat([blk.derivative for blk in b.state_blocks])
    tear_res = VDEF[tear_rows] if tear_rows else cs.SX(0, 1)
    indicators = [e.indicator for e in b.events]
    resets = [v for e in b.events for v in e.reset.values()]
    ex = [ODE, tear_res, DQ, quad, Y, *indicators, *resets]
    v = V.W[def_var[order].tolist()] if order else cs.SX(0, 1)
    vdef = VDEF[order] if order else cs.SX(0, 1)
    if ref_from:
        rf, rt = cs.vertcat(*ref_from), cs.vertcat(*ref_to)
        vdef = cs.substitute(vdef, rf, rt)
        ex = cs.substitute(ex, [rf], [rt])
    if order:
        _, ex = cs.substitute_inplace([v], [vdef], ex, False)
    ode_v, tear_res, dquant, quads, ys = ex[:5]
    inds = list(ex[5:5 + len(indicators)])
    resets = list(ex[5 + len(indicators):])

    x = _cat([blk.symbol for blk in b.state_blocks])
    x_names = [n for blk in b.state_blocks for n in blk.names]
    tear_var = def_var[tear_rows].tolist() if tear_rows else []
    z_idx = tear_var + deriv_var
    z = V.W[z_idx] if z_idx else cs.SX(0, 1)
    z_names = [V.names[i] for i in z_idx]
    alg = [V.W[tear_var] - tear_res] if tear_var else []
    if deriv_var:
        if z.numel() and cs.depends_on(dquant, z):
            for r, who in enumerate(deriv_who):
                if cs.depends_on(dquant[r], z):
                    raise CausalityError(
                        f"storage '{who}' is in derivative causality on bond '{V.key_of(deriv_var[r])[0]}' and "
                        "its input depends on other algebraic unknowns (the DAE would be of index > 1); add a "
                        "compliance (C) or a resistor (R) next to it"
                    )
        dq = cs.jtimes(dquant, x, ode_v) + cs.jacobian(dquant, b.t) if x.numel() else cs.jacobian(dquant, b.t)
        alg.append(V.W[deriv_var] - dq)
    # residuals of derivative causality reference ode, which may contain z: fine (index 1)

    # events: resets refer to states by full name
    state_index = {n: i for i, n in enumerate(x_names)}
    ri = iter(resets)
    events = []
    for e, ind in zip(b.events, inds):
        new_reset = {}
        for k in e.reset:
            if k not in state_index:
                raise ParameterError(f"event of '{e.element}' resets '{k}', which is not a state")
            new_reset[k] = next(ri)
        events.append(EventSpec(e.name, ind, new_reset, e.direction, e.element))

    x0 = _cat([blk.initial for blk in b.state_blocks])
    nom = _cat([blk.nominal for blk in b.state_blocks])
    if ref_from:
        x0 = cs.substitute(x0, cs.vertcat(*ref_from), cs.vertcat(*ref_to))
    p = _cat(b.p_syms)
    if x.numel() and cs.depends_on(x0, x):
        raise ParameterError("an initial value depends on a state; initial values may use parameters only")
    dae = DAE(
        x=x, z=z, p=p, t=b.t, ode=ode_v,
        alg=_cat(alg), quad=quads, x0=x0, x_nominal=nom, y=ys,
        x_names=x_names, z_names=z_names,
        p_names=b.p_names, p_default=b.p_default, q_names=quad_names,
        y_names=y_names, param_checks=b.param_checks, events=events,
        ledger=roles, energy_names=energy_names, power_names=power_names,
        junctions=list(roles["conserving"]),
    )
    _check_free_symbols(b, [x, z, p, b.t], [dae.ode, dae.alg, dae.quad, dae.y, dae.x0, dae.x_nominal,
                                            *inds, *resets])
    return dae
