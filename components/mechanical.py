"""Mechanical (translation) components: a mass under gravity, dampers, springs, end stops.

Energies follow thesis eq 28 (kinetic plus gravitational potential of the ball).
"""
from __future__ import annotations

import math

import casadi as cs

from pbc_bond.domains import TRANSLATION
from pbc_bond.element import EFFORT_OUT, FLOW_OUT, POSITIVE, Element, Parameter, Port, Role
from pbc_bond.smooth import ramp, ramp_integral, ramp_slope

from .generic import R


def _float(x) -> float:
    """A reflection modulus as a number (netlists need numbers; symbolic areas are refused)."""
    try:
        return float(x)
    except (TypeError, RuntimeError):
        raise NotImplementedError(f"a netlist needs a numeric piston area, got the expression {x}") from None

G0 = 9.80665  # m/s^2, as the thesis's 9806.65 mm/s^2


class Mass(Element):
    """A rigid body moving along z under gravity (an I element with a position state).

    Thesis eq 1-2: ``m z'' = F_port - m g`` where ``F_port`` is the sum of the forces the
    graph applies (pressure forces A(P1 - P2), damping -b z', contacts).

    States ``p`` (momentum) and ``z`` (position); stored energy ``p^2/2m + m g z`` (eq 28).

    Parameters
    ----------
    m : float
        Mass (kg).
    g : float
        Gravitational acceleration (m/s^2), acting towards -z.
    z0, v0 : float
        Initial position (m) and velocity (m/s).

    Examples
    --------
    >>> from pbc_bond import BondGraph, simulate
    >>> from pbc_bond.components.generic import One
    >>> from pbc_bond.components.mechanical import Damper, Mass
    >>> from pbc_bond.domains import TRANSLATION
    >>> g = BondGraph("drop").add(Mass("ball", m=0.01), Damper("air", 0.1), One("j", TRANSLATION))
    >>> _ = g.connect("j", "ball"); _ = g.connect("j", "air")
    >>> r = simulate(g, 2.0)
    >>> round(float(r["ball.v"][-1]), 4)        # terminal velocity -m g / b
    -0.9807
    """

    kind = "mass"
    #: units of the states and outputs (see :mod:`pbc_bond.series`)
    SERIES_UNITS = {"p": "kg m/s", "z": "m", "v": "m/s"}
    role = Role.STORAGE
    PARAMS = (
        Parameter("m", None, "kg", POSITIVE, "mass"),
        Parameter("g", G0, "m/s^2", (0.0, math.inf), "gravity, towards -z"),
        Parameter("z0", 0.0, "m", doc="initial position"),
        Parameter("v0", 0.0, "m/s", doc="initial velocity"),
        Parameter("restitution", 1.0, "1", (0.0, 1.0), "coefficient of restitution of the event floor"),
        Parameter("floor", 0.0, "m", doc="position of the event floor (with event_floor=True)"),
    )

    #: port domain and reflection modulus A: with A != 1 the port carries pressure and volume
    #: flow A*v (the body seen through its piston area, see :meth:`reflected`)
    domain = TRANSLATION
    DOMAIN_ATTRIBUTES = ("domain",)
    area: object = 1.0

    def __init__(self, name: str, event_floor: bool = False, **params) -> None:
        self.event_floor = event_floor
        super().__init__(name, **params)

    def port_list(self):
        return [Port("p", self.domain)]

    def preferred_causality(self):
        return {"p": FLOW_OUT}

    def reflected(self, modulus, domain):
        """The body seen through its piston area ``A`` (``e1 = A e2``): an inertance ``m/A^2``
        in series with the weight's pressure ``m g/A``; states, position and velocity stay
        physical, so laws that use ``z`` (a position-switched vent) need no change."""
        new = self.copy(domain=domain)
        new.area = self.area * modulus
        return new

    def law(self, ctx):
        m, g, A = ctx.param("m"), ctx.param("g"), self.area
        if ctx.causality("p") != FLOW_OUT:
            raise NotImplementedError(
                f"mass '{self.name}' is in derivative causality; give the body it is tied to a compliance")
        p = ctx.state("p", m * ctx.param("v0"), nominal=m * 1.0)
        z = ctx.state("z", ctx.param("z0"), nominal=0.1)
        v = p / m
        ctx.der("p", A * ctx.e("p") - m * g)
        ctx.der("z", v)
        ctx.set_f("p", A * v)
        ctx.energy(p**2 / (2 * m) + m * g * z)
        ctx.output("v", v)
        if self.event_floor:
            # a rigid floor as an event: z crosses the floor downwards -> p := -e p
            ctx.event(z - ctx.param("floor"), {"p": -ctx.param("restitution") * p}, direction=-1,
                      name=f"{self.name}.floor")

    def spice(self, sp):
        """An inductor ``m/A^2`` in series with the weight ``m g/A``; position on an integrator node."""
        if self.event_floor:
            raise NotImplementedError(f"mass '{self.name}': an event floor has no SPICE equivalent")
        a, b = sp.nodes("p")
        m, g, A = sp.param("m"), sp.param("g"), _float(self.area)
        mid = f"m_{sp.name}"
        sp.card(f"L{sp.name} {a} {mid} {m / A**2:.12g} IC={A * sp.param('v0'):.12g}")
        sp.card(f"V{sp.name}_w {mid} {b} {m * g / A:.12g}")
        z = f"z_{sp.name}"
        sp.card(f"B{sp.name}_z 0 {z} I = I({sp.sense('p')})/{A:.12g}")
        sp.card(f"C{sp.name}_z {z} 0 1 IC={sp.param('z0'):.12g}")

    def spice_state(self, state, sp):
        A = _float(self.area)
        if state == "z":
            return sp.node_voltage(f"z_{sp.name}")
        if state == "p":
            return sp.param("m") * sp.f("p") / A
        return None


