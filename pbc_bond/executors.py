"""Where sweeps run: serially, on a process pool, on any ``concurrent.futures.Executor``, or on a
``dask.distributed`` cluster.

The work unit is a *chunk*: a block of parameter columns evaluated by one casadi Function.
The Function travels as its serialisation (casadi Functions pickle through their serialisation)
and each worker process deserialises it once and keeps it, keyed by a digest, for every later
chunk (:func:`evaluate_chunk`).  A casadi Function is never shared across Python threads: a
process pool gives each worker its own copy, and a thread pool passed in by a user is refused.

A chunk whose evaluation fails is re-evaluated point by point, so that one failed point is
recorded with its error and does not stop the sweep.

Ctrl-C: a point evaluated in this process may run through :func:`pbc_bond.interrupt.interruptible`
(``pointwise(..., isolate=True)``: stopped at once); the workers of a process pool ignore SIGINT, and :func:`run_chunks` kills
those of a pool we own after one.
"""
from __future__ import annotations

import hashlib
import os
import pickle
import shutil
import sys
import tempfile
import time
from concurrent.futures import Executor, ProcessPoolExecutor, ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Callable, Iterator, Sequence

import numpy as np

from . import casadi_clock
from .errors import ParameterError
from .interrupt import detach_worker, interrupted, interruptible, is_interrupt

#: worker-process cache: digest -> deserialised casadi Function
_FUNCTIONS: dict[str, object] = {}


@dataclass(frozen=True)
class Payload:
    """A serialised casadi Function and its digest (the worker cache key)."""

    key: str
    data: bytes

    @classmethod
    def of(cls, fn) -> "Payload":
        data = pickle.dumps(fn)  # casadi Functions pickle through their serialisation
        return cls(hashlib.sha1(data).hexdigest(), data)


def _function(payload: Payload | None, key: str):
    """The Function of ``key`` in this process (deserialised once)."""
    fn = _FUNCTIONS.get(key)
    if fn is None:
        casadi_clock.install()  # a spawned worker (dask) has not inherited it
        if payload is None:
            raise RuntimeError(f"worker has no function {key[:8]} (initializer not run)")
        fn = _FUNCTIONS[key] = pickle.loads(payload.data)
    return fn


def _install(payload: Payload, scratch: str | None = None) -> None:
    """Process-pool initializer: no Ctrl-C handling of its own (the parent stops the worker),
    work in ``scratch`` (casadi's JIT writes its sources and objects to the current directory:
    a killed worker's are removed with it, :meth:`Pool.close`), and deserialise the Function
    once per worker."""
    detach_worker()
    if scratch is not None:
        os.chdir(scratch)
    _function(payload, payload.key)


def evaluate_chunk(payload: Payload | None, key: str, P: np.ndarray) -> tuple[np.ndarray, list[tuple[int, str]]]:
    """Evaluate the Function of ``key`` at the columns of ``P``: ``(values (n_out, n), failures)``.

    The chunk is first evaluated with one mapped call; if that fails, point by point.  A failed
    point's values are NaN and its index (within the chunk) and error are returned.  A Ctrl-C
    is re-raised as ``KeyboardInterrupt``.
    """
    fn = _function(payload, key)
    n = P.shape[1]
    try:
        return np.asarray(fn.map(n)(P)).reshape(-1, n), []
    except RuntimeError as exc:
        if is_interrupt(exc):
            raise KeyboardInterrupt from None
    return pointwise(fn, P)


def pointwise(fn, P: np.ndarray, isolate: bool = False) -> tuple[np.ndarray, list[tuple[int, str]]]:
    """``fn`` at each column of ``P`` separately: values (NaN where it failed) and failures.

    ``isolate``: each call through :func:`pbc_bond.interrupt.interruptible` (a Ctrl-C stops it
    at once; costs a fork, ~10 ms: for calls that take much longer than that)."""
    n = P.shape[1]
    cols, failed = [], []
    n_rows = fn.sparsity_out(0).numel()
    for j in range(n):
        try:
            cols.append(interruptible(_column, fn, P[:, j]) if isolate else _column(fn, P[:, j]))
        except RuntimeError as exc:
            if is_interrupt(exc):
                raise KeyboardInterrupt from None
            text = str(exc).strip()
            failed.append((j, text.splitlines()[-1][:300] if text else "RuntimeError"))
            cols.append(np.full(n_rows, np.nan))
    return np.column_stack(cols), failed


