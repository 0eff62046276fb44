"""``fit`` and ``residual_function``: the problem, a formulation, IPOPT, the statistics."""
from __future__ import annotations

import math
import time
from typing import Mapping, Sequence

import casadi as cs
import numpy as np

from ..errors import ParameterError, SolverError
from ..interrupt import WallTimeExceeded, deadline, sigint_guard
from ..simulate import Model, SolverOptions
from .ipopt_run import IpoptOutcome, LogCapture, ipopt_options, run_ipopt
from .problem import Experiment, Problem, build_problem, checked_names, solver_failure, start_check
from .result import FitResult
from .shooting import MultipleShooting, SingleShooting, single_shooting_values
from .diagnostics import diagnose, segments
from .statistics import covariance, gauss_newton_step_over_se

METHODS = ("single_shooting", "multiple_shooting")


def residual_function(model: Model, names: Sequence[str], experiments: Sequence[Experiment],
                      rtol: float = 1e-7, atol: float = 1e-7, parallel: str = "thread",
                      workers: int = 2, max_step: float | None = None,
                      segment: float | None = None) -> tuple[cs.Function, np.ndarray, np.ndarray]:
    """The fit's weighted residuals as a casadi Function of the parameters (SI).

    Returns ``(R, data, sigma)`` with ``R(theta) = (model(theta) - data) / sigma``: the very
    objective :func:`fit` minimises, for scans (``R.map(n, "thread", k)``) and checks.
    ``max_step`` and ``segment`` as in :func:`fit`.
    """
    names = checked_names(model, list(names), "residual_function")
    from .problem import check_measurements
    check_measurements(model, experiments)
    k = len(names)
    pr = Problem(model, names, np.ones(k), np.full(k, -np.inf), np.full(k, np.inf), np.ones(k),
                 list(experiments), SolverOptions(rtol, atol, 200000, max_step, False))
    theta = cs.MX.sym("theta", k)
    vals, ordered = single_shooting_values(pr, theta, parallel, workers, segment)
    pr.set_data(ordered)
    return cs.Function("residuals", [theta], [(vals - pr.data) / pr.sigma]), pr.data, pr.sigma


