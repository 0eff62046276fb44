"""The state-space averaged model of a switched graph.

Every clocked switch (an element whose :meth:`~pbc_bond.element.Element.averaged_phases`
gives its clock's duty ``d`` and its closed and open copies) is held closed in one copy of the
graph and open in another; both copies compile to DAEs ``x' = f_on(x, z_on)``,
``x' = f_off(x, z_off)`` on the same states, and the averaged model is their duty-weighted
combination (state-space averaging, valid in continuous conduction and well below the
switching frequency)::

    x' = d f_on(x, z_on) + (1 - d) f_off(x, z_off),   0 = g_on(x, z_on),   0 = g_off(x, z_off)
    y  = d h_on + (1 - d) h_off

The rest of the graph keeps its own laws in each phase: a diode conducts or blocks in each
phase because the circuit makes it do so.

States much faster than the period (a switch node's output capacitance, ``tau ~ 1e-10 s``
against ``T = 2e-5 s``) do not average: within each phase they sit at their quasi-static value,
which differs between the phases.  They become an algebraic unknown of each phase
(``0 = f_on,i``, ``0 = f_off,i``), the singular-perturbation limit.  Which states are fast is
given (``quasi_static=``) or found: a state whose own rate ``|df_i/dx_i|`` in either phase,
at the model's initial state, exceeds ``fast / T``.
"""
from __future__ import annotations

import copy
from typing import Sequence

import casadi as cs
import numpy as np

from .errors import BondGraphError, ParameterError
from .graph import BondGraph
from .linear import System, model_system


def _with_elements(graph: BondGraph, replace: dict) -> BondGraph:
    """A copy of ``graph`` (bonds shared, not to be edited) with some elements replaced."""
    g = copy.copy(graph)
    g.elements = {n: replace.get(n, el) for n, el in graph.elements.items()}
    g._derived = {}
    g.meta = dict(graph.meta)
    return g


def switches(graph: BondGraph) -> dict[str, tuple]:
    """``{element: (duty, period, closed, open)}`` of the graph's clocked switches."""
    out = {}
    for n, el in graph.elements.items():
        ph = el.averaged_phases()
        if ph is not None:
            out[n] = ph
    return out


