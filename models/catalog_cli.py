"""Commands over the model catalogue: ``list-models``, ``params``, ``run``, ``draw``, ``analogue``.

Each iterates :func:`pbc_bond.registry.catalog`; none names a model except ``analogue``'s
side-by-side comparison, which exists for the lossless PBC alone.
"""
from __future__ import annotations

import json
import math

import numpy as np

from pbc_bond.cli import (UsageError, add_model_params, model_values, non_negative_int, output_option,
                          positive_float)
from pbc_bond.io import FIGURE_SUFFIXES, provenance
from pbc_bond.registry import Quantity, catalog

#: file types of a SPICE deck
NETLIST_SUFFIXES = (".cir", ".sp", ".spice", ".net", ".cki")


def _model_argument(parser) -> None:
    names = catalog().names()
    parser.add_argument("model", metavar="MODEL", help="one of: " + ", ".join(names) + "; or a model of your own: "
                        "FILE.py:FUNCTION or module:FUNCTION (a function returning a BondGraph or a ModelEntry)")


def register_cli(sub) -> None:
    ls = sub.add_parser("list-models", help="list the assembled models")
    ls.add_argument("--json", action="store_true", help="print one JSON object")
    ls.set_defaults(func=list_main)

    pa = sub.add_parser("params", help="list a model's parameters: name, value, unit, bounds, doc")
    _model_argument(pa)
    pa.add_argument("--json", action="store_true", help="print one JSON object")
    pa.add_argument("--elements", action="store_true",
                    help="also list every element parameter of the built graph (name, value, unit from its domain)")
    pa.set_defaults(func=params_main)

    r = sub.add_parser("run", help="run a model: pbc-bond run MODEL [--param NAME=VALUE ...]")
    _model_argument(r)
    add_model_params(r)
    output_option(r, "--plot", FIGURE_SUFFIXES, "plot the model's quantities of interest (or --vars) to this file")
    r.add_argument("--vars", default=None, metavar="A,B,...", help="series to plot (and write to --csv) instead of the "
                                                                   "model's quantities of interest (all series for --csv)")
    r.add_argument("--all-series", action="store_true", help="--csv: the bond-level variables too ('V.p>n_in.p1.e'), "
                                                             "after the states, element quantities and aliases")
    output_option(r, "--csv", (".csv",), "write the trajectories here: first column 't [s]', then 'name [unit]' "
                                         "(states, element quantities and aliases; or --vars), a provenance comment "
                                         "line on top")
    r.add_argument("--json", action="store_true", help="print one JSON object (summary and provenance)")
    r.set_defaults(func=run_main)

    dr = sub.add_parser("draw", help="draw a model's bond graph (half-arrows, causal strokes): pbc-bond draw MODEL --out FILE.png")
    _model_argument(dr)
    add_model_params(dr)
    output_option(dr, "--out", (".png", ".svg", ".pdf"), "image file to write (png, svg, pdf)", required=True)
    dr.add_argument("--layout", default="auto", choices=("auto", "graphviz", "networkx"),
                    help="graphviz needs the 'dot' program (Debian package graphviz)")
    dr.add_argument("--params", type=non_negative_int, default=2, help="parameter values shown per element")
    dr.set_defaults(func=draw_main)

    ex = sub.add_parser("export", help="export a model as an FMI Model-Exchange FMU: pbc-bond export MODEL --fmu F.fmu "
                                       "[--fmi 2|3]")
    _model_argument(ex)
    add_model_params(ex)
    output_option(ex, "--fmu", (".fmu",), "the FMU file to write", required=True)
    ex.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version: 2 (2.0) or 3 (3.0)")
    ex.add_argument("--ports", default=None, metavar="NAME,...",
                    help="exposed ports of the model's graph (each closed by an effort or flow source, whichever keeps "
                         "the inside integral-causal) and boundary source elements (reservoirs, effort or flow sources): "
                         "their imposed values become FMU inputs, the conjugate flows and efforts outputs: the model "
                         "as a component")
    ex.add_argument("--tolerance", type=positive_float, default=None,
                    help="relative tolerance of the FMU's default experiment (default: the model's export hint)")
    ex.add_argument("--output-interval", type=positive_float, default=None, metavar="S",
                    help="the default experiment's output interval, stepSize (default: the model's hint, t_end/1000)")
    ex.set_defaults(func=export_main)

    an = sub.add_parser("analogue", help="emit a model's analogue graph in another domain (and its netlist)")
    _model_argument(an)
    add_model_params(an)
    an.add_argument("--to", default="electrical", choices=("electrical", "mechanical_translation", "volume_flow"),
                    help="target domain")
    output_option(an, "--netlist", NETLIST_SUFFIXES, "write a standalone SPICE deck of the (electrical) analogue here "
                                                     "(circuit, .tran over the model's time span, traces saved with "
                                                     "wrdata to FILE with the suffix .data): `ngspice -b FILE` runs it alone")
    an.add_argument("--exact", action="store_true", help="the exact analogue (enthalpy flow; rigid gas volumes and "
                                                         "orifices only): analogue(..., law='exact')")
    an.add_argument("--spice", action="store_true", help="pbc_lossless: run the analogue's netlist in ngspice too")
    output_option(an, "--plot", FIGURE_SUFFIXES, "pbc_lossless: PBC vs analogue (and boost) in natural units")
    an.set_defaults(func=analogue_main)






