"""``pbc-bond fit``: fit the prototype's uncertain parameters to Table 3-3 with IPOPT."""
from __future__ import annotations

import json
import sys

from . import pbc_fit as pf


def register_cli(sub) -> None:
    f = sub.add_parser("fit", help="fit b (and up to two more uncertain parameters) to the measurements")
    f.add_argument("--params", default="b", help="comma list from: " + ",".join(sorted(pf.BOUNDS)))
    f.add_argument("--rows", default="all80", choices=pf.ROWS, help="Table 3-3 rows to fit (default all80)")
    f.add_argument("--no-jit", action="store_true", help="do not compile the model with gcc")
    f.add_argument("--max-wall-s", type=float, default=600.0,
                   help="IPOPT's wall-time budget in s (default 600); past it the fit is reported as not converged")
    f.add_argument("--plot", default=None, help="data vs fitted model and residuals, written to this file")
    f.add_argument("--json", action="store_true")
    f.add_argument("--quiet", action="store_true")
    f.set_defaults(func=main)


def main(args) -> int:
    params = tuple(p.strip() for p in args.params.split(",") if p.strip())
    if len(params) > 3:
        print("pbc-bond fit: at most three parameters (b and two the thesis calls uncertain)", file=sys.stderr)
        return 2
    if not (args.quiet or args.json):
        print(f"fitting {', '.join(params)} to Table 3-3 rows '{args.rows}' with IPOPT ...", file=sys.stderr)
    progress = None
    if not (args.quiet or args.json):
        def progress(k, values, obj, ratio):
            vals = ", ".join(f"{n} = {v:.5g}" for n, v in values.items())
            print(f"  iteration {k:2d}: {vals}, objective {obj:.6g}, Gauss-Newton step {ratio:.3g} SE",
                  file=sys.stderr, flush=True)
    out = pf.fit_report(params, args.rows, jit=not args.no_jit, progress=progress, plot=args.plot,
                        max_wall_s=args.max_wall_s)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0 if out["success"] else 1
    print(f"status: {out['status']} after {out['iterations']} iterations, {out['wall_s']:.1f} s")
    for n in out["params"]:
        if out["ci95_all"][n] is None:
            print(f"  {n} = {out['estimate'][n]:.6g}  (no interval: the fit stopped before its statistics)")
            continue
        lo, hi = out["ci95_all"][n]
        print(f"  {n} = {out['estimate'][n]:.6g}  (95 % CI {lo:.6g} .. {hi:.6g}, se {out['std_error'][n]:.3g})")
    if args.plot:
        print(f"plot written to {args.plot}")
    e = out["mean_abs_err_vs_exp_pct"]
    if e["all"] is not None:
        print(f"mean |(Exp-Sim)/Sim| after the fit: recommended {e['recommended']:.2f} % (thesis 4.04 %), "
              f"all {e['all']:.2f} % (thesis 12.05 %)")
    return 0 if out["success"] else 1
