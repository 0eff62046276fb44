"""Electrical components and a node-based circuit builder that writes bond graphs.

The linear parts are the generic elements in the electrical domain.  The switching parts
are resistors with a law:

* :class:`Diode` — passive C1 piecewise-linear diode, eq :func:`diode_current`; its ideal
  limit is ``g_on -> inf, g_off -> 0, width -> 0``;
* :class:`Switch` — a conductance moved between ``1/r_off`` and ``1/r_on`` by a control
  signal ``s in [0, 1]`` that is any expression of the graph (:func:`pwm` for a clocked
  switch, a function of a state for a state-switched one).

:class:`Circuit` lets a user think in nodes: ``c.add(element, "a", "b")`` places a two-terminal
element between nodes ``a`` and ``b`` (``"0"`` is ground) and writes the bond graph: a
0-junction per node, a 1-junction per branch.  The result is an ordinary
:class:`~pbc_bond.BondGraph`, so everything (causality, simulation, ledger, SPICE, analogue)
works on it.
"""
from __future__ import annotations

import math

import casadi as cs

from pbc_bond.domains import ELECTRICAL
from pbc_bond.element import POSITIVE, Element, Modulus, Parameter
from pbc_bond.graph import BondGraph
from pbc_bond.smooth import ramp

from .generic import C, I, One, R, Se, Sf, Zero
from .signals import pwm  # noqa: F401  (re-exported: the switch clock)

GROUND = "0"


# ---------------------------------------------------------------------------- laws
def diode_current(v, g_on, g_off, v_f, width):
    """Passive smooth diode ``i = g_off v + (g_on - g_off) ramp(v - v_on, width)``.

    ``ramp`` is :func:`pbc_bond.smooth.ramp` (exactly 0 below 0, ``x^2/(2 width)`` across the
    knee, ``x - width/2`` beyond: C1 with exact piecewise derivatives).  The knee starts at
    ``v_on = max(v_f - width/2, 0)``:

    * ``v_f >= width/2``: the ramp is centred on the knee, so above ``v_f + width/2`` the
      current is exactly the ideal asymptote ``g_off v + (g_on - g_off)(v - v_f)`` and the slope
      at ``v_f`` is ``(g_on + g_off)/2``;
    * ``v_f < width/2`` (the ideal ``v_f = 0`` diode): conduction cannot start below 0 V, so
      the knee begins at 0 and the asymptote is that of a knee voltage ``width/2``.

    Passive for every ``v`` (``i v >= 0``, ``i(0) = 0``): the forward term is exactly zero for
    ``v <= v_on`` with ``v_on >= 0``, the reverse current is ``g_off v``.  With ``width -> 0`` it
    is the ideal-switch diode of the thesis's eq (1)-(4) regime change (conducting when the
    switch opens).  A centred knee of a C-infinity ``max`` (``(x + sqrt(x^2 + w^2))/2``) is not
    passive: it conducts ``g_on w/2`` at 0 V and forward current at negative voltages.
    """
    v_on = cs.fmax(v_f - width / 2, 0.0)
    return g_off * v + (g_on - g_off) * ramp(v - v_on, width)


def switch_conductance(s, g_on, g_off):
    """Conductance of a switch at control level ``s`` in [0, 1]: ``g_off (g_on/g_off)^s``.

    The blend is geometric (linear in log g): the switch changes state when ``s`` passes 1/2,
    symmetric about the clock's edge.  A linear blend ``g_off + (g_on - g_off) s`` keeps the
    switch effectively closed down to ``s ~ I/(g_on V)`` (1e-3 in the converters here), i.e.
    several edge widths early at turn-on and late at turn-off: it lengthened the on-time by
    ~140 ns in 20 us and put the buck-boost's output 2.5 % above the ideal ratio.
    """
    return g_off * cs.exp(s * cs.log(g_on / g_off))


# ---------------------------------------------------------------------------- elements
class Diode(R):
    """Smooth diode (anode at the bond's power-in side), law :func:`diode_current`.

    Parameters
    ----------
    g_on, g_off : float
        On and off conductance (S).
    v_f : float
        Knee voltage (V); 0 for the ideal diode.
    width : float
        Knee width (V).

    Examples
    --------
    >>> from pbc_bond.components.electrical import Diode, diode_current
    >>> d = Diode("D", v_f=0.6)
    >>> [float(diode_current(v, 1e3, 1e-6, 0.6, 1e-3)) > 1 for v in (0.0, 0.7)]   # blocks below the knee
    [False, True]
    """

    kind = "D"
    label_units = True
    PARAMS = (Parameter("g_on", 1e3, "S", (0.0, math.inf), "on conductance"),
              Parameter("g_off", 1e-6, "S", (0.0, math.inf), "off conductance"),
              Parameter("v_f", 0.0, "V", (0.0, math.inf), "knee voltage (>= 0: a passive diode)"),
              Parameter("width", 1e-3, "V", (0.0, math.inf), "knee width"))

    def __init__(self, name: str, **params) -> None:
        super().__init__(name, ELECTRICAL,
                         flow_law=lambda v, look: diode_current(v, look("g_on"), look("g_off"),
                                                                look("v_f"), look("width")),
                         **params)