def list_main(args) -> int:
    from pbc_bond.user_models import COMMANDS, ENTRY_POINT_GROUP, supported
    reg = catalog()
    entries = list(reg)
    if args.json:
        print(json.dumps({"models": [{"name": e.name, "doc": e.doc, "commands": supported(e)} for e in entries],
                          "broken": reg.broken}, indent=2))
        return 0
    for e in entries:
        missing = [c for c in COMMANDS if c not in supported(e)]
        print(f"{e.name:24s} {e.doc}")
        print(f"{'':24s}   commands: all model commands" + (f" but {', '.join(missing)}" if missing else ""))
    for name, why in reg.broken.items():
        print(f"{name:24s} (not usable) {why}")
    print("\n`pbc-bond params MODEL` lists a model's parameters; give them to `run` as --param NAME=VALUE "
          "(bare numbers SI, or with a unit: L2=91.4mm, p_supply=80psig).\n"
          "Your own model: MODEL = FILE.py:FUNCTION or module:FUNCTION (a function returning a BondGraph or a "
          f"ModelEntry); a package registers models in the entry-point group '{ENTRY_POINT_GROUP}'.")
    return 0


def params_main(args) -> int:
    entry = catalog().get(args.model)
    values = entry.values()
    rows = [p.as_dict(values[p.name]) for p in entry.parameters.values()]
    elements = _element_rows(entry.build()) if getattr(args, "elements", False) else None
    if args.json:
        out = {"model": entry.name, "parameters": rows}
        if elements is not None:
            out["element_parameters"] = elements
        print(json.dumps(out, indent=2))
        return 0
    print(f"{entry.name}: {entry.doc}")
    for p in entry.parameters.values():
        v = values[p.name]
        if p.choices:
            print(f"  {p.name:16s} {v!s:>14s}  {'|'.join(p.choices):28s} {p.doc}")
        else:
            bounds = p.interval().removesuffix(f" {p.unit}")
            print(f"  {p.name:16s} {float(v)!r:>14s}  {p.unit:8s} {bounds:19s} {p.doc}")
    if elements is not None:
        print("element parameters (the graph's, units from each port's domain):")
        for r in elements:
            v = f"{r['value']:14.6g}" if isinstance(r["value"], float) else f"{str(r['value']):>14.14s}"
            print(f"  {r['name']:28s} {v}  {r['unit']:10s} {r['doc']}")
    return 0


def _element_rows(graph) -> list[dict]:
    """``graph.parameter_table()`` as rows (a value that is an expression of model parameters as text)."""
    rows = []
    for name, (value, spec) in graph.parameter_table().items():
        v = float(value) if isinstance(value, (int, float, np.floating, np.integer)) else str(value)
        rows.append({"name": name, "value": v, "unit": spec.unit, "doc": spec.doc})
    return rows