class AveragedModel:
    """The averaged model of a switched graph (module docstring); linearise it with
    :func:`pbc_bond.linearise`, find its equilibrium with :func:`pbc_bond.linear.equilibrium`.

    Attributes
    ----------
    graph : BondGraph
        The switched graph it averages.
    switches : list of str
    duty : str
        The parameter that weights the phases (the clocks' graph parameter, or ``"duty"``
        added when the clocks carry a number).
    quasi_static : list of str
        The states held at their per-phase quasi-static values.
    period : float or None
        The clocks' period (s), when they declare one and the same.
    """

    def __init__(self, graph: BondGraph, quasi_static: Sequence[str] | None = None, fast: float = 100.0) -> None:
        from .simulate import Model
        sw = switches(graph)
        if not sw:
            raise BondGraphError(f"graph '{graph.name}' has no clocked switch to average (an element whose "
                                 "averaged_phases() gives its clock's duty)")
        duties = {str(d) for d, _, _, _ in sw.values()}
        if len(duties) > 1:
            raise BondGraphError(f"averaged: the switches {sorted(sw)} run on different duties {sorted(duties)}; "
                                 "one clock's duty weights the phases")
        self.graph = graph
        self.switches = list(sw)
        duty = next(iter(sw.values()))[0]
        periods = {T for _, T, _, _ in sw.values()}
        self.period = periods.pop() if len(periods) == 1 else None
        on = Model(_with_elements(graph, {n: c for n, (_, _, c, _) in sw.items()}))
        off = Model(_with_elements(graph, {n: o for n, (_, _, _, o) in sw.items()}))
        s_on, s_off = model_system(on), model_system(off)
        if s_on.x_names != s_off.x_names or s_on.p_names != s_off.p_names or s_on.y_names != s_off.y_names:
            raise BondGraphError("averaged: the closed and open phases compile to different states or parameters")
        self._on, self._off = s_on, s_off
        if isinstance(duty, str):
            if duty not in s_on.p_names:
                raise BondGraphError(f"averaged: the clocks' duty parameter '{duty}' is not a parameter of the graph")
            self.duty = duty
        else:
            self.duty = "duty"
            if "duty" in s_on.p_names:
                raise BondGraphError("averaged: the clocks carry a numeric duty but the graph already has a "
                                     "parameter 'duty'; declare the clock's duty as that graph parameter: pwm(..., symbols={'duty': graph.param('duty', ...)})")
        self._duty_value = None if isinstance(duty, str) else float(duty)
        self.quasi_static = list(quasi_static) if quasi_static is not None else self._fast_states(fast)
        for n in self.quasi_static:
            if n not in s_on.x_names:
                raise ParameterError(f"averaged: quasi-static '{n}' is not a state; states: {s_on.x_names}")
        self._system = self._combine()

    def _fast_states(self, fast: float) -> list[str]:
        if self.period is None:
            return []
        out = []
        for s in (self._on, self._off):
            J = cs.Function("j", [s.x, s.z, s.p, s.t], [cs.jacobian(s.ode, s.x)])(s.x_guess, s.z_guess,
                                                                                   s.p_default, 0.0)
            d = np.abs(np.diag(np.array(J, float)))
            out += [n for n, r in zip(s.x_names, d) if r * self.period > fast]
        return sorted(set(out), key=self._on.x_names.index)

    def _combine(self) -> System:
        a, b = self._on, self._off
        p = a.p
        p_names, p_default = list(a.p_names), np.array(a.p_default, float)
        if self._duty_value is not None:
            d = cs.SX.sym("duty")
            p, p_names, p_default = cs.vertcat(p, d), [*p_names, "duty"], np.append(p_default, self._duty_value)
        else:
            d = a.p[a.p_names.index(self.duty)]
        fast = [a.x_names.index(n) for n in self.quasi_static]
        slow = [i for i in range(a.nx) if i not in fast]
        x_slow = cs.SX.sym("x", len(slow)) if slow else cs.SX(0, 1)

        def phase(s: System, tag: str):
            xf = cs.SX.sym(f"xqs_{tag}", len(fast)) if fast else cs.SX(0, 1)
            xs = [None] * s.nx
            for k, i in enumerate(slow):
                xs[i] = x_slow[k]
            for k, i in enumerate(fast):
                xs[i] = xf[k]
            full = cs.vertcat(*xs) if s.nx else cs.SX(0, 1)
            sub = lambda e: cs.substitute([e], [s.x, s.p, s.t], [full, a.p, a.t])[0]
            ode = sub(s.ode)
            return (xf, ode[slow] if slow else cs.SX(0, 1), cs.vertcat(ode[fast] if fast else cs.SX(0, 1), sub(s.alg)),
                    sub(s.y), s.z)

        xf_on, f_on, g_on, y_on, z_on = phase(a, "on")
        xf_off, f_off, g_off, y_off, z_off = phase(b, "off")
        z = cs.vertcat(xf_on, z_on, xf_off, z_off)
        z_names = ([f"{a.x_names[i]}@on" for i in fast] + [f"{n}@on" for n in a.z_names]
                   + [f"{a.x_names[i]}@off" for i in fast] + [f"{n}@off" for n in b.z_names])
        z_guess = np.concatenate([a.x_guess[fast], a.z_guess, b.x_guess[fast], b.z_guess])
        units = dict(a.units)
        units.update({f"{a.x_names[i]}@{ph}": a.unit(a.x_names[i]) for i in fast for ph in ("on", "off")})
        return System(x_slow, z, p, a.t, d * f_on + (1 - d) * f_off, cs.vertcat(g_on, g_off),
                      d * y_on + (1 - d) * y_off, [a.x_names[i] for i in slow], z_names, p_names, list(a.y_names),
                      p_default, a.x_guess[slow], z_guess, a.x_nominal[slow], units, dict(a.aliases),
                      dict(a.input_aliases))

    def system(self) -> System:
        return self._system


def averaged(graph: BondGraph, quasi_static: Sequence[str] | None = None, fast: float = 100.0) -> AveragedModel:
    """The state-space averaged model of a switched graph (module docstring).

    Parameters
    ----------
    graph : BondGraph
        A graph with clocked switches on one duty.
    quasi_static : sequence of str, optional
        States held at their per-phase quasi-static values (default: found, see ``fast``).
    fast : float
        A state whose own rate times the clock's period exceeds this is quasi-static.

    Returns
    -------
    AveragedModel
    """
    return AveragedModel(graph, quasi_static, fast)
