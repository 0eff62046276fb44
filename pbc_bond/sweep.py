"""Parameter sweeps with one compiled function mapped over the grid.

:func:`final_values` builds a casadi Function ``p -> outputs at t_end`` from a compiled
:class:`~pbc_bond.simulate.Model` (states and ledger quadratures, by name), and
:func:`sweep` evaluates it over many parameter points with ``Function.map`` — serially, or
with casadi's own thread pool (``"thread"``), which is the safe way to use several cores
(sharing one casadi Function across Python threads can crash).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Mapping, Sequence

import casadi as cs
import numpy as np

from .errors import ParameterError, SolverError
from .simulate import Model, SolverOptions


def final_values(model: Model, t_end: float, outputs: Sequence[str], rtol: float = 1e-8,
                 atol: float = 1e-8, max_num_steps: int = 200000) -> cs.Function:
    """``F(p) -> [outputs at t_end]`` for a model without events.

    ``outputs`` name states (``"cell.ball.z"``) or quadratures (``"cv.orifice.H_passed"``,
    ``"<source>.supplied"``...).
    """
    d = model.dae
    if d.events:
        raise SolverError("final_values needs a model without events (its event handling is in Python)")
    idx = []
    for n in outputs:
        if n in d.x_names:
            idx.append(("x", d.x_names.index(n)))
        elif n in d.q_names:
            idx.append(("q", d.q_names.index(n)))
        else:
            raise ParameterError(f"'{n}' is neither a state nor a quadrature of the model; "
                                 f"states: {d.x_names}, quadratures: {d.q_names}")
    o = SolverOptions(rtol, atol, max_num_steps, None, False)
    F = model.integrator([0.0, t_end], o)
    P = cs.MX.sym("p", model.np_)
    args, nom = model.symbolic_start(P)
    out = F(**args)
    cols = []
    for kind, i in idx:
        cols.append(out["xf"][i, -1] * nom[i] if kind == "x" else out["qf"][i, -1])
    return cs.Function("final_values", [P], [cs.vertcat(*cols)], ["p"], ["y"])


@dataclass
class SweepResult:
    points: np.ndarray  # (n_points, n_swept)
    values: np.ndarray  # (n_points, n_outputs)
    names: list[str]
    outputs: list[str]
    wall_s: float
    mode: str


def sweep(model: Model, points: Mapping[str, Sequence[float]], t_end: float, outputs: Sequence[str],
          fixed: Mapping[str, float] | None = None, parallel: str = "thread", workers: int = 2,
          rtol: float = 1e-8, atol: float = 1e-8) -> SweepResult:
    """Evaluate ``outputs`` at ``t_end`` for every point (columns of ``points`` have equal length).

    Parameters
    ----------
    points : mapping
        ``{parameter: values}``; all value lists have the same length (use ``np.meshgrid``
        for a grid).
    parallel : str
        ``"serial"`` (a loop over points), ``"map"`` (``Function.map`` serial) or ``"thread"``
        (``Function.map(N, "thread", workers)``).
    """
    names = list(points)
    cols = [np.asarray(points[n], float).ravel() for n in names]
    n = len(cols[0])
    if any(len(c) != n for c in cols):
        raise ParameterError("sweep: all swept parameters need the same number of values")
    base = model.parameters(fixed)
    P = np.tile(base[:, None], (1, n))
    for name, c in zip(names, cols):
        if name not in model.p_index:
            raise ParameterError(f"sweep: unknown parameter '{name}'")
        P[model.p_index[name]] = c
    for j in range(n):
        model.check(P[:, j])
    F = final_values(model, t_end, outputs, rtol, atol)
    t0 = time.perf_counter()
    try:
        if parallel == "serial":
            Y = np.column_stack([np.array(F(P[:, j])).ravel() for j in range(n)])
        elif parallel == "map":
            Y = np.array(F.map(n)(P))
        elif parallel == "thread":
            Y = np.array(F.map(n, "thread", workers)(P))
        else:
            raise ParameterError(f"sweep: parallel must be serial|map|thread, not {parallel!r}")
    except RuntimeError as exc:
        raise SolverError(f"sweep failed: {str(exc).splitlines()[-1][:300]}; run the failing point "
                          "with simulate() to see the time and state of the failure") from None
    return SweepResult(np.column_stack(cols), Y.T, names, list(outputs), time.perf_counter() - t0, parallel)
