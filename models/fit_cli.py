"""``pbc-bond fit`` (IPOPT on the printed model's uncertain parameters) and ``pbc-bond calibrate``
(the actuator-piston model fitted to the measurements, :mod:`pbc_bond.models.calibration`)."""
from __future__ import annotations

import json
import sys

from pbc_bond.cli import positive_int, UsageError, add_model_params, output_option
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
                       "deterministic global search, leave-one-condition-out CV, 70 psig hold-out")
    d = cal_defaults()
    c.add_argument("--starts", type=int, default=d.starts, help=f"space-filling starts shared by every fit (default {d.starts})")
    c.add_argument("--polish", type=int, default=d.polish, help=f"local polishes per fit (Levenberg-Marquardt, a simplex where it fails) (default {d.polish})")
    c.add_argument("--max-evals", type=int, default=d.polish_evals, help=f"model evaluations per polish (default {d.polish_evals})")
    c.add_argument("--restart-evals", type=int, default=d.restart_evals,
                   help=f"model evaluations of the active-set restart per fit (default {d.restart_evals})")
    c.add_argument("--compass-evals", type=int, default=d.compass_evals,
                   help=f"model evaluations of the last stage's compass polls per fit, which decide 'converged' "
                        f"(0: none; default {d.compass_evals})")
    c.add_argument("--seed", type=int, default=d.seed, help=f"seed of the starts (default {d.seed})")
    c.add_argument("--workers", type=int, default=1, help="worker processes evaluating each batch (default 1)")
    c.add_argument("--dask", default=None, metavar="ADDRESS",
                   help="evaluate on a dask.distributed scheduler, e.g. tcp://127.0.0.1:8786 (overrides --workers)")
    c.add_argument("--max-wall-s", type=float, default=None,
                   help="optional wall-time cap in s: past it the run stops, says so, exits 1 and writes no result "
                        "(the checkpoint keeps the work; continue with --resume)")
    c.add_argument("--checkpoint", default="pbc-bond-calibrate.checkpoint.json",
                   help="checkpoint file written atomically during the run (default pbc-bond-calibrate.checkpoint.json); "
                        "with --select each candidate keeps its own file beside it, named after its parameters")
    c.add_argument("--resume", action="store_true",
                   help="continue from --checkpoint (same parameters and options required; with --select, each "
                        "candidate from its own file where there is one)")
    c.add_argument("--select", action="store_true",
                   help="compare the candidate models (parameter subsets, options) by honest CV: model_selection")
    c.add_argument("--profiles", action="store_true",
                   help="then profile each parameter (held on 7 grid values, the others re-optimised with <= 30 "
                        "evaluations each): 'profiles' with each profile's 95 %% interval and whether it is flat")
    c.add_argument("--no-jit", action="store_true", help="do not compile the model with gcc")
    output_option(c, "--out", (".toml",), "the calibrated parameter file (provenance and validation table)",
                  default=str(default_parameter_file()))
    output_option(c, "--plot", FIGURE_SUFFIXES, "measured vs calibrated vs thesis Sim vs b-only fit, to this file")
    c.add_argument("--json", action="store_true")
    c.add_argument("--quiet", action="store_true")
    c.set_defaults(func=calibrate_main)

    k = sub.add_parser("claims", help="what the calibrated prototype says: removing the ball's damping, the best "
                       "L2 and check-valve area at 80 psig, each with its jackknife error over the CV folds")
    k.add_argument("--file", default=str(default_parameter_file()), help="the calibrated parameter file to read")
    k.add_argument("--workers", type=positive_int, default=1, help="processes to run the simulations on")
    k.add_argument("--json", action="store_true")
    k.add_argument("--quiet", action="store_true")
    k.set_defaults(func=claims_main)


