"""Energy budget of the PBC's first upstroke per L2 (docs/reproduction.md, session 4).

For each 80 psig row: the ball's kinetic energy when V2 is sealed (its equator past the vent
slot), V2's volume and pressure then, the adiabatic work to bring that gas to the supply
pressure, the energy reclaimed, the damper's loss over the event; then, from sealing to the
ball's first stop, the work V1 does on the ball and the ball on V2, and V2's peak pressure.
Integrals on the 0.5 ms output grid (+-5 %).

    python benchmarks/upstroke_budget.py
"""
from __future__ import annotations

import math

import numpy as np

from pbc_bond.models import pbc_prototype as pp
from pbc_bond.units import psig_to_pa

L2_MM = (53.3, 66.0, 78.7, 91.4, 104.1, 116.8, 129.5, 142.2)


def budget(L2: float, supply_psig: float = 80.0, b: float = 0.26) -> dict:
    v = {k: e.value for k, e in pp.parameters().items()}
    D, L1, h, gam = v["D"], v["L1"], v["h_vent"], v["gamma"]
    A, m = math.pi * D**2 / 4, v["rho_steel"] * math.pi / 6 * D**3
    ev = pp.run_event(psig_to_pa(supply_psig), L2, b)
    r = ev.result
    t, z, vel = r.t, r["cell.ball.z"], r["cell.ball.p"] / m
    seal = int(np.argmax(z + D / 2 >= L1 + h))
    stop = seal + int(np.argmax(vel[seal:] <= 0))
    sl = slice(seal, stop + 1)
    p0, V2 = float(r["cell.V2.p"][seal]), float(r["cell.V2.V"][seal])
    ps = psig_to_pa(supply_psig)
    return {"L2_mm": 1e3 * L2, "KE_seal_J": 0.5 * m * vel[seal] ** 2, "V2_seal_cc": 1e6 * V2,
            "p2_seal_kPa": p0 / 1e3, "W_adiabatic_J": p0 * V2 / (gam - 1) * ((ps / p0) ** ((gam - 1) / gam) - 1),
            "E_reclaimed_J": ev.E_reclaimed, "damper_J": r.ledger().dissipated["cell.damper"],
            "W_V1_on_ball_J": float(np.trapezoid(r["cell.V1.p"][sl] * A * vel[sl], t[sl])),
            "W_ball_on_V2_J": float(np.trapezoid(r["cell.V2.p"][sl] * A * vel[sl], t[sl])),
            "p2_peak_kPa": float(np.max(r["cell.V2.p"][sl])) / 1e3}


def main() -> None:
    rows = [budget(L2 / 1e3) for L2 in L2_MM]
    keys = list(rows[0])
    print(" ".join(f"{k:>15s}" for k in keys))
    for row in rows:
        print(" ".join(f"{row[k]:15.3f}" for k in keys))


if __name__ == "__main__":
    main()
