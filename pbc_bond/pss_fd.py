"""One period's end state and a finite-difference monodromy matrix, through the event-handling runs.

The shooting of :func:`pbc_bond.pss.periodic_steady_state` needs ``x(t0 + T; x0)`` and
``M = dx(t0 + T)/dx0``.  casadi's forward sensitivities give ``M`` exactly for a smooth model,
but not across a state event's reset (a rigid impact, a valve seating: the reset map and the
shift of the event time, the saltation matrix, are not in the integrator's sensitivities).
Here every evaluation is an ordinary run over one period -- the same run
:func:`pbc_bond.simulate.simulate` makes, locating and applying every event -- and ``M`` is
formed column by column by forward differences::

    M[:, j] = (x(t0 + T; x0 + h s_j e_j) - x(t0 + T; x0)) / (h s_j)

with ``s_j`` the state's scale (its magnitude, floored at its nominal value) and ``h`` the
relative step.  A full matrix costs ``nx`` runs of one period beyond the base run; between full
matrices :func:`broyden_update` corrects ``M`` from each Newton step's own run (one period).

The differences carry the integrator's error divided by the step: with run tolerances
``rtol`` the columns are good to about ``rtol / h`` (``h = 1e-5`` and ``rtol = 1e-10``: 1e-5),
which Newton needs only roughly (an inexact Jacobian slows, not moves, the converged state:
the residual is evaluated by the same runs).
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from .errors import SolverError


class FiniteDifferenceShooter:
    """``x0 -> x(t0 + T)`` by one event-handling run, and ``M`` by finite differences.

    Parameters
    ----------
    model : Model
    period, t0 : float
        The period (s) and the time the shooting period starts at (s).
    p : numpy.ndarray
        The full parameter vector.
    rtol, atol : float
        Run tolerances (``atol`` on states scaled by their magnitude).
    max_step : float, optional
        Integrator step bound (s); elements' hints (a clock's) lower it.
    step : float
        Relative finite-difference step ``h``.
    event_grid : int
        Intervals per period at whose ends the event indicators are watched (as
        :func:`~pbc_bond.simulate.simulate` watches them on its output grid): an indicator that
        crosses zero and back within one interval is missed.
    """

    def __init__(self, model, period: float, t0: float, p: np.ndarray, rtol: float, atol: float,
                 max_step: float | None, step: float = 1e-5, event_grid: int = 200) -> None:
        from .simulate import SolverOptions, step_bound
        if not 0 < step < 1:
            raise ValueError(f"finite-difference monodromy: the relative step must be in (0, 1), not {step!r}")
        self.model, self.period, self.t0, self.p, self.h = model, float(period), float(t0), p, float(step)
        self.options = SolverOptions(rtol=rtol, atol=atol, max_step=step_bound(model, max_step))
        self.event_grid = int(event_grid)
        self.runs = 0

    def end(self, x: np.ndarray, nom: np.ndarray) -> np.ndarray:
        """The state one period after ``x`` (one run; events located and applied)."""
        from .interrupt import raise_if_interrupted
        from .simulate import _run_events
        m, t0, t1 = self.model, self.t0, self.t0 + self.period
        x = np.asarray(x, float)
        self.runs += 1
        try:
            if m.dae.events:
                # the event loop watches the indicators at the grid's points and steps a normalised-time
                # integrator (one unit per grid interval): the step bound in those units
                o = self.options
                if o.max_step:
                    o = replace(o, max_step=o.max_step * self.event_grid / self.period)
                grid = np.linspace(t0, t1, self.event_grid + 1)
                xf = _run_events(m, grid, self.p, x, nom, o)[0][:, -1]
            else:
                F = m.integrator(np.array([t0, t1]), self.options, quad=False)
                args = {"x0": x / nom, "p": np.concatenate([self.p, nom])}
                if m.nz:
                    args["z0"] = m.consistent_z(x, self.p, t0)
                try:
                    xf = np.array(F(**args)["xf"], float)[:, -1] * nom
                except RuntimeError as exc:
                    raise_if_interrupted(exc)
                    raise SolverError(str(exc).strip().splitlines()[-1][:200]) from None
        except SolverError as exc:
            raise SolverError(f"periodic steady state: the run of one period from t={t0:.6g} s failed at "
                              f"x0 = {_named(m.dae.x_names, x)}: {exc}") from None
        if not np.all(np.isfinite(xf)):
            raise SolverError(f"periodic steady state: non-finite state after one period from "
                              f"x0 = {_named(m.dae.x_names, x)}")
        return np.asarray(xf, float)

    def jacobian(self, x: np.ndarray, xf: np.ndarray, scale: np.ndarray, nom: np.ndarray) -> np.ndarray:
        """``M = dx(t0 + T)/dx0`` at ``x`` (whose end state is ``xf``) by forward differences:
        ``nx`` runs, state ``j`` stepped by ``h scale_j``."""
        n = len(x)
        M = np.empty((n, n))
        for j in range(n):
            dj = self.h * scale[j]
            xj = np.array(x, float)
            xj[j] += dj
            M[:, j] = (self.end(xj, nom) - xf) / dj
        return M


def broyden_update(M: np.ndarray, dx: np.ndarray, dxf: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Broyden's ("good") rank-one correction of a monodromy estimate from one step.

    After a step ``dx`` whose end states differ by ``dxf``, the updated ``M`` maps ``dx`` to
    ``dxf`` exactly and is unchanged on directions orthogonal to ``dx`` -- orthogonal in the
    states scaled by ``scale`` (so that a pressure in Pa and a mass in kg weigh alike)::

        Ms += (dxf_s - Ms dx_s) dx_s^T / (dx_s^T dx_s),   Ms = M scale_j / scale_i
    """
    Ms = M * scale[None, :] / scale[:, None]
    u, v = dx / scale, dxf / scale
    nrm = float(u @ u)
    if not nrm > 0:
        return M
    Ms = Ms + np.outer(v - Ms @ u, u) / nrm
    return Ms * scale[:, None] / scale[None, :]


def _named(names, v) -> str:
    return ", ".join(f"{n}={x:.6g}" for n, x in zip(names, v))
