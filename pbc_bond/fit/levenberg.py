"""A bounded Levenberg-Marquardt polish in the lockstep protocol, its Jacobian by differences
kept current by secant (Broyden) updates.

:func:`levenberg_steps` is a generator in the protocol of :func:`pbc_bond.fit.lockstep.lockstep`
(as :func:`pbc_bond.fit.multistart.simplex_steps`), except that each point is answered with its
*residual vector* (the search's ``score`` returns the residuals, not their sum of squares).

The Jacobian is taken by forward differences (one batch of ``d`` points) at the start and
whenever it has to be trusted; in between, each trial step updates it by Broyden's rank-one
secant formula (Madsen, Nielsen & Tingleff, *Methods for non-linear least squares problems*,
2004, Sec. 3.4), so an iteration costs one evaluation instead of ``d + 1``.  A difference
Jacobian is taken again (*refreshed*) where the secant one misleads: a trial that does not
descend, an accepted step whose actual gain is below a quarter of the predicted one, and
before the polish may stop (every convergence verdict is reached with a fresh Jacobian).  The
damping follows Nielsen's rule (multiplied by ``max(1/3, 1 - (2 rho - 1)^3)`` after an
accepted step with gain ratio ``rho``; by 2, 4, 8, ... after rejected ones).  The step solves
the Marquardt-scaled normal equations on the parameters that are free (a parameter on a bound
whose gradient pushes it out stays there).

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


def _step(J: np.ndarray, r: np.ndarray, u: np.ndarray, lam: float) -> tuple[np.ndarray, np.ndarray, float] | None:
    """The damped Gauss-Newton trial from ``u`` (clipped to the cube), the step actually taken and
    the reduction of ``r.r`` the linear model predicts for it; None if no parameter is free."""
    g = J.T @ r
    free = _free(u, g)
    if not free.any():
        return None
    A = (J.T @ J)[np.ix_(free, free)]
    scale = np.maximum(np.diag(A), 1e-12 * max(1.0, float(np.max(np.diag(A)))))
    step = np.zeros(len(u))
    try:
        step[free] = np.linalg.solve(A + lam * np.diag(scale), -g[free])
    except np.linalg.LinAlgError:
        step[free] = -g[free] / (lam * scale)
    trial = np.clip(u + step, 0.0, 1.0)
    s = trial - u
    predicted = float(-(2.0 * s @ g + s @ (J.T @ J) @ s))
    return trial, s, predicted


def levenberg_steps(u0: Sequence[float], max_evals: int, h: float = 1e-3, damping: float = 1e-2,
                    xtol: float = 1e-4, ftol: float = 1e-6, secant: bool = True) -> Generator[list, list, tuple]:
    """Levenberg-Marquardt on the unit cube from ``u0``; returns ``(u, f, evaluations, reason)``.

    Parameters
    ----------
    u0 : sequence of float
        The start, in the unit cube (clipped into it).
    max_evals : int
        Budget in evaluations (the start counts one, a difference Jacobian ``d``, a trial one).
    h : float
        Forward-difference step in the unit cube (taken backwards at an upper bound).
    damping : float
        The first Marquardt damping ``lambda`` (relative to the diagonal of ``J^T J``).
    xtol, ftol
        Converged when a step taken with a fresh difference Jacobian is accepted and is below
        ``xtol`` (max-norm) or lowers ``f = r.r`` by less than ``ftol`` relative; also when the
        damping passes 1e6 without a descent from a fresh Jacobian (a step of ~1e-6 of the
        Gauss-Newton step does not descend: a kink's minimum, to the differences' resolution).
    secant : bool
        Update the Jacobian by Broyden's formula between difference Jacobians (module
        docstring); False takes a difference Jacobian at every accepted point.

    ``reason`` is ``"converged"``, ``"budget"`` or ``"failed"`` (the start or a Jacobian point
    did not integrate).
    """
    u = np.clip(np.asarray(u0, float), 0.0, 1.0)
    d = len(u)
    (r,) = yield [u.copy()]
    r = np.asarray(r, float)
    f, n, lam, nu = _sq(r), 1, float(damping), 2.0
    if not np.isfinite(f):
        return u, f, n, "failed"
    if d == 0:  # nothing free: the point itself
        return u, f, n, "converged"
    J = np.zeros((len(r), d))
    need_fd, fresh = True, False  # fresh: J is the difference Jacobian at u
    while True:
        if need_fd:
            if n + d + 1 > max_evals:
                return u, f, n, "budget"
            hs = np.where(u + h <= 1.0, h, -h)
            R = yield [u + np.where(np.arange(d) == j, hs[j], 0.0) for j in range(d)]
            n += d
            if not all(np.all(np.isfinite(np.asarray(x, float))) for x in R):
                return u, f, n, "failed"
            J = np.column_stack([(np.asarray(R[j], float) - r) / hs[j] for j in range(d)])
            need_fd, fresh = False, True
        if n + 1 > max_evals:
            return u, f, n, "budget"
        planned = _step(J, r, u, lam)
        if planned is None:
            if fresh:
                return u, f, n, "converged"
            need_fd = True
            continue
        trial, s, predicted = planned
        (v,) = yield [trial]
        n += 1
        v = np.asarray(v, float)
        fv = _sq(v)
        if fv < f:
            small = float(np.max(np.abs(s))) < xtol or (f - fv) / max(f, 1e-300) < ftol
            rho = (f - fv) / predicted if predicted > 0 else 0.0
            if small and fresh:
                return trial, fv, n, "converged"
            if secant:  # Broyden: the updated Jacobian reproduces the residual change along the step
                J = J + np.outer(v - r - J @ s, s) / float(s @ s)
            u, r, f = trial, v, fv
            lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
            nu = 2.0
            fresh = False
            need_fd = not secant or small or rho < 0.25
        elif not fresh:
            need_fd = True  # the secant model misled: take the differences again before damping more
        else:
            lam *= nu
            nu *= 2.0
            if lam > 1e6:
                return u, f, n, "converged"
