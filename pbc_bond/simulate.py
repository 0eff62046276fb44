"""Compile a bond graph once, then simulate it with casadi's SUNDIALS integrators.

:class:`Model` holds the DAE and its casadi Functions; parameters stay symbolic, so a sweep
or a fit reuses the same compiled functions.  States are scaled by their nominal values
(from the initial state unless an element gives one) so one relative tolerance fits states
that differ by ten orders of magnitude (a gas mass in kg and an energy in J).

Events (zero-crossing indicators with state resets) are located by the engine itself:
integration steps over the output grid, an indicator whose sign changes in the requested
direction over a step is bracketed and its root found by the Illinois method on a
normalised-time integrator, the reset applied, and integration restarted.  The energy a
reset removes is booked in the ledger.
"""
from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass
from functools import cached_property
from typing import Mapping, Sequence

import casadi as cs
import numpy as np

from . import casadi_clock
from .equations import DAE, build_dae
from .diagnostics import failure_message
from .errors import ParameterError, SolverError
from .grids import decimal_linspace
from .interrupt import raise_if_interrupted, sigint_guard
from .graph import BondGraph
from .result import Result, Series


#: casadi options that compile a function with the system C compiler (gcc)
_JIT_OPTS = {"jit": True, "compiler": "shell", "jit_options": {"flags": ["-O2"], "verbose": False}}


@dataclass
class SolverOptions:
    rtol: float = 1e-8
    atol: float = 1e-8  # on scaled states (relative to each state's nominal value)
    max_num_steps: int = 200000
    max_step: float | None = None
    jit: bool = False


