"""Studies of a catalogued model: ``sweep`` (full factorial grids) and ``mc`` (Monte Carlo).

Both validate every point through the registry, run on this process, on ``--workers K``
processes or on a dask.distributed cluster (``--dask ADDRESS``), and record a failed point with
its error instead of stopping.
"""
from __future__ import annotations

import json
import sys

import numpy as np

from pbc_bond.cli import UsageError, output_option
from pbc_bond.io import FIGURE_SUFFIXES, provenance, write_text
from pbc_bond.registry import catalog
from pbc_bond.studies import evaluate_points, factorial_grid, parse_distribution, sample, statistics


def _positive_int(text: str) -> int:
    import argparse
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"{n} must be at least 1")
    return n


def _executor_flags(parser) -> None:
    parser.add_argument("--workers", type=_positive_int, default=1,
                        help="processes to run the points on (1: this process)")
    parser.add_argument("--dask", default=None, metavar="ADDRESS",
                        help="run on a dask.distributed scheduler, e.g. tcp://127.0.0.1:8786 (overrides --workers)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def register_cli(sub) -> None:
    names = ", ".join(e.name for e in catalog() if e.sweep is not None)
    sw = sub.add_parser("sweep", help="a full factorial parameter sweep of a model")
    sw.add_argument("model", metavar="MODEL", help=f"one of: {names}")
    sw.add_argument("--param", action="append", default=[], metavar="NAME=START:STOP:N",
                    help="a swept parameter (N points from START to STOP, units as for run), or NAME=VALUE "
                         "fixed; repeatable: the grid is the full factorial")
    _executor_flags(sw)
    output_option(sw, "--out", (".csv",), "write every point (parameters and outputs) as CSV")
    output_option(sw, "--plot", FIGURE_SUFFIXES, "plot the outputs against the (first two) swept parameters")
    sw.set_defaults(func=sweep_main)

    mc = sub.add_parser("mc", help="Monte Carlo: distributions of a model's outputs under parameter uncertainty")
    mc.add_argument("model", metavar="MODEL", help=f"one of: {names}")
    mc.add_argument("--dist", action="append", default=[], metavar="NAME=normal(MEAN,SD)",
                    help="an uncertain parameter: normal(MEAN,SD) (truncated to its bounds) or uniform(LO,HI); "
                         "repeatable")
    mc.add_argument("--param", action="append", default=[], metavar="NAME=VALUE", help="a fixed parameter")
    mc.add_argument("--samples", type=_positive_int, default=200, help="number of samples")
    mc.add_argument("--seed", type=int, default=0, help="random seed (the same seed gives the same samples)")
    mc.add_argument("--bins", type=_positive_int, default=20, help="histogram bins")
    _executor_flags(mc)
    output_option(mc, "--out", (".csv",), "write every sample (parameters and outputs) as CSV")
    output_option(mc, "--plot", FIGURE_SUFFIXES, "histograms of the outputs")
    mc.set_defaults(func=mc_main)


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


def _run(entry, points, args):
    executor, workers, client = _executor(args)
    try:
        return evaluate_points(entry, points, executor=executor, workers=workers, quiet=args.quiet or args.json)
    finally:
        if client is not None:
            client.close()


def _unit(name: str, entry) -> str:
    if name in entry.parameters:
        return entry.parameters[name].unit
    for suffix, unit in (("_kPa", "kPa"), ("_J", "J"), ("_pct", "%"), ("_V", "V"), ("_A", "A"), ("_Pa", "Pa")):
        if name.endswith(suffix):
            return unit
    return "1"


def _write_csv(path: str, entry, res, prov: dict) -> None:
    rows = res.rows()
    keys = [*res.varied, *res.outputs]
    lines = ["# provenance: " + json.dumps(prov, separators=(",", ":")),
             ",".join(f"{k} [{_unit(k, entry)}]" for k in keys)]
    lines += [",".join(repr(r[k]) for k in keys) for r in rows]
    write_text(path, "\n".join(lines) + "\n", what="--out")


def _summary(entry, res, fixed: dict, extra: dict) -> dict:
    prov = provenance(entry.name, {"executor": res.executor}, fixed)
    return {"model": entry.name, "n_points": res.n, "points": res.rows(), "outputs": list(res.outputs),
            "varied": list(res.varied), "wall_s": res.wall_s, "workers": res.workers, "executor": res.executor,
            "failed": res.failed, **extra, "provenance": prov}


def sweep_main(args) -> int:
    entry = catalog().get(args.model)
    if not args.param:
        raise UsageError("sweep needs at least one --param NAME=START:STOP:N")
    points = factorial_grid(entry, args.param)
    if not (args.quiet or args.json):
        print(f"sweeping {entry.name}: {len(points)} points ...", file=sys.stderr)
    res = _run(entry, points, args)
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
    res = _run(entry, points, args)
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
