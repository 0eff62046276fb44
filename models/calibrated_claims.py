"""What the calibrated prototype says about the thesis's claims and the design, with uncertainty.

Read from the calibrated parameter file (:mod:`pbc_bond.models.calibrated`, no refit):

* **damping** -- the thesis's "removing the effects of viscous damping would nearly double the
  amount of energy reclaimed" (IV): the energy reclaimed in one event (eq 29, ``dP V_tank /
  (gamma - 1)``) at 80 psig and each measured L2 with the ball's damping ``b`` as calibrated and
  with ``b = 0``, and their ratio;
* **best L2** -- the vent-to-top length that reclaims most at 80 psig (a grid over the bounds of
  Table 3-3's lengths, refined by a parabola through the best three);
* **best check-valve area** -- the ``A_cv_max`` that reclaims most at 80 psig and L2 = 91.4 mm
  (the same reading over 1 mm^2 .. the seat's cross-section).

Uncertainty: each quantity is also computed with every leave-one-condition-out fold's estimate
(the file's ``fold_estimate``: the model refitted without that condition), and reported with the
jackknife standard error ``sqrt((n-1)/n sum (q_i - q_mean)^2)`` over the ``n`` folds.  This
is the variation that the data's conditions cause in the calibration, not the trial noise.
All simulations run through the catalogued ``pbc_prototype`` model's sweep (:func:`pbc_bond.studies.evaluate_points`,
``--workers`` processes).
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from pbc_bond.registry import catalog
from pbc_bond.studies import evaluate_points
from pbc_bond.units import psig_to_pa

from . import calibrated

__all__ = ["claims", "jackknife_se"]
L2_GRID_MM = tuple(np.round(np.arange(45.0, 150.01, 7.5), 2))
A_CV_GRID_MM2 = (1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.5, 8.0, 10.0, 11.82)
SUPPLY_PSIG = 80.0
A_CV_L2_MM = 91.44


def jackknife_se(values: Sequence[float]) -> float | None:
    """The jackknife standard error of a statistic from its leave-one-out values (None if any is not finite)."""
    v = np.asarray(values, float)
    if v.size < 2 or not np.all(np.isfinite(v)):
        return None
    return float(math.sqrt((v.size - 1) / v.size * np.sum((v - v.mean()) ** 2)))


def _argmax_parabola(x: np.ndarray, y: np.ndarray) -> float:
    """The maximiser of ``y(x)`` on the grid, refined by the parabola through it and its neighbours."""
    k = int(np.nanargmax(y))
    if 0 < k < len(x) - 1:
        (x0, x1, x2), (y0, y1, y2) = x[k - 1:k + 2], y[k - 1:k + 2]
        den = (x0 - x1) * (x0 - x2) * (x1 - x2)
        a = (x2 * (y1 - y0) + x1 * (y0 - y2) + x0 * (y2 - y1)) / den
        b = (x2 ** 2 * (y0 - y1) + x1 ** 2 * (y2 - y0) + x0 ** 2 * (y1 - y2)) / den
        if a < 0:
            return float(np.clip(-b / (2 * a), x0, x2))
    return float(x[k])


def claims(path=calibrated.DEFAULT_FILE, workers: int = 1, quiet: bool = True,
           l2_grid_mm: Sequence[float] = L2_GRID_MM, a_cv_grid_mm2: Sequence[float] = A_CV_GRID_MM2,
           damping_l2_mm: Sequence[float] | None = None) -> dict:
    """The three readings of the module docstring for the file at ``path``; a JSON-ready dict.

    ``damping_l2_mm``: the lengths of the damping reading (default: the file's 80 psig rows)."""
    data = calibrated.load(path)
    opts = dict(data["options"])
    sets = [calibrated.estimate(data)] + [dict(r["fold_estimate"]) for r in data["validation"].get("rows", [])
                                          if r.get("fold_estimate")]
    if len(sets) < 3:
        from pbc_bond.errors import ParameterError
        raise ParameterError(f"calibrated parameter file {path}: no fold estimates in [[validation.rows]]; "
                             "rerun `pbc-bond calibrate` (it writes them)")
    entry = catalog().get("pbc_prototype")
    p80 = psig_to_pa(SUPPLY_PSIG)
    L2_measured = sorted({r["L2_mm"] for r in data["validation"]["rows"] if r["supply_psig"] == SUPPLY_PSIG}) \
        if damping_l2_mm is None else [float(x) for x in damping_l2_mm]
    l2_grid, a_grid = tuple(float(x) for x in l2_grid_mm), tuple(float(x) for x in a_cv_grid_mm2)
    points, tags = [], []
    for s, est in enumerate(sets):
        base = {**opts, **{k: float(v) for k, v in est.items()}, "p_supply": p80, "p_tank0": p80}
        for L2 in L2_measured:
            for b in (base.get("b"), 0.0):
                pt = dict(base, L2=L2 * 1e-3)
                if b is not None:
                    pt["b"] = b
                points.append(pt)
                tags.append(("damping", s, L2, b))
        for L2 in l2_grid:
            points.append(dict(base, L2=L2 * 1e-3))
            tags.append(("L2", s, L2, None))
        for a in a_grid:
            points.append(dict(base, L2=A_CV_L2_MM * 1e-3, A_cv_max=a * 1e-6))
            tags.append(("A_cv", s, a, None))
    res = evaluate_points(entry, points, workers=workers, quiet=quiet, label="claims")
    E = res.outputs["E_reclaimed_J"]
    per: dict[tuple, float] = {t: float(e) for t, e in zip(tags, E)}
    n = len(sets)
    damping, best_L2, best_A = [], [], []
    for s in range(n):
        b_cal = sets[s].get("b")
        rat = [per[("damping", s, L2, 0.0)] / per[("damping", s, L2, b_cal)] for L2 in L2_measured]
        damping.append(rat)
        yL = np.array([per[("L2", s, L2, None)] for L2 in l2_grid])
        best_L2.append((_argmax_parabola(np.array(l2_grid), yL), float(np.nanmax(yL))))
        yA = np.array([per[("A_cv", s, a, None)] for a in a_grid])
        best_A.append((_argmax_parabola(np.array(a_grid), yA), float(np.nanmax(yA))))
    damping = np.array(damping)
    folds = slice(1, n)
    out = {
        "file": str(path), "supply_psig": SUPPLY_PSIG, "folds": n - 1, "failed_points": len(res.failed),
        "damping": {
            "claim": "removing the effects of viscous damping would nearly double the amount of energy reclaimed",
            "b_calibrated": sets[0].get("b"),
            "rows": [{"L2_mm": L2, "E_calibrated_J": per[("damping", 0, L2, sets[0].get("b"))],
                      "E_no_damping_J": per[("damping", 0, L2, 0.0)], "ratio": float(damping[0, i]),
                      "ratio_jackknife_se": jackknife_se(damping[folds, i])}
                     for i, L2 in enumerate(L2_measured)],
            "mean_ratio": float(np.mean(damping[0])),
            "mean_ratio_jackknife_se": jackknife_se(np.mean(damping[folds], axis=1)),
        },
        "best_L2": {"L2_mm": best_L2[0][0], "L2_mm_jackknife_se": jackknife_se([x for x, _ in best_L2[folds]]),
                    "E_reclaimed_J": best_L2[0][1],
                    "grid_mm": list(l2_grid),
                    "E_grid_J": [per[("L2", 0, L2, None)] for L2 in l2_grid]},
        "best_A_cv_max": {"A_cv_max_mm2": best_A[0][0],
                          "A_cv_max_mm2_jackknife_se": jackknife_se([x for x, _ in best_A[folds]]),
                          "E_reclaimed_J": best_A[0][1], "L2_mm": A_CV_L2_MM,
                          "calibrated_mm2": None if "A_cv_max" not in sets[0] else sets[0]["A_cv_max"] * 1e6,
                          "grid_mm2": list(a_grid),
                          "E_grid_J": [per[("A_cv", 0, a, None)] for a in a_grid]},
        "simulations": len(points), "wall_s": res.wall_s,
    }
    return out