def _column(fn, p: np.ndarray) -> np.ndarray:
    return np.asarray(fn(p)).reshape(-1)


@dataclass
class Pool:
    """A resolved executor: ``kind`` (serial | processes | executor | dask), the
    ``concurrent.futures.Executor`` (None for serial), its worker count, whether we own it
    (and shut it down), and its start-up time."""

    kind: str
    executor: Executor | None
    workers: int
    owned: bool
    startup_s: float
    preinstalled: bool = False  # the workers already hold the Function (process-pool initializer)
    client: object = None
    scratch: str | None = None  # the workers' working directory (removed on close)

    def close(self) -> None:
        if self.owned and self.executor is not None:
            self.executor.shutdown(wait=True, cancel_futures=True)
        if self.scratch is not None:
            shutil.rmtree(self.scratch, ignore_errors=True)

    def kill(self) -> None:
        """Kill the worker processes of an owned process pool (after a Ctrl-C: a chunk running in
        a worker would otherwise be waited for by :meth:`close`)."""
        if self.owned and self.executor is not None:
            for proc in list((getattr(self.executor, "_processes", None) or {}).values()):
                proc.kill()


def _is_dask_client(obj) -> bool:
    return type(obj).__module__.split(".")[0] == "distributed" and hasattr(obj, "get_executor")


def resolve(executor, payload: Payload | None, workers: int | None = None) -> Pool:
    """Turn ``executor`` (None, ``"serial"``, ``"processes"``, an Executor or a dask Client) into a Pool.

    ``"processes"`` starts ``workers`` (default: all cores) processes, each of which
    deserialises the Function once (initializer).
    """
    t0 = time.perf_counter()
    if executor is None or executor == "serial":
        return Pool("serial", None, 1, False, 0.0)
    if isinstance(executor, str):
        if executor != "processes":
            raise ParameterError(f"sweep: executor must be None, 'serial', 'processes', a concurrent.futures."
                                 f"Executor or a dask.distributed Client, not {executor!r}")
        n = workers or os.cpu_count() or 1
        if not (isinstance(n, int) and n >= 1):
            raise ParameterError(f"sweep: workers must be a positive integer, not {workers!r}")
        import multiprocessing as mp
        scratch = tempfile.mkdtemp(prefix="pbc-bond-workers-")
        ex = ProcessPoolExecutor(max_workers=n, mp_context=mp.get_context("fork" if sys.platform == "linux" else "spawn"),
                                 initializer=_install, initargs=(payload, scratch))
        list(ex.map(_noop, range(n)))  # start the workers (and their initializers) now: start-up cost
        return Pool("processes", ex, n, True, time.perf_counter() - t0, preinstalled=True, scratch=scratch)
    if _is_dask_client(executor):
        n = len(executor.scheduler_info().get("workers", {})) or 1
        return Pool("dask", executor.get_executor(pure=False), n, False, time.perf_counter() - t0, client=executor)
    if isinstance(executor, ThreadPoolExecutor):
        raise ParameterError("sweep: a ThreadPoolExecutor would share one casadi Function across Python threads "
                             "(unsafe); use executor='processes' or parallel='thread' (casadi's own threads)")
    if isinstance(executor, Executor):
        return Pool("executor", executor, getattr(executor, "_max_workers", 1) or 1, False, 0.0)
    raise ParameterError(f"sweep: executor must be None, 'serial', 'processes', a concurrent.futures.Executor or "
                         f"a dask.distributed Client, not {type(executor).__name__}")


