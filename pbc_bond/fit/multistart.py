"""Global fitting: space-filling starts, parallel screening, local polish, every local optimum.

``fit(..., strategy="multistart", starts=N, workers=K)`` runs :func:`multistart`:

1. ``N`` starts inside the bounds from a scrambled Latin hypercube (:func:`latin_hypercube`,
   numpy only), plus the user's start;
2. the least-squares objective at every start, evaluated in ``K`` worker processes through
   the sweep machinery (:mod:`pbc_bond.executors`: each worker unpickles the objective once);
3. a local polish from the ``polish`` best starts, in order: **IPOPT with exact forward
   sensitivities** (:func:`~pbc_bond.fit.fit`), which is the right tool wherever the objective
   is smooth around the start; where IPOPT does not converge from a start (on the PBC the
   objective has kinks and small jumps where a Table 3-3 row switches between one and several
   reclaiming strokes, and the gradient there says little about the next step), a **bounded
   Nelder-Mead** (:func:`nelder_mead`) from the same start, which needs no derivatives and is
   indifferent to such jumps;
4. every distinct local optimum is reported (``FitResult.local_optima``, best first); the
   returned result is the best one, with its statistics where IPOPT converged there.

The whole run is bounded by ``max_wall_s``.  :func:`profile` gives the identifiability profile
of one parameter (objective with the others re-optimised); the correlation matrix is the
best optimum's ``FitResult.correlation``.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable, Generator, Mapping, Sequence

import casadi as cs
import numpy as np

from .. import executors as ex
from ..errors import ParameterError
from ..interrupt import Deadline
from ..simulate import Model
from .problem import Experiment, checked_names
from .result import FitResult


@dataclass
class LocalOptimum:
    """One local optimum of a multistart fit (SI)."""

    estimate: dict
    objective: float
    method: str  # "ipopt" or "nelder_mead"
    success: bool
    status: str
    start: dict

    def as_dict(self) -> dict:
        return {"estimate": self.estimate, "objective": self.objective, "method": self.method,
                "success": self.success, "status": self.status, "start": self.start}


def latin_hypercube(n: int, lo: np.ndarray, hi: np.ndarray, seed: int = 0) -> np.ndarray:
    """``n`` points in the box ``[lo, hi]`` (rows): one per stratum in every dimension, strata
    permuted independently, each point jittered uniformly inside its cell (scrambled LHS)."""
    rng = np.random.default_rng(seed)
    k = len(lo)
    u = np.empty((n, k))
    for j in range(k):
        u[:, j] = (rng.permutation(n) + rng.random(n)) / n
    return lo + u * (hi - lo)


def simplex_steps(u0: np.ndarray, step: float = 0.1, max_evals: int = 200,
                  converged: Callable[[list, list], bool] | None = None,
                  expired: Callable[[], bool] | None = None) -> Generator[list, list, tuple]:
    """Bounded Nelder-Mead on the unit cube as a generator of trial points (clipped into the cube).

    It yields a list of points to evaluate and is sent back their objective values (a list of
    floats, same order); it returns ``(u, f(u), evaluations, reason)``.  Driving it is the
    caller's business: :func:`simplex_search` evaluates one point at a time,
    :func:`pbc_bond.fit.lockstep.lockstep` advances many searches together and evaluates
    their points as one parallel batch.  Each search's sequence of points depends only on its
    own values, so the result does not depend on how (or where) the points were evaluated.

    The initial simplex steps ``step`` along each axis from ``u0`` (backwards where that would
    leave the cube); reflection 1, expansion 2, contraction 1/2, shrink 1/2.  ``converged(simplex,
    vals)`` (sorted, best first) ends the search, as do ``max_evals`` evaluations and
    ``expired()``.  ``reason`` is one of ``"converged"``, ``"max_evals"``, ``"wall time"``.
    """
    d = len(u0)
    u0 = np.clip(np.asarray(u0, float), 0.0, 1.0)
    simplex = [u0]
    for k in range(d):
        e = np.zeros(d)
        e[k] = step if u0[k] + step <= 1 else -step
        simplex.append(np.clip(u0 + e, 0.0, 1.0))
    vals = list((yield list(simplex)))
    n, reason = d + 1, "max_evals"
    while n < max_evals:
        if expired is not None and expired():
            reason = "wall time"
            break
        order = np.argsort(vals, kind="stable")
        simplex, vals = [simplex[i] for i in order], [vals[i] for i in order]
        if converged is not None and converged(simplex, vals):
            reason = "converged"
            break
        c = np.mean(simplex[:-1], axis=0)
        xr = np.clip(c + (c - simplex[-1]), 0, 1)
        fr = (yield [xr])[0]
        n += 1
        if fr < vals[0]:
            xe = np.clip(c + 2.0 * (c - simplex[-1]), 0, 1)
            fe = (yield [xe])[0]
            n += 1
            simplex[-1], vals[-1] = (xe, fe) if fe < fr else (xr, fr)
        elif fr < vals[-2]:
            simplex[-1], vals[-1] = xr, fr
        else:
            xc = np.clip(c + 0.5 * (simplex[-1] - c), 0, 1)
            fc = (yield [xc])[0]
            n += 1
            if fc < vals[-1]:
                simplex[-1], vals[-1] = xc, fc
            else:  # shrink towards the best
                simplex = [simplex[0]] + [simplex[0] + 0.5 * (s - simplex[0]) for s in simplex[1:]]
                vals = [vals[0]] + list((yield simplex[1:]))
                n += d
    if reason != "converged" and converged is not None:
        order = np.argsort(vals, kind="stable")
        if converged([simplex[i] for i in order], [vals[i] for i in order]):
            reason = "converged"
    i = int(np.argmin(vals))
    return simplex[i], float(vals[i]), n, reason


def simplex_search(f: Callable[[np.ndarray], float], u0: np.ndarray, step: float = 0.1, max_evals: int = 200,
                   converged: Callable[[list, list], bool] | None = None,
                   expired: Callable[[], bool] | None = None) -> tuple[np.ndarray, float, int, str]:
    """:func:`simplex_steps` with ``f`` evaluated one point at a time; returns
    ``(u, f(u), evaluations, reason)``."""
    gen = simplex_steps(u0, step, max_evals, converged, expired)
    try:
        pts = next(gen)
        while True:
            pts = gen.send([f(u) for u in pts])
    except StopIteration as stop:
        return stop.value


def nelder_mead(f: Callable[[np.ndarray], float], x0: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                max_evals: int = 200, xtol: float = 1e-6, ftol: float = 1e-10,
                deadline: Deadline | None = None) -> tuple[np.ndarray, float, int, str]:
    """Bounded Nelder-Mead in the box ``[lo, hi]`` (:func:`simplex_search` on its unit cube).
    Returns ``(x, f(x), evaluations, reason)``; a failed evaluation counts as ``+inf``."""
    span = np.where(hi > lo, hi - lo, 1.0)
    to_x = lambda u: lo + np.clip(u, 0.0, 1.0) * span

    def F(u):
        try:
            v = float(f(to_x(u)))
        except (RuntimeError, ValueError):
            return math.inf
        return v if math.isfinite(v) else math.inf

    def converged(simplex, vals) -> bool:
        return (np.max(np.abs(np.array(simplex[1:]) - simplex[0])) < xtol
                and abs(vals[-1] - vals[0]) <= ftol * max(1.0, abs(vals[0])))

    expired = None if deadline is None else (lambda: deadline.remaining() <= 0)
    u, fu, evals, reason = simplex_search(F, (x0 - lo) / span, 0.1, max_evals, converged, expired)
    return to_x(u), fu, evals, reason


def objective_function(model: Model, names: Sequence[str], experiments: Sequence[Experiment],
                       **kw) -> cs.Function:
    """``f(theta) = sum(r^2) / 2`` of the fit (physical parameters), evaluated serially
    (for worker processes: no casadi threads)."""
    from .api import residual_function
    R, _, _ = residual_function(model, names, experiments, parallel="serial", **kw)
    th = cs.MX.sym("theta", len(names))
    return cs.Function("objective", [th], [0.5 * cs.sumsqr(R(th))])


def screen(obj: cs.Function, X: np.ndarray, workers: int, deadline: Deadline) -> np.ndarray:
    """The objective at each row of ``X`` on ``workers`` processes (``inf`` where it failed)."""
    payload = ex.Payload.of(obj)
    pool = ex.resolve("processes" if workers > 1 else None, payload, workers)
    vals = np.full(len(X), np.inf)
    try:
        local = lambda P: ex.pointwise(obj, P)
        size = max(1, -(-len(X) // (4 * pool.workers)))
        for sl, v, _failed in ex.run_chunks(pool, payload, np.ascontiguousarray(X.T), size, None, local):
            vals[sl] = np.where(np.isfinite(v[0]), v[0], np.inf)
            if deadline.remaining() <= 0:
                break
    finally:
        pool.close()
    return vals


def multistart(model: Model, estimate: Mapping[str, tuple[float, float, float]], experiments: Sequence[Experiment],
               starts: int = 16, workers: int = 2, polish: int = 3, max_wall_s: float | None = None,
               seed: int = 0, nm_evals: int = 200, **fit_kw) -> FitResult:
    """Global least squares (module docstring); the best local optimum as a :class:`FitResult`
    whose ``local_optima`` lists every distinct local optimum found (best first)."""
    from .api import fit
    names = checked_names(model, list(estimate), "fit")
    if not (isinstance(starts, int) and starts >= 1) or not (isinstance(polish, int) and polish >= 1):
        raise ParameterError(f"fit: starts and polish must be positive integers, not {starts!r}, {polish!r}")
    t0 = time.perf_counter()
    wall = Deadline(max_wall_s)
    lo = np.array([estimate[n][1] for n in names], float)
    hi = np.array([estimate[n][2] for n in names], float)
    user = np.array([estimate[n][0] for n in names], float)
    if np.any(~np.isfinite(lo)) or np.any(~np.isfinite(hi)):
        raise ParameterError("fit: multistart needs finite bounds for every estimated parameter")
    res_kw = {k: fit_kw[k] for k in ("rtol", "atol", "max_step", "segment") if k in fit_kw}
    obj = objective_function(model, names, experiments, **res_kw)
    X = np.vstack([user, latin_hypercube(starts, lo, hi, seed)])
    f0 = screen(obj, X, workers, wall)
    optima: list[LocalOptimum] = []
    best_fit: FitResult | None = None
    for i in np.argsort(f0)[:polish]:
        if wall.remaining() <= 0 or not math.isfinite(f0[i]):
            break
        x_start = X[i]
        spec = {n: (float(x), float(a), float(b)) for n, x, a, b in zip(names, x_start, lo, hi)}
        budget = None if max_wall_s is None else max(wall.remaining(), 1e-3)
        r = fit(model, spec, experiments, max_wall_s=budget, **fit_kw)
        start = dict(zip(names, x_start.tolist()))
        if r.converged:  # a local optimum, whatever its diagnostics
            opt = LocalOptimum(dict(zip(names, r.estimate.tolist())), r.objective, "ipopt", True, r.status, start)
            if best_fit is None or r.objective < best_fit.objective:
                best_fit = r
        else:
            x, fx, _, why = nelder_mead(lambda th: float(obj(th)), x_start, lo, hi, nm_evals, deadline=wall)
            opt = LocalOptimum(dict(zip(names, x.tolist())), fx, "nelder_mead", why == "converged",
                               f"IPOPT: {r.status}; Nelder-Mead: {why}", start)
        optima.append(opt)
    optima = _distinct(optima, names, lo, hi)
    return _assemble(model, names, estimate, experiments, optima, best_fit, user, f0, time.perf_counter() - t0)


def _distinct(optima: list[LocalOptimum], names, lo, hi, tol: float = 1e-3) -> list[LocalOptimum]:
    """Best first, one entry per optimum (points closer than ``tol`` of the box are one)."""
    out: list[LocalOptimum] = []
    for o in sorted(optima, key=lambda o: o.objective):
        x = np.array([o.estimate[n] for n in names])
        if all(np.max(np.abs(x - np.array([q.estimate[n] for n in names])) / (hi - lo)) > tol for q in out):
            out.append(o)
    return out


def _assemble(model, names, estimate, experiments, optima, best_fit, user, f0, wall_s) -> FitResult:
    """The best optimum as a FitResult (IPOPT's, with statistics, where it is the best)."""
    if not optima:
        res = FitResult(names, user, user, False, "multistart: no start could be polished (wall time, or the "
                        "model failed at every start)", 0, wall_s, math.nan, np.zeros(0), np.zeros(0), np.zeros(0),
                        method="multistart")
        res.set_statistics(None, res.status)
    elif best_fit is not None and best_fit.objective <= optima[0].objective * (1 + 1e-9) + 1e-300:
        res = best_fit
    else:
        best = optima[0]
        res = FitResult(names, np.array([best.estimate[n] for n in names]), user, best.success,
                        f"multistart best by Nelder-Mead ({best.status}); no covariance (derivative-free optimum)",
                        0, wall_s, best.objective, np.zeros(0), np.zeros(0), np.zeros(0), method="multistart")
        res.set_statistics(None, "the best optimum came from the derivative-free polish")
    res.wall_s = wall_s
    res.local_optima = optima
    res.starts_objective = f0
    return res


def profile(model: Model, estimate: Mapping[str, tuple[float, float, float]], experiments: Sequence[Experiment],
            name: str, values: Sequence[float], **fit_kw) -> np.ndarray:
    """Identifiability profile: the objective with ``name`` held at each of ``values`` and the
    other estimated parameters re-optimised (IPOPT, warm-started from the previous point).

    A flat profile is a direction the data do not determine.  With ``name`` the only estimated
    parameter this is the objective itself.  Returns the objective per value (NaN where the
    re-optimisation did not converge).
    """
    from .api import fit
    if name not in estimate:
        raise ParameterError(f"profile: '{name}' is not among the estimated parameters {list(estimate)}")
    others = {n: v for n, v in estimate.items() if n != name}
    out = np.full(len(values), np.nan)
    for k, v in enumerate(values):
        exps = [Experiment(e.name, {**e.fixed, name: float(v)}, e.t_end, e.measurements) for e in experiments]
        if not others:
            obj = objective_function(model, [name], experiments,
                                     **{k2: fit_kw[k2] for k2 in ("rtol", "atol", "max_step") if k2 in fit_kw})
            out[k] = float(obj([float(v)]))
            continue
        r = fit(model, others, exps, **fit_kw)
        if r.converged:  # a local optimum, whatever its diagnostics
            out[k] = r.objective
            others = {n: (float(e), others[n][1], others[n][2]) for n, e in zip(r.names, r.estimate)}
    return out
