"""``pbc-bond list-models`` and ``pbc-bond run MODEL [--param name=value ...] [--plot FILE] [--json]``."""
from __future__ import annotations

import json

import numpy as np


def _boost(params):
    from . import boost_converter as bc
    r = bc.run(str(params.pop("set", "thesis")), **params)
    return r.result, r.summary()


def _lossless(params):
    from . import pbc_lossless as pl
    r = pl.run(params or None)
    return r.result, {"E_exhaust_J": r.E_exhaust, "E_reclaimed_J": r.E_reclaimed, "efficiency_pct": r.efficiency_pct}


def _prototype(params):
    from . import pbc_prototype as pp
    from pbc_bond.units import psig_to_pa
    supply = psig_to_pa(params.pop("supply_psig", 80.0))
    options = pp.PrototypeOptions(body=str(params.pop("body", "ball")))
    ev = pp.run_event(supply, params.pop("L2", 0.09144), params.pop("b", 0.26), extra=params or None,
                      options=options)
    return ev.result, {"dP_kPa": ev.dP_tank / 1e3, "E_reclaimed_J": ev.E_reclaimed, "eta_pct": 100 * ev.efficiency}


def _vacuum(topology):
    def run(params):
        from . import pneumatic_converters as pc
        r = pc.run(topology=topology, **params)
        return r.result, r.summary()
    return run


def _hydraulic(name):
    def run(params):
        from . import pneumatic_converters as pc
        p_in = float(params.pop("p_in_gauge", 50e3))
        _, s = pc.hydraulic_analogue(name, p_in, **params)
        return s.pop("result"), s
    return run


def _converter(name):
    def run(params):
        from . import converters as cv
        s = cv.steady_output(name, **params)
        return s.pop("result"), {k: v for k, v in s.items() if k != "graph"}
    return run


MODELS = {
    "pbc_prototype": ("Chapter III prototype: one reclamation event (params supply_psig, L2 [m], b, A_leak, body=ball|slug ...)", _prototype),
    "pbc_lossless": ("Chapter II lossless PBC (params L1, L2, A_vent, A_check, p_exhaust, p_supply; SI)", _lossless),
    "boost": ("Chapter II electrical boost converter, thesis values (params: any of the set, SI)", _boost),
    "buck_boost": ("electrical buck-boost converter, PWM (params duty, period, L, C, R ...; SI)", _converter("buck_boost")),
    "cuk": ("electrical Cuk converter, PWM (params duty, period, L, C, C1, R ...; SI)", _converter("cuk")),
    "pneumatic_buck_boost": ("pneumatic buck-boost from the PBC's parts: draws a vacuum (params duty, period, V_load, A_use ...; SI)", _vacuum("buck_boost")),
    "pneumatic_cuk": ("pneumatic Cuk from the PBC's parts + a coupling piston: draws a vacuum (params d_piston, k_piston, V_load ...; SI)", _vacuum("cuk")),
    "buck_boost_volume_flow": ("buck-boost mapped to the volume-flow domain by analogue() (params p_in_gauge [Pa], duty ...)", _hydraulic("buck_boost")),
    "cuk_volume_flow": ("Cuk mapped to the volume-flow domain by analogue() (params p_in_gauge [Pa], duty ...)", _hydraulic("cuk")),
}


def _graph(name):
    if name == "boost":
        from . import boost_converter as bc
        return bc.build("thesis")
    if name in ("buck_boost", "cuk"):
        from . import converters as cv
        return cv.BUILDERS[name]()
    if name == "pbc_lossless":
        from . import pbc_lossless as pl
        return pl.build()
    if name in ("pneumatic_buck_boost", "pneumatic_cuk"):
        from . import pneumatic_converters as pc
        return pc.TOPOLOGIES[name[len("pneumatic_"):]]()
    if name.endswith("_volume_flow"):
        from pbc_bond.analogue import analogue
        from . import converters as cv
        return analogue(cv.BUILDERS[name[: -len("_volume_flow")]](), "volume_flow")
    from . import pbc_prototype as pp
    return pp.build()


