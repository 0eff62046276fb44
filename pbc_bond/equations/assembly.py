"""Assembly: the collected definitions, substituted in order, become the DAE (states,
algebraic unknowns and residuals, quadratures of the ledger, outputs, events)."""
from __future__ import annotations

import difflib

import casadi as cs
import numpy as np

from .._gc import gc_paused
from ..causality import Causality, assign_causality
from ..element import Element, EventSpec, Role
from ..errors import BondGraphError, CausalityError, ParameterError
from ..graph import BondGraph
from .collect import Collector
from .dae import DAE, LedgerRole, LedgerSpec
from .ordering import substitution_order
from .variables import cat


def build_dae(graph: BondGraph, caus: Causality | None = None, batch: bool = True) -> DAE:
    """Assign causality (if not given) and generate the DAE of ``graph``.

    Parameters
    ----------
    graph : BondGraph
    caus : Causality, optional
        A causal assignment; SCAP's if not given.
    batch : bool
        Call the laws of identical elements once, on vectors (see :mod:`pbc_bond.equations`).
        ``False`` calls every law element by element (same DAE, slower; for tests).

    Raises
    ------
    BondGraphError
        For an empty graph, or a law that leaves a bond variable undefined.
    CausalityError
        For derivative causality that cannot be kept at index 1 (names the storage).
    ParameterError
        For missing or unknown parameters, or references to unknown variables.

    Examples
    --------
    >>> from pbc_bond import BondGraph
    >>> from pbc_bond.components.generic import Se, R, C, One
    >>> g = BondGraph("rc").add(Se("V", e=5.0), R("R", r=1e3), C("C", c=1e-6), One("j"))
    >>> for a, b in (("V", "j"), ("j", "R"), ("j", "C")):
    ...     _ = g.connect(a, b)
    >>> from pbc_bond import build_dae
    >>> dae = build_dae(g)
    >>> dae.x_names, dae.x.numel(), dae.z.numel()
    (['C.q'], 1, 0)
    """
    if not graph.elements:
        raise BondGraphError(f"graph '{graph.name}' has no elements: add elements and bonds before "
                             "generating its equations")
    caus = caus or assign_causality(graph)
    with gc_paused():
        return _generate(graph, caus, batch)


def _check_defined(b: Collector, caus: Causality) -> None:
    """Every bond variable must be defined exactly once (by the element its causality names)."""
    if b.status.all():
        return
    for bond in b.g.bonds:
        for var in ("e", "f"):
            if not any(b.status[i] for i in b.vars.index((bond.name, var))):
                setter = caus.effort_setter[bond.name]
                other = bond.head if setter == bond.tail else bond.tail
                who = setter if var == "e" else other
                raise BondGraphError(f"element '{who.element}' did not define the {var} of bond '{bond.name}'")


def _state_references(b: Collector) -> tuple[list[cs.SX], list[cs.SX]]:
    """The placeholders of references to states, and the state symbols they stand for."""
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
    return ref_from, ref_to


def _ledger(b: Collector, elements: list[Element], el_row: dict[str, int], P: cs.SX,
            ) -> tuple[dict[str, list[str]], list[str], cs.SX, dict[LedgerRole, tuple[list[str], list[str]]]]:
    """Roles of the elements, the ledger's quadratures (supplied, dissipated, the laws' own
    integrals) with their names, and the quadratures' ledger groups (names, elements)."""
    roles: dict[str, list[str]] = {r.value: [] for r in Role}
    for el in elements:
        roles.setdefault(el.role, []).append(el.name)
    for n in b.dissipation:  # storages with internal losses also appear among dissipators
        if n not in roles["dissipator"]:
            roles["dissipator"].append(n)
    plain = [n for n in roles["dissipator"] if n not in b.dissipation]
    lossy = [n for n in roles["dissipator"] if n in b.dissipation]
    supplied = [f"{n}.supplied" for n in roles["source"]]
    dissipated = [f"{n}.dissipated" for n in plain + lossy]
    quad_names = supplied + dissipated + list(b.integrals)
    quad = cat([-P[[el_row[n] for n in roles["source"]]] if roles["source"] else cs.SX(0, 1),
                P[[el_row[n] for n in plain]] if plain else cs.SX(0, 1),
                *[b.dissipation[n] for n in lossy], *b.integrals.values()])
    return roles, quad_names, quad, {LedgerRole.SUPPLIED: (supplied, list(roles["source"])),
                                     LedgerRole.DISSIPATED: (dissipated, plain + lossy)}


def _outputs(b: Collector, elements: list[Element], P: cs.SX,
             ) -> tuple[list[str], cs.SX, dict[str, str], dict[str, str]]:
    """Named outputs: every bond variable, every element's power in, stored energies and the
    laws' own outputs; with ``{element: energy output}`` and ``{element: power output}``."""
    power_names = {el.name: f"{el.name}.P_in" for el in elements}
    energy_names: dict[str, str] = {}
    for who, _ in b.energy:
        for n in who:
            energy_names[n] = f"{n}.E"
    y_names = b.vars.names + list(power_names.values()) + [f"{n}.E" for who, _ in b.energy for n in who]
    y_names += list(b.extra_outputs)
    Y = cat([b.vars.W, P, *[e for _, e in b.energy], *b.extra_outputs.values()])
    return y_names, Y, energy_names, power_names


