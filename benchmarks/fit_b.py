"""Benchmark: IPOPT fit of b on all 80 psig rows of Table 3-3, checked by a brute-force scan.

    python benchmarks/fit_b.py [--json]

Prints the fit (estimate, 95 % interval, iterations, wall time; goal <= 20 s here) and the
minimum of a fine scan of the same objective (agreement target: 1 % in b).
"""
import argparse
import json
import time

import numpy as np

from pbc_bond.models import pbc_fit as pf


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    pf.fit_model()  # compile (JIT) outside the timing
    t0 = time.perf_counter()
    res = pf.fit_prototype(("b",), "all80")
    fit_s = time.perf_counter() - t0
    grid = np.linspace(0.22, 0.29, 57)
    t0 = time.perf_counter()
    f = pf.brute_force_scan(grid)
    scan_s = time.perf_counter() - t0
    i = int(np.argmin(f))
    c = np.polyfit(grid[i - 1:i + 2], f[i - 1:i + 2], 2)
    b_scan = float(-c[1] / (2 * c[0]))
    out = {"b_ipopt": float(res.estimate[0]), "ci95": res.ci95[0].tolist(), "status": res.status,
           "iterations": res.iterations, "fit_wall_s": fit_s, "b_scan": b_scan, "scan_wall_s": scan_s,
           "rel_diff_pct": 100 * abs(res.estimate[0] - b_scan) / b_scan}
    print(json.dumps(out, indent=2) if a.json else "\n".join(f"{k:14s} {v}" for k, v in out.items()))


if __name__ == "__main__":
    main()
