"""Sweep throughput: prototype events per second serially, on processes (1 and 2 workers) and on
a 2-worker dask LocalCluster, in one run; each executor's start-up cost; and the 128-point L2
sweep on 1 and 2 worker processes (issue target: >= 1.6x, identical outputs).

    python benchmarks/sweep_throughput.py [--points 1000] [--json] [--skip-dask]

Each event: one 0.4 s reclamation event of the prototype (pbc_bond.models.pbc_prototype,
80 psig, no JIT), final tank pressure (no ledger quadratures), at the fits' tolerances
(rtol = atol = 1e-7, max step 1 ms).  The grid is L2 x b (full factorial).
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import time

import numpy as np

from pbc_bond.models import pbc_prototype as pp
from pbc_bond.sweep import sweep
from pbc_bond.units import psig_to_pa

OUTPUTS = ["tank.p"]
TOL = dict(rtol=1e-7, atol=1e-7, max_step=1e-3, quiet=True)


def grid(n: int) -> dict:
    n_b = max(1, int(round(np.sqrt(n / 1.6))))
    n_l = int(np.ceil(n / n_b))
    L2, b = np.meshgrid(np.linspace(0.08, 0.145, n_l), np.linspace(0.2, 0.32, n_b))
    return {"L2": L2.ravel()[:n], "b": b.ravel()[:n]}


def timed(model, points, fixed, executor, workers=None, parallel="serial") -> tuple[dict, np.ndarray]:
    """One sweep; for process pools also the CPU the workers got per second of wall time (about
    the worker count on a free machine, less when other jobs hold the cores)."""
    c0 = resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime
    r = sweep(model, points, 0.4, OUTPUTS, fixed=fixed, executor=executor, workers=workers, parallel=parallel, **TOL)
    cpu = resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime - c0
    n = len(r.points)
    run = r.wall_s - r.startup_s
    out = {"points": n, "wall_s": r.wall_s, "startup_s": r.startup_s, "events_per_s": n / run,
           "events_per_s_incl_startup": n / r.wall_s, "failed": len(r.failed), "workers": r.workers}
    if executor == "processes":
        out["worker_cpu_per_wall"] = cpu / r.wall_s
    return out, r.values


def l2_speedup(m, fixed) -> dict:
    """The issue's check: L2 = 50..150 mm in 128 points on 1 and 2 worker processes."""
    l2 = {"L2": np.linspace(0.05, 0.15, 128)}
    one, v1 = timed(m, l2, fixed, "processes", 1)
    two, v2 = timed(m, l2, fixed, "processes", 2)
    return {"workers_1_wall_s": one["wall_s"], "workers_2_wall_s": two["wall_s"],
            "worker_cpu_per_wall": [one["worker_cpu_per_wall"], two["worker_cpu_per_wall"]],
            "speedup": one["wall_s"] / two["wall_s"], "identical": bool(np.array_equal(v1, v2, equal_nan=True)),
            "failed": one["failed"]}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=int, default=1000)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--skip-dask", action="store_true")
    ap.add_argument("--only-l2", action="store_true", help="only the 128-point L2 sweep on 1 and 2 workers")
    a = ap.parse_args()
    m = pp.model()
    p = psig_to_pa(80)
    fixed = {"p_supply": p, "p_tank0": p}
    # the machine is shared: the load average says whether a second core was free at all
    out = {"cores": os.cpu_count(), "points": a.points, "load_average_at_start": os.getloadavg()[0]}
    if a.only_l2:
        out["L2_128"] = l2_speedup(m, fixed)
        out["load_average_at_end"] = os.getloadavg()[0]
        print(json.dumps(out, indent=2))
        return
    pts = grid(a.points)
    out["serial"], ref = timed(m, pts, fixed, None)
    for k in (1, 2):
        out[f"processes_{k}"], vals = timed(m, pts, fixed, "processes", k)
        out[f"processes_{k}"]["max_rel_diff_vs_serial"] = float(np.nanmax(np.abs(vals / ref - 1)))
    if not a.skip_dask:
        from dask.distributed import Client, LocalCluster
        t0 = time.perf_counter()
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl, \
                Client(cl) as client:
            cluster_s = time.perf_counter() - t0
            out["dask_2"], vals = timed(m, pts, fixed, client)
        out["dask_2"]["cluster_startup_s"] = cluster_s
        out["dask_2"]["max_rel_diff_vs_serial"] = float(np.nanmax(np.abs(vals / ref - 1)))
    out["L2_128"] = l2_speedup(m, fixed)
    out["load_average_at_end"] = os.getloadavg()[0]
    r1 = out["processes_1"]["events_per_s"]
    eff = out["processes_2"]["events_per_s"] / (2 * r1)
    out["projection_1e6_events"] = {
        "assumption": "per-worker rate of processes_1, parallel efficiency of processes_2 kept at N workers, "
                      "dask start-up once; a projection, not a measurement",
        **{f"N_{n}_hours": (out.get("dask_2", {}).get("cluster_startup_s", 0.0) + 1e6 / (n * r1 * eff)) / 3600
           for n in (2, 16, 64, 256)}}
    print(json.dumps(out, indent=2) if a.json else "\n".join(f"{k}: {v}" for k, v in out.items()))


if __name__ == "__main__":
    main()
