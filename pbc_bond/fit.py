"""Parameter estimation with casadi + IPOPT: single or multiple shooting, exact sensitivities.

A user names the parameters to estimate (any symbolic parameter of a compiled
:class:`~pbc_bond.simulate.Model`), with start values and bounds, and gives experiments:
each with its own fixed parameters, an end time and measurements.  A measurement is a named
series of the model (a state, an output such as ``"tank.p"``, or a ledger quadrature)
reduced to a scalar (``"final"`` value, ``"delta"`` = final - initial) or sampled on a time
grid (``"series"``), with a noise level ``sigma`` (absolute, or relative to the measured value).

The objective is ``1/2 sum(r^2)``, ``r = (model - data) / sigma``.  Derivatives come from
CVODES/IDAS forward sensitivities through casadi, IPOPT minimises with a Gauss-Newton Hessian
``J^T J`` (exact first derivatives, the standard for least squares).  After convergence the
Fisher information gives standard errors, 95 % intervals (Student t) and correlations.

A fit that IPOPT does not solve is returned with ``success=False`` and IPOPT's status; it is
never reported as an estimate (:meth:`FitResult.require_success` raises).
"""
from __future__ import annotations

import io
import math
import re
import time
from contextlib import redirect_stdout
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import casadi as cs
import numpy as np

from .errors import ParameterError, SolverError
from .simulate import Model, SolverOptions


#: derivative options: forward sensitivities (few parameters), never adjoint CVODES runs
FORWARD = {"ad_weight": 0, "ad_weight_sp": 0}


def _fwd_jacobian(expr: cs.MX, arg: cs.MX) -> cs.MX:
    """Jacobian by forward directional derivatives (one per parameter): forward CVODES
    sensitivities, never an adjoint run, whatever the output count."""
    return cs.jtimes(expr, arg, cs.MX.eye(arg.numel()))


@dataclass
class Measurement:
    """One measured quantity of an experiment.

    Attributes
    ----------
    output : str
        A state, output or quadrature name of the model.
    value : float or array
        Measured value(s), SI.
    sigma : float or array
        Noise level (standard deviation), SI; with ``relative=True`` a fraction of ``value``.
    reduce : str
        ``"final"``, ``"delta"`` (final - initial) or ``"series"`` (sampled at ``times``).
    times : array, optional
        Sampling times (s) for ``"series"``.
    """

    output: str
    value: float | np.ndarray
    sigma: float | np.ndarray = 1.0
    reduce: str = "final"
    times: np.ndarray | None = None
    relative: bool = False

    def data(self) -> np.ndarray:
        return np.atleast_1d(np.asarray(self.value, float))

    def sigmas(self) -> np.ndarray:
        s = np.broadcast_to(np.asarray(self.sigma, float), self.data().shape).astype(float)
        return s * np.abs(self.data()) if self.relative else s


@dataclass
class Experiment:
    """An experiment: fixed parameters (SI), end time, measurements."""

    name: str
    fixed: Mapping[str, float]
    t_end: float
    measurements: Sequence[Measurement]


@dataclass
class FitResult:
    """Outcome of :func:`fit`; all values SI."""

    names: list[str]
    estimate: np.ndarray
    start: np.ndarray
    success: bool
    status: str
    iterations: int
    wall_s: float
    objective: float
    residuals: np.ndarray  # weighted, at the estimate
    model_values: np.ndarray
    data: np.ndarray
    std_error: np.ndarray = field(default_factory=lambda: np.zeros(0))
    ci95: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    correlation: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    dof: int = 0
    sigma_scale: float = 1.0
    log: str = ""
    method: str = "single_shooting"
    #: |Gauss-Newton step| / standard error at the estimate: << 1 means converged to within noise
    newton_step_over_se: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def require_success(self) -> "FitResult":
        if not self.success:
            raise SolverError(f"fit did not converge: IPOPT status '{self.status}' after {self.iterations} "
                              f"iterations (last point {dict(zip(self.names, self.estimate))}); see .log")
        return self

    def as_dict(self) -> dict:
        return {"names": self.names, "estimate": self.estimate.tolist(), "std_error": self.std_error.tolist(),
                "ci95": self.ci95.tolist(), "correlation": self.correlation.tolist(), "status": self.status,
                "success": self.success, "iterations": self.iterations, "wall_s": self.wall_s,
                "objective": self.objective, "dof": self.dof, "method": self.method}


