"""The outcome of a fit."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import SolverError
from .statistics import Covariance


@dataclass
class FitResult:
    """Outcome of :func:`~pbc_bond.fit.fit`; all values SI.

    ``success`` means the optimiser converged *and* the diagnostics
    (:mod:`pbc_bond.fit.diagnostics`: chi^2, weights, residual autocorrelation, bounds, Fisher
    condition) pass; ``status`` names what failed and ``warnings`` holds one line per failed
    check.  ``std_error``, ``ci95`` and ``correlation`` are None when the fit did not converge or
    never ran (``statistics_note`` says why): they would describe no estimate.  A converged fit
    whose diagnostics fail keeps them, to be read with its ``warnings``.
    """

    names: list[str]
    estimate: np.ndarray
    start: np.ndarray
    success: bool
    status: str
    iterations: int
    wall_s: float
    objective: float
    residuals: np.ndarray  # weighted, at the estimate
    model_values: np.ndarray
    data: np.ndarray
    std_error: np.ndarray | None = None
    ci95: np.ndarray | None = None
    correlation: np.ndarray | None = None
    dof: int = 0
    sigma_scale: float = 1.0
    log: str = ""
    method: str = "single_shooting"
    #: ``|Gauss-Newton step|`` / standard error at the estimate: << 1 means converged to within noise
    newton_step_over_se: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: why there are no statistics (None when there are)
    statistics_note: str | None = "the fit did not run"
    #: multistart: every distinct local optimum found, best first (LocalOptimum)
    local_optima: list = field(default_factory=list)
    #: multistart: the objective at each screened start (the user's start first)
    starts_objective: np.ndarray | None = None
    #: the checks of a converged estimate (:class:`~pbc_bond.fit.diagnostics.Diagnostics`), or None
    diagnostics: object | None = None
    #: one line per failed diagnostic (also for the non-fatal ones)
    warnings: list = field(default_factory=list)
    #: the optimiser converged (whatever the diagnostics say); defaults to ``success``
    converged: bool | None = None

    def __post_init__(self) -> None:
        if self.converged is None:
            self.converged = bool(self.success)

    def set_statistics(self, cov: Covariance | None, note: str | None = None) -> None:
        """Attach the covariance statistics, or clear them with the reason."""
        if cov is None:
            self.std_error = self.ci95 = self.correlation = None
            self.statistics_note = note or "no statistics"
            return
        self.std_error, self.ci95, self.correlation = cov.std_error, cov.ci95, cov.correlation
        self.dof, self.sigma_scale, self.statistics_note = cov.dof, cov.sigma_scale, None

    def require_success(self) -> "FitResult":
        if not self.success:
            what = "failed its diagnostics" if self.diagnostics is not None else "did not converge"
            raise SolverError(f"fit {what}: status '{self.status}' after {self.iterations} "
                              f"iterations (last point {dict(zip(self.names, self.estimate))}); see .log")
        return self

    def as_dict(self) -> dict:
        tolist = lambda a: None if a is None else np.asarray(a).tolist()
        return {"names": self.names, "estimate": self.estimate.tolist(), "std_error": tolist(self.std_error),
                "ci95": tolist(self.ci95), "correlation": tolist(self.correlation), "status": self.status,
                "success": self.success, "iterations": self.iterations, "wall_s": self.wall_s,
                "objective": self.objective, "dof": self.dof, "method": self.method,
                "statistics_note": self.statistics_note, "warnings": list(self.warnings),
                "diagnostics": None if self.diagnostics is None else self.diagnostics.as_dict(),
                "local_optima": [o.as_dict() for o in self.local_optima]}
