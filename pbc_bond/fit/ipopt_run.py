"""Running IPOPT for a fit: options, the captured log, failures and the wall-time policy.

IPOPT writes its log through casadi to ``sys.stdout``; :class:`LogCapture` collects it while
the solver runs and gives the user's own output (a ``progress`` callback that prints) back its
stream through :meth:`LogCapture.passthrough`.  The wall-time budget of a fit
(:func:`~pbc_bond.interrupt.deadline`) covers set-up, IPOPT and the covariance run; IPOPT gets
what is left of it as ``max_wall_time`` so that it usually stops cleanly between iterations,
and the alarm aborts an iteration that would overrun.
"""
from __future__ import annotations

import io
import sys
import time
from contextlib import contextmanager, redirect_stdout
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from ..interrupt import Deadline, WallTimeExceeded, raise_if_interrupted
from .problem import solver_failure


def ipopt_options(max_iter: int, verbose: bool, ipopt: Mapping[str, object] | None,
                  wall: Deadline | None = None) -> dict:
    """IPOPT options of a fit.

    Residuals are in units of sigma and carry the integrator's noise (~rtol * p / dp), so
    near the optimum the gradient is noise and line searches stall: accept
    ("Solved_To_Acceptable_Level") once the objective stops changing (relative 1e-7 over 2
    iterations).  The remaining Newton step is reported against the standard error
    (``FitResult.newton_step_over_se``) so that an early stop cannot pass unnoticed.
    """
    opts = {"ipopt.max_iter": max_iter, "ipopt.tol": 1e-8, "ipopt.constr_viol_tol": 1e-5,
            "ipopt.acceptable_tol": 1e10, "ipopt.acceptable_constr_viol_tol": 1e-3,
            "ipopt.acceptable_obj_change_tol": 1e-7, "ipopt.acceptable_iter": 2,
            "ipopt.print_level": 5 if verbose else 4, "print_time": False}
    if wall is not None and np.isfinite(wall.seconds):
        opts["ipopt.max_wall_time"] = max(wall.remaining(), 1e-6)
    opts.update(ipopt or {})
    return opts


class LogCapture:
    """Collect what IPOPT (through casadi) prints to ``sys.stdout``; ``passthrough()`` restores
    the user's stdout for a block (their own prints from a callback)."""

    def __init__(self) -> None:
        self.buf = io.StringIO()
        self._user = None

    def __enter__(self) -> "LogCapture":
        self._user = sys.stdout
        self._ctx = redirect_stdout(self.buf)
        self._ctx.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        self._ctx.__exit__(*exc)

    @contextmanager
    def passthrough(self):
        if self._user is None:
            yield
            return
        ours = sys.stdout
        sys.stdout = self._user
        try:
            yield
        finally:
            sys.stdout = ours

    def text(self) -> str:
        return self.buf.getvalue()


@dataclass
class IpoptOutcome:
    """What one IPOPT run returned: ``x`` is None if it produced no point."""

    x: np.ndarray | None
    f: float
    status: str
    success: bool
    iterations: int
    wall_s: float
    log: str


def run_ipopt(solver, args: dict, capture: LogCapture, wall: Deadline) -> IpoptOutcome:
    """Run ``solver(**args)`` with its log captured.

    An integrator failure inside IPOPT is reported in the status (no point); a Ctrl-C raises
    ``KeyboardInterrupt``; an exhausted wall-time budget gives the status
    ``Maximum_WallTime_Exceeded`` (IPOPT's own word for it) and no point.
    """
    t0 = time.perf_counter()
    sol, failure = None, None
    try:
        with capture:
            try:
                sol = solver(**args)
            except RuntimeError as exc:  # integrator failure inside IPOPT
                raise_if_interrupted(exc)
                failure = solver_failure(exc)
    except WallTimeExceeded:
        failure = "wall"
    wall_s = time.perf_counter() - t0
    st = solver.stats()
    iters = int(st.get("iter_count", -1))
    if failure == "wall" or (wall.expired and sol is None):
        return IpoptOutcome(None, np.nan, f"Maximum_WallTime_Exceeded: the {wall.seconds:g} s budget ran out "
                            "inside an IPOPT iteration (no estimate: the start values are reported)",
                            False, iters, wall_s, capture.text())
    if failure is not None:
        return IpoptOutcome(None, np.nan, f"error: {failure} (no estimate: the start values are reported)",
                            False, iters, wall_s, capture.text())
    status, success = st.get("return_status", "unknown"), bool(st.get("success", False))
    if wall.expired and status != "Maximum_WallTime_Exceeded":  # the alarm cut an evaluation
        status, success = (f"Maximum_WallTime_Exceeded: the {wall.seconds:g} s budget ran out inside an IPOPT "
                           f"iteration (IPOPT then said {status}; its last point is reported)"), False
    return IpoptOutcome(np.array(sol["x"]).ravel(), float(sol["f"]), status, success, iters, wall_s, capture.text())
