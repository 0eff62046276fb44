"""Recovery benchmark on the PBC prototype (dynamic check valve): synthetic data from the model
with known b and A_leak, 2 % relative noise on each 80 psig row's tank pressure rise, fit back.

    python benchmarks/pbc_recovery.py [--trials 50] [--quasi-static] [--json]

Reports, per parameter, in how many trials the 95 % interval holds the true value (target: at
least 90 %) and the time per fit.  Measured: 94 %/94 % with no failed fit (dynamic check
valve, fits with the 1 ms step bound), 90 %/90 % (quasi-static); too slow and too close to its
threshold for CI (docs/benchmarks.md).
"""
import argparse
import json

from pbc_bond.models import pbc_fit as pf
from pbc_bond.models import pbc_prototype as pp


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=50)
    ap.add_argument("--quasi-static", action="store_true", help="the quasi-static check-valve variant")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    opts = pp.PrototypeOptions(check_valve="quasi_static" if a.quasi_static else "dynamic")

    def progress(seed, res):
        state = dict(zip(res.names, res.estimate)) if res.success else f"FAILED ({res.status})"
        print(f"trial {seed + 1}/{a.trials}: {state}, {res.iterations} it", flush=True)

    out = pf.recovery_trials(a.trials, options=opts, progress=None if a.json else progress)
    print(json.dumps(out, indent=2) if a.json else out)


if __name__ == "__main__":
    main()
