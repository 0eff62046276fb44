"""Design optimisation: the best parameters of a model for an objective, with exact sensitivities.

:func:`optimise` maximises (or minimises) a function of the model's series at ``t_end`` over a
box of design parameters, subject to constraints on other such functions.  The objective is a
casadi expression of the parameters through the integrator, so IPOPT gets exact first
derivatives (CVODES/IDAS forward sensitivities) and a limited-memory Hessian.  Global search is
the calibration's machinery (:mod:`pbc_bond.fit.multistart`): a space-filling screen of the box
(Latin-hypercube points and the box centre) evaluated on worker processes, IPOPT from the best
few, every distinct local optimum reported.  The answer is never worse than the best screened
point: where the screen found a better design than every local search, that design is the
answer, and the run is reported as not converged.  A run stopped early (its wall-time budget,
IPOPT's iteration limit) is not converged either: ``success`` is False and ``status`` starts with
``"not converged: "``.  :func:`verify_grid` evaluates the same objective on a brute-force grid
inside the same bounds.
"""
from __future__ import annotations

import io
import math
import time
from contextlib import redirect_stdout
from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

import casadi as cs
import numpy as np

from .errors import ParameterError
from .fit.compass import compass_search
from .fit.iteration import IterationCallback
from .fit.multistart import latin_hypercube, screen
from .fit.shooting import FORWARD
from .interrupt import Deadline, raise_if_interrupted, sigint_guard
from .simulate import Model, SolverOptions

Expr = Callable[[Mapping[str, cs.MX]], cs.MX]


@dataclass
class DesignOptimum:
    """One local optimum: the design (SI), the objective there, IPOPT's status, which bounds it
    sits on."""

    design: dict
    objective: float
    status: str
    success: bool
    on_bound: list[str]
    #: where IPOPT stalled on a kink: the compass certificate (:mod:`pbc_bond.fit.compass`):
    #: ``{"stationary", "mesh", "evaluations", "slopes": {name: [left, right]}}``, the one-sided
    #: slopes of the objective in its units per SI unit of the parameter
    certificate: dict | None = None

    def as_dict(self) -> dict:
        return {"design": self.design, "objective": self.objective, "status": self.status,
                "success": self.success, "on_bound": self.on_bound, "certificate": self.certificate}


@dataclass
class Screen:
    """The space-filling screen that precedes the local searches."""

    points: int
    evaluated: int
    failed: int
    best_objective: float
    best_design: dict

    def as_dict(self) -> dict:
        best = self.best_objective if math.isfinite(self.best_objective) else None
        return {"points": self.points, "evaluated": self.evaluated, "failed": self.failed,
                "best_objective": best, "best_design": self.best_design}


@dataclass
class OptimiseResult:
    """Outcome of :func:`optimise`: the best design found, every local optimum (best first).

    ``success`` means a local search converged (IPOPT's own test) at the answer and the run was
    not stopped early; otherwise ``status`` starts with ``"not converged: "`` and says why (the
    budget, the iteration limit, a screened point better than every local optimum).  The answer
    is never worse than ``screen.best_objective``."""

    design: dict
    objective_value: float
    success: bool
    status: str
    on_bound: list[str]
    local_optima: list[DesignOptimum]
    wall_s: float
    maximise: bool
    objective_function: cs.Function = field(repr=False, default=None)
    names: list[str] = field(default_factory=list)
    bounds: np.ndarray | None = None
    screen: Screen | None = None

    def verify_grid(self, n: int = 225, workers: int = 2) -> dict:
        """The objective on a full-factorial grid of about ``n`` points inside the same bounds:
        ``{"grid_best_objective", "grid_best_design", "points"}`` (failed points skipped)."""
        return verify_grid(self.objective_function, self.names, self.bounds, n, self.maximise, workers)

    def as_dict(self) -> dict:
        return {"design": self.design, "objective_value": self.objective_value, "success": self.success,
                "status": self.status, "on_bound": self.on_bound, "wall_s": self.wall_s,
                "local_optima": [o.as_dict() for o in self.local_optima],
                "screen": None if self.screen is None else self.screen.as_dict()}


