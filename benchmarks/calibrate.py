"""Benchmark: ``pbc-bond calibrate`` (search, leave-one-row-out CV, 70 psig hold-out), timed by stage.

    python benchmarks/calibrate.py [--starts N] [--workers K] [--out FILE] [--json]

Prints the wall time of each stage (model build, multistart search, CV, hold-out, intervals),
the number of model evaluations (one evaluation = the eleven measured conditions, 0.4 s each),
and the calibration's errors.  The goal: the whole calibration within 10 minutes on this
2-core machine.  ``--out`` also writes the full ``calibrate --json`` report there.
"""
import argparse
import json

from pbc_bond.io import atomic_write
from pbc_bond.models import calibration as cal


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--starts", type=int, default=16)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", default=None)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    rep = cal.report(cal.calibrate(starts=a.starts, workers=a.workers))
    out = {"wall_s": rep["wall_s"], "stage_s": rep["stage_s"], "evaluations": rep["evaluations"],
           "s_per_evaluation": rep["wall_s"] / max(rep["evaluations"], 1), "status": rep["status"],
           "success": rep["success"], "fit": rep["mean_abs_err_vs_exp_pct"], "cv": rep["cv_mean_abs_err_pct"],
           "holdout_70psig": rep["holdout_70psig_mean_abs_err_pct"]}
    if a.out:
        with atomic_write(a.out) as fh:
            json.dump(rep, fh, indent=2)
    print(json.dumps(out, indent=2) if a.json else "\n".join(f"{k:18s} {v}" for k, v in out.items()))


if __name__ == "__main__":
    main()
