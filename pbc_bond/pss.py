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
"""
from __future__ import annotations

import os
import sys
import tempfile
import time as _time
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import casadi as cs
import numpy as np

from .errors import ParameterError, SolverError
from .interrupt import raise_if_interrupted, sigint_guard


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
        ``dx(t0+T)/dx0`` at the last iterate (its eigenvalues: the Floquet multipliers).
    result : Result
        The final period simulated from ``x0`` (outputs, aliases, ledger).
    params : numpy.ndarray
        The full parameter vector.
    wall_s : float
    history : list of float
        The largest relative residual at each Newton iterate.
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


def _named(names: Sequence[str], v) -> str:
    return ", ".join(f"{n}={x:.6g}" for n, x in zip(names, v))


def periodic_steady_state(model, period: float, params: Mapping[str, float] | None = None,
                          x0: Mapping[str, float] | None = None, t0: float = 0.0, tol: float = 1e-6,
                          max_iter: int = 20, rtol: float = 1e-9, atol: float = 1e-9,
                          max_step: float | None = None, n_out: int = 2001) -> PeriodicSteadyState:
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

    Returns
    -------
    PeriodicSteadyState
        ``converged`` False (not an exception) when Newton stops without meeting ``tol``:
        a caller reports it.

    Raises
    ------
    SolverError
        If an integration fails (the starting state is named).
    """
    from .simulate import _model_of, simulate
    if not (isinstance(period, (int, float)) and np.isfinite(period) and period > 0):
        raise ParameterError(f"periodic_steady_state: period must be a time > 0 s, not {period!r}")
    if not tol > 0:
        raise ParameterError(f"periodic_steady_state: tol must be > 0, not {tol!r}")
    with sigint_guard():
        t_wall = _time.perf_counter()
        m = _model_of(model, False)
        p = m.parameters(params)
        x, nom = m.start(p, x0)
        shoot = _Shooter(m, float(period), float(t0), rtol, atol, max_step)
        names = m.dae.x_names
        periods, history = 0, []
        floor = atol * nom

        def evaluate(xk):
            nonlocal periods
            n = np.maximum(np.abs(xk), nom_now)
            xf, M = shoot(xk, p, n)
            periods += 1
            scale = np.maximum(np.maximum(np.abs(xk), np.abs(xf)), floor)
            return xf, M, np.abs(xf - xk) / scale

        nom_now = nom
        xf, M, rel = evaluate(x)
        nom_now = np.where(np.abs(xf) > 0, np.maximum(np.abs(xf), floor), nom)  # the states' own magnitudes
        iters, converged = 0, bool(np.all(rel <= tol))
        history.append(float(rel.max()))
        while not converged and iters < max_iter:
            iters += 1
            try:
                dx = np.linalg.solve(M - np.eye(m.nx), -(xf - x))
            except np.linalg.LinAlgError:
                raise SolverError("periodic steady state: M - I is singular (a Floquet multiplier at 1: a state with "
                                  "no restoring dynamics, e.g. a free integrator or a conserved quantity)") from None
            lam = 1.0
            while True:
                x1 = x + lam * dx
                xf1, M1, rel1 = evaluate(x1)
                if rel1.max() < rel.max() or lam < 1.0 / 64:
                    break
                lam *= 0.5
            x, xf, M, rel = x1, xf1, M1, rel1
            history.append(float(rel.max()))
            converged = bool(np.all(rel <= tol))
        x0_named = dict(zip(names, map(float, x)))
        res = simulate(m, t_end=t0 + period, t_start=t0, n_out=n_out, params=params, x0=x0_named, rtol=rtol,
                       atol=atol, max_step=max_step)
        periods += 1
        return PeriodicSteadyState(float(period), float(t0), converged, iters, dict(zip(names, map(float, rel))),
                                   tol, periods, x0_named, M, res, p, _time.perf_counter() - t_wall, history)