def _noop(_):
    return os.getpid()


def chunks(n: int, size: int) -> list[slice]:
    """Contiguous slices of ``range(n)`` of at most ``size`` points."""
    return [slice(a, min(a + size, n)) for a in range(0, n, size)]


def run_chunks(pool: Pool, payload: Payload, P: np.ndarray, size: int,
               on_done: Callable[[int], None] | None = None,
               serial_eval: Callable[[np.ndarray], tuple[np.ndarray, list]] | None = None
               ) -> Iterator[tuple[slice, np.ndarray, list[tuple[int, str]]]]:
    """Evaluate ``P`` (n_p, n) chunk by chunk on ``pool``; yields ``(slice, values, failures)``
    in completion order (the caller places them by slice).  ``on_done(points)`` after each chunk.

    A chunk whose worker was lost for good (dask reschedules the tasks of a killed worker on
    the others and gives up only after ``distributed.scheduler.allowed-failures`` deaths; a
    process pool breaks at the first) yields ``values`` None and every point of the chunk as a
    failure whose error starts with ``"lost:"``: the sweep reports exactly the points lost."""
    parts = chunks(P.shape[1], size)
    if pool.kind == "serial":
        for sl in parts:
            vals, failed = serial_eval(P[:, sl])
            if on_done:
                on_done(sl.stop - sl.start)
            yield sl, vals, failed
        return
    send = None if pool.preinstalled else payload
    if pool.kind == "dask":
        send = pool.client.scatter(payload, broadcast=True, hash=False)
    futures = {pool.executor.submit(evaluate_chunk, send, payload.key, np.ascontiguousarray(P[:, sl])): sl
               for sl in parts}
    try:
        for fut in as_completed(futures):
            sl = futures[fut]
            try:
                vals, failed = fut.result()
            except Exception as exc:
                if is_interrupt(exc):
                    raise KeyboardInterrupt from None
                if not _worker_lost(exc):
                    raise
                text = " ".join(str(exc).split())[:200] or type(exc).__name__
                vals, failed = None, [(j, f"lost: {type(exc).__name__}: {text}") for j in range(sl.stop - sl.start)]
            if on_done:
                on_done(sl.stop - sl.start)
            yield sl, vals, failed
    except BaseException as exc:
        for fut in futures:
            fut.cancel()
        if isinstance(exc, KeyboardInterrupt) or interrupted():
            pool.kill()
        raise


def _worker_lost(exc: BaseException) -> bool:
    """True if ``exc`` says the worker process died (a broken process pool, dask's
    ``KilledWorker`` after its allowed failures), not that the work itself failed."""
    from concurrent.futures.process import BrokenProcessPool
    return isinstance(exc, BrokenProcessPool) or type(exc).__name__ == "KilledWorker"


class Progress:
    """A one-line progress bar on stderr, for sweeps that run longer than ``after_s``."""

    def __init__(self, total: int, quiet: bool = False, after_s: float = 2.0, label: str = "sweep") -> None:
        self.total, self.done, self.quiet, self.after_s, self.label = total, 0, quiet, after_s, label
        self.t0 = self._last = time.perf_counter()
        self.shown = False

    def __call__(self, k: int) -> None:
        self.done += k
        now = time.perf_counter()
        if self.quiet or now - self.t0 < self.after_s or (now - self._last < 0.5 and self.done < self.total):
            return
        self._last, self.shown = now, True
        frac = self.done / max(self.total, 1)
        bar = "#" * int(30 * frac)
        eta = (now - self.t0) * (1 - frac) / frac if frac > 0 else float("inf")
        sys.stderr.write(f"\r{self.label}: {self.done}/{self.total} points [{bar:<30}] "
                         f"{now - self.t0:.0f} s, ~{eta:.0f} s left ")
        sys.stderr.flush()

    def close(self) -> None:
        if self.shown:
            sys.stderr.write("\n")
            sys.stderr.flush()
