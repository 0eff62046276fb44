"""Linearisation of a model at a point: a named state-space system from exact Jacobians.

A model's DAE ``x' = f(x, z, p, t)``, ``0 = g(x, z, p, t)``, ``y = h(x, z, p, t)`` is linearised
in the states ``x`` and in the parameters chosen as inputs ``u`` (a source's effort or flow, a
graph parameter such as a PWM duty).  Algebraic unknowns are eliminated through the index-1
condition (``g_z`` invertible)::

    dz = -g_z^-1 (g_x dx + g_u du)
    A = f_x - f_z g_z^-1 g_x          B = f_u - f_z g_z^-1 g_u
    C = h_x - h_z g_z^-1 g_x          D = h_u - h_z g_z^-1 g_u

Every Jacobian is casadi's (algorithmic differentiation), evaluated once.  The point is an
equilibrium (Newton on ``f = 0, g = 0``, :func:`equilibrium`) or a given state and time.

Anything with a ``system()`` method returning a :class:`System` is linearised the same way:
a compiled :class:`~pbc_bond.simulate.Model`, and the state-space averaged model of a switched
converter (:func:`pbc_bond.averaging.averaged`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Sequence

import casadi as cs
import numpy as np

from .errors import ParameterError, SolverError


@dataclass
class System:
    """The symbolic DAE a linearisation reads, with the names and units of its variables.

    Attributes
    ----------
    x, z, p, t : casadi.SX
        States, algebraic unknowns, parameters, time.
    ode, alg, y : casadi.SX
        ``f``, ``g`` and the named outputs ``h``.
    x_names, z_names, p_names, y_names : list of str
    p_default : numpy.ndarray
        Parameter values the model was built with.
    x_guess, z_guess : numpy.ndarray
        Where a Newton search for an equilibrium starts (a model's initial state).
    x_nominal : numpy.ndarray
        Magnitudes of the states (convergence tests).
    units : mapping
        ``{name: SI unit}`` of states, outputs, aliases and parameters (``"?"`` unknown).
    aliases : mapping
        ``{alias: (source output, sign)}`` (``"C_out.v"`` -> the bond effort it reads).
    """

    x: cs.SX
    z: cs.SX
    p: cs.SX
    t: cs.SX
    ode: cs.SX
    alg: cs.SX
    y: cs.SX
    x_names: list[str]
    z_names: list[str]
    p_names: list[str]
    y_names: list[str]
    p_default: np.ndarray
    x_guess: np.ndarray
    z_guess: np.ndarray
    x_nominal: np.ndarray
    units: Mapping[str, str] = field(default_factory=dict)
    aliases: Mapping[str, tuple[str, float]] = field(default_factory=dict)
    input_aliases: Mapping[str, str] = field(default_factory=dict)

    @property
    def nx(self) -> int:
        return int(self.x.numel())

    @property
    def nz(self) -> int:
        return int(self.z.numel())

    def parameter_vector(self, params: Mapping[str, float] | None) -> np.ndarray:
        """The default parameters with ``params`` (by name) replaced."""
        p = np.array(self.p_default, float)
        at = {n: i for i, n in enumerate(self.p_names)}
        for k, v in (params or {}).items():
            if k not in at:
                import difflib
                close = difflib.get_close_matches(k, list(at), n=4)
                raise ParameterError(f"unknown parameter '{k}'; did you mean {close}?")
            p[at[k]] = float(v)
        return p

    def input_index(self, name: str) -> int:
        """The parameter an input designates: a parameter name (``"duty"``, ``"V_in.e"``) or a
        source element's name (``"V_in"``: its effort ``e`` or flow ``f`` parameter)."""
        name = self.input_aliases.get(name, name)
        if name in self.p_names:
            return self.p_names.index(name)
        for var in ("e", "f"):
            if f"{name}.{var}" in self.p_names:
                return self.p_names.index(f"{name}.{var}")
        import difflib
        close = difflib.get_close_matches(name, self.p_names, n=4)
        raise ParameterError(f"input '{name}' is neither a parameter nor a source of the model; did you mean "
                             f"{close}? (a source's effort/flow parameter or a graph parameter such as a duty)")

    def output_row(self, name: str) -> tuple[str, int, float]:
        """Where an output lives: ``(kind, index, sign)``, kind ``"state"``, ``"algebraic"`` or
        ``"output"`` (aliases resolved to their source output with its sign)."""
        if name in self.x_names:
            return "state", self.x_names.index(name), 1.0
        if name in self.y_names:
            return "output", self.y_names.index(name), 1.0
        if name in self.aliases:
            src, sign = self.aliases[name]
            return (*self.output_row(src)[:2], sign)
        if name in self.z_names:
            return "algebraic", self.z_names.index(name), 1.0
        import difflib
        close = difflib.get_close_matches(name, [*self.x_names, *self.aliases, *self.y_names], n=4)
        raise ParameterError(f"output '{name}' is not a state, output or alias of the model; did you mean {close}?")

    def output_expr(self, name: str) -> cs.SX:
        kind, i, sign = self.output_row(name)
        src = {"state": self.x, "output": self.y, "algebraic": self.z}[kind]
        return sign * src[i]

    def unit(self, name: str) -> str:
        return self.units.get(name, "?")


def model_system(model) -> System:
    """The :class:`System` of a compiled :class:`~pbc_bond.simulate.Model`."""
    from .series import series_catalog
    d = model.dae
    p = np.array(d.p_default, float)
    x0, nom = model.start(p)
    info = series_catalog(model.graph, [*d.x_names, *d.y_names, *d.z_names])
    units = {n: s.unit for n, s in info.items()}
    aliases = {n: (s.source, s.sign) for n, s in info.items() if s.source is not None}
    units.update(_parameter_units(model.graph, d.p_names))
    return System(d.x, d.z, d.p, d.t, d.ode, d.alg, d.y, list(d.x_names), list(d.z_names), list(d.p_names),
                  list(d.y_names), p, x0, np.zeros(model.nz), nom, units, aliases)


def _parameter_units(graph, p_names: Sequence[str]) -> dict[str, str]:
    """SI units of parameters: a source's effort or flow from its port's domain, others as declared."""
    out: dict[str, str] = {}
    table = graph.parameter_table()
    for n in p_names:
        el_name, _, short = n.rpartition(".")
        el = graph.elements.get(el_name)
        if el is not None and el.role == "source" and short in ("e", "f"):
            ports = el.port_list()
            if len(ports) == 1 and ports[0].domain.dim == 1:
                dom = ports[0].domain
                out[n] = dom.effort_units[0] if short == "e" else dom.flow_units[0]
                continue
        if n in table:
            out[n] = table[n][1].unit
    return out


def system_of(model) -> System:
    """A model's :class:`System` (a Model, an averaged model, or a System itself)."""
    if isinstance(model, System):
        return model
    if hasattr(model, "system"):
        return model.system()
    from .graph import BondGraph
    from .simulate import Model, _model_of
    if isinstance(model, BondGraph):
        model = _model_of(model, False)
    if isinstance(model, Model):
        if "_linear_system" not in model.__dict__:  # built once per compiled model
            model.__dict__["_linear_system"] = model_system(model)
        return model.__dict__["_linear_system"]
    raise TypeError(f"cannot linearise {type(model).__name__}: give a Model, a BondGraph or an averaged model")


@dataclass
class StateSpace:
    """A linear time-invariant system ``x' = A x + B u``, ``y = C x + D u`` about an operating point.

    Attributes
    ----------
    A, B, C, D : numpy.ndarray
        SI: ``A[i, j]`` in (unit of state i)/(s unit of state j), and so on.
    states, inputs, outputs : list of str
    state_units, input_units, output_units : list of str
    x_op, u_op, y_op : numpy.ndarray
        The operating point (states, inputs, outputs), SI.
    t_op : float
        The time the point is taken at (equilibria: 0).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    states: list[str]
    inputs: list[str]
    outputs: list[str]
    state_units: list[str]
    input_units: list[str]
    output_units: list[str]
    x_op: np.ndarray
    u_op: np.ndarray
    y_op: np.ndarray
    t_op: float = 0.0

    def frequency_response(self, f_Hz: Sequence[float]) -> np.ndarray:
        """``H[k, i, j] = Y_i / U_j`` at ``f_Hz[k]`` (complex, SI units of output per input)."""
        f = np.atleast_1d(np.asarray(f_Hz, float))
        n = self.A.shape[0]
        out = np.empty((len(f), len(self.outputs), len(self.inputs)), complex)
        for k, fk in enumerate(f):
            s = 2j * np.pi * fk
            out[k] = self.C @ np.linalg.solve(s * np.eye(n) - self.A, self.B) + self.D if n else self.D
        return out

    def transfer(self, output: str, input: str, f_Hz: Sequence[float]) -> np.ndarray:
        """One transfer function ``output / input`` at ``f_Hz`` (complex)."""
        return self.frequency_response(f_Hz)[:, self.outputs.index(output), self.inputs.index(input)]

    def dc_gain(self) -> np.ndarray:
        """``-C A^-1 B + D`` (outputs x inputs)."""
        return self.D - self.C @ np.linalg.solve(self.A, self.B)

    def poles(self) -> np.ndarray:
        """Eigenvalues of ``A`` (rad/s), sorted by magnitude."""
        ev = np.linalg.eigvals(self.A)
        return ev[np.argsort(np.abs(ev))]

    def operating_point(self) -> dict[str, float]:
        """States, inputs and outputs at the operating point, by name (SI)."""
        return {**dict(zip(self.states, map(float, self.x_op))), **dict(zip(self.inputs, map(float, self.u_op))),
                **dict(zip(self.outputs, map(float, self.y_op)))}


@dataclass
class Equilibrium:
    """An equilibrium ``f(x, z) = 0, g(x, z) = 0`` and how Newton reached it."""

    x: np.ndarray
    z: np.ndarray
    iterations: int
    residual: float


def equilibrium(model, params: Mapping[str, float] | None = None, guess: Mapping[str, float] | None = None,
                t: float = 0.0, tol: float = 1e-10, max_iter: int = 100) -> Equilibrium:
    """An equilibrium of a model by damped Newton on ``x' = 0`` and its algebraic equations.

    Parameters
    ----------
    model : Model, averaged model or System
    params : mapping, optional
        Parameter values by name (SI).
    guess : mapping, optional
        Starting states by name (default: the model's initial state).
    t : float
        The time the equations are evaluated at.
    tol : float
        Converged when each Newton step is below ``tol`` times its state's magnitude and the
        scaled residual below ``tol``.
    max_iter : int

    Raises
    ------
    SolverError
        If the model depends on time (a clock: use :func:`pbc_bond.pss.periodic_steady_state`
        or :func:`pbc_bond.averaging.averaged`), if the Jacobian is singular (a free integrator:
        the state is named), or if Newton does not converge (the worst residual is named).
    """
    s = system_of(model)
    if cs.depends_on(cs.vertcat(s.ode, s.alg), s.t):
        raise SolverError("the model depends on time (a clock or a time-varying source), so it has no equilibrium; "
                          "use pbc_bond.periodic_steady_state for a switched model or pbc_bond.averaged for its "
                          "averaged model")
    p = s.parameter_vector(params)
    x = np.array(s.x_guess, float)
    at = {n: i for i, n in enumerate(s.x_names)}
    for k, v in (guess or {}).items():
        if k not in at:
            raise ParameterError(f"unknown state '{k}' in the equilibrium guess; states: {s.x_names}")
        x[at[k]] = v
    w = cs.vertcat(s.x, s.z)
    F = cs.vertcat(s.ode, s.alg)
    fun = cs.Function("eq", [w, s.p, s.t], [F, cs.jacobian(F, w)])
    v = np.concatenate([x, s.z_guess])
    scale = np.concatenate([np.maximum(np.abs(s.x_nominal), 1e-300), np.ones(s.nz)])
    names = [*(f"der({n})" for n in s.x_names), *(f"alg({n})" for n in s.z_names)]
    r, J = (np.array(a, float) for a in fun(v, p, t))
    r = r.ravel()
    for it in range(1, max_iter + 1):
        rs = _row_scale(J)
        try:
            dv = -np.linalg.solve(J * rs[:, None] * scale[None, :], r * rs) * scale
        except np.linalg.LinAlgError:
            raise SolverError(f"no equilibrium: the Jacobian is singular at {_named(s.x_names, v)} (a state with no "
                              "restoring law, a free integrator?)") from None
        if not np.all(np.isfinite(dv)):
            raise SolverError(f"no equilibrium: the Jacobian is singular at {_named(s.x_names, v)}")
        lam, r0 = 1.0, np.linalg.norm(r * rs)
        while True:  # backtracking on the scaled residual
            v1 = v + lam * dv
            r1, J1 = (np.array(a, float) for a in fun(v1, p, t))
            r1 = r1.ravel()
            if np.all(np.isfinite(r1)) and (np.linalg.norm(r1 * rs) <= (1 - 1e-4 * lam) * r0 or lam < 1e-3):
                break
            lam *= 0.5
        v, r, J = v1, r1, J1
        mag = np.maximum(np.abs(v), scale * 1e-6)
        # each residual against the change that a relative change of the unknowns makes in it (a
        # row scaled by the raw Jacobian alone is in the unknowns' units: a small charge, such as a
        # quasi-static switch node's 1e-8 C, passed with amperes left in its equation)
        rel = np.abs(r * _row_scale(J * mag[None, :]))
        if np.all(np.abs(lam * dv) <= tol * mag) or np.linalg.norm(rel) <= tol * 1e-3:
            return Equilibrium(v[: s.nx], v[s.nx:], it, float(np.max(rel)))
    k = int(np.argmax(np.abs(r * _row_scale(J))))
    raise SolverError(f"no equilibrium found in {max_iter} Newton iterations from the initial state; largest residual "
                      f"{names[k]} = {r[k]:.3g}; give a starting guess (guess={{state: value}}) near the equilibrium")


def _row_scale(J: np.ndarray) -> np.ndarray:
    m = np.max(np.abs(J), axis=1) if J.size else np.ones(0)
    return 1.0 / np.where(m > 0, m, 1.0)


def _named(names: Sequence[str], v: np.ndarray) -> str:
    return ", ".join(f"{n}={x:.4g}" for n, x in zip(names, v))


def linearise(model, inputs: Sequence[str], outputs: Sequence[str], at: str | Mapping[str, float] = "equilibrium",
              params: Mapping[str, float] | None = None, t: float = 0.0) -> StateSpace:
    """The state-space system of ``model`` about an operating point, from exact Jacobians.

    Parameters
    ----------
    model : Model, BondGraph, averaged model or System
    inputs : sequence of str
        A parameter name (``"duty"``, ``"V_in.e"``) or a source's name (``"V_in"``: its effort or
        flow); a model may declare aliases (``System.input_aliases``).
    outputs : sequence of str
        States, outputs or aliases (``"C_out.v"``, ``"L.i"``).
    at : "equilibrium" or mapping
        ``"equilibrium"`` (:func:`equilibrium`), or the states by name at time ``t`` (states not
        named keep their initial value; algebraic unknowns are made consistent).
    params : mapping, optional
        Parameter values by name (SI).
    t : float
        Time of the point (a time-varying model's Jacobians depend on it).

    Returns
    -------
    StateSpace
    """
    s = system_of(model)
    p = s.parameter_vector(params)
    iu = [s.input_index(u) for u in inputs]
    if isinstance(at, str):
        if at != "equilibrium":
            raise ParameterError(f"linearise: at must be 'equilibrium' or a mapping of states, not {at!r}")
        eq = equilibrium(s, params, t=t)
        x, z = eq.x, eq.z
    else:
        x = np.array(s.x_guess, float)
        for k, v in at.items():
            if k not in s.x_names:
                raise ParameterError(f"linearise: unknown state '{k}' in at; states: {s.x_names}")
            x[s.x_names.index(k)] = v
        z = _consistent_z(s, x, p, t)
    u = cs.vertcat(*[s.p[i] for i in iu]) if iu else cs.SX(0, 1)
    h = cs.vertcat(*[s.output_expr(o) for o in outputs]) if outputs else cs.SX(0, 1)
    jac = lambda e, v: cs.jacobian(e, v) if v.numel() else cs.SX(e.numel(), 0)
    blocks = [jac(s.ode, s.x), jac(s.ode, s.z), jac(s.ode, u), jac(s.alg, s.x), jac(s.alg, s.z), jac(s.alg, u),
              jac(h, s.x), jac(h, s.z), jac(h, u), h]
    fn = cs.Function("lin", [s.x, s.z, s.p, s.t], blocks)
    fx, fz, fu, gx, gz, gu, hx, hz, hu, y = (np.array(b, float).reshape(b.shape) for b in
                                             (cs.DM(v) for v in fn(x, z, p, t)))
    if s.nz:
        try:
            Kx, Ku = np.linalg.solve(gz, gx), np.linalg.solve(gz, gu)
        except np.linalg.LinAlgError:
            raise SolverError("linearise: the algebraic equations are singular in the algebraic unknowns "
                              f"(index > 1) at {_named(s.x_names, x)}") from None
        A, B = fx - fz @ Kx, fu - fz @ Ku
        C, D = hx - hz @ Kx, hu - hz @ Ku
    else:
        A, B, C, D = fx, fu, hx, hu
    return StateSpace(A, B, C, D, list(s.x_names), list(inputs), list(outputs), [s.unit(n) for n in s.x_names],
                      [s.unit(s.p_names[i]) for i in iu], [s.unit(o) for o in outputs], x, p[iu], y.ravel(), t)


def _consistent_z(s: System, x: np.ndarray, p: np.ndarray, t: float) -> np.ndarray:
    if not s.nz:
        return np.zeros(0)
    rf = cs.rootfinder("rf", "newton", cs.Function("g", [s.z, s.x, s.p, s.t], [s.alg]),
                       {"abstol": 1e-12, "max_iter": 100})
    try:
        return np.array(rf(s.z_guess, x, p, t)).ravel()
    except RuntimeError as exc:
        raise SolverError(f"linearise: no consistent algebraic unknowns at {_named(s.x_names, x)}: "
                          f"{str(exc).splitlines()[-1][:200]}") from None
