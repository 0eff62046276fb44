"""Many derivative-free searches advanced together, their trial points evaluated as one batch.

A search is a generator in the protocol of :func:`pbc_bond.fit.multistart.simplex_steps`: it
yields a list of points of the unit cube, is sent back one score per point (an objective
value for a simplex, the residual vector for :func:`pbc_bond.fit.levenberg.levenberg_steps`),
and returns its result.  :func:`lockstep` primes every search, then repeats *rounds*: it collects
the pending points of all live searches, evaluates them with one call of ``evaluate`` (which
may spread the batch over worker processes or a dask cluster, and may cache), scores each
search's points with that search's own ``score``, and sends them back.  A search may declare
which of the model's outputs its score reads (``needs``); ``evaluate`` is then told, per
point, which outputs any search of the round reads, and may leave the others out.

The result is deterministic: each search's trajectory depends only on its own scores, and a
batch's values do not depend on how it was split across workers.  The number of rounds is
bounded by the searches' own evaluation budgets; wall time never changes what is computed,
only whether ``stop()`` ends the run early (then :class:`Stopped` is raised and nothing is
returned as a result).

:func:`halton` gives the space-filling starts.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Generator, Sequence

import numpy as np


class Stopped(RuntimeError):
    """A lockstep run ended by its ``stop()`` callback (a wall-time cap) before its searches finished."""


@dataclass
class Search:
    """One search: its generator and the score of a model output (``evaluate``'s row) for it
    (what the generator takes: a float, or the residual vector); ``needs``, the outputs the
    score reads (a mask over the output row; None: all)."""

    steps: Generator[list, list, Any]
    score: Callable[[np.ndarray], Any]
    needs: Sequence[bool] | None = None


def halton(n: int, d: int, seed: int = 0) -> np.ndarray:
    """``n`` points of a randomly shifted Halton sequence in ``[0, 1)^d`` (space-filling starts).

    The shift is drawn from ``numpy.random.default_rng(seed)``, so a seed fixes the points.
    """
    primes = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29][:d]
    if len(primes) < d:
        raise ValueError(f"halton: at most {len(primes)} dimensions, not {d}")
    shift = np.random.default_rng(seed).random(d)
    out = np.empty((n, d))
    for j, p in enumerate(primes):
        for i in range(n):
            f, r, k = 1.0, 0.0, i + 1
            while k:
                f /= p
                r += f * (k % p)
                k //= p
            out[i, j] = r
    return (out + shift) % 1.0


def lockstep(searches: Sequence[Search], evaluate: Callable[[np.ndarray], np.ndarray],
             on_round: Callable[[int, int], None] | None = None,
             stop: Callable[[], bool] | None = None) -> list:
    """Run ``searches`` to completion together; their results in order.

    Parameters
    ----------
    searches : sequence of Search
    evaluate : callable
        ``evaluate(U)`` with ``U`` of shape ``(n, d)`` (unit-cube points) returns the model
        outputs, one row per point; each search scores its own rows.  If any search declares
        ``needs``, it is called as ``evaluate(U, need)`` with ``need`` (n, outputs) the outputs
        each point's search reads (all for a search without ``needs``); outputs left out may
        be NaN.
    on_round : callable, optional
        ``on_round(round, live)`` after each round (a checkpoint, a progress line).
    stop : callable, optional
        Checked before each round; True raises :class:`Stopped`.
    """
    results: list = [None] * len(searches)
    pending: dict[int, list] = {}
    for i, s in enumerate(searches):
        try:
            pending[i] = next(s.steps)
        except StopIteration as done:
            results[i] = done.value
    k = 0
    while pending:
        if stop is not None and stop():
            raise Stopped(f"stopped after {k} rounds with {len(pending)} searches unfinished")
        order = sorted(pending)
        U = np.array([u for i in order for u in pending[i]], float)
        if any(searches[i].needs is not None for i in order):
            width = len(next(searches[i].needs for i in order if searches[i].needs is not None))
            need = np.array([np.ones(width, bool) if searches[i].needs is None else np.asarray(searches[i].needs, bool)
                             for i in order for _ in pending[i]]).reshape(len(U), width)
            Y = evaluate(U, need)
        else:
            Y = evaluate(U)
        at = 0
        for i in order:
            m = len(pending[i])
            vals = [searches[i].score(y) for y in Y[at:at + m]]
            at += m
            try:
                pending[i] = searches[i].steps.send(vals)
            except StopIteration as done:
                results[i] = done.value
                del pending[i]
        k += 1
        if on_round is not None:
            on_round(k, len(pending))
    return results