class Model:
    """A compiled bond graph.

    Parameters
    ----------
    graph : BondGraph
    jit : bool
        Compile the DAE functions with the system C compiler (gcc) before integrating.
    batch : bool
        Generate identical elements' equations as vectors (:func:`~pbc_bond.equations.build_dae`).

    Examples
    --------
    >>> from pbc_bond import BondGraph
    >>> from pbc_bond.components.generic import Se, R, C, One
    >>> g = BondGraph("rc").add(Se("V", e=5.0), R("R", r=1e3), C("C", c=1e-6), One("j"))
    >>> for a, b in (("V", "j"), ("j", "R"), ("j", "C")):
    ...     _ = g.connect(a, b)
    >>> from pbc_bond import Model, simulate
    >>> m = Model(g)                       # compiled once: simulate it with other parameters
    >>> m.dae.x_names, sorted(m.p_index)
    (['C.q'], ['C.c', 'C.q0', 'R.r', 'V.e'])
    >>> q = [float(simulate(m, 1e-3, params={"R.r": r})["C.q"][-1]) for r in (500.0, 2000.0)]
    >>> [round(x / 5e-6, 3) for x in q]    # 1 - exp(-t / RC)
    [0.865, 0.393]
    """

    def __init__(self, graph: BondGraph, jit: bool = False, batch: bool = True) -> None:
        casadi_clock.install()  # casadi's per-call clock() costs over 40 % of an integration (casadi_clock)
        t0 = _time.perf_counter()
        self.graph = graph
        self.dae: DAE = build_dae(graph, batch=batch)
        self.build_time = _time.perf_counter() - t0
        d = self.dae
        self.nx, self.nz, self.np_ = d.x.numel(), d.z.numel(), d.p.numel()
        self.jit = jit
        self._x0 = cs.Function("x0", [d.p], [d.x0, d.x_nominal])
        checks = [cs.vec(c[1]) for c in d.param_checks]
        self._pcheck = cs.Function("pcheck", [d.p], [cs.vertcat(*checks)] if checks else [cs.DM(0, 1)])
        self._alg = cs.Function("alg", [d.z, d.x, d.p, d.t], [d.alg]) if self.nz else None
        self._integrators: dict = {}
        self._y_maps: dict = {}
        self._rf = None
        self.p_index = {n: i for i, n in enumerate(d.p_names)}
        self.x_index = {n: i for i, n in enumerate(d.x_names)}
        self.solver = "idas" if self.nz else "cvodes"
        #: highest BDF order: elements whose stiff modes BDF5 cannot step over declare a lower
        #: ``max_order_hint`` (see :func:`pbc_bond.components.compounds.check_valve`)
        self.max_order = min((el.max_order_hint for el in graph.elements.values()
                              if el.max_order_hint is not None), default=5)

    # output, indicator, reset and energy functions: built on first use (a model that is only
    # integrated, or only fitted, never needs some of them; on a 10 000-section graph each costs
    # tens of ms)
    @cached_property
    def _y(self) -> cs.Function:
        d = self.dae
        return cs.Function("y", [d.x, d.z, d.p, d.t], [d.y], _JIT_OPTS if self.jit else {})

    @cached_property
    def _ind(self) -> cs.Function:
        d = self.dae
        return cs.Function("ind", [d.x, d.z, d.p, d.t],
                           [cs.vertcat(*[e.indicator for e in d.events]) if d.events else cs.SX(0, 1)])

    @cached_property
    def _resets(self) -> list[cs.Function]:
        d = self.dae
        return [cs.Function(f"reset{i}", [d.x, d.z, d.p, d.t], [self._reset_expr(e)])
                for i, e in enumerate(d.events)]

    @cached_property
    def _energy(self) -> cs.Function:
        d = self.dae
        y_at = {n: i for i, n in enumerate(d.y_names)}
        return cs.Function("E", [d.x, d.z, d.p, d.t],
                           [d.y[[y_at[k] for k in d.energy_names.values()]] if d.energy_names else cs.SX(0, 1)])

    def outputs_map(self, n: int) -> cs.Function:
        """The output function mapped over ``n`` grid points (cached: building a map costs ms)."""
        if n not in self._y_maps:
            self._y_maps[n] = self._y.map(n)
        return self._y_maps[n]

    def output_row_map(self, i: int, n: int) -> cs.Function:
        """Output ``i`` alone, mapped over ``n`` grid points (cached)."""
        key = (i, n)
        if key not in self._y_maps:
            d = self.dae
            self._y_maps[key] = cs.Function(f"y{i}", [d.x, d.z, d.p, d.t], [d.y[i]]).map(n)
        return self._y_maps[key]

    # ---------------------------------------------------------------- parameters
    def parameters(self, params: Mapping[str, float] | None = None) -> np.ndarray:
        """Numeric parameter vector: defaults overridden by ``params`` (validated)."""
        p = np.array(self.dae.p_default, dtype=float)
        for k, v in (params or {}).items():
            if k not in self.p_index:
                import difflib
                close = difflib.get_close_matches(k, list(self.p_index), n=4)
                raise ParameterError(
                    f"unknown parameter '{k}'; did you mean {close}? (Model.dae.p_names lists all)"
                )
            p[self.p_index[k]] = float(v)
        self.check(p)
        return p

    def check(self, p: np.ndarray) -> None:
        """Raise a :class:`ParameterError` for any parameter outside its declared range."""
        self.dae.parameter_ranges.check(self._pcheck(p).full().ravel())

    def _reset_expr(self, e) -> cs.SX:
        d = self.dae
        xs = [d.x[i] for i in range(self.nx)]
        at = {n: i for i, n in enumerate(d.x_names)}
        for k, expr in e.reset.items():
            xs[at[k]] = expr
        return cs.vertcat(*xs)

    # ---------------------------------------------------------------- names
    def locate(self, name: str) -> tuple[str, int]:
        """Where a named series lives: ``(kind, index)``.

        ``kind`` is ``"state"``, ``"output"``, ``"algebraic"`` or ``"quadrature"`` (searched in
        that order: a gas volume's ``V`` is both a state and an output, with one value).  The one
        name lookup of :func:`simulate`, :func:`~pbc_bond.sweep.sweep` and :func:`~pbc_bond.fit.fit`.

        Raises
        ------
        ParameterError
            If ``name`` is none of them; the message suggests close names.
        """
        if name not in self._where:
            import difflib
            close = difflib.get_close_matches(name, list(self._where), n=4)
            raise ParameterError(f"'{name}' is not a state, output, algebraic variable or quadrature of the "
                                 f"model; did you mean {close}? (Model.dae.x_names/y_names/z_names/q_names)")
        return self._where[name]

    @cached_property
    def _where(self) -> dict[str, tuple[str, int]]:
        d = self.dae
        out: dict[str, tuple[str, int]] = {}
        for kind, names in (("state", d.x_names), ("output", d.y_names), ("algebraic", d.z_names),
                            ("quadrature", d.q_names)):
            for i, n in enumerate(names):
                out.setdefault(n, (kind, i))
        return out

    # ---------------------------------------------------------------- trajectories
    # The solver integrates scaled states xs = x / nominal (module docstring); the scaling lives
    # in _scaled, start, trajectory and step, and nowhere else.
    def start(self, p, x0: Mapping[str, float] | None = None):
        """Initial state and state nominals at parameters ``p``: ``(x0, nominal)``, unscaled.

        ``p`` is a numeric vector (numpy results) or a casadi ``MX`` (symbolic results, for fits
        and sweeps); ``x0`` overrides initial states by name, or by a series read from one state
        (``C.v``, ``L.i``, ``v(out)``; numeric ``p`` only).
        """
        x_init, nom = self._x0(p)
        if isinstance(p, cs.MX):
            if x0:
                raise ParameterError("Model.start: x0 overrides need a numeric parameter vector")
            return x_init, cs.if_else(nom > 0, nom, 1.0)
        x_init, nom = np.array(x_init, float).ravel(), np.array(nom, float).ravel()
        for k, v in (x0 or {}).items():
            if k in self.x_index:
                x_init[self.x_index[k]] = v
        for k, v in (x0 or {}).items():  # aliases and outputs after the states they are read from
            if k not in self.x_index:
                j, xj = self._initial_from_series(k, float(v), x_init, np.asarray(p, float))
                x_init[j] = xj
        return x_init, np.where(nom > 0, nom, 1.0)

    def _initial_from_series(self, name: str, value: float, x: np.ndarray, p: np.ndarray) -> tuple[int, float]:
        """The one state that sets series ``name`` (an alias such as ``C.v``, ``L.i``,
        ``v(out)``, or an output) to ``value`` at t = 0: ``(index, state value)``, found by
        Newton steps on that state (one step for a linear element)."""
        from .series import series_catalog
        d = self.dae
        catalog = series_catalog(self.graph, list(d.x_names) + list(d.y_names) + list(d.z_names))
        info = catalog.get(name)
        source, target = (info.source, value * info.sign) if info is not None and info.source else (name, value)
        kind = self._where.get(source, (None, 0))[0]
        if kind != "output":
            raise ParameterError(f"x0: '{name}' is neither a state nor a series read from the states (aliases such "
                                 f"as C.v, L.i, v(node) and outputs are); states: {d.x_names}")
        y = d.y[self._where[source][1]]
        deps = [int(j) for j in set(cs.jacobian(y, d.x).sparsity().get_col())]
        if cs.depends_on(y, d.z) or len(deps) != 1:
            why = "an algebraic variable" if cs.depends_on(y, d.z) else \
                ("no state" if not deps else "several states: " + ", ".join(d.x_names[j] for j in deps))
            raise ParameterError(f"x0: '{name}' depends on {why}; give the initial value of a state instead "
                                 f"({', '.join(d.x_names)})")
        j = deps[0]
        g = cs.Function("g", [d.x, d.p, d.t], [y])
        dg = cs.Function("dg", [d.x, d.p, d.t], [cs.jacobian(y, d.x)[j]])
        xv = x.copy()
        for _ in range(50):
            r = float(g(xv, p, 0.0)) - target
            slope = float(dg(xv, p, 0.0))
            if abs(r) <= 1e-12 * max(1.0, abs(target)):
                break
            if slope == 0.0 or not math.isfinite(slope):
                raise ParameterError(f"x0: '{name}' does not change with state '{d.x_names[j]}' here; give that "
                                     "state's initial value instead")
            xv[j] -= r / slope
        else:
            raise ParameterError(f"x0: no value of state '{d.x_names[j]}' gives '{name}' = {value:g}")
        return j, float(xv[j])

    def trajectory(self, p, grid: Sequence[float], options: SolverOptions | None = None,
                   x0: Mapping[str, float] | None = None, quad: bool = True) -> "Trajectory":
        """Unscaled states, algebraic variables and quadratures on ``grid`` (no event handling).

        Parameters
        ----------
        p : array or casadi.MX
            Full parameter vector (:meth:`parameters`); with an ``MX`` the trajectory is
            symbolic (an expression of ``p`` with exact forward sensitivities).
        grid : sequence of float
            Output times; the first is the start time.
        options : SolverOptions, optional
        x0 : mapping, optional
            Initial-state overrides by name (numeric ``p`` only).
        quad : bool
            Integrate the ledger quadratures (``False``: ``q`` has no rows).

        Raises
        ------
        SolverError
            (numeric ``p``) the integrator failed; the message names the grid interval and state.
        """
        o = options or SolverOptions()
        g = np.asarray(grid, float)
        N = len(g)
        F = self.integrator(g, o, quad=quad)
        x_init, nom = self.start(p, x0)
        symbolic = isinstance(p, cs.MX)
        if symbolic:
            args = {"x0": self._pad(x_init / nom), "p": cs.vertcat(p, self._pad(nom, 1.0))}
            if self.nz:
                args["z0"] = cs.DM.zeros(self.nz)
            out = F(**args)
            X = out["xf"][: self.nx, :] * cs.repmat(nom, 1, N)
            Z = out["zf"] if self.nz else cs.MX(0, N)
            Q = out["qf"] if quad and self.dae.quad.numel() else cs.MX(0, N)
            return Trajectory(g, X, Z, Q, {})
        args = {"x0": self._pad(x_init / nom), "p": np.concatenate([p, self._pad(nom, 1.0)])}
        if self.nz:
            args["z0"] = self.consistent_z(x_init, p, g[0])
        try:
            out = F(**args)
        except RuntimeError as exc:
            raise_if_interrupted(exc)
            _locate_failure(self, g, p, x_init, nom, o, exc)
            raise  # pragma: no cover
        X = out["xf"].full()[: self.nx] * nom[:, None]
        Z = out["zf"].full() if self.nz else np.zeros((0, N))
        Q = out["qf"].full() if quad and self.dae.quad.numel() else np.zeros((0, N))
        st = F.stats()
        stats = {k: st.get(k) for k in ("nsteps", "nfevals", "nlinsetups", "netfails", "nniters", "njevals")
                 if k in st}
        return Trajectory(g, X, Z, Q, stats)

    def step(self, x, z, p, t0, t1, options: SolverOptions | None = None, nominal=None):
        """One integration from ``t0`` to ``t1``: ``(x1, z1, q1)``, unscaled (``q1`` over the step).

        The step function of multiple shooting and of the event loop.  ``x``, ``p`` (and ``t0``,
        ``t1``) are numeric or ``MX``; ``nominal`` (the state scale, :meth:`start`) defaults to
        the nominals at ``p``.  ``options.max_step`` bounds the solver's step in seconds: the step
        runs on the normalised integrator (time ``t0 + tau (t1 - t0)``, ``tau`` in [0, 1]), so an
        interval longer than the bound is integrated in ``ceil((t1 - t0) / max_step)`` equal pieces,
        each shorter than it (with symbolic ``t0``/``t1`` the bound applies to ``tau``).

        Raises
        ------
        SolverError
            (numeric arguments) the integrator failed; the message names the interval and state.
        """
        o = options or SolverOptions()
        nom = self.start(p)[1] if nominal is None else nominal
        if isinstance(t0, cs.MX) or isinstance(t1, cs.MX) or not o.max_step:
            return self._step_once(x, z, p, t0, t1, o, nom)
        pieces = max(1, math.ceil((float(t1) - float(t0)) / o.max_step * (1 - 1e-12)))
        whole = SolverOptions(o.rtol, o.atol, o.max_num_steps, None, o.jit)  # each piece is within the bound
        edges = [t0 + (t1 - t0) * k / pieces for k in range(pieces)] + [t1]
        q = None
        for a, b in zip(edges[:-1], edges[1:]):
            x, z, qk = self._step_once(x, z, p, a, b, whole, nom)
            q = qk if q is None else q + qk
        return x, z, q

    def _step_once(self, x, z, p, t0, t1, o: SolverOptions, nom):
        """:meth:`step` as one call of the normalised integrator (``o.max_step`` applies to ``tau``)."""
        F = self.integrator(None, o)
        symbolic = any(isinstance(a, cs.MX) for a in (x, p, t0, t1))
        if symbolic:
            args = {"x0": self._pad(x / nom), "p": cs.vertcat(p, self._pad(nom, 1.0), t0, t1 - t0)}
            if self.nz:
                args["z0"] = z if z is not None else cs.DM.zeros(self.nz)
            out = F(**args)
            qf = out["qf"] if self.dae.quad.numel() else cs.MX(0, 1)
            return out["xf"][: self.nx] * nom, (out["zf"] if self.nz else cs.MX(0, 1)), qf
        args = {"x0": self._pad(x / nom), "p": np.concatenate([p, self._pad(nom, 1.0), [t0, t1 - t0]])}
        if self.nz:
            args["z0"] = z
        try:
            out = F(**args)
        except RuntimeError as exc:
            raise_if_interrupted(exc)
            raise SolverError(f"{self.solver} failed between t={t0:.6g} s and t={t1:.6g} s; state at "
                              f"t={t0:.6g}: {_state_text(self, x)}. Solver said: {_last_line(exc)}") from None
        xf = np.array(out["xf"]).ravel()[: self.nx] * nom
        zf = np.array(out["zf"]).ravel() if self.nz else np.zeros(0)
        qf = np.array(out["qf"]).ravel() if self.dae.quad.numel() else np.zeros(0)
        return xf, zf, qf

    def series(self, traj: "Trajectory", p, names: Sequence[str]) -> list:
        """Rows of named series along ``traj`` (numeric or symbolic, as ``traj``).

        Outputs are evaluated once for all names (the output function mapped over the grid).
        """
        N = len(traj.t)
        Y = None
        rows = []
        for n in names:
            kind, i = self.locate(n)
            if kind == "output":
                if Y is None:
                    Pm = cs.repmat(p, 1, N) if isinstance(p, cs.MX) else np.tile(np.asarray(p)[:, None], (1, N))
                    Y = self.outputs_map(N)(traj.x, traj.z if self.nz else cs.DM.zeros(0, N), Pm, traj.t)
                row = Y[i, :]
            elif kind == "state":
                row = traj.x[i, :]
            elif kind == "algebraic":
                row = traj.z[i, :]
            else:
                if traj.q.shape[0] == 0:
                    raise ParameterError(f"'{n}' is a quadrature, but the trajectory was integrated "
                                         "without quadratures (quad=False)")
                row = traj.q[i, :]
            rows.append(np.asarray(row).ravel() if isinstance(row, (np.ndarray, cs.DM)) else row)
        return rows

    def _pad(self, v, fill: float = 0.0):
        """A state vector as the integrator sees it: a graph without states integrates one
        constant dummy state (so that its algebraic variables and quadratures still are)."""
        if self.nx:
            return v
        return cs.DM([fill]) if isinstance(v, (cs.MX, cs.DM, cs.SX)) else np.array([fill])

    def _scaled(self, normalised: bool, quad: bool = True):
        d = self.dae
        n = max(self.nx, 1)
        nom = cs.SX.sym("nom", n)
        xs = cs.SX.sym("xs", n)
        t0 = cs.SX.sym("t0")
        dt = cs.SX.sym("dt")
        tau = cs.SX.sym("tau")
        x = (xs * nom)[: self.nx] if self.nx else cs.SX(0, 1)
        if normalised:
            t = t0 + tau * dt
            scale_t = dt
            pe = cs.vertcat(d.p, nom, t0, dt)
        else:
            t = tau
            scale_t = 1
            pe = cs.vertcat(d.p, nom)
        sub = lambda e: cs.substitute(cs.substitute(e, d.x, x), d.t, t)
        ode = scale_t * sub(d.ode) / nom if self.nx else cs.SX.zeros(1)
        dae = {"x": xs, "p": pe, "t": tau, "ode": ode}
        if self.nz:
            dae["z"] = d.z
            dae["alg"] = sub(d.alg)
        if quad and d.quad.numel():
            dae["quad"] = scale_t * sub(d.quad)
        return dae

    def _opts(self, o: SolverOptions) -> dict:
        # max_num_dir 1: one forward-sensitivity direction per integration.  casadi 3.8's
        # augmented system with >= 3 joint directions gives wrong Jacobians (casadi issue
        # #4383) and on the PBC fails outright (CV_ERR_FAILURE) where each direction alone
        # integrates; tests/engine/test_fit.py checks 3-parameter Jacobians against differences.
        # quad_err_con: the ledger's and the orifices' quadratures (energies, masses passed) are
        # error-controlled like the states, so the ledger closes and mass balances to rtol
        # show_eval_warnings / disable_internal_warnings: a NaN in a trial step (a volume
        # overshooting to negative in a step the error test then rejects) is recovered by the
        # solver's step control; casadi and sundials would print a line for each, up to 10^5
        # lines on a hard run.  A failure that is not recovered raises SolverError with the time
        # interval and the state.
        opts = {"abstol": o.atol, "reltol": o.rtol, "max_num_steps": o.max_num_steps, "max_num_dir": 1,
                "quad_err_con": True, "show_eval_warnings": False, "disable_internal_warnings": True}
        if o.max_step:
            opts["max_step_size"] = o.max_step
        if self.max_order < 5:
            opts["max_order"] = self.max_order
        if o.jit or self.jit:
            opts.update(_JIT_OPTS)
        return opts

    def integrator(self, grid: Sequence[float] | None, o: SolverOptions, quad: bool = True):
        """A cached casadi integrator of the *scaled* states: on an output ``grid``, or
        normalised (one step) if None.  Prefer :meth:`trajectory` and :meth:`step`, which take
        and return unscaled values.

        ``quad=False`` leaves the ledger quadratures out (fits that do not measure them: their
        sensitivities are stiff and cost steps).
        """
        key = (None if grid is None else tuple(np.round(np.asarray(grid, float), 15)),
               o.rtol, o.atol, o.max_num_steps, o.max_step, o.jit or self.jit, quad)
        if key not in self._integrators:
            if grid is None:
                self._integrators[key] = cs.integrator("Fn", self.solver, self._scaled(True, quad), 0.0, 1.0,
                                                         self._opts(o))
            else:
                g = np.asarray(grid, float)
                self._integrators[key] = cs.integrator("Fg", self.solver, self._scaled(False, quad), g[0], g,
                                                         self._opts(o))
        return self._integrators[key]

    def consistent_z(self, x: np.ndarray, p: np.ndarray, t: float, z0: np.ndarray | None = None) -> np.ndarray:
        """Algebraic variables consistent with ``x`` (Newton on the algebraic equations)."""
        if not self.nz:
            return np.zeros(0)
        if self._rf is None:
            self._rf = cs.rootfinder("rf", "newton", self._alg, {"abstol": 1e-12, "max_iter": 100})
        guess = np.zeros(self.nz) if z0 is None else z0
        try:
            return np.array(self._rf(guess, x, p, t)).ravel()
        except RuntimeError as exc:
            raise_if_interrupted(exc)
            raise SolverError(f"could not find consistent algebraic variables at t={t}: {exc}") from None


