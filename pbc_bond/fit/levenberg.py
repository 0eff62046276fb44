"""A bounded Levenberg-Marquardt polish in the lockstep protocol, its Jacobian by differences.

:func:`levenberg_steps` is a generator in the protocol of :func:`pbc_bond.fit.lockstep.lockstep`
(as :func:`pbc_bond.fit.multistart.simplex_steps`), except that each point is answered with its
*residual vector* (the search's ``score`` returns the residuals, not their sum of squares).
Each iteration asks for one batch of ``d`` forward-difference points (the Jacobian) and then
one batch of trial steps, one per damping in ``dampings`` x the current damping, so a worker
pool evaluates them together.  The step solves the Marquardt-scaled normal equations on the
parameters that are free (a parameter on a bound whose gradient pushes it out stays there).

It is the gradient polish for least squares whose model has no usable exact sensitivities
(an integration whose forward sensitivities fail or cost many simulations); the budget is in
evaluations, and every point depends only on the values it was sent, so the result is
deterministic.
"""
from __future__ import annotations

from typing import Generator, Sequence

import numpy as np

__all__ = ["levenberg_steps"]


def _sq(r: np.ndarray) -> float:
    r = np.asarray(r, float)
    return float(r @ r) if np.all(np.isfinite(r)) else np.inf


def _free(u: np.ndarray, g: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Parameters the step may move: not on a bound that the descent direction ``-g`` leaves."""
    return ~(((u <= tol) & (g > 0)) | ((u >= 1 - tol) & (g < 0)))


def levenberg_steps(u0: Sequence[float], max_evals: int, h: float = 1e-3, damping: float = 1e-2,
                    dampings: Sequence[float] = (0.1, 1.0, 10.0), xtol: float = 1e-4,
                    ftol: float = 1e-6) -> Generator[list, list, tuple]:
    """Levenberg-Marquardt on the unit cube from ``u0``; returns ``(u, f, evaluations, reason)``.

    Parameters
    ----------
    u0 : sequence of float
        The start, in the unit cube (clipped into it).
    max_evals : int
        Budget in evaluations (the start counts one; an iteration costs ``d + len(dampings)``).
    h : float
        Forward-difference step in the unit cube (taken backwards at an upper bound).
    damping, dampings
        The first Marquardt damping ``lambda`` and the factors tried together at each iteration;
        the best trial's damping becomes the next, and a failed iteration multiplies it by 1000.
    xtol, ftol
        Converged when an accepted step is below ``xtol`` (max-norm) or lowers ``f = r.r`` by
        less than ``ftol`` relative; also when the damping passes 1e6 without a descent (a step
        of ~1e-6 of the Gauss-Newton step does not descend: a kink's minimum, to the
        differences' resolution).

    ``reason`` is ``"converged"``, ``"budget"`` or ``"failed"`` (the start or a Jacobian point
    did not integrate).
    """
    u = np.clip(np.asarray(u0, float), 0.0, 1.0)
    d = len(u)
    (r,) = yield [u.copy()]
    r = np.asarray(r, float)
    f, n, lam = _sq(r), 1, float(damping)
    if not np.isfinite(f):
        return u, f, n, "failed"
    if d == 0:  # nothing free: the point itself
        return u, f, n, "converged"
    while n + d + len(dampings) <= max_evals:
        hs = np.where(u + h <= 1.0, h, -h)
        R = yield [u + np.where(np.arange(d) == j, hs[j], 0.0) for j in range(d)]
        n += d
        if not all(np.all(np.isfinite(np.asarray(x, float))) for x in R):
            return u, f, n, "failed"
        J = np.column_stack([(np.asarray(R[j], float) - r) / hs[j] for j in range(d)])
        g = J.T @ r
        free = _free(u, g)
        if not free.any():
            return u, f, n, "converged"
        A = (J.T @ J)[np.ix_(free, free)]
        scale = np.maximum(np.diag(A), 1e-12 * max(1.0, float(np.max(np.diag(A)))))
        trials, lams = [], [lam * k for k in dampings]
        for l in lams:
            step = np.zeros(d)
            try:
                step[free] = np.linalg.solve(A + l * np.diag(scale), -g[free])
            except np.linalg.LinAlgError:
                step[free] = -g[free] / (l * scale)
            trials.append(np.clip(u + step, 0.0, 1.0))
        V = yield trials
        n += len(trials)
        fs = [_sq(v) for v in V]
        k = int(np.argmin(fs))
        if fs[k] < f:
            moved, gain = float(np.max(np.abs(trials[k] - u))), (f - fs[k]) / max(f, 1e-300)
            u, r, f, lam = trials[k], np.asarray(V[k], float), fs[k], lams[k]
            if moved < xtol or gain < ftol:
                return u, f, n, "converged"
        else:
            lam *= 1000.0
            if lam > 1e6:
                return u, f, n, "converged"
    return u, f, n, "budget"
