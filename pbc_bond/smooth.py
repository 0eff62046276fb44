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

    Behaves as sign(x) sqrt(|x|) for |x| >> delta and linearly (slope 1/sqrt(delta)) near 0,
    as Modelica.Fluid.Utilities.regRoot does.  Odd, C-infinity.
    """
    return x / (x**2 + delta**2) ** 0.25


def ramp_contact(pen, width):
    """Smooth penetration: tends to ``pen`` when ``pen >> width`` and to 0 when ``pen << -width``.

    Uses a softplus, whose value at ``pen << -width`` is exponentially small (not a constant
    offset, unlike :func:`smooth_pos`), so an open contact exerts no spurious force.
    """
    return width * cs.log1p(cs.exp(pen / width))
