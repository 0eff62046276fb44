"""Checks of a converged least-squares fit that decide whether it counts as a success.

IPOPT converging says the objective is stationary, not that the estimate and its interval mean
anything.  :func:`diagnose` runs five checks on the weighted residuals ``r = (model - data) /
sigma`` and their Jacobian at the estimate:

``chi2``
    With ``sigma_known`` the sum ``chi^2 = r.r`` follows a chi-square law with ``dof = n - k``
    degrees of freedom.  Above its 99.9 % quantile the model or the sigmas are wrong (fails);
    below its 0.1 % quantile the sigmas are larger than the misfit (a warning only: the
    intervals are then conservative).  Without ``sigma_known`` the scale is estimated from the
    residuals and chi^2 tests nothing.
``weights``
    Per measured quantity (a series, or one output's scalar values over the experiments) the
    effective number of observations of the weights ``w = 1/sigma^2``, ``n_eff = (sum w)^2 /
    sum w^2`` (Kish).  ``n_eff < n / 10`` fails: a few points carry the whole objective.  The
    usual cause is ``Measurement(..., relative=True)`` on a signal that passes near zero,
    where ``sigma = rel * |value|`` goes to zero and its weight to infinity.
``autocorrelation``
    Per series of at least :data:`MIN_SERIES` samples, the lag-1 autocorrelation ``rho_1 =
    sum r_i r_(i+1) / sum r_i^2`` of the weighted residuals (Durbin-Watson ``~ 2 (1 -
    rho_1)``).  White residuals give ``rho_1 ~ N(0, 1/n)``; ``rho_1 > 3.09 / sqrt(n)`` (one-
    sided 0.1 %) fails: the residuals are a systematic misfit, not noise.  Skipped when
    ``sigma_known`` and chi^2 is below its expected range (a misfit within the noise).
``bounds``
    An estimate within 1e-4 of its bounds' span from a bound: the optimum is the bound, not a
    stationary point of the data, and its interval describes nothing.
``fisher``
    The condition number of the Fisher matrix ``J^T J`` after scaling to unit diagonal (the
    correlation form, independent of the parameters' units) above :data:`MAX_CONDITION`: some
    combination of the parameters is not determined by the data.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from .statistics import chi2_quantile

#: chi^2 outside [q(ALPHA), q(1 - ALPHA)] is outside its expected range
ALPHA = 1e-3
#: the weights' effective number of observations must be at least this fraction of n
MIN_EFFECTIVE_FRACTION = 0.1
#: series shorter than this are not tested for autocorrelation
MIN_SERIES = 10
#: one-sided normal quantile (1 - ALPHA) for the lag-1 autocorrelation
Z_AUTOCORRELATION = 3.090232306167813
#: largest acceptable condition number of the unit-diagonal Fisher matrix
MAX_CONDITION = 1e8
#: an estimate this close to a bound (fraction of the span) is on it
BOUND_TOL = 1e-4


@dataclass
class Check:
    """One diagnostic: its name, the value found, whether it passed, and what it means."""

    name: str
    passed: bool
    message: str
    value: float = math.nan
    #: False for a check whose failure is a warning only (chi^2 below its range)
    fatal: bool = True

    def as_dict(self) -> dict:
        v = self.value if math.isfinite(self.value) else None
        return {"name": self.name, "passed": self.passed, "fatal": self.fatal, "value": v, "message": self.message}


@dataclass
class Diagnostics:
    """The checks of one fit; :attr:`passed` decides (with convergence) ``FitResult.success``."""

    checks: list[Check] = field(default_factory=list)

    @property
    def failed(self) -> list[Check]:
        return [c for c in self.checks if not c.passed and c.fatal]

    @property
    def passed(self) -> bool:
        return not self.failed

    @property
    def warnings(self) -> list[str]:
        """One line per failed check (fatal or not)."""
        return [f"{c.name}: {c.message}" for c in self.checks if not c.passed]

    def summary(self) -> str:
        """``"diagnostics failed: weights (...); bounds (...)"``, or "" when all pass."""
        if self.passed:
            return ""
        return "diagnostics failed: " + "; ".join(f"{c.name} ({c.message})" for c in self.failed)

    def as_dict(self) -> dict:
        return {c.name: c.as_dict() for c in self.checks}


@dataclass
class Segment:
    """The residuals of one measurement: ``slice(start, stop)`` of the residual vector."""

    label: str
    output: str
    start: int
    stop: int
    series: bool
    relative: bool


def segments(experiments: Sequence) -> list[Segment]:
    """The residual vector's layout: one Segment per measurement, in the fit's order."""
    out, i = [], 0
    for e in experiments:
        for m in e.measurements:
            n = m.data().size
            out.append(Segment(f"'{m.output}' of experiment '{e.name}'", m.output, i, i + n, m.reduce == "series",
                               bool(m.relative)))
            i += n
    return out


def diagnose(residuals: np.ndarray, J: np.ndarray, sigma: np.ndarray, segs: Sequence[Segment],
             estimate: np.ndarray, lo: np.ndarray, hi: np.ndarray, names: Sequence[str],
             sigma_known: bool) -> Diagnostics:
    """Run the five checks (module docstring) at a converged estimate.

    Parameters
    ----------
    residuals : (n,) array
        Weighted residuals ``(model - data) / sigma``.
    J : (n, k) array
        Their Jacobian (any parameter scaling: the checks are scale-free).
    sigma : (n,) array
        The sigmas the residuals were divided by (SI).
    segs : sequence of Segment
        The residual vector's layout (:func:`segments`).
    """
    r = np.asarray(residuals, float)
    n, k = J.shape
    checks = [_chi2(r, n - k, sigma_known)]
    checks.append(_weights(np.asarray(sigma, float), segs))
    below_noise = sigma_known and not checks[0].passed and checks[0].value < 1.0
    checks.append(_autocorrelation(r, segs, skip=below_noise))
    checks.append(_bounds(estimate, lo, hi, names))
    checks.append(_fisher(J, names))
    return Diagnostics(checks)


def _chi2(r: np.ndarray, dof: int, sigma_known: bool) -> Check:
    chi2 = float(r @ r)
    if dof <= 0:
        return Check("chi2", True, f"chi^2 = {chi2:.4g} with no degrees of freedom: not tested", math.nan)
    red = chi2 / dof
    if not sigma_known:
        return Check("chi2", True, f"reduced chi^2 = {red:.4g} (dof {dof}); not tested: the sigmas are weights "
                                   "and their scale is estimated (sigma_known=False)", red)
    lo, hi = chi2_quantile(ALPHA, dof) / dof, chi2_quantile(1 - ALPHA, dof) / dof
    text = f"reduced chi^2 = {red:.4g} for {dof} degrees of freedom, expected {lo:.3g} .. {hi:.3g}"
    if red > hi:
        return Check("chi2", False, text + ": the model or the sigmas do not describe the data", red)
    if red < lo:
        return Check("chi2", False, text + ": the sigmas exceed the misfit (intervals conservative)", red,
                     fatal=False)
    return Check("chi2", True, text, red)


def _weights(sigma: np.ndarray, segs: Sequence[Segment]) -> Check:
    groups: dict[str, list[Segment]] = {}
    for s in segs:  # a series alone; scalar values grouped by output over the experiments
        groups.setdefault(s.label if s.series else f"'{s.output}' (scalar, over the experiments)", []).append(s)
    worst, worst_label, worst_rel, worst_n = math.inf, "", False, 0
    for label, ss in groups.items():
        w = np.concatenate([1.0 / sigma[s.start:s.stop] ** 2 for s in ss])
        if w.size < 2:
            continue
        frac = float(w.sum() ** 2 / (w @ w)) / w.size
        if frac < worst:
            worst, worst_label, worst_rel, worst_n = frac, label, any(s.relative for s in ss), w.size
    if not math.isfinite(worst):
        return Check("weights", True, "no measurement with more than one value", math.nan)
    text = (f"the weights 1/sigma^2 of {worst_label} make its {worst_n} values count as "
            f"{worst * worst_n:.3g} ({100 * worst:.3g} %)")
    if worst < MIN_EFFECTIVE_FRACTION:
        why = (" (relative sigma on values near zero: give an absolute sigma)" if worst_rel
               else " (a few sigmas much smaller than the rest)")
        return Check("weights", False, text + why, worst)
    return Check("weights", True, text, worst)


def _autocorrelation(r: np.ndarray, segs: Sequence[Segment], skip: bool) -> Check:
    series = [s for s in segs if s.series and s.stop - s.start >= MIN_SERIES]
    if not series:
        return Check("autocorrelation", True, f"no series of {MIN_SERIES} or more samples: not tested")
    if skip:
        return Check("autocorrelation", True, "not tested: the misfit is below the noise (chi^2 below its range)")
    worst, worst_seg, worst_limit = -math.inf, series[0], 0.0
    for s in series:
        x = r[s.start:s.stop]
        ss = float(x @ x)
        rho = float(x[:-1] @ x[1:]) / ss if ss > 0 else 0.0
        limit = Z_AUTOCORRELATION / math.sqrt(x.size)
        if rho - limit > worst - worst_limit:
            worst, worst_seg, worst_limit = rho, s, limit
    text = (f"lag-1 autocorrelation of the residuals of {worst_seg.label} is {worst:.3g} "
            f"(Durbin-Watson ~{2 * (1 - worst):.3g}; white noise < {worst_limit:.3g})")
    if worst > worst_limit:
        return Check("autocorrelation", False, text + ": a systematic misfit", worst)
    return Check("autocorrelation", True, text, worst)


def _bounds(est: np.ndarray, lo: np.ndarray, hi: np.ndarray, names: Sequence[str]) -> Check:
    on = [n for n, e, a, b in zip(names, est, lo, hi)
          if math.isfinite(b - a) and min(e - a, b - e) <= BOUND_TOL * (b - a)]
    if on:
        return Check("bounds", False, f"at a bound: {', '.join(on)}; its interval is not meaningful "
                                      "(widen the bounds or fix the parameter)", float(len(on)))
    return Check("bounds", True, "no estimate on a bound", 0.0)


def _fisher(J: np.ndarray, names: Sequence[str]) -> Check:
    F = J.T @ J
    d = np.sqrt(np.clip(np.diag(F), 0.0, np.inf))
    if np.any(~(d > 0)) or not np.all(np.isfinite(F)):
        zero = [n for n, x in zip(names, d) if not x > 0]
        return Check("fisher", False, f"the data do not depend on {', '.join(zero) or 'the parameters'}", math.inf)
    cond = float(np.linalg.cond(F / np.outer(d, d)))
    text = f"condition number of the (unit-diagonal) Fisher matrix {cond:.3g}"
    if not cond <= MAX_CONDITION:
        return Check("fisher", False, text + f" > {MAX_CONDITION:.0e}: a combination of the parameters "
                                             "is not determined by the data", cond)
    return Check("fisher", True, text, cond)