def claims_main(args) -> int:
    from .calibrated_claims import claims
    out = claims(args.file, workers=args.workers, quiet=args.quiet or args.json)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0 if out["failed_points"] == 0 else 1
    se = lambda x: "" if x is None else f" +- {x:.3g}"
    d = out["damping"]
    if out["failed_points"]:
        print(f"NOT complete: {out['failed_points']} of {out['simulations']} simulations failed (their values are NaN)")
    print(f"calibrated model ({out['file']}), {out['supply_psig']:.0f} psig, uncertainty: jackknife over "
          f"{out['folds']} CV folds")
    print(f"removing the ball's damping (b = {d['b_calibrated']:.4g} -> 0): energy reclaimed x{d['mean_ratio']:.3f}"
          f"{se(d['mean_ratio_jackknife_se'])} on average over the measured L2 (thesis: 'nearly double')")
    for r in d["rows"]:
        print(f"  L2 {r['L2_mm']:6.1f} mm: {r['E_calibrated_J']:.3f} -> {r['E_no_damping_J']:.3f} J "
              f"(x{r['ratio']:.3f}{se(r['ratio_jackknife_se'])})")
    bl, ba = out["best_L2"], out["best_A_cv_max"]
    print(f"best L2: {bl['L2_mm']:.1f}{se(bl['L2_mm_jackknife_se'])} mm ({bl['E_reclaimed_J']:.3f} J)")
    print(f"best A_cv_max at L2 {ba['L2_mm']:.1f} mm: {ba['A_cv_max_mm2']:.2f}{se(ba['A_cv_max_mm2_jackknife_se'])} "
          f"mm^2 ({ba['E_reclaimed_J']:.3f} J)")
    return 0 if out["failed_points"] == 0 else 1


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


def cal_defaults():
    from .calibration import Budget
    return Budget()


def default_parameter_file():
    from .calibrated import DEFAULT_FILE
    return DEFAULT_FILE


