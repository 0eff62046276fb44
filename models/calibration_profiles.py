"""Profiles of the calibration's objective: each parameter held on a grid, the others re-optimised.

For parameter ``j`` at each grid value the other parameters are polished from the full-data
optimum by the calibration's Levenberg-Marquardt (:func:`pbc_bond.fit.levenberg.levenberg_steps`,
on the face of the unit cube where ``j`` is held), all profiles' polishes in lockstep on the
executors.  A profile is read against the likelihood-ratio threshold of least squares,
``f*(1 + chi2_1(0.95) / dof)`` with ``f*`` the optimum's objective: the range of ``j`` whose
profile stays below it is the profile 95 % interval; a profile below it over the parameter's
whole bounded range is *flat* (the data do not determine the parameter), and an interval that
reaches a bound says the bound, not the data, decides that side.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from pbc_bond.fit.levenberg import levenberg_steps
from pbc_bond.fit.lockstep import Search, lockstep

from .calibration import CachedBatch, Evaluate, Space, _embedded, residuals

__all__ = ["Profile", "profiles"]
CHI2_1_95 = 3.841458820694124  # chi-square, 1 degree of freedom, 95 %


@dataclass
class Profile:
    """One parameter's profile: grid values (SI), the re-optimised objective at each, and its reading."""

    name: str
    values: np.ndarray
    objective: np.ndarray
    threshold: float
    interval: tuple[float, float] | None  # the grid's span below the threshold (None: the optimum's own cell only)
    flat: bool
    at_bound: list[str]  # "lower"/"upper": the interval reaches that bound

    def as_dict(self) -> dict:
        return {"values": self.values.tolist(), "objective": [float(v) for v in self.objective],
                "threshold": self.threshold, "interval95": None if self.interval is None else list(self.interval),
                "flat": self.flat, "interval_reaches_bound": self.at_bound}


def _held(u: np.ndarray):
    """A one-parameter profile point: nothing to re-optimise, the point itself (lockstep protocol)."""
    (r,) = yield [u[:0]]
    r = np.asarray(r, float)
    return u[:0], (float(r @ r) if np.all(np.isfinite(r)) else np.inf), 1, "converged"


def profiles(sim: CachedBatch, space: Space, theta: np.ndarray, f_best: float, points: int = 9,
             evals: int = 40, on_round: Callable[[int, int], None] | None = None,
             names: Sequence[str] | None = None) -> dict[str, Profile]:
    """Profiles of ``names`` (default: all) about the optimum ``theta`` (objective ``f_best``).

    ``points`` grid values per parameter, evenly spaced over its bounds in the unit cube (log
    scale where declared); each re-optimisation has at most ``evals`` evaluations.
    """
    rows = sim.rows
    u_best = space.to_unit(np.asarray(theta, float))
    d = len(space.names)
    dof = sum(len(r.trials_kPa) for r in rows) - d
    threshold = float(f_best * (1.0 + CHI2_1_95 / dof))
    grid = np.linspace(0.0, 1.0, points)
    evaluate = Evaluate(sim, space, {})
    which = list(names) if names is not None else list(space.names)
    jobs, keys = [], []
    for name in which:
        j = space.names.index(name)
        free = np.arange(d) != j
        for g in grid:
            start = u_best.copy()
            start[j] = g

            def embed(w, start=start, free=free):
                u = start.copy()
                u[free] = w
                return u
            steps = levenberg_steps(start[free], evals) if free.any() else _held(start)
            jobs.append(Search(_embedded(steps, embed), lambda y: residuals(y, rows)))
            keys.append((name, g))
    out = lockstep(jobs, evaluate, on_round)
    result = {}
    for name in which:
        j = space.names.index(name)
        f = np.array([res[1] for (n, _), res in zip(keys, out) if n == name])
        vals = np.array([space.to_theta(np.where(np.arange(d) == j, g, u_best))[j] for g in grid])
        below = f <= threshold
        if below.any():
            idx = np.flatnonzero(below)
            interval = (float(vals[idx[0]]), float(vals[idx[-1]]))
            ends = [side for side, k in (("lower", 0), ("upper", points - 1)) if below[k]]
        else:
            interval, ends = None, []
        result[name] = Profile(name, vals, f, threshold, interval, bool(below.all()), ends)
    return result
