"""A cheap synthetic stand-in for the prototype in calibration tests (no integration).

The rise of each measured row is an analytic, multi-modal function of the unit-cube
coordinates of the parameters, so the calibration's search, folds, checkpoint and report run
in well under a second.  ``delay_s`` slows each batch (to interrupt a run mid-way).
"""
from __future__ import annotations

import time

import numpy as np

from pbc_bond.models import calibration as cal


class Synthetic(cal.CachedBatch):
    def __init__(self, names=cal.PARAMS, rows=None, delay_s: float = 0.0) -> None:
        super().__init__(names, cal.measured_rows() if rows is None else rows)
        self.space = cal.Space(list(names))
        self.delay_s = delay_s
        self.batches = 0

    def compute(self, thetas: np.ndarray, need: np.ndarray) -> np.ndarray:
        self.batches += 1
        if self.delay_s:
            time.sleep(self.delay_s)
        U = np.array([self.space.to_unit(t) for t in thetas])
        U = np.hstack([U, np.full((len(U), max(0, 5 - U.shape[1])), 0.5)])
        L = np.array([r.L2_mm for r in self.rows])
        ps = np.array([r.supply_psig for r in self.rows])
        return np.array([(1 + u[0]) * np.sin(L / 40 * (1 + u[1])) ** 2 * ps / 80 + u[2] * L / 100
                         + 0.5 * u[3] * (1 + np.cos(5 * u[4] * L / 50)) for u in U])


#: a budget small enough for tests, large enough for the simplex to move
TINY = cal.Budget(starts=12, polish=2, polish_evals=40, restart_evals=10)


def run(checkpoint=None, resume=False, delay_s=0.0, every_s=0.0):
    """The synthetic calibration with the tiny budget; its report without timings."""
    c = cal.calibrate(budget=TINY, simulator=Synthetic(delay_s=delay_s), checkpoint=checkpoint, resume=resume,
                      checkpoint_every_s=every_s)
    return c


if __name__ == "__main__":  # the subprocess a test kills mid-way
    import sys
    run(checkpoint=sys.argv[1], delay_s=float(sys.argv[2]))
