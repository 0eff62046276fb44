"""The prototype calibrated to the measurements: a deterministic global fit and its honest validation.

Data: the per-trial tank pressure rises of the 80 psig sets (``exp_tests_80psig.csv``, six
consecutive actuations per L2, the two 91.44 mm sets merged) and the 70 psig means of Table
3-3 (six actuations each, as the protocol of III.D).  Residuals are relative to each row's
measured mean, one per trial (a 70 psig mean counts as its six trials), so the objective is
``sum_i n_i ((Sim_i - Exp_i) / Exp_i)^2`` plus the trials' own spread.

Model: :class:`~pbc_bond.models.pbc_prototype.PrototypeOptions` ``CALIBRATED`` (the exhausting
cylinder's piston, ``exhaust="piston"``), at most five parameters, each bounded by physics
(``BOUNDS``; the reasons are in docs/reproduction.md, "The calibrated prototype").

Search (:func:`search`), one procedure for every problem (the full fit, each CV fold, the
hold-out), all budgets counted in model evaluations:

1. ``starts`` points of a seeded, shifted Halton sequence in the unit cube of the bounds (log
   scale where declared), simulated once and shared by every problem (a simulation is the
   model's output, not data);
2. each problem ranks them by its *own* objective (only its own rows) and polishes its best
   ``polish`` (at least ``spread`` apart) with a bounded Levenberg-Marquardt on the per-trial
   residuals (:func:`pbc_bond.fit.levenberg.levenberg_steps`, ``polish_evals`` each), its
   Jacobian by forward differences in one batch.  casadi's exact forward sensitivities are not
   used here: on this model (the exhausting cylinder's piston, the ball's stops) CVODES fails
   on some sensitivity directions (``CV_ERR_FAILURE``) and one direction costs ~12 simulations
   where a difference costs one (docs/reproduction.md).  A polish whose start or difference
   point does not integrate is redone derivative-free (a bounded Nelder-Mead,
   :func:`pbc_bond.fit.multistart.simplex_steps`), and each problem reports how each of its
   polishes ended (``Optimum.methods``);
3. the best polish is restarted once, derivative-free, with the parameters sitting on a bound
   held there (``restart_evals``): the objective is piecewise smooth (a row switches between
   one and several reclaiming strokes as a parameter moves), and a simplex can cross a kink
   where the Gauss-Newton model stalls;
4. where the restart lowered the objective, a last Levenberg-Marquardt polish from its end
   (``polish_evals``) decides whether the point is an optimum (``converged``);
5. active-set probes of the dampings (:data:`DAMPINGS`): a damping of the optimum anywhere above
   its lower bound, or within ``probe_zone`` of its upper one, is put on that bound and the
   others polished; a probe that lowers the objective is polished once more in all parameters
   and probed again (at most ``probe_rounds`` rounds): the optima of this model differ in which
   dampings sit on their bounds;
6. compass polls from each optimum (:func:`pbc_bond.fit.compass.compass_steps`,
   ``compass_evals``): the ``2 d`` coordinate neighbours at a step that shrinks from 1e-2 to
   1e-4 of the cube, moving to a neighbour that gains more than ``COMPASS_GAIN`` (1e-6) relative.  They
   cross the kinks at which a Levenberg-Marquardt polish stops, and they decide ``converged``:
   no neighbour better at the smallest step (compass stationary).

All problems advance in lockstep (:func:`pbc_bond.fit.lockstep.lockstep`): each round's trial
points of every search form one batch, evaluated on the executors of :mod:`pbc_bond.executors`
(worker processes or a dask cluster, each holding the compiled model once).  A search's
points depend only on its own objective values, so the estimate does not depend on the
number of workers, the executor or the machine's load.  Every evaluated point is cached; the
cache is the checkpoint (``checkpoint=``): a run restarted with ``resume=True`` recomputes
nothing it has and ends with the same result.

Validation: leave-one-condition-out cross-validation (11 folds; each fold runs the full search
on the other ten rows, never sees the left-out row's data and never starts from the full-data
optimum) and the 70 psig hold-out (the full search on the 80 psig rows).  Each fold reports
its objective and the full-data optimum's objective on the same rows: the fold's search is
good enough only if it reaches that valid candidate (``success`` requires it, to 0.1 %).
Errors are the thesis's ``(Exp - Sim)/Sim``.
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from typing import Callable, Sequence

import numpy as np

from pbc_bond import Model
from pbc_bond import executors as ex
from pbc_bond.fit import Experiment, Measurement, residual_function
from pbc_bond.fit.compass import compass_steps
from pbc_bond.fit.levenberg import levenberg_steps
from pbc_bond.fit.lockstep import Search, Stopped, halton, lockstep
from pbc_bond.fit.multistart import simplex_search, simplex_steps
from pbc_bond.interrupt import interruptible
from pbc_bond.units import psig_to_pa

from . import pbc_prototype as pp
from .pbc_fit import MAX_STEP, SEGMENT, T_EVENT
from .thesis_data import Table33Row, exp_trials_80psig, table_3_3

__all__ = ["Budget", "Calibration", "Simulator", "calibrate", "report", "select", "Stopped", "halton"]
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
#: the parameters the active-set probes put on their bounds: the dampings, their lower bound from
#: anywhere in the range, their upper one within ``Budget.probe_zone``.  The data push both onto
#: the least their bounds allow (their profiles rise monotonically from it, docs/reproduction.md),
#: yet the objective has optima with a damping well inside its range (rows switching between
#: numbers of reclaiming strokes) that no polish leaves: a search perturbed in its last bit ended
#: the 66.0 mm fold at b_piston = 27.5 N s/m, objective 0.467, where b_piston on its bound scores
#: 0.350 on those rows.  The other parameters are not probed: in the committed search (13 fits)
#: none of their 35 probes (A_leak's upper, A_cv_max's and e_ceiling's lower bound; 35 of its 40)
#: lowered an objective, and they cost 1 972 of its 6 500 points; without them it ends on the
#: same 13 optima bit for bit, as do the --select candidates' searches (replayed from their
#: checkpoints).  The folds' check (each fold reaches the full optimum's objective) is what would
#: show a basin they missed.
DAMPINGS = ("b", "b_piston")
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
class CachedBatch:
    """The rise (kPa) of rows for a batch of parameter vectors, each (vector, row) computed once.

    Subclasses give :meth:`compute`; this class keeps the cache (the calibration's checkpoint):
    ``cache[vector]`` holds the rise of every row (NaN where not computed or failed) and
    ``done[vector]`` which rows were computed.  A batch may ask for only some rows of each
    vector (a cross-validation fold never reads its left-out row).  It counts the distinct
    vectors computed (``evaluations``), the row simulations (``row_evaluations``) and the
    vectors whose integration failed at some asked-for row (``failures``: an infinite objective).
    """

    def __init__(self, names: Sequence[str], rows: Sequence[Row]) -> None:
        self.names = list(names)
        self.rows = list(rows)
        self.cache: dict[tuple[float, ...], np.ndarray] = {}
        self.done: dict[tuple[float, ...], np.ndarray] = {}
        self.used: set[tuple[float, ...]] = set()  # the distinct vectors asked for (cached or not)
        self.evaluations = 0
        self.row_evaluations = 0
        self.failures = 0

    def compute(self, thetas: np.ndarray, need: np.ndarray) -> np.ndarray:  # pragma: no cover - the contract
        """Rise (kPa) per row for each row of ``thetas`` (n, len(names)) -> (n, len(rows)); only the
        entries where ``need`` (n, len(rows)) is True are read (the others may be anything)."""
        raise NotImplementedError

    def store(self, key: tuple[float, ...], values: np.ndarray, done: np.ndarray | None = None) -> None:
        """Put a vector's rises in the cache (a checkpoint's point); ``done`` None: every row."""
        self.cache[key] = np.asarray(values, float)
        self.done[key] = np.ones(len(self.rows), bool) if done is None else np.asarray(done, bool)

    def batch(self, thetas: np.ndarray, need: np.ndarray | None = None) -> np.ndarray:
        """Rise (kPa) per row, one row of the result per parameter vector (cached); ``need``
        (n, len(rows)) the rows to compute for each vector (None: all; the rest NaN unless cached)."""
        thetas = np.atleast_2d(np.asarray(thetas, float))
        keys = [tuple(float(v) for v in t) for t in thetas]
        self.used.update(keys)
        R = len(self.rows)
        want: dict[tuple[float, ...], np.ndarray] = {}
        for i, k in enumerate(keys):
            w = np.ones(R, bool) if need is None else np.asarray(need[i], bool)
            want[k] = want.get(k, np.zeros(R, bool)) | w
        todo = {k: w & ~self.done.get(k, np.zeros(R, bool)) for k, w in want.items()}
        todo = {k: w for k, w in todo.items() if w.any()}
        if todo:
            ks = list(todo)
            mask = np.array([todo[k] for k in ks])
            Y = np.asarray(self.compute(np.array(ks), mask), float).reshape(len(ks), R)
            for k, y, m in zip(ks, Y, mask):
                if k not in self.cache:
                    self.evaluations += 1
                    self.cache[k], self.done[k] = np.full(R, np.nan), np.zeros(R, bool)
                self.cache[k][m] = y[m]
                self.done[k] |= m
                self.failures += int(not np.all(np.isfinite(y[m])))
            self.row_evaluations += int(mask.sum())
        return np.array([self.cache[k] for k in keys])

    def __call__(self, theta: Sequence[float]) -> np.ndarray:
        return self.batch(np.atleast_2d(theta))[0]

    def close(self) -> None:
        """Release the workers (nothing to release here)."""


class Simulator(CachedBatch):
    """The prototype's tank pressure rise (kPa) at the measured rows, on an executor.

    One casadi Function of ``[row index; parameters]`` that integrates that row alone
    (a switch over one residual Function per row, JIT-compiled when gcc is there): a batch's
    work is split into (vector, row) tasks, so the rows a fold does not read are never
    integrated and a round of few vectors still spreads over every worker.  Evaluated serially
    here (``executor=None``), on ``workers`` processes (``"processes"``) or on a dask Client;
    each worker deserialises the Function once (:mod:`pbc_bond.executors`).  A failed
    integration gives NaN for that row.
    """

    def __init__(self, names: Sequence[str], options: pp.PrototypeOptions = CALIBRATED, jit: bool = True,
                 workers: int = 1, executor=None) -> None:
        import shutil

        import casadi as cs
        super().__init__(names, measured_rows())
        self.model = Model(pp.build(options), jit=jit and shutil.which("gcc") is not None)
        per_row = []
        for r in self.rows:
            exp = Experiment(f"{r.supply_psig:.0f}psig_{r.L2_mm:.1f}mm",
                             pp.event_conditions(psig_to_pa(r.supply_psig), r.L2_mm * 1e-3), T_EVENT,
                             [Measurement("tank.p", 0.0, 1.0, "delta")])
            R, _, _ = residual_function(self.model, self.names, [exp], max_step=MAX_STEP, segment=SEGMENT, workers=1)
            per_row.append(R)
        # Function.conditional: case k for index k < len(cases), the default (the last row) otherwise
        switch = cs.Function.conditional("rise_of_row", per_row[:-1], per_row[-1])
        x = cs.MX.sym("row_theta", 1 + len(self.names))
        self._R = cs.Function("rise_by_row", [x], [switch(x[0], x[1:])])
        if executor is None and workers > 1:
            executor = "processes"
        self._payload = None if executor is None else ex.Payload.of(self._R)
        self._pool = ex.resolve(executor, self._payload, workers)
        self.workers = self._pool.workers

    def compute(self, thetas: np.ndarray, need: np.ndarray) -> np.ndarray:
        tasks = np.argwhere(need)  # (vector, row) pairs, row-major: a vector's rows stay together
        P = np.ascontiguousarray(np.column_stack([tasks[:, 1], thetas[tasks[:, 0]]]).T)
        n = P.shape[1]
        values = np.full(n, np.nan)
        if self._pool.kind == "serial":
            size = len(self.rows)  # one isolated call per vector's rows (a Ctrl-C stops it at once)
        else:
            size = max(1, -(-n // (4 * self._pool.workers)))
        local = lambda Pc: interruptible(ex.pointwise, self._R, Pc)
        for sl, vals, _failed in ex.run_chunks(self._pool, self._payload, P, size, None, local):
            if vals is not None:
                values[sl] = np.asarray(vals, float).reshape(-1)
        Y = np.full(need.shape, np.nan)
        Y[tasks[:, 0], tasks[:, 1]] = values
        return Y / 1e3

    def close(self) -> None:
        self._pool.close()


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
class Space:
    """Bounded parameters mapped to the unit cube (log scale where declared)."""

    names: list[str]
    lo: np.ndarray = field(init=False)  # the bounds in cube coordinates (log where declared)
    hi: np.ndarray = field(init=False)
    lo_si: np.ndarray = field(init=False)  # the bounds in SI
    hi_si: np.ndarray = field(init=False)
    log: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        for n in self.names:
            if n not in BOUNDS:
                raise ValueError(f"calibration: cannot fit '{n}': choose from {sorted(BOUNDS)}")
        b = np.array([BOUNDS[n][:2] for n in self.names], float)
        self.lo_si, self.hi_si = b[:, 0], b[:, 1]
        self.log = np.array([BOUNDS[n][2] for n in self.names])
        self.lo, self.hi = np.where(self.log, np.log(b[:, 0]), b[:, 0]), np.where(self.log, np.log(b[:, 1]), b[:, 1])

    def to_theta(self, u: np.ndarray) -> np.ndarray:
        x = self.lo + np.clip(u, 0.0, 1.0) * (self.hi - self.lo)
        return np.where(self.log, np.exp(x), x)

    def inside(self, theta: np.ndarray) -> np.ndarray:
        """``theta`` clipped into the bounds: a point the search reached on a log-scale lower bound
        is ``exp(log(lo))``, which may round one unit in the last place below ``lo``."""
        return np.clip(theta, self.lo_si, self.hi_si)

    def to_unit(self, theta: np.ndarray) -> np.ndarray:
        x = np.where(self.log, np.log(theta), theta)
        return (x - self.lo) / (self.hi - self.lo)


@dataclass(frozen=True)
class Budget:
    """The search's budgets, all in model evaluations (never wall time).

    ``starts`` space-filling points shared by every problem; per problem ``polish`` local
    polishes of at most ``polish_evals`` evaluations each from its best starts (Levenberg-Marquardt
    on the per-trial residuals, a simplex where that fails), then one derivative-free active-set
    restart of ``restart_evals``.  ``xtol``: the simplex's convergence size in the unit cube (or
    ``10 xtol`` with its values within ``ftol``, relative).  The polished starts are the
    problem's best that lie at least ``spread`` apart (max-norm in the unit cube): distinct basins.
    ``probe_zone``: a parameter of a fit's optimum this close to a bound (in the unit cube) is
    probed on that bound (:func:`_probe_bounds`; 0 switches the probes off), for at most
    ``probe_rounds`` rounds while a round improves the fit.  ``compass_evals``: the last stage's
    compass polls per problem and round, for at most ``compass_rounds`` rounds of polls and
    polishes (:func:`_compass_all`; 0 switches them off, and ``converged`` is then the last
    polish's verdict).
    """

    starts: int = 48
    polish: int = 3
    polish_evals: int = 100
    restart_evals: int = 40
    xtol: float = 5e-3
    ftol: float = 1e-3
    seed: int = 0
    spread: float = 0.15
    probe_zone: float = 0.2
    probe_rounds: int = 3
    compass_evals: int = 200
    compass_rounds: int = 3

    def __post_init__(self) -> None:
        for k in ("starts", "polish", "polish_evals"):
            if not (isinstance(getattr(self, k), int) and getattr(self, k) >= 1):
                raise ValueError(f"calibration budget: {k} must be a positive integer, not {getattr(self, k)!r}")
        if not (isinstance(self.compass_rounds, int) and self.compass_rounds >= 1):
            raise ValueError(f"calibration budget: compass_rounds must be a positive integer, not {self.compass_rounds!r}")
        for k in ("restart_evals", "compass_evals"):
            if not (isinstance(getattr(self, k), int) and getattr(self, k) >= 0):
                raise ValueError(f"calibration budget: {k} must be a non-negative integer, not {getattr(self, k)!r}")


@dataclass
class Optimum:
    """The best point one problem's search found (SI), with what it took."""

    theta: np.ndarray
    objective: float
    evaluations: int  # simplex evaluations of this problem (shared starts not included)
    converged: bool
    polishes: list[float]  # the objective each polish ended at, in the order of its starts
    methods: list[str] = field(default_factory=list)  # each local search run and how it ended


@dataclass(frozen=True)
class Problem:
    """A search problem: a name and the rows whose data it may use."""

    name: str
    use: tuple[bool, ...]


def _converged(xtol: float, ftol: float) -> Callable[[list, list], bool]:
    """The simplex's stopping test: smaller than ``xtol``, or ``10 xtol`` with values within ``ftol``.

    On a rugged objective the simplex can stall at that size without contracting further."""
    def done(simplex, vals) -> bool:
        span = float(np.max(np.ptp(np.array(simplex), axis=0)))
        spread = (max(vals) - min(vals)) / max(abs(min(vals)), 1e-300)
        return span < xtol or (span < 10 * xtol and spread < ftol)
    return done


def nelder_mead(f: Callable[[np.ndarray], float], u0: np.ndarray, step: float = 0.1, max_evals: int = 60,
                xtol: float = 5e-3, ftol: float = 1e-3) -> tuple[np.ndarray, float, int, bool]:
    """One bounded simplex search on the unit cube (the calibration's stopping test); ``(u, f, evals, converged)``."""
    u, fu, n, reason = simplex_search(f, u0, step, max_evals, _converged(xtol, ftol))
    return u, fu, n, reason == "converged"


def _embedded(steps, embed: Callable[[np.ndarray], np.ndarray]):
    """A search over a face of the cube presented as a search over the cube (points mapped by ``embed``)."""
    try:
        pts = next(steps)
        while True:
            vals = yield [embed(p) for p in pts]
            pts = steps.send(vals)
    except StopIteration as stop:
        w, fw, n, reason = stop.value
        return embed(w), fw, n, reason


def spread_best(U: np.ndarray, f: np.ndarray, k: int, spread: float) -> list[int]:
    """The ``k`` best points of ``U`` by ``f``, each at least ``spread`` (max-norm, unit cube) from
    those already taken, filled with the next best if too few are that far apart."""
    order = [int(i) for i in np.argsort(f, kind="stable") if np.isfinite(f[i])]
    taken: list[int] = []
    for i in order:
        if len(taken) == k:
            break
        if all(np.max(np.abs(U[i] - U[j])) >= spread for j in taken):
            taken.append(i)
    for i in order:
        if len(taken) == k:
            break
        if i not in taken:
            taken.append(i)
    return taken


def _lm(u0: np.ndarray, evals: int, use, ftol: float) -> tuple:
    return levenberg_steps(u0, evals, ftol=ftol), (lambda y, rows, use=use: residuals(y, rows, use))


@dataclass
class Evaluate:
    """The search's model: unit-cube points to the rises of the rows each point's searches read.

    ``uses`` maps each problem to the rows its objective reads; :func:`_stage` declares them as
    its searches' ``needs``, so a fold's points never integrate the left-out row."""

    sim: CachedBatch
    space: Space
    uses: dict[str, tuple[bool, ...]]

    def __call__(self, U: np.ndarray, need: np.ndarray | None = None) -> np.ndarray:
        return self.sim.batch(np.array([self.space.to_theta(u) for u in U]), need)


def _stage(sim: CachedBatch, evaluate: Evaluate, jobs: list[tuple[str, str, object, Callable]], on_round, stop) -> list:
    """Run ``jobs`` = ``(problem, method, steps, score(y, rows))`` in lockstep; ``[(problem, method, result)]``."""
    rows = sim.rows
    res = lockstep([Search(steps, lambda y, sc=score: sc(y, rows), evaluate.uses[p]) for p, _, steps, score in jobs],
                   evaluate, on_round, stop)
    return [(p, m, r) for (p, m, _, _), r in zip(jobs, res)]


def _probe_bounds(sim, evaluate, space, problems, best, budget, uses, lm_ftol, on_round, stop, at_bound) -> None:
    """Active-set probes: each damping (:data:`DAMPINGS`) of a fit's optimum above its lower bound,
    or within ``budget.probe_zone`` of its upper one (but not on it), is put on that bound and the
    others polished (Levenberg-Marquardt, ``budget.polish_evals``); a probe that lowers the
    objective is followed by a polish of all
    parameters from its end, which decides ``converged``, and the fits a probe improved are
    probed again from their new optimum (at most ``budget.probe_rounds`` rounds).  Different
    optima of this objective differ in which bounds are active (the piston's and the ball's
    damping), which a polish from inside a basin does not cross."""
    if budget.probe_zone <= 0:
        return
    todo = [p for p in problems if best[p.name]["u"] is not None]
    for _ in range(budget.probe_rounds):
        improved = _probe_round(sim, evaluate, space, todo, best, budget, uses, lm_ftol, on_round, stop, at_bound)
        todo = [p for p in todo if p.name in improved]
        if not todo:
            break


def _probe_round(sim, evaluate, space, problems, best, budget, uses, lm_ftol, on_round, stop, at_bound) -> set[str]:
    """One round of :func:`_probe_bounds`; the names of the fits it improved."""
    probes = []
    for p in problems:
        u0 = best[p.name]["u"]
        for j, uj in enumerate(u0):
            if space.names[j] not in DAMPINGS:
                continue
            for edge, near in ((0.0, at_bound < uj < 1.0), (1.0, 1 - budget.probe_zone < uj < 1 - at_bound)):
                if not near:
                    continue
                start = u0.copy()
                start[j] = edge
                free = np.arange(len(u0)) != j

                def embed(w, start=start, free=free):
                    u = start.copy()
                    u[free] = w
                    return u
                steps, score = _lm(start[free], budget.polish_evals, uses[p.name], lm_ftol)
                probes.append((p.name, f"bound probe {space.names[j]}={'upper' if edge else 'lower'}",
                               _embedded(steps, embed), score))
    improved: dict[str, np.ndarray] = {}
    for name, method, (u, fu, n, reason) in _stage(sim, evaluate, probes, on_round, stop):
        b = best[name]
        b["n"] += n
        gain = b["f"] - fu
        b["how"].append(f"{method}: {reason}" + (f" ({gain:.3g} lower)" if gain > 0 else " (no gain)"))
        if gain > 0:
            b.update(u=u, f=fu, ok=reason == "converged")
            improved[name] = u
    _polish_all(sim, evaluate, best, improved, "levenberg-marquardt after probe", budget, uses, lm_ftol, on_round, stop)
    return set(improved)


def _polish_all(sim, evaluate, best, starts: dict, label: str, budget, uses, lm_ftol, on_round, stop) -> None:
    """A Levenberg-Marquardt polish of all parameters from ``starts[name]`` for each fit named; it
    replaces the fit's optimum when no worse and decides ``converged``."""
    finals = [(name, label, *_lm(u, budget.polish_evals, uses[name], lm_ftol)) for name, u in starts.items()]
    for name, method, (u, fu, n, reason) in _stage(sim, evaluate, finals, on_round, stop):
        b = best[name]
        b["n"] += n
        b["how"].append(f"{method}: {reason}")
        if fu <= b["f"]:
            b.update(u=u, f=fu, ok=reason == "converged")


#: a compass poll's gain counts above this, relative: the sums' rounding, not the objective's
#: integration noise (~1e-4 relative next to an optimum, measured): a lower value found is a real
#: evaluation, and the polls' budget bounds what following such gains can cost
COMPASS_GAIN = 1e-6


def _compass_all(sim, evaluate, problems, best, budget, nm_score, uses, lm_ftol, on_round, stop) -> None:
    """The last stage: compass polls (:func:`pbc_bond.fit.compass.compass_steps`, at most
    ``budget.compass_evals``, steps 1e-2 down to 1e-4 of the unit cube, a gain counting above
    :data:`COMPASS_GAIN` relative) from each fit's optimum.  They cross the kinks at which a
    Levenberg-Marquardt polish stops (its damping passing 1e6).  Where they moved the point, a
    Levenberg-Marquardt polish follows (along a valley no coordinate step descends), and where
    that gains, the polls again: at most ``budget.compass_rounds`` rounds, always ending with
    the polls, which decide ``converged`` (compass stationary, or not)."""
    if budget.compass_evals <= 0:
        return
    todo = [p.name for p in problems if best[p.name]["u"] is not None]
    for k in range(budget.compass_rounds):
        moved = _poll(sim, evaluate, todo, best, budget, nm_score, uses, COMPASS_GAIN, on_round, stop)
        if not moved or k == budget.compass_rounds - 1:
            return
        todo = _polish_gains(sim, evaluate, best, moved, budget, uses, lm_ftol, on_round, stop)
        if not todo:
            return


def _poll(sim, evaluate, names, best, budget, nm_score, uses, noise, on_round, stop) -> list[str]:
    """One round of compass polls for the fits named; the names of those it lowered."""
    jobs = [(name, "compass", compass_steps(best[name]["u"], best[name]["f"], max_evals=budget.compass_evals,
                                            noise=noise), nm_score(uses[name])) for name in names]
    moved = []
    for name, method, c in _stage(sim, evaluate, jobs, on_round, stop):
        b = best[name]
        b["n"] += c.evaluations
        gain = b["f"] - c.f
        b["how"].append(f"{method}: {'stationary' if c.stationary else 'budget'} at step {c.mesh:.2g}"
                        + (f" ({gain:.3g} lower)" if gain > 0 else " (no gain)"))
        b.update(u=c.x, f=c.f, ok=c.stationary)
        if gain > 0:
            moved.append(name)
    return moved


def _polish_gains(sim, evaluate, best, names, budget, uses, noise, on_round, stop) -> list[str]:
    """A Levenberg-Marquardt polish from each named fit's point; it replaces the point only where it
    lowers the objective by more than ``noise`` relative.  The names of those it lowered."""
    jobs = [(name, "levenberg-marquardt after compass", *_lm(best[name]["u"], budget.polish_evals, uses[name], noise))
            for name in names]
    gained = []
    for name, method, (u, fu, n, reason) in _stage(sim, evaluate, jobs, on_round, stop):
        b = best[name]
        b["n"] += n
        lower = fu < b["f"] - noise * abs(b["f"])
        b["how"].append(f"{method}: {reason}" + (f" ({b['f'] - fu:.3g} lower)" if lower else " (no gain)"))
        if lower:
            b.update(u=u, f=fu)
            gained.append(name)
    return gained


def search(sim: CachedBatch, space: Space, problems: Sequence[Problem], budget: Budget,
           on_round: Callable[[int, int], None] | None = None,
           stop: Callable[[], bool] | None = None, at_bound: float = 1e-3) -> dict[str, Optimum]:
    """The global search (module docstring) for every problem at once; ``{name: Optimum}``."""
    rows = sim.rows
    evaluate = Evaluate(sim, space, {p.name: p.use for p in problems})
    U0 = halton(budget.starts, len(space.names), budget.seed)
    Y0 = evaluate(U0)
    done = _converged(budget.xtol, budget.ftol)
    nm_score = lambda use: (lambda y, rows, use=use: objective(y, rows, use))
    lm_ftol = budget.ftol / 10  # a polish's last gain below a tenth of the folds' 0.1 % check
    starts: dict[str, list[int]] = {}
    jobs = []
    for p in problems:
        f0 = np.array([objective(y, rows, p.use) for y in Y0])
        starts[p.name] = spread_best(U0, f0, budget.polish, budget.spread)
        for i in starts[p.name]:
            jobs.append((p.name, "levenberg-marquardt", *_lm(U0[i], budget.polish_evals, p.use, lm_ftol)))
    polished = _stage(sim, evaluate, jobs, on_round, stop)
    # derivative-free where the gradient polish failed (a difference point did not integrate)
    uses = {p.name: p.use for p in problems}
    fallback = [(name, "nelder-mead", simplex_steps(U0[i], 0.08, budget.polish_evals, done), nm_score(uses[name]))
                for (name, _, res), i in zip(polished, [i for p in problems for i in starts[p.name]])
                if res[3] == "failed"]
    polished += _stage(sim, evaluate, fallback, on_round, stop)
    best: dict[str, dict] = {}
    for name, method, (u, fu, n, reason) in polished:
        b = best.setdefault(name, {"u": None, "f": math.inf, "n": 0, "ok": False, "pol": [], "how": []})
        b["n"] += n
        b["pol"].append(float(fu))
        b["how"].append(f"{method}: {reason}")
        if fu < b["f"]:
            b.update(u=u, f=fu, ok=reason == "converged")
    restarts = []
    for p in problems:
        u0 = best[p.name]["u"]
        free = None if u0 is None else (u0 > at_bound) & (u0 < 1 - at_bound)
        if budget.restart_evals <= 0 or free is None or not free.any():
            continue

        def embed(w, u0=u0, free=free):
            u = u0.copy()
            u[free] = w
            return u
        restarts.append((p.name, "nelder-mead restart",
                         _embedded(simplex_steps(u0[free], 0.02, budget.restart_evals, done), embed),
                         nm_score(p.use)))
    moved = []
    for name, method, (u, fu, n, reason) in _stage(sim, evaluate, restarts, on_round, stop):
        b = best[name]
        b["n"] += n
        b["how"].append(f"{method}: {reason}" + (f" ({b['f'] - fu:.3g} lower)" if fu < b["f"] else " (no gain)"))
        if fu < b["f"]:
            b.update(u=u, f=fu, ok=reason == "converged")
            moved.append(name)
    # where the simplex moved the point, a last gradient polish from there says whether it is an optimum
    _polish_all(sim, evaluate, best, {name: best[name]["u"] for name in moved}, "levenberg-marquardt final",
                budget, uses, lm_ftol, on_round, stop)
    _probe_bounds(sim, evaluate, space, problems, best, budget, uses, lm_ftol, on_round, stop, at_bound)
    _compass_all(sim, evaluate, problems, best, budget, nm_score, uses, lm_ftol, on_round, stop)
    return {name: Optimum(space.inside(space.to_theta(b["u"])) if b["u"] is not None else np.full(len(space.names), np.nan),
                          float(b["f"]), int(b["n"]), bool(b["ok"]), b["pol"], b["how"])
            for name, b in best.items()}


def residuals(y: np.ndarray, rows: Sequence[Row], use: Sequence[bool] | None = None) -> np.ndarray:
    """Per-trial relative residuals ``(Sim - trial) / Exp_mean`` of the rows in ``use``."""
    return np.concatenate([(y[i] - np.asarray(r.trials_kPa)) / r.mean_kPa for i, r in enumerate(rows)
                           if use is None or use[i]])


def jacobian(sim: CachedBatch, space: Space, theta: np.ndarray, step: float = 0.02) -> np.ndarray | None:
    """d(rise per row)/d(unit-cube coordinate) at ``theta`` by forward differences (None if a run fails)."""
    u0 = space.to_unit(theta)
    h = np.where(u0 + step <= 1, step, -step)
    us = [u0] + [u0 + np.where(np.arange(len(u0)) == j, h[j], 0.0) for j in range(len(u0))]
    Y = sim.batch(np.array([space.to_theta(u) for u in us]))
    if not np.all(np.isfinite(Y)):
        return None
    return np.column_stack([(Y[j + 1] - Y[0]) / h[j] for j in range(len(u0))])


# ----------------------------------------------------------------------------- statistics
def t_quantile_975(dof: int) -> float:
    """Student's t 97.5 % quantile (Cornish-Fisher expansion about the normal; < 0.1 % off for dof >= 5)."""
    z = 1.959963984540054
    v = float(dof)
    return z + (z**3 + z) / (4 * v) + (5 * z**5 + 16 * z**3 + 3 * z) / (96 * v**2) + \
        (3 * z**7 + 19 * z**5 + 17 * z**3 - 15 * z) / (384 * v**3)


@dataclass
class Statistics:
    """Gauss-Newton statistics at the full-data optimum (SI).

    ``ci95`` (n, 2) with NaN rows for parameters on a bound (held fixed); ``correlation`` of the
    free ones (NaN elsewhere); ``band_kPa`` the 95 % half-width of each row's predicted rise
    (linearised: ``t sqrt(diag(J C J^T))``).  None members: ``J^T J`` singular.
    """

    ci95: np.ndarray | None
    correlation: np.ndarray | None
    band_kPa: np.ndarray | None


def statistics(sim: CachedBatch, space: Space, theta: np.ndarray, dY: np.ndarray | None,
               at_bound: float = 1e-3) -> Statistics:
    """95 % intervals, correlations and the prediction band from ``s^2 (J^T J)^-1`` of the
    per-trial residuals; ``dY`` from :func:`jacobian`.  A parameter within ``at_bound`` of its
    unit-cube edge gets no interval and is held fixed for the others'."""
    if dY is None:
        return Statistics(None, None, None)
    rows = sim.rows
    J_u = np.vstack([np.repeat(dY[i:i + 1] / r.mean_kPa, len(r.trials_kPa), axis=0) for i, r in enumerate(rows)])
    u = space.to_unit(theta)
    free = (u > at_bound) & (u < 1 - at_bound)
    span = space.hi - space.lo
    dtheta_du = np.where(space.log, theta * span, span)
    J = (J_u / dtheta_du)[:, free]  # chain rule to SI
    r0 = residuals(sim(theta), rows)
    dof = len(r0) - int(free.sum())
    try:
        cov = float(r0 @ r0) / dof * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        return Statistics(None, None, None)
    if not np.all(np.isfinite(cov)) or np.any(np.diag(cov) <= 0):
        return Statistics(None, None, None)
    t = t_quantile_975(dof)
    half = np.full(len(theta), np.nan)
    half[free] = t * np.sqrt(np.diag(cov))
    sd = np.sqrt(np.diag(cov))
    corr = np.full((len(theta), len(theta)), np.nan)
    corr[np.ix_(free, free)] = cov / np.outer(sd, sd)
    dY_si = (dY / dtheta_du)[:, free]
    band = t * np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", dY_si, cov, dY_si), 0.0))
    return Statistics(np.column_stack([theta - half, theta + half]), corr, band)


# ----------------------------------------------------------------------------- the calibration
def reached(objective_value: float, reference: float) -> bool:
    """A search reached a valid candidate's objective on its rows (to 0.1 %): the check each fold's
    and the hold-out's search must pass against the full-data optimum."""
    return objective_value <= reference * 1.001


@dataclass
class Fold:
    """One leave-one-condition-out fold: the left-out row, its prediction and the search's check."""

    supply_psig: float
    L2_mm: float
    measured_kPa: float
    predicted_kPa: float
    fold_objective: float
    full_optimum_fold_objective: float
    estimate: np.ndarray
    converged: bool
    methods: list[str] = field(default_factory=list)

    @property
    def reached(self) -> bool:
        """The fold's search reached the full-data optimum's objective on the fold (to 0.1 %)."""
        return reached(self.fold_objective, self.full_optimum_fold_objective)

    def as_dict(self, names: Sequence[str]) -> dict:
        return {"supply_psig": self.supply_psig, "L2_mm": self.L2_mm, "measured_kPa": self.measured_kPa,
                "predicted_kPa": self.predicted_kPa, "fold_objective": self.fold_objective,
                "full_optimum_fold_objective": self.full_optimum_fold_objective,
                "reached_full_optimum": self.reached, "converged": self.converged,
                "estimate": dict(zip(names, self.estimate.tolist())), "local_searches": self.methods}


@dataclass
class Calibration:
    names: list[str]
    estimate: np.ndarray
    stats: Statistics
    sim_kPa: np.ndarray
    rows: list[Row]
    optimum: Optimum
    folds: list[Fold]
    holdout: Optimum
    holdout_sim_kPa: np.ndarray  # every row predicted by the 80 psig fit (its 70 psig rows are the hold-out)
    status: str
    success: bool
    wall_s: float
    evaluations: int  # distinct parameter vectors the result needed (from the checkpoint or computed now)
    evaluations_this_run: int
    row_simulations_this_run: int  # (vector, measured condition) integrations computed now
    failures: int
    options: pp.PrototypeOptions
    budget: Budget
    workers: int
    #: the full-data optimum's objective on the hold-out's (80 psig) rows: a valid candidate for the
    #: hold-out's search, which must reach it (to 0.1 %) as a fold's must reach its own
    holdout_full_optimum_objective: float = math.nan

    @property
    def ci95(self) -> np.ndarray | None:
        return self.stats.ci95

    @property
    def cv_sim_kPa(self) -> np.ndarray:
        return np.array([f.predicted_kPa for f in self.folds])


def problems(rows: Sequence[Row]) -> list[Problem]:
    """The full fit, one leave-one-condition-out fold per row, and the 80 psig fit (the hold-out)."""
    n = len(rows)
    out = [Problem("full", (True,) * n)]
    out += [Problem(f"fold{i}", tuple(j != i for j in range(n))) for i in range(n)]
    out.append(Problem("holdout", tuple(r.supply_psig == 80 for r in rows)))
    return out


class Checkpoint:
    """The calibration's evaluated points, written atomically (:func:`pbc_bond.io.write_json`).

    The points are model outputs (the rise at each row for a parameter vector), valid for any
    budget and seed of the same model: a run resumed with other budgets reuses them and computes
    only what it lacks (the Halton starts and each simplex's first steps are prefixes of a
    larger budget's).  The file records its parameters, options and budget; resuming with other
    parameters or options is refused by name.  ``every_s`` spaces the writes (wall time decides
    only *when* the file is written, never what is computed).
    """

    FORMAT = "pbc-bond calibrate checkpoint 2"  # 2: rows not computed (a fold's left-out row) are null
    READS = ("pbc-bond calibrate checkpoint 1", FORMAT)

    def __init__(self, path, config: dict, every_s: float = 5.0) -> None:
        self.path, self.config, self.every_s = path, config, every_s
        self._last = -math.inf

    def load(self, sim: CachedBatch) -> int:
        """Fill ``sim``'s cache from the file; the number of points read."""
        import json
        from pbc_bond.errors import ParameterError
        try:
            with open(self.path) as fh:
                data = json.load(fh)
        except FileNotFoundError:
            raise ParameterError(f"calibrate --resume: checkpoint {self.path} does not exist; run without "
                                 "--resume first") from None
        except (OSError, ValueError) as exc:
            raise ParameterError(f"calibrate --resume: checkpoint {self.path} is unreadable ({exc}); delete it "
                                 "and run without --resume") from None
        same = lambda k: (data.get("config") or {}).get(k) == self.config[k]
        if data.get("format") not in self.READS or not (same("params") and same("options")):
            raise ParameterError(f"calibrate --resume: checkpoint {self.path} belongs to another model "
                                 f"({data.get('config')}); resume with its parameters and options, or run "
                                 "without --resume")
        d = len(sim.names)
        for p in data["points"]:
            vals = p[d:]
            sim.store(tuple(float(v) for v in p[:d]), np.array([math.nan if v is None else float(v) for v in vals]),
                      np.array([v is not None for v in vals]))
        return len(data["points"])

    def save(self, sim: CachedBatch, force: bool = False) -> None:
        now = time.perf_counter()
        if not force and now - self._last < self.every_s:
            return
        from pbc_bond.io import write_json
        pts = [list(k) + [float(v) if ok else None for v, ok in zip(y, sim.done[k])] for k, y in sim.cache.items()]
        write_json(self.path, {"format": self.FORMAT, "config": self.config, "points": pts}, indent=None,
                   what="--checkpoint")
        self._last = now


def calibrate(names: Sequence[str] = PARAMS, budget: Budget = Budget(), options: pp.PrototypeOptions = CALIBRATED,
              workers: int = 1, executor=None, jit: bool = True, max_wall_s: float | None = None,
              checkpoint=None, resume: bool = False, progress: Callable[[str], None] | None = None,
              simulator: CachedBatch | None = None, checkpoint_every_s: float = 5.0) -> Calibration:
    """Fit ``names`` to the measurements and validate honestly (module docstring).

    Parameters
    ----------
    budget : Budget
        The search's budgets (model evaluations); the same budget and seed give the same result.
    workers, executor
        Where the batches run: ``executor=None`` with ``workers > 1`` means ``"processes"``; a dask
        Client is accepted (:func:`pbc_bond.executors.resolve`).
    max_wall_s : float, optional
        A cap: past it the run raises :class:`Stopped` (no result; the checkpoint keeps the work).
    checkpoint, resume
        The checkpoint file's path; ``resume`` reads it first (same configuration required).
        ``checkpoint_every_s`` spaces its writes (it decides when the file is written, never
        what is computed).
    simulator : CachedBatch, optional
        The model to fit (default: :class:`Simulator` of ``names`` and ``options``); tests pass a
        cheap synthetic one.
    """
    t0 = time.perf_counter()
    say = progress or (lambda s: None)
    space = Space(list(names))
    own = simulator is None
    sim = Simulator(space.names, options, jit=jit, workers=workers, executor=executor) if own else simulator
    try:
        return _calibrate(sim, space, budget, options, t0, say, max_wall_s, checkpoint, resume, checkpoint_every_s)
    finally:
        if own:
            sim.close()


def _calibrate(sim, space, budget, options, t0, say, max_wall_s, checkpoint, resume, every_s) -> Calibration:
    rows = sim.rows
    config = {"params": space.names, "options": asdict(options), "budget": asdict(budget)}
    ck = None if checkpoint is None else Checkpoint(checkpoint, config, every_s)
    if ck is not None and resume:
        say(f"resume: {ck.load(sim)} evaluated points read from {checkpoint}")
    before, rows_before = sim.evaluations, sim.row_evaluations
    sim.used = set()
    stop = None if max_wall_s is None else (lambda: time.perf_counter() - t0 > max_wall_s)

    def on_round(k, live):
        if ck is not None:
            ck.save(sim)
        if k % 10 == 0:
            say(f"  round {k}: {live} searches running, {len(sim.cache)} points evaluated, "
                f"{time.perf_counter() - t0:.0f} s")
    probs = problems(rows)
    say(f"search: {budget.starts} shared starts; per problem ({len(probs)}: full, {len(rows)} folds, hold-out) "
        f"{budget.polish} Levenberg-Marquardt polishes of <= {budget.polish_evals} evaluations and a restart of <= "
        f"{budget.restart_evals}")
    opt = search(sim, space, probs, budget, on_round, stop)
    best = opt["full"]
    dY = jacobian(sim, space, best.theta)
    stats = statistics(sim, space, best.theta, dY)
    y_best = sim(best.theta)
    folds = []
    for i, r in enumerate(rows):
        o = opt[f"fold{i}"]
        use = probs[1 + i].use
        folds.append(Fold(r.supply_psig, r.L2_mm, r.mean_kPa, float(sim(o.theta)[i]), o.objective,
                          objective(y_best, rows, use), o.theta, o.converged, o.methods))
    hold = opt["holdout"]
    y_hold = sim(hold.theta)
    hold_reference = objective(y_best, rows, probs[-1].use)
    if ck is not None:  # after the last evaluation: a resumed finished run recomputes nothing
        ck.save(sim, force=True)
    short = [f"{f.L2_mm} mm at {f.supply_psig:.0f} psig ({f.fold_objective:.4g} > {f.full_optimum_fold_objective:.4g})"
             for f in folds if not f.reached]
    problems_left = []
    if not best.converged:
        problems_left.append(f"full-data search not converged within {best.evaluations} evaluations ({best.methods[-1] if best.methods else 'no local search'})")
    if short:
        problems_left.append("fold search short of the full-data optimum on the fold: " + ", ".join(short))
    if not reached(hold.objective, hold_reference):
        problems_left.append(f"hold-out search short of the full-data optimum on the 80 psig rows "
                             f"({hold.objective:.4g} > {hold_reference:.4g})")
    if not np.all(np.isfinite(y_best)):
        problems_left.append("the model failed at the optimum")
    ok = not problems_left
    status = ("converged; every fold and the hold-out reached the full-data optimum's objective on their rows"
              if ok else "; ".join(problems_left))
    return Calibration(space.names, best.theta, stats, y_best, rows, best, folds, hold, y_hold, status, ok,
                       time.perf_counter() - t0, len(sim.used), sim.evaluations - before,
                       sim.row_evaluations - rows_before, sim.failures, options,
                       budget, getattr(sim, "workers", 1), hold_reference)


def _pct(x) -> float | None:
    return None if x is None else float(x)


def holdout_error(c: Calibration) -> float | None:
    """Mean |(Exp - Sim)/Sim| (%) of the 70 psig rows predicted by the fit to the 80 psig rows."""
    hold = [(r, h) for r, h in zip(c.rows, c.holdout_sim_kPa) if r.supply_psig == 70]
    errs = [abs(100 * (r.mean_kPa - h) / h) if abs(h) > 0.0689 else None for r, h in hold]
    return None if (not errs or None in errs) else float(np.mean(errs))


def report(c: Calibration) -> dict:
    """The JSON object of ``pbc-bond calibrate --json``."""
    from .bound import provenance
    ci = c.stats.ci95
    corr = c.stats.correlation
    return {
        "params": c.names,
        "estimate": dict(zip(c.names, c.estimate.tolist())),
        "ci95": {n: (ci[i].tolist() if ci is not None and np.all(np.isfinite(ci[i])) else None)
                 for i, n in enumerate(c.names)},
        "at_bound": [n for i, n in enumerate(c.names) if ci is not None and not np.all(np.isfinite(ci[i]))],
        "correlation": None if corr is None else
        {a: {b: (None if not np.isfinite(corr[i, j]) else float(corr[i, j])) for j, b in enumerate(c.names)}
         for i, a in enumerate(c.names)},
        "status": c.status, "success": c.success, "wall_s": c.wall_s,
        "mean_abs_err_vs_exp_pct": mean_abs_errors(c.sim_kPa, c.rows),
        "cv_mean_abs_err_pct": mean_abs_errors(c.cv_sim_kPa, c.rows),
        "holdout_70psig_mean_abs_err_pct": holdout_error(c),
        "objective": c.optimum.objective,
        "local_optima": [{"estimate": dict(zip(c.names, c.estimate.tolist())), "objective": c.optimum.objective}],
        "polish_objectives": c.optimum.polishes,
        "cv_folds": [f.as_dict(c.names) for f in c.folds],
        "rows": [{"supply_psig": r.supply_psig, "L2_mm": r.L2_mm, "exp_kPa": r.mean_kPa, "sim_kPa": float(s),
                  "cv_kPa": float(f.predicted_kPa), "holdout_kPa": float(h),
                  "band95_kPa": None if c.stats.band_kPa is None else float(c.stats.band_kPa[i])}
                 for i, (r, s, f, h) in enumerate(zip(c.rows, c.sim_kPa, c.folds, c.holdout_sim_kPa))],
        "evaluations": c.evaluations, "evaluations_this_run": c.evaluations_this_run,
        "row_simulations_this_run": c.row_simulations_this_run, "failed_evaluations": c.failures,
        "budget": asdict(c.budget), "workers": c.workers,
        "search": "shared Halton starts; per problem bounded Levenberg-Marquardt polishes (forward-difference "
                  "Jacobians; a Nelder-Mead simplex where a polish fails) and a derivative-free active-set "
                  "restart; all problems in lockstep on the executors",
        "local_searches": c.optimum.methods,
        "holdout_estimate": dict(zip(c.names, c.holdout.theta.tolist())),
        "holdout": {"objective": c.holdout.objective, "full_optimum_objective": c.holdout_full_optimum_objective,
                    "reached_full_optimum": reached(c.holdout.objective, c.holdout_full_optimum_objective),
                    "converged": c.holdout.converged, "local_searches": c.holdout.methods},
        "options": asdict(c.options),
        "provenance": provenance(c.options, dict(zip(c.names, c.estimate.tolist()))),
    }


#: the candidate models of ``calibrate --select``: (parameters, options).  The printed model's
#: fixed exhaust with ``b`` alone is the thesis's own tuning (III.C); against it, the piston's
#: exhaust with ``b`` alone, the two areas (leak, check valve) that the five-parameter fit
#: determines best, and all five (docs/reproduction.md §3.5).
CANDIDATES: tuple[tuple[tuple[str, ...], pp.PrototypeOptions], ...] = (
    (("b",), pp.PrototypeOptions()),
    (("b",), CALIBRATED),
    (("A_leak", "A_cv_max"), CALIBRATED),
    (PARAMS, CALIBRATED),
)


def candidate_checkpoint(base, names: Sequence[str], options: pp.PrototypeOptions) -> str | None:
    """The checkpoint file of one ``--select`` candidate: ``base`` with the candidate in its name."""
    if base is None:
        return None
    import os
    stem, ext = os.path.splitext(str(base))
    return f"{stem}.{'+'.join(names)}.{options.exhaust}{ext or '.json'}"


def select(candidates=CANDIDATES, budget: Budget = Budget(), workers: int = 1, executor=None, jit: bool = True,
           progress: Callable[[str], None] | None = None, max_wall_s: float | None = None,
           make_simulator: Callable[[Sequence[str], pp.PrototypeOptions], CachedBatch] | None = None,
           checkpoint=None, resume: bool = False) -> list[dict]:
    """Each candidate model calibrated and cross-validated with the same search; ``model_selection`` rows,
    best honest CV (recommended rows) first.  ``make_simulator(names, options)`` replaces the
    prototype (tests).  ``checkpoint``: each candidate keeps its own checkpoint beside it
    (:func:`candidate_checkpoint`); ``resume`` continues each from its file where there is one."""
    import os
    say = progress or (lambda s: None)
    out = []
    t0 = time.perf_counter()
    for names, options in candidates:
        say(f"candidate {list(names)} ({options.exhaust} exhaust)")
        left = None if max_wall_s is None else max_wall_s - (time.perf_counter() - t0)
        sim = None if make_simulator is None else make_simulator(names, options)
        ck = candidate_checkpoint(checkpoint, names, options)
        c = calibrate(names, budget, options, workers, executor, jit, left, ck,
                      resume and ck is not None and os.path.exists(ck), progress=None, simulator=sim)
        out.append({"params": list(names), "options": asdict(options),
                    "in_sample_pct": mean_abs_errors(c.sim_kPa, c.rows), "cv_pct": mean_abs_errors(c.cv_sim_kPa, c.rows),
                    "holdout_70psig_pct": holdout_error(c), "objective": c.optimum.objective,
                    "estimate": dict(zip(c.names, c.estimate.tolist())), "success": c.success, "status": c.status,
                    "evaluations": c.evaluations, "evaluations_this_run": c.evaluations_this_run, "wall_s": c.wall_s,
                    "cv_folds": [f.as_dict(c.names) for f in c.folds]})
        say(f"  in-sample {out[-1]['in_sample_pct']}, CV {out[-1]['cv_pct']}, {c.evaluations_this_run} "
            f"evaluations, {c.wall_s:.0f} s")
    key = lambda r: math.inf if r["cv_pct"]["recommended"] is None else r["cv_pct"]["recommended"]
    return sorted(out, key=key)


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