def fit(model: Model, estimate: Mapping[str, tuple[float, float, float]], experiments: Sequence[Experiment],
        method: str = "single_shooting", n_intervals: int = 20, rtol: float = 1e-7, atol: float = 1e-7,
        sigma_known: bool = False, parallel: str = "thread", workers: int = 2,
        ipopt: Mapping[str, object] | None = None, max_iter: int = 100, verbose: bool = False,
        stop_step_se: float = 0.01, progress=None, max_step: float | None = None,
        segment: float | None = None, retry_segment: float | None = None,
        max_wall_s: float | None = None, strategy: str = "local", starts: int = 16, polish: int = 3,
        seed: int = 0) -> FitResult:
    """Estimate parameters by weighted least squares.

    The objective is ``1/2 sum(r^2)``, ``r = (model - data) / sigma``.  Derivatives come from
    CVODES/IDAS forward sensitivities through casadi; IPOPT minimises with a Gauss-Newton
    Hessian ``J^T J``.  After convergence the Fisher information gives standard errors, 95 %
    intervals (Student t) and correlations.  A fit that IPOPT does not solve is returned with
    ``success=False``, IPOPT's status and no statistics; it is never reported as an estimate
    (:meth:`FitResult.require_success` raises).

    Parameters
    ----------
    model : Model
        The compiled graph.
    estimate : mapping
        ``{name: (start, lower, upper)}`` in SI; each bound must lie inside the parameter's
        declared range.
    experiments : sequence of Experiment
    method : str
        ``"single_shooting"`` or ``"multiple_shooting"`` (``n_intervals`` nodes per experiment).
    stop_step_se : float
        Single shooting: stop once the Gauss-Newton step is below this many standard errors
        (0 to leave stopping to IPOPT alone).  The result must still pass the final check
        (remaining step < 0.1 standard errors) to count as a success.
    progress : callable, optional
        Single shooting: called after every IPOPT iteration as
        ``progress(iteration, {name: value}, objective, step_over_se)``; what it prints reaches
        the user's stdout (IPOPT's own log is captured in ``FitResult.log``).
    max_step : float, optional
        Largest integrator step (s).  The fit's integrations run without the ledger
        quadratures, whose error control otherwise keeps steps short.  On a model with sudden
        events after quiet phases (the PBC's ball crossing its vent), an unbounded step can grow
        in a quiet phase and then fail at the next event (CV_TOO_MUCH_WORK).
    segment : float, optional
        Single shooting: integrate each experiment in segments of at most this length (s).
        The integrator restarts (step size and order) at every output point.  On the PBC, one
        unbroken 0.4 s integration now and then falls into a run of tiny accepted steps late in
        the settling phase (470 000 steps where the same run in 8 segments takes 9 500, and
        CV_TOO_MUCH_WORK at the 200 000-step limit): on random parameter grids 3 of ~4 200
        event integrations failed so, none of ~6 000 in 8 segments.
    retry_segment : float, optional
        Single shooting: a residual or sensitivity evaluation whose integration fails is
        repeated once in segments of this length (default: 0.4 ``segment``, or an eighth of the
        longest experiment without ``segment``), i.e. with another step sequence; the status and
        log say which were repeated.
    max_wall_s : float, optional
        Wall-time budget of the whole fit: set-up, IPOPT and the covariance run.  IPOPT gets
        the remainder as ``max_wall_time``; an integration on the main thread still running when
        it is spent is aborted, and an evaluation that would not finish in what is left (judged
        by the longest one so far) is not started.  Such a fit is reported as not converged
        (``Maximum_WallTime_Exceeded``, no statistics).  What runs inside casadi's C++ cannot be
        cut short: building and JIT-compiling the integrators and their sensitivities (seconds
        for the prototype on first use, then cached on the Model) and casadi's worker threads
        (``parallel="thread"``) finish before the fit returns.  Measured on the prototype's
        (b, A_inlet) fit, first use: 20 s budget -> 20.7 s; 5 s -> 9.9 s and 0.1 s -> 1.2 s
        (the JIT compile).
    sigma_known : bool
        If True the sigmas are true noise levels (covariance ``(J^T J)^-1``); otherwise they are
        weights and the covariance is scaled by ``RSS / (n - n_par)``.
    parallel : str
        ``"thread"``: experiments with the same sampling structure are evaluated with
        ``Function.map(n, "thread", workers)``; ``"serial"`` otherwise.
    strategy : str
        ``"local"``: IPOPT from the start values.  ``"multistart"``: global search
        (:mod:`pbc_bond.fit.multistart`): ``starts`` Latin-hypercube starts inside the bounds
        screened on ``workers`` processes, IPOPT (or, where IPOPT does not converge, a bounded
        Nelder-Mead) from the ``polish`` best, every local optimum in ``local_optima``; the
        whole run within ``max_wall_s``.  ``seed`` fixes the starts.

    Returns
    -------
    FitResult
        ``success`` is False (with IPOPT's status, and no statistics) if IPOPT did not converge,
        and False (with the statistics, ``status`` ending in ``"diagnostics failed: ..."`` and
        one line per failed check in ``warnings``) if it converged but a diagnostic of
        :mod:`pbc_bond.fit.diagnostics` fails: chi^2 above its range (``sigma_known``), weights
        that blow up (``relative`` sigmas on values near zero), autocorrelated residuals, an
        estimate on a bound, a near-singular Fisher matrix.

    Examples
    --------
    >>> from pbc_bond import BondGraph
    >>> from pbc_bond.components.generic import Se, R, C, One
    >>> g = BondGraph("rc").add(Se("V", e=5.0), R("R", r=1e3), C("C", c=1e-6), One("j"))
    >>> for a, b in (("V", "j"), ("j", "R"), ("j", "C")):
    ...     _ = g.connect(a, b)
    >>> from pbc_bond import Model, simulate
    >>> from pbc_bond.fit import Experiment, Measurement, fit
    >>> m = Model(g)
    >>> ts = [0.5e-3, 1e-3, 2e-3]
    >>> data = simulate(m, 2e-3, t_grid=[0.0, *ts], params={"R.r": 1500.0})["C.q"][1:]   # "measured" at R = 1.5 kohm
    >>> exp = Experiment("charge", {}, 2e-3, [Measurement("C.q", data, 1e-9, "series", ts)])
    >>> res = fit(m, {"R.r": (1000.0, 100.0, 1e4)}, [exp])           # start, lower, upper bound
    >>> res.success, round(float(res.estimate[0]))
    (True, 1500)
    """
    if method not in METHODS:
        raise ParameterError(f"fit: method must be single_shooting|multiple_shooting, not {method!r}")
    if max_wall_s is not None and not (isinstance(max_wall_s, (int, float)) and max_wall_s > 0):
        raise ParameterError(f"fit: max_wall_s must be a positive number of seconds (or None), not {max_wall_s!r}")
    if strategy not in ("local", "multistart"):
        raise ParameterError(f"fit: strategy must be local|multistart, not {strategy!r}")
    if strategy == "multistart":
        from .multistart import multistart
        with sigint_guard():
            return multistart(model, estimate, experiments, starts, workers, polish, max_wall_s, seed,
                              method=method, n_intervals=n_intervals, rtol=rtol, atol=atol, sigma_known=sigma_known,
                              parallel=parallel, ipopt=ipopt, max_iter=max_iter, verbose=verbose,
                              stop_step_se=stop_step_se, progress=progress, max_step=max_step, segment=segment,
                              retry_segment=retry_segment)
    o = SolverOptions(rtol, atol, 200000, max_step, False)
    pr = build_problem(model, estimate, experiments, o, sigma_known)
    with sigint_guard():
        return _fit(pr, method, n_intervals, parallel, workers, ipopt, max_iter, verbose, stop_step_se, progress,
                    segment, retry_segment, max_wall_s)


