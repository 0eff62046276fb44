"""Periodic steady state of a clocked model by shooting.

For a model driven by a clock of period ``T`` (a PWM switch), the periodic steady state is
the initial state ``x0`` whose trajectory returns to itself after one period,
``r(x0) = x(t0 + T; x0) - x0 = 0``.  Newton solves it with the monodromy matrix
``M = dx(t0 + T)/dx0`` that casadi's forward sensitivities of the integrator give through
every switching edge of the period::

    (M - I) dx = -r(x_k),   x_{k+1} = x_k + lambda dx

(``lambda`` halved while the residual grows).  A linear periodic system converges in one step;
a converter with smooth diodes in a few.  Converged when, in every state, the cycle-to-cycle
change ``|r_i|`` is at most ``tol`` times the state's magnitude over the period ends
(``max(|x0_i|, |x_i(t0 + T)|)``, floored at ``atol`` times its nominal value).

Each Newton iteration integrates one period with ``nx`` sensitivity directions; the result
counts every period integrated (:attr:`PeriodicSteadyState.periods_simulated`) so that it
compares with a transient that simply runs until the ripple repeats.

``monodromy="finite_difference"`` (the default for a model with state events, whose resets the
integrator's sensitivities do not cross) forms ``M`` from ``nx`` extra runs of one period
through the event-handling loop (:mod:`pbc_bond.pss_fd`) and corrects it between full matrices
by Broyden's update from each Newton step's own run.

A linear invariant of the flow (a volume that is the integral of the ball's velocity, a stop's
displacement state beside the position it integrates) is a Floquet multiplier at 1: ``M - I``
is singular along it while the residual has no component there.  The Newton step then solves
``(M - I) dx = -r`` together with ``c^T dx = 0`` for the left null vectors ``c`` of ``M - I``
(singular values below :data:`CONSERVED_GAP`, scaled states): the iterate keeps the initial
state's invariants.  When the residual itself lies along such a direction (a free integrator)
no periodic state exists and the shooting says so.
"""
from __future__ import annotations

import os
import sys
import tempfile
import time as _time
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Mapping

import casadi as cs
import numpy as np

from .errors import ParameterError, SolverError
from .interrupt import raise_if_interrupted, sigint_guard
from .pss_fd import FiniteDifferenceShooter, _named, broyden_update

#: ways to form the monodromy matrix (``"auto"``: finite differences when the model has state events)
MONODROMY = ("auto", "sensitivity", "finite_difference")

#: singular values of the scaled ``M - I`` below this are conserved directions (a multiplier
#: within about this of 1: a mode that would take more than its inverse in periods to decay)
CONSERVED_GAP = 1e-4


@dataclass
class PeriodicSteadyState:
    """A periodic steady state found by shooting.

    Attributes
    ----------
    period, t0 : float
        The period (s) and the time the shooting period starts at (s).
    converged : bool
    newton_iterations : int
    residual : dict
        ``{state: |x(t0+T) - x0| / scale}`` at the last iterate.
    tolerance : float
        The relative cycle-to-cycle tolerance each state met (or not).
    periods_simulated : int
        Periods integrated: Newton evaluations, backtracking trials and the final period.
    x0 : dict
        The periodic initial state by name (SI).
    monodromy : numpy.ndarray
        ``dx(t0+T)/dx0`` at the last iterate (its eigenvalues: the Floquet multipliers); by finite
        differences, formed afresh there (``nx`` runs, counted in ``periods_simulated``).
    result : Result
        The final period simulated from ``x0`` (outputs, aliases, ledger).
    params : numpy.ndarray
        The full parameter vector.
    wall_s : float
    history : list of float
        The largest relative residual at each Newton iterate.
    monodromy_method : str
        ``"sensitivity"`` or ``"finite_difference"`` (how ``monodromy`` was formed).
    """

    period: float
    t0: float
    converged: bool
    newton_iterations: int
    residual: dict[str, float]
    tolerance: float
    periods_simulated: int
    x0: dict[str, float]
    monodromy: np.ndarray
    result: object
    params: np.ndarray
    wall_s: float
    history: list[float] = field(default_factory=list)
    monodromy_method: str = "sensitivity"

    @property
    def max_residual(self) -> float:
        return max(self.residual.values(), default=0.0)

    def mean(self, name: str) -> float:
        """Mean of a series over the period (trapezoidal on the final period's grid)."""
        t, y = self.result.t, np.asarray(self.result[name], float)
        return float(np.trapezoid(y, t) / (t[-1] - t[0]))

    def ripple(self, name: str) -> float:
        """Peak-to-peak of a series over the period."""
        y = np.asarray(self.result[name], float)
        return float(np.max(y) - np.min(y))

    def floquet_multipliers(self) -> np.ndarray:
        """Eigenvalues of the monodromy matrix, largest first (all inside the unit circle: stable)."""
        ev = np.linalg.eigvals(self.monodromy)
        return ev[np.argsort(-np.abs(ev))]


