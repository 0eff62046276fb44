"""Statistics of a least-squares fit: Gauss-Newton covariance, standard errors, Student-t
intervals, correlations, and the remaining Gauss-Newton step measured in standard errors.

Run-time dependencies are numpy and the standard library only: the Student-t and chi-square
quantiles are computed here (:func:`t_quantile`, the regularised incomplete beta function
inverted by bisection and Newton steps; :func:`chi2_quantile`, the regularised incomplete gamma
function inverted by bisection); the tests compare them with scipy.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from statistics import NormalDist

import numpy as np


@dataclass
class Covariance:
    """Gauss-Newton statistics at an estimate (all SI)."""

    std_error: np.ndarray
    ci95: np.ndarray  # (k, 2)
    correlation: np.ndarray
    dof: int
    sigma_scale: float


def covariance(J: np.ndarray, residuals: np.ndarray, estimate: np.ndarray, sigma_known: bool) -> Covariance:
    """Covariance ``(J^T J)^-1`` (scaled by ``RSS / dof`` unless ``sigma_known``), standard
    errors, Student-t 95 % intervals and correlations.

    Parameters
    ----------
    J : (n, k) array
        Jacobian of the weighted residuals with respect to the physical parameters.
    residuals : (n,) array
        Weighted residuals ``(model - data) / sigma`` at ``estimate``.
    """
    n, k = J.shape
    dof = n - k
    try:
        cov = np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        cov = np.full((k, k), np.inf)
    sigma_scale = 1.0
    if not sigma_known:
        sigma_scale = float(np.sum(residuals**2) / dof) if dof > 0 else math.inf
        cov = cov * sigma_scale
    se = np.sqrt(np.clip(np.diag(cov), 0, np.inf))
    tq = t_quantile(0.975, dof if not sigma_known else math.inf)
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    return Covariance(se, np.column_stack([estimate - tq * se, estimate + tq * se]), corr, dof, sigma_scale)


def gauss_newton_step_over_se(J: np.ndarray, r: np.ndarray, th: np.ndarray, lo: np.ndarray | None,
                              hi: np.ndarray | None, sigma_known: bool) -> np.ndarray:
    """``|Gauss-Newton step|`` / standard error per parameter; 0 for a parameter held at a bound.

    A parameter sits at a bound when it is within 1e-4 (relative to the bound's span) of it
    and its steepest-descent direction points out of the box; it is then fixed and the step is
    taken over the others, as a projected Gauss-Newton method would.
    """
    n, k = J.shape
    free = np.ones(k, bool)
    if lo is not None and hi is not None:
        g = J.T @ r  # gradient of r.r/2; descent is -g
        span = np.where(np.isfinite(hi - lo), hi - lo, 1.0)
        at_lo = (th - lo <= 1e-4 * span) & (g > 0)
        at_hi = (hi - th <= 1e-4 * span) & (g < 0)
        free = ~(at_lo | at_hi)
    out = np.zeros(k)
    if not np.any(free):
        return out
    Jf = J[:, free]
    try:
        step = np.linalg.solve(Jf.T @ Jf, Jf.T @ r)
        cov = np.linalg.inv(Jf.T @ Jf)
    except np.linalg.LinAlgError:
        out[free] = math.inf
        return out
    if not sigma_known:
        cov = cov * (float(r @ r) / (n - k) if n > k else math.inf)
    se = np.sqrt(np.clip(np.diag(cov), 0, np.inf))
    with np.errstate(divide="ignore", invalid="ignore"):
        out[free] = np.where(se > 0, np.abs(step) / se, np.inf)
    return out


# ---------------------------------------------------------------------------- Student t
def _betacf(a: float, b: float, x: float) -> float:
    """Continued fraction of the incomplete beta function (modified Lentz)."""
    tiny, eps = 1e-300, 1e-15
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c, d = 1.0, 1.0 - qab * x / qap
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 500):
        m2 = 2 * m
        for aa in (m * (b - m) * x / ((qam + m2) * (a + m2)),
                   -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))):
            d = 1.0 + aa * d
            d = 1.0 / (d if abs(d) > tiny else tiny)
            c = 1.0 + aa / c
            c = c if abs(c) > tiny else tiny
            h *= d * c
        if abs(d * c - 1.0) < eps:
            break
    return h


def betainc(a: float, b: float, x: float) -> float:
    """Regularised incomplete beta function ``I_x(a, b)`` for ``a, b > 0``, ``0 <= x <= 1``."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    ln_front = (math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x))
    if x < (a + 1.0) / (a + b + 2.0):
        return math.exp(ln_front) * _betacf(a, b, x) / a
    return 1.0 - math.exp(ln_front) * _betacf(b, a, 1.0 - x) / b


def t_cdf(t: float, dof: float) -> float:
    """Student-t distribution function with ``dof`` degrees of freedom."""
    tail = 0.5 * betainc(0.5 * dof, 0.5, dof / (dof + t * t))
    return 1.0 - tail if t > 0 else tail


def _t_pdf(t: float, dof: float) -> float:
    ln = (math.lgamma(0.5 * (dof + 1)) - math.lgamma(0.5 * dof) - 0.5 * math.log(dof * math.pi)
          - 0.5 * (dof + 1) * math.log1p(t * t / dof))
    return math.exp(ln)


def t_quantile(q: float, dof: float) -> float:
    """Student-t quantile: ``t`` with ``t_cdf(t, dof) = q``; the normal quantile for infinite
    ``dof``, ``inf`` for ``dof <= 0``.

    Bracketed Newton iteration on :func:`t_cdf` (a bisection step whenever Newton leaves the
    bracket), to ~1e-12 relative.
    """
    if not 0.0 < q < 1.0:
        raise ValueError(f"t_quantile: q must lie in (0, 1), not {q}")
    if not math.isfinite(dof):
        return NormalDist().inv_cdf(q)
    if dof <= 0:
        return math.inf
    if q < 0.5:
        return -t_quantile(1.0 - q, dof)
    if q == 0.5:
        return 0.0
    lo, hi = 0.0, 1.0
    while t_cdf(hi, dof) < q:
        lo, hi = hi, 2.0 * hi
        if hi > 1e300:
            return math.inf
    t = NormalDist().inv_cdf(q)
    t = t if lo < t < hi else 0.5 * (lo + hi)
    for _ in range(200):
        f = t_cdf(t, dof) - q
        if f > 0:
            hi = t
        else:
            lo = t
        pdf = _t_pdf(t, dof)
        t_new = t - f / pdf if pdf > 0 else 0.5 * (lo + hi)
        if not lo < t_new < hi:
            t_new = 0.5 * (lo + hi)
        if abs(t_new - t) <= 1e-13 * max(1.0, abs(t)) or hi - lo <= 1e-14 * max(1.0, hi):
            return t_new
        t = t_new
    return t


# ---------------------------------------------------------------------------- chi-square
def gammainc(a: float, x: float) -> float:
    """Regularised lower incomplete gamma function ``P(a, x)`` for ``a > 0``, ``x >= 0``
    (series below ``a + 1``, continued fraction above)."""
    if x <= 0.0:
        return 0.0
    ln_front = a * math.log(x) - x - math.lgamma(a)
    if x < a + 1.0:
        term = total = 1.0 / a
        ap = a
        for _ in range(10000):
            ap += 1.0
            term *= x / ap
            total += term
            if abs(term) < abs(total) * 1e-16:
                break
        return min(1.0, total * math.exp(ln_front))
    tiny = 1e-300
    b = x + 1.0 - a
    c, d = 1.0 / tiny, 1.0 / b
    h = d
    for i in range(1, 10000):
        an = -i * (i - a)
        b += 2.0
        d = an * d + b
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = b + an / c
        c = c if abs(c) > tiny else tiny
        h *= d * c
        if abs(d * c - 1.0) < 1e-16:
            break
    return max(0.0, 1.0 - math.exp(ln_front) * h)


def chi2_cdf(x: float, dof: float) -> float:
    """Chi-square distribution function with ``dof`` degrees of freedom."""
    return gammainc(0.5 * dof, 0.5 * x)


def chi2_quantile(q: float, dof: float) -> float:
    """Chi-square quantile: ``x`` with ``chi2_cdf(x, dof) = q`` (bisection to ~1e-12 relative)."""
    if not 0.0 < q < 1.0:
        raise ValueError(f"chi2_quantile: q must lie in (0, 1), not {q}")
    if not dof > 0:
        raise ValueError(f"chi2_quantile: dof must be positive, not {dof}")
    lo, hi = 0.0, max(1.0, dof)
    while chi2_cdf(hi, dof) < q:
        lo, hi = hi, 2.0 * hi
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if chi2_cdf(mid, dof) < q:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-12 * hi:
            break
    return 0.5 * (lo + hi)