# ---------------------------------------------------------------------------- model pieces
def _series_index(model: Model, name: str) -> tuple[str, int]:
    d = model.dae
    if name in d.x_names:
        return "x", d.x_names.index(name)
    if name in d.y_names:
        return "y", d.y_names.index(name)
    if name in d.q_names:
        return "q", d.q_names.index(name)
    raise ParameterError(f"measurement '{name}' is not a state, output or quadrature of the model")


def _grid(exp: Experiment, segment: float | None = None) -> np.ndarray:
    """Output times of one experiment: 0, t_end, its sampling times and, with ``segment``, a
    point at least every ``segment`` seconds (the integrator restarts at each output point)."""
    ts = [0.0, exp.t_end]
    if segment:
        ts.extend(np.linspace(0.0, exp.t_end, int(np.ceil(exp.t_end / segment)) + 1))
    for m in exp.measurements:
        if m.reduce == "series":
            if m.times is None:
                raise ParameterError(f"experiment '{exp.name}': series measurement of '{m.output}' needs times")
            ts.extend(np.asarray(m.times, float))
        elif m.reduce not in ("final", "delta"):
            raise ParameterError(f"measurement reduce must be final|delta|series, not {m.reduce!r}")
    g = np.unique(np.asarray(ts))
    if g[0] < 0 or g[-1] > exp.t_end + 1e-15:
        raise ParameterError(f"experiment '{exp.name}': sampling times outside [0, t_end]")
    return g


def _reduce(model: Model, exp: Experiment, grid: np.ndarray, X, Z, Q, p) -> cs.MX:
    """Model values of all measurements of ``exp`` from trajectories on ``grid`` (MX)."""
    N = len(grid)
    Y = None
    vals = []
    for m in exp.measurements:
        kind, i = _series_index(model, m.output)
        if kind == "y":
            if Y is None:
                Y = model._y.map(N)(X, Z if model.nz else cs.DM.zeros(0, N), cs.repmat(p, 1, N), grid)
            row = Y[i, :]
        elif kind == "x":
            row = X[i, :]
        else:
            row = cs.horzcat(0, Q[i, :]) if Q.shape[1] == N - 1 else Q[i, :]
        if m.reduce == "final":
            vals.append(row[-1])
        elif m.reduce == "delta":
            vals.append(row[-1] - row[0])
        else:
            idx = [int(np.searchsorted(grid, t)) for t in np.asarray(m.times, float)]
            vals.append(cs.vertcat(*[row[k] for k in idx]))
    return cs.vertcat(*[cs.vec(v) for v in vals])


def _shooting_function(model: Model, exp: Experiment, o: SolverOptions, segment: float | None = None) -> cs.Function:
    """``G(p_full) -> model values`` of one experiment by single shooting."""
    grid = _grid(exp, segment)
    quad = any(_series_index(model, m.output)[0] == "q" for m in exp.measurements)
    F = model.integrator(grid, o, quad=quad)
    P = cs.MX.sym("p", model.np_)
    args, nom = model.symbolic_start(P)
    out = F(**args)
    X = out["xf"] * cs.repmat(nom, 1, len(grid))
    Z = out["zf"] if model.nz else cs.MX(0, len(grid))
    Q = out["qf"] if quad and model.dae.quad.numel() else cs.MX(0, len(grid))
    # few parameters, several outputs: forward sensitivities (ad_weight 0), never adjoint CVODES runs
    return cs.Function("G_" + re.sub(r"[^A-Za-z0-9]+", "_", exp.name).strip("_"), [P], [_reduce(model, exp, grid, X, Z, Q, P)], FORWARD)


