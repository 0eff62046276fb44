"""Least squares for IPOPT from one forward-sensitivity run per point.

:class:`LeastSquaresOracle` caches ``(r, J)`` at the last point and serves ``f = r.r/2``,
``grad = J^T r`` and the Gauss-Newton Hessian ``J^T J`` to IPOPT as casadi Callbacks; a failed
integration is repeated once in other segments; each evaluation runs through
:func:`~pbc_bond.interrupt.interruptible` (a Ctrl-C stops it at once).  :class:`StopWhenStatisticallyConverged` is
IPOPT's iteration callback: progress reports and the statistical stopping rule.
"""
from __future__ import annotations

import math
import time
from typing import Callable, Sequence

import casadi as cs
import numpy as np

from ..interrupt import check_deadlines, interruptible, raise_if_interrupted
from .iteration import IterationCallback
from .statistics import gauss_newton_step_over_se


class LeastSquaresOracle:
    """``f = r.r/2``, ``grad = J^T r`` and ``H = J^T J`` from cached ``(r, J)`` evaluations.

    It also measures, at every ``(r, J)``, the Gauss-Newton step in standard errors
    (:meth:`step_over_se`), which :func:`~pbc_bond.fit.fit` uses as its statistical stopping rule.
    """

    def __init__(self, r_fun, rj_fun, sigma_known: bool = False, lo: np.ndarray | None = None,
                 hi: np.ndarray | None = None, fallback: Callable | None = None) -> None:
        self.r_fun, self.rj_fun = r_fun, rj_fun
        self.sigma_known = sigma_known
        self.lo, self.hi = lo, hi  # bounds in the same (scaled) coordinates as theta
        self._key = None
        self._r = self._J = None
        # fallback(): (r_fun, rj_fun) integrated in other segments, built on the first failure
        self._fallback, self._alt = fallback, None
        self.repeated: list[str] = []  # evaluations that failed and were repeated so
        #: expected wall time of an r (0) and an (r, J) (1) evaluation: the longest seen so far
        self.durations = {0: 0.0, 1: 0.0}

    def expect(self, r_seconds: float, n: int) -> None:
        """Prior durations from one residual evaluation: (r, J) costs ~ (1 + n) of them."""
        self.durations = {0: max(self.durations[0], r_seconds), 1: max(self.durations[1], (1 + n) * r_seconds)}

    def _call(self, which: int, th: np.ndarray):
        """``r_fun`` (0) or ``rj_fun`` (1) at ``th``; an integrator failure is repeated once with
        the fallback's segmentation (a different step sequence) before it is raised."""
        check_deadlines(self.durations[which])
        t0 = time.perf_counter()
        try:
            out = interruptible(_numeric, (self.r_fun, self.rj_fun)[which], th)
            self.durations[which] = max(self.durations[which], time.perf_counter() - t0)
            return out
        except RuntimeError as exc:
            raise_if_interrupted(exc)
            if self._fallback is None:
                raise
            if self._alt is None:
                self._alt = self._fallback()
            out = interruptible(_numeric, self._alt[which], th)  # raises if this fails too
            self.repeated.append(f"{('residuals', 'sensitivities')[which]} at theta/scale="
                                 f"{np.round(th, 6).tolist()}: {str(exc).splitlines()[-1][:120]}")
            return out

    def cached(self, th: np.ndarray) -> bool:
        """True if ``(r, J)`` at ``th`` is already known (no integration needed)."""
        return self._key is not None and self._J is not None and np.array_equal(th, self._key)

    def step_over_se(self, th: np.ndarray) -> float:
        """Largest ``|Gauss-Newton step|`` / standard error at ``th`` (inf if singular), over the
        parameters not held at a bound (see :func:`gauss_newton_step_over_se`)."""
        r, J = self.rj(th)
        return float(np.max(gauss_newton_step_over_se(J, r, th, self.lo, self.hi, self.sigma_known),
                            initial=0.0))

    def r(self, th: np.ndarray) -> np.ndarray:
        if self._key is not None and np.array_equal(th, self._key):
            return self._r
        return np.array(self._call(0, th)).ravel()

    def rj(self, th: np.ndarray):
        if not self.cached(th):
            r, J = self._call(1, th)
            self._key, self._r, self._J = th.copy(), np.array(r).ravel(), np.array(J)
        return self._r, self._J

    def callbacks(self, n: int) -> dict:
        """``{"f", "grad", "H"}``: casadi Callbacks of the scaled parameters (keep them alive
        as long as the solver that uses them)."""
        oracle = self
        grad = _Callback("ls_grad", n, (1, n), lambda th: (lambda rJ: (rJ[1].T @ rJ[0])[None, :])(oracle.rj(th)))
        hess = _Callback("ls_hess", n, (n, n), lambda th: (lambda rJ: rJ[1].T @ rJ[1])(oracle.rj(th)))
        f = _Callback("ls_f", n, (1, 1), lambda th: 0.5 * float(np.sum(oracle.r(th) ** 2)), jac=grad)
        return {"f": f, "grad": grad, "H": hess}