@contextmanager
def _held_output():
    """Hold what C code writes to file descriptors 1 and 2 meanwhile: ``{1: text, 2: text}``.

    casadi prints a failing nested integrator's inputs before it raises; the shooting drops that
    dump when it fails (its own error names the state) and passes everything on otherwise."""
    held: dict[int, str] = {1: "", 2: ""}
    try:
        sys.stdout.flush()
        sys.stderr.flush()
        saved = {fd: os.dup(fd) for fd in (1, 2)}
    except (OSError, ValueError, AttributeError):  # no file descriptors to hold
        yield held
        return
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        files = {1: out, 2: err}
        for fd, f in files.items():
            os.dup2(f.fileno(), fd)
        try:
            yield held
        finally:
            for fd, f in files.items():
                os.dup2(saved[fd], fd)
                os.close(saved[fd])
                f.seek(0)
                held[fd] = f.read().decode(errors="replace")


class _Shooter:
    """One period's end state and monodromy matrix, ``(x0, p) -> (x(t0+T), M)``, unscaled."""

    def __init__(self, model, period: float, t0: float, rtol: float, atol: float, max_step: float | None) -> None:
        from .simulate import SolverOptions, step_bound
        self.model = model
        self.options = SolverOptions(rtol=rtol, atol=atol, max_step=step_bound(model, max_step))
        F = model.integrator(np.array([t0, t0 + period]), self.options, quad=False)
        nx, nz = model.nx, model.nz
        xs = cs.MX.sym("xs", nx)
        pe = cs.MX.sym("pe", model.np_ + nx)
        args = {"x0": xs, "p": pe}
        ins = [xs, pe]
        if nz:
            z0 = cs.MX.sym("z0", nz)
            args["z0"] = z0
            ins.append(z0)
        xf = F(**args)["xf"][:, -1]
        self.fun = cs.Function("shoot", ins, [xf, cs.jacobian(xf, xs)])
        self.t0 = t0

    def __call__(self, x: np.ndarray, p: np.ndarray, nom: np.ndarray):
        m = self.model
        args = [x / nom, np.concatenate([p, nom])]
        if m.nz:
            args.append(m.consistent_z(x, p, self.t0))
        failure = None
        with _held_output() as held:
            try:
                xf, J = self.fun(*args)
            except RuntimeError as exc:
                failure = exc
        if failure is not None:
            raise_if_interrupted(failure)
            said = str(failure).strip().splitlines()[-1][:200]
            raise SolverError(f"periodic steady state: the integration of one period from t={self.t0:.6g} s failed "
                              f"at x0 = {_named(m.dae.x_names, x)}: {said}") from None
        sys.stdout.write(held[1])
        sys.stderr.write(held[2])
        xf = np.array(xf, float).ravel() * nom
        M = np.array(J, float) * nom[:, None] / nom[None, :]
        return xf, M


