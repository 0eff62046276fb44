"""Command line of Chapter II: ``lossless`` (lossless PBC) and ``boost`` (electrical boost)."""
from __future__ import annotations

import json
import sys

import numpy as np

from pbc_bond.cli import output_option
from pbc_bond.io import FIGURE_SUFFIXES, provenance
from pbc_bond.spice import netlist, run_ngspice

from . import boost_converter as bc
from . import pbc_lossless as pl


def register_cli(sub) -> None:
    lo = sub.add_parser("lossless", help="the lossless PBC of Chapter II: exhaust, reclaimed energy, efficiency")
    lo.add_argument("--json", action="store_true", help="print one JSON object")
    output_option(lo, "--plot", FIGURE_SUFFIXES, "Fig 2-7/2-8/2-10/2-11 plot file")
    output_option(lo, "--map", FIGURE_SUFFIXES, "also run the Fig 2-9 L1 x L2 sweep and plot it to this file")
    output_option(lo, "--csv", (".csv",), "write the event's trajectories (t [s], name [unit], provenance line)")
    lo.add_argument("--geometry", default="eq10", choices=pl.GEOMETRIES, help="V2 geometry (default eq10)")
    lo.add_argument("--workers", type=int, default=1, help="processes for the --map sweep (1: this process)")
    lo.add_argument("--quiet", action="store_true")
    lo.set_defaults(func=lossless_main)

    b = sub.add_parser("boost", help="the electrical boost converter of Chapter II (Fig 2-2..2-5)")
    b.add_argument("--set", default="thesis", choices=sorted(bc.parameter_sets()), help="parameter set")
    b.add_argument("--spice", action="store_true", help="also run the emitted netlist in ngspice and compare")
    output_option(b, "--plot", FIGURE_SUFFIXES, "Fig 2-2..2-5 plot file")
    output_option(b, "--csv", (".csv",), "write the trajectories (t [s], name [unit], provenance line)")
    b.add_argument("--json", action="store_true")
    b.set_defaults(func=boost_main)


def lossless_sweep(n1: int = 10, n2: int = 5, parallel: str = "thread"):
    """Fig 2-9 grid: L1 = 125-350 mm x L2 = 25-35 mm; returns (L1, L2, E, SweepResult)."""
    from pbc_bond.sweep import sweep
    L1, L2 = np.meshgrid(np.linspace(0.125, 0.35, n1), np.linspace(0.025, 0.035, n2))
    r = sweep(pl.model(), {"L1": L1.ravel(), "L2": L2.ravel()}, pl.value("t_end"), ["cv.orifice.H_passed"],
              parallel=parallel, rtol=1e-8, atol=1e-8)
    return L1, L2, r.values[:, 0].reshape(L1.shape), r


def _fig_2_9_map(args) -> dict:
    """The Fig 2-9 grid through the catalogue's sweep (:mod:`pbc_bond.studies`), plotted."""
    from pbc_bond.cli import UsageError
    from pbc_bond.registry import catalog
    from pbc_bond.studies import evaluate_points, factorial_grid
    from .chapter2_figures import sweep_figure
    if args.workers < 1:
        raise UsageError(f"--workers {args.workers}: give 1 or more")
    entry = catalog().get("pbc_lossless")
    points = [{**p, "geometry": args.geometry} for p in factorial_grid(entry, ["L2=0.025:0.035:5", "L1=0.125:0.35:10"])]
    if not (args.quiet or args.json):
        print(f"sweeping L1 x L2 ({len(points)} points) ...", file=sys.stderr)
    r = evaluate_points(entry, points, executor="processes" if args.workers > 1 else None, workers=args.workers,
                        quiet=args.quiet or args.json)
    L1, L2 = r.varied["L1"].reshape(5, 10), r.varied["L2"].reshape(5, 10)
    E = r.outputs["E_reclaimed_J"].reshape(5, 10)
    i = np.unravel_index(np.nanargmax(E), E.shape)
    sweep_figure(L1, L2, E, args.map)
    return {"best_L1_mm": float(L1[i] * 1e3), "best_L2_mm": float(L2[i] * 1e3), "best_E_reclaimed_J": float(E[i]),
            "points": r.n, "wall_s": r.wall_s, "workers": r.workers, "failed": r.failed}


def lossless_main(args) -> int:
    run = pl.run(geometry=args.geometry)
    out = {"E_exhaust_J": run.E_exhaust, "E_reclaimed_J": run.E_reclaimed, "efficiency_pct": run.efficiency_pct,
           "ledger_relative_closure": run.result.ledger().relative_closure, "geometry": args.geometry}
    if args.csv:
        run.result.attach_provenance("pbc_lossless", {"geometry": args.geometry}).to_csv(args.csv)
    if args.plot:
        from .chapter2_figures import lossless_figures
        lossless_figures(run, args.plot)
    if args.map:
        out["map"] = _fig_2_9_map(args)
    if args.json:
        out["provenance"] = provenance("pbc_lossless", {"geometry": args.geometry},
                                       dict(zip(pl.model(args.geometry).dae.p_names,
                                                pl.model(args.geometry).parameters())))
        print(json.dumps(out, indent=2))
        return 0
    print(f"exhaust energy (eq 14):        {run.E_exhaust:.3f} J")
    print(f"reclaimed energy (eq 17):      {run.E_reclaimed:.3f} J")
    print(f"efficiency:                    {run.efficiency_pct:.2f} %")
    if args.map:
        m = out["map"]
        print(f"Fig 2-9 best pair: L1 = {m['best_L1_mm']:.0f} mm, L2 = {m['best_L2_mm']:.1f} mm, "
              f"{m['best_E_reclaimed_J']:.3f} J; {m['points']} points in {m['wall_s']:.2f} s on {m['workers']} "
              f"worker(s); map written to {args.map}")
    return 0


def boost_main(args) -> int:
    run = bc.run(args.set)
    s = run.summary()
    sr = None
    if args.spice:
        v = run.graph.meta
        T = float(run.t[-1])
        sr = run_ngspice(netlist(run.graph), T, T / 4000,  # the thesis set's single pulse runs at 1e-6
                         max_step=v["period"] * min(v["duty"], 1 - v["duty"]) / 20,
                         reltol=1e-6 if args.set == "thesis" else None)
        for key, ours, theirs in (("v_out", run.v_out, sr.effort("C_load", "p")),
                                  ("i_L", run.i_L, sr.flow("L", "p"))):
            dev = np.max(np.abs(np.interp(run.t, sr.t, theirs) - ours)) / np.ptp(ours)
            s[f"spice_max_dev_{key}_pct_of_range"] = 100 * dev
    if args.csv:
        run.result.attach_provenance("boost", {"set": args.set}, run.graph.meta).to_csv(args.csv)
    if args.plot:
        from .chapter2_figures import boost_figures
        boost_figures(run, args.plot, sr)
    if args.json:
        s["provenance"] = provenance("boost", {"set": args.set}, run.graph.meta)
        print(json.dumps(s, indent=2))
        return 0
    print(f"boost converter, parameter set '{args.set}'")
    for k, v in s.items():
        print(f"  {k:36s} {v:.6g}")
    if args.plot:
        print(f"plot written to {args.plot}")
    return 0
