"""Parameter sweeps: one compiled function of the parameters, evaluated over a grid.

:func:`final_values` builds a casadi Function ``p -> named series at t_end`` (or on a whole
output grid) from a compiled :class:`~pbc_bond.simulate.Model`; :func:`sweep` evaluates it
at every grid point.  Where it runs is the ``executor``'s business
(:mod:`pbc_bond.executors`): in this process (``parallel`` = a loop, ``Function.map`` or
casadi's own thread pool), on a pool of processes that each deserialise the Function once,
on any ``concurrent.futures.Executor``, or on a ``dask.distributed`` cluster.  A failed point is
recorded with its error and the sweep goes on; results keep grid order.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import casadi as cs
import numpy as np

from . import executors as ex
from .errors import ParameterError, SolverError
from .interrupt import is_interrupt, sigint_guard
from .simulate import Model, SolverOptions

#: grids of at least this many points go to all cores when ``executor="auto"``
AUTO_PROCESSES_MIN_POINTS = 64


def final_values(model: Model, t_end: float, outputs: Sequence[str], rtol: float = 1e-8,
                 atol: float = 1e-8, max_num_steps: int = 200000, n_out: int = 2,
                 max_step: float | None = None) -> cs.Function:
    """``F(p) -> [outputs at t_end]`` for a model without events.

    ``outputs`` name any series of the model (:meth:`~pbc_bond.simulate.Model.locate`: states,
    outputs such as ``"tank.p"``, algebraic variables, quadratures).  With ``n_out > 2`` the
    Function returns the trajectories instead: an ``(n_outputs, n_out)`` matrix on
    ``linspace(0, t_end, n_out)``.
    """
    d = model.dae
    if d.events:
        raise SolverError("final_values needs a model without events (its event handling is in Python); "
                          "sweep an event model with simulate() in a loop")
    kinds = [model.locate(n)[0] for n in outputs]
    o = SolverOptions(rtol, atol, max_num_steps, max_step, False)
    grid = np.linspace(0.0, t_end, max(int(n_out), 2))
    P = cs.MX.sym("p", model.np_)
    traj = model.trajectory(P, grid, o, quad="quadrature" in kinds)
    rows = model.series(traj, P, list(outputs))
    if n_out > 2:
        return cs.Function("trajectories", [P], [cs.vertcat(*[cs.vec(r) for r in rows])], ["p"], ["y"])
    return cs.Function("final_values", [P], [cs.vertcat(*[r[-1] for r in rows])], ["p"], ["y"])


@dataclass
class SweepResult:
    """Values of ``outputs`` at ``t_end`` for each grid point, in grid order.

    ``values[i, k]`` is output ``k`` at point ``i`` (NaN where the point failed: ``failed``
    lists ``(index, {parameter: value}, error)``); ``trajectories[i, k, :]`` the output on
    ``times`` when requested.
    """

    points: np.ndarray  # (n_points, n_swept)
    values: np.ndarray  # (n_points, n_outputs)
    names: list[str]
    outputs: list[str]
    wall_s: float
    mode: str
    failed: list[tuple[int, dict, str]] = field(default_factory=list)
    workers: int = 1
    startup_s: float = 0.0
    times: np.ndarray | None = None
    trajectories: np.ndarray | None = None  # (n_points, n_outputs, n_times)

    @property
    def ok(self) -> np.ndarray:
        """Mask of the points that integrated."""
        m = np.ones(len(self.points), bool)
        m[[i for i, _, _ in self.failed]] = False
        return m

    def dataframe(self):
        """The sweep as a pandas DataFrame (swept parameters, outputs, and an ``error`` column)."""
        import pandas as pd
        df = pd.DataFrame(self.points, columns=self.names)
        for k, n in enumerate(self.outputs):
            df[n] = self.values[:, k]
        err = [None] * len(df)
        for i, _, e in self.failed:
            err[i] = e
        df["error"] = err
        return df


def grid_matrix(model: Model, points: Mapping[str, Sequence[float]], fixed: Mapping[str, float] | None):
    """``(names, columns, P)``: the full parameter vectors of all points (checked), one per column."""
    names = list(points)
    if not names:
        raise ParameterError("sweep: give at least one swept parameter")
    cols = [np.asarray(points[n], float).ravel() for n in names]
    n = len(cols[0])
    if any(len(c) != n for c in cols):
        raise ParameterError("sweep: all swept parameters need the same number of values")
    base = model.parameters(fixed)
    P = np.tile(base[:, None], (1, n))
    for name, c in zip(names, cols):
        if name not in model.p_index:
            import difflib
            close = difflib.get_close_matches(name, list(model.p_index), n=3)
            raise ParameterError(f"sweep: unknown parameter '{name}'; did you mean {close}?")
        P[model.p_index[name]] = c
    for j in range(n):
        model.check(P[:, j])
    return names, cols, P


def sweep(model: Model, points: Mapping[str, Sequence[float]], t_end: float, outputs: Sequence[str],
          fixed: Mapping[str, float] | None = None, parallel: str = "thread", workers: int | None = None,
          rtol: float = 1e-8, atol: float = 1e-8, executor="auto", chunk_size: int | None = None,
          trajectories: bool = False, n_out: int = 101, max_step: float | None = None,
          max_num_steps: int = 200000, quiet: bool = False, checkpoint=None,
          label: str = "sweep") -> SweepResult:
    """Evaluate ``outputs`` at ``t_end`` for every point (columns of ``points`` have equal length).

    Parameters
    ----------
    points : mapping
        ``{parameter: values}``; all value lists have the same length (use ``np.meshgrid``
        for a grid).
    parallel : str
        How this process evaluates (``executor`` None or ``"serial"``): ``"serial"`` (a loop
        over points), ``"map"`` (``Function.map`` serial) or ``"thread"``
        (``Function.map(N, "thread", workers)``, casadi's own thread pool, default 2 threads).
    executor : None, str, Executor or dask Client
        ``None``/``"serial"``: this process.  ``"processes"``: ``workers`` processes (default:
        all cores), each deserialising the Function once.  ``"auto"``: processes for grids of at
        least ``AUTO_PROCESSES_MIN_POINTS`` points on a machine with several cores, else serial.
        Any ``concurrent.futures.Executor`` (a process pool; thread pools are refused: casadi
        Functions must not be shared across Python threads) or a ``dask.distributed.Client``.
    chunk_size : int, optional
        Points per task (default: the grid split into ~4 chunks per worker, at most 64 points).
    trajectories : bool
        Also return each output on ``n_out`` times over ``[0, t_end]``.
    quiet : bool
        No progress bar (otherwise one appears on stderr when a sweep runs longer than 2 s).
    checkpoint : str or PathLike, optional
        A JSON file (:mod:`pbc_bond.sweep_checkpoint`) rewritten atomically as chunks finish
        (one point per chunk on this process).  If it exists when the sweep starts and belongs
        to the same sweep (grid, outputs, time span and tolerances), its points are taken as
        done and only the others run: an interrupted or killed sweep restarted with the same
        checkpoint ends with the same values as an uninterrupted one.
    label : str
        The progress bar's label (``"mc"`` for a Monte Carlo study).

    Returns
    -------
    SweepResult
        Failed points have NaN values and are listed in ``failed``; the sweep does not stop.

    Examples
    --------
    >>> from pbc_bond import BondGraph
    >>> from pbc_bond.components.generic import Se, R, C, One
    >>> g = BondGraph("rc").add(Se("V", e=5.0), R("R", r=1e3), C("C", c=1e-6), One("j"))
    >>> for a, b in (("V", "j"), ("j", "R"), ("j", "C")):
    ...     _ = g.connect(a, b)
    >>> import numpy as np
    >>> from pbc_bond import Model
    >>> from pbc_bond.sweep import sweep
    >>> res = sweep(Model(g), {"R.r": np.array([500.0, 1000.0, 2000.0])}, 1e-3, ["C.q"], executor=None)
    >>> np.round(res.values[:, 0] / 5e-6, 3).tolist()
    [0.865, 0.632, 0.393]

    On a dask cluster, pass its ``Client`` as the executor (the command line takes the
    scheduler's address, ``pbc-bond sweep MODEL --dask tcp://HOST:8786``)::

        from dask.distributed import Client
        res = sweep(Model(g), points, 1e-3, ["C.q"], executor=Client("tcp://127.0.0.1:8786"))
    """
    names, cols, P = grid_matrix(model, points, fixed)
    n = P.shape[1]
    ckpt = None
    if checkpoint is not None:
        from .sweep_checkpoint import Checkpoint
        ckpt = Checkpoint.open(checkpoint, P, list(outputs), t_end, rtol=rtol, atol=atol, max_step=max_step,
                               n_out=n_out if trajectories else 2)
    F = final_values(model, t_end, outputs, rtol, atol, max_num_steps, n_out=n_out if trajectories else 2,
                     max_step=max_step)
    if executor == "auto":
        executor = "processes" if n >= AUTO_PROCESSES_MIN_POINTS and (os.cpu_count() or 1) > 1 else "serial"
    if parallel not in ("serial", "map", "thread"):
        raise ParameterError(f"sweep: parallel must be serial|map|thread, not {parallel!r}")
    payload = None if executor in (None, "serial") else ex.Payload.of(F)
    t0 = time.perf_counter()
    pool = ex.resolve(executor, payload, workers)
    todo = np.arange(n) if ckpt is None else ckpt.todo()
    if ckpt is not None and chunk_size is None:
        chunk_size = 1 if pool.kind == "serial" else max(1, min(8, -(-len(todo) // (4 * pool.workers))))
    size = chunk_size or (n if pool.kind == "serial" and parallel != "serial"
                          else max(1, min(64, -(-n // (4 * pool.workers)))))
    if not (isinstance(size, (int, np.integer)) and size >= 1):
        raise ParameterError(f"sweep: chunk_size must be a positive integer, not {chunk_size!r}")
    local = lambda Pc: _evaluate_here(F, Pc, parallel, workers or 2)
    bar = ex.Progress(n, quiet, label=label)
    Y = np.full((F.sparsity_out(0).numel(), n), np.nan)
    failed: list[tuple[int, dict, str]] = []
    if ckpt is not None:
        done = ckpt.done()
        Y[:, done] = ckpt.values(Y.shape[0])[:, done]
        bar(int(done.sum()))
        failed += [(i, {nm: float(c[i]) for nm, c in zip(names, cols)}, err) for i, err in ckpt.failures()]
    try:
        with sigint_guard():
            for sl, vals, bad in ex.run_chunks(pool, payload, P[:, todo], int(size), bar, local):
                idx = todo[sl]
                if vals is not None:  # None: the chunk's worker was lost (every point is in ``bad``)
                    Y[:, idx] = vals
                errs = []
                for j, err in bad:
                    i = int(idx[j])
                    errs.append((i, err))
                    failed.append((i, {nm: float(c[i]) for nm, c in zip(names, cols)}, err))
                if ckpt is not None and vals is not None:  # lost points stay to do
                    ckpt.record(idx, vals, errs)
    finally:
        bar.close()
        pool.close()
    wall = time.perf_counter() - t0
    failed.sort(key=lambda f: f[0])
    k = len(outputs)
    mode = parallel if pool.kind == "serial" else pool.kind
    res = SweepResult(np.column_stack(cols), np.zeros((n, k)), names, list(outputs), wall, mode, failed,
                      pool.workers, pool.startup_s)
    if trajectories:
        res.trajectories = Y.T.reshape(n, k, n_out)
        res.times = np.linspace(0.0, t_end, n_out)
        res.values = res.trajectories[:, :, -1]
    else:
        res.values = Y.T
    return res


def _evaluate_here(F: cs.Function, P: np.ndarray, parallel: str, threads: int):
    """Evaluate a chunk in this process; a failing chunk is re-run point by point."""
    n = P.shape[1]
    try:
        if parallel == "serial":
            Y = np.column_stack([np.asarray(F(P[:, j])).reshape(-1) for j in range(n)])
        elif parallel == "map":
            Y = np.asarray(F.map(n)(P)).reshape(-1, n)
        else:
            Y = np.asarray(F.map(n, "thread", threads)(P)).reshape(-1, n)
        return Y, []
    except RuntimeError as exc:
        if is_interrupt(exc):
            raise KeyboardInterrupt from None
    return ex.pointwise(F, P)