def _newton_step(M: np.ndarray, r: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """``dx`` with ``(M - I) dx = -r`` and ``c^T dx = 0`` on conserved directions (module docstring)."""
    n = len(r)
    A = M * scale[None, :] / scale[:, None] - np.eye(n)
    b = -r / scale
    U, sv, _ = np.linalg.svd(A)
    kept = sv < CONSERVED_GAP
    if not kept.any():
        return np.linalg.solve(A, b) * scale
    C = U[:, kept]
    if np.linalg.norm(C.T @ b) > 0.5 * np.linalg.norm(b):
        raise SolverError("periodic steady state: M - I is singular (a Floquet multiplier at 1) and the cycle-to-cycle "
                          "change lies along it: a state with no restoring dynamics, e.g. a free integrator or a "
                          "conserved quantity that the period changes")
    dx = np.linalg.lstsq(np.vstack([A, C.T]), np.concatenate([b, np.zeros(C.shape[1])]), rcond=None)[0]
    return dx * scale


def periodic_steady_state(model, period: float, params: Mapping[str, float] | None = None,
                          x0: Mapping[str, float] | None = None, t0: float = 0.0, tol: float = 1e-6,
                          max_iter: int = 20, rtol: float = 1e-9, atol: float = 1e-9,
                          max_step: float | None = None, n_out: int = 2001, monodromy: str = "auto",
                          fd_step: float = 1e-4, broyden: bool = True, event_grid: int = 200) -> PeriodicSteadyState:
    """The periodic steady state of a clocked model by Newton shooting (module docstring).

    Parameters
    ----------
    model : Model or BondGraph
        A model whose only time dependence has period ``period`` (a PWM clock).
    period : float
        The period (s).
    params : mapping, optional
        Parameter values by name (SI).
    x0 : mapping, optional
        Starting guess of the periodic state by name (default: the model's initial state).
    t0 : float
        Start of the shooting period (s); a point away from the switching edges (mid off-time)
        gives the best-conditioned iteration.
    tol : float
        Relative cycle-to-cycle tolerance, met in every state.
    max_iter : int
        Newton iterations at most.
    rtol, atol : float
        Integrator tolerances (``atol`` on states scaled by their magnitude).
    max_step : float, optional
        Integrator step bound (s); elements' hints (a clock's) lower it.
    n_out : int
        Output points of the final period (means and ripples).
    monodromy : "auto", "sensitivity" or "finite_difference"
        How ``M`` is formed: casadi's forward sensitivities through the integrator (one period
        with ``nx`` directions per Newton iteration), or forward differences of event-handling
        runs (``nx`` extra runs of one period per full matrix, :mod:`pbc_bond.pss_fd`).
        ``"auto"``: finite differences when the model has state events, else sensitivities.
    fd_step : float
        Relative step of the finite differences (of each state's scale): the columns carry the
        run error over the step (``rtol / fd_step``) and the curvature times the step.
    broyden : bool
        (finite differences) Correct ``M`` by Broyden's update after a step that at least halves
        the residual, instead of forming it again (one run instead of ``nx + 1``).
    event_grid : int
        (finite differences, a model with events) Intervals per period at whose ends the runs
        watch the event indicators (:class:`~pbc_bond.pss_fd.FiniteDifferenceShooter`).

    Returns
    -------
    PeriodicSteadyState
        ``converged`` False (not an exception) when Newton stops without meeting ``tol``:
        a caller reports it.

    Raises
    ------
    SolverError
        If an integration fails (the starting state is named), or a Floquet multiplier at 1 leaves
        no periodic state (a free integrator).
    ParameterError
        A bad period, tolerance or ``monodromy``; ``"sensitivity"`` asked of a model with state events.
    """
    from .simulate import _model_of, simulate
    if not (isinstance(period, (int, float)) and np.isfinite(period) and period > 0):
        raise ParameterError(f"periodic_steady_state: period must be a time > 0 s, not {period!r}")
    if not tol > 0:
        raise ParameterError(f"periodic_steady_state: tol must be > 0, not {tol!r}")
    if monodromy not in MONODROMY:
        raise ParameterError(f"periodic_steady_state: monodromy must be one of {', '.join(MONODROMY)}, "
                             f"not {monodromy!r}")
    with sigint_guard():
        t_wall = _time.perf_counter()
        m = _model_of(model, False)
        method = monodromy_method(m, monodromy)
        p = m.parameters(params)
        x, nom = m.start(p, x0)
        names = m.dae.x_names
        sensitivity_periods, history = 0, []
        floor = atol * nom
        if method == "sensitivity":
            shoot = _Shooter(m, float(period), float(t0), rtol, atol, max_step)
        else:
            fd = FiniteDifferenceShooter(m, float(period), float(t0), p, rtol, atol, max_step, fd_step, event_grid)

        def evaluate(xk, jacobian: bool):
            nonlocal sensitivity_periods
            n = np.maximum(np.abs(xk), nom_now)
            if method == "sensitivity":
                xf, M = shoot(xk, p, n)
                sensitivity_periods += 1
            else:
                xf = fd.end(xk, n)
                M = fd.jacobian(xk, xf, n, n) if jacobian else None
            scale = np.maximum(np.maximum(np.abs(xk), np.abs(xf)), floor)
            return xf, M, np.abs(xf - xk) / scale

        nom_now = nom
        xf, M, rel = evaluate(x, True)
        nom_now = np.where(np.abs(xf) > 0, np.maximum(np.abs(xf), floor), nom)  # the states' own magnitudes
        iters, converged = 0, bool(np.all(rel <= tol))
        history.append(float(rel.max()))
        while not converged and iters < max_iter:
            iters += 1
            dx = _newton_step(M, xf - x, np.maximum(np.abs(x), nom_now))
            lam = 1.0
            while True:
                x1 = x + lam * dx
                try:
                    xf1, M1, rel1 = evaluate(x1, False)
                except SolverError:  # a full step out of the model's domain (a negative gas mass): shorter
                    if lam < 1.0 / 64:
                        raise
                    lam *= 0.5
                    continue
                if rel1.max() < rel.max() or lam < 1.0 / 64:
                    break
                lam *= 0.5
            converged = bool(np.all(rel1 <= tol))
            if M1 is None and not converged:
                if broyden and lam == 1.0 and rel1.max() <= 0.5 * rel.max():
                    M1 = broyden_update(M, x1 - x, xf1 - xf, np.maximum(np.abs(x1), nom_now))
                else:
                    M1 = fd.jacobian(x1, xf1, np.maximum(np.abs(x1), nom_now), np.maximum(np.abs(x1), nom_now))
            x, xf, M, rel = x1, xf1, (M if M1 is None else M1), rel1
            history.append(float(rel.max()))
        if method == "finite_difference" and iters:  # the monodromy of the orbit found, not of the last step
            M = fd.jacobian(x, xf, np.maximum(np.abs(x), nom_now), np.maximum(np.abs(x), nom_now))
        x0_named = dict(zip(names, map(float, x)))
        res = simulate(m, t_end=t0 + period, t_start=t0, n_out=n_out, params=params, x0=x0_named, rtol=rtol,
                       atol=atol, max_step=max_step)
        periods = sensitivity_periods + (0 if method == "sensitivity" else fd.runs) + 1
        return PeriodicSteadyState(float(period), float(t0), converged, iters, dict(zip(names, map(float, rel))),
                                   tol, periods, x0_named, M, res, p, _time.perf_counter() - t_wall, history,
                                   method)


def monodromy_method(model, monodromy: str = "auto") -> str:
    """``"sensitivity"`` or ``"finite_difference"``: what ``monodromy`` means for ``model``
    (``"auto"``: finite differences exactly when the model has state events)."""
    events = bool(model.dae.events)
    if monodromy == "auto":
        return "finite_difference" if events else "sensitivity"
    if monodromy == "sensitivity" and events:
        where = sorted({e.element for e in model.dae.events})
        raise ParameterError(f"periodic_steady_state: monodromy='sensitivity' does not cross the state events of "
                             f"{', '.join(where)} (their resets are not in the integrator's sensitivities); use "
                             f"monodromy='finite_difference'")
    return monodromy