def _algebraic(b: Collector, x: cs.SX, ode: cs.SX, tear_var: list[int], tear_res: cs.SX,
               deriv_var: list[int], deriv_who: list[str], dquant: cs.SX) -> tuple[cs.SX, list[str], cs.SX]:
    """Algebraic unknowns (tear variables, then derivative-causality outputs), their names
    and residuals ``z - def(z)`` and ``z - dQ/dt`` (``dQ/dt`` along the ODE: index 1)."""
    V = b.vars
    z_idx = tear_var + deriv_var
    z = V.W[z_idx] if z_idx else cs.SX(0, 1)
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
        dq = cs.jtimes(dquant, x, ode) + cs.jacobian(dquant, b.t) if x.numel() else cs.jacobian(dquant, b.t)
        alg.append(V.W[deriv_var] - dq)
    # (residuals of derivative causality reference the ODE, which may contain z: fine, index 1)
    return z, [V.names[i] for i in z_idx], cat(alg)


def _events(b: Collector, x_names: list[str], indicators: list[cs.SX], resets: list[cs.SX]) -> list[EventSpec]:
    """The events with their substituted indicators and resets (resets name states in full)."""
    state_index = {n: i for i, n in enumerate(x_names)}
    ri = iter(resets)
    events = []
    for e, ind in zip(b.events, indicators):
        new_reset = {}
        for k in e.reset:
            if k not in state_index:
                raise ParameterError(f"event of '{e.element}' resets '{k}', which is not a state")
            new_reset[k] = next(ri)
        events.append(EventSpec(e.name, ind, new_reset, e.direction, e.element))
    return events


def _generate(graph: BondGraph, caus: Causality, batch: bool) -> DAE:
    """Run the laws, order and substitute their definitions, and assemble the DAE."""
    b = Collector(graph, caus)
    b.run_laws(batch)
    V = b.vars
    _check_defined(b, caus)
    ref_from, ref_to = _state_references(b)
    # substitution order of the definitions; algebraic loops torn
    def_var = np.array([i for idx in b.def_idx for i in idx], dtype=np.int64)
    VDEF = cat(b.def_expr)
    order, tear_rows = substitution_order(V, def_var, VDEF, list(zip(b.def_idx, b.def_expr, b.def_deps)))
    for blk in b.state_blocks:
        if blk.derivative is None:
            raise BondGraphError(f"state '{blk.names[0]}' of element '{blk.elements[0]}' has no derivative")
    elements = list(graph.elements.values())
    el_row = {el.name: r for r, el in enumerate(elements)}
    P = powers(b, elements, el_row)
    roles, quad_names, quad, ledger = _ledger(b, elements, el_row, P)
    y_names, Y, energy_names, power_names = _outputs(b, elements, P)
    # substitute the definitions (in order) into everything that uses bond variables
    indicators = [e.indicator for e in b.events]
    resets = [v for e in b.events for v in e.reset.values()]
    ex = [cat([blk.derivative for blk in b.state_blocks]), VDEF[tear_rows] if tear_rows else cs.SX(0, 1),
          cat(b.deriv_expr), quad, Y, *indicators, *resets]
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

    x = cat([blk.symbol for blk in b.state_blocks])
    x_names = [n for blk in b.state_blocks for n in blk.names]
    tear_var = def_var[tear_rows].tolist() if tear_rows else []
    z, z_names, alg = _algebraic(b, x, ode_v, tear_var, tear_res, [i for idx in b.deriv_idx for i in idx],
                                 [w for who in b.deriv_who for w in who], dquant)
    events = _events(b, x_names, inds, resets)
    x0 = cat([blk.initial for blk in b.state_blocks])
    nom = cat([blk.nominal for blk in b.state_blocks])
    if ref_from:
        x0 = cs.substitute(x0, cs.vertcat(*ref_from), cs.vertcat(*ref_to))
    p = cat(b.p_syms)
    if x.numel() and cs.depends_on(x0, x):
        raise ParameterError("an initial value depends on a state; initial values may use parameters only")
    ledger[LedgerRole.STORED] = (list(energy_names.values()), list(energy_names))
    ledger[LedgerRole.CONSERVING_POWER] = ([power_names[n] for n in roles["conserving"]], list(roles["conserving"]))
    dae = DAE(
        x=x, z=z, p=p, t=b.t, ode=ode_v, alg=alg, quad=quads, x0=x0, x_nominal=nom, y=ys,
        x_names=x_names, z_names=z_names, p_names=b.p_names, p_default=b.p_default, q_names=quad_names,
        y_names=y_names, param_checks=b.param_checks, events=events,
        ledger=roles, energy_names=energy_names, power_names=power_names,
        junctions=list(roles["conserving"]), ledger_spec=LedgerSpec(ledger),
    )
    check_free_symbols(b, [x, z, p, b.t], [dae.ode, dae.alg, dae.quad, dae.y, dae.x0, dae.x_nominal,
                                           *inds, *resets])
    return dae


def check_free_symbols(b: Collector, allowed: list, exprs: list) -> None:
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



def powers(b: Collector, elements: list[Element], el_row: dict[str, int]) -> cs.SX:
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