@dataclass
class Trajectory:
    """States ``x`` (nx, N), algebraic variables ``z`` (nz, N) and quadratures ``q`` (nq, N) on
    the output times ``t``, unscaled, SI; numpy arrays or casadi ``MX`` (symbolic)."""

    t: np.ndarray
    x: object
    z: object
    q: object
    stats: dict


def _last_line(exc: BaseException) -> str:
    return str(exc).strip().splitlines()[-1][:300] if str(exc).strip() else type(exc).__name__


def _state_text(model: Model, x: np.ndarray) -> str:
    return ", ".join(f"{n}={v:.6g}" for n, v in zip(model.dae.x_names, x))


def simulate(
    graph_or_model: BondGraph | Model,
    t_end: float,
    n_out: int = 201,
    t_grid: Sequence[float] | None = None,
    params: Mapping[str, float] | None = None,
    x0: Mapping[str, float] | None = None,
    rtol: float = 1e-9,
    atol: float = 1e-9,
    max_step: float | None = None,
    max_num_steps: int = 200000,
    jit: bool = False,
    t_start: float = 0.0,
) -> Result:
    """Simulate a bond graph (or a compiled :class:`Model`) over ``[t_start, t_end]``.

    Parameters
    ----------
    graph_or_model : BondGraph or Model
        A graph is compiled once and the Model cached on it.
    t_end : float
        Final time (s).
    n_out : int
        Number of output points (ignored if ``t_grid`` is given).
    params : mapping
        Parameter values by name (``"element.param"`` or a graph-level name), SI.
    x0 : mapping
        Initial-state overrides by state name (``C.q``, ``L.p``), or by a series read from one
        state: an alias of the results (``C.v``, ``L.i``, ``v(out)``) or an output; that state
        is set so the series takes the value at t = 0.  A series fixed by no state (a
        capacitor across a source) or by several is refused, naming them.
    rtol, atol : float
        Relative and (scaled) absolute tolerance.
    max_step : float, optional
        Largest solver step (s).  Elements may impose a smaller one (``max_step_hint``, e.g.
        a PWM switch: a quarter of its shorter phase), so that no pulse is stepped over.

    Returns
    -------
    Result

    Raises
    ------
    SolverError
        If the integrator fails; the message gives the time interval and the last good state.

    Examples
    --------
    >>> from pbc_bond import BondGraph
    >>> from pbc_bond.components.generic import Se, R, C, One
    >>> g = BondGraph("rc").add(Se("V", e=5.0), R("R", r=1e3), C("C", c=1e-6), One("j"))
    >>> for a, b in (("V", "j"), ("j", "R"), ("j", "C")):
    ...     _ = g.connect(a, b)
    >>> from pbc_bond import simulate
    >>> r = simulate(g, 5e-3, n_out=11)
    >>> round(float(r["C.q"][-1]) / 5e-6, 4)     # q(t) = C V (1 - exp(-t / RC)), t = 5 RC
    0.9933
    >>> r.t[:3].tolist()
    [0.0, 0.0005, 0.001]
    >>> abs(r.ledger().relative_closure) < 1e-6  # supplied = stored + dissipated
    True
    """
    _check_simulate_args(t_end, n_out, t_grid, rtol, atol, t_start, max_step)
    from .native_log import native_stderr
    try:
        with sigint_guard(), native_stderr() as log:  # SUNDIALS' own lines: kept, shown with --debug
            return _simulate(_model_of(graph_or_model, jit), t_end, n_out, t_grid, params, x0, rtol, atol, max_step,
                             max_num_steps, jit, t_start)
    except SolverError as exc:
        if not log.lines:
            raise
        raise SolverError(f"{exc} [{log.summary()}]") from exc