def design_function(model: Model, objective: str | Expr, design: Sequence[str], t_end: float,
                    fixed: Mapping[str, float] | None = None, outputs: Sequence[str] = (),
                    constraints: Sequence[tuple[str | Expr, float, float]] = (), rtol: float = 1e-8,
                    atol: float = 1e-8, max_step: float | None = None) -> tuple[cs.Function, cs.Function | None]:
    """``(J, G)``: the objective and the constraint functions of the design vector (SI).

    ``objective`` and each constraint expression are a series name (its value at ``t_end``) or a
    callable ``f(values) -> MX`` of ``{name: value at t_end}`` for the names in ``outputs``."""
    exprs = [objective] + [c[0] for c in constraints]
    names = sorted({e for e in exprs if isinstance(e, str)} | set(outputs))
    if not names:
        raise ParameterError("optimise: name the outputs the objective uses (outputs=[...])")
    kinds = [model.locate(n)[0] for n in names]
    th = cs.MX.sym("design", len(design))
    cols = [cs.MX(float(v)) for v in model.parameters(fixed)]
    for k, n in enumerate(design):
        cols[model.p_index[n]] = th[k]
    P = cs.vertcat(*cols)
    traj = model.trajectory(P, [0.0, t_end], SolverOptions(rtol, atol, 200000, max_step), quad="quadrature" in kinds)
    values = {n: r[-1] for n, r in zip(names, model.series(traj, P, names))}
    ev = lambda e: values[e] if isinstance(e, str) else e(values)
    J = cs.Function("objective", [th], [ev(objective)], FORWARD)
    G = cs.Function("constraints", [th], [cs.vertcat(*[ev(c[0]) for c in constraints])], FORWARD) \
        if constraints else None
    return J, G


def optimise(model: Model, objective: str | Expr, design: Mapping[str, tuple[float, float]], t_end: float,
             fixed: Mapping[str, float] | None = None, outputs: Sequence[str] = (),
             constraints: Sequence[tuple[str | Expr, float, float]] = (), maximise: bool = True,
             starts: int = 16, polish: int = 3, workers: int = 2, max_wall_s: float | None = None,
             seed: int = 0, rtol: float = 1e-8, atol: float = 1e-8, max_step: float | None = None,
             max_iter: int = 100, progress: Callable[[str], None] | None = None) -> OptimiseResult:
    """Optimise ``objective`` over the box ``design`` (``{parameter: (lo, hi)}``, SI).

    Parameters
    ----------
    objective : str or callable
        A series name (its value at ``t_end``: a state, an output, a quadrature such as
        ``"cv.orifice.H_passed"``) or ``f(values) -> MX`` of ``{name: value}`` for ``outputs``.
    constraints : sequence of (expression, lo, hi)
        Each expression as ``objective``, kept within ``[lo, hi]``.  The screen does not
        evaluate them: with constraints a screened point is never the answer.
    maximise : bool
        Maximise (default) or minimise.
    starts, polish, workers : int
        The screen: ``starts`` Latin-hypercube points (0: the box centre alone) plus the box
        centre, evaluated on ``workers`` processes; IPOPT from the ``polish`` best.
    max_wall_s : float, optional
        Wall-time bound of the whole run (IPOPT runs get what remains); a run it stops is
        reported as not converged, with the best point found so far.
    max_iter : int
        IPOPT's iteration limit per local search.
    progress : callable, optional
        ``progress(line)`` is called with one line of text per stage (the screen, each local
        search and its outcome), e.g. to print it on stderr.

    Returns
    -------
    OptimiseResult
        The best design, every distinct local optimum, which bounds the optimum sits on, the
        screen; ``success`` False with ``status`` ``"not converged: ..."`` if stopped early.

    Examples
    --------
    >>> from pbc_bond import BondGraph
    >>> from pbc_bond.components.generic import Se, R, C, One
    >>> g = BondGraph("rc").add(Se("V", e=5.0), R("R", r=1e3), C("C", c=1e-6), One("j"))
    >>> for a, b in (("V", "j"), ("j", "R"), ("j", "C")):
    ...     _ = g.connect(a, b)
    >>> from pbc_bond import Model, optimise
    >>> m = Model(g)
    >>> best = optimise(m, "C.q", {"R.r": (500.0, 5000.0)}, 2e-3, starts=2, workers=1)
    >>> round(best.design["R.r"]), best.on_bound     # the fastest charge: the smallest resistance
    (500, ['R.r'])
    """
    names = list(design)
    for n in names:
        if n not in model.p_index:
            raise ParameterError(f"optimise: '{n}' is not a parameter of the model; parameters: {model.dae.p_names}")
    if not (isinstance(starts, int) and starts >= 0) or not (isinstance(polish, int) and polish >= 1):
        raise ParameterError(f"optimise: starts must be an integer >= 0 and polish >= 1, not {starts!r}, "
                             f"{polish!r}")
    box = np.array([design[n] for n in names], float).reshape(-1, 2)
    if np.any(~np.isfinite(box)) or np.any(box[:, 0] >= box[:, 1]):
        raise ParameterError(f"optimise: every design bound needs finite lo < hi; got {dict(zip(names, box.tolist()))}")
    for n, (a, b) in zip(names, box):
        model.parameters({**(fixed or {}), n: a})
        model.parameters({**(fixed or {}), n: b})
    say = progress or (lambda line: None)
    t0 = time.perf_counter()
    wall = Deadline(max_wall_s)
    stopped: list[str] = []
    budget = f"the {max_wall_s or 0:g} s wall-time budget ran out"
    with sigint_guard():
        J, G = design_function(model, objective, names, t_end, fixed, outputs, constraints, rtol, atol, max_step)
        sign = -1.0 if maximise else 1.0
        X = np.vstack([box.mean(axis=1), latin_hypercube(starts, box[:, 0], box[:, 1], seed)])
        say(f"screening {len(X)} designs on {workers} worker{'s' if workers > 1 else ''} ...")
        f0 = screen(J, X, workers, wall)
        if wall.remaining() <= 0:
            stopped.append(f"{budget} during the screen")
        sc = _screen_summary(f0, X, names, sign)
        say(f"screen: best {sc.best_objective:.6g} at {_fmt(sc.best_design)} ({sc.failed} of {len(X)} failed or "
            f"not evaluated), {time.perf_counter() - t0:.1f} s")
        order = [i for i in np.argsort(np.where(np.isfinite(f0), sign * f0, np.inf))[:polish] if np.isfinite(f0[i])]
        optima = []
        for k, i in enumerate(order):
            if wall.remaining() <= 0:
                stopped.append(f"{budget} before local search {k + 1} of {len(order)}")
                break
            say(f"local search {k + 1}/{len(order)} (IPOPT) from {_fmt(dict(zip(names, X[i].tolist())))} ...")
            o = _polish(J, G, constraints, X[i], box, sign, max_iter, wall, names, progress, rtol)
            optima.append(o)
            say(f"  {'no point' if o is None else f'{o.objective:.6g} at {_fmt(o.design)}: {o.status}'}, "
                f"{time.perf_counter() - t0:.1f} s")
    optima = _distinct([o for o in optima if o is not None], names, box, sign)
    res = OptimiseResult({}, math.nan, False, "", [], optima, time.perf_counter() - t0, maximise, J, names, box, sc)
    return _answer(res, optima, sc, sign, stopped, bool(constraints), box)


