"""Small-signal transfer functions of a switched model about its periodic steady state.

Linearised about the periodic orbit ``x*(t)`` (:func:`pbc_bond.pss.periodic_steady_state`),
the switched model is linear and time-periodic::

    dx' = A(t) dx + b(t) du(t),   dy = c(t) dx + d(t) du(t),   A = df/dx, b = df/du along x*(t)

With ``du = exp(j w t)`` the steady response is ``dx(t) = exp(j w t) q(t)``, ``q`` periodic, so
``dx(t0 + T) = exp(j w T) dx(t0)``; with ``dx(t0 + T) = M dx(t0) + G(w)`` (``M`` the monodromy
matrix, ``G`` the response from ``dx(t0) = 0``)::

    (exp(j w T) I - M) dx(t0) = G(w)

and the transfer function is the component of ``dy`` at the input's frequency,
``H(j w) = (1/T) integral over the period of dy(t) exp(-j w t) dt`` -- what a network analyser
or SIMPLIS's AC analysis measures on the switched circuit.  Each frequency integrates the
orbit and the real and imaginary parts of ``dx`` over one period twice (for ``G`` and for
``H``), with casadi's exact ``A(t), b(t)`` through every switching edge.  Valid up to half the
switching frequency (above it the response at ``w`` mixes with its side bands).
"""
from __future__ import annotations

import time as _time
from dataclasses import dataclass
from typing import Sequence

import casadi as cs
import numpy as np

from .errors import SolverError
from .interrupt import raise_if_interrupted, sigint_guard
from .linear import system_of


@dataclass
class FrequencyResponse:
    """A transfer function on a frequency grid.

    Attributes
    ----------
    f_Hz : numpy.ndarray
    H : numpy.ndarray
        Complex response ``output / input`` (SI units), shape ``(len(f_Hz), len(outputs))``.
    input : str
    outputs : list of str
    method : str
        ``"averaged"`` or ``"switched"``.
    wall_s : float
    """

    f_Hz: np.ndarray
    H: np.ndarray
    input: str
    outputs: list[str]
    method: str
    wall_s: float = 0.0

    def of(self, output: str) -> np.ndarray:
        return self.H[:, self.outputs.index(output)]

    def mag_dB(self, output: str) -> np.ndarray:
        return 20 * np.log10(np.abs(self.of(output)))

    def phase_deg(self, output: str) -> np.ndarray:
        """Phase (degrees), unwrapped along the frequency grid, starting in (-180, 180]."""
        return np.degrees(np.unwrap(np.angle(self.of(output))))


