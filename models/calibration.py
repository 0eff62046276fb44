"""The prototype calibrated to the measurements: a bounded global fit and its validation.

Data: the per-trial tank pressure rises of the 80 psig sets (``exp_tests_80psig.csv``, six
consecutive actuations per L2, the two 91.44 mm sets merged) and the 70 psig means of Table
3-3 (six actuations each, as the protocol of III.D).  Residuals are relative to each row's
measured mean, one per trial (a 70 psig mean counts as its six trials), so the objective is
``sum_i n_i ((Sim_i - Exp_i) / Exp_i)^2`` plus the trials' own spread.

Model: :class:`~pbc_bond.models.pbc_prototype.PrototypeOptions` ``CALIBRATED`` (the exhausting
cylinder's piston, ``exhaust="piston"``), at most five parameters, each bounded by physics
(``BOUNDS``; the reasons are in docs/reproduction.md, "The calibrated prototype").

Search: the objective is rugged (a row switches between one and several reclaiming strokes as
a parameter moves), so a space-filling set of starts (a scrambled Halton sequence inside the
bounds) is evaluated first and the best few are polished by a bounded Nelder-Mead simplex
(derivative-free: the objective's sensitivities are discontinuous where the number of strokes
changes, which is where the optimum lies).  :func:`multistart` is the one place that does this;
the engine's ``fit(..., strategy="multistart")`` can replace it once it exists.

Validation: leave-one-row-out cross-validation (each refit starts from the full-data optimum:
one Levenberg-Marquardt step on the optimum's Jacobian, kept if it improves the fold; the
left-out row is predicted) and a hold-out (a fresh search, half the starts, on the 80 psig rows
only, predicting the three 70 psig rows: it never sees them).  Errors are the thesis's ``(Exp - Sim)/Sim``.
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from typing import Callable, Sequence

import numpy as np

from pbc_bond import Model
from pbc_bond.fit import Experiment, Measurement, residual_function
from pbc_bond.fit.multistart import simplex_search
from pbc_bond.units import psig_to_pa

from . import pbc_prototype as pp
from .pbc_fit import MAX_STEP, SEGMENT, T_EVENT
from .thesis_data import Table33Row, exp_trials_80psig, table_3_3

CALIBRATED = pp.PrototypeOptions(exhaust="piston")
#: parameter -> (lower, upper, log scale); SI.  Reasons: docs/reproduction.md
BOUNDS: dict[str, tuple[float, float, bool]] = {
    "b": (0.05, 1.0, False),
    "b_piston": (5.0, 100.0, True),
    "A_leak": (0.3e-6, 3.0e-6, False),
    "A_cv_max": (1.0e-6, 11.82e-6, False),
    "m_piston": (0.1, 0.6, False),
    "e_ceiling": (0.05, 0.9, False),
}
PARAMS = ("b", "b_piston", "A_leak", "A_cv_max", "e_ceiling")
#: a 70 psig mean of Table 3-3 counts as six trials (six actuations per set, III.D)
TRIALS_70PSIG = 6


# ----------------------------------------------------------------------------- data
@dataclass(frozen=True)
class Row:
    """One measured condition: a distinct (supply, L2) of Table 3-3 with its trials."""

    supply_psig: float
    L2_mm: float
    mean_kPa: float
    trials_kPa: tuple[float, ...]

    @property
    def key(self) -> tuple[float, float]:
        return (self.supply_psig, self.L2_mm)


def measured_rows() -> list[Row]:
    """The eleven distinct conditions (Table 3-3 lists 91.4 mm at 80 psig twice, one set of trials)."""
    trials = exp_trials_80psig()
    out: dict[tuple[float, float], Row] = {}
    for r in table_3_3():
        if (r.supply_psig, r.L2_mm) in out:
            continue
        if r.supply_psig == 80:
            t = min(trials, key=lambda L: abs(L - r.L2_mm))
            vals = tuple(trials[t])
        else:
            vals = (r.dP_exp_kPa,) * TRIALS_70PSIG
        out[(r.supply_psig, r.L2_mm)] = Row(r.supply_psig, r.L2_mm, float(np.mean(vals)), vals)
    return list(out.values())


# ----------------------------------------------------------------------------- simulator
class Simulator:
    """Tank pressure rise (kPa) of every measured row for a batch of parameter vectors.

    One casadi residual Function (JIT-compiled when gcc is there) over the eleven distinct
    rows; a failed integration gives NaN for that parameter vector, counted in ``failures``.
    """

    def __init__(self, names: Sequence[str], options: pp.PrototypeOptions = CALIBRATED, jit: bool = True,
                 workers: int = 1) -> None:
        import shutil
        self.names = list(names)
        self.rows = measured_rows()
        self.model = Model(pp.build(options), jit=jit and shutil.which("gcc") is not None)
        exps = [Experiment(f"{r.supply_psig:.0f}psig_{r.L2_mm:.1f}mm",
                           {"p_supply": psig_to_pa(r.supply_psig), "p_tank0": psig_to_pa(r.supply_psig),
                            "L2": r.L2_mm * 1e-3}, T_EVENT, [Measurement("tank.p", 0.0, 1.0, "delta")])
                for r in self.rows]
        self._R, _, _ = residual_function(self.model, self.names, exps, max_step=MAX_STEP, segment=SEGMENT,
                                          workers=1)
        self.workers = workers
        self.evaluations = 0
        self.failures = 0
        self._cache: dict[tuple, np.ndarray] = {}

    def __call__(self, theta: Sequence[float]) -> np.ndarray:
        return self.batch(np.atleast_2d(theta))[0]

    def batch(self, thetas: np.ndarray) -> np.ndarray:
        """Rise (kPa) per row, one row of the result per parameter vector."""
        thetas = np.atleast_2d(np.asarray(thetas, float))
        keys = [tuple(np.round(t, 15)) for t in thetas]
        todo = [i for i, k in enumerate(keys) if k not in self._cache]
        if todo:
            X = thetas[todo].T
            try:
                f = self._R.map(len(todo), "thread", self.workers) if len(todo) > 1 else self._R
                Y = np.array(f(X)).reshape(len(self.rows), len(todo)).T / 1e3
            except RuntimeError:
                Y = np.array([self._one(thetas[i]) for i in todo])
            for i, y in zip(todo, Y):
                self._cache[keys[i]] = y
            self.evaluations += len(todo)
        return np.array([self._cache[k] for k in keys])

    def _one(self, theta: np.ndarray) -> np.ndarray:
        try:
            return np.array(self._R(theta)).ravel() / 1e3
        except RuntimeError:
            self.failures += 1
            return np.full(len(self.rows), np.nan)


# ----------------------------------------------------------------------------- objective & metrics
def objective(sim_kPa: np.ndarray, rows: Sequence[Row], use: Sequence[bool] | None = None) -> float:
    """Sum over trials of ``((Sim - trial) / Exp_mean)^2`` for the rows in ``use`` (NaN -> inf)."""
    total = 0.0
    for i, r in enumerate(rows):
        if use is not None and not use[i]:
            continue
        if not np.isfinite(sim_kPa[i]):
            return math.inf
        total += float(np.sum(((sim_kPa[i] - np.asarray(r.trials_kPa)) / r.mean_kPa) ** 2))
    return total


def table_errors(sim_kPa: np.ndarray, rows: Sequence[Row]) -> list[tuple[Table33Row, float | None]]:
    """The thesis's error (Exp - Sim)/Sim in % for each of Table 3-3's 12 rows (None: Sim ~ 0)."""
    from .table33 import thesis_error
    by_key = {r.key: s for r, s in zip(rows, sim_kPa)}
    return [(t, thesis_error(t.dP_exp_kPa, by_key[(t.supply_psig, t.L2_mm)])) for t in table_3_3()]


def mean_abs_errors(sim_kPa: np.ndarray, rows: Sequence[Row]) -> dict:
    """Mean ``|(Exp - Sim)/Sim|`` (%) over the recommended and all rows of Table 3-3 (None if Sim ~ 0)."""
    errs = table_errors(sim_kPa, rows)

    def mean(sel):
        e = [err for t, err in errs if sel(t)]
        return None if any(x is None for x in e) else float(np.mean(np.abs(e)))
    return {"recommended": mean(lambda t: t.recommended), "all": mean(lambda t: True)}


# ----------------------------------------------------------------------------- search
@dataclass
class LocalOptimum:
    theta: np.ndarray
    objective: float
    evaluations: int
    converged: bool


@dataclass
class Space:
    """Bounded parameters mapped to the unit cube (log scale where declared)."""

    names: list[str]
    lo: np.ndarray = field(init=False)
    hi: np.ndarray = field(init=False)
    log: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        for n in self.names:
            if n not in BOUNDS:
                raise ValueError(f"calibration: cannot fit '{n}': choose from {sorted(BOUNDS)}")
        b = np.array([BOUNDS[n][:2] for n in self.names], float)
        self.log = np.array([BOUNDS[n][2] for n in self.names])
        self.lo, self.hi = np.where(self.log, np.log(b[:, 0]), b[:, 0]), np.where(self.log, np.log(b[:, 1]), b[:, 1])

    def to_theta(self, u: np.ndarray) -> np.ndarray:
        x = self.lo + np.clip(u, 0.0, 1.0) * (self.hi - self.lo)
        return np.where(self.log, np.exp(x), x)

    def to_unit(self, theta: np.ndarray) -> np.ndarray:
        x = np.where(self.log, np.log(theta), theta)
        return (x - self.lo) / (self.hi - self.lo)


def halton(n: int, d: int, seed: int = 0) -> np.ndarray:
    """``n`` points of a randomly shifted Halton sequence in ``[0, 1)^d`` (space-filling starts)."""
    primes = [2, 3, 5, 7, 11, 13, 17, 19][:d]
    shift = np.random.default_rng(seed).random(d)
    out = np.empty((n, d))
    for j, p in enumerate(primes):
        for i in range(n):
            f, r, k = 1.0, 0.0, i + 1
            while k:
                f /= p
                r += f * (k % p)
                k //= p
            out[i, j] = r
    return (out + shift) % 1.0


def nelder_mead(f: Callable[[np.ndarray], float], u0: np.ndarray, step: float = 0.1, max_evals: int = 60,
                xtol: float = 5e-3, deadline: float = math.inf, ftol: float = 1e-3) -> tuple[np.ndarray, float, int, bool]:
    """Bounded Nelder-Mead on the unit cube (:func:`pbc_bond.fit.multistart.simplex_search`);
    returns (u, f, evals, converged).

    Converged: the simplex spans less than ``xtol`` in every coordinate, or less than
    ``10 xtol`` with its objective values within ``ftol`` (relative) of each other: on a rugged
    objective the simplex can stall at that size without contracting further.
    """
    def done(simplex, vals) -> bool:
        span = float(np.max(np.ptp(np.array(simplex), axis=0)))
        spread = (max(vals) - min(vals)) / max(abs(min(vals)), 1e-300)
        return span < xtol or (span < 10 * xtol and spread < ftol)

    u, fu, n, reason = simplex_search(f, u0, step, max_evals, done, lambda: time.perf_counter() >= deadline)
    return u, fu, n, reason == "converged"


def multistart(sim: Simulator, space: Space, use: Sequence[bool] | None, starts: int, polish: int,
               deadline: float, max_evals: int = 60, seed: int = 0) -> list[LocalOptimum]:
    """Space-filling starts, then a bounded Nelder-Mead from the ``polish`` best; best first."""
    U = halton(starts, len(space.names), seed)
    Y = sim.batch(np.array([space.to_theta(u) for u in U]))
    f0 = np.array([objective(y, sim.rows, use) for y in Y])
    fun = lambda u: objective(sim(space.to_theta(u)), sim.rows, use)
    out = []
    for i in np.argsort(f0)[:polish]:
        if time.perf_counter() >= deadline:
            break
        u, fv, n, ok = nelder_mead(fun, U[i], step=0.08, max_evals=max_evals, deadline=deadline)
        out.append(LocalOptimum(space.to_theta(u), fv, n, ok))
    if not out:  # the budget ended before any polish: the best start, not converged
        i = int(np.argmin(f0))
        out.append(LocalOptimum(space.to_theta(U[i]), float(f0[i]), 0, False))
    return sorted(out, key=lambda o: o.objective)


def residuals(y: np.ndarray, rows: Sequence[Row], use: Sequence[bool] | None = None) -> np.ndarray:
    """Per-trial relative residuals ``(Sim - trial) / Exp_mean`` of the rows in ``use``."""
    return np.concatenate([(y[i] - np.asarray(r.trials_kPa)) / r.mean_kPa for i, r in enumerate(rows)
                           if use is None or use[i]])


def jacobian(sim: Simulator, space: Space, theta: np.ndarray, step: float = 0.02) -> np.ndarray | None:
    """d(rise per row)/d(unit-cube coordinate) at ``theta`` by forward differences (None if a run fails)."""
    u0 = space.to_unit(theta)
    h = np.where(u0 + step <= 1, step, -step)
    us = [u0] + [u0 + np.where(np.arange(len(u0)) == j, h[j], 0.0) for j in range(len(u0))]
    Y = sim.batch(np.array([space.to_theta(u) for u in us]))
    if not np.all(np.isfinite(Y)):
        return None
    return np.column_stack([(Y[j + 1] - Y[0]) / h[j] for j in range(len(u0))])


def restart(sim: Simulator, space: Space, opt: LocalOptimum, max_evals: int, deadline: float,
            at_bound: float = 1e-3) -> LocalOptimum:
    """Restart the simplex at a local optimum, with the coordinates on a bound held there.

    A simplex clipped onto a face of the cube degenerates and stalls; holding the parameters the
    search pushed onto their bounds (the active set) lets it contract in the others.
    """
    u0 = space.to_unit(opt.theta)
    free = (u0 > at_bound) & (u0 < 1 - at_bound)
    if not free.any():
        return LocalOptimum(opt.theta, opt.objective, opt.evaluations, True)

    def embed(w: np.ndarray) -> np.ndarray:
        u = u0.copy()
        u[free] = w
        return u
    fun = lambda w: objective(sim(space.to_theta(embed(w))), sim.rows, None)
    w, fv, n, ok = nelder_mead(fun, u0[free], step=0.02, max_evals=max_evals, deadline=deadline)
    if fv > opt.objective:
        return LocalOptimum(opt.theta, opt.objective, opt.evaluations + n, ok)
    return LocalOptimum(space.to_theta(embed(w)), fv, opt.evaluations + n, ok)


def refit(sim: Simulator, space: Space, theta0: np.ndarray, dY: np.ndarray | None, use: Sequence[bool],
          max_evals: int, deadline: float, trust: float = 0.15) -> np.ndarray:
    """Refit on the rows in ``use`` from the full-data optimum ``theta0`` (CV folds, hold-out).

    One Levenberg-Marquardt step on the Jacobian ``dY`` (rows x unit coordinates) at
    ``theta0``, limited to ``trust`` in the unit cube and kept only if it lowers the fold's
    objective, then a short simplex polish (``max_evals``) from the better point.
    """
    rows = sim.rows
    u0 = space.to_unit(theta0)
    f = lambda u: objective(sim(space.to_theta(u)), rows, use)
    best_u, best_f = u0, f(u0)
    if dY is not None:
        J = np.vstack([np.repeat(dY[i:i + 1] / r.mean_kPa, len(r.trials_kPa), axis=0)
                       for i, r in enumerate(rows) if use[i]])
        r0 = residuals(sim(theta0), rows, use)
        lam = 1e-3 * np.trace(J.T @ J) / J.shape[1]
        du = -np.linalg.solve(J.T @ J + lam * np.eye(J.shape[1]), J.T @ r0)
        du *= min(1.0, trust / max(np.max(np.abs(du)), 1e-12))
        u1 = np.clip(u0 + du, 0, 1)
        f1 = f(u1)
        if f1 < best_f:
            best_u, best_f = u1, f1
    if max_evals > 0 and time.perf_counter() < deadline:
        u, fv, _, _ = nelder_mead(f, best_u, step=0.03, max_evals=max_evals, deadline=deadline)
        if fv < best_f:
            best_u = u
    return space.to_theta(best_u)


# ----------------------------------------------------------------------------- statistics
def t_quantile_975(dof: int) -> float:
    """Student's t 97.5 % quantile (Cornish-Fisher expansion about the normal; < 0.1 % off for dof >= 5)."""
    z = 1.959963984540054
    v = float(dof)
    return z + (z**3 + z) / (4 * v) + (5 * z**5 + 16 * z**3 + 3 * z) / (96 * v**2) + \
        (3 * z**7 + 19 * z**5 + 17 * z**3 - 15 * z) / (384 * v**3)


