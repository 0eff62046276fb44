"""Reproduce the thesis's Table 3-3 and Fig 3-13 with the prototype bond graph.

Error definition as in the thesis: ``(Exp - Sim) / Sim`` with Sim our model's value.  Where
our Sim is below the tank sensor's resolution (0.01 psi = 68.9 Pa, ``SENSOR_RESOLUTION_PA``)
that ratio is not meaningful (it reaches 1e11 %); such rows are marked, and every row also
carries ``|Exp - Sim| / Exp``, which stays finite.

Supply pressure: ``"nominal"`` (80 or 70 psig, as Table 3-3 is labelled) or ``"per-row"``,
the pressure each Sim row actually used, implied by its E and eta columns: eta = E_rec/E_exh
(eq 34) gives E_exh = E / eta, and eq 32 with the model's exhaust volume gives the supply
pressure (:func:`implied_supply_pa`).
"""
from __future__ import annotations

import json
import sys
from dataclasses import dataclass

import numpy as np

from pbc_bond.units import pa_to_psig, psig_to_pa

from . import pbc_prototype as pp
from .thesis_data import Table33Row, exp_trials_80psig, table_3_3


#: the tank sensor's resolution, 0.01 psi (the measured rises are quantised in these steps)
SENSOR_RESOLUTION_PA = 68.9476
SUPPLY = ("nominal", "per-row")


def implied_supply_pa(row: Table33Row, options: pp.PrototypeOptions = pp.PrototypeOptions()) -> float:
    """The supply pressure (Pa abs) a Sim row used: eq 32 solved for p with E_exh = E_sim / eta_sim.

    Bisection on the monotone eq 32 with the model's exhaust volume; the Exp columns give the
    same pressure to 0.03 psi.
    """
    meta = pp.model(options).graph.meta
    E_exh = row.E_sim_J / (row.eta_sim_pct / 100)
    f = lambda p: pp.exhaust_energy(p, meta["V_exhaust"], meta["P_atm"], meta["gamma"]) - E_exh
    lo, hi = meta["P_atm"] * 1.0001, 5e6
    if not f(lo) < 0 < f(hi):
        raise ValueError(f"implied_supply_pa: row {row.supply_psig:.0f} psig, L2 = {row.L2_mm} mm: E/eta = "
                         f"{E_exh:.4g} J is outside eq 32's range for a supply up to 5 MPa")
    while hi - lo > 1e-3:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if f(mid) < 0 else (lo, mid)
    return 0.5 * (lo + hi)


def row_supply_pa(row: Table33Row, supply: str = "nominal",
                  options: pp.PrototypeOptions = pp.PrototypeOptions()) -> float:
    """The supply pressure (Pa abs) a row is simulated at: nominal, or implied by the thesis's columns."""
    if supply not in SUPPLY:
        raise ValueError(f"supply must be one of {SUPPLY}, not {supply!r}")
    return psig_to_pa(row.supply_psig) if supply == "nominal" else implied_supply_pa(row, options)


def thesis_error(exp: float, sim: float) -> float | None:
    """The thesis's error (Exp - Sim)/Sim in %, or None where Sim is below the sensor's resolution."""
    return 100 * (exp - sim) / sim if abs(sim) * 1e3 >= SENSOR_RESOLUTION_PA else None


@dataclass
class RowResult:
    row: Table33Row
    dP_kPa: float
    E_J: float
    eta_pct: float
    ledger_closure: float
    supply_pa: float = 0.0

    def as_dict(self) -> dict:
        err = thesis_error(self.row.dP_exp_kPa, self.dP_kPa)
        return {
            "supply_psig": self.row.supply_psig, "L2_mm": self.row.L2_mm,
            "supply_psig_used": pa_to_psig(self.supply_pa),
            "dP_kPa": self.dP_kPa, "E_J": self.E_J, "eta_pct": self.eta_pct,
            "thesis_sim_kPa": self.row.dP_sim_kPa, "exp_kPa": self.row.dP_exp_kPa,
            "err_pct": err, "err_meaningful": err is not None,
            "abs_err_rel_exp_pct": 100 * abs(self.row.dP_exp_kPa - self.dP_kPa) / self.row.dP_exp_kPa,
            "ledger_relative_closure": self.ledger_closure,
        }


