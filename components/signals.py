"""Control signals of any domain: clocks that drive switches and switched valves.

A signal is a modulus ``v -> SX`` (a function of the graph look-up, here of time ``v("t")``)
and carries ``max_step``, the integrator step it needs so that no pulse is stepped over
(:func:`pbc_bond.simulate.simulate` honours it), and ``time_events``, the instants its edges
begin (:class:`pbc_bond.element.TimeEvents`; an exported FMU makes them FMI time events).
The element the signal drives hands both on (:attr:`pbc_bond.element.Element.max_step_hint`,
:attr:`pbc_bond.element.Element.time_events`).
"""
from __future__ import annotations

from typing import Mapping

import casadi as cs

from pbc_bond.element import Element, Modulus, Parameter, Role, TimeEvents
from pbc_bond.errors import ParameterError
from pbc_bond.smooth import smooth_step


def pwm(period: float, duty: float, edge: float, delay: float = 0.0,
        symbols: Mapping[str, cs.SX] | None = None) -> Modulus:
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
    symbols : mapping, optional
        Graph-level parameters (:meth:`pbc_bond.graph.BondGraph.param`) of these values, by
        name (``"period"``, ``"duty"``, ``"edge"``, ``"delay"``): the law and the time events
        use them, so that the clock can be tuned without rebuilding the graph (an FMU's
        parameters); the checks and ``max_step`` use the numbers given.

    Returns
    -------
    callable
        ``v -> SX`` modulus (uses ``v("t")``), for :class:`Switch` ``control=``, with
        ``max_step`` and ``time_events`` (the start of each edge, :data:`EDGE_LEAD` edge
        widths before the switching instants ``delay + k period`` and
        ``delay + (k + duty) period``); it carries ``duty`` (the name of the
        graph parameter in ``symbols``, else the value) and ``period`` for the averaged model
        (:meth:`~pbc_bond.element.Element.averaged_phases`).

    Examples
    --------
    >>> from pbc_bond.components.signals import pwm
    >>> s = pwm(period=1e-3, duty=0.25, edge=1e-6)
    >>> [round(float(s(lambda name: t)), 3) for t in (0.1e-3, 0.5e-3)]   # on for the first quarter period
    [1.0, 0.0]
    """
    if not period > 0.0:
        raise ParameterError(f"pwm: period must be a positive time (s), got {period!r}")
    if not 0.0 < duty < 1.0:
        raise ParameterError(f"pwm: duty must be in (0, 1), got {duty!r}")
    limit = 0.1 * min(duty, 1 - duty) * period
    if not 0.0 < edge < limit:
        raise ParameterError(f"pwm: edge {edge:g} s must be positive and below a tenth of the shorter of the on- and "
                             f"off-times ({limit:g} s at period {period:g} s, duty {duty:g}): shorten the edge or "
                             "lengthen the period")

    given = {"period": period, "duty": duty, "edge": edge, "delay": delay}
    unknown = set(symbols or {}) - set(given)
    if unknown:
        raise ValueError(f"pwm symbols: no clock parameter {sorted(unknown)}; they are {sorted(given)}")
    T, D, E, t0 = ({**given, **(symbols or {})}[k] for k in ("period", "duty", "edge", "delay"))

    def s(v):
        x = (v("t") - t0) / T - D / 2 + 0.5  # centre of on-interval at phase 0.5
        u = x - cs.floor(x) - 0.5            # distance (periods) from the centre
        half = D / 2
        dist = cs.sqrt(u**2 + (1e-3 * half) ** 2)
        return smooth_step((half - dist) * T, E)

    # a step longer than the on- or off-time could jump over a whole pulse unnoticed
    s.max_step = min(duty, 1 - duty) * period / 4
    # each edge's tanh ramp begins EDGE_LEAD widths before its switching instant
    lead = EDGE_LEAD * E
    s.time_events = (TimeEvents(T, (t0 - lead, t0 + D * T - lead)),)
    # the averaged model weights the phases by the duty: its graph parameter's name, else its value
    d_sym = (symbols or {}).get("duty")
    s.duty = d_sym.name() if isinstance(d_sym, cs.SX) and d_sym.is_symbolic() else duty
    s.period = period
    return s


def clock_parameters(graph, period: float, duty: float, edge: float) -> dict[str, cs.SX]:
    """Declare a clock's ``period``, ``duty`` and ``edge`` as graph-level parameters of
    ``graph`` (units s, 1, s) and return their symbols, for :func:`pwm`'s ``symbols``: the
    clock is then tuned like any parameter (``simulate(params=...)``, an FMU's parameters)."""
    from pbc_bond.element import POSITIVE, Bounds
    return {"period": graph.param("period", period, "s", POSITIVE, "PWM period"),
            "duty": graph.param("duty", duty, "1", Bounds(0.0, 1.0, open=(True, True)), "PWM duty cycle"),
            "edge": graph.param("edge", edge, "s", POSITIVE, "switch edge time")}


#: how many edge widths before a switching instant its time event lies: the tanh ramp is then
#: within 1.2e-7 of its plateau, and the integrator restarted there resolves the whole edge
EDGE_LEAD = 8.0


class Relay(Element):
    """A relay with hysteresis: a discrete state ``s`` in {0, 1} driven by ``input(v)``.

    ``s`` drops to 0 when the input rises through ``high`` while on, and returns to 1 when it
    falls through ``low`` while off (two events, located by the engine's zero-crossing search;
    the indicators are gated by ``s`` so that only the active one can fire).  Use ``v("<name>.s")``
    in a modulated source or switch.  It has no ports and stores no energy.

    Parameters
    ----------
    low, high : float
        Switching thresholds of the input (``low < high``).
    s0 : float
        Initial state (1 on, 0 off).
    """

    kind = "relay"
    SERIES_UNITS = {"s": "1", "state": "1"}
    role = Role.CONSERVING
    PARAMS = (Parameter("low", 0.0, "1", doc="on below this"), Parameter("high", 1.0, "1", doc="off above this"),
              Parameter("s0", 1.0, "1", (0.0, 1.0), "initial state"))

    def __init__(self, name: str, input: Modulus, **params) -> None:
        self.input = input
        super().__init__(name, **params)
        lo, hi = self.value_of("low"), self.value_of("high")
        if isinstance(lo, (int, float)) and isinstance(hi, (int, float)) and not lo < hi:
            raise ParameterError(f"relay '{name}': low ({lo}) must be below high ({hi})")

    def port_list(self):
        return []

    def law(self, ctx):
        s = ctx.state("s", ctx.param("s0"), nominal=1.0)
        ctx.der("s", 0 * s)
        u = self.input(ctx.ref)
        # on (s = 1): fires when high - u crosses zero downwards (u rises through high)
        ctx.event(s * (ctx.param("high") - u) + (1 - s), {"s": 0 * s}, direction=-1, name=f"{self.name}.off")
        # off (s = 0): fires when u - low crosses zero downwards (u falls through low)
        ctx.event((1 - s) * (u - ctx.param("low")) + s, {"s": 1 + 0 * s}, direction=-1, name=f"{self.name}.on")
        ctx.output("state", s)
