"""Control signals of any domain: clocks that drive switches and switched valves.

A signal is a modulus ``v -> SX`` (a function of the graph look-up, here of time ``v("t")``)
and carries ``max_step``, the integrator step it needs so that no pulse is stepped over
(:func:`pbc_bond.simulate.simulate` honours it).
"""
from __future__ import annotations

import casadi as cs

from pbc_bond.element import Modulus
from pbc_bond.smooth import smooth_step


def pwm(period: float, duty: float, edge: float, delay: float = 0.0) -> Modulus:
    """A clock ``s(t)`` in [0, 1]: on for ``duty * period`` from ``delay`` on, every period.

    Parameters
    ----------
    period, duty : float
        Switching period (s) and on-fraction.
    edge : float
        Rise/fall time (s) of the tanh edges; the signal is C-infinity within a period and its
        jump at the period boundary (mid-off, where ``s ~ exp(-off/edge)``) is negligible.
    delay : float
        Start of the first on-interval (s).

    Returns
    -------
    callable
        ``v -> SX`` modulus (uses ``v("t")``), for :class:`Switch` ``control=``.
    """
    if not 0.0 < duty < 1.0:
        raise ValueError(f"pwm duty must be in (0, 1), got {duty}")
    if not 0.0 < edge < 0.1 * min(duty, 1 - duty) * period:
        raise ValueError(f"pwm edge {edge} s must be positive and well below the on/off times")

    def s(v):
        x = (v("t") - delay) / period - duty / 2 + 0.5  # centre of on-interval at phase 0.5
        u = x - cs.floor(x) - 0.5                         # distance (periods) from the centre
        half = duty / 2
        dist = cs.sqrt(u**2 + (1e-3 * half) ** 2)
        return smooth_step((half - dist) * period, edge)

    # a step longer than the on- or off-time could jump over a whole pulse unnoticed
    s.max_step = min(duty, 1 - duty) * period / 4
    return s