def _json_value(v):
    if isinstance(v, (np.floating, np.integer)):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def run_main(args) -> int:
    entry = catalog().get(args.model)
    values = model_values(entry, args)
    names = _plot_names(entry, args.vars)
    run = entry.run(values)
    run.result.attach_provenance(entry.name, {}, values)
    _check_series(entry, run.result, names)
    if args.csv:
        chosen = run.result.series_names(bonds=args.all_series) if args.vars is None else [q.series for q in names]
        run.result.to_csv(args.csv, names=chosen)
    if args.plot:
        _plot_run(entry, run, names, args.plot)
    if args.json:
        out = {k: _json_value(v) for k, v in run.summary.items()}
        out["provenance"] = provenance(entry.name, {}, values)
        print(json.dumps(out, indent=2))
    else:
        print(f"{entry.name}: {run.conditions}")
        for k, v in run.summary.items():
            print(f"  {k:32s} {v:.6g}" if isinstance(v, float) else f"  {k:32s} {v}")
    if not args.json:
        for flag, path in (("plot", args.plot), ("csv", args.csv)):
            if path:
                print(f"{flag} written to {path}")
    return 0


def _plot_names(entry, vars_flag: str | None) -> list:
    """The :class:`Quantity` list to plot: ``--vars`` or the model's quantities of interest."""
    if vars_flag is None:
        return list(entry.quantities)
    names = [v.strip() for v in vars_flag.split(",") if v.strip()]
    if not names:
        raise UsageError("--vars needs at least one series name (e.g. --vars tank.p,cell.ball.z)")
    return [Quantity(n, n, "") for n in names]


def _check_series(entry, res, names) -> None:
    missing = [q.series for q in names if q.series not in res]
    if missing:
        raise UsageError(f"--vars: model '{entry.name}' has no series {', '.join(missing)}; "
                         f"its series include {', '.join(res.series_names()[:12])} ... (all: --csv --all-series)")


def _plot_run(entry, run, names, path: str) -> None:
    from pbc_bond.plotting import panels, save, time_axis, traces
    res = run.result
    scale, t_label = time_axis(res.t)
    fig, axes = panels(len(names), f"{entry.name}: {run.conditions}")
    for ax, q in zip(axes, names):
        y, unit = q.scaled(res[q.series]) if q.unit else (res[q.series], res.unit(q.series))
        traces(ax, res.t * scale, {q.series: y}, f"{q.label} ({unit})", xlabel=t_label)
    save(fig, path)


def analogue_main(args) -> int:
    from pbc_bond.analogue import analogue
    from pbc_bond.spice import write_deck
    entry = catalog().get(args.model)
    values = model_values(entry, args)
    if args.netlist and args.to != "electrical":
        raise UsageError("analogue: --netlist needs --to electrical")
    if (args.spice or args.plot) and (args.model != "pbc_lossless" or args.to != "electrical"):
        raise UsageError("analogue: --spice/--plot compare pbc_lossless with its electrical analogue")
    t_end, options = float(values["t_end"]), {}
    if args.exact:
        g = analogue(entry.build(values), args.to, law="exact")
    elif args.model == "pbc_lossless" and args.to == "electrical":
        from . import analogue_comparison as ac
        from . import pbc_lossless as pl
        g = pl.electrical_analogue(values["geometry"])  # with the operating points the model documents
        t_end, options = ac.T_EXCHANGE, ac.SPICE_OPTIONS
    else:
        g = analogue(entry.build(values), args.to)
        if args.model in ("buck_boost", "cuk") and args.to == "electrical":
            from . import converters as cv
            options = cv.SPICE_OPTIONS
    print(f"{g.name}: {len(g.elements)} elements, {len(g.bonds)} bonds in domain '{args.to}'")
    validity = getattr(g, "validity", None)
    if validity is not None and (validity.linearisations or validity.conditions):
        print("where it holds:\n  " + validity.table().replace("\n", "\n  "))
    if args.netlist:
        path = write_deck(g, args.netlist, t_end=t_end, t_step=t_end / 2000, **options)
        print(f"deck written to {path} (0..{t_end:g} s; `ngspice -b {path}` writes its traces to "
              f"{path.with_suffix('.data').name})")
    if args.spice or args.plot:
        _lossless_comparison(args)
    return 0


