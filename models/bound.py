"""The energy bound on one reclaiming stroke: what the printed drive gives, what Table 3-3 needs.

The approach stroke (ball from rest to the point where its equator passes the top of the vent
slot and seals V2) does not depend on L2: V2 is vented until then.  So the ball reaches the
sealing point with one kinetic energy ``E_available`` whatever L2.  From there the ball alone
(V1 is vented as soon as the equator has passed the slot) must

1. compress V2 adiabatically until it reaches the tank pressure plus the cracking pressure
   (thesis eq 5-7 with no heat transfer; Table 3-2's 5 kPa cracking pressure),
2. push the reclaimed gas out at that pressure (the gas the tank receives, eq 29:
   ``H = dP V_tank / (gamma - 1)`` at a volume ``H (gamma - 1) / (gamma p_c)``),
3. lift itself (``m g`` over the stroke), and
4. pay the damper ``b v^2`` (eq 1) along the way.

Every term is counted *net of the atmosphere* (V1, vented, pushes the ball with ``p_atm``).
Idealisations, each of which can only lower the energy needed: V2 starts the stroke at
atmospheric pressure (the model's V2 is already 10-30 kPa above it at sealing), no leak, a
perfect check valve (no pressure drop beyond the cracking pressure), the tank pressure held at
its initial value, and the damper's loss bounded from below by the slowest motion the ball can
have: at every point of the stroke its kinetic energy must still pay for the rest of steps
1-3, so ``v(s) >= sqrt(2 (E_0 - W(s)) / m)`` and ``D >= b * integral(v_lb dz)``.

``E_needed(dP)`` is therefore a lower bound on the energy the ball must carry at sealing to
deliver a tank pressure rise ``dP`` in one stroke; a row whose ``E_needed`` exceeds
``E_available`` cannot be reached by the printed model in one stroke with any leak or valve.
Everything is computed from the model's parameters (``pbc_prototype.parameters()`` and the
compiled graph), nothing is copied from the thesis but the dP columns being tested.
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass

import numpy as np

from pbc_bond import simulate
from pbc_bond.units import psig_to_pa

from . import pbc_prototype as pp
from .thesis_data import table_3_3

#: the approach stroke lasts ~34 ms at 80 psig and ~37 ms at 70 psig; 80 ms covers both, and a
#: 10 us grid resolves the sealing point to ~0.2 mm of ball travel
T_APPROACH = 0.08
N_APPROACH = 8001


@dataclass(frozen=True)
class Sealing:
    """The ball's state when V2 is sealed (equator at the top of the vent slot)."""

    t: float  # s
    KE: float  # J
    V2: float  # m^3
    p2: float  # Pa


def sealing_state(supply_pa: float, L2: float, b: float | None = None,
                  options: pp.PrototypeOptions = pp.PrototypeOptions(), extra: dict | None = None) -> Sealing:
    """Simulate the approach stroke and interpolate the state at sealing.

    Sealing is the first time the ball's top-of-slot crossing ``z + D/2 = L1 + h_vent`` (for
    ``body="slug"``: its top face, ``z + L_slug``) is reached; linear interpolation on the
    10 us output grid.
    """
    P = pp.parameters()
    b = P["b"].value if b is None else b
    pp.check_inputs(supply_pa, L2, b)
    m = pp.model(options)
    params = {**pp.event_conditions(supply_pa, L2), "b": b, **(extra or {})}
    r = simulate(m, T_APPROACH, n_out=N_APPROACH, params=params, rtol=1e-9, atol=1e-9)
    top = P["D"].value / 2 if options.body == "ball" else P["L_slug"].value
    gap = r["cell.ball.z"] + top - (P["L1"].value + P["h_vent"].value)
    k = int(np.argmax(gap >= 0))
    if gap[k] < 0 or k == 0:
        raise ValueError(f"sealing_state: the ball never sealed V2 within {T_APPROACH} s at "
                         f"{supply_pa / 1e3:.4g} kPa, L2 = {L2 * 1e3:.4g} mm: the drive is too weak")
    w = -gap[k - 1] / (gap[k] - gap[k - 1])
    at = lambda y: float(y[k - 1] + w * (y[k] - y[k - 1]))
    mass = m.graph.meta["m_ball"]
    v = at(r["cell.ball.p"]) / mass
    return Sealing(at(r.t), 0.5 * mass * v * v, at(r["cell.V2.V"]), at(r["cell.V2.p"]))


@dataclass(frozen=True)
class StrokeConstants:
    """What the idealised stroke needs to know, in SI."""

    V2: float  # V2 at sealing
    p_c: float  # tank pressure + cracking pressure
    V_tank: float
    gamma: float
    p_atm: float
    m: float  # ball mass
    g: float
    b: float
    A: float  # tube area

    @classmethod
    def of(cls, seal: Sealing, p_tank0: float, b: float | None = None,
           options: pp.PrototypeOptions = pp.PrototypeOptions()) -> "StrokeConstants":
        P = pp.parameters()
        meta = pp.model(options).graph.meta
        return cls(seal.V2, p_tank0 + P["P_crack"].value, meta["V_tank"], meta["gamma"], meta["P_atm"],
                   meta["m_ball"], P["g"].value, P["b"].value if b is None else b, meta["A"])


