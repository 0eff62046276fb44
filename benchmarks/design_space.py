"""Reliability over a random design space: integrator failures, ledger and mass closure.

    python benchmarks/design_space.py [--points 300] [--converter-points 15] [--seed 0]
                                      [--json] [--out figures.json]

Families (figures in docs/reliability.md):

* the prototype (dynamic check valve) at the 12 Table 3-3 rows (supply, L2), point ``i`` on
  row ``i mod 12``, with ``b`` in [0, 0.5] N s/m, ``A_leak`` in [0.05, 3] mm^2, ``A_inlet`` in
  [2, 7] mm^2, ``A_cv_max`` in [0.5, 11.8] mm^2, ``A_sol`` in [6, 17] mm^2 (uniform), one event
  of 0.4 s at rtol = atol = 1e-7 with ``n_out=9``: the tolerances a sweep would use;
* the lossless PBC of Chapter II with ``L2``, ``A_vent``, ``A_check`` scaled by [0.7, 1.3];
* the buck-boost and Cuk converters at duty in [0.2, 0.8] and load in [5, 20] ohm, the boost
  (``steady`` set) at duty in [0.05, 0.5] and load in [0.5, 2] ohm.

Per family: failures (with the point and the first line of the message), the largest
:attr:`~pbc_bond.result.Ledger.relative_closure`, the largest mass closure of the pneumatic
models (``max_t |sum m_volumes(t) - sum m_volumes(0) - sum m_delivered(t)| / sum m_volumes(0)``:
the gas in the volumes against what the pressure sources delivered), and how many points
booked a negative dissipation larger than the ledger's closure error (a non-passive element;
a quadrature of a non-negative loss can end at -1e-15 J from round-off).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Callable

import numpy as np

from pbc_bond.errors import BondGraphError
from pbc_bond.io import check_output_path, write_json
from pbc_bond.models import boost_converter as bc
from pbc_bond.models import converters as cv
from pbc_bond.models import pbc_lossless as pl
from pbc_bond.models import pbc_prototype as pp
from pbc_bond.models.thesis_data import table_3_3
from pbc_bond.units import psig_to_pa

MM2 = 1e-6
PROTOTYPE_RANGES = {"b": (0.0, 0.5), "A_leak": (0.05 * MM2, 3 * MM2), "A_inlet": (2 * MM2, 7 * MM2),
                    "A_cv_max": (0.5 * MM2, 11.8 * MM2), "A_sol": (6 * MM2, 17 * MM2)}
SWEEP_RTOL = 1e-7
BOOST_DUTY, BOOST_LOAD = (0.05, 0.5), (0.5, 2.0)  # about the steady set's 0.1 and 1 ohm


def mass_closure(result) -> float:
    """Gas-mass closure of a pneumatic result, relative to the gas initially in its volumes."""
    g = result.graph
    vols = [n for n, e in g.elements.items() if e.kind == "gas volume"]
    srcs = [n for n, e in g.elements.items() if e.kind == "pressure source"]
    m = sum(result[f"{n}.m"] for n in vols)
    delivered = sum(result[f"{n}.m_delivered"] for n in srcs) if srcs else 0.0
    return float(np.max(np.abs(m - m[0] - delivered)) / m[0])


def _uniform(rng, lo_hi):
    return float(rng.uniform(*lo_hi))


def prototype_points(n: int, rng) -> list[dict]:
    rows = table_3_3()
    out = []
    for i in range(n):
        row = rows[i % len(rows)]
        out.append({"supply_psig": row.supply_psig, "L2": row.L2_mm * 1e-3,
                    **{k: _uniform(rng, r) for k, r in PROTOTYPE_RANGES.items()}})
    return out


def run_prototype(pt: dict):
    extra = {k: pt[k] for k in ("A_leak", "A_inlet", "A_cv_max", "A_sol")}
    ev = pp.run_event(psig_to_pa(pt["supply_psig"]), pt["L2"], b=pt["b"], extra=extra, n_out=9,
                      rtol=SWEEP_RTOL)
    return ev.result


def lossless_points(n: int, rng) -> list[dict]:
    return [{k: pl.value(k) * _uniform(rng, (0.7, 1.3)) for k in ("L2", "A_vent", "A_check")} for _ in range(n)]


def run_lossless(pt: dict):
    return pl.run(pt, rtol=SWEEP_RTOL).result


def converter_points(n: int, rng, duty=(0.2, 0.8), load=(5.0, 20.0)) -> list[dict]:
    return [{"duty": _uniform(rng, duty), "R": _uniform(rng, load)} for _ in range(n)]


def run_boost(pt: dict):
    return bc.run("steady", duty=pt["duty"], R_load=pt["R"]).result


def run_inverting(name: str) -> Callable[[dict], object]:
    return lambda pt: cv.steady_output(name, duty=pt["duty"], R=pt["R"])["result"]


def sweep(name: str, points: list[dict], run: Callable[[dict], object], pneumatic: bool,
          progress: bool) -> dict:
    """Run every point; failures are caught and reported with the point."""
    t0 = time.perf_counter()
    failures, closures, masses, negative = [], [], [], 0
    for i, pt in enumerate(points):
        try:
            res = run(pt)
        except (BondGraphError, RuntimeError) as exc:
            failures.append({"point": pt, "error": type(exc).__name__, "message": str(exc)[:600]})
            if progress:
                print(f"  {name} {i}: FAILED {str(exc)[:200]}", file=sys.stderr, flush=True)
            continue
        led = res.ledger()
        closures.append(led.relative_closure)
        # below minus the ledger's own integration error: a non-passive law, not a quadrature's noise
        negative += min(led.dissipated.values(), default=0.0) < -abs(led.closure)
        if pneumatic:
            masses.append(mass_closure(res))
    return {"family": name, "points": len(points), "failures": len(failures),
            "max_ledger_closure": max(closures, default=float("nan")),
            "max_mass_closure": max(masses, default=None) if pneumatic else None,
            "negative_dissipation_points": int(negative), "wall_s": time.perf_counter() - t0,
            "failed_points": failures}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--points", type=int, default=300, help="prototype points (over the 12 Table 3-3 rows)")
    ap.add_argument("--lossless-points", type=int, default=20, help="lossless PBC points")
    ap.add_argument("--converter-points", type=int, default=15, help="points per electrical converter")
    ap.add_argument("--seed", type=int, default=0, help="random seed of the design points")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    ap.add_argument("--out", help="also write the figures (with every failed point) to this JSON file")
    a = ap.parse_args(argv)
    if min(a.points, a.lossless_points, a.converter_points) < 0:
        ap.error("point counts must be >= 0")
    out_path = check_output_path(a.out, (".json",), what="--out") if a.out else None
    rng = np.random.default_rng(a.seed)
    families = [("prototype", prototype_points(a.points, rng), run_prototype, True),
                ("pbc_lossless", lossless_points(a.lossless_points, rng), run_lossless, True),
                ("boost", converter_points(a.converter_points, rng, BOOST_DUTY, BOOST_LOAD), run_boost, False),
                ("buck_boost", converter_points(a.converter_points, rng), run_inverting("buck_boost"), False),
                ("cuk", converter_points(a.converter_points, rng), run_inverting("cuk"), False)]
    report = {"seed": a.seed, "rtol_pneumatic": SWEEP_RTOL,
              "families": [sweep(n, pts, run, pn, not a.json) for n, pts, run, pn in families]}
    if out_path is not None:
        write_json(out_path, report, what="--out")
    if a.json:
        print(json.dumps(report, indent=2))
    else:
        print(f"{'family':<14}{'points':>7}{'failed':>7}{'max ledger closure':>20}{'max mass closure':>18}"
              f"{'neg. diss.':>11}{'wall s':>8}")
        for f in report["families"]:
            mass = "-" if f["max_mass_closure"] is None else f"{f['max_mass_closure']:.2e}"
            print(f"{f['family']:<14}{f['points']:>7}{f['failures']:>7}{f['max_ledger_closure']:>20.2e}"
                  f"{mass:>18}{f['negative_dissipation_points']:>11}{f['wall_s']:>8.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