def _multiple_shooting(model: Model, exp: Experiment, o: SolverOptions, P: cs.MX, n_int: int):
    """Shooting nodes and continuity constraints of one experiment (returns w, w0, g, values)."""
    grid = _grid(exp)
    nodes = np.unique(np.concatenate([grid, np.linspace(0, exp.t_end, n_int + 1)]))
    Fn = model.integrator(None, o)
    x0, nom = model._x0(P)
    nom = cs.if_else(nom > 0, nom, 1.0)
    xs = [x0 / nom]
    w, gs = [], []
    Qs = [cs.MX.zeros(model.dae.quad.numel())]
    zcur = cs.DM.zeros(model.nz)
    for k, (t0, t1) in enumerate(zip(nodes[:-1], nodes[1:])):
        args = {"x0": xs[-1], "p": cs.vertcat(P, nom, t0, t1 - t0)}
        if model.nz:
            args["z0"] = zcur
        out = Fn(**args)
        S = cs.MX.sym(f"S{k}_" + re.sub(r"[^A-Za-z0-9]+", "_", exp.name), model.nx)
        w.append(S)
        gs.append(out["xf"] - S)
        xs.append(S)
        if model.dae.quad.numel():
            Qs.append(Qs[-1] + out["qf"])
    keep = [int(np.searchsorted(nodes, t)) for t in grid]
    X = cs.horzcat(*[xs[k] for k in keep]) * cs.repmat(nom, 1, len(grid))
    Q = cs.horzcat(*[Qs[k] for k in keep]) if model.dae.quad.numel() else cs.MX(0, len(grid))
    if model.nz:
        raise NotImplementedError("multiple shooting of DAEs with algebraic variables is not implemented; "
                                  "use method='single_shooting'")
    vals = _reduce(model, exp, grid, X, cs.MX(0, len(grid)), Q, P)
    return w, gs, vals, nodes


def _single_shooting(model: Model, names: list[str], scale: np.ndarray, theta: cs.MX,
                     experiments: Sequence[Experiment], o: SolverOptions, parallel: str, workers: int,
                     segment: float | None = None):
    """Model values of all experiments as an MX of ``theta`` (physical = theta * scale).

    Experiments with the same sampling structure share one shooting function, mapped over
    them (``Function.map(n, "thread", workers)``).  Returns (values, experiments in value order,
    the per-experiment parameter-vector builder).
    """
    groups: dict[tuple, list[Experiment]] = {}
    for e in experiments:
        for m in e.measurements:
            _series_index(model, m.output)
        key = (tuple(_grid(e, segment)), tuple((m.output, m.reduce, None if m.times is None else tuple(m.times))
                                      for m in e.measurements))
        groups.setdefault(key, []).append(e)

    def p_full(e: Experiment) -> cs.MX:
        cols = [cs.MX(float(v)) for v in model.parameters(e.fixed)]
        for k, n in enumerate(names):
            cols[model.p_index[n]] = theta[k] * scale[k]
        return cs.vertcat(*cols)

    vals, ordered = [], []
    for exps in groups.values():
        G = _shooting_function(model, exps[0], o, segment)
        Pm = cs.horzcat(*[p_full(e) for e in exps])
        if parallel == "thread" and len(exps) > 1:
            V = G.map(len(exps), "thread", workers)(Pm)
        else:
            V = cs.horzcat(*[G(Pm[:, j]) for j in range(len(exps))])
        vals.append(cs.vec(V))
        ordered.extend(exps)
    return cs.vertcat(*vals), ordered, p_full


def _checked_names(model: Model, names: list[str], caller: str) -> list[str]:
    if not names:
        raise ParameterError(f"{caller}: name at least one parameter to estimate")
    for n in names:
        if n not in model.p_index:
            raise ParameterError(f"{caller}: '{n}' is not a parameter of the model; parameters: {model.dae.p_names}")
    return names


def residual_function(model: Model, names: Sequence[str], experiments: Sequence[Experiment],
                      rtol: float = 1e-7, atol: float = 1e-7, parallel: str = "thread",
                      workers: int = 2, max_step: float | None = None,
                      segment: float | None = None) -> tuple[cs.Function, np.ndarray, np.ndarray]:
    """The fit's weighted residuals as a casadi Function of the parameters (SI).

    Returns ``(R, data, sigma)`` with ``R(theta) = (model(theta) - data) / sigma``: the very
    objective :func:`fit` minimises, for scans (``R.map(n, "thread", k)``) and checks.
    ``max_step`` and ``segment`` as in :func:`fit`.
    """
    names = _checked_names(model, list(names), "residual_function")
    theta = cs.MX.sym("theta", len(names))
    o = SolverOptions(rtol, atol, 200000, max_step, False)
    vals, ordered, _ = _single_shooting(model, names, np.ones(len(names)), theta, experiments, o,
                                        parallel, workers, segment)
    d = np.concatenate([m.data() for e in ordered for m in e.measurements])
    s = np.concatenate([m.sigmas() for e in ordered for m in e.measurements])
    return cs.Function("residuals", [theta], [(vals - d) / s]), d, s