def _fmt(design: Mapping[str, float]) -> str:
    return ", ".join(f"{k} = {v:.6g}" for k, v in design.items()) or "(none)"


def _screen_summary(f0: np.ndarray, X: np.ndarray, names, sign: float) -> Screen:
    ok = np.isfinite(f0)
    if not np.any(ok):
        return Screen(len(X), 0, len(X), math.nan, {})
    i = int(np.argmin(np.where(ok, sign * f0, np.inf)))
    return Screen(len(X), int(np.sum(ok)), int(np.sum(~ok)), float(f0[i]), dict(zip(names, X[i].tolist())))


def _answer(res: OptimiseResult, optima: list[DesignOptimum], sc: Screen, sign: float, stopped: list[str],
            constrained: bool, box: np.ndarray) -> OptimiseResult:
    """The best of the local optima and (without constraints) the best screened point, with the
    verdict: converged only if the answer is a converged local optimum and nothing stopped early."""
    best = optima[0] if optima else None
    screen_wins = (not constrained and math.isfinite(sc.best_objective)
                   and (best is None or sign * sc.best_objective < sign * best.objective))
    if best is None and not screen_wins:
        res.status = "not converged: no design could be evaluated (wall time, or the model failed at every point)"
        return res
    if screen_wins:
        span = box[:, 1] - box[:, 0]
        res.design, res.objective_value = dict(sc.best_design), sc.best_objective
        res.on_bound = [n for n, (a, b), s in zip(res.names, box, span)
                        if min(sc.best_design[n] - a, b - sc.best_design[n]) <= 1e-6 * s]
        near = best is not None and best.success and \
            abs(sc.best_objective - best.objective) <= 1e-6 * max(abs(sc.best_objective), 1e-300)
        if near and not stopped:  # the local optimum, within IPOPT's relative tolerance
            res.success, res.status = True, f"{best.status} (a screened point within 1e-6 of it is the answer)"
            return res
        why = "the best screened point is better than every local optimum" if best is not None \
            else "no local search produced a point"
        ipopt = [f"IPOPT stopped with {best.status}"] if best is not None and not best.success else []
        res.status = "not converged: " + "; ".join(stopped + ipopt + [why]) + "; the answer is that screened point"
        return res
    res.design, res.objective_value, res.on_bound = best.design, best.objective, best.on_bound
    reasons = list(stopped)
    if not best.success:
        reasons.append(f"IPOPT stopped with {best.status}")
    res.success = not reasons
    res.status = best.status if res.success else "not converged: " + "; ".join(reasons)
    return res