def _dask_client(address: str):
    try:
        from dask.distributed import Client
    except ImportError:
        raise UsageError("--dask needs dask.distributed: pip install 'pbc-bond[distributed]'") from None
    try:
        return Client(address, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise UsageError(f"--dask {address!r}: cannot reach the scheduler ({exc})") from None


def calibrate_main(args) -> int:
    from . import calibrated, calibration as cal
    for flag, v in (("--starts", args.starts), ("--polish", args.polish), ("--max-evals", args.max_evals),
                    ("--workers", args.workers)):
        if v < 1:
            raise UsageError(f"{flag} must be at least 1, not {v}")
    for flag, v in (("--restart-evals", args.restart_evals), ("--compass-evals", args.compass_evals)):
        if v < 0:
            raise UsageError(f"{flag} must be at least 0, not {v}")
    if args.max_wall_s is not None and not args.max_wall_s > 0:
        raise UsageError(f"--max-wall-s {args.max_wall_s}: give a positive number of seconds")
    if args.profiles and args.select:
        raise UsageError("--profiles profiles the calibrated model; it does not combine with --select")
    from pbc_bond.io import check_output_path
    check_output_path(args.checkpoint, (".json",), "--checkpoint")
    budget = cal.Budget(args.starts, min(args.polish, args.starts), args.max_evals, args.restart_evals, seed=args.seed,
                        compass_evals=args.compass_evals)
    say = None if (args.quiet or args.json) else (lambda s: print(s, file=sys.stderr, flush=True))
    executor = _dask_client(args.dask) if args.dask else None
    try:
        if args.select:
            return _select(args, budget, executor, say)
        sim = cal.Simulator(cal.PARAMS, jit=not args.no_jit, workers=args.workers, executor=executor)
        try:
            c = cal.calibrate(budget=budget, max_wall_s=args.max_wall_s, checkpoint=args.checkpoint,
                              resume=args.resume, progress=say, simulator=sim)
            out = cal.report(c)
            if args.profiles:
                from .calibration_profiles import profiles
                if say:
                    say("profiles: each parameter on 7 grid values, the others re-optimised")
                prof = profiles(sim, cal.Space(c.names), c.estimate, c.optimum.objective, points=7, evals=30)
                out["profiles"] = {n: p.as_dict() for n, p in prof.items()}
        finally:
            sim.close()
    except cal.Stopped as stop:
        print(f"calibrate: stopped by --max-wall-s {args.max_wall_s:g} before the search finished ({stop}); "
              f"no result written; the checkpoint {args.checkpoint} keeps the evaluations: rerun with --resume")
        return 1
    finally:
        if executor is not None:
            executor.close()
    calibrated.write(out, args.out)
    if args.plot:
        cal.figure(c, cal.b_only_rises(jit=not args.no_jit), path=args.plot)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0 if out["success"] else 1
    print(f"status: {'success' if out['success'] else 'NOT successful'}: {out['status']}; {out['wall_s']:.0f} s, "
          f"{out['evaluations']} model evaluations")
    for n in out["params"]:
        ci = out["ci95"][n]
        print(f"  {n} = {out['estimate'][n]:.5g}" + (f"  (95 % CI {ci[0]:.4g} .. {ci[1]:.4g})" if ci else ""))
    e, v = out["mean_abs_err_vs_exp_pct"], out["cv_mean_abs_err_pct"]
    fmt = lambda x: "n/m" if x is None else f"{x:.2f} %"
    print(f"mean |(Exp-Sim)/Sim|: fitted {fmt(e['recommended'])} recommended, {fmt(e['all'])} all "
          f"(thesis 4.04 %, 12.05 %); cross-validated {fmt(v['recommended'])}, {fmt(v['all'])}; "
          f"70 psig hold-out {fmt(out['holdout_70psig_mean_abs_err_pct'])}")
    print(f"{'psig':>5} {'L2 mm':>6} {'measured':>9} {'CV pred':>8} {'fold obj':>9} {'full-opt obj':>12}")
    for f in out["cv_folds"]:
        print(f"{f['supply_psig']:5.0f} {f['L2_mm']:6.1f} {f['measured_kPa']:9.3f} {f['predicted_kPa']:8.3f} "
              f"{f['fold_objective']:9.4g} {f['full_optimum_fold_objective']:12.4g}"
              + ("" if f["reached_full_optimum"] else "  (short)"))
    h = out["holdout"]
    print(f"{'hold-out (80 psig rows)':>31} {h['objective']:9.4g} {h['full_optimum_objective']:12.4g}"
          + ("" if h["reached_full_optimum"] else "  (short)"))
    for n, p in out.get("profiles", {}).items():
        iv = p["interval95"]
        print(f"  profile {n}: 95 % interval " + ("none on the grid" if iv is None else f"{iv[0]:.4g} .. {iv[1]:.4g}")
              + (" (flat over its bounds)" if p["flat"] else "")
              + (f" (reaches the {' and '.join(p['interval_reaches_bound'])} bound)" if p["interval_reaches_bound"]
                 and not p["flat"] else ""))
    print(f"parameter file written to {args.out}")
    if args.plot:
        print(f"plot written to {args.plot}")
    return 0 if out["success"] else 1


def _select(args, budget, executor, say) -> int:
    from . import calibration as cal
    rows = cal.select(budget=budget, workers=args.workers, executor=executor, jit=not args.no_jit, progress=say,
                      max_wall_s=args.max_wall_s, checkpoint=args.checkpoint, resume=args.resume)
    ok = all(r["success"] for r in rows)
    if args.json:
        from pbc_bond.io import provenance
        print(json.dumps({"model_selection": rows, "success": ok, "budget": budget.__dict__,
                          "provenance": provenance("pbc_prototype", {"select": True}, {})}, indent=2))
        return 0 if ok else 1
    fmt = lambda x: "  n/m" if x is None else f"{x:5.2f}"
    print(("" if ok else "NOT successful: a candidate's search did not reach its checks\n") +
          f"{'params':<42} {'exhaust':>7} | {'in-sample rec/all %':>19} | {'CV rec/all %':>13}")
    for r in rows:
        i, v = r["in_sample_pct"], r["cv_pct"]
        print(f"{','.join(r['params']):<42} {r['options']['exhaust']:>7} | {fmt(i['recommended'])} / {fmt(i['all'])}"
              f"       | {fmt(v['recommended'])} / {fmt(v['all'])}" + ("" if r["success"] else "  (not successful)"))
    return 0 if ok else 1