def Damper(name: str, b: float | cs.SX) -> R:
    """Viscous damper ``F = b v`` (thesis eq 35), a linear R on a translation port.

    Examples
    --------
    >>> from pbc_bond.components.mechanical import Damper
    >>> b = Damper("b", 0.26)                  # a linear damper, F = b v (N s/m)
    >>> b.kind, b.value_of("r"), b.port_list()[0].domain.name
    ('R', 0.26, 'mechanical_translation')
    """
    return R(name, TRANSLATION, r=b)


class EndStop(Element):
    """A compliant, damped end stop (contact) with its own displacement state.

    The state ``q`` integrates the velocity *into* the stop (power-in flow).  With
    ``direction = +1`` the stop is hit by motion towards +z (a ceiling), with ``-1`` by
    motion towards -z (a floor) when bonded from the body's 1-junction to the stop.
    Penetration ``d = direction*q - gap``; force ``k ramp(d) + c ramp'(d) d'`` (a C1
    Kelvin-Voigt law, exactly zero off contact); stored energy ``k ∫ramp``, dissipation
    ``c ramp'(d) d'^2``.

    Parameters
    ----------
    gap : float
        Distance to contact at t = 0 (m); negative means initial penetration.
    k : float
        Contact stiffness (N/m).
    c : float
        Contact damping (N s/m); see :func:`restitution_damping`.
    width : float
        Width of the C1 blend of the ramp (m).
    direction : float
        +1 or -1 (see above).

    Examples
    --------
    >>> from pbc_bond.components.mechanical import EndStop, restitution_damping
    >>> stop = EndStop("ceiling", gap=0.02, k=1e6, c=restitution_damping(0.5, 1e6, 0.01), direction=1.0)
    >>> stop.preferred_causality(), stop.role.value
    ({'p': 'effort_out'}, 'storage')
    """

    kind = "end stop"
    SERIES_UNITS = {"q": "m", "penetration": "m", "force": "N"}
    role = Role.STORAGE
    PARAMS = (
        Parameter("gap", 0.0, "m", doc="distance to contact at t=0"),
        Parameter("k", None, "N/m", (0.0, math.inf), "contact stiffness"),
        Parameter("c", 0.0, "N s/m", (0.0, math.inf), "contact damping"),
        Parameter("width", 1e-6, "m", (0.0, math.inf), "C1 blend width"),
        Parameter("direction", 1.0, "1", (-1.0, 1.0), "+1 ceiling, -1 floor"),
    )

    domain = TRANSLATION
    DOMAIN_ATTRIBUTES = ("domain",)
    area: object = 1.0  # reflection modulus, see Mass

    def __init__(self, name: str, max_order: int | None = None, **params) -> None:
        """``max_order``: the BDF order the contact's resting mode allows (:attr:`max_order_hint`;
        a lightly damped, stiff contact at rest needs a cap, see ``compounds.check_valve``)."""
        super().__init__(name, **params)
        self.max_order_hint = max_order

    def port_list(self):
        return [Port("p", self.domain)]

    def preferred_causality(self):
        return {"p": EFFORT_OUT}

    def reflected(self, modulus, domain):
        """The stop seen through the body's piston area ``A``: pressure ``force/A`` against volume
        flow ``A v``; its displacement state stays a length."""
        new = self.copy(domain=domain)
        new.area = self.area * modulus
        return new

    def _force(self, q, v, par):
        k, c, w, s = par("k"), par("c"), par("width"), par("direction")
        d = s * q - par("gap")
        dd = s * v
        return d, dd, k * ramp(d, w) + c * ramp_slope(d, w) * dd

    def law(self, ctx):
        k, c, w, s = ctx.param("k"), ctx.param("c"), ctx.param("width"), ctx.param("direction")
        A = self.area
        q = ctx.state("q", 0.0, nominal=cs.fmax(w, 1e-6))
        v = ctx.f("p") / A
        ctx.der("q", v)
        d, dd, force = self._force(q, v, ctx.param)
        ctx.set_e("p", s * force / A)
        ctx.energy(k * ramp_integral(d, w))
        ctx.dissipation(c * ramp_slope(d, w) * dd**2)
        ctx.output("penetration", d)
        ctx.output("force", force)

    def spice(self, sp):
        """A behavioural voltage source ``s force(q, v)/A``; ``q`` on an integrator node."""
        a, b = sp.nodes("p")
        A = _float(self.area)
        qn = f"q_{sp.name}"
        sp.card(f"B{sp.name}_q 0 {qn} I = I({sp.sense('p')})/{A:.12g}")
        sp.card(f"C{sp.name}_q {qn} 0 1 IC=0")
        q, v = sp.node_voltage(qn), sp.f("p") / A
        _, _, force = self._force(q, v, sp.param)
        sp.card(f"B{sp.name} {a} {b} V = {sp.print(sp.param('direction') * force / A)}")


def restitution_damping(e, k, m):
    """Damping ``c`` that gives a linear contact of stiffness ``k`` with mass ``m`` the
    coefficient of restitution ``e`` (``zeta = -ln e / sqrt(pi^2 + ln^2 e)``, ``c = 2 zeta sqrt(k m)``).

    Works on floats and on casadi expressions (a restitution that is a graph parameter)."""
    if isinstance(e, (int, float)):
        if not 0 < e <= 1:
            raise ValueError(f"coefficient of restitution must be in (0, 1], got {e}")
        le = math.log(e)
        return 2 * (-le / math.sqrt(math.pi**2 + le**2)) * math.sqrt(k * m)
    le = cs.log(e)
    return 2 * (-le / cs.sqrt(cs.pi**2 + le**2)) * cs.sqrt(k * m)
