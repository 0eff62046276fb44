"""Ctrl-C and wall-time budgets inside casadi calls.

casadi runs Python's signal handlers while it integrates; an exception raised by a handler
makes the right-hand side fail, and the integrator reports ``CV_RHSFUNC_FAIL`` (the text of
the RuntimeError then carries "KeyboardInterrupt", whatever the handler raised).  So:

* every ``except RuntimeError`` around a casadi call in the engine calls
  :func:`raise_if_interrupted` first, so that a Ctrl-C is never reported as a solver failure;
* CVODES treats a failed *quadrature* right-hand side as recoverable and carries on, so a
  Ctrl-C that lands there would be swallowed; :func:`sigint_guard` (around the engine's
  public entry points) notes every SIGINT, keeps re-sending it until the casadi call gives
  up, and raises ``KeyboardInterrupt`` when the block ends;
* the command line runs every command inside :func:`sigint_guard`: the repeated signal stops
  the work within one right-hand side or Python step wherever it is (casadi's SWIG wrappers
  swallow a single ``KeyboardInterrupt`` as a failed overload, IPOPT and Python callbacks
  report one as a failed evaluation), any exception that follows a Ctrl-C is reported as the
  interrupt, and :func:`refuse_if_interrupted` keeps the writers from writing after one;
* one long native call (an integration with forward sensitivities over a JIT-compiled
  right-hand side runs no Python, so no handler) goes through :func:`interruptible`: it runs in
  a forked copy of the process while this one waits on a pipe, and is killed on Ctrl-C or an
  expired :func:`deadline`; :func:`detach_worker` makes a pool's worker process leave Ctrl-C to
  its parent;
* :func:`deadline` bounds the wall time of a block (a fit with ``max_wall_s``) with a
  ``SIGALRM`` that aborts even a running integration; :func:`raise_if_interrupted` then raises
  :class:`WallTimeExceeded` instead.  The alarm is only armed in the main thread (signals are
  delivered there); elsewhere :meth:`Deadline.remaining` is all a caller can check.
"""
from __future__ import annotations

import io
import math
import os
import pickle
import signal
import sys
import threading
import time
from contextlib import contextmanager
from typing import Callable, Iterator, TypeVar

T = TypeVar("T")

_MARKERS = ("KeyboardInterrupt", "Interrupted by user", "InterruptException")


class WallTimeExceeded(Exception):
    """A wall-time budget (:func:`deadline`) ran out."""


class Deadline:
    """A wall-time budget: ``remaining()`` seconds left; ``expired`` once the alarm fired.

    :meth:`arm` starts the alarm for the time that remains (main thread only), :meth:`disarm`
    stops it: a caller disarms around work that must not be cut (assembling its result).
    """

    def __init__(self, seconds: float | None) -> None:
        self.t0 = time.perf_counter()
        self.seconds = math.inf if seconds is None else float(seconds)
        self.expired = False
        self.can_alarm = math.isfinite(self.seconds) and threading.current_thread() is threading.main_thread()
        self._previous = None

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def remaining(self) -> float:
        return self.seconds - self.elapsed()

    def check(self) -> None:
        """Raise :class:`WallTimeExceeded` if the budget is spent."""
        if self.remaining() <= 0:
            self.expired = True
            raise WallTimeExceeded(f"wall-time budget of {self.seconds:g} s exhausted")

    def _on_alarm(self, signum, frame):
        self.expired = True
        raise WallTimeExceeded(f"wall-time budget of {self.seconds:g} s exhausted")

    def arm(self) -> None:
        """Start (or restart) the alarm for the remaining time; raises at once if none is left."""
        if not self.can_alarm:
            return
        if self._previous is None:
            self._previous = signal.signal(signal.SIGALRM, self._on_alarm)
        self.check()
        signal.setitimer(signal.ITIMER_REAL, max(self.remaining(), 1e-6))

    def disarm(self) -> None:
        """Stop the alarm (the budget keeps counting)."""
        if self.can_alarm and self._previous is not None:
            signal.setitimer(signal.ITIMER_REAL, 0)

    def _restore(self) -> None:
        self.disarm()
        if self._previous is not None:
            signal.signal(signal.SIGALRM, self._previous)
            self._previous = None