class Switch(R):
    """Controlled switch: ``i = g(s) v`` with ``g`` from :func:`switch_conductance`.

    A switch must not be the only path of a node with no capacitance: when it opens, that
    node's voltage is an algebraic unknown scaled by ``1/g_off`` (1e6 V per A here), and the
    integrator fails at the first edge (IDA_TOO_MUCH_WORK within 10 us at rtol >= 1e-8 in a
    buck-boost without one).  Give it its output capacitance, a few nF across the switch:
    ``Circuit(..., switch_capacitance=10e-9)`` adds one to every switch, or place a
    :func:`Capacitor` at the switch node yourself.  A solver failure on such a node says so.

    Parameters
    ----------
    control : callable
        ``v -> s`` in [0, 1] (1 = closed), e.g. :func:`pwm`, or a function of any graph variable.
    r_on, r_off : float
        Closed and open resistance (ohm).

    Examples
    --------
    >>> from pbc_bond import simulate
    >>> from pbc_bond.components.electrical import Circuit, Resistor, Switch, VoltageSource
    >>> from pbc_bond.components.signals import pwm
    >>> c = Circuit("chopper", switch_capacitance=1e-9)    # a capacitance across the switch keeps its node a state
    >>> _ = c.add(VoltageSource("V", 10.0), "in", "0")
    >>> _ = c.add(Switch("S", pwm(period=1e-4, duty=0.5, edge=1e-6), r_on=0.01, r_off=1e6), "in", "out")
    >>> _ = c.add(Resistor("R", 10.0), "out", "0")
    >>> r = simulate(c, 2e-4, n_out=401)
    >>> round(float(r["R.v"].max()), 1), round(float(r["R.v"].min()), 3)   # on: ~10 V across the load; off: ~0
    (10.0, 0.0)
    """

    kind = "SW"
    switching = True
    label_units = True
    PARAMS = (Parameter("r_on", 1e-2, "ohm", POSITIVE, "closed resistance"),
              Parameter("r_off", 1e6, "ohm", POSITIVE, "open resistance"))

    def __init__(self, name: str, control: Modulus, **params) -> None:
        self.control = control
        self.max_step_hint = getattr(control, "max_step", None)
        self.time_events = getattr(control, "time_events", ())

        def g(look):
            return switch_conductance(control(look), 1 / look("r_on"), 1 / look("r_off"))

        # either causality: i = g v (admittance) or v = i / g (impedance), whichever the graph needs
        super().__init__(name, ELECTRICAL, flow_law=lambda v, look: g(look) * v,
                         effort_law=lambda i, look: i / g(look), **params)

    def averaged_phases(self):
        """The clock's duty and period (:func:`pwm` carries them) and this switch held closed
        (``r_on``) and held open (``r_off``)."""
        duty = getattr(self.control, "duty", None)
        if duty is None:
            return None
        return duty, getattr(self.control, "period", None), self._held(1.0), self._held(0.0)

    def _held(self, level: float) -> "Switch":
        new = self.copy()
        g = lambda look: switch_conductance(level, 1 / look("r_on"), 1 / look("r_off"))
        new.control, new.max_step_hint = (lambda v: level), None
        new.flow_law, new.effort_law = (lambda v, look: g(look) * v), (lambda i, look: i / g(look))
        return new


def Resistor(name: str, r: float) -> R:
    """A linear resistor ``v = r i`` (an electrical :class:`~pbc_bond.components.generic.R`).

    Examples
    --------
    >>> from pbc_bond.components.electrical import Resistor
    >>> r = Resistor("R", 1e3)                   # an electrical R element, parameter r (ohm)
    >>> r.kind, r.value_of("r"), r.port_list()[0].domain.name
    ('R', 1000.0, 'electrical')
    """
    return R(name, ELECTRICAL, r=r)


def Capacitor(name: str, c: float, v0: float = 0.0) -> C:
    """Capacitor with initial voltage ``v0`` (state: charge ``q``).

    Examples
    --------
    >>> from pbc_bond.components.electrical import Capacitor
    >>> c = Capacitor("C", 1e-6, v0=2.0)         # the state is the charge: q0 = c v0
    >>> c.value_of("q0")
    2e-06
    """
    return C(name, ELECTRICAL, c=c, q0=c * v0)


def Inductor(name: str, l: float, i0: float = 0.0) -> I:
    """Inductor with initial current ``i0`` (state: flux linkage ``p``).

    Examples
    --------
    >>> from pbc_bond.components.electrical import Inductor
    >>> l = Inductor("L", 1e-3, i0=0.5)          # the state is the flux linkage: p0 = l i0
    >>> l.value_of("m"), l.value_of("p0")
    (0.001, 0.0005)
    """
    return I(name, ELECTRICAL, m=l, p0=l * i0)