def _numeric(fn, th: np.ndarray):
    """``fn(th)`` with its outputs as numpy arrays (one array, or a tuple of them)."""
    out = fn(th)
    return tuple(np.array(o) for o in out) if isinstance(out, (list, tuple)) else np.array(out)


class _Callback(cs.Callback):
    """A casadi Callback of one dense ``n``-vector with one dense output (and its Jacobian)."""

    def __init__(self, name: str, n: int, shape: tuple[int, int], fn, jac=None):
        cs.Callback.__init__(self)
        self._n, self._shape, self._fn, self._jac = n, shape, fn, jac
        self.construct(name, {"enable_fd": False})

    def get_n_in(self):
        return 1

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return cs.Sparsity.dense(self._n, 1)

    def get_sparsity_out(self, i):
        return cs.Sparsity.dense(*self._shape)

    def eval(self, arg):
        return [self._fn(np.array(arg[0]).ravel())]

    def has_jacobian(self):
        return self._jac is not None

    def get_jacobian(self, name, inames, onames, opts):
        x = cs.MX.sym("x", self._n)
        out = cs.MX.sym("out", *self._shape)
        return cs.Function(name, [x, out], [self._jac(x)], inames, onames)


class StopWhenStatisticallyConverged(IterationCallback):
    """IPOPT iteration callback: request a stop when the oracle's GN step < ``limit`` SE, and
    report progress.  ``passthrough`` (a context-manager factory) restores the user's stdout
    around ``progress`` while IPOPT's log is being captured."""

    def __init__(self, oracle: LeastSquaresOracle, n: int, limit: float, progress=None,
                 names: Sequence[str] = (), scale: np.ndarray | None = None, passthrough=None) -> None:
        super().__init__(n)
        self.oracle, self.n, self.limit, self.fired = oracle, n, limit, False
        self.progress, self.names, self.scale, self.k = progress, list(names), scale, 0
        self.passthrough = passthrough
        self.error: BaseException | None = None
        self.construct("fit_stop", {})

    def eval(self, arg):
        try:
            return self._eval(arg)
        except BaseException as exc:  # casadi would turn this into a quiet stop: keep it for fit()
            self.error = exc
            return [1]

    def _eval(self, arg):
        x = np.array(arg[0]).ravel()
        ratio = self.oracle.step_over_se(x) if self.limit else math.inf
        if self.progress is not None:
            values = dict(zip(self.names, (x * self.scale).tolist()))
            obj = float(np.array(arg[1]).ravel()[0])
            if self.passthrough is not None:
                with self.passthrough():
                    self.progress(self.k, values, obj, ratio)
            else:
                self.progress(self.k, values, obj, ratio)
        self.k += 1
        if ratio < self.limit:
            self.fired = True
            return [1]
        return [0]
