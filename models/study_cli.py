"""Studies of a catalogued model: ``sweep`` (full factorial grids) and ``mc`` (Monte Carlo).

Both validate every point through the registry, run on this process, on ``--workers K``
processes or on a dask.distributed cluster (``--dask ADDRESS``), and record a failed point with
its error instead of stopping.
"""
from __future__ import annotations

import json
import re
import sys

import numpy as np

from pbc_bond.cli import EXIT_NOT_CONVERGED, UsageError, output_option, positive_int
from pbc_bond.io import FIGURE_SUFFIXES, provenance, write_text
from pbc_bond.registry import catalog
from pbc_bond.studies import evaluate_points, factorial_grid, parse_distribution, sample, statistics
from pbc_bond.user_models import check_applies




def _executor_flags(parser) -> None:
    parser.add_argument("--workers", type=positive_int, default=1,
                        help="processes to run the points on (1: this process)")
    parser.add_argument("--dask", default=None, metavar="ADDRESS",
                        help="run on a dask.distributed scheduler, e.g. tcp://127.0.0.1:8786 (overrides --workers)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def register_cli(sub) -> None:
    names = ", ".join(e.name for e in catalog() if e.sweep is not None) + ", or FILE.py:FUNCTION / module:FUNCTION"
    sw = sub.add_parser("sweep", help="a full factorial parameter sweep of a model")
    sw.add_argument("model", metavar="MODEL", help=f"one of: {names}")
    sw.add_argument("--param", action="append", default=[], metavar="NAME=START:STOP:N",
                    help="a swept parameter (N points from START to STOP, units as for run), or NAME=VALUE "
                         "fixed; repeatable: the grid is the full factorial")
    _executor_flags(sw)
    output_option(sw, "--out", (".csv",), "write every point (parameters and outputs) as CSV")
    output_option(sw, "--plot", FIGURE_SUFFIXES, "plot the outputs against the (first two) swept parameters")
    output_option(sw, "--resume", (".json",), "checkpoint file: rewritten atomically as points finish; if it "
                                              "exists, its points are kept and only the rest run (same result as "
                                              "an uninterrupted sweep)")
    sw.set_defaults(func=sweep_main)

    mc = sub.add_parser("mc", help="Monte Carlo: distributions of a model's outputs under parameter uncertainty")
    mc.add_argument("model", metavar="MODEL", help=f"one of: {names}")
    mc.add_argument("--dist", action="append", default=[], metavar="NAME=normal(MEAN,SD)",
                    help="an uncertain parameter: normal(MEAN,SD) (truncated to its bounds) or uniform(LO,HI); "
                         "repeatable")
    mc.add_argument("--param", action="append", default=[], metavar="NAME=VALUE", help="a fixed parameter")
    mc.add_argument("--samples", type=positive_int, default=200, help="number of samples")
    mc.add_argument("--seed", type=int, default=0, help="random seed (the same seed gives the same samples)")
    mc.add_argument("--bins", type=positive_int, default=20, help="histogram bins")
    _executor_flags(mc)
    output_option(mc, "--out", (".csv",), "write every sample (parameters and outputs) as CSV")
    output_option(mc, "--plot", FIGURE_SUFFIXES, "histograms of the outputs")
    mc.set_defaults(func=mc_main)
    register_optimise(sub)


def register_optimise(sub) -> None:
    op = sub.add_parser("optimise", help="design optimisation: the best design of a model (IPOPT, exact "
                                         "sensitivities, multistart)")
    op.add_argument("model", metavar="MODEL")
    op.add_argument("--design", required=True, metavar="NAME[=LO:HI],...",
                    help="the design parameters, with their box (default: the range the model declares a builder "
                         "can change, else the parameter's bounds)")
    op.add_argument("--objective", default=None, help="the derived quantity to maximise (default: the model's)")
    op.add_argument("--minimise", action="store_true", help="minimise instead")
    op.add_argument("--param", action="append", default=[], metavar="NAME=VALUE", help="a fixed parameter")
    op.add_argument("--starts", type=positive_int, default=16,
                    help="the space-filling screen before the local searches: Latin-hypercube points (plus the box "
                         "centre); the answer is never worse than its best point")
    op.add_argument("--max-iter", type=positive_int, default=100, help="IPOPT iterations per local search")
    op.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    op.add_argument("--verify", action="store_true", help="also evaluate the objective on a brute-force grid of "
                                                          "at least 200 points in the same box")
    op.add_argument("--grid", type=positive_int, default=225, help="points of the --verify grid (at least 200)")
    op.add_argument("--workers", type=positive_int, default=2, help="processes that screen the starts")
    op.add_argument("--max-wall-s", type=float, default=None,
                    help="an optional wall-time bound of the optimisation; a run it stops exits 3, 'not converged: "
                         "...' (default: none; the budget is counted in evaluations: --starts, --max-iter and at "
                         "most 60 compass polls per local search, so the answer does not depend on the machine's "
                         "load)")
    op.add_argument("--json", action="store_true", help="print one JSON object")
    op.set_defaults(func=optimise_main)


def _design_box(entry, text: str) -> dict[str, tuple[float, float]]:
    spec = entry.sweep
    box = {}
    for item in (t.strip() for t in text.split(",") if t.strip()):
        name, sep, rng = item.partition("=")
        p = entry.parameter(name.strip())
        if sep:
            lo, colon, hi = rng.partition(":")
            if not colon:
                raise UsageError(f"--design {item!r}: a box is NAME=LO:HI")
            box[p.name] = (p.parse(lo, entry.name), p.parse(hi, entry.name))
        elif p.name in spec.design_bounds:
            box[p.name] = tuple(spec.design_bounds[p.name])
        elif all(np.isfinite(p.bounds)):
            box[p.name] = tuple(p.bounds)
        else:
            raise UsageError(f"--design {p.name}: give its box, {p.name}=LO:HI (its allowed range "
                             f"{p.interval()} is not finite)")
    if not box:
        raise UsageError("--design needs at least one parameter name")
    return box


def optimise_main(args) -> int:
    from pbc_bond.optimise import optimise
    entry = catalog().get(args.model)
    check_applies(entry, "optimise")
    spec = entry.sweep
    if args.verify and args.grid < 200:
        raise UsageError("--grid: --verify evaluates at least 200 points")
    if args.max_wall_s is not None and not args.max_wall_s > 0:
        raise UsageError("--max-wall-s must be positive")
    fixed = dict(item.partition("=")[::2] for item in args.param)
    values = entry.values(fixed)
    box = _design_box(entry, args.design)
    model = spec.model(values)
    bad = [n for n in box if n not in model.p_index or n in spec.derive_uses]
    if bad:
        raise UsageError(f"--design: {', '.join(bad)} cannot be designed (fixed when the model is compiled, or read by "
                         f"the objective as a constant); these can: "
                         f"{', '.join(n for n in model.p_index if n not in spec.derive_uses)}")
    objective = args.objective or spec.objective
    known = spec.derive(model, {n: 1.0 for n in model.p_index}, {o: 1.0 for o in spec.outputs})
    if objective not in known:
        raise UsageError(f"--objective {objective!r}: model '{entry.name}' derives {', '.join(known)}")
    params = {n: values[n] for n in model.p_index if n in values and n not in box}
    expr = lambda out: spec.derive(model, params, out)[objective]
    quiet = args.quiet or args.json
    say = None if quiet else (lambda line: print(f"optimise: {line}", file=sys.stderr, flush=True))
    res = optimise(model, expr, box, spec.t_end(values), fixed=params, outputs=spec.outputs,
                   maximise=not args.minimise, starts=args.starts, workers=args.workers, max_wall_s=args.max_wall_s,
                   rtol=spec.rtol, atol=spec.rtol, max_step=spec.max_step, max_iter=args.max_iter, progress=say)
    out = {"model": entry.name, "design": res.design, "objective": objective, "objective_value": res.objective_value,
           "maximise": not args.minimise, "box": {n: list(b) for n, b in box.items()}, "success": res.success,
           "status": res.status, "on_bound": res.on_bound, "local_optima": [o.as_dict() for o in res.local_optima],
           "screen": res.screen.as_dict() if res.screen else None, "wall_s": res.wall_s}
    if args.verify:
        grid = res.verify_grid(args.grid, args.workers)
        out.update({"grid_best_objective": grid["grid_best_objective"], "grid_best_design": grid["grid_best_design"],
                    "grid_points": grid["points"], "grid_failed": grid["failed"]})
    out["provenance"] = provenance(entry.name, {"objective": objective, "box": out["box"]}, params)
    code = 0 if res.success else EXIT_NOT_CONVERGED
    if args.json:
        print(json.dumps(out, indent=2, default=_json_default))
        return code
    if not res.success:  # the first line says so: what follows is the best point found, not an optimum
        print(res.status if res.status.startswith("not converged") else f"not converged: {res.status}")
    word = "maximum" if not args.minimise else "minimum"
    if not res.success:
        word = "best point found"
    if res.design:
        print(f"{entry.name}: {word} of {objective} = {res.objective_value:.6g} at "
              + ", ".join(f"{k} = {v:.6g}" for k, v in res.design.items())
              + (f" (on the bound of {', '.join(res.on_bound)})" if res.on_bound else " (inside the box)")
              + f"; {len(res.local_optima)} local optim{'um' if len(res.local_optima) == 1 else 'a'}, "
              f"{res.wall_s:.1f} s")
    if res.screen is not None and res.screen.evaluated:
        print(f"  screen of {res.screen.points} points: best {res.screen.best_objective:.6g}")
    if args.verify:
        best = out["grid_best_objective"]
        print(f"  brute-force grid of {out['grid_points']} points: best "
              + ("(every point failed)" if best is None else f"{best:.6g}"))
    return code


def _executor(args):
    """``(executor, workers, client)`` for the flags; the client is closed by the caller."""
    if args.dask:
        try:
            from dask.distributed import Client
        except ImportError:
            raise UsageError("--dask needs dask.distributed: pip install 'pbc-bond[distributed]'") from None
        try:
            client = Client(args.dask, timeout="10s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise UsageError(f"--dask {args.dask!r}: cannot reach the scheduler ({exc})") from None
        return client, None, client
    if args.workers == 1:
        return None, 1, None
    return "processes", args.workers, None


def _run(entry, points, args, label: str):
    executor, workers, client = _executor(args)
    try:
        return evaluate_points(entry, points, executor=executor, workers=workers, quiet=args.quiet or args.json,
                               checkpoint=getattr(args, "resume", None),
                               label=label)
    finally:
        if client is not None:
            client.close()


_UNIT_SUFFIXES = (("_kPa", "kPa"), ("_J", "J"), ("_pct", "%"), ("_V", "V"), ("_A", "A"), ("_Pa", "Pa"))


def _unit(name: str, entry) -> str:
    if name in entry.parameters:
        return entry.parameters[name].unit
    for suffix, unit in _UNIT_SUFFIXES:
        if name.endswith(suffix):
            return unit
    declared = re.search(r"\(([^()]+)\)\s*$", entry.derived.get(name, ""))  # "... (C)": the derived doc's unit
    return declared.group(1) if declared and declared.group(1) != "?" else "1"


def _header(name: str, entry) -> str:
    """``"name [unit]"``; a derived quantity whose key ends in its unit (``E_exhaust_J``) is
    written ``E_exhaust [J]``: one unit per column."""
    unit = _unit(name, entry)
    if name not in entry.parameters:
        for suffix, u in _UNIT_SUFFIXES:
            if name.endswith(suffix) and u == unit:
                return f"{name[:-len(suffix)]} [{unit}]"
    return f"{name} [{unit}]"


def _write_csv(path: str, entry, res, prov: dict) -> None:
    rows = res.rows()
    keys = [*res.varied, *res.outputs]
    lines = ["# provenance: " + json.dumps(prov, separators=(",", ":")),
             ",".join(_header(k, entry) for k in keys)]
    lines += [",".join(repr(r[k]) for k in keys) for r in rows]
    write_text(path, "\n".join(lines) + "\n", what="--out")


def _summary(entry, res, fixed: dict, extra: dict) -> dict:
    prov = provenance(entry.name, {"executor": res.executor}, fixed)
    return {"model": entry.name, "n_points": res.n, "points": res.rows(), "outputs": list(res.outputs),
            "varied": list(res.varied), "wall_s": res.wall_s, "workers": res.workers, "executor": res.executor,
            "failed": res.failed, **extra, "provenance": prov}


def sweep_main(args) -> int:
    entry = catalog().get(args.model)
    check_applies(entry, "sweep")
    if not args.param:
        raise UsageError("sweep needs at least one --param NAME=START:STOP:N")
    points = factorial_grid(entry, args.param)
    if not (args.quiet or args.json):
        print(f"sweeping {entry.name}: {len(points)} points ...", file=sys.stderr)
    res = _run(entry, points, args, "sweep")
    fixed = entry.values(points[0])
    out = _summary(entry, res, {k: v for k, v in fixed.items() if k not in res.varied}, {})
    if args.out:
        _write_csv(args.out, entry, res, out["provenance"])
    if args.plot:
        _plot_sweep(entry, res, args.plot)
    if args.json:
        print(json.dumps(out, indent=2, default=_json_default))
        return 0
    print(f"{entry.name}: {res.n} points in {res.wall_s:.2f} s on {res.workers} worker(s) ({res.executor}); "
          f"{len(res.failed)} failed")
    for k, v in res.outputs.items():
        s = statistics(v)
        if s["n"]:
            print(f"  {k:20s} min {np.nanmin(v):.6g}  max {np.nanmax(v):.6g}")
    for path, what in ((args.out, "points"), (args.plot, "plot")):
        if path:
            print(f"{what} written to {path}")
    return 0


def mc_main(args) -> int:
    entry = catalog().get(args.model)
    check_applies(entry, "mc")
    if not args.dist:
        raise UsageError("mc needs at least one --dist NAME=normal(MEAN,SD) or NAME=uniform(LO,HI)")
    dists = [parse_distribution(entry, d) for d in args.dist]
    fixed = {}
    for item in args.param:
        name, sep, value = item.partition("=")
        if not sep:
            raise UsageError(f"--param needs NAME=VALUE, got {item!r}")
        fixed[name.strip()] = value.strip()
    points = [{**fixed, **pt} for pt in sample(entry, dists, args.samples, args.seed)]
    res = _run(entry, points, args, "mc")
    stats = {k: {**statistics(v), "histogram": _histogram(v, args.bins)} for k, v in res.outputs.items()}
    base = entry.values(fixed)
    extra = {"samples": args.samples, "seed": args.seed,
             "distributions": [{"name": n, "kind": k, "a": a, "b": b} for n, k, a, b in dists], "statistics": stats}
    out = _summary(entry, res, {k: v for k, v in base.items() if k not in res.varied}, extra)
    if args.out:
        _write_csv(args.out, entry, res, out["provenance"])
    if args.plot:
        _plot_mc(entry, res, stats, args.plot)
    if args.json:
        print(json.dumps(out, indent=2, default=_json_default))
        return 0
    print(f"{entry.name}: {res.n} samples (seed {args.seed}) in {res.wall_s:.2f} s; {len(res.failed)} failed")
    for k, s in stats.items():
        if s["n"]:
            print(f"  {k:20s} mean {s['mean']:.6g}  sd {s['sd']:.3g}  5/50/95 % {s['p5']:.6g} / {s['p50']:.6g} / "
                  f"{s['p95']:.6g}")
    for path, what in ((args.out, "samples"), (args.plot, "plot")):
        if path:
            print(f"{what} written to {path}")
    return 0


def _histogram(x: np.ndarray, bins: int) -> dict:
    ok = np.asarray(x, float)[np.isfinite(x)]
    if not len(ok):
        return {"counts": [], "edges": []}
    counts, edges = np.histogram(ok, bins=bins)
    return {"counts": counts.tolist(), "edges": edges.tolist()}


def _json_default(v):
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    raise TypeError(f"cannot write {type(v).__name__} to JSON")


def _plot_sweep(entry, res, path: str) -> None:
    from pbc_bond.plotting import panels, save
    varied = list(res.varied)
    if not varied:
        raise UsageError("--plot needs at least one swept parameter with more than one point")
    x = res.varied[varied[0]]
    fig, axes = panels(len(res.outputs), f"{entry.name}: sweep of {', '.join(varied)}", height=2.4)
    for ax, (k, y) in zip(axes, res.outputs.items()):
        if len(varied) == 1:
            ax.plot(x, y, "o-", ms=3)
        else:
            other = res.varied[varied[1]]
            for v in np.unique(other):
                sel = other == v
                ax.plot(x[sel], y[sel], "o-", ms=3, label=f"{varied[1]} = {v:.4g}")
            ax.legend(fontsize=7)
        ax.set_ylabel(f"{k}")
        ax.set_xlabel(f"{varied[0]} ({_unit(varied[0], entry)})")
        ax.grid(True, alpha=0.4)
    save(fig, path)


def _plot_mc(entry, res, stats: dict, path: str) -> None:
    from pbc_bond.plotting import panels, save
    fig, axes = panels(len(res.outputs), f"{entry.name}: Monte Carlo, {res.n} samples", height=2.4, sharex=False)
    for ax, (k, y) in zip(axes, res.outputs.items()):
        ok = y[np.isfinite(y)]
        ax.hist(ok, bins=max(5, min(40, len(ok) // 5)), color="tab:blue", alpha=0.8)
        s = stats[k]
        if s["n"]:
            for q, style in (("p5", ":"), ("p50", "-"), ("p95", ":")):
                ax.axvline(s[q], color="k", ls=style, lw=1)
        ax.set_xlabel(k)
        ax.set_ylabel("samples")
        ax.grid(True, alpha=0.4)
    save(fig, path)
