"""Benchmark: the whole ``pbc-bond calibrate`` (search, 11 leave-one-condition-out folds with the
full search each, the 70 psig hold-out), timed with the machine's load.

    python benchmarks/calibrate.py [--workers K] [--starts N] [--polish P] [--max-evals M]
                                   [--restart-evals R] [--out FILE] [--json]

Prints the wall time, the model evaluations (one evaluation = one parameter vector at the measured
conditions its fits read), the row simulations,
the seconds per evaluation, the load average before and after, and the calibration's errors.
The goal: the whole calibration within 20 minutes with ``--workers 2`` on this 2-core machine.
``--out`` also writes the full ``calibrate --json`` report there.  No parameter file is written.
"""
import argparse
import json
import os

from pbc_bond.io import write_json
from pbc_bond.models import calibration as cal


def main() -> None:
    d = cal.Budget()
    ap = argparse.ArgumentParser()
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--starts", type=int, default=d.starts)
    ap.add_argument("--polish", type=int, default=d.polish)
    ap.add_argument("--max-evals", type=int, default=d.polish_evals)
    ap.add_argument("--restart-evals", type=int, default=d.restart_evals)
    ap.add_argument("--out", default=None)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    load0 = os.getloadavg()
    budget = cal.Budget(a.starts, a.polish, a.max_evals, a.restart_evals)
    rep = cal.report(cal.calibrate(budget=budget, workers=a.workers))
    out = {"wall_s": rep["wall_s"], "evaluations": rep["evaluations"],
           "row_simulations": rep["row_simulations_this_run"], "workers": a.workers,
           "s_per_evaluation": rep["wall_s"] / max(rep["evaluations"], 1),
           "load_average_before": load0, "load_average_after": os.getloadavg(), "budget": rep["budget"],
           "status": rep["status"], "success": rep["success"], "fit": rep["mean_abs_err_vs_exp_pct"],
           "cv": rep["cv_mean_abs_err_pct"], "holdout_70psig": rep["holdout_70psig_mean_abs_err_pct"]}
    if a.out:
        write_json(a.out, rep, what="--out")
    print(json.dumps(out, indent=2) if a.json else "\n".join(f"{k:20s} {v}" for k, v in out.items()))


if __name__ == "__main__":
    main()