def confidence_intervals(sim: Simulator, space: Space, theta: np.ndarray, dY: np.ndarray,
                         at_bound: float = 1e-3) -> np.ndarray | None:
    """95 % intervals from the Gauss-Newton covariance ``s^2 (J^T J)^-1`` of the per-trial residuals.

    ``dY`` from :func:`jacobian`.  A parameter at one of its bounds (within ``at_bound`` of
    the unit cube's edge) gets no interval (NaN) and is held fixed for the others'; None if
    ``J^T J`` of the free ones is singular (a direction the data do not determine).
    """
    rows = sim.rows
    J_u = np.vstack([np.repeat(dY[i:i + 1] / r.mean_kPa, len(r.trials_kPa), axis=0) for i, r in enumerate(rows)])
    u = space.to_unit(theta)
    free = (u > at_bound) & (u < 1 - at_bound)
    span = space.hi - space.lo
    J = (J_u / np.where(space.log, theta * span, span))[:, free]  # chain rule to SI
    r0 = residuals(sim(theta), rows)
    dof = len(r0) - int(free.sum())
    try:
        cov = float(r0 @ r0) / dof * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(cov)) or np.any(np.diag(cov) <= 0):
        return None
    half = np.full(len(theta), np.nan)
    half[free] = t_quantile_975(dof) * np.sqrt(np.diag(cov))
    return np.column_stack([theta - half, theta + half])


