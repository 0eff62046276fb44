"""The estimation problem: what is measured, which parameters are free, and the checks.

A measurement is a named series of the model (a state, an output such as ``"tank.p"``, an
algebraic variable or a ledger quadrature: :meth:`~pbc_bond.simulate.Model.locate`) reduced to
a scalar (``"final"`` value, ``"delta"`` = final - initial) or sampled on a time grid
(``"series"``), with a noise level ``sigma`` (absolute, or relative to the measured value).
:func:`build_problem` checks the names, bounds and sigmas and fixes the parameter scaling
(``physical = theta * scale``) that every formulation shares.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import casadi as cs
import numpy as np

from ..errors import ParameterError, SolverError
from ..simulate import Model, SolverOptions


@dataclass
class Measurement:
    """One measured quantity of an experiment.

    Attributes
    ----------
    output : str
        A state, output, algebraic variable or quadrature name of the model.
    value : float or array
        Measured value(s), SI.
    sigma : float or array
        Noise level (standard deviation), SI; with ``relative=True`` a fraction of ``value``.
    relative : bool
        ``sigma`` is a fraction of each measured value: ``sigma * |value|``.  Only for a noise
        that scales with the reading: on a signal through zero (an inductor current, a reversing
        velocity) the samples near zero get weights ``1/sigma^2`` without bound and decide the
        fit alone; the ``weights`` diagnostic then fails the fit (:mod:`pbc_bond.fit.diagnostics`).
        Give such a signal an absolute ``sigma``.
    reduce : str
        ``"final"``, ``"delta"`` (final - initial) or ``"series"`` (sampled at ``times``).
    times : array, optional
        Sampling times (s) for ``"series"``.

    Examples
    --------
    >>> import numpy as np
    >>> from pbc_bond.fit import Measurement
    >>> final = Measurement("C.q", 4.9e-6, sigma=1e-8)                      # the value at t_end
    >>> series = Measurement("C.q", np.array([1e-6, 2e-6]), 1e-8, "series", np.array([1e-4, 2e-4]))
    >>> rise = Measurement("tank.p", 3e4, 0.02, "delta", relative=True)     # final - initial, sigma 2 %
    >>> final.reduce, series.reduce, float(rise.sigmas()[0])
    ('final', 'series', 600.0)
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
    """An experiment: fixed parameters (SI), end time, measurements.

    Examples
    --------
    >>> from pbc_bond.fit import Experiment, Measurement
    >>> exp = Experiment("R=2k", {"R.r": 2e3}, 5e-3, [Measurement("C.q", 4.6e-6, 1e-8)])
    >>> exp.name, exp.fixed, exp.t_end
    ('R=2k', {'R.r': 2000.0}, 0.005)
    """

    name: str
    fixed: Mapping[str, float]
    t_end: float
    measurements: Sequence[Measurement]

    @property
    def ident(self) -> str:
        """The name as a casadi identifier."""
        return re.sub(r"[^A-Za-z0-9]+", "_", self.name).strip("_")


def experiment_grid(exp: Experiment, segment: float | None = None) -> np.ndarray:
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


def checked_names(model: Model, names: list[str], caller: str) -> list[str]:
    """``names`` if each is a parameter of ``model``; a ParameterError naming the first that is not."""
    if not names:
        raise ParameterError(f"{caller}: name at least one parameter to estimate")
    for n in names:
        if n not in model.p_index:
            raise ParameterError(f"{caller}: '{n}' is not a parameter of the model; parameters: {model.dae.p_names}")
    return names


def check_measurements(model: Model, experiments: Sequence[Experiment]) -> None:
    """Every measured name exists in the model (one ParameterError naming the first that does not)."""
    for e in experiments:
        for m in e.measurements:
            try:
                model.locate(m.output)
            except ParameterError:
                raise ParameterError(f"measurement '{m.output}' (experiment '{e.name}') is not a state, output, "
                                     "algebraic variable or quadrature of the model") from None


@dataclass
class Problem:
    """A checked estimation problem; the free parameters are ``theta = physical / scale``."""

    model: Model
    names: list[str]
    start: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    scale: np.ndarray
    experiments: list[Experiment]
    options: SolverOptions
    sigma_known: bool = False
    data: np.ndarray = field(default_factory=lambda: np.zeros(0))
    sigma: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def theta0(self) -> np.ndarray:
        return self.start / self.scale

    def p_full(self, theta: cs.MX, exp: Experiment) -> cs.MX:
        """The full parameter vector of ``exp`` with the free parameters ``theta * scale``."""
        cols = [cs.MX(float(v)) for v in self.model.parameters(exp.fixed)]
        for k, n in enumerate(self.names):
            cols[self.model.p_index[n]] = theta[k] * self.scale[k]
        return cs.vertcat(*cols)

    def set_data(self, ordered: Sequence[Experiment]) -> None:
        """Data and sigmas in the order of the model values (``ordered`` experiments)."""
        self.experiments = list(ordered)
        self.data = np.concatenate([m.data() for e in ordered for m in e.measurements])
        self.sigma = np.concatenate([m.sigmas() for e in ordered for m in e.measurements])
        if np.any(~(self.sigma > 0)):
            raise ParameterError("fit: every sigma must be positive")


def build_problem(model: Model, estimate: Mapping[str, tuple[float, float, float]],
                  experiments: Sequence[Experiment], options: SolverOptions,
                  sigma_known: bool = False) -> Problem:
    """Check ``estimate`` (``{name: (start, lower, upper)}``, SI) and the experiments; fix the
    scaling (``|start|``, or the upper bound where the start is 0)."""
    names = checked_names(model, list(estimate), "fit")
    start = np.array([estimate[n][0] for n in names], float)
    lo = np.array([estimate[n][1] for n in names], float)
    hi = np.array([estimate[n][2] for n in names], float)
    if np.any(lo > start) or np.any(start > hi):
        raise ParameterError(f"fit: start values {start} must lie within bounds [{lo}, {hi}]")
    for n, a, b in zip(names, lo, hi):
        for v in (a, b):
            model.parameters({n: v})  # raises naming the parameter and its allowed range
    if not experiments:
        raise ParameterError("fit: give at least one Experiment")
    check_measurements(model, experiments)
    scale = np.where(np.abs(start) > 0, np.abs(start), np.where(hi > 0, hi, 1.0))
    return Problem(model, names, start, lo, hi, scale, list(experiments), options, sigma_known)


def solver_failure(exc: BaseException) -> str:
    """The last line of a casadi error (the integrator's own reason), at most 300 characters."""
    text = str(exc).strip()
    return text.splitlines()[-1][:300] if text else type(exc).__name__


def start_check(r0: cs.Function, problem: Problem) -> float:
    """Evaluate the residuals at the start values (returns the seconds it took); a failure is a
    SolverError naming them."""
    import time

    from ..interrupt import raise_if_interrupted
    t0 = time.perf_counter()
    try:
        r0(problem.theta0)
        return time.perf_counter() - t0
    except RuntimeError as exc:
        raise_if_interrupted(exc)
        raise SolverError(f"fit: the model fails at the start values {dict(zip(problem.names, problem.start))}: "
                          f"{solver_failure(exc)}") from None
