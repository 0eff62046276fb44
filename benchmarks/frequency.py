"""Periodic steady state by shooting against brute-force settling, and the Bode sweeps' cost.

    python benchmarks/frequency.py [--json] [--models buck_boost,cuk,boost]

* PSS: :func:`pbc_bond.periodic_steady_state` at the ``pbc-bond pss`` defaults (tolerance 1e-7
  on the cycle-to-cycle change of every state, rtol = atol = 1e-9), from rest.
* Brute force: the same model integrated from rest at the same tolerances, one output per
  period, in chunks of 200 periods until the same criterion holds (``|x((k+1)T) - x(kT)| <= 1e-7
  max(|x(kT)|, |x((k+1)T)|)`` in every state); the wall time is that of the chunks run.  Also the
  first period whose mean output is within 0.5 % of the PSS mean (what a reader of a transient
  would call settled), from a dense run.
* Bode: ``transfer_function`` with 40 points from fs/1000 to fs/10, averaged and switched; the
  switched time includes its periodic steady state.
"""
from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from pbc_bond import Model, periodic_steady_state, simulate, transfer_function
from pbc_bond.registry import catalog

TOL = 1e-7


def brute_force(model, T: float, tol: float = TOL, chunk: int = 200, max_periods: int = 20000):
    """Periods and wall time until the cycle-to-cycle criterion holds, from rest."""
    x0 = None
    t_wall = time.perf_counter()
    done = 0
    while done < max_periods:
        grid = np.arange(done, done + chunk + 1) * T
        res = simulate(model, grid[-1], t_grid=grid, x0=x0, rtol=1e-9, atol=1e-9, t_start=grid[0])
        X = np.array([res[n] for n in model.dae.x_names])
        d = np.abs(np.diff(X, axis=1))
        scale = np.maximum(np.abs(X[:, :-1]), np.abs(X[:, 1:]))
        ok = np.all(d <= tol * scale, axis=0)
        if ok.any():
            k = int(np.argmax(ok))
            return done + k + 1, time.perf_counter() - t_wall
        done += chunk
        x0 = dict(zip(model.dae.x_names, X[:, -1]))
    return None, time.perf_counter() - t_wall


def settled_within(model, T: float, mean_pss: float, series: str, rel: float = 5e-3, periods: int = 1500):
    """The first period from which the mean of ``series`` over each period stays within ``rel``
    of the PSS mean (1-based), or None if the last of ``periods`` periods is still outside."""
    res = simulate(model, periods * T, n_out=periods * 20 + 1, rtol=1e-9, atol=1e-9)
    y = res[series].reshape(-1)[:-1].reshape(periods, 20).mean(axis=1)
    bad = np.abs(y - mean_pss) > rel * abs(mean_pss)
    if bad[-1]:
        return None
    return int(np.max(np.flatnonzero(bad)) + 2) if bad.any() else 1


def bench(name: str) -> dict:
    entry = catalog().get(name)
    values = entry.values({"set": "steady"} if name == "boost" else None)
    spec = entry.frequency
    T, t0 = spec.period(values), spec.t0(values)
    out_name, series = next(iter(spec.outputs.items()))
    g = entry.build(values)
    model = Model(g)
    t = time.perf_counter()
    pss = periodic_steady_state(model, T, t0=t0, tol=TOL)
    pss_wall = time.perf_counter() - t
    n_bf, bf_wall = brute_force(Model(entry.build(values)), T)
    n_half = settled_within(Model(entry.build(values)), T, pss.mean(series), series)
    f = np.logspace(np.log10(1e-3 / T), np.log10(0.1 / T), 40)
    row = {"period_s": T, "pss_converged": pss.converged, "pss_newton_iterations": pss.newton_iterations,
           "pss_periods": pss.periods_simulated, "pss_wall_s": pss_wall, "brute_force_periods": n_bf,
           "brute_force_wall_s": bf_wall, "periods_to_mean_within_0.5pct": n_half}
    for method in ("averaged", "switched"):
        t = time.perf_counter()
        transfer_function(entry.build(values), "duty", [series], f, method=method, period=T, t0=t0)
        w = time.perf_counter() - t
        row[f"bode_{method}_wall_s"] = w
        row[f"bode_{method}_per_point_s"] = w / len(f)
    return row


def settle_only(name: str, periods: int) -> dict:
    entry = catalog().get(name)
    values = entry.values({"set": "steady"} if name == "boost" else None)
    spec = entry.frequency
    T, t0 = spec.period(values), spec.t0(values)
    series = next(iter(spec.outputs.values()))
    pss = periodic_steady_state(Model(entry.build(values)), T, t0=t0, tol=TOL)
    return {"periods_to_mean_within_0.5pct": settled_within(Model(entry.build(values)), T, pss.mean(series), series,
                                                            periods=periods), "run_periods": periods}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--models", default="buck_boost,cuk,boost")
    ap.add_argument("--settle-only", type=int, default=0, metavar="N",
                    help="only the periods to a mean within 0.5 %%, over a run of N periods")
    a = ap.parse_args()
    out = {"load_average": os.getloadavg()}
    for name in a.models.split(","):
        out[name] = settle_only(name, a.settle_only) if a.settle_only else bench(name)
    if a.json:
        print(json.dumps(out, indent=2))
        return
    for k, v in out.items():
        print(k, v)


if __name__ == "__main__":
    main()
