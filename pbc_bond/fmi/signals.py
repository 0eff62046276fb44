"""Input tables for driving an FMU component in FMPy's Model-Exchange driver.

FMPy's ``simulate_fmu(F, input=table)`` (0.3.x) sets an FMU's continuous inputs when it
evaluates the event indicators (CVode's root function: once at the end of each integrator step,
and at the trial times of its root search) and at its communication points, not in the
right-hand side.  With a table interpolated linearly between samples, the right-hand side the
integrator sees is then a function of the history of those calls: the inputs jump, forward or
back in time, between the evaluations of one step, and a stiff part (the PBC's check-valve disk
on its seat) makes CVode's error test and Newton iteration fail (mxstep).  A table with repeated
time points is a step, which FMPy treats as an input event: it stops there, sets the value after
the step and restarts CVode.  :func:`held_input` writes the boundary so: each signal held at its
mean over each of equal intervals, with a step at every interval boundary, so that between two
of FMPy's restarts every input is a constant and the FMU's right-hand side a smooth function of
the states.
"""
from __future__ import annotations

from collections.abc import Mapping

import numpy as np

__all__ = ["held_input"]


def held_input(t: np.ndarray, signals: Mapping[str, np.ndarray], intervals: int) -> np.ndarray:
    """An FMPy input table (a structured array: ``time``, then one field per signal) holding each
    signal at its mean over each of ``intervals`` equal intervals of ``[t[0], t[-1]]``.

    Parameters
    ----------
    t : array
        Sample times of the signals (increasing).
    signals : mapping
        ``{input name: samples at t}`` (the FMU's input names, SI).
    intervals : int
        Number of hold intervals (at least 1).

    Returns
    -------
    numpy.ndarray
        ``2 * intervals`` rows: ``(t_k, mean_k), (t_{k+1}, mean_k)`` for each interval ``k``: a
        step at each interior boundary (two rows at one time), the mean of the linearly
        interpolated samples over the interval (exact trapezoid integral) in between.

    Examples
    --------
    >>> import numpy as np
    >>> table = held_input(np.array([0.0, 1.0, 2.0]), {"u": np.array([0.0, 2.0, 2.0])}, 2)
    >>> table["time"].tolist(), table["u"].tolist()
    ([0.0, 1.0, 1.0, 2.0], [1.0, 1.0, 2.0, 2.0])
    """
    t = np.asarray(t, float)
    if intervals < 1 or t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0):
        raise ValueError("held_input: needs increasing sample times (at least two) and intervals >= 1")
    edges = np.linspace(t[0], t[-1], intervals + 1)
    table = np.zeros(2 * intervals, dtype=[("time", float)] + [(str(k), float) for k in signals])
    table["time"][0::2], table["time"][1::2] = edges[:-1], edges[1:]
    for name, v in signals.items():
        v = np.asarray(v, float)
        integral = np.concatenate(([0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))))
        # the integral of the piecewise-linear signal is piecewise quadratic: evaluate it at the edges exactly
        k = np.clip(np.searchsorted(t, edges, side="right") - 1, 0, t.size - 2)
        h = edges - t[k]
        slope = (v[k + 1] - v[k]) / (t[k + 1] - t[k])
        at_edges = integral[k] + v[k] * h + 0.5 * slope * h * h
        mean = np.diff(at_edges) / np.diff(edges)
        table[name][0::2] = mean
        table[name][1::2] = mean
    return table