def _simulate(model: Model, t_end, n_out, t_grid, params, x0, rtol, atol, max_step, max_num_steps, jit,
              t_start) -> Result:
    max_step = step_bound(model, max_step)
    o = SolverOptions(rtol, atol, max_num_steps, max_step, jit)
    grid = np.asarray(t_grid, float) if t_grid is not None else decimal_linspace(t_start, t_end, n_out)
    p = model.parameters(params)
    x_init, nom = model.start(p, x0)
    t_wall = _time.perf_counter()
    if model.dae.events:
        X, Z, Q, log, losses = _run_events(model, grid, p, x_init, nom, o)
        stats = {"events": len(log)}
    else:
        tr = model.trajectory(p, grid, o, x0)
        X, Z, Q, stats = tr.x, tr.z, tr.q, dict(tr.stats)
        log, losses = [], {}
    stats["wall_s"] = _time.perf_counter() - t_wall
    stats["solver"] = model.solver
    if not np.all(np.isfinite(X)):
        bad = int(np.argmax(~np.all(np.isfinite(X), axis=0)))
        raise SolverError(f"non-finite state at t={grid[bad]:.6g}; last good state: "
                          f"{_state_text(model, X[:, max(bad - 1, 0)])}")
    return _result(model, grid, p, X, Z, Q, stats, log, losses)