def run_table(b: float = 0.26, options: pp.PrototypeOptions = pp.PrototypeOptions(),
              quiet: bool = True, extra: dict | None = None, supply: str = "nominal") -> list[RowResult]:
    """Simulate all 12 rows (one reclamation event from rest each), at ``supply`` (see module doc)."""
    out = []
    rows = table_3_3()
    for i, row in enumerate(rows):
        p = row_supply_pa(row, supply, options)
        ev = pp.run_event(p, row.L2_mm * 1e-3, b, options=options, extra=extra)
        out.append(RowResult(row, ev.dP_tank / 1e3, ev.E_reclaimed, 100 * ev.efficiency,
                             ev.ledger.relative_closure, p))
        if not quiet:
            print(f"  [{i + 1:2d}/{len(rows)}] {row.supply_psig:.0f} psig, L2 = {row.L2_mm:5.1f} mm: "
                  f"dP = {ev.dP_tank / 1e3:.3f} kPa", file=sys.stderr, flush=True)
    return out


def _mean_abs(values) -> float:
    return float(np.mean(np.abs(values))) if len(values) else float("nan")


def summary(results: list[RowResult], b: float, supply: str = "nominal") -> dict:
    """The JSON object of ``pbc-bond table33 --json``."""
    def errs(sel, ref):
        return [100 * ref(r) for r in results if sel(r)]
    rec = lambda r: r.row.recommended
    every = lambda r: True
    exp_err = lambda r: (r.row.dP_exp_kPa - r.dP_kPa) / r.dP_kPa if r.dP_kPa != 0 else float("inf")
    dev = lambda r: (r.dP_kPa - r.row.dP_sim_kPa) / r.row.dP_sim_kPa
    rel_exp = lambda r: abs(r.row.dP_exp_kPa - r.dP_kPa) / r.row.dP_exp_kPa
    return {
        "rows": [r.as_dict() for r in results],
        "mean_abs_dev_vs_thesis_sim_pct": {"recommended": _mean_abs(errs(rec, dev)), "all": _mean_abs(errs(every, dev))},
        "mean_abs_err_vs_exp_pct": {"recommended": _mean_abs(errs(rec, exp_err)), "all": _mean_abs(errs(every, exp_err))},
        "mean_abs_err_rel_exp_pct": {"recommended": _mean_abs(errs(rec, rel_exp)), "all": _mean_abs(errs(every, rel_exp))},
        "rows_err_not_meaningful": sum(thesis_error(r.row.dP_exp_kPa, r.dP_kPa) is None for r in results),
        "b": b,
        "supply": supply,
    }


