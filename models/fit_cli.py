"""``pbc-bond fit`` (IPOPT on the printed model's uncertain parameters) and ``pbc-bond calibrate``
(the actuator-piston model fitted to the measurements, :mod:`pbc_bond.models.calibration`)."""
from __future__ import annotations

import json
import sys

from pbc_bond.cli import UsageError, add_model_params, output_option
from pbc_bond.io import FIGURE_SUFFIXES

from . import pbc_fit as pf


def register_cli(sub) -> None:
    f = sub.add_parser("fit", help="fit b (and up to two more uncertain parameters) to the measurements; or "
                                   "fit MODEL --data FILE.csv --estimate NAME[=LO:HI],... (any model, your own too)")
    f.add_argument("model", nargs="?", metavar="MODEL", help="a model (FILE.py:FUNCTION too) to fit to --data; "
                                                             "without it, the thesis's fit of Table 3-3")
    f.add_argument("--data", metavar="FILE.csv", help="MODEL: measured series, the format of `run --csv`")
    f.add_argument("--estimate", metavar="NAME[=LO:HI],...", help="MODEL: the parameters to estimate, with a box")
    f.add_argument("--sigma", type=float, default=None, help="MODEL: the noise's SD in SI (default: 1 %% of each column's largest value, scaled by the residuals)")
    add_model_params(f)
    f.add_argument("--params", default="b", help="comma list from: " + ",".join(sorted(pf.BOUNDS)))
    f.add_argument("--rows", default="all80", choices=pf.ROWS, help="Table 3-3 rows to fit (default all80)")
    f.add_argument("--no-jit", action="store_true", help="do not compile the model with gcc")
    f.add_argument("--max-wall-s", type=float, default=600.0,
                   help="IPOPT's wall-time budget in s (default 600); past it the fit is reported as not converged")
    output_option(f, "--plot", FIGURE_SUFFIXES, "data vs fitted model and residuals, written to this file")
    f.add_argument("--json", action="store_true")
    f.add_argument("--quiet", action="store_true")
    f.set_defaults(func=main)

    c = sub.add_parser("calibrate", help="calibrate the prototype (actuator piston) to the measurements: "
                       "multistart search, leave-one-row-out CV, 70 psig hold-out")
    c.add_argument("--starts", type=int, default=16, help="space-filling starts (default 16)")
    c.add_argument("--polish", type=int, default=2, help="starts polished by the simplex (default 2)")
    c.add_argument("--max-evals", type=int, default=100, help="simplex evaluations per polish (default 100)")
    c.add_argument("--workers", type=int, default=1, help="threads evaluating the starts (default 1)")
    c.add_argument("--max-wall-s", type=float, default=540.0,
                   help="wall-time budget in s (default 540); a stage cut short is reported as not converged")
    c.add_argument("--no-jit", action="store_true", help="do not compile the model with gcc")
    output_option(c, "--plot", FIGURE_SUFFIXES, "measured vs calibrated vs thesis Sim vs b-only fit, to this file")
    c.add_argument("--json", action="store_true")
    c.add_argument("--quiet", action="store_true")
    c.set_defaults(func=calibrate_main)


def main(args) -> int:
    if args.model:
        from .model_fit import main as fit_model
        return fit_model(args)
    params = tuple(p.strip() for p in args.params.split(",") if p.strip())
    unknown = [p for p in params if p not in pf.BOUNDS]
    if unknown or not params:
        raise UsageError(f"--params {args.params!r}: choose from {', '.join(sorted(pf.BOUNDS))} (the thesis's "
                         "uncertain parameters)")
    twice = sorted({p for p in params if params.count(p) > 1})
    if twice:
        raise UsageError(f"--params {args.params!r}: {', '.join(twice)} given twice; name each parameter once")
    if len(params) > 3:
        raise UsageError("--params: at most three parameters (b and two the thesis calls uncertain)")
    if not args.max_wall_s > 0:
        raise UsageError(f"--max-wall-s {args.max_wall_s}: give a positive number of seconds")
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
    if not out["success"]:
        print(f"pbc-bond: warning: the fit is no success: {out['status']}", file=sys.stderr)
    if args.json:
        from pbc_bond.io import provenance
        out["provenance"] = provenance("pbc_prototype", {"rows": args.rows, "params": list(params)},
                                       dict(out["estimate"]) if out.get("estimate") else {})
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


def calibrate_main(args) -> int:
    from . import calibration as cal
    for flag, v in (("--starts", args.starts), ("--polish", args.polish), ("--max-evals", args.max_evals),
                    ("--workers", args.workers)):
        if v < 1:
            raise UsageError(f"{flag} must be at least 1, not {v}")
    if not args.max_wall_s > 0:
        raise UsageError(f"--max-wall-s {args.max_wall_s}: give a positive number of seconds")
    say = None if (args.quiet or args.json) else (lambda s: print(s, file=sys.stderr, flush=True))
    c = cal.calibrate(starts=args.starts, polish=min(args.polish, args.starts), max_evals=args.max_evals,
                      max_wall_s=args.max_wall_s, workers=args.workers, jit=not args.no_jit, progress=say)
    out = cal.report(c)
    if args.plot:
        cal.figure(c, cal.b_only_rises(jit=not args.no_jit), path=args.plot)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0 if out["success"] else 1
    print(f"status: {out['status']}, {out['wall_s']:.0f} s, {out['evaluations']} model evaluations")
    for n in out["params"]:
        ci = out["ci95"][n]
        print(f"  {n} = {out['estimate'][n]:.5g}" + (f"  (95 % CI {ci[0]:.4g} .. {ci[1]:.4g})" if ci else ""))
    e, v = out["mean_abs_err_vs_exp_pct"], out["cv_mean_abs_err_pct"]
    fmt = lambda x: "n/m" if x is None else f"{x:.2f} %"
    print(f"mean |(Exp-Sim)/Sim|: fitted {fmt(e['recommended'])} recommended, {fmt(e['all'])} all "
          f"(thesis 4.04 %, 12.05 %); cross-validated {fmt(v['recommended'])}, {fmt(v['all'])}; "
          f"70 psig hold-out {fmt(out['holdout_70psig_mean_abs_err_pct'])}")
    if args.plot:
        print(f"plot written to {args.plot}")
    return 0 if out["success"] else 1