_ACTIVE: list[Deadline] = []


def check_deadlines(needed_s: float = 0.0) -> None:
    """Raise :class:`WallTimeExceeded` if an active :func:`deadline` has fired, or has less than
    ``needed_s`` left: work that cannot finish in the budget is not started (casadi's own
    worker threads, ``Function.map(n, "thread")``, cannot be interrupted by the alarm)."""
    for d in _ACTIVE:
        if d.expired or d.remaining() < needed_s:
            d.expired = True
            raise WallTimeExceeded(f"wall-time budget of {d.seconds:g} s exhausted")


def is_interrupt(exc: BaseException) -> bool:
    """True if ``exc`` is (or is casadi's report of) a keyboard interrupt."""
    return (isinstance(exc, KeyboardInterrupt) or any(h.is_set() for h in _GUARDED)
            or any(m in str(exc) for m in _MARKERS))


def raise_if_interrupted(exc: BaseException) -> None:
    """Raise :class:`WallTimeExceeded` if an active deadline fired, ``KeyboardInterrupt`` if
    ``exc`` reports a Ctrl-C; otherwise return."""
    if any(h.is_set() for h in _GUARDED):
        raise KeyboardInterrupt from None
    if any(d.expired for d in _ACTIVE):
        raise WallTimeExceeded(f"wall-time budget of {_ACTIVE[-1].seconds:g} s exhausted") from None
    if is_interrupt(exc):
        text = str(exc).strip()
        raise KeyboardInterrupt(text.splitlines()[-1] if text else "") from None


_GUARDED: list[threading.Event] = []  # the active guard's "SIGINT seen" flag


def interrupted() -> bool:
    """True once the active :func:`sigint_guard` has seen a Ctrl-C (writers then refuse to write)."""
    return any(h.is_set() for h in _GUARDED)


def refuse_if_interrupted() -> None:
    """Raise ``KeyboardInterrupt`` if a Ctrl-C has been seen: called by the one atomic writer
    (:func:`pbc_bond.io.atomic_write`) before it replaces a file, so that an interrupt that some
    library swallowed (casadi's SWIG wrappers turn one into "Wrong number or type of arguments")
    still leaves nothing written."""
    if interrupted():
        raise KeyboardInterrupt


@contextmanager
def sigint_guard() -> Iterator[None]:
    """Make sure a Ctrl-C inside the block reaches the caller as ``KeyboardInterrupt``.

    Main thread only (elsewhere, and when nested, a no-op).  On SIGINT the handler raises
    ``KeyboardInterrupt`` (casadi turns it into a failed right-hand side) and a helper thread
    repeats the signal every 20 ms until the block ends, so that a failure CVODES recovers
    from is followed by one it does not.
    """
    if _GUARDED or threading.current_thread() is not threading.main_thread():
        yield
        return
    hit = threading.Event()
    done = threading.Event()
    repeater: list[threading.Thread] = []

    def repeat():
        while not done.wait(0.02):
            os.kill(os.getpid(), signal.SIGINT)

    def on_sigint(signum, frame):
        if not hit.is_set():
            hit.set()
            repeater.append(threading.Thread(target=repeat, daemon=True))
            repeater[0].start()
        if not done.is_set():
            raise KeyboardInterrupt

    previous = signal.signal(signal.SIGINT, on_sigint)
    _GUARDED.append(hit)
    try:
        yield
    except GeneratorExit:  # the guard closed unfinished (garbage-collected): nothing to turn into a Ctrl-C
        raise
    except BaseException:
        if hit.is_set():  # whatever the interrupted code made of it (a solver failure...)
            raise KeyboardInterrupt from None
        raise
    finally:
        done.set()
        for thread in repeater:  # its last signal reaches on_sigint (a no-op now), not the previous handler
            thread.join()
        _GUARDED.pop()
        signal.signal(signal.SIGINT, previous)
    if hit.is_set():
        raise KeyboardInterrupt


