"""N-section RLC ladder: build, causality, DAE generation and simulation time vs N, and the
same ladder as a hand-written numpy right-hand side under scipy's solve_ivp (BDF).

    python benchmarks/rlc_ladder.py [--json] [--sizes 10,100,1000,10000] [--no-scipy]
"""
from __future__ import annotations

import argparse
import gc
import json
import statistics
import time

import numpy as np

from pbc_bond import BondGraph, Model, assign_causality, simulate
from pbc_bond.components.generic import C, I, One, R, Se, Zero
from pbc_bond.domains import ELECTRICAL

Rv, Lv, Cv, RL, V = 0.1, 1e-3, 1e-3, 10.0, 1.0


def ladder(n: int) -> BondGraph:
    g = BondGraph(f"ladder{n}")
    g.add(Se("V", ELECTRICAL, e=V))
    prev = "V"
    for k in range(n):
        g.add(One(f"j{k}", ELECTRICAL), R(f"R{k}", ELECTRICAL, r=Rv), I(f"L{k}", ELECTRICAL, m=Lv),
              Zero(f"n{k}", ELECTRICAL), C(f"C{k}", ELECTRICAL, c=Cv))
        g.connect(prev, f"j{k}")
        g.connect(f"j{k}", f"R{k}"); g.connect(f"j{k}", f"L{k}"); g.connect(f"j{k}", f"n{k}")
        g.connect(f"n{k}", f"C{k}")
        prev = f"n{k}"
    g.add(R("load", ELECTRICAL, r=RL))
    g.connect(prev, "load")
    return g


def numpy_rhs(n: int):
    def f(t, x):
        p, q = x[:n], x[n:]
        i, v = p / Lv, q / Cv
        vin = np.concatenate([[V], v[:-1]])
        dp = vin - Rv * i - v
        iout = np.concatenate([i[1:], [v[-1] / RL]])
        return np.concatenate([dp, i - iout])
    return f


def through_dae(n: int) -> tuple[float, float, float, Model]:
    """Wall times of building the graph, assigning causality and generating the DAE."""
    t0 = time.perf_counter(); g = ladder(n); t_build = time.perf_counter() - t0
    t0 = time.perf_counter(); assign_causality(g); t_caus = time.perf_counter() - t0
    t0 = time.perf_counter(); m = Model(g); t_dae = time.perf_counter() - t0
    return t_build, t_caus, t_dae, m


def run(n: int, t_end: float, scipy_too: bool, repeat: int = 1) -> dict:
    """One row; with ``repeat`` > 1 the build/causality/DAE times are medians (and the
    through-DAE minimum is reported too: wall times on a shared 2-core machine vary)."""
    runs, m = [], None
    for _ in range(repeat):
        m = None  # (the previous model would make the garbage collector's full passes longer)
        gc.collect()
        *times, m = through_dae(n)
        runs.append(times)
    t_build, t_caus, t_dae = (statistics.median(r[i] for r in runs) for i in range(3))
    totals = [sum(r) for r in runs]
    t0 = time.perf_counter(); res = simulate(m, t_end, n_out=11, rtol=1e-6, atol=1e-6); t_sim = time.perf_counter() - t0
    row = {"N": n, "build_s": t_build, "causality_s": t_caus, "dae_s": t_dae,
           "through_dae_s": statistics.median(totals), "through_dae_min_s": min(totals), "repeats": repeat,
           "simulate_s": t_sim, "states": m.nx, "steps": res.stats.get("nsteps")}
    if scipy_too:
        from scipy.integrate import solve_ivp
        t0 = time.perf_counter()
        sol = solve_ivp(numpy_rhs(n), (0, t_end), np.zeros(2 * n), method="BDF", rtol=1e-6, atol=1e-9,
                        t_eval=np.linspace(0, t_end, 11))
        row["scipy_bdf_s"] = time.perf_counter() - t0
        row["ratio_scipy_over_ours"] = row["scipy_bdf_s"] / t_sim
        row["max_diff_last_C"] = float(np.max(np.abs(sol.y[-1] - res[f"C{n-1}.q"])))
    return row


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--sizes", default="10,100,1000,10000")
    ap.add_argument("--no-scipy", action="store_true")
    ap.add_argument("--repeat", type=int, default=5, help="repetitions of build/causality/DAE for N >= 1000")
    a = ap.parse_args()
    rows = [run(int(n), 0.05, not a.no_scipy and int(n) <= 1000, a.repeat if int(n) >= 1000 else 1)
            for n in a.sizes.split(",")]
    if a.json:
        print(json.dumps(rows, indent=2))
        return
    keys = list(rows[-1].keys() | rows[0].keys())
    keys = [k for k in ["N", "states", "build_s", "causality_s", "dae_s", "through_dae_s", "through_dae_min_s",
                        "simulate_s", "steps", "scipy_bdf_s",
                        "ratio_scipy_over_ours"] if k in keys]
    print(" ".join(f"{k:>14}" for k in keys))
    for r in rows:
        print(" ".join(f"{r.get(k, float('nan')):>14.4g}" if isinstance(r.get(k), float) else f"{str(r.get(k, '-')):>14}"
                       for k in keys))


if __name__ == "__main__":
    main()
