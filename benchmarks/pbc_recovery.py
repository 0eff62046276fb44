"""Recovery benchmark on the PBC prototype: synthetic data from the model with known b and
A_leak, 2 % relative noise on each row's tank pressure rise (all 80 psig rows), fit back.

    python benchmarks/pbc_recovery.py [--trials 50] [--json]

Reports, per parameter, in how many trials the 95 % interval holds the true value (target: at
least 90 %), and the wall time per fit.  Too slow for CI (about 10-20 s per fit here).
"""
import argparse
import json
import time

import numpy as np

from pbc_bond.fit import Experiment, Measurement, fit
from pbc_bond.models import pbc_fit as pf
from pbc_bond.models import pbc_prototype as pp
from pbc_bond.units import psig_to_pa

TRUE = {"b": 0.30, "A_leak": 2.0e-6}
NOISE = 0.02


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=50)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    rows = pf.select_rows("all80")
    clean = []
    for r in rows:
        ev = pp.run_event(psig_to_pa(r.supply_psig), r.L2_mm * 1e-3, TRUE["b"], extra={"A_leak": TRUE["A_leak"]})
        clean.append(ev.dP_tank)
    print("clean dP (Pa):", [round(c, 1) for c in clean], flush=True)
    keep = [i for i, c in enumerate(clean) if c > 200.0]  # a relative noise needs a rise to be relative to
    rows, clean = [rows[i] for i in keep], [clean[i] for i in keep]
    m = pf.fit_model()
    spec = {"b": (0.26, 0.0, 2.0), "A_leak": (1.584e-6, 0.1e-6, 20e-6)}
    hits = {k: 0 for k in TRUE}
    walls, fails = [], 0
    for seed in range(a.trials):
        rng = np.random.default_rng(seed)
        exps = []
        for r, dp in zip(rows, clean):
            p = psig_to_pa(r.supply_psig)
            y = dp * (1 + NOISE * rng.standard_normal())
            exps.append(Experiment(f"L2_{r.L2_mm}", {"p_supply": p, "p_tank0": p, "L2": r.L2_mm * 1e-3}, pf.T_EVENT,
                                   [Measurement("tank.p", y, NOISE * dp, "delta")]))
        t0 = time.perf_counter()
        res = fit(m, spec, exps, rtol=1e-7, atol=1e-7, sigma_known=True)
        walls.append(time.perf_counter() - t0)
        if not res.success:
            fails += 1
            print(f"trial {seed + 1}/{a.trials}: FAILED ({res.status})", flush=True)
            continue
        for i, n in enumerate(res.names):
            lo, hi = res.ci95[i]
            hits[n] += int(lo <= TRUE[n] <= hi)
        print(f"trial {seed + 1}/{a.trials}: {dict(zip(res.names, res.estimate))} {res.iterations} it, "
              f"{walls[-1]:.1f} s", flush=True)
    out = {"trials": a.trials, "failed_fits": fails, "coverage": {k: v / a.trials for k, v in hits.items()},
           "median_fit_s": float(np.median(walls)), "true": TRUE, "noise_rel": NOISE}
    print(json.dumps(out, indent=2) if a.json else out)


if __name__ == "__main__":
    main()