def _polish(J, G, constraints, x0, box, sign, max_iter, wall: Deadline, names,
            progress: Callable[[str], None] | None = None, noise: float = 1e-8) -> DesignOptimum | None:
    """IPOPT from ``x0`` (exact gradient, limited-memory Hessian); None if it produced no point.

    IPOPT works on the box mapped to ``[0, 1]`` and on the objective divided by its magnitude at
    ``x0``: the design's parameters differ by orders of magnitude (a length, an area), and an
    objective integrated at ``rtol`` 1e-8 cannot meet an absolute tolerance of 1e-8 on a value of
    order 100, so the tolerance is relative (``1e-6``, acceptable ``1e-4``).  Without
    constraints a search whose best objective stops improving (:class:`_IterationWatch`: an
    optimum at a kink, where the gradient does not vanish and the KKT test cannot pass) is
    stopped and :func:`_certify` decides: compass stationary, or not converged."""
    lo, span = box[:, 0], box[:, 1] - box[:, 0]
    f0 = float(J(x0))
    scale = abs(f0) if math.isfinite(f0) and f0 != 0 else 1.0
    u = cs.MX.sym("u", len(x0))
    th = lo + span * u
    nlp = {"x": u, "f": sign * J(th) / scale}
    opts = {"ipopt.max_iter": max_iter, "ipopt.hessian_approximation": "limited-memory", "ipopt.print_level": 0,
            "print_time": False, "ipopt.tol": 1e-6, "ipopt.acceptable_tol": 1e-4, "ipopt.acceptable_iter": 5}
    if math.isfinite(wall.seconds):
        opts["ipopt.max_wall_time"] = max(wall.remaining(), 1e-3)
    args = {"x0": (np.asarray(x0, float) - lo) / span, "lbx": 0.0, "ubx": 1.0}
    if G is not None:
        nlp["g"] = G(th)
        args.update(lbg=[c[1] for c in constraints], ubg=[c[2] for c in constraints])
    report = None if progress is None else (
        lambda k, u, f: progress(f"  IPOPT iteration {k}: {sign * scale * f:.6g} at "
                                 f"{_fmt(dict(zip(names, (lo + span * u).tolist())))}"))
    watch = _IterationWatch(len(x0), int(nlp["g"].numel()) if "g" in nlp else 0, report, stall=G is None)
    opts["iteration_callback"] = watch
    solver = cs.nlpsol("optimise", "ipopt", nlp, opts)
    try:
        with redirect_stdout(io.StringIO()):
            sol = solver(**args)
    except RuntimeError as exc:
        raise_if_interrupted(exc)
        return None
    st = solver.stats()
    status, success = st.get("return_status", "?"), bool(st.get("success", False))
    u_end, f_end = np.clip(np.array(sol["x"]).ravel(), 0.0, 1.0), float(sol["f"])
    certificate = None
    if watch.stalled:
        u_end, f_end = watch.best_u, watch.best_f
        status = f"stalled (no gain above {_STALL_GAIN:g} in {_STALL_ITERATIONS} iterations)"
        u_end, f_end, certificate, success, status = _certify(J, lo, span, sign, scale, u_end, f_end, noise,
                                                              names, status)
    x = np.clip(lo + span * u_end, box[:, 0], box[:, 1])
    on = [n for n, v, (a, b), s in zip(names, x, box, span) if min(v - a, b - v) <= 1e-6 * s]
    return DesignOptimum(dict(zip(names, x.tolist())), float(sign * scale * f_end), status, success, on, certificate)


