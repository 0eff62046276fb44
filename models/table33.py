"""Reproduce the thesis's Table 3-3 and Fig 3-13 with the prototype bond graph.

Error definition as in the thesis: ``(Exp - Sim) / Sim`` with Sim our model's value.
"""
from __future__ import annotations

import json
import sys
from dataclasses import dataclass

import numpy as np

from pbc_bond.units import psig_to_pa

from . import pbc_prototype as pp
from .thesis_data import Table33Row, exp_trials_80psig, table_3_3


@dataclass
class RowResult:
    row: Table33Row
    dP_kPa: float
    E_J: float
    eta_pct: float
    ledger_closure: float

    def as_dict(self) -> dict:
        return {
            "supply_psig": self.row.supply_psig, "L2_mm": self.row.L2_mm,
            "dP_kPa": self.dP_kPa, "E_J": self.E_J, "eta_pct": self.eta_pct,
            "thesis_sim_kPa": self.row.dP_sim_kPa, "exp_kPa": self.row.dP_exp_kPa,
            "ledger_relative_closure": self.ledger_closure,
        }


def run_table(b: float = 0.26, options: pp.PrototypeOptions = pp.PrototypeOptions(),
              quiet: bool = True, extra: dict | None = None) -> list[RowResult]:
    """Simulate all 12 rows (one reclamation event from rest each)."""
    out = []
    rows = table_3_3()
    for i, row in enumerate(rows):
        ev = pp.run_event(psig_to_pa(row.supply_psig), row.L2_mm * 1e-3, b, options=options, extra=extra)
        out.append(RowResult(row, ev.dP_tank / 1e3, ev.E_reclaimed, 100 * ev.efficiency,
                             ev.ledger.relative_closure))
        if not quiet:
            print(f"  [{i + 1:2d}/{len(rows)}] {row.supply_psig:.0f} psig, L2 = {row.L2_mm:5.1f} mm: "
                  f"dP = {ev.dP_tank / 1e3:.3f} kPa", file=sys.stderr, flush=True)
    return out


def _mean_abs(values) -> float:
    return float(np.mean(np.abs(values))) if len(values) else float("nan")


def summary(results: list[RowResult], b: float) -> dict:
    """The JSON object of ``pbc-bond table33 --json``."""
    def errs(sel, ref):
        return [100 * ref(r) for r in results if sel(r)]
    rec = lambda r: r.row.recommended
    every = lambda r: True
    exp_err = lambda r: (r.row.dP_exp_kPa - r.dP_kPa) / r.dP_kPa if r.dP_kPa != 0 else float("inf")
    dev = lambda r: (r.dP_kPa - r.row.dP_sim_kPa) / r.row.dP_sim_kPa
    return {
        "rows": [r.as_dict() for r in results],
        "mean_abs_dev_vs_thesis_sim_pct": {"recommended": _mean_abs(errs(rec, dev)), "all": _mean_abs(errs(every, dev))},
        "mean_abs_err_vs_exp_pct": {"recommended": _mean_abs(errs(rec, exp_err)), "all": _mean_abs(errs(every, exp_err))},
        "b": b,
    }


def format_table(results: list[RowResult], s: dict) -> str:
    lines = [
        f"Table 3-3 reproduced with the pbc-bond prototype graph (b = {s['b']} N s/m)",
        f"{'supply':>7} {'L2':>6} | {'dP ours':>8} {'thesis':>7} {'exp':>6} | {'E ours':>7} {'thesis':>7} "
        f"{'exp':>6} | {'eta ours':>8} {'thesis':>7} {'exp':>6} | {'dev':>7} {'err':>7}",
        f"{'psig':>7} {'mm':>6} | {'kPa':>8} {'kPa':>7} {'kPa':>6} | {'J':>7} {'J':>7} {'J':>6} | "
        f"{'%':>8} {'%':>7} {'%':>6} | {'%':>7} {'%':>7}",
    ]
    for r in results:
        w = r.row
        dev = 100 * (r.dP_kPa - w.dP_sim_kPa) / w.dP_sim_kPa
        err = 100 * (w.dP_exp_kPa - r.dP_kPa) / r.dP_kPa if r.dP_kPa else float("inf")
        lines.append(
            f"{w.supply_psig:7.0f} {w.L2_mm:6.1f} | {r.dP_kPa:8.3f} {w.dP_sim_kPa:7.3f} {w.dP_exp_kPa:6.3f} | "
            f"{r.E_J:7.3f} {w.E_sim_J:7.3f} {w.E_exp_J:6.3f} | {r.eta_pct:8.3f} {w.eta_sim_pct:7.3f} "
            f"{w.eta_exp_pct:6.3f} | {dev:7.2f} {err:7.2f}")
    d, e = s["mean_abs_dev_vs_thesis_sim_pct"], s["mean_abs_err_vs_exp_pct"]
    lines.append(f"mean |dev| from thesis Sim: recommended {d['recommended']:.2f} %, all {d['all']:.2f} %")
    lines.append(f"mean |err| vs Exp ((Exp-Sim)/Sim): recommended {e['recommended']:.2f} % "
                 f"(thesis 4.04 %), all {e['all']:.2f} % (thesis 12.05 %)")
    return "\n".join(lines)


def plot(results: list[RowResult], path: str | None = None):
    """Fig 3-13: experimental means with min-max bars, the thesis's Sim, ours (80 psig).

    Returns the figure if ``path`` is None, else saves it and returns the path.
    """
    from pbc_bond.plotting import pyplot, save
    plt = pyplot()

    trials = exp_trials_80psig()
    fig, ax = plt.subplots(figsize=(8, 5))
    first = True
    for L2, vals in sorted(trials.items()):
        v = np.array(vals)
        ax.errorbar(L2, v.mean(), yerr=[[v.mean() - v.min()], [v.max() - v.mean()]], fmt="ok", capsize=4,
                    label="experimental mean, min-max" if first else None)
        first = False
    r80 = [r for r in results if r.row.supply_psig == 80]
    ax.plot([r.row.L2_mm for r in r80], [r.row.dP_sim_kPa for r in r80], "dk", mfc="none", ms=8,
            label="thesis simulation")
    order = np.argsort([r.row.L2_mm for r in r80])
    ax.plot(np.array([r.row.L2_mm for r in r80])[order], np.array([r.dP_kPa for r in r80])[order], "s-",
            color="tab:blue", label="pbc-bond")
    ax.set_xlabel("L2 (mm)")
    ax.set_ylabel("tank pressure rise per event (kPa)")
    ax.set_title("Fig 3-13: pressure change during a PBC reclamation event, 653 kPa (80 psig) supply")
    ax.grid(True)
    ax.set_xlim(45, 150)
    ax.set_ylim(bottom=0)
    ax2 = ax.twinx()
    V_tank = pp.model().graph.meta["V_tank"]
    lo, hi = ax.get_ylim()
    ax2.set_ylim(lo * 1e3 * V_tank / 0.4, hi * 1e3 * V_tank / 0.4)
    ax2.set_ylabel("energy reclaimed, eq 29 (J)")
    ax.legend(loc="lower center")
    return fig if path is None else save(fig, path)


def main(args) -> int:
    results = run_table(args.b, quiet=args.quiet or args.json)
    s = summary(results, args.b)
    if args.plot:
        plot(results, args.plot)
    if args.json:
        print(json.dumps(s, indent=2))
    else:
        print(format_table(results, s))
        if args.plot:
            print(f"plot written to {args.plot}")
    return 0
