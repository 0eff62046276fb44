"""Formulations of the fit: single and multiple shooting behind one interface.

Both give the model values of all measurements as casadi expressions of the scaled free
parameters ``theta``; the NLP each hands to IPOPT differs:

* :class:`SingleShooting` — least squares on ``theta`` alone; ``f``, ``J^T r`` and the
  Gauss-Newton Hessian ``J^T J`` come from one forward-sensitivity run per point (an
  :class:`~pbc_bond.fit.oracle.LeastSquaresOracle`); a failed evaluation is repeated once in
  other integration segments.
* :class:`MultipleShooting` — the states at shooting nodes are variables too, with continuity
  constraints; the residuals are lifted (``e = r``, ``f = e.e/2``, Hessian ``[0, I]``).

A formulation provides ``nlp(opts) -> (solver, args)``, ``evaluate(xs) -> (r, values, J)`` at
IPOPT's solution and ``notes()`` (what the status and log should add).
"""
from __future__ import annotations

from typing import Sequence

import casadi as cs
import numpy as np

from ..errors import ParameterError, SolverError
from ..simulate import Model, SolverOptions
from .oracle import LeastSquaresOracle, StopWhenStatisticallyConverged
from .problem import Experiment, Problem, experiment_grid

#: derivative options: forward sensitivities (few parameters), never adjoint CVODES runs
FORWARD = {"ad_weight": 0, "ad_weight_sp": 0}


def fwd_jacobian(expr: cs.MX, arg: cs.MX) -> cs.MX:
    """Jacobian by forward directional derivatives (one per parameter): forward CVODES
    sensitivities, never an adjoint run, whatever the output count."""
    return cs.jtimes(expr, arg, cs.MX.eye(arg.numel()))


def reduce_measurements(model: Model, exp: Experiment, traj, p) -> cs.MX:
    """Model values of all measurements of ``exp`` from a trajectory (MX)."""
    rows = model.series(traj, p, [m.output for m in exp.measurements])
    vals = []
    for m, row in zip(exp.measurements, rows):
        if m.reduce == "final":
            vals.append(row[-1])
        elif m.reduce == "delta":
            vals.append(row[-1] - row[0])
        else:
            idx = [int(np.searchsorted(traj.t, t)) for t in np.asarray(m.times, float)]
            vals.append(cs.vertcat(*[row[k] for k in idx]))
    return cs.vertcat(*[cs.vec(v) for v in vals])


def _measures_quadrature(model: Model, exp: Experiment) -> bool:
    return any(model.locate(m.output)[0] == "quadrature" for m in exp.measurements)


def shooting_function(model: Model, exp: Experiment, o: SolverOptions, segment: float | None = None) -> cs.Function:
    """``G(p_full) -> model values`` of one experiment by single shooting."""
    grid = experiment_grid(exp, segment)
    P = cs.MX.sym("p", model.np_)
    traj = model.trajectory(P, grid, o, quad=_measures_quadrature(model, exp))
    # few parameters, several outputs: forward sensitivities (ad_weight 0), never adjoint CVODES runs
    return cs.Function("G_" + exp.ident, [P], [reduce_measurements(model, exp, traj, P)], FORWARD)


def single_shooting_values(problem: Problem, theta: cs.MX, parallel: str, workers: int,
                           segment: float | None = None, experiments: Sequence[Experiment] | None = None):
    """Model values of all experiments as an MX of ``theta`` (physical = theta * scale).

    Experiments with the same sampling structure share one shooting function, mapped over
    them (``Function.map(n, "thread", workers)``).  Returns (values, experiments in value order).
    """
    model, o = problem.model, problem.options
    groups: dict[tuple, list[Experiment]] = {}
    for e in experiments if experiments is not None else problem.experiments:
        key = (tuple(experiment_grid(e, segment)),
               tuple((m.output, m.reduce, None if m.times is None else tuple(m.times)) for m in e.measurements))
        groups.setdefault(key, []).append(e)
    vals, ordered = [], []
    for exps in groups.values():
        G = shooting_function(model, exps[0], o, segment)
        Pm = cs.horzcat(*[problem.p_full(theta, e) for e in exps])
        if parallel == "thread" and len(exps) > 1:
            V = G.map(len(exps), "thread", workers)(Pm)
        else:
            V = cs.horzcat(*[G(Pm[:, j]) for j in range(len(exps))])
        vals.append(cs.vec(V))
        ordered.extend(exps)
    return cs.vertcat(*vals), ordered