def _certify(J, lo, span, sign, scale, u, f, noise, names, status):
    """A search :class:`_IterationWatch` stopped (its best objective stalled while IPOPT's KKT
    error stayed above ``tol``: a kink, or noise): compass polls from its best iterate
    (:func:`compass_search`, at most 60 evaluations, steps 1e-2 down to 1e-4 of the box: below
    that an integrated objective's noise, ~3e-6 relative for the lossless PBC at ``rtol`` 1e-8,
    can pass for a kink).  Compass stationary: a local optimum at that mesh (success); otherwise
    not converged."""

    def scaled(v: np.ndarray) -> float:
        try:
            return sign * float(J(lo + span * v)) / scale
        except RuntimeError as exc:
            raise_if_interrupted(exc)
            return math.inf

    c = compass_search(scaled, u, f, noise=noise)
    slopes = {n: [None if s is None else float(sign * scale * s / w) for s in pair]
              for n, pair, w in zip(names, c.slopes, span)}
    certificate = {"stationary": c.stationary, "mesh": c.mesh, "evaluations": c.evaluations, "slopes": slopes}
    if c.stationary:
        return c.x, c.f, certificate, True, (f"{status}, compass stationary: no better design at "
                                             f"+-{c.mesh:.2g} of the box width along any parameter")
    return c.x, c.f, certificate, False, (f"{status}, and the compass polls still improved after "
                                          f"{c.evaluations} evaluations")


#: a local search stalls when its best (scaled) objective has not gained more than this, relative,
#: in this many iterations: IPOPT's own tolerance, above the ~1e-6 noise of an integrated objective
_STALL_GAIN, _STALL_ITERATIONS = 1e-6, 8


class _IterationWatch(IterationCallback):
    """IPOPT's ``iteration_callback``: ``report(k, u, f)`` after each iteration (the box-mapped
    design ``u`` and the scaled objective ``f``), and, with ``stall``, IPOPT stopped once the best
    objective has not improved by ``_STALL_GAIN`` in ``_STALL_ITERATIONS`` iterations (at a kink
    IPOPT's KKT test cannot pass and it would circle the point until ``max_iter``)."""

    def __init__(self, nx: int, ng: int, report: Callable[[int, np.ndarray, float], None] | None,
                 stall: bool) -> None:
        super().__init__(nx, ng)
        self.report, self.k, self.watch_stall = report, 0, stall
        self.best_f, self.best_u, self.best_k, self.stalled = math.inf, None, 0, False
        self.construct("iteration_watch", {})

    def eval(self, arg):
        u, f = np.array(arg[0]).ravel(), float(arg[1])
        if self.report is not None:
            self.report(self.k, u, f)
        if f < self.best_f - _STALL_GAIN * max(abs(self.best_f), 1.0) or self.best_u is None:
            self.best_k = self.k
        if f < self.best_f or self.best_u is None:
            self.best_f, self.best_u = f, np.clip(u, 0.0, 1.0)
        self.k += 1
        if self.watch_stall and self.k - 1 - self.best_k >= _STALL_ITERATIONS:
            self.stalled = True
            return [1]
        return [0]


def _distinct(optima: list[DesignOptimum], names, box, sign, tol: float = 1e-3) -> list[DesignOptimum]:
    out: list[DesignOptimum] = []
    span = box[:, 1] - box[:, 0]
    for o in sorted(optima, key=lambda o: sign * o.objective):
        x = np.array([o.design[n] for n in names])
        if all(np.max(np.abs(x - np.array([q.design[n] for n in names])) / span) > tol for q in out):
            out.append(o)
    return out


def verify_grid(J: cs.Function, names: Sequence[str], box: np.ndarray, n: int = 225, maximise: bool = True,
                workers: int = 2) -> dict:
    """Brute force: ``J`` on a full-factorial grid of about ``n`` points in ``box`` (rows lo, hi)."""
    k = len(names)
    m = max(2, int(math.ceil(n ** (1.0 / k))))
    axes = [np.linspace(a, b, m) for a, b in box]
    X = np.column_stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")])
    f = screen(J, X, workers, Deadline(None))
    ok = np.isfinite(f)
    if not np.any(ok):
        return {"grid_best_objective": None, "grid_best_design": None, "points": int(len(X)), "failed": int(len(X))}
    i = int(np.nanargmax(np.where(ok, f, -np.inf)) if maximise else np.nanargmin(np.where(ok, f, np.inf)))
    return {"grid_best_objective": float(f[i]), "grid_best_design": dict(zip(names, X[i].tolist())),
            "points": int(len(X)), "failed": int(np.sum(~ok))}