# ----------------------------------------------------------------------------- the calibration
@dataclass
class Calibration:
    names: list[str]
    estimate: np.ndarray
    ci95: np.ndarray | None
    sim_kPa: np.ndarray
    rows: list[Row]
    local_optima: list[LocalOptimum]
    cv_sim_kPa: np.ndarray  # each row predicted by the refit without it
    holdout_sim_kPa: np.ndarray  # the 70 psig rows predicted by the 80 psig fit
    status: str
    success: bool
    wall_s: float
    evaluations: int
    failures: int
    options: pp.PrototypeOptions
    cv_refits_moved: int  # folds whose refit left the full-data optimum (the others kept it: no better point found)
    holdout_estimate: np.ndarray
    stage_s: dict  # wall time of the stages: build, search, cv, holdout, intervals


def calibrate(names: Sequence[str] = PARAMS, starts: int = 16, polish: int = 2, max_evals: int = 100,
              cv_evals: int | None = None, holdout_evals: int | None = None, max_wall_s: float = 540.0, workers: int = 1, jit: bool = True,
              progress: Callable[[str], None] | None = None) -> Calibration:
    """Fit ``names`` to the measurements, then cross-validate and hold out the 70 psig rows.

    The wall budget is split: 55 % for the search, the rest for the validation; a stage cut
    short by the budget makes ``success`` False and says so in ``status``.  ``cv_evals``
    (default ``min(10, max_evals // 10)``) and ``holdout_evals`` (default ``max_evals // 2``)
    are the simplex evaluations of each CV refit and of the hold-out's polish.
    """
    t0 = time.perf_counter()
    say = progress or (lambda s: None)
    space = Space(list(names))
    sim = Simulator(space.names, CALIBRATED, jit=jit, workers=workers)
    rows = sim.rows
    stage = {"build": time.perf_counter() - t0}
    mark = time.perf_counter()
    search_deadline = t0 + 0.55 * max_wall_s
    say(f"search: {starts} space-filling starts, simplex polish of the best {polish}")
    optima = multistart(sim, space, None, starts, polish, search_deadline, max_evals)
    if not optima[0].converged and time.perf_counter() < search_deadline:
        optima[0] = restart(sim, space, optima[0], max_evals, search_deadline)
    best = optima[0]
    stage["search"], mark = time.perf_counter() - mark, time.perf_counter()
    say(f"  best objective {best.objective:.4g} at {dict(zip(space.names, best.theta.round(8).tolist()))}")
    deadline = t0 + max_wall_s
    dY = jacobian(sim, space, best.theta)
    cv_evals = min(10, max_evals // 10) if cv_evals is None else cv_evals
    cv = np.full(len(rows), np.nan)
    moved = 0
    for i in range(len(rows)):
        use = [j != i for j in range(len(rows))]
        th = refit(sim, space, best.theta, dY, use, cv_evals, deadline)
        moved += int(not np.array_equal(th, best.theta))
        cv[i] = sim(th)[i]
        say(f"  CV: row {i + 1}/{len(rows)} ({rows[i].supply_psig:.0f} psig, {rows[i].L2_mm} mm) predicted "
            f"{cv[i]:.3f} kPa, measured {rows[i].mean_kPa:.3f}")
    stage["cv"], mark = time.perf_counter() - mark, time.perf_counter()
    use80 = [r.supply_psig == 80 for r in rows]
    say(f"hold-out: a fresh search on the 80 psig rows ({max(starts // 2, 1)} starts), predicting 70 psig")
    th80 = multistart(sim, space, use80, max(starts // 2, 1), 1, deadline,
                      max_evals // 2 if holdout_evals is None else holdout_evals, seed=1)[0].theta
    hold = sim(th80)
    stage["holdout"], mark = time.perf_counter() - mark, time.perf_counter()
    ci = confidence_intervals(sim, space, best.theta, dY) if (best.converged and dY is not None) else None
    stage["intervals"] = time.perf_counter() - mark
    timed_out = time.perf_counter() >= deadline
    ok = best.converged and not timed_out and bool(np.all(np.isfinite(cv)))
    status = ("converged" if best.converged else f"simplex not converged within {best.evaluations} evaluations") + \
        ("; wall-time budget reached, validation incomplete" if timed_out else "")
    return Calibration(space.names, best.theta, ci, sim(best.theta), rows, optima, cv, hold, status, bool(ok),
                       time.perf_counter() - t0, sim.evaluations, sim.failures, CALIBRATED, moved, th80, stage)


def report(c: Calibration) -> dict:
    """The JSON object of ``pbc-bond calibrate --json``."""
    from .bound import provenance
    hold70 = [(r, h) for r, h in zip(c.rows, c.holdout_sim_kPa) if r.supply_psig == 70]
    hold_err = [abs(100 * (r.mean_kPa - h) / h) if abs(h) > 0.0689 else None for r, h in hold70]
    return {
        "params": c.names,
        "estimate": dict(zip(c.names, c.estimate.tolist())),
        "ci95": {n: (c.ci95[i].tolist() if c.ci95 is not None and np.all(np.isfinite(c.ci95[i])) else None)
                 for i, n in enumerate(c.names)},
        "at_bound": [n for i, n in enumerate(c.names) if c.ci95 is not None and not np.all(np.isfinite(c.ci95[i]))],
        "status": c.status, "success": c.success, "wall_s": c.wall_s,
        "mean_abs_err_vs_exp_pct": mean_abs_errors(c.sim_kPa, c.rows),
        "cv_mean_abs_err_pct": mean_abs_errors(c.cv_sim_kPa, c.rows),
        "holdout_70psig_mean_abs_err_pct": None if None in hold_err else float(np.mean(hold_err)),
        "local_optima": [{"estimate": dict(zip(c.names, o.theta.tolist())), "objective": o.objective}
                         for o in c.local_optima],
        "rows": [{"supply_psig": r.supply_psig, "L2_mm": r.L2_mm, "exp_kPa": r.mean_kPa, "sim_kPa": float(s),
                  "cv_kPa": float(v), "holdout_kPa": float(h)}
                 for r, s, v, h in zip(c.rows, c.sim_kPa, c.cv_sim_kPa, c.holdout_sim_kPa)],
        "evaluations": c.evaluations, "failed_evaluations": c.failures,
        "cv_refits_moved": c.cv_refits_moved, "stage_s": c.stage_s, "holdout_estimate": dict(zip(c.names, c.holdout_estimate.tolist())),
        "options": asdict(c.options),
        "provenance": provenance(c.options, dict(zip(c.names, c.estimate.tolist()))),
    }


def b_only_rises(jit: bool = True) -> tuple[float, np.ndarray]:
    """The b-only IPOPT fit of :mod:`pbc_fit` (80 psig means, printed model): b and the rise per measured row."""
    from . import pbc_fit as pf
    res = pf.fit_prototype(("b",), "all80", jit=jit)
    b = float(res.estimate[0])
    rises = [pp.run_event(psig_to_pa(r.supply_psig), r.L2_mm * 1e-3, b, n_out=201, rtol=1e-8).dP_tank / 1e3
             for r in measured_rows()]
    return b, np.array(rises)


def figure(c: Calibration, b_only: tuple[float, np.ndarray] | None = None, path: str | None = None):
    """Measured means with the trials' min-max, the calibrated model, the thesis's Sim and the
    b-only fit of the printed model, against L2 (80 psig filled, 70 psig open markers)."""
    from pbc_bond.plotting import pyplot, save
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 5))
    sim_of = {(t.supply_psig, t.L2_mm): t.dP_sim_kPa for t in table_3_3()}
    for psig, mk, fill in ((80, "o", None), (70, "s", "none")):
        idx = [i for i, r in enumerate(c.rows) if r.supply_psig == psig]
        idx.sort(key=lambda i: c.rows[i].L2_mm)
        L = np.array([c.rows[i].L2_mm for i in idx])
        m = np.array([c.rows[i].mean_kPa for i in idx])
        lo = m - np.array([min(c.rows[i].trials_kPa) for i in idx])
        hi = np.array([max(c.rows[i].trials_kPa) for i in idx]) - m
        ax.errorbar(L, m, yerr=[np.maximum(lo, 0), np.maximum(hi, 0)], fmt=mk, color="k", mfc=fill, capsize=3, label=f"measured, {psig} psig")
        ax.plot(L, c.sim_kPa[idx], mk + "-", color="tab:red", mfc=fill, label=f"calibrated model, {psig} psig")
        ax.plot(L, [sim_of[(psig, l)] for l in L], "d:", color="0.5", mfc=fill, label=f"thesis Sim, {psig} psig")
        if b_only is not None:
            ax.plot(L, b_only[1][idx], mk + "--", color="tab:blue", mfc=fill,
                    label=f"b-only fit (b = {b_only[0]:.3g}), {psig} psig")
    ax.set_xlabel("L2 (mm)")
    ax.set_ylabel("tank pressure rise per event (kPa)")
    est = ", ".join(f"{n} = {v:.3g}" for n, v in zip(c.names, c.estimate))
    ax.set_title(f"Calibrated prototype ({est})", fontsize=8)
    ax.grid(True, alpha=0.4)
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=7, ncol=2, loc="lower center")
    return fig if path is None else save(fig, path)