def format_table(results: list[RowResult], s: dict) -> str:
    """Table 3-3 as text: ours beside the thesis's simulated and measured values, per row."""
    lines = [
        f"Table 3-3 reproduced with the pbc-bond prototype graph (b = {s['b']} N s/m, supply {s['supply']})",
        f"{'supply':>7} {'L2':>6} | {'dP ours':>8} {'thesis':>7} {'exp':>6} | {'E ours':>7} {'thesis':>7} "
        f"{'exp':>6} | {'eta ours':>8} {'thesis':>7} {'exp':>6} | {'dev':>7} {'err':>7}",
        f"{'psig':>7} {'mm':>6} | {'kPa':>8} {'kPa':>7} {'kPa':>6} | {'J':>7} {'J':>7} {'J':>6} | "
        f"{'%':>8} {'%':>7} {'%':>6} | {'%':>7} {'%':>9} {'%':>7}",
    ]
    for r in results:
        w = r.row
        dev = 100 * (r.dP_kPa - w.dP_sim_kPa) / w.dP_sim_kPa
        err = thesis_error(w.dP_exp_kPa, r.dP_kPa)
        err_s = f"{err:9.2f}" if err is not None else f"{'n/m':>9}"
        rel = 100 * abs(w.dP_exp_kPa - r.dP_kPa) / w.dP_exp_kPa
        lines.append(
            f"{pa_to_psig(r.supply_pa) if s['supply'] == 'per-row' else w.supply_psig:7.{2 if s['supply'] == 'per-row' else 0}f} {w.L2_mm:6.1f} | {r.dP_kPa:8.3f} {w.dP_sim_kPa:7.3f} {w.dP_exp_kPa:6.3f} | "
            f"{r.E_J:7.3f} {w.E_sim_J:7.3f} {w.E_exp_J:6.3f} | {r.eta_pct:8.3f} {w.eta_sim_pct:7.3f} "
            f"{w.eta_exp_pct:6.3f} | {dev:7.2f} {err_s} {rel:7.2f}")
    d, e = s["mean_abs_dev_vs_thesis_sim_pct"], s["mean_abs_err_vs_exp_pct"]
    q = s["mean_abs_err_rel_exp_pct"]
    lines.append(f"mean |dev| from thesis Sim: recommended {d['recommended']:.2f} %, all {d['all']:.2f} %")
    lines.append(f"mean |err| vs Exp ((Exp-Sim)/Sim): recommended {e['recommended']:.2f} % "
                 f"(thesis 4.04 %), all {e['all']:.2f} % (thesis 12.05 %)")
    if s["rows_err_not_meaningful"]:
        lines.append(f"n/m: {s['rows_err_not_meaningful']} row(s) with our Sim below the sensor's resolution "
                     f"({SENSOR_RESOLUTION_PA:.1f} Pa), where (Exp-Sim)/Sim is not meaningful (the means above "
                     "still include them)")
    lines.append(f"mean |Exp-Sim|/Exp: recommended {q['recommended']:.2f} %, all {q['all']:.2f} %")
    return "\n".join(lines)


def calibrated_summary(data: dict, path) -> dict:
    """The ``calibrated`` object of ``table33 --json``: the calibrated model's rise per Table 3-3
    row as ``pbc-bond calibrate`` stored it (:mod:`pbc_bond.models.calibrated`; no refit), its
    thesis error, its leave-one-condition-out prediction and 95 % band, and the mean ``|err|``."""
    from .calibrated import estimate
    by_key = {(r["supply_psig"], r["L2_mm"]): r for r in data["validation"]["rows"]}
    rows = []
    for t in table_3_3():
        r = by_key.get((t.supply_psig, t.L2_mm))
        if r is None:
            raise ValueError(f"calibrated parameter file {path}: no row for {t.supply_psig:.0f} psig, "
                             f"L2 = {t.L2_mm} mm; rerun `pbc-bond calibrate`")
        rows.append({"supply_psig": t.supply_psig, "L2_mm": t.L2_mm, "recommended": t.recommended,
                     "exp_kPa": t.dP_exp_kPa, "dP_kPa": r["calibrated_kPa"],
                     "err_pct": thesis_error(t.dP_exp_kPa, r["calibrated_kPa"]), "band95_kPa": r["band95_kPa"],
                     "cv_kPa": r["cv_kPa"], "cv_err_pct": thesis_error(t.dP_exp_kPa, r["cv_kPa"])})

    def mean(key, sel):
        e = [x[key] for x in rows if sel(x)]
        return None if any(v is None for v in e) else _mean_abs(e)
    prov = data["provenance"]
    return {"file": str(path), "status": prov["status"], "success": prov["success"],
            "parameters": estimate(data), "options": data["options"], "rows": rows,
            "mean_abs_err_vs_exp_pct": {"recommended": mean("err_pct", lambda x: x["recommended"]),
                                        "all": mean("err_pct", lambda x: True)},
            "cv_mean_abs_err_pct": {"recommended": mean("cv_err_pct", lambda x: x["recommended"]),
                                    "all": mean("cv_err_pct", lambda x: True)},
            "holdout_70psig_mean_abs_err_pct": data["validation"]["holdout_70psig_pct"]}