def step_bound(model: Model, max_step: float | None = None) -> float | None:
    """``max_step`` lowered to the smallest step an element tolerates (a clocked switch must not
    be stepped over: :attr:`~pbc_bond.element.Element.max_step_hint`)."""
    hints = [h for el in model.graph.elements.values() if (h := el.max_step_hint) is not None]
    if hints and (max_step is None or max_step > min(hints)):
        return min(hints)
    return max_step


def _check_simulate_args(t_end, n_out, t_grid, rtol, atol, t_start, max_step) -> None:
    """One-line errors naming the argument of :func:`simulate` at fault."""
    def finite(name, v):
        try:
            v = float(v)
        except (TypeError, ValueError):
            raise ValueError(f"simulate: {name} must be a number, not {v!r}") from None
        if not np.isfinite(v):
            raise ValueError(f"simulate: {name} must be finite, not {v}")
        return v
    for name, v in (("rtol", rtol), ("atol", atol)):
        if not finite(name, v) > 0:
            raise ValueError(f"simulate: {name} must be > 0, not {v}")
    if max_step is not None and not finite("max_step", max_step) > 0:
        raise ValueError(f"simulate: max_step must be > 0 (or None), not {max_step}")
    if t_grid is not None:
        try:
            g = np.asarray(t_grid, float).ravel()
        except (TypeError, ValueError):
            raise ValueError("simulate: t_grid must be a sequence of numbers") from None
        if g.size < 2:
            raise ValueError(f"simulate: t_grid needs at least 2 times, got {g.size}")
        if not np.all(np.isfinite(g)):
            raise ValueError("simulate: t_grid has a non-finite time; give finite times")
        if np.any(np.diff(g) <= 0):
            k = int(np.argmax(np.diff(g) <= 0))
            raise ValueError(f"simulate: t_grid must be strictly increasing; t_grid[{k + 1}] = {g[k + 1]:.6g} "
                             f"follows t_grid[{k}] = {g[k]:.6g}")
        return
    t_end, t_start = finite("t_end", t_end), finite("t_start", t_start)
    if not t_end > t_start:
        raise ValueError(f"simulate: t_end must be > t_start = {t_start:g} s, not {t_end:g} s")
    if isinstance(n_out, bool) or not isinstance(n_out, (int, np.integer)) or n_out < 2:
        raise ValueError(f"simulate: n_out must be an integer >= 2 (the start and end times at least), "
                         f"not {n_out!r}")