class SingleShooting:
    """Least squares on the free parameters alone (module docstring)."""

    method = "single_shooting"

    def __init__(self, problem: Problem, theta: cs.MX, r_ss: cs.MX, *, parallel: str, workers: int,
                 segment: float | None, retry_segment: float | None, stop_step_se: float, progress,
                 passthrough=None) -> None:
        self.problem, self.theta, self.r_ss = problem, theta, r_ss
        self.parallel, self.workers, self.segment, self.retry_segment = parallel, workers, segment, retry_segment
        self.stop_step_se, self.progress, self.passthrough = stop_step_se, progress, passthrough
        pr = problem
        self.oracle = LeastSquaresOracle(cs.Function("r0", [theta], [r_ss]),
                                         cs.Function("rj", [theta], [r_ss, fwd_jacobian(r_ss, theta)], FORWARD),
                                         pr.sigma_known, pr.lo / pr.scale, pr.hi / pr.scale, self._fallback)
        self.stopper: StopWhenStatisticallyConverged | None = None

    def _fallback(self):
        """The same residuals integrated in other segments (restart points elsewhere)."""
        pr = self.problem
        alt = self.retry_segment or (0.4 * self.segment if self.segment else
                                     max(e.t_end for e in pr.experiments) / 8)
        ss2, ordered2 = single_shooting_values(pr, self.theta, self.parallel, self.workers, alt)
        if [id(e) for e in ordered2] != [id(e) for e in pr.experiments]:
            raise SolverError("fit: the fallback segmentation grouped the experiments differently")
        r2 = (ss2 - pr.data) / pr.sigma
        return (cs.Function("r_alt", [self.theta], [r2]),
                cs.Function("rj_alt", [self.theta], [r2, fwd_jacobian(r2, self.theta)], FORWARD))

    def nlp(self, opts: dict):
        pr, n = self.problem, len(self.problem.names)
        self._keep = keep = self.oracle.callbacks(n)
        opts = dict(opts)
        if self.stop_step_se or self.progress is not None:
            # statistical stopping: once the Gauss-Newton step is below stop_step_se standard
            # errors, further iterations only chase the integrator's noise in the residuals
            self.stopper = StopWhenStatisticallyConverged(self.oracle, n, self.stop_step_se, self.progress,
                                                          pr.names, pr.scale, self.passthrough)
            opts["iteration_callback"] = self.stopper
        x = cs.MX.sym("x", n)
        lam = cs.MX.sym("lam_f")
        opts["hess_lag"] = cs.Function("hess_gn", [x, cs.MX(0, 1), lam, cs.MX(0, 1)],
                                       [cs.triu(lam * keep["H"](x))],
                                       ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
        solver = cs.nlpsol("fit", "ipopt", {"x": x, "f": keep["f"](x)}, opts)
        return solver, {"x0": pr.theta0, "lbx": pr.lo / pr.scale, "ubx": pr.hi / pr.scale}

    def can_evaluate_without_integrating(self, xs: np.ndarray) -> bool:
        return self.oracle.cached(xs[: len(self.problem.names)])

    def evaluate(self, xs: np.ndarray):
        """(r, model values, J wrt theta) at IPOPT's solution (usually cached)."""
        pr = self.problem
        rv, J = self.oracle.rj(xs[: len(pr.names)])
        rv = np.asarray(rv).ravel()
        return rv, pr.data + pr.sigma * rv, np.asarray(J)

    def notes(self, status: str, success: bool) -> tuple[str, bool, str]:
        """(status, success, extra log) after the run: the statistical stop and repeated evaluations."""
        log = ""
        if self.stopper is not None and self.stopper.fired and status == "User_Requested_Stop":
            status, success = f"Converged: Gauss-Newton step below {self.stop_step_se:g} standard errors", True
        if self.oracle.repeated:
            status += (f"; {len(self.oracle.repeated)} evaluation(s) failed and were repeated in other "
                       "integration segments (see the log)")
            log = "\nrepeated after an integrator failure:\n" + "\n".join(self.oracle.repeated)
        return status, success, log

    def callback_error(self) -> BaseException | None:
        return self.stopper.error if self.stopper is not None else None


class MultipleShooting:
    """States at shooting nodes as variables, continuity constraints, lifted residuals."""

    method = "multiple_shooting"

    def __init__(self, problem: Problem, theta: cs.MX, r_ss: cs.MX, ss_vals: cs.MX, n_intervals: int) -> None:
        self.problem, self.theta, self.r_ss, self.ss_vals = problem, theta, r_ss, ss_vals
        model = problem.model
        if model.nz:
            raise ParameterError("fit: multiple shooting of DAEs with algebraic variables is not implemented; "
                                 "use method='single_shooting'")
        self.w, self.g, self.w0, vals = [], [], [], []
        for e in problem.experiments:
            ws, gs, v, nodes = _nodes_of(model, e, problem.options, problem.p_full(theta, e), n_intervals)
            self.w += ws
            self.g += gs
            self.w0.append(_node_guess(model, e, nodes, dict(zip(problem.names, problem.start)), problem.options))
            vals.append(v)
        self.r = (cs.vertcat(*vals) - problem.data) / problem.sigma

    def nlp(self, opts: dict):
        pr = self.problem
        e_var = cs.MX.sym("e", self.r.numel())
        x = cs.vertcat(self.theta, *self.w, e_var)
        n_other = x.numel() - e_var.numel()
        lam = cs.MX.sym("lam_f")
        lamg = cs.MX.sym("lam_g", sum(gg.numel() for gg in self.g) + self.r.numel())
        H = cs.diagcat(cs.MX(n_other, n_other), lam * cs.MX.eye(e_var.numel()))
        opts = dict(opts)
        opts["hess_lag"] = cs.Function("hess_gn", [x, cs.MX(0, 1), lam, lamg], [cs.triu(H)],
                                       ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
        solver = cs.nlpsol("fit", "ipopt", {"x": x, "f": 0.5 * cs.sumsqr(e_var),
                                            "g": cs.vertcat(*self.g, e_var - self.r)}, opts)
        e0 = np.array(cs.Function("r0", [self.theta], [self.r_ss])(pr.theta0)).ravel()
        x0 = np.concatenate([pr.theta0, *self.w0, e0])
        n_w = x0.size - len(pr.names) - e0.size
        lbx = np.concatenate([pr.lo / pr.scale, -np.inf * np.ones(n_w + e0.size)])
        ubx = np.concatenate([pr.hi / pr.scale, np.inf * np.ones(n_w + e0.size)])
        return solver, {"x0": x0, "lbx": lbx, "ubx": ubx, "lbg": 0, "ubg": 0}

    def can_evaluate_without_integrating(self, xs: np.ndarray) -> bool:
        return False

    def evaluate(self, xs: np.ndarray):
        """(r, model values, J wrt theta) by single shooting at IPOPT's theta."""
        th = self.theta
        fres = cs.Function("fres", [th], [self.r_ss, self.ss_vals, fwd_jacobian(self.r_ss, th)], FORWARD)
        rv, mv, J = (np.array(a) for a in fres(xs[: len(self.problem.names)]))
        return rv.ravel(), mv.ravel(), J

    def notes(self, status: str, success: bool) -> tuple[str, bool, str]:
        return status, success, ""

    def callback_error(self) -> BaseException | None:
        return None


def _nodes_of(model: Model, exp: Experiment, o: SolverOptions, P: cs.MX, n_int: int):
    """Shooting nodes and continuity constraints of one experiment (returns w, g, values, nodes).

    The node variables are scaled states (``x / nominal``); continuity is imposed on them."""
    grid = experiment_grid(exp)
    nodes = np.unique(np.concatenate([grid, np.linspace(0, exp.t_end, n_int + 1)]))
    x0, nom = model.start(P)
    xs = [x0 / nom]
    w, gs = [], []
    nq = model.dae.quad.numel()
    Qs = [cs.MX.zeros(nq)]
    for k, (t0, t1) in enumerate(zip(nodes[:-1], nodes[1:])):
        xf, _, qf = model.step(xs[-1] * nom, None, P, t0, t1, o, nom)
        S = cs.MX.sym(f"S{k}_" + exp.ident, model.nx)
        w.append(S)
        gs.append(xf / nom - S)
        xs.append(S)
        if nq:
            Qs.append(Qs[-1] + qf)
    keep = [int(np.searchsorted(nodes, t)) for t in grid]
    X = cs.horzcat(*[xs[k] for k in keep]) * cs.repmat(nom, 1, len(grid))
    Q = cs.horzcat(*[Qs[k] for k in keep]) if nq else cs.MX(0, len(grid))
    from ..simulate import Trajectory
    vals = reduce_measurements(model, exp, Trajectory(grid, X, cs.MX(0, len(grid)), Q, {}), P)
    return w, gs, vals, nodes


def _node_guess(model: Model, exp: Experiment, nodes: np.ndarray, start: dict, o: SolverOptions) -> np.ndarray:
    """Initial values of the shooting nodes: a simulation at the start values (scaled states)."""
    from ..simulate import simulate
    params = {**exp.fixed, **start}
    res = simulate(model, nodes[-1], t_grid=nodes, params=params, rtol=o.rtol, atol=o.atol)
    nom = model.start(model.parameters(params))[1]
    X = np.vstack([res[n] for n in model.dae.x_names])
    return (X[:, 1:] / nom[:, None]).T.ravel()
