"""From a causal bond graph to a semi-explicit index-1 casadi DAE.

Each element's law, called for the causality SCAP gave it, defines the output variable of
each of its ports as a casadi expression of its inputs.  Those definitions form a directed
graph over bond variables (networkx).  Its strongly connected components are algebraic loops:
they are torn (greedy feedback-vertex choice) and the tear variables become algebraic
unknowns ``z`` with residuals ``z - def(z) = 0``.  Storages in derivative causality get their
output as an algebraic unknown too, with the residual ``z - dQ/dt``, ``dQ/dt`` obtained by
automatic differentiation (``jtimes``) along the ODE; this is index 1 as long as ``Q`` depends
on states only, and an error naming the storage otherwise.  Everything else is resolved by
sequential substitution (``casadi.substitute_inplace``), so no expression is duplicated.
"""
from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from typing import Mapping

import casadi as cs
import networkx as nx

from .causality import Causality, assign_causality
from .element import EFFORT_OUT, Element, EventSpec, StateSpec
from .errors import BondGraphError, CausalityError, ParameterError
from .graph import Bond, BondGraph, PortRef

VarKey = tuple[str, str]  # (bond name, "e" | "f")


@dataclass
class DAE:
    """A symbolic semi-explicit DAE ``x' = f(x,z,p,t)``, ``0 = g(x,z,p,t)``, ``q' = l(x,z,p,t)``.

    All arrays are casadi SX column vectors; names are in the matching lists.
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
    param_checks: list[tuple[str, cs.SX, tuple[float, float], str]]
    events: list[EventSpec]
    ledger: dict[str, list[str]]  # role -> element names
    energy_names: dict[str, str]  # element -> output name of its stored energy
    power_names: dict[str, str]  # element -> output name of its power in
    junctions: list[str] = field(default_factory=list)


class _Context:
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
        return self.b.caus.of(self.b.g, PortRef(self.el.name, port))

    def sign(self, port: str) -> int:
        bond = self._bond(port)
        return 1 if bond.head == PortRef(self.el.name, port) else -1

    def e(self, port: str) -> cs.SX:
        return self.b.sym[(self._bond(port).name, "e")]

    def f(self, port: str) -> cs.SX:
        f = self.b.sym[(self._bond(port).name, "f")]
        return f if self.sign(port) > 0 else -f  # (a Python int times SX costs ~25 us in casadi's wrapper)

    def _assign(self, port: str, var: str, expr, derivative: bool = False) -> None:
        bond = self._bond(port)
        want = EFFORT_OUT if var == "e" else "flow_out"
        if self.causality(port) != want:
            raise BondGraphError(
                f"element '{self.el.name}' tried to set the {var} of port '{port}', which its causality "
                f"({self.causality(port)}) makes an input"
            )
        key = (bond.name, var)
        if key in self.b.defs or key in self.b.deriv_defs:
            raise BondGraphError(f"bond variable {key} defined twice (by '{self.el.name}')")
        if not isinstance(expr, cs.SX):
            expr = cs.SX(expr)
        if var == "f" and self.sign(port) < 0:
            expr = -expr
        if derivative:
            self.b.deriv_defs[key] = (expr, self.el.name)
        else:
            self.b.defs[key] = (expr, self.el.name)

    def set_e(self, port: str, expr) -> None:
        self._assign(port, "e", expr)

    def set_f(self, port: str, expr) -> None:
        self._assign(port, "f", expr)

    def set_e_derivative(self, port: str, quantity) -> None:
        self._assign(port, "e", quantity, derivative=True)

    def set_f_derivative(self, port: str, quantity) -> None:
        self._assign(port, "f", quantity, derivative=True)

    # parameters, states, refs ------------------------------------------------
    def param(self, name: str) -> cs.SX:
        return self.b.param_expr(self.el, name)

    def state(self, name: str, initial, nominal=None) -> cs.SX:
        full = f"{self.el.name}.{name}"
        if full in self.b.states:
            raise BondGraphError(f"state '{full}' declared twice")
        sym = cs.SX.sym(full)
        nom = nominal if nominal is not None else cs.fmax(cs.fabs(cs.SX(initial)), 1e-300)
        self.b.states[full] = StateSpec(full, sym, cs.SX(initial), nom, None, self.el.name)
        return sym

    def der(self, name: str, expr) -> None:
        self.b.states[f"{self.el.name}.{name}"].derivative = cs.SX(expr)

    def ref(self, name: str) -> cs.SX:
        """A graph variable by name; inside a flattened compound, names resolve in its scope first."""
        for scope in getattr(self.el, "_scope", []):
            if self.b.knows(scope + name):
                return self.b.ref(scope + name, self.el.name)
        return self.b.ref(name, self.el.name)

    def energy(self, expr) -> None:
        self.b.energy[self.el.name] = cs.SX(expr)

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


class _Builder:
    def __init__(self, graph: BondGraph, caus: Causality) -> None:
        self.g = graph
        self.caus = caus
        self.t = cs.SX.sym("t")
        self.sym: dict[VarKey, cs.SX] = {}
        self.port_bond: dict[tuple[str, str], Bond] = {}
        self.defs: dict[VarKey, tuple[cs.SX, str]] = {}
        self.deriv_defs: dict[VarKey, tuple[cs.SX, str]] = {}
        self.states: dict[str, StateSpec] = {}
        self.energy: dict[str, cs.SX] = {}
        self.extra_outputs: dict[str, cs.SX] = {}
        self.dissipation: dict[str, cs.SX] = {}
        self.integrals: dict[str, cs.SX] = {}
        self.events: list[EventSpec] = []
        self.refs: dict[str, tuple[cs.SX, str]] = {}
        self.p_syms: list[cs.SX] = []
        self.p_names: list[str] = []
        self.p_default: list[float] = []
        self.param_checks: list[tuple[str, cs.SX, tuple[float, float], str]] = []
        self._param_cache: dict[tuple[str, str], cs.SX] = {}
        for b in graph.bonds:
            t, h = b.tail, b.head
            dim = graph.elements[t.element].ports[t.port].domain.dim
            dim = max(dim, graph.elements[h.element].ports[h.port].domain.dim)
            self.sym[(b.name, "e")] = cs.SX.sym(f"{b.name}.e", dim)
            self.sym[(b.name, "f")] = cs.SX.sym(f"{b.name}.f", dim)
            self.port_bond[(t.element, t.port)] = b
            self.port_bond[(h.element, h.port)] = b
        for name, gp in graph.params.items():
            self.p_syms.append(gp.symbol)
            self.p_names.append(name)
            self.p_default.append(gp.value)
            self.param_checks.append((name, gp.symbol, gp.spec.bounds, gp.spec.unit))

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
        self.param_checks.append((full, expr, spec.bounds, spec.unit))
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
            s = self.sym[(b.name, var)]
            if var == "f" and b.tail == PortRef(pel, pport):
                return -s
            return s
        if name not in self.refs:
            self.refs[name] = (cs.SX.sym(f"ref[{name}]"), who)
        return self.refs[name][0]


def _check_free_symbols(b: "_Builder", allowed: list, exprs: list) -> None:
    """Refuse symbols that are neither states, algebraic unknowns, parameters nor time.

    A compound built with its own ``cs.SX.sym`` (instead of a parameter the graph declares)
    would otherwise surface as a casadi "free variables" error naming no element.
    """
    known = {v.name() for a in allowed for v in (cs.symvar(a) if a.numel() else [])}
    exprs = [cs.vec(cs.SX(e)) for e in exprs if e.numel()]
    if not exprs:
        return
    stray = sorted({v.name() for v in cs.symvar(cs.vertcat(*exprs))} - known)
    if not stray:
        return
    users: dict[str, set] = {n: set() for n in stray}
    candidates = [(expr, who) for expr, who in b.defs.values()]
    candidates += [(e, n.rpartition(".")[0]) for n, e in b.extra_outputs.items()]
    candidates += [(e, n) for n, e in b.energy.items()]
    candidates += [(st.derivative, st.element) for st in b.states.values() if st.derivative is not None]
    candidates += [(st.initial, st.element) for st in b.states.values()]
    for expr, who in candidates:
        names = {v.name() for v in cs.symvar(cs.SX(expr))}
        for n in stray:
            if n in names:
                users[n].add(who.element if hasattr(who, "element") else str(who))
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


def build_dae(graph: BondGraph, caus: Causality | None = None) -> DAE:
    """Assign causality (if not given) and generate the DAE of ``graph``.

    Raises
    ------
    CausalityError
        For derivative causality that cannot be kept at index 1 (names the storage).
    ParameterError
        For missing or unknown parameters, or references to unknown variables.
    """
    caus = caus or assign_causality(graph)
    b = _Builder(graph, caus)
    for el in graph.elements.values():
        el.law(_Context(b, el))

    # every bond variable must be defined exactly once
    for bond in graph.bonds:
        for var in ("e", "f"):
            key = (bond.name, var)
            if key not in b.defs and key not in b.deriv_defs:
                setter = caus.effort_setter[bond.name]
                other = bond.head if setter == bond.tail else bond.tail
                who = setter if var == "e" else other
                raise BondGraphError(f"element '{who.element}' did not define the {var} of bond '{bond.name}'")

    # resolve references to states
    ref_from, ref_to = [], []
    for name, (sym, who) in b.refs.items():
        if name not in b.states:
            close = difflib.get_close_matches(name, list(b.states) + list(b.extra_outputs), n=3)
            raise ParameterError(
                f"element '{who}' refers to '{name}', which is no state, parameter or port variable "
                f"of the graph; did you mean {close or list(b.states)[:5]}?"
            )
        ref_from.append(sym)
        ref_to.append(b.states[name].symbol)

    # dependency graph of bond-variable definitions
    name_to_key: dict[str, VarKey] = {}
    for key, s in b.sym.items():
        for i in range(s.numel()):
            name_to_key[s[i].name()] = key
    dep = nx.DiGraph()
    dep.add_nodes_from(b.defs)
    for key, (expr, _) in b.defs.items():
        for v in cs.symvar(expr):
            k = name_to_key.get(v.name())
            if k is not None and k in b.defs:
                dep.add_edge(k, key)
    tears = _tear(dep)
    tearset = set(tears)
    acyclic = dep.copy()
    for n in tears:
        acyclic.remove_edges_from(list(acyclic.in_edges(n)))
    order = [k for k in nx.topological_sort(acyclic) if k not in tearset]

    # targets of the substitution
    state_list = list(b.states.values())
    for s in state_list:
        if s.derivative is None:
            raise BondGraphError(f"state '{s.name}' of element '{s.element}' has no derivative")
    deriv_keys = list(b.deriv_defs)
    roles: dict[str, list[str]] = {"source": [], "storage": [], "dissipator": [], "conserving": []}
    powers: dict[str, cs.SX] = {}
    for el in graph.elements.values():
        p_in = cs.SX(0)
        for pname, port in el.ports.items():
            bond = b.port_bond[(el.name, pname)]
            f = b.sym[(bond.name, "f")]
            p_in += port.domain.power(b.sym[(bond.name, "e")], f if bond.head == PortRef(el.name, pname) else -f)
        powers[el.name] = p_in
        roles.setdefault(el.role, []).append(el.name)
    for n in b.dissipation:  # storages with internal losses also appear among dissipators
        if n not in roles["dissipator"]:
            roles["dissipator"].append(n)
    quad_names = [f"{n}.supplied" for n in roles["source"]] + [f"{n}.dissipated" for n in roles["dissipator"]]
    quad_exprs = ([-powers[n] for n in roles["source"]]
                  + [b.dissipation.get(n, powers[n]) for n in roles["dissipator"]])
    quad_names += list(b.integrals)
    quad_exprs += list(b.integrals.values())

    outputs: list[tuple[str, cs.SX]] = []
    for bond in graph.bonds:
        for var in ("e", "f"):
            s = b.sym[(bond.name, var)]
            for i in range(s.numel()):
                suffix = f".{var}" if s.numel() == 1 else f".{var}{i}"
                outputs.append((bond.name + suffix, s[i]))
    energy_names, power_names = {}, {}
    for n, p in powers.items():
        power_names[n] = f"{n}.P_in"
        outputs.append((power_names[n], p))
    for n, e in b.energy.items():
        energy_names[n] = f"{n}.E"
        outputs.append((energy_names[n], e))
    outputs += list(b.extra_outputs.items())

    tear_res = [b.defs[k][0] for k in tears]
    ex = ([s.derivative for s in state_list] + tear_res + [b.deriv_defs[k][0] for k in deriv_keys]
          + quad_exprs + [o[1] for o in outputs] + [e.indicator for e in b.events]
          + [v for e in b.events for v in e.reset.values()])
    v = [cs.vec(b.sym[k]) for k in order]
    vdef = [cs.vec(b.defs[k][0]) for k in order]
    if ref_from:
        rf, rt = cs.vertcat(*ref_from), cs.vertcat(*ref_to)
        vdef = cs.substitute(vdef, [rf], [rt]) if vdef else vdef
        ex = cs.substitute(ex, [rf], [rt])
    if v:
        vdef, ex = cs.substitute_inplace([cs.vertcat(*v)], [cs.vertcat(*vdef)], ex, False)
    ex = list(ex)
    it = iter(ex)
    ode = [next(it) for _ in state_list]
    tear_res = [next(it) for _ in tears]
    dquant = [next(it) for _ in deriv_keys]
    quads = [next(it) for _ in quad_exprs]
    ys = [next(it) for _ in outputs]
    inds = [next(it) for _ in b.events]
    resets = [next(it) for e in b.events for _ in e.reset]

    x = cs.vertcat(*[s.symbol for s in state_list]) if state_list else cs.SX(0, 1)
    z_syms = [cs.vec(b.sym[k]) for k in tears] + [cs.vec(b.sym[k]) for k in deriv_keys]
    z = cs.vertcat(*z_syms) if z_syms else cs.SX(0, 1)
    alg = [cs.vec(b.sym[k]) - r for k, r in zip(tears, tear_res)]
    ode_v = cs.vertcat(*ode) if ode else cs.SX(0, 1)
    for k, q in zip(deriv_keys, dquant):
        el_name = b.deriv_defs[k][1]
        if z.numel() and cs.depends_on(q, z):
            raise CausalityError(
                f"storage '{el_name}' is in derivative causality on bond '{k[0]}' and its input depends on "
                "other algebraic unknowns (the DAE would be of index > 1); add a compliance (C) or a "
                "resistor (R) next to it"
            )
        dq = cs.jtimes(q, x, ode_v) + cs.jacobian(q, b.t) if x.numel() else cs.jacobian(q, b.t)
        alg.append(cs.vec(b.sym[k]) - dq)
    # residuals of derivative causality reference ode, which may contain z: fine (index 1)
    z_names = []
    for k in tears + deriv_keys:
        s = b.sym[k]
        z_names += [s[i].name() for i in range(s.numel())]

    # events: resets refer to states by full name
    state_index = {s.name: i for i, s in enumerate(state_list)}
    ri = iter(resets)
    events = []
    for e, ind in zip(b.events, inds):
        new_reset = {}
        for k in e.reset:
            if k not in state_index:
                raise ParameterError(f"event of '{e.element}' resets '{k}', which is not a state")
            new_reset[k] = next(ri)
        events.append(EventSpec(e.name, ind, new_reset, e.direction, e.element))

    # nominal values for scaling; x0 may use refs? (no: parameters only)
    x0 = cs.vertcat(*[s.initial for s in state_list]) if state_list else cs.SX(0, 1)
    nom = cs.vertcat(*[cs.SX(s.nominal) for s in state_list]) if state_list else cs.SX(0, 1)
    if ref_from:
        x0 = cs.substitute(x0, cs.vertcat(*ref_from), cs.vertcat(*ref_to))
    p = cs.vertcat(*b.p_syms) if b.p_syms else cs.SX(0, 1)
    if x.numel() and cs.depends_on(x0, x):
        raise ParameterError("an initial value depends on a state; initial values may use parameters only")
    junctions = [n for n in roles["conserving"]]
    dae = DAE(
        x=x, z=z, p=p, t=b.t, ode=ode_v,
        alg=cs.vertcat(*alg) if alg else cs.SX(0, 1),
        quad=cs.vertcat(*quads) if quads else cs.SX(0, 1),
        x0=x0, x_nominal=nom,
        y=cs.vertcat(*ys) if ys else cs.SX(0, 1),
        x_names=[s.name for s in state_list], z_names=z_names,
        p_names=b.p_names, p_default=b.p_default, q_names=quad_names,
        y_names=[o[0] for o in outputs], param_checks=b.param_checks, events=events,
        ledger=roles, energy_names=energy_names, power_names=power_names, junctions=junctions,
    )
    _check_free_symbols(b, [x, z, p, b.t], [dae.ode, dae.alg, dae.quad, dae.y, dae.x0, dae.x_nominal,
                                            *inds, *resets])
    return dae