def _model_of(g: BondGraph | Model, jit: bool) -> Model:
    if isinstance(g, Model):
        return g
    if not g.elements:
        raise ParameterError(f"graph '{g.name}' has no elements: add elements and bonds before simulating")
    return g.derived(f"Model(jit={jit})", lambda: Model(g, jit=jit))  # compiled once per graph version


def _locate_failure(model, grid, p, x_init, nom, o, exc):
    """Re-run a failed grid integration interval by interval; raise a SolverError naming the
    interval that fails and the state at its start."""
    x = x_init
    z = model.consistent_z(x, p, grid[0])
    for t0, t1 in zip(grid[:-1], grid[1:]):
        try:
            x_new, z, _ = model.step(x, z, p, t0, t1, o, nom)
        except SolverError as e2:
            step = lambda xx, a, b: model.step(xx, model.consistent_z(xx, p, a), p, a, b, o, nom)[0]
            said = str(e2).rpartition("Solver said: ")[2]
            raise SolverError(failure_message(model, (t0, t1), x, said, step)) from None
        x = x_new
    raise SolverError(f"{model.solver} failed ({str(exc)[:300]}) but not when stepping the grid; "
                      f"final state {_state_text(model, x)}")


def _run_events(model: Model, grid, p, x_init, nom, o):
    """Step over the grid, locating and applying events (see module docstring)."""
    nq = model.dae.quad.numel()
    X = np.zeros((model.nx, len(grid)))
    Z = np.zeros((model.nz, len(grid)))
    Q = np.zeros((nq, len(grid)))
    x = x_init.copy()
    z = model.consistent_z(x, p, grid[0])
    q = np.zeros(nq)
    X[:, 0], Z[:, 0] = x, z
    log, losses = [], {}
    dirs = np.array([e.direction for e in model.dae.events])
    ind = lambda xx, zz, tt: np.array(model._ind(xx, zz, p, tt)).ravel()
    energy = lambda xx, zz, tt: float(np.sum(np.array(model._energy(xx, zz, p, tt))))
    for k in range(1, len(grid)):
        t = grid[k - 1]
        t_target = grid[k]
        guard = 0
        while t < t_target:
            g0 = ind(x, z, t)
            x1, z1, q1 = model.step(x, z, p, t, t_target, o, nom)
            g1 = ind(x1, z1, t_target)
            crossed = [i for i in range(len(g0)) if _crosses(g0[i], g1[i], dirs[i])]
            if not crossed:
                x, z, q, t = x1, z1, q + q1, t_target
                break
            # locate the earliest root among crossed indicators
            best = None
            for i in crossed:
                te = _illinois(lambda tt: ind(*model.step(x, z, p, t, tt, o, nom)[:2], tt)[i],
                               t, t_target, g0[i], g1[i])
                if best is None or te < best[0]:
                    best = (te, i)
            te, i = best
            xe, ze, qe = model.step(x, z, p, t, te, o, nom)
            e_before = energy(xe, ze, te)
            xr = np.array(model._resets[i](xe, ze, p, te)).ravel()
            zr = model.consistent_z(xr, p, te, ze)
            loss = e_before - energy(xr, zr, te)
            name = model.dae.events[i].element + ".event"
            losses[name] = losses.get(name, 0.0) + loss
            log.append({"t": te, "event": model.dae.events[i].name, "energy_removed": loss})
            x, z, q, t = xr, zr, q + qe, te
            guard += 1
            if guard > 10000:
                raise SolverError(f"more than 10000 events between t={grid[k-1]} and t={t_target} "
                                  f"(Zeno behaviour?) from '{model.dae.events[i].element}'")
            # after a reset, make sure the indicator has left zero in the crossing direction
            if t_target - t < 1e-14:
                break
        X[:, k], Z[:, k], Q[:, k] = x, z, q
    return X, Z, Q, log, losses


