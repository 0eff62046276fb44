"""A derivative-free certificate for a local minimum where the gradient need not vanish.

IPOPT's optimality test is a KKT test: it needs the gradient to vanish at an interior optimum.
A design objective of a model with events is often not differentiable at its optimum: the
lossless PBC's efficiency over ``L2`` peaks at a kink (one-sided slopes +1240 and -348 %/m,
measured with steps of 0.1 mm at L2 = 34.87 mm), and IPOPT circles it until its iteration
budget runs out.  :func:`compass_search` polls the ``2 n`` coordinate neighbours of a point at a
step ``h``, moves to the best one that improves, and otherwise shrinks ``h``; when no neighbour
improves at the smallest step, the point is *compass stationary* at that mesh: for a locally
Lipschitz objective no better point lies along any coordinate direction within ``h`` (the
stationarity of a generalised pattern search, Torczon 1997; Audet & Dennis 2003).  The one-sided
slopes at the final mesh are kept, so that the certificate shows the kink it certifies.

The budget is counted in evaluations, never in wall time: the same point gives the same answer
on an idle or a busy machine.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Generator

import numpy as np


@dataclass
class CompassResult:
    """The outcome of :func:`compass_search` (coordinates in the unit box).

    Attributes
    ----------
    x, f : the best point and its objective.
    stationary : True if no coordinate neighbour improved at the smallest step ``mesh``.
    mesh : the last step polled.
    evaluations : objective evaluations spent.
    slopes : per coordinate, the one-sided slopes ``(f(x) - f(x - h e_i)) / h`` and
        ``(f(x + h e_i) - f(x)) / h`` at the final poll (None where the neighbour is outside
        the box or failed); in objective units per unit of the box.
    """

    x: np.ndarray
    f: float
    stationary: bool
    mesh: float
    evaluations: int
    slopes: list[tuple[float | None, float | None]] = field(default_factory=list)


def compass_steps(u0: np.ndarray, f0: float, step: float = 1e-2, min_step: float = 1e-4, shrink: float = 0.25,
                  max_evals: int = 60, noise: float = 0.0) -> Generator[list, list, CompassResult]:
    """Compass polls from ``u0`` in the lockstep protocol (:mod:`pbc_bond.fit.lockstep`).

    Each poll yields the ``2 n`` coordinate neighbours at the current step that lie in the unit
    box, is sent back their objective values (``inf`` or ``nan`` where one failed), and moves to
    the best neighbour that improves; otherwise the step shrinks.  Returns a
    :class:`CompassResult`.

    Parameters
    ----------
    u0, f0 : the start (in the unit box) and its objective.
    step, min_step : the first and the smallest poll step (fractions of the box).
    shrink : factor of the step after a poll without improvement.
    max_evals : the evaluation budget; the search stops at it, not stationary (a poll that
        would pass it is not started).
    noise : an improvement must exceed ``noise * max(|f|, 1e-300)`` to count (the objective's
        resolution, e.g. the integrator's relative tolerance).
    """
    x = np.clip(np.asarray(u0, float), 0.0, 1.0)
    fx = float(f0)
    h, evals = float(step), 0
    while True:
        moves = []
        for i in range(len(x)):
            for sign in (-1, 1):
                y = x.copy()
                y[i] = min(max(x[i] + sign * h, 0.0), 1.0)
                if y[i] != x[i]:
                    moves.append((i, sign, y))
        if evals + len(moves) > max_evals:
            return CompassResult(x, fx, False, h, evals)
        vals = list((yield [y for _, _, y in moves])) if moves else []
        evals += len(moves)
        polls = [(float(v) if math.isfinite(v) else math.inf, i, sign, y) for v, (i, sign, y) in zip(vals, moves)]
        better = [p for p in polls if p[0] < fx - noise * max(abs(fx), 1e-300)]
        if better:
            fx, _, _, x = min(better, key=lambda p: p[0])
            continue
        if h * shrink < min_step:
            return CompassResult(x, fx, True, h, evals, _slopes(polls, x, fx, h))
        h *= shrink


def compass_search(f: Callable[[np.ndarray], float], x0: np.ndarray, f0: float, **kw) -> CompassResult:
    """:func:`compass_steps` driven serially: ``f(u)`` for each polled point (same keywords)."""
    steps = compass_steps(x0, f0, **kw)
    try:
        points = next(steps)
        while True:
            points = steps.send([float(f(u)) for u in points])
    except StopIteration as done:
        return done.value


def _slopes(polls, x: np.ndarray, fx: float, h: float) -> list[tuple[float | None, float | None]]:
    out: list[list[float | None]] = [[None, None] for _ in x]
    for fy, i, sign, y in polls:
        if math.isfinite(fy):
            d = y[i] - x[i]
            out[i][0 if sign < 0 else 1] = (fy - fx) / d if sign > 0 else (fx - fy) / -d
    return [tuple(s) for s in out]