def register_cli(sub) -> None:
    an = sub.add_parser("analogue", help="emit a model's analogue graph in another domain (and its netlist)")
    an.add_argument("model", choices=sorted(MODELS))
    an.add_argument("--to", default="electrical", help="target domain: electrical, mechanical_translation, volume_flow")
    an.add_argument("--netlist", default=None, help="write the SPICE netlist of the (electrical) analogue here")
    an.add_argument("--spice", action="store_true", help="pbc_lossless: run the analogue's netlist in ngspice too")
    an.add_argument("--plot", default=None, help="pbc_lossless: PBC vs analogue (and boost) in natural units")
    an.set_defaults(func=analogue_main)
    dr = sub.add_parser("draw", help="draw a model's bond graph (half-arrows, causal strokes): pbc-bond draw MODEL --out FILE.png")
    dr.add_argument("model", choices=sorted(MODELS))
    dr.add_argument("--out", required=True, help="image file to write (png, svg, pdf)")
    dr.add_argument("--layout", default="auto", choices=("auto", "graphviz", "networkx"))
    dr.add_argument("--params", type=int, default=2, help="parameter values shown per element")
    dr.set_defaults(func=draw_main)
    ls = sub.add_parser("list-models", help="list the assembled models")
    ls.set_defaults(func=list_main)
    r = sub.add_parser("run", help="run a model: pbc-bond run MODEL [--param name=value ...]")
    r.add_argument("model", choices=sorted(MODELS))
    r.add_argument("--param", action="append", default=[], help="name=value (SI), repeatable")
    r.add_argument("--plot", default=None, help="plot the model's states to this file")
    r.add_argument("--json", action="store_true")
    r.set_defaults(func=run_main)


def list_main(args) -> int:
    for name, (doc, _) in MODELS.items():
        print(f"{name:24s} {doc}")
    return 0


def run_main(args) -> int:
    params = {}
    for item in args.param:
        if "=" not in item:
            raise SystemExit(f"pbc-bond run: --param needs name=value, got {item!r}")
        k, v = item.split("=", 1)
        try:
            params[k] = float(v)
        except ValueError:
            params[k] = v
    res, summary = MODELS[args.model][1](params)
    if args.plot:
        from pbc_bond.plotting import panels, save, traces
        states = [n for n in res.names if n.endswith((".q", ".p", ".z", ".v"))][:6]
        fig, ax = panels(max(len(states), 1), f"pbc-bond run {args.model}")
        for a, n in zip(ax, states):
            traces(a, res.t, {n: res[n]}, n)
        save(fig, args.plot)
    if args.json:
        print(json.dumps({k: (float(v) if isinstance(v, (np.floating, float, int)) else v) for k, v in summary.items()},
                         indent=2))
    else:
        for k, v in summary.items():
            print(f"{k:32s} {v}")
    return 0


def analogue_main(args) -> int:
    from pbc_bond.analogue import analogue
    from pbc_bond.spice import netlist
    if args.model == "pbc_lossless" and args.to == "electrical":
        from . import pbc_lossless as pl
        g = pl.electrical_analogue()  # with the operating points the model documents
    else:
        g = analogue(_graph(args.model), args.to)
    print(f"{g.name}: {len(g.elements)} elements, {len(g.bonds)} bonds in domain '{args.to}'")
    if args.netlist:
        if args.to != "electrical":
            raise SystemExit("pbc-bond analogue: --netlist needs --to electrical")
        netlist(g).write(args.netlist)
        print(f"netlist written to {args.netlist}")
    if args.spice or args.plot:
        if args.model != "pbc_lossless" or args.to != "electrical":
            raise SystemExit("pbc-bond analogue: --spice/--plot compare pbc_lossless with its electrical analogue")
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
    return 0


def draw_main(args) -> int:
    from pbc_bond.draw import draw
    g = _graph(args.model)
    d = draw(g, layout=args.layout, params=args.params, title=f"{args.model} ({g.name})")
    d.save(args.out)
    print(f"{args.out}: {len(g.elements)} elements, {len(g.bonds)} bonds, layout {d.layout}")
    return 0