def _crosses(a: float, b: float, direction: int) -> bool:
    if direction < 0:
        return a > 0 >= b
    if direction > 0:
        return a < 0 <= b
    return (a > 0 >= b) or (a < 0 <= b)


def _illinois(fun, ta, tb, fa, fb, tol=1e-13, maxit=100) -> float:
    """Root of ``fun`` in [ta, tb] (regula falsi, Illinois variant); returns a point just past it."""
    side = 0
    for _ in range(maxit):
        tc = (ta * fb - tb * fa) / (fb - fa) if fb != fa else 0.5 * (ta + tb)
        if not (ta < tc < tb):
            tc = 0.5 * (ta + tb)
        fc = fun(tc)
        if (fc <= 0) == (fb <= 0) and (fc > 0) == (fb > 0):
            tb, fb = tc, fc
            if side == -1:
                fa *= 0.5
            side = -1
        else:
            ta, fa = tc, fc
            if side == 1:
                fb *= 0.5
            side = 1
        if tb - ta < tol * max(1.0, abs(tb)):
            break
    return tb


def _result(model: Model, grid, p, X, Z, Q, stats, log, losses) -> Result:
    d = model.dae
    N = len(grid)
    Zin = Z if model.nz else np.zeros((0, N))
    P = np.tile(p[:, None], (1, N))
    outputs = lambda: model.outputs_map(N)(X, Zin, P, grid).full()
    output_row = lambda i: model.output_row_map(i, N)(X, Zin, P, grid).full().ravel()
    # the model's one name lookup (Model.locate): outputs are computed on first read
    rows = {"state": X, "algebraic": Z, "quadrature": Q}
    eager = {n: rows[kind][i] for n, (kind, i) in model._where.items() if kind != "output"}
    series = Series(eager, d.y_names, outputs, output_row)
    spec = d.ledger_spec.with_event_losses(losses)
    stats = dict(stats)
    stats["build_s"] = model.build_time
    return Result(grid, series, stats, spec, log, model.graph)
