"""What a user can act on when the integrator fails: when, which states, which elements.

:func:`failure_message` turns a SUNDIALS failure on one output interval into a message that
names the time it failed (located by re-integrating the interval in shorter pieces from the
last good state), the states and algebraic unknowns that were running away there, the
elements they belong to and, when one of those elements sits on the node of a switch that has
no capacitance, the remedy: a small switch-node capacitance
(:class:`~pbc_bond.components.electrical.Circuit` ``switch_capacitance=``).
"""
from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from .errors import SolverError

#: re-integrate the failing interval in this many pieces, twice (resolution 1/PIECES^2)
PIECES = 16
#: how many of the fastest-moving unknowns the message names
SHOWN = 3

Step = Callable[[np.ndarray, float, float], np.ndarray]


def failure_message(model, interval: tuple[float, float], x_good: np.ndarray, error_text: str,
                    step: Step | None = None) -> str:
    """The message of a solver failure on ``interval`` that started from ``x_good``.

    Parameters
    ----------
    model : pbc_bond.simulate.Model
        The compiled model (``dae.x_names``, ``graph``, ``solver``).
    interval : (float, float)
        The output interval ``(t0, t1)`` on which the solver failed (s).
    x_good : ndarray
        The state at ``t0``.
    error_text : str
        The casadi/SUNDIALS error text.
    step : callable, optional
        ``step(x, ta, tb) -> x(tb)`` integrating from ``x`` at ``ta`` (raises RuntimeError or
        SolverError on failure); with it the failure time is located within ``(t1 - t0)/PIECES^2`` and the
        running-away states are named.
    """
    t0, t1 = interval
    head = f"{model.solver} failed between t={t0:.6g} s and t={t1:.6g} s"
    said = f"Solver said: {error_text.strip().splitlines()[-1][:300] if error_text.strip() else '?'}"
    if step is None:
        return f"{head}; state at t={t0:.6g}: {_state_text(model.dae.x_names, x_good)}. {said}"
    where = _locate(step, x_good, t0, t1)
    if where is None:
        return (f"{head} but not when re-integrated in {PIECES} pieces from the state at t={t0:.6g} "
                f"({_state_text(model.dae.x_names, x_good)}): a tolerance-sensitive failure. {said}")
    (ta, xa), (tb, xb), t_fail = where
    names = _runaway(model.dae.x_names, xa, xb, ta, tb) + list(model.dae.z_names[:SHOWN])
    elements = _owners(model.graph, names)
    msg = (f"{head}: it fails between t={tb:.6g} s and t={t_fail:.6g} s; state at t={tb:.6g}: "
           f"{_state_text(model.dae.x_names, xb)}; fastest-moving states and algebraic unknowns: "
           f"{', '.join(names)} (element{'s' if len(elements) > 1 else ''} "
           f"{', '.join(repr(e) for e in elements)}). {said}")
    hint = switch_node_hint(model.graph, elements)
    return f"{msg} {hint}" if hint else msg


def _state_text(names: Sequence[str], x: np.ndarray) -> str:
    return ", ".join(f"{n}={v:.6g}" for n, v in zip(names, x))


def _locate(step: Step, x: np.ndarray, t0: float, t1: float):
    """``(prev, good)``: the start ``(t, x)`` of the piece that fails and the point one piece
    before it, refined once; None if no piece fails (a failure that depends on the restart)."""
    good = prev = (t0, x)
    found = False
    for _ in range(2):
        ta_, tb_ = good[0], t1
        grid = np.linspace(ta_, tb_, PIECES + 1)
        x = good[1]
        for ta, tb in zip(grid[:-1], grid[1:]):
            try:
                x_next = step(x, ta, tb)
            except (RuntimeError, SolverError):
                t1, found = tb, True
                break
            prev, good, x = (ta, x), (tb, x_next), x_next
        else:
            break
    return (prev, good, t1) if found else None


def _runaway(names: Sequence[str], xa: np.ndarray, xb: np.ndarray, ta: float, tb: float) -> list[str]:
    """The states whose relative change over the last good piece is largest (none if the
    first piece failed)."""
    score = np.abs(xb - xa) / (np.abs(xa) + np.abs(xb) + 1e-300)
    order = np.argsort(-score)[:SHOWN]
    return [names[i] for i in order if score[i] > 0 and tb > ta]


def _owners(graph, names: Sequence[str]) -> list[str]:
    """The elements the states belong to (``"L.p"`` -> ``"L"``; a bond's unknown ``"a.p>b.p.f"``
    -> the non-junction end), in order, without repeats."""
    out: list[str] = []
    for n in names:
        if ">" in n:
            ends = [e.partition(".")[0] for e in n.rpartition(".")[0].split(">")]
            ends = [e for e in ends if e in graph.elements and graph.elements[e].kind not in ("0", "1")]
            out.extend(e for e in ends if e not in out)
            continue
        el = n.rpartition(".")[0]
        while el and el not in graph.elements:
            el = el.rpartition(".")[0]
        if el and el not in out:
            out.append(el)
    return out


def _neighbourhood(graph, name: str, hops: int = 3) -> set[str]:
    """Elements reached from ``name`` through at most ``hops`` junctions (its nodes' elements)."""
    adj: dict[str, set[str]] = {}
    for b in graph.bonds:
        adj.setdefault(b.tail.element, set()).add(b.head.element)
        adj.setdefault(b.head.element, set()).add(b.tail.element)
    seen, frontier = {name}, {name}
    for _ in range(hops):
        nxt = set()
        for el in frontier:
            for nb in adj.get(el, ()):
                if nb not in seen:
                    seen.add(nb)
                    if graph.elements[nb].kind in ("0", "1"):
                        nxt.add(nb)
        frontier = nxt
    return seen - {name}


def _is_switch(element) -> bool:
    return element.switching or element.max_step_hint is not None


def switch_node_hint(graph, elements: Sequence[str]) -> str:
    """The remedy when a failing element sits on the node of a switch without capacitance, else ''."""
    for sw_name, sw in graph.elements.items():
        if not sw.switching:  # an electrical switch (a switched valve has no node capacitance remedy)
            continue
        near = _neighbourhood(graph, sw_name)
        if not (set(elements) & (near | {sw_name})):
            continue
        if any(graph.elements[n].kind == "C" for n in near):
            continue
        return (f"Switch '{sw_name}' switches a node with no capacitance: its voltage is an algebraic "
                f"unknown scaled by 1/g_off when it opens. Give the node a small capacitance (the "
                f"switch's output capacitance, e.g. 10 nF): Circuit(..., switch_capacitance=10e-9), or "
                f"add a Capacitor across '{sw_name}'.")
    return ""
