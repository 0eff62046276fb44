"""Measure the effect of each named modelling option of the prototype on Table 3-3.

    python benchmarks/reproduction_options.py [--json]

Prints, per option, our tank pressure rise per row and the summary errors; the numbers in
docs/reproduction.md come from this script.
"""
from __future__ import annotations

import argparse
import json
import time

from pbc_bond.models import pbc_prototype as pp
from pbc_bond.models import table33

VARIANTS = [
    ("default", pp.PrototypeOptions(), {}),
    ("cd_on=all", pp.PrototypeOptions(cd_on="all"), {}),
    ("cd_on=none", pp.PrototypeOptions(cd_on="none"), {}),
    ("leak_area=gap_inch", pp.PrototypeOptions(leak_area="gap_inch"), {}),
    ("leak_area=gap_mm", pp.PrototypeOptions(leak_area="gap_mm"), {}),
    ("vent=step", pp.PrototypeOptions(vent="step"), {}),
    ("check_valve=quasi_static", pp.PrototypeOptions(check_valve="quasi_static"), {}),
    ("cp_law=gamma_R", pp.PrototypeOptions(cp_law="gamma_R"), {}),
    ("e_ceiling=0.1", pp.PrototypeOptions(), {"e_ceiling": 0.1}),
    ("e_ceiling=0.9", pp.PrototypeOptions(), {"e_ceiling": 0.9}),
    ("drive=eq3", pp.PrototypeOptions(drive="eq3"), {}),
    ("drive=eq18", pp.PrototypeOptions(drive="eq18"), {}),
]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    out = []
    for name, opt, extra in VARIANTS:
        t0 = time.perf_counter()
        res = table33.run_table(0.26, opt, extra=extra)
        s = table33.summary(res, 0.26)
        out.append({"variant": name, "dP_kPa": [round(r.dP_kPa, 3) for r in res],
                    "dev_all": s["mean_abs_dev_vs_thesis_sim_pct"]["all"],
                    "dev_rec": s["mean_abs_dev_vs_thesis_sim_pct"]["recommended"],
                    "err_all": s["mean_abs_err_vs_exp_pct"]["all"],
                    "err_rec": s["mean_abs_err_vs_exp_pct"]["recommended"],
                    "wall_s": time.perf_counter() - t0})
    if args.json:
        print(json.dumps(out, indent=2))
        return
    rows = [r.L2_mm for r in table33.table_3_3()]
    print("| variant | " + " | ".join(f"{x:.1f}" for x in rows) + " | dev rec % | dev all % | err rec % | err all % |")
    print("|---" * (len(rows) + 5) + "|")
    for o in out:
        print(f"| {o['variant']} | " + " | ".join(f"{v:.2f}" for v in o["dP_kPa"])
              + f" | {o['dev_rec']:.1f} | {o['dev_all']:.1f} | {o['err_rec']:.1f} | {o['err_all']:.1f} |")


if __name__ == "__main__":
    main()