def format_calibrated(c: dict) -> str:
    """The calibrated model's block of the text table."""
    fmt = lambda x: "n/m" if x is None else f"{x:.2f}"
    pars = ", ".join(f"{n} = {v:.4g}" for n, v in c["parameters"].items())
    lines = [f"Calibrated model ({c['file']}; {'' if c['success'] else 'NOT successful: '}{c['status']}):", f"  {pars}",
             f"{'supply':>7} {'L2':>6} | {'dP cal':>7} {'band95':>7} {'exp':>6} {'err':>7} | {'CV pred':>7} {'CV err':>7}"]
    for r in c["rows"]:
        band = "" if r["band95_kPa"] is None else f"{r['band95_kPa']:.3f}"
        lines.append(f"{r['supply_psig']:7.0f} {r['L2_mm']:6.1f} | {r['dP_kPa']:7.3f} {band:>7} {r['exp_kPa']:6.3f} "
                     f"{fmt(r['err_pct']):>7} | {r['cv_kPa']:7.3f} {fmt(r['cv_err_pct']):>7}")
    e, v = c["mean_abs_err_vs_exp_pct"], c["cv_mean_abs_err_pct"]
    lines.append(f"calibrated mean |err| vs Exp: recommended {fmt(e['recommended'])} %, all {fmt(e['all'])} %; "
                 f"leave-one-condition-out CV: recommended {fmt(v['recommended'])} %, all {fmt(v['all'])} %; "
                 f"70 psig hold-out {fmt(c['holdout_70psig_mean_abs_err_pct'])} %")
    return "\n".join(lines)


def plot(results: list[RowResult], path: str | None = None, calibrated: dict | None = None):
    """Fig 3-13: experimental means with min-max bars, the thesis's Sim, ours (80 psig); with
    ``calibrated`` (:func:`calibrated_summary`) also the calibrated model, its 95 % band and
    each row's leave-one-condition-out prediction.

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
            color="tab:blue", label="pbc-bond, printed parameters")
    if calibrated is not None:
        c80 = sorted({r["L2_mm"]: r for r in calibrated["rows"] if r["supply_psig"] == 80}.values(),
                     key=lambda r: r["L2_mm"])
        L = np.array([r["L2_mm"] for r in c80])
        y = np.array([r["dP_kPa"] for r in c80])
        ax.plot(L, y, "o-", color="tab:red", label="calibrated model")
        if all(r["band95_kPa"] is not None for r in c80):
            band = np.array([r["band95_kPa"] for r in c80])
            ax.fill_between(L, y - band, y + band, color="tab:red", alpha=0.2, label="calibrated, 95 % band")
        ax.plot(L, [r["cv_kPa"] for r in c80], "x", color="tab:red", ms=9, mew=2,
                label="calibrated, predicted without the row (CV)")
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
    """``pbc-bond table33``: run the table, print it (or JSON), plot Fig 3-13 if asked."""
    from pbc_bond.io import provenance
    from . import calibrated as cal_file
    supply = args.supply
    path = cal_file.DEFAULT_FILE if args.calibrated is None else args.calibrated
    cal = None
    if args.calibrated is not None or cal_file.DEFAULT_FILE.exists():
        try:
            cal = calibrated_summary(cal_file.load(path), path)
        except ValueError as exc:
            from pbc_bond.cli import UsageError
            raise UsageError(str(exc)) from None
    results = run_table(args.b, quiet=args.quiet or args.json, supply=supply)
    s = summary(results, args.b, supply)
    s["calibrated"] = cal
    if args.plot:
        plot(results, args.plot, cal)
    if args.json:
        s["provenance"] = provenance("pbc_prototype", {"table": "3-3", "supply": supply}, {"b": args.b})
        print(json.dumps(s, indent=2))
    else:
        print(format_table(results, s))
        print(format_calibrated(cal) if cal is not None else
              f"(no calibrated model: {path} does not exist; `pbc-bond calibrate` writes it)")
        if args.plot:
            print(f"plot written to {args.plot}")
    return 0
