"""One 80 psig, L2 = 91.4 mm reclamation event (dynamic check valve): wall time, steps, RHS and
Jacobian evaluations, with and without JIT; the same equations under scipy's solve_ivp (LSODA
and BDF); and the whole Table 3-3 run.

    python benchmarks/pbc_event.py [--json] [--jit] [--no-scipy]

The scipy runs use the DAE's own right-hand side and exact Jacobian, evaluated by casadi and
handed to scipy as numpy functions (not a hand-written numpy model): they compare integrators
on identical equations.  All runs at rtol = atol = 1e-6 so that scipy finishes in reasonable time.
"""
from __future__ import annotations

import argparse
import json
import time

import casadi as cs
import numpy as np

from pbc_bond import Model, simulate
from pbc_bond.models import pbc_prototype as pp
from pbc_bond.models import table33
from pbc_bond.units import psig_to_pa


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--jit", action="store_true", help="also time a gcc-compiled DAE")
    ap.add_argument("--no-scipy", action="store_true")
    a = ap.parse_args()
    tol = 1e-6
    out = {}
    variants = [("interpreted", False)] + ([("jit", True)] if a.jit else [])
    for name, jit in variants:
        m = Model(pp.build(), jit=jit)
        params = {"p_supply": psig_to_pa(80), "p_tank0": psig_to_pa(80), "L2": 0.09144, "b": 0.26}
        simulate(m, 0.4, n_out=801, params=params, rtol=tol, atol=tol)  # warm-up (builds the integrator)
        walls = []
        for _ in range(15):  # median and best of 15: single runs vary by +-40 % on this shared machine
            t0 = time.perf_counter()
            res = simulate(m, 0.4, n_out=801, params=params, rtol=tol, atol=tol)
            res["tank.p"]  # outputs are computed when first read: read one inside the timing
            walls.append(time.perf_counter() - t0)
        out[name] = {"event_wall_s": float(np.median(walls)), "event_best_s": min(walls),
                     **{k: res.stats.get(k) for k in
                     ("nsteps", "nfevals", "njevals", "nlinsetups", "netfails")}}
        out[name]["dP_tank_kPa"] = float(res["tank.p"][-1] - res["tank.p"][0]) / 1e3
    if not a.no_scipy:
        out.update(scipy_runs(params, tol, out["interpreted"]["event_wall_s"]))
    t0 = time.perf_counter()
    table33.run_table()
    out["table33_wall_s"] = time.perf_counter() - t0
    print(json.dumps(out, indent=2) if a.json else "\n".join(f"{k}: {v}" for k, v in out.items()))


def scipy_runs(params: dict, tol: float, ours_s: float) -> dict:
    """The same ODE (no algebraic variables in this model) under solve_ivp, LSODA and BDF."""
    from scipy.integrate import solve_ivp
    m = pp.model()
    d = m.dae
    if m.nz:
        return {"scipy": "skipped: the model has algebraic variables"}
    p = m.parameters(params)
    x0 = np.array(cs.Function("x0", [d.p], [d.x0])(p)).ravel()
    f = cs.Function("f", [d.t, d.x, d.p], [d.ode])
    jac = cs.Function("J", [d.t, d.x, d.p], [cs.jacobian(d.ode, d.x)])
    i_tank_m, i_tank_U, i_tank_V = (d.x_names.index(f"tank.{k}") for k in ("m", "U", "V"))
    out = {}
    for method in ("LSODA", "BDF"):
        t0 = time.perf_counter()
        sol = solve_ivp(lambda t, x: np.array(f(t, x, p)).ravel(), (0.0, 0.4), x0, method=method,
                        rtol=tol, atol=tol, jac=lambda t, x: np.array(jac(t, x, p)))
        wall = time.perf_counter() - t0
        gam = params.get("gamma", 1.4)
        pt = lambda k: (gam - 1) * sol.y[i_tank_U, k] / sol.y[i_tank_V, k]
        out[f"scipy_{method}"] = {"wall_s": wall, "ratio_over_ours": wall / ours_s, "nfev": int(sol.nfev),
                                  "status": sol.message, "dP_tank_kPa": float(pt(-1) - pt(0)) / 1e3}
    return out


if __name__ == "__main__":
    main()