class _Variational:
    """The orbit and its first variation over one period, for one input (module docstring)."""

    def __init__(self, model, input: str, outputs: Sequence[str], t0: float, period: float, rtol: float,
                 atol: float, max_step: float | None) -> None:
        from .simulate import SolverOptions, step_bound
        if model.dae.events:
            where = ", ".join(sorted({e.element for e in model.dae.events}))
            raise SolverError(f"switched small-signal response: the variational equations do not cross the state "
                              f"events of {where} (their resets and event-time shifts); model the contact or "
                              f"seat as a compliant stop instead")
        s = system_of(model)
        if s.nz:
            raise SolverError("switched small-signal response: the model has algebraic unknowns; it needs an ODE "
                              "model (give the switch node a capacitance)")
        nx = s.nx
        iu = s.input_index(input)
        u = s.p[iu]
        h = cs.vertcat(*[s.output_expr(o) for o in outputs])
        nom = cs.SX.sym("nom", nx)
        w = cs.SX.sym("w")
        xs, ar, ai = cs.SX.sym("xs", nx), cs.SX.sym("ar", nx), cs.SX.sym("ai", nx)
        x, dxr, dxi = nom * xs, nom * ar, nom * ai
        f = s.ode
        A, b = cs.jacobian(f, s.x), cs.jacobian(f, u)
        c, d = cs.jacobian(h, s.x), cs.jacobian(h, u)
        co, si = cs.cos(w * s.t), cs.sin(w * s.t)
        ode = cs.vertcat(f / nom, (A @ dxr + b * co) / nom, (A @ dxi + b * si) / nom)
        yr, yi = c @ dxr + d * co, c @ dxi + d * si
        quad = cs.vertcat(yr * co + yi * si, yi * co - yr * si) / period
        sub = lambda e: cs.substitute(e, s.x, x)
        dae = {"x": cs.vertcat(xs, ar, ai), "t": s.t, "p": cs.vertcat(s.p, nom, w), "ode": sub(ode),
               "quad": sub(quad)}
        o = SolverOptions(rtol=rtol, atol=atol, max_step=step_bound(model, max_step))
        opts = {"abstol": o.atol, "reltol": o.rtol, "max_num_steps": o.max_num_steps, "quad_err_con": True,
                "show_eval_warnings": False, "disable_internal_warnings": True}
        if o.max_step:
            opts["max_step_size"] = o.max_step
        self.F = cs.integrator("variational", "cvodes", dae, t0, [t0 + period], opts)
        self.nx, self.ny, self.t0, self.period = nx, len(outputs), t0, period

    def __call__(self, x0: np.ndarray, p: np.ndarray, nom: np.ndarray, w: float, dx0: np.ndarray):
        """``(dx(t0+T), H)`` from ``dx(t0) = dx0`` (complex) at angular frequency ``w``."""
        X0 = np.concatenate([x0 / nom, dx0.real / nom, dx0.imag / nom])
        try:
            out = self.F(x0=X0, p=np.concatenate([p, nom, [w]]))
        except RuntimeError as exc:
            raise_if_interrupted(exc)
            raise SolverError(f"switched small-signal response: the variational integration failed at "
                              f"f = {w / 2 / np.pi:.6g} Hz: {str(exc).strip().splitlines()[-1][:200]}") from None
        xf = np.array(out["xf"], float).ravel()
        n = self.nx
        dxT = (xf[n:2 * n] + 1j * xf[2 * n:]) * nom
        q = np.array(out["qf"], float).ravel()
        return dxT, q[: self.ny] + 1j * q[self.ny:]


def switched_response(model, pss, input: str, outputs: Sequence[str], f_Hz: Sequence[float],
                      rtol: float = 1e-9, atol: float = 1e-9, max_step: float | None = None) -> FrequencyResponse:
    """Small-signal transfer functions ``outputs / input`` of a switched model about its
    periodic steady state ``pss`` (module docstring).

    Parameters
    ----------
    model : Model
        The switched model (an ODE: its switch nodes carry a capacitance).
    pss : PeriodicSteadyState
        Its periodic steady state (:func:`pbc_bond.pss.periodic_steady_state`), converged.
    input : str
        A parameter held constant by the switched model (a duty, a source's effort).
    outputs : sequence of str
    f_Hz : sequence of float
        Frequencies (Hz), below half the switching frequency.

    Returns
    -------
    FrequencyResponse
    """
    if not pss.converged:
        raise SolverError("switched small-signal response: the periodic steady state has not converged "
                          f"(residual {pss.max_residual:.3g} > {pss.tolerance:g})")
    f = np.atleast_1d(np.asarray(f_Hz, float))
    with sigint_guard():
        t_wall = _time.perf_counter()
        var = _Variational(model, input, outputs, pss.t0, pss.period, rtol, atol, max_step)
        names = list(pss.x0)
        x0 = np.array([pss.x0[n] for n in names])
        nom = np.maximum(np.abs(x0), 1e-300)
        nom = np.where(np.abs(x0) > 0, nom, 1.0)
        M, T, n = pss.monodromy, pss.period, len(names)
        H = np.empty((len(f), len(outputs)), complex)
        for k, fk in enumerate(f):
            w = 2 * np.pi * fk
            G, _ = var(x0, pss.params, nom, w, np.zeros(n, complex))
            dx0 = np.linalg.solve(np.exp(1j * w * T) * np.eye(n) - M, G)
            _, H[k] = var(x0, pss.params, nom, w, dx0)
        return FrequencyResponse(f, H, input, list(outputs), "switched", _time.perf_counter() - t_wall)