def _fit(pr: Problem, method, n_intervals, parallel, workers, ipopt, max_iter, verbose, stop_step_se, progress,
         segment, retry_segment, max_wall_s) -> FitResult:
    """:func:`fit` after the argument checks: formulate, run IPOPT, the statistics, in the budget."""
    t0 = time.perf_counter()
    capture = LogCapture()
    try:
        with deadline(None if max_wall_s is None else 0.97 * max_wall_s) as wall:
            form, solver, args = _formulate(pr, method, n_intervals, parallel, workers, segment, retry_segment,
                                            stop_step_se, progress, capture, ipopt_options(max_iter, verbose,
                                                                                           ipopt, wall))
            out = run_ipopt(solver, args, capture, wall)
            wall.disarm()
            err = form.callback_error()
            if err is not None and not isinstance(err, WallTimeExceeded):
                raise err
            out.status, out.success, extra = form.notes(out.status, out.success)
            out.log += extra
            res = _statistics(pr, form, out, wall, method)
    except WallTimeExceeded:
        return _never_ran(pr, method, time.perf_counter() - t0,
                          f"Maximum_WallTime_Exceeded: the {max_wall_s:g} s budget ran out during set-up "
                          "(building and checking the model at the start values); IPOPT did not run")
    res.wall_s = time.perf_counter() - t0
    return res


def _formulate(pr: Problem, method, n_intervals, parallel, workers, segment, retry_segment, stop_step_se,
               progress, capture: LogCapture, opts: dict):
    """The single-shooting residuals, the start check, and the chosen formulation's NLP."""
    theta = cs.MX.sym("theta", len(pr.names))
    ss, ordered = single_shooting_values(pr, theta, parallel, workers, segment)
    pr.set_data(ordered)
    r_ss = (ss - pr.data) / pr.sigma
    t_r = start_check(cs.Function("r0", [theta], [r_ss]), pr)
    if method == "single_shooting":
        form = SingleShooting(pr, theta, r_ss, parallel=parallel, workers=workers, segment=segment,
                              retry_segment=retry_segment, stop_step_se=stop_step_se, progress=progress,
                              passthrough=capture.passthrough)
        form.oracle.expect(t_r, len(pr.names))
    else:
        form = MultipleShooting(pr, theta, r_ss, ss, n_intervals)
    solver, args = form.nlp(opts)
    return form, solver, args


def _never_ran(pr: Problem, method: str, wall_s: float, status: str, log: str = "") -> FitResult:
    res = FitResult(pr.names, pr.start, pr.start, False, status, 0, wall_s, math.nan, np.zeros(0), np.zeros(0),
                    pr.data, log=log, method=method)
    res.set_statistics(None, status)
    return res


def _statistics(pr: Problem, form, out: IpoptOutcome, wall, method: str) -> FitResult:
    """The FitResult of an IPOPT run: values at the solution and, if it converged, the covariance."""
    if out.x is None:
        res = _never_ran(pr, method, out.wall_s, out.status, out.log)
        res.iterations = out.iterations
        return res
    est = out.x[: len(pr.names)] * pr.scale
    base = FitResult(pr.names, est, pr.start, False, out.status, out.iterations, out.wall_s, out.f,
                     np.zeros(0), np.zeros(0), pr.data, log=out.log, method=method)
    if wall.expired or (wall.remaining() <= 0 and not form.can_evaluate_without_integrating(out.x)):
        base.status += "; the wall-time budget ran out before the covariance run"
        base.set_statistics(None, base.status)
        return base
    try:
        if not form.can_evaluate_without_integrating(out.x):
            wall.arm()
        rv, mv, J = form.evaluate(out.x)
        wall.disarm()
    except (RuntimeError, SolverError, WallTimeExceeded) as exc:  # the sensitivities fail at the returned point
        from ..interrupt import raise_if_interrupted
        if not isinstance(exc, WallTimeExceeded):
            raise_if_interrupted(exc)
        why = "the wall-time budget ran out" if isinstance(exc, WallTimeExceeded) else solver_failure(exc)[:200]
        base.status = f"{out.status}; then the sensitivities failed at the returned point: {why}"
        base.set_statistics(None, base.status)
        return base
    res = FitResult(pr.names, est, pr.start, out.success, out.status, out.iterations, out.wall_s, out.f,
                    rv, mv, pr.data, log=out.log, method=method)
    Jp = J / pr.scale[None, :]
    res.newton_step_over_se = gauss_newton_step_over_se(Jp, rv, est, pr.lo, pr.hi, pr.sigma_known)
    converged = res.success and not np.any(res.newton_step_over_se > 0.1)
    if res.success and not converged:
        res.success = False
        res.status += " (but the remaining Gauss-Newton step exceeds 0.1 standard errors)"
    cov = covariance(Jp, rv, est, pr.sigma_known)
    res.dof, res.sigma_scale = cov.dof, cov.sigma_scale
    res.converged = converged
    if not converged:
        res.set_statistics(None, f"not converged: {res.status}")
        return res
    diag = diagnose(rv, Jp, pr.sigma, segments(pr.experiments), est, pr.lo, pr.hi, pr.names, pr.sigma_known)
    res.diagnostics, res.warnings = diag, diag.warnings
    res.set_statistics(cov)
    if not diag.passed:
        res.success = False
        res.status += f"; {diag.summary()}"
    return res