def VoltageSource(name: str, v: float = 0.0, law: Modulus | None = None) -> Se:
    """An ideal voltage source ``v`` (or ``law(look)``, a modulated source): an electrical
    :class:`~pbc_bond.components.generic.Se`.

    Examples
    --------
    >>> from pbc_bond.components.electrical import VoltageSource
    >>> v = VoltageSource("V", 12.0)
    >>> v.fixed_causality(), v.value_of("e")
    ({'p': 'effort_out'}, 12.0)
    >>> ramp = VoltageSource("Vr", law=lambda look: 12.0 * look("t"))   # a modulated source: v(t) = 12 t
    """
    return Se(name, ELECTRICAL, law=law, e=v)


def CurrentSource(name: str, i: float = 0.0, law: Modulus | None = None) -> Sf:
    """An ideal current source ``i`` (or ``law(look)``): an electrical :class:`~pbc_bond.components.generic.Sf`."""
    return Sf(name, ELECTRICAL, law=law, f=i)


# ---------------------------------------------------------------------------- circuit builder
class Circuit(BondGraph):
    """A bond graph assembled from two-terminal elements placed between named nodes.

    ``add(element, a, b)``: a passive element takes power in with voltage ``V_a - V_b`` and
    current from ``a`` to ``b``; a source (role ``"source"``) delivers power with its plus
    terminal at ``a``.  Node ``"0"`` is ground.  The node ``n`` is the 0-junction
    ``"n_<n>"``; its voltage is ``result.effort("n_<n>", ...)`` or :meth:`node_voltage`.

    Parameters
    ----------
    name : str
    switch_capacitance : float, optional
        With a value (F), every :class:`Switch` placed gets a capacitor ``C_<switch>`` of that
        capacitance across its terminals (its output capacitance): it makes the switched
        node's voltage a state, without which a switch into a node with no other capacitance
        fails to integrate (see :class:`Switch`).  A few nF is typical; the node's transition
        then takes ``~C V / I``, which should stay a small part of the switching period.

    Examples
    --------
    >>> from pbc_bond import simulate
    >>> from pbc_bond.components.electrical import Capacitor, Circuit, Resistor, VoltageSource
    >>> c = Circuit("rc")                        # place two-terminal parts between named nodes; "0" is ground
    >>> _ = c.add(VoltageSource("V", 5.0), "in", "0")      # a source's plus terminal at the first node
    >>> _ = c.add(Resistor("R", 1e3), "in", "out")          # current from "in" to "out"
    >>> _ = c.add(Capacitor("C", 1e-6), "out", "0")
    >>> sorted(c.nodes)                          # each node a 0-junction n_<node>
    ['in', 'out']
    >>> r = simulate(c, 1e-3)
    >>> round(float(r["v(out)"][-1]), 3), round(float(r["C.v"][-1]), 3)   # node voltage and element alias
    (3.161, 3.161)
    """

    def named_nodes(self) -> dict[str, str]:
        """``{node: 0-junction}`` of every node placed so far (ground excluded)."""
        return dict(self.nodes)
    def __init__(self, name: str = "circuit", switch_capacitance: float | None = None) -> None:
        if switch_capacitance is not None and not switch_capacitance > 0:
            raise ValueError(f"Circuit '{name}': switch_capacitance must be a capacitance > 0 F, "
                             f"got {switch_capacitance!r}")
        super().__init__(name)
        self.nodes: dict[str, str] = {}
        self.branches: dict[str, tuple[str, str]] = {}
        self.switch_capacitance = switch_capacitance

    def node(self, n: str) -> str:
        """The 0-junction of node ``n`` (created on first use)."""
        if n == GROUND:
            raise ValueError("ground has no junction")
        if n not in self.nodes:
            j = Zero(f"n_{n}", ELECTRICAL)
            BondGraph.add(self, j)
            self.nodes[n] = j.name
        return self.nodes[n]

    def add(self, *items, **kw):  # type: ignore[override]
        """``add(element, a, b)`` places an element; ``add(x, y, ...)`` of elements/compounds as usual."""
        if len(items) == 3 and isinstance(items[0], Element) and all(isinstance(x, str) for x in items[1:]):
            return self.place(*items)
        return BondGraph.add(self, *items, **kw)

    def place(self, element: Element, a: str, b: str) -> "Circuit":
        if a == b:
            raise ValueError(f"element '{element.name}' has both terminals on node '{a}'")
        BondGraph.add(self, element)
        self.branches[element.name] = (a, b)
        source = element.role == "source"
        if b == GROUND and not source:
            self.connect(self.node(a), element)
        elif b == GROUND and source:
            self.connect(element, self.node(a))
        else:
            j = One(f"b_{element.name}", ELECTRICAL)
            BondGraph.add(self, j)
            if source:
                self.connect(element, j)
                if a != GROUND:
                    self.connect(j, self.node(a))
                self.connect(self.node(b), j)
            else:
                if a != GROUND:
                    self.connect(self.node(a), j)
                self.connect(j, self.node(b))
                self.connect(j, element)
        if isinstance(element, Switch) and self.switch_capacitance is not None:
            self.place(Capacitor(f"C_{element.name}", self.switch_capacitance), a, b)
        return self

    def node_voltage(self, result, n: str):
        """Voltage of node ``n`` against ground, from a simulation result."""
        j = self.element(self.nodes[n])
        return result.effort(j.name, j.port_list()[0].name)
