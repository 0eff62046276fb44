"""Smooth replacements for non-smooth laws, with exact derivatives everywhere.

All functions are casadi-expression functions (they also work on floats).  None of them
zeroes a derivative: each is C1 or better, so Newton iterations and sensitivities see
the true local slope.
"""
from __future__ import annotations

import casadi as cs


def smooth_max(a, b, width):
    """C-infinity max: ``0.5 (a + b + sqrt((a-b)^2 + width^2))``; error <= width/2."""
    return 0.5 * (a + b + cs.sqrt((a - b) ** 2 + width**2))


def smooth_min(a, b, width):
    """C-infinity min, mirror of :func:`smooth_max`."""
    return 0.5 * (a + b - cs.sqrt((a - b) ** 2 + width**2))


def smooth_pos(x, width):
    """Smooth positive part max(x, 0); equals ~width/2 at 0, tends to 0 for x << -width."""
    return smooth_max(x, 0.0, width)


def smooth_step(x, width):
    """C-infinity step 0 -> 1 around x = 0 with transition width ``width`` (tanh)."""
    return 0.5 * (1.0 + cs.tanh(x / width))


def smooth_clamp01(x, width):
    """Smooth clamp of x to [0, 1]."""
    return smooth_min(smooth_max(x, 0.0, width), 1.0, width)


def reg_root(x, delta):
    """Regularised signed square root ``x / (x^2 + delta^2)^(1/4)``.

    Behaves as ``sign(x) sqrt(abs(x))`` for ``abs(x) >> delta`` and linearly (slope 1/sqrt(delta)) near 0,
    as Modelica.Fluid.Utilities.regRoot does.  Odd, C-infinity.
    """
    return x / (x**2 + delta**2) ** 0.25


def ramp(x, width):
    """C1 ramp: exactly 0 for x <= 0, ``x^2/(2 width)`` on [0, width], ``x - width/2`` beyond.

    Exact zero off contact (no spurious force at a distance), continuous slope, exact
    piecewise derivatives.  Its slope is :func:`ramp_slope`, its integral :func:`ramp_integral`.
    """
    return cs.if_else(x <= 0, 0, cs.if_else(x < width, x**2 / (2 * width), x - width / 2))


def ramp_slope(x, width):
    """Derivative of :func:`ramp`: 0, ``x/width``, 1 (continuous)."""
    return cs.if_else(x <= 0, 0, cs.if_else(x < width, x / width, 1))


def ramp_integral(x, width):
    """Integral of :func:`ramp` from 0 (the energy of a ramp spring of unit stiffness)."""
    return cs.if_else(x <= 0, 0, cs.if_else(x < width, x**3 / (6 * width),
                                            x**2 / 2 - width * x / 2 + width**2 / 6))


def clamp01(x, width):
    """C1 clamp of x to [0, 1]: exactly 0 below 0 and exactly 1 above 1 (``ramp(x) - ramp(x-1)``)."""
    return ramp(x, width) - ramp(x - 1, width)