def energy_needed(dP: float, c: StrokeConstants, n: int = 4001) -> dict:
    """Lower bound on the ball's energy at sealing to deliver a tank rise ``dP`` (Pa) in one stroke.

    Returns the terms (J): ``compression`` (V2 from atmosphere to ``p_c``, adiabatic, net of
    the atmosphere), ``push_out`` (the reclaimed gas at ``p_c``), ``gravity``, ``damping``
    (the lower limit described in the module docstring) and their sum ``total``.
    """
    g1 = c.gamma - 1
    V_c = c.V2 * (c.p_atm / c.p_c) ** (1 / c.gamma)  # V2 where the check valve cracks
    H = max(dP, 0.0) * c.V_tank / g1  # eq 29
    dV_out = H * g1 / (c.gamma * c.p_c)
    S = c.V2 - V_c + dV_out  # volume swept after sealing
    s = np.linspace(0.0, S, n)
    V = np.maximum(c.V2 - s, V_c)
    W_comp = c.p_atm * c.V2 / g1 * ((c.V2 / V) ** g1 - 1) - c.p_atm * (c.V2 - V)
    W = W_comp + (c.p_c - c.p_atm) * np.maximum(s - (c.V2 - V_c), 0.0) + c.m * c.g * s / c.A
    E0 = float(W[-1])
    v_lb = np.sqrt(2 * np.maximum(E0 - W, 0.0) / c.m)
    damping = c.b / c.A * float(np.trapezoid(v_lb, s))
    comp = float(W_comp[-1])
    push = (c.p_c - c.p_atm) * dV_out
    return {"compression": comp, "push_out": push, "gravity": E0 - comp - push, "damping": damping,
            "total": E0 + damping}


def max_rise(E: float, c: StrokeConstants, tol: float = 1e-3) -> float:
    """The largest tank rise (Pa) whose :func:`energy_needed` fits in ``E`` (J); 0 if none."""
    if energy_needed(0.0, c)["total"] >= E:
        return 0.0
    lo, hi = 0.0, 1e3
    while energy_needed(hi, c)["total"] < E:
        hi *= 2
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if energy_needed(mid, c)["total"] < E else (lo, mid)
    return lo


@dataclass
class BoundRow:
    supply_psig: float
    L2_mm: float
    E_available_J: float
    E_needed_sim_J: float
    E_needed_exp_J: float
    E_needed_zero_J: float  # to reach the cracking pressure and deliver nothing
    E_available_no_leak_J: float  # the same drive with the leak closed (the leak also bleeds V1)
    V2_seal_cc: float
    p2_seal_kPa: float
    max_rise_kPa: float  # the most the available energy can deliver under the idealisations
    thesis_sim_kPa: float
    exp_kPa: float


def bound_table(b: float | None = None, options: pp.PrototypeOptions = pp.PrototypeOptions()) -> list[BoundRow]:
    """:class:`BoundRow` for each Table 3-3 row (nominal supply; tank starting at the supply)."""
    out = []
    for row in table_3_3():
        p = psig_to_pa(row.supply_psig)
        seal = sealing_state(p, row.L2_mm * 1e-3, b, options)
        c = StrokeConstants.of(seal, p, b, options)
        need = lambda kpa: energy_needed(kpa * 1e3, c)["total"]
        out.append(BoundRow(row.supply_psig, row.L2_mm, seal.KE, need(row.dP_sim_kPa), need(row.dP_exp_kPa),
                            need(0.0), sealing_state(p, row.L2_mm * 1e-3, b, options, {"A_leak": 0.0}).KE,
                            seal.V2 * 1e6, seal.p2 / 1e3, max_rise(seal.KE, c) / 1e3,
                            row.dP_sim_kPa, row.dP_exp_kPa))
    return out


def provenance(options: pp.PrototypeOptions, parameters: dict) -> dict:
    """Versions, model, options and parameter values behind a report (:func:`pbc_bond.io.provenance`)."""
    from pbc_bond.io import provenance as _provenance
    return _provenance("pbc_prototype", asdict(options), parameters)


def format_rows(rows: list[BoundRow]) -> str:
    """The bound table as text: energy at sealing against the least energy one stroke needs, per row."""
    lines = ["Energy at sealing (J): what the printed drive gives, and the least one stroke needs "
             "(no leak, perfect check valve, V2 from atmosphere)",
             f"{'psig':>5} {'L2 mm':>6} | {'available':>9} | {'need Sim':>8} {'need Exp':>8} {'need 0':>7} {'no leak':>7} | "
             f"{'max dP':>7} {'Sim dP':>7} {'Exp dP':>7} kPa"]
    for r in rows:
        flag = lambda need: "*" if need > r.E_available_J else " "
        lines.append(f"{r.supply_psig:5.0f} {r.L2_mm:6.1f} | {r.E_available_J:9.3f} | "
                     f"{r.E_needed_sim_J:7.3f}{flag(r.E_needed_sim_J)} {r.E_needed_exp_J:7.3f}{flag(r.E_needed_exp_J)} "
                     f"{r.E_needed_zero_J:7.3f} {r.E_available_no_leak_J:7.3f} | {r.max_rise_kPa:7.3f} {r.thesis_sim_kPa:7.3f} {r.exp_kPa:7.3f}")
    lines.append("need 0: to reach the cracking pressure and deliver nothing; no leak: the energy available "
                 "with the leak closed")
    lines.append("* the row needs more than the ball has at sealing: out of the printed model's reach in one stroke")
    return "\n".join(lines)


def main(args) -> int:
    """``pbc-bond bound``: the bound table, as text or JSON."""
    b = pp.parameters()["b"].value if args.b is None else args.b
    rows = bound_table(b)
    if args.json:
        print(json.dumps({"b": b, "rows": [asdict(r) for r in rows],
                          "provenance": provenance(pp.PrototypeOptions(), {"b": b})}, indent=2))
    else:
        print(format_rows(rows))
    return 0