@contextmanager
def deadline(seconds: float | None) -> Iterator[Deadline]:
    """Run a block within ``seconds`` of wall time (None: no limit).

    In the main thread a ``SIGALRM`` raises :class:`WallTimeExceeded` when the time is up,
    also inside an integration (which casadi then reports as a RuntimeError: pass it to
    :func:`raise_if_interrupted`); it may also be raised on entering the block.  The previous
    alarm handler is restored on exit.
    """
    d = Deadline(seconds)
    _ACTIVE.append(d)
    try:
        d.arm()
        yield d
    finally:
        d._restore()
        _ACTIVE.remove(d)


def detach_worker() -> None:
    """In a worker process forked from a guarded one: no guard, SIGINT ignored (the parent
    decides, and kills the worker; see :meth:`pbc_bond.executors.Pool.close`)."""
    _GUARDED.clear()
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _fork_available() -> bool:
    return hasattr(os, "fork") and threading.current_thread() is threading.main_thread()


def interruptible(fn: Callable[..., T], *args) -> T:
    """``fn(*args)``, stoppable by Ctrl-C (and a :func:`deadline`) within milliseconds.

    One casadi call (an integration with sensitivities, a JIT-compiled right-hand side, a
    mapped batch) runs no Python signal handler while it lasts.  Inside an active
    :func:`sigint_guard` in the main thread the call therefore runs in a forked child process
    (a copy of this one: the same Function on the same input gives the same numbers) while
    this process waits on a pipe, where signals are handled at once; on ``KeyboardInterrupt``
    or :class:`WallTimeExceeded` the child is killed.  Elsewhere (no guard, another thread, no
    ``fork``) it is a plain call.

    ``fn``'s result must pickle (convert casadi DMs to numpy inside ``fn``); what it prints to
    ``sys.stdout`` is printed here; an exception it raises is raised here again (a
    RuntimeError keeps its message, so callers' ``except RuntimeError`` still apply).
    """
    if not _GUARDED or not _fork_available():
        return fn(*args)
    if interrupted():
        raise KeyboardInterrupt
    read_fd, write_fd = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: compute, send, and leave without running any exit handler
        code = 0
        try:
            os.close(read_fd)
            signal.signal(signal.SIGINT, signal.SIG_DFL)  # a Ctrl-C at the terminal ends it at once
            signal.setitimer(signal.ITIMER_REAL, 0)
            out = io.StringIO()
            sys.stdout = out
            try:
                reply = ("ok", fn(*args), out.getvalue())
            except BaseException as exc:  # noqa: BLE001 - sent to the parent, raised there
                reply = ("raise", _portable(exc), out.getvalue())
            data = pickle.dumps(reply, protocol=pickle.HIGHEST_PROTOCOL)
            with os.fdopen(write_fd, "wb") as pipe:
                pipe.write(data)
        except BaseException:  # noqa: BLE001 - nothing may escape a forked child
            code = 1
        finally:
            os._exit(code)
    os.close(write_fd)
    chunks, done = [], False
    try:
        with os.fdopen(read_fd, "rb") as pipe:
            while True:
                block = pipe.read1(1 << 20) if hasattr(pipe, "read1") else pipe.read(1 << 20)
                if not block:
                    break
                chunks.append(block)
        done = True
    finally:
        if not done:
            os.kill(pid, signal.SIGKILL)
        _reap(pid)
    if interrupted():  # a Ctrl-C that came while the child was being reaped
        raise KeyboardInterrupt
    if not chunks:
        raise RuntimeError("interruptible: the child process evaluating the call died without a result")
    kind, value, printed = pickle.loads(b"".join(chunks))
    if printed:
        sys.stdout.write(printed)
    if kind == "raise":
        raise value
    return value


def _portable(exc: BaseException) -> BaseException:
    """``exc`` if it pickles, else a RuntimeError with its text (casadi's errors are RuntimeErrors)."""
    try:
        pickle.loads(pickle.dumps(exc))
        return exc
    except Exception:  # noqa: BLE001
        return RuntimeError(f"{type(exc).__name__}: {exc}")


def _reap(pid: int) -> None:
    """Wait for the child ``pid`` (retrying if a signal interrupts the wait)."""
    while True:
        try:
            os.waitpid(pid, 0)
            return
        except ChildProcessError:
            return
        except BaseException:  # noqa: BLE001 - a repeated SIGINT: the child is dying, keep reaping
            continue