# ---------------------------------------------------------------------------- fit
def fit(model: Model, estimate: Mapping[str, tuple[float, float, float]], experiments: Sequence[Experiment],
        method: str = "single_shooting", n_intervals: int = 20, rtol: float = 1e-7, atol: float = 1e-7,
        sigma_known: bool = False, parallel: str = "thread", workers: int = 2,
        ipopt: Mapping[str, object] | None = None, max_iter: int = 100, verbose: bool = False,
        stop_step_se: float = 0.01, progress=None, max_step: float | None = None,
        segment: float | None = None, retry_segment: float | None = None,
        max_wall_s: float | None = None) -> FitResult:
    """Estimate parameters by weighted least squares.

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
        ``progress(iteration, {name: value}, objective, step_over_se)``.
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
        Wall-time budget of the IPOPT run (``ipopt.max_wall_time``); past it the fit stops and is
        reported as not converged (``Maximum_WallTime_Exceeded``).
    sigma_known : bool
        If True the sigmas are true noise levels (covariance ``(J^T J)^-1``); otherwise they are
        weights and the covariance is scaled by ``RSS / (n - n_par)``.
    parallel : str
        ``"thread"``: experiments with the same sampling structure are evaluated with
        ``Function.map(n, "thread", workers)``; ``"serial"`` otherwise.

    Returns
    -------
    FitResult
        ``success`` is False (with IPOPT's status) if IPOPT did not converge.
    """
    names = _checked_names(model, list(estimate), "fit")
    start = np.array([estimate[n][0] for n in names], float)
    lo = np.array([estimate[n][1] for n in names], float)
    hi = np.array([estimate[n][2] for n in names], float)
    if np.any(lo > start) or np.any(start > hi):
        raise ParameterError(f"fit: start values {start} must lie within bounds [{lo}, {hi}]")
    for n, a, b in zip(names, lo, hi):
        for v in (a, b):
            p = model.parameters({n: v})
            model.check(p)
    scale = np.where(np.abs(start) > 0, np.abs(start), np.where(hi > 0, hi, 1.0))
    theta = cs.MX.sym("theta", len(names))
    o = SolverOptions(rtol, atol, 200000, max_step, False)

    if method not in ("single_shooting", "multiple_shooting"):
        raise ParameterError(f"fit: method must be single_shooting|multiple_shooting, not {method!r}")
    data, sig, vals, w, w0, g = [], [], [], [], [], []
    # single-shooting model values: the objective (single shooting) and the covariance
    ss, ordered, p_full = _single_shooting(model, names, scale, theta, experiments, o, parallel, workers,
                                           segment)
    ss_vals = [ss]
    if method == "single_shooting":
        vals = ss_vals
    else:
        for e in ordered:
            ws, gs, v, nodes = _multiple_shooting(model, e, o, p_full(e), n_intervals)
            w += ws
            g += gs
            w0.append(_node_guess(model, e, nodes, dict(zip(names, start)), rtol, atol))
            vals.append(v)
    for e in ordered:
        for m in e.measurements:
            data.append(m.data())
            sig.append(m.sigmas())
    d = np.concatenate(data)
    s = np.concatenate(sig)
    if np.any(s <= 0):
        raise ParameterError("fit: every sigma must be positive")
    model_vals = cs.vertcat(*vals)
    r = (model_vals - d) / s
    theta0 = start / scale
    r_ss = (cs.vertcat(*ss_vals) - d) / s
    r0 = cs.Function("r0", [theta], [r_ss])
    try:
        r0(theta0)
    except RuntimeError as exc:
        raise SolverError(f"fit: the model fails at the start values {dict(zip(names, start))}: "
                          f"{str(exc).splitlines()[-1][:300]}") from None
    # residuals are in units of sigma and carry the integrator's noise (~rtol * p / dp), so
    # near the optimum the gradient is noise and line searches stall: accept
    # ("Solved_To_Acceptable_Level") once the objective stops changing (relative 1e-7 over 2
    # iterations).  The remaining Newton step is reported against the standard error
    # (FitResult.newton_step_over_se) so that an early stop cannot pass unnoticed.
    opts = {"ipopt.max_iter": max_iter, "ipopt.tol": 1e-8, "ipopt.constr_viol_tol": 1e-5,
            "ipopt.acceptable_tol": 1e10, "ipopt.acceptable_constr_viol_tol": 1e-3,
            "ipopt.acceptable_obj_change_tol": 1e-7, "ipopt.acceptable_iter": 2,
            "ipopt.print_level": 5 if verbose else 4, "print_time": False}
    if max_wall_s is not None:
        opts["ipopt.max_wall_time"] = float(max_wall_s)
    opts.update(ipopt or {})
    if method == "single_shooting":
        # least squares on theta alone: f, its gradient J^T r and the Gauss-Newton Hessian J^T J
        # come from one forward-sensitivity run (an oracle); no adjoint integrations, and no
        # lifted residual constraints for the integrator's noise to spoil
        def fallback():
            """The same residuals integrated in other segments (restart points elsewhere)."""
            alt = retry_segment or (0.4 * segment if segment else max(e.t_end for e in experiments) / 8)
            ss2, ordered2, _ = _single_shooting(model, names, scale, theta, experiments, o, parallel, workers, alt)
            if [id(e) for e in ordered2] != [id(e) for e in ordered]:
                raise SolverError("fit: the fallback segmentation grouped the experiments differently")
            r2 = (ss2 - d) / s
            return (cs.Function("r_alt", [theta], [r2]),
                    cs.Function("rj_alt", [theta], [r2, _fwd_jacobian(r2, theta)], FORWARD))

        oracle = _LeastSquaresOracle(r0, cs.Function("rj", [theta], [r_ss, _fwd_jacobian(r_ss, theta)], FORWARD),
                                     sigma_known, lo / scale, hi / scale, fallback)
        keep = oracle.callbacks(len(names))
        if stop_step_se or progress is not None:
            # statistical stopping: once the Gauss-Newton step is below stop_step_se standard
            # errors, further iterations only chase the integrator's noise in the residuals
            keep["stop"] = _StopWhenStatisticallyConverged(oracle, len(names), stop_step_se,
                                                           progress, names, scale)
            opts["iteration_callback"] = keep["stop"]
        x = cs.MX.sym("x", len(names))
        lam = cs.MX.sym("lam_f")
        hess = cs.Function("hess_gn", [x, cs.MX(0, 1), lam, cs.MX(0, 1)], [cs.triu(lam * keep["H"](x))],
                           ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
        opts["hess_lag"] = hess
        solver = cs.nlpsol("fit", "ipopt", {"x": x, "f": keep["f"](x)}, opts)
        x0, lbx, ubx = theta0, lo / scale, hi / scale
        bounds = {}
    else:
        # multiple shooting, lifted: residual variables e = r(theta, nodes), f = e.e/2, GN Hessian [0, I]
        e_var = cs.MX.sym("e", r.numel())
        x = cs.vertcat(theta, *w, e_var)
        n_other = x.numel() - e_var.numel()
        lam = cs.MX.sym("lam_f")
        lamg = cs.MX.sym("lam_g", sum(gg.numel() for gg in g) + r.numel())
        H = cs.diagcat(cs.MX(n_other, n_other), lam * cs.MX.eye(e_var.numel()))
        opts["hess_lag"] = cs.Function("hess_gn", [x, cs.MX(0, 1), lam, lamg], [cs.triu(H)],
                                       ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
        solver = cs.nlpsol("fit", "ipopt", {"x": x, "f": 0.5 * cs.sumsqr(e_var), "g": cs.vertcat(*g, e_var - r)},
                           opts)
        e0 = np.array(r0(theta0)).ravel()
        x0 = np.concatenate([theta0, *w0, e0])
        n_w = x0.size - len(names) - e0.size
        lbx = np.concatenate([lo / scale, -np.inf * np.ones(n_w + e0.size)])
        ubx = np.concatenate([hi / scale, np.inf * np.ones(n_w + e0.size)])
        bounds = {"lbg": 0, "ubg": 0}
    buf = io.StringIO()
    t0 = time.perf_counter()
    with redirect_stdout(buf):
        try:
            sol = solver(x0=x0, lbx=lbx, ubx=ubx, **bounds)
            failure = None
        except RuntimeError as exc:  # integrator failure inside IPOPT
            sol, failure = None, str(exc).splitlines()[-1][:300]
    wall = time.perf_counter() - t0
    st = solver.stats()
    status = (st.get("return_status", "unknown") if failure is None
              else f"error: {failure} (no estimate: the start values are reported)")
    stopper = keep.get("stop") if method == "single_shooting" else None
    if stopper is not None and stopper.fired and status == "User_Requested_Stop":
        status = f"Converged: Gauss-Newton step below {stop_step_se:g} standard errors"
        st["success"] = True
    iters = int(st.get("iter_count", -1))
    log = buf.getvalue()
    if method == "single_shooting" and oracle.repeated:
        status += (f"; {len(oracle.repeated)} evaluation(s) failed and were repeated in other "
                   "integration segments (see the log)")
        log += "\nrepeated after an integrator failure:\n" + "\n".join(oracle.repeated)
    if sol is None:
        return FitResult(names, start, start, False, status, iters, wall, math.nan, np.zeros(0), np.zeros(0), d,
                         log=log, method=method)
    xs = np.array(sol["x"]).ravel()
    est = xs[: len(names)] * scale
    th_s = xs[: len(names)]
    try:
        if method == "single_shooting":  # (r, J) at the solution, usually cached; values = d + s r
            rv, J = oracle.rj(th_s)
            rv = np.asarray(rv).ravel()
            mv = d + s * rv
        else:
            fres = cs.Function("fres", [theta], [r_ss, cs.vertcat(*ss_vals), _fwd_jacobian(r_ss, theta)], FORWARD)
            rv, mv, J = (np.array(a) for a in fres(th_s))
    except RuntimeError as exc:  # the sensitivities fail at the returned point: say so, no crash
        return FitResult(names, est, start, False, f"{status}; then the sensitivities failed at the returned "
                         f"point: {str(exc).splitlines()[-1][:200]}", iters, wall, float(sol["f"]), np.zeros(0),
                         np.zeros(0), d, log=log, method=method)
    rv, mv = rv.ravel(), mv.ravel()
    success = bool(st.get("success", False))
    res = FitResult(names, est, start, success, status, iters, wall, float(sol["f"]), rv, mv, d,
                    log=log, method=method)
    Jp = J / scale[None, :]
    _covariance(res, Jp, sigma_known)
    res.newton_step_over_se = gauss_newton_step_over_se(Jp, rv, est, lo, hi, sigma_known)
    at_bound = [n for n, e, a, b in zip(names, est, lo, hi) if min(e - a, b - e) <= 1e-4 * (b - a)]
    if at_bound:
        res.status += f" (at a bound: {', '.join(at_bound)}; its interval is not meaningful)"
    if res.success and np.any(res.newton_step_over_se > 0.1):
        res.success = False
        res.status += " (but the remaining Gauss-Newton step exceeds 0.1 standard errors)"
    return res


def gauss_newton_step_over_se(J: np.ndarray, r: np.ndarray, th: np.ndarray, lo: np.ndarray | None,
                              hi: np.ndarray | None, sigma_known: bool) -> np.ndarray:
    """|Gauss-Newton step| / standard error per parameter; 0 for a parameter held at a bound.

    A parameter sits at a bound when it is within 1e-4 (relative to the bound's span) of it
    and its steepest-descent direction points out of the box; it is then fixed and the step is
    taken over the others, as a projected Gauss-Newton method would.
    """
    n, k = J.shape
    free = np.ones(k, bool)
    if lo is not None and hi is not None:
        g = J.T @ r  # gradient of r.r/2; descent is -g
        span = np.where(np.isfinite(hi - lo), hi - lo, 1.0)
        at_lo = (th - lo <= 1e-4 * span) & (g > 0)
        at_hi = (hi - th <= 1e-4 * span) & (g < 0)
        free = ~(at_lo | at_hi)
    out = np.zeros(k)
    if not np.any(free):
        return out
    Jf = J[:, free]
    try:
        step = np.linalg.solve(Jf.T @ Jf, Jf.T @ r)
        cov = np.linalg.inv(Jf.T @ Jf)
    except np.linalg.LinAlgError:
        out[free] = math.inf
        return out
    if not sigma_known:
        cov = cov * (float(r @ r) / (n - k) if n > k else math.inf)
    se = np.sqrt(np.clip(np.diag(cov), 0, np.inf))
    with np.errstate(divide="ignore", invalid="ignore"):
        out[free] = np.where(se > 0, np.abs(step) / se, np.inf)
    return out


class _LeastSquaresOracle:
    """``f = r.r/2``, ``grad = J^T r`` and ``H = J^T J`` from cached ``(r, J)`` evaluations.

    It also measures, at every ``(r, J)``, the Gauss-Newton step in standard errors
    (:meth:`step_over_se`), which :func:`fit` uses as its statistical stopping rule.
    """

    def __init__(self, r_fun: cs.Function, rj_fun: cs.Function, sigma_known: bool = False,
                 lo: np.ndarray | None = None, hi: np.ndarray | None = None, fallback=None) -> None:
        self.r_fun, self.rj_fun = r_fun, rj_fun
        self.sigma_known = sigma_known
        self.lo, self.hi = lo, hi  # bounds in the same (scaled) coordinates as theta
        self._key = None
        self._r = self._J = None
        # fallback(): (r_fun, rj_fun) integrated in other segments, built on the first failure
        self._fallback, self._alt = fallback, None
        self.repeated: list[str] = []  # evaluations that failed and were repeated so

    def _call(self, which: int, th: np.ndarray):
        """``r_fun`` (0) or ``rj_fun`` (1) at ``th``; an integrator failure is repeated once with
        the fallback's segmentation (a different step sequence) before it is raised."""
        try:
            return (self.r_fun, self.rj_fun)[which](th)
        except RuntimeError as exc:
            if self._fallback is None:
                raise
            if self._alt is None:
                self._alt = self._fallback()
            out = self._alt[which](th)  # raises if this fails too
            self.repeated.append(f"{('residuals', 'sensitivities')[which]} at theta/scale="
                                 f"{np.round(th, 6).tolist()}: {str(exc).splitlines()[-1][:120]}")
            return out

    def step_over_se(self, th: np.ndarray) -> float:
        """Largest |Gauss-Newton step| / standard error at ``th`` (inf if singular), over the
        parameters not held at a bound (see :func:`gauss_newton_step_over_se`)."""
        r, J = self.rj(th)
        return float(np.max(gauss_newton_step_over_se(J, r, th, self.lo, self.hi, self.sigma_known),
                            initial=0.0))

    def r(self, th: np.ndarray) -> np.ndarray:
        if self._key is not None and np.array_equal(th, self._key):
            return self._r
        return np.array(self._call(0, th)).ravel()

    def rj(self, th: np.ndarray):
        if self._key is None or not np.array_equal(th, self._key) or self._J is None:
            r, J = self._call(1, th)
            self._key, self._r, self._J = th.copy(), np.array(r).ravel(), np.array(J)
        return self._r, self._J

    def callbacks(self, n: int) -> dict:
        oracle = self

        class _Base(cs.Callback):
            def __init__(self, name, n_out_rows, n_out_cols, fn, jac=None):
                cs.Callback.__init__(self)
                self._shape, self._fn, self._jac = (n_out_rows, n_out_cols), fn, jac
                self.construct(name, {"enable_fd": False})

            def get_n_in(self):
                return 1

            def get_n_out(self):
                return 1

            def get_sparsity_in(self, i):
                return cs.Sparsity.dense(n, 1)

            def get_sparsity_out(self, i):
                return cs.Sparsity.dense(*self._shape)

            def eval(self, arg):
                return [self._fn(np.array(arg[0]).ravel())]

            def has_jacobian(self):
                return self._jac is not None

            def get_jacobian(self, name, inames, onames, opts):
                x = cs.MX.sym("x", n)
                out = cs.MX.sym("out", *self._shape)
                return cs.Function(name, [x, out], [self._jac(x)], inames, onames)

        grad = _Base("ls_grad", 1, n, lambda th: (lambda rJ: (rJ[1].T @ rJ[0])[None, :])(oracle.rj(th)))
        hess = _Base("ls_hess", n, n, lambda th: (lambda rJ: rJ[1].T @ rJ[1])(oracle.rj(th)))
        f = _Base("ls_f", 1, 1, lambda th: 0.5 * float(np.sum(oracle.r(th) ** 2)), jac=grad)
        return {"f": f, "grad": grad, "H": hess}


class _StopWhenStatisticallyConverged(cs.Callback):
    """IPOPT iteration callback: request a stop when the oracle's GN step < ``limit`` SE."""

    def __init__(self, oracle: _LeastSquaresOracle, n: int, limit: float, progress=None,
                 names: Sequence[str] = (), scale: np.ndarray | None = None) -> None:
        cs.Callback.__init__(self)
        self.oracle, self.n, self.limit, self.fired = oracle, n, limit, False
        self.progress, self.names, self.scale, self.k = progress, list(names), scale, 0
        self.construct("fit_stop", {})

    def get_n_in(self):
        return cs.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return cs.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        name = cs.nlpsol_out(i)
        if name in ("x", "lam_x"):
            return cs.Sparsity.dense(self.n, 1)
        if name in ("f",):
            return cs.Sparsity.dense(1, 1)
        return cs.Sparsity(0, 0)

    def eval(self, arg):
        try:
            return self._eval(arg)
        except Exception:  # an exception here would silently stop IPOPT: show it
            import traceback
            traceback.print_exc()
            raise

    def _eval(self, arg):
        x = np.array(arg[0]).ravel()
        ratio = self.oracle.step_over_se(x) if self.limit else math.inf
        if self.progress is not None:
            self.progress(self.k, dict(zip(self.names, (x * self.scale).tolist())), float(np.array(arg[1]).ravel()[0]),
                          ratio)
        self.k += 1
        if ratio < self.limit:
            self.fired = True
            return [1]
        return [0]


def _node_guess(model: Model, exp: Experiment, nodes: np.ndarray, start: dict, rtol: float, atol: float):
    """Initial values of the shooting nodes: a simulation at the start values (scaled states)."""
    from .simulate import simulate
    params = {**exp.fixed, **start}
    res = simulate(model, nodes[-1], t_grid=nodes, params=params, rtol=rtol, atol=atol)
    p = model.parameters(params)
    nom = np.array(model._x0(p)[1]).ravel()
    nom = np.where(nom > 0, nom, 1.0)
    X = np.vstack([res[n] for n in model.dae.x_names])
    return (X[:, 1:] / nom[:, None]).T.ravel()


def _covariance(res: FitResult, J: np.ndarray, sigma_known: bool) -> None:
    """Gauss-Newton covariance, standard errors, Student-t 95 % intervals and correlations."""
    n, k = J.shape
    res.dof = n - k
    FIM = J.T @ J
    try:
        cov = np.linalg.inv(FIM)
    except np.linalg.LinAlgError:
        cov = np.full((k, k), np.inf)
    if not sigma_known:
        res.sigma_scale = float(np.sum(res.residuals**2) / res.dof) if res.dof > 0 else math.inf
        cov = cov * res.sigma_scale
    se = np.sqrt(np.clip(np.diag(cov), 0, np.inf))
    tq = _t_quantile(0.975, res.dof if not sigma_known else math.inf)
    res.std_error = se
    res.ci95 = np.column_stack([res.estimate - tq * se, res.estimate + tq * se])
    with np.errstate(invalid="ignore", divide="ignore"):
        res.correlation = cov / np.outer(se, se)


def _t_quantile(q: float, dof: float) -> float:
    """Student-t quantile (scipy), the normal one for infinite degrees of freedom."""
    if not math.isfinite(dof):
        from statistics import NormalDist
        return NormalDist().inv_cdf(q)
    if dof <= 0:
        return math.inf
    from scipy.stats import t
    return float(t.ppf(q, dof))
