"""Command-line entry points of the prototype: ``table33`` and ``simulate``."""
from __future__ import annotations

import json
import sys


from pbc_bond.cli import UsageError, output_option
from pbc_bond.io import FIGURE_SUFFIXES, provenance
from pbc_bond.units import pa_to_psig, psig_to_pa

from . import pbc_prototype as pp
from . import bound, table33


def register_cli(sub) -> None:
    t = sub.add_parser("table33", help="reproduce Table 3-3 and Fig 3-13 of the thesis")
    t.add_argument("--b", type=float, default=0.26, help="ball damping, N s/m (default 0.26)")
    output_option(t, "--plot", FIGURE_SUFFIXES, "Fig 3-13 style plot file", default="table33.png")
    t.add_argument("--supply", choices=table33.SUPPLY, default="nominal",
                   help="nominal 80/70 psig (default), or per-row: the pressure each thesis Sim row used, "
                        "implied by its E and eta columns (eq 32, 34)")
    t.add_argument("--calibrated", default=None, metavar="FILE",
                   help="the calibrated parameter file shown beside the printed model (default "
                        "models/parameters/pbc_prototype_calibrated.toml, written by `pbc-bond calibrate`)")
    t.add_argument("--json", action="store_true", help="print one JSON object")
    t.add_argument("--quiet", action="store_true", help="no progress on stderr")
    t.set_defaults(func=table33.main)

    e = sub.add_parser("bound", help="the ball's energy at sealing vs the least each Table 3-3 row needs "
                       "(no leak, perfect check valve)")
    e.add_argument("--b", type=float, default=None,
                   help="ball damping for the damper's lower limit, N s/m (default: the parameter file's)")
    e.add_argument("--json", action="store_true", help="print one JSON object")
    e.set_defaults(func=bound.main)

    s = sub.add_parser("simulate", help="simulate reclamation events of the prototype")
    s.add_argument("--supply-psig", type=float, default=80.0, help="supply pressure, psig")
    s.add_argument("--L2", type=float, default=91.4, help="vent-to-top length, mm")
    s.add_argument("--b", type=float, default=0.26, help="ball damping, N s/m")
    s.add_argument("--actuations", type=int, default=1, help="consecutive events, tank not reset (1 to 100)")
    output_option(s, "--plot", FIGURE_SUFFIXES, "pressure-trace plot file (Fig 3-5/3-6 style)")
    output_option(s, "--csv", (".csv",), "the events' trajectories one after the other (t [s] runs on; an "
                                         "'event' column numbers them)")
    s.add_argument("--json", action="store_true")
    s.add_argument("--quiet", action="store_true")
    s.set_defaults(func=simulate_main)


def simulate_main(args) -> int:
    if not 1 <= args.actuations <= 100:
        raise UsageError(f"--actuations {args.actuations}: give 1 to 100 consecutive events")
    supply = psig_to_pa(args.supply_psig)
    events = []
    p_tank = supply
    for k in range(args.actuations):
        ev = pp.run_event(supply, args.L2 * 1e-3, args.b, p_tank0=p_tank)
        p_tank = float(ev.result["tank.p"][-1])
        events.append(ev)
        if not (args.quiet or args.json) and args.actuations > 1:
            print(f"  actuation {k + 1}/{args.actuations}: dP = {ev.dP_tank / 1e3:.3f} kPa", file=sys.stderr)
    out = {
        "supply_psig": args.supply_psig, "L2_mm": args.L2, "b": args.b,
        "events": [{
            "dP_kPa": e.dP_tank / 1e3, "E_reclaimed_J": e.E_reclaimed, "H_check_valve_J": e.H_check_valve,
            "E_exhaust_J": e.E_exhaust, "eta_pct": 100 * e.efficiency,
            "tank_start_kPa": float(e.result["tank.p"][0]) / 1e3, "tank_end_kPa": float(e.result["tank.p"][-1]) / 1e3,
            "ledger": {"supplied": e.ledger.supplied, "stored_change": e.ledger.stored,
                       "dissipated": e.ledger.dissipated, "closure_J": e.ledger.closure,
                       "relative_closure": e.ledger.relative_closure},
        } for e in events],
    }
    out["provenance"] = provenance("pbc_prototype", {"actuations": args.actuations},
                                   {"p_supply": supply, "L2": args.L2 * 1e-3, "b": args.b})
    if args.plot:
        plot_traces(events, args.plot)
    if args.csv:
        _events_csv(events, args.csv, out["provenance"])
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"PBC prototype, supply {args.supply_psig} psig, L2 = {args.L2} mm, b = {args.b} N s/m")
    for i, e in enumerate(out["events"]):
        print(f"event {i + 1}: tank {e['tank_start_kPa']:.3f} -> {e['tank_end_kPa']:.3f} kPa, "
              f"dP = {e['dP_kPa']:.3f} kPa, E (eq 29) = {e['E_reclaimed_J']:.3f} J, "
              f"H through check valve = {e['H_check_valve_J']:.3f} J, E_exhaust (eq 32) = {e['E_exhaust_J']:.2f} J, "
              f"eta (eq 34) = {e['eta_pct']:.3f} %")
    print(events[-1].ledger.table())
    for flag, path in (("plot", args.plot), ("csv", args.csv)):
        if path:
            print(f"{flag} written to {path}")
    return 0


def _events_csv(events, path: str, prov: dict) -> None:
    """The events' series one after the other (time runs on), with an ``event`` column."""
    import numpy as np
    from pbc_bond.io import write_text
    first = events[0].result
    names = list(first.names)
    lines = ["# provenance: " + json.dumps(prov, separators=(",", ":")),
             ",".join(["t [s]", "event [1]"] + [first.column_header(n) for n in names])]
    offset = 0.0
    for k, e in enumerate(events, 1):
        r = e.result
        cols = np.column_stack([r.t + offset, np.full(len(r.t), k)] + [np.asarray(r[n], float) for n in names])
        lines += [",".join(repr(float(v)) for v in row) for row in cols]
        offset += float(r.t[-1])
    write_text(path, "\n".join(lines) + "\n", what="--csv")


def plot_traces(events, path: str | None = None, title: str = "simulated exhaust and tank pressure"):
    """Exhaust pressure below the ball and tank pressure (Fig 3-5..3-10 style), kPa with psig.

    Returns the figure if ``path`` is None, else saves it and returns the path.
    """
    from pbc_bond.plotting import panels, psig_twin, save

    fig, (a1, a2) = panels(2, title, height=3.0)
    for i, e in enumerate(events):
        r = e.result
        lab = f"event {i + 1}" if len(events) > 1 else "pbc-bond"
        a1.plot(r.t, r["cell.V1.p"] * 1e-3, lw=1, label=lab)
        a2.plot(r.t, r["tank.p"] * 1e-3, lw=1, label=lab)
    a1.set_ylabel("exhaust pressure below ball (kPa abs)")
    a2.set_ylabel("tank pressure (kPa abs)")
    a2.set_xlabel("time (s)")
    for a in (a1, a2):
        a.grid(True, alpha=0.4)
        psig_twin(a)
    a1.legend(fontsize=8)
    return fig if path is None else save(fig, path)
