"""Benchmark: one calibration evaluation (the prototype's eleven measured rows, 0.4 s events,
JIT) with libcasadi's ``clock()`` rebound (:mod:`pbc_bond.casadi_clock`) and without.

    python benchmarks/casadi_clock.py [--points N] [--json]
    PBC_BOND_CASADI_CPU_CLOCK=1 python benchmarks/casadi_clock.py      # casadi's own clock()

Evaluates ``N`` space-filling points of the calibration's unit cube serially (one core) and
prints the rebinding's status, the seconds per evaluation and a digest of every rise computed:
the two runs must print the same digest (the rebinding changes no number).  For the ratio, run
both in turn with ``farm-bench --vs``.
"""
import argparse
import hashlib
import json
import time

import numpy as np

from pbc_bond import casadi_clock
from pbc_bond.models import calibration as cal


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=int, default=8)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    sim = cal.Simulator(list(cal.PARAMS))
    space = cal.Space(list(cal.PARAMS))
    U = cal.halton(a.points, len(space.names), 1)
    need = np.ones((1, len(sim.rows)), bool)
    times, rises = [], []
    for u in U:
        t0 = time.perf_counter()
        rises.append(sim.compute(space.to_theta(u)[None, :], need))
        times.append(time.perf_counter() - t0)
    out = {"rebound": casadi_clock.status()[0], "status": casadi_clock.status()[1], "points": a.points,
           "s_per_evaluation": float(np.mean(times)), "min_s": float(np.min(times)), "max_s": float(np.max(times)),
           "rises_sha1": hashlib.sha1(np.ascontiguousarray(rises).tobytes()).hexdigest()}
    print(json.dumps(out, indent=2) if a.json else "\n".join(f"{k:18s} {v}" for k, v in out.items()))


if __name__ == "__main__":
    main()