def _lossless_comparison(args) -> None:
    from . import analogue_comparison as ac
    from . import boost_converter as bc
    cmp = ac.compare(spice=args.spice)
    rec = ac.reclaimed(cmp)
    print(f"first exchange cycle ({cmp.t[-1] * 1e3:.0f} ms): gas delivered to the supply "
          f"{rec['pneumatic_kg'] * 1e6:.3f} mg (PBC), {rec['analogue_kg'] * 1e6:.3f} mg (analogue)")
    for k, d in cmp.deviation_pct.items():
        print(f"ngspice vs pbc-bond on the analogue, {k}: {d:.3f} % of range")
    if args.plot:
        ac.figure(cmp, bc.run("thesis"), args.plot)
        print(f"plot written to {args.plot}")


def draw_main(args) -> int:
    from pbc_bond.draw import draw
    entry = catalog().get(args.model)
    g = entry.build(model_values(entry, args))
    d = draw(g, layout=args.layout, params=args.params, title=f"{args.model} ({g.name})")
    d.save(args.out)
    print(f"{args.out}: {len(g.elements)} elements, {len(g.bonds)} bonds, layout {d.layout}")
    return 0


def export_main(args) -> int:
    import fmpy
    from pbc_bond.fmi import export_fmu
    from pbc_bond.fmi.aliases import registry_aliases
    entry = catalog().get(args.model)
    values = model_values(entry, args)
    graph = entry.build(values)
    t_end = float(values["t_end"])
    tolerance = args.tolerance or entry.export.tolerance
    interval = args.output_interval or t_end / entry.export.intervals
    note = entry.export.importer_note
    known = registry_aliases(entry, values, graph)
    ports = [p.strip() for p in args.ports.split(",") if p.strip()] if args.ports else []
    if args.ports is not None and not ports:
        raise UsageError("--ports needs at least one exposed port or source element name (e.g. --ports supply)")
    path = export_fmu(graph, args.fmu, t_end=t_end, tolerance=tolerance, name=entry.name, output_interval=interval,
                      fmi_version=args.fmi, note=note, aliases=known.aliases, ports=ports, structure=known.structure)
    md = fmpy.read_model_description(str(path))
    n_par = sum(v.causality == "parameter" for v in md.modelVariables)
    n_out = sum(v.causality == "output" for v in md.modelVariables)
    if note:
        print(f"{path}: {note}")
    print(f"{path}: FMI {md.fmiVersion} Model Exchange, {len(md.derivatives)} states, {n_par} tunable parameters, "
          f"{n_out} outputs (the CSV columns of `pbc-bond run {entry.name} --csv F --all-series`), {md.numberOfEventIndicators} "
          f"event indicators, default experiment 0..{t_end:g} s at rtol {float(md.defaultExperiment.tolerance):g}")
    inputs = [f"{v.name} [{v.unit}]" for v in md.modelVariables if v.causality == "input"]
    if inputs:
        print(f"inputs (the ports' imposed values): {', '.join(inputs)}")
    tunable = {v.name for v in md.modelVariables if v.causality == "parameter"}
    print(f"tunable as `pbc-bond params {entry.name}` names them: "
          f"{', '.join(a.name for a in known.aliases if a.name in tunable)}")
    if known.structure:
        print(f"built with {', '.join(f'{k}={v}' for k, v in known.structure.items())} (options select the "
              "equations: recorded in the FMU's description, not FMU variables)")
    for a in known.aliases:
        if a.stop:
            print(f"{a.name}: the default experiment's stop time; the FMU requests termination there when an "
                  "importer integrates past it")
        elif not a.targets:
            print(f"tunable but inert in this structure: {a.name} ({a.doc.rsplit('; ', 1)[-1]})")
    for name, why in known.fixed.items():
        print(f"fixed at its exported value: {name} ({why})")
    if inputs:
        print(f"run it: fmpy.simulate_fmu({str(path)!r}, input=SIGNALS)  (SIGNALS: a structured array of time and "
              "the inputs; for FMPy's Model-Exchange driver held piecewise constant: "
              "pbc_bond.fmi.signals.held_input(t, {input: samples}, intervals))")
    elif not note:
        print(f"run it: fmpy.simulate_fmu({str(path)!r})  (the default experiment is what it needs)")
    return 0
