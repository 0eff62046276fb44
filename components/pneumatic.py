"""Pneumatic (thermofluid) components: gas volumes, orifices, pressure sources.

A fluid bond carries effort (p, T) and flow (m_dot, H_dot): a convection (pseudo) bond
graph.  Gas volumes are C-fields, orifices are R-fields computing the mass flow from the two
pressures (Richer & Hurmuzlu, thesis eq 9-12, both directions as eq 17-19, 23) and carrying
the enthalpy flow ``H_dot = m_dot c_p T_upstream`` (eq 15-16).  Laws live once, in
:func:`orifice_mass_flow`.
"""
from __future__ import annotations

import math
from typing import Sequence

import casadi as cs

from pbc_bond.domains import THERMOFLUID, VOLUME_FLOW
from pbc_bond.errors import BondGraphError
from pbc_bond.element import EFFORT_OUT, FLOW_OUT, POSITIVE, Element, Modulus, Parameter, Port, Role
from pbc_bond.smooth import reg_root, smooth_step

from .generic import R as _R, Se as _Se, One as _One, Zero as _Zero, C as _C, I as _I

POS = (0.0, math.inf)
GAS_PARAMS = (
    Parameter("gamma", 1.4, "1", (1.0 + 1e-9, 2.0), "heat capacity ratio"),
    Parameter("R", 287.0, "J/(kg K)", (1.0, 1e5), "specific gas constant"),
    Parameter("cp", 1012.0, "J/(kg K)", (1.0, 1e6), "specific heat at constant pressure (eq 7, 17)"),
)


def critical_ratio(gamma):
    """Critical pressure ratio P_cr, thesis eq 12."""
    return (2 / (gamma + 1)) ** (gamma / (gamma - 1))


def flow_constants(gamma, R):
    """C1 and C2 of thesis eq 10-11."""
    c1 = cs.sqrt(gamma / R * (2 / (gamma + 1)) ** ((gamma + 1) / (gamma - 1)))
    c2 = cs.sqrt(2 * gamma / (R * (gamma - 1)))
    return c1, c2


def orifice_mass_flow(pa, Ta, pb, Tb, area, cd, gamma, R, reg=1e-4):
    """Mass flow from side a to side b through an orifice, and the upwind temperature.

    Thesis eq 9-12 (Richer & Hurmuzlu), valid in both directions (eq 17-19, 23):

    ``m_dot = cd A C2 Pu/sqrt(Tu) r^(1/gamma) sqrt(1 - r^((gamma-1)/gamma))`` for
    ``r = Pd/Pu > P_cr``, and its value at ``r = P_cr`` (= ``cd A C1 Pu/sqrt(Tu)``, choked) below.

    Regularisation: the factor ``sqrt(1 - r^k)`` is written as ``reg_root(s)`` of the signed
    ``s = (pa^k - pb^k)/Pu^k``, linear for ``|s| < reg`` (a laminar region), so the flow is C1 in
    both pressures at ``pa = pb`` and its Jacobian exact and finite.  The choked/subsonic switch
    is C1 by itself (the subsonic law has zero slope at ``P_cr``).  The upwind temperature is
    blended with a smooth step of width ``reg`` in ``s``.

    Returns
    -------
    m_dot, T_up : SX
    """
    k = (gamma - 1) / gamma
    pu = cs.fmax(pa, pb)
    pd = cs.fmin(pa, pb)
    r = pd / pu
    s = (pa**k - pb**k) / pu**k
    T_up = Tb + (Ta - Tb) * smooth_step(s, reg)
    c1, c2 = flow_constants(gamma, R)
    pcr = critical_ratio(gamma)
    g_sub = r ** (1 / gamma) * reg_root(s, reg)
    g_cr = pcr ** (1 / gamma) * cs.sqrt(1 - pcr**k)
    g = cs.if_else(r > pcr, g_sub, cs.sign(s) * g_cr)
    return cd * area * c2 * pu / cs.sqrt(T_up) * g, T_up


def adiabatic_expansion_energy(p, V, p_atm, gamma):
    """Work a gas volume at ``p`` does expanding adiabatically to ``p_atm`` (thesis eq 14-15 = eq 32).

    ``E = p V (1 - (p_atm/p)^((gamma-1)/gamma)) / (gamma-1)``: the "potential energy" of a
    volume of pressurised air the thesis books as the exhaust energy and as V1's and V2's
    energies in Fig 2-10/2-11.  Works on floats, numpy arrays and casadi expressions.
    """
    return p * V * (1 - (p_atm / p) ** ((gamma - 1) / gamma)) / (gamma - 1)


def adiabatic_compression_work(p0, V0, p1, gamma):
    """Work to compress gas at ``p0`` in ``V0`` adiabatically to ``p1``, ``p0 V0 ((p1/p0)^((gamma-1)/gamma) - 1)
    / (gamma-1)``: the energy the compressed gas (``V0 (p0/p1)^(1/gamma)`` at ``p1``) would give back
    expanding to ``p0``, i.e. :func:`adiabatic_expansion_energy` of that state."""
    return adiabatic_expansion_energy(p1, V0 * (p0 / p1) ** (1 / gamma), p0, gamma)


def _series_part(name: str, *elements: Element):
    """An analogue part for a two-port flow element: ``elements`` on a 1-junction in series
    between ports ``a`` (flow in) and ``b`` (flow out); returns ``(part, orientation)``."""
    from pbc_bond.graph import BondGraph
    part = BondGraph(name)
    j = _One("j", VOLUME_FLOW)
    pa, pb = j.grow_port(), j.grow_port()
    part.add(j, *elements)
    for el in elements:
        part.connect("j", el.name)
    part.expose(("j", pa), "a")
    part.expose(("j", pb), "b")
    return part, {"a": "in", "b": "out"}


class GasVolume(Element):
    """An ideal-gas control volume, adiabatic: a C-field (thesis eq 7-8, 15-16, 27).

    States: gas mass ``m``, internal energy ``U`` and, with a wall, volume ``V``.
    ``p = (gamma-1) U / V`` (eq 27), ``T = p V / (m R)`` (eq 8),
    ``m' = sum m_dot``, ``U' = sum H_dot - p V'``, ``V' = -f_wall``.  Eliminating U gives
    exactly eq 7: ``p' = ((gamma-1) sum m_dot c_p T_flow - gamma p V') / V``.

    Ports: one thermofluid port per name in ``fluid_ports`` (effort (p, T), flow in
    (m_dot, H_dot)), and ``wall`` (volume-flow domain: effort p, flow = rate of volume
    *decrease*, so power in = -p V') if ``wall=True``.

    Parameters
    ----------
    V0 : float
        Initial volume (m^3), > 0.
    p0, T0 : float
        Initial pressure (Pa) and temperature (K).
    gamma, R, cp : float
        Gas properties.

    Examples
    --------
    >>> from pbc_bond import BondGraph, simulate
    >>> from pbc_bond.components.pneumatic import GasVolume, Orifice
    >>> g = BondGraph("tanks")
    >>> _ = g.add(GasVolume("A", V0=1e-3, p0=3e5), Orifice("o", area=1e-6), GasVolume("B", V0=1e-3, p0=1e5))
    >>> _ = g.connect("A.fluid", "o.a"); _ = g.connect("o.b", "B.fluid")     # ports: fluid (thermofluid), o.a, o.b
    >>> r = simulate(g, 2.0)
    >>> round(float(r["A.p"][-1]) / 1e5, 2), round(float(r["B.p"][-1]) / 1e5, 2)   # equalised (bar)
    (2.0, 2.0)
    >>> [p.name for p in GasVolume("V", fluid_ports=("in", "out"), wall=True, V0=1e-4).port_list()]
    ['in', 'out', 'wall']
    """

    kind = "gas volume"
    #: units of the states and outputs (see :mod:`pbc_bond.series`)
    SERIES_UNITS = {"m": "kg", "U": "J", "V": "m^3", "p": "Pa", "T": "K"}
    role = Role.STORAGE
    PARAMS = (Parameter("V0", None, "m^3", (1e-15, math.inf), "initial volume"),
              Parameter("p0", 101325.0, "Pa", (1e-3, math.inf), "initial pressure"),
              Parameter("T0", 293.0, "K", (1e-3, math.inf), "initial temperature")) + GAS_PARAMS

    def __init__(self, name: str, fluid_ports: Sequence[str] = ("fluid",), wall: bool = False, **params):
        self.fluid_ports = tuple(fluid_ports)
        self.wall = wall
        super().__init__(name, **params)

    def port_list(self):
        ports = [Port(n, THERMOFLUID) for n in self.fluid_ports]
        if self.wall:
            ports.append(Port("wall", VOLUME_FLOW))
        return ports

    def preferred_causality(self):
        return {p.name: EFFORT_OUT for p in self.port_list()}

    def law(self, ctx):
        for p in self.port_list():
            if ctx.causality(p.name) != EFFORT_OUT:
                raise NotImplementedError(
                    f"gas volume '{self.name}': port '{p.name}' is in derivative causality; connect volumes "
                    "through orifices (R), not directly")
        gam, R = ctx.param("gamma"), ctx.param("R")
        V0, p0, T0 = ctx.param("V0"), ctx.param("p0"), ctx.param("T0")
        m0 = p0 * V0 / (R * T0)  # eq 14
        U0 = p0 * V0 / (gam - 1)  # eq 27
        m = ctx.state("m", m0)
        U = ctx.state("U", U0)
        if self.wall:
            V = ctx.state("V", V0)
        else:
            V = V0
        p = (gam - 1) * U / V
        T = p * V / (m * R)
        mdot = sum(ctx.f(n)[0] for n in self.fluid_ports)
        hdot = sum(ctx.f(n)[1] for n in self.fluid_ports)
        work = 0
        if self.wall:
            fw = ctx.f("wall")
            ctx.der("V", -fw)
            ctx.set_e("wall", p)
            work = p * fw
        ctx.der("m", mdot)
        ctx.der("U", hdot + work)
        for n in self.fluid_ports:
            ctx.set_e(n, cs.vertcat(p, T))
        ctx.energy(U)
        ctx.output("p", p)
        ctx.output("T", T)
        ctx.output("V", V)

    # ---------------------------------------------------------------- analogue
    def operating_point(self):
        """(p, T) at t = 0: the operating point of the analogue rules."""
        return self.value_of("p0"), self.value_of("T0")

    def analogue_part(self, ctx):
        """Gas volume -> a 0-junction node with a capacitor charged to p; every port (fluid
        ports and the wall) becomes a port of the node.  The charge ``q`` is the volume of gas
        pushed in (inflow at the reference density, plus the wall's volume decrease).

        ``ctx.capacitance == "linear"``: ``C = V/(gamma p)`` at the operating point (linearised
        eq 7, ``dp/dt = gamma p/V (Q_in - dV/dt)``), valid for small swings.
        ``"isentropic"``: the same law at large swings, ``p = p_op (V/(V - q))^gamma`` (the
        adiabatic compression of eq 7 in terms of the displaced volume), whose slope at q = 0 is
        the linear capacitance; it stays positive when the ball sweeps most of the volume.
        """
        from pbc_bond.graph import BondGraph
        p_op, T_op = ctx.operating_point(self.name)
        V_op = ctx.operating_volume(self.name, self.value_of("V0"))
        gam = self.value_of("gamma")
        c = V_op / (gam * p_op)
        p0 = self.value_of("p0")
        part = BondGraph(self.name)
        node = _Zero("node", VOLUME_FLOW)
        if ctx.law == "exact":
            if self.wall:
                raise BondGraphError(f"analogue law='exact': gas volume '{self.name}' has a moving wall; the exact "
                                     "analogue covers rigid volumes (use the default law)")
            V0 = self.value_of("V0")  # charge U = p V/(gamma - 1) (eq 27), U' = sum H_dot: exact
            cap = _C("C", VOLUME_FLOW, c=V0 / (gam - 1), q0=p0 * V0 / (gam - 1))
        elif ctx.capacitance == "linear":
            cap = _C("C", VOLUME_FLOW, c=c, q0=c * p0)
        elif ctx.capacitance == "isentropic":
            q0 = V_op * (1 - (p_op / p0) ** (1 / gam))  # charge at which the law gives p0
            work = lambda q: p_op * V_op**gam / (gam - 1) * (V_op - q) ** (1 - gam)  # integral of p dq
            cap = _C("C", VOLUME_FLOW, c=c, q0=q0, law=lambda q, par: p_op * (V_op / (V_op - q)) ** gam,
                     energy=lambda q, par: work(q) - work(q0))  # zero at the initial state
        else:
            raise ValueError(f"analogue: capacitance must be 'linear' or 'isentropic', not {ctx.capacitance!r}")
        if ctx.law == "exact":
            pass
        elif ctx.capacitance == "linear":
            rule, law = "capacitor V/(gamma p_op)", lambda x: 1 + gam * x  # noqa: E731 (r of charge x = q/V)
        else:
            rule, law = "capacitor, isentropic law", lambda x: (1 - x) ** -gam if x < 1 else math.inf  # noqa: E731
        if ctx.law != "exact":
            ctx.linearised(self.name, rule, f"charge = gas volume at the density of p_op (and T = {T_op:.4g} K "
                           "for gas let in)", (p_op, T_op), "pressure error of mass let in or out",
                           lambda r: _capacitor_error(r, gam, law))
        part.add(node, cap)
        part.connect("node", "C")
        for port in self.port_list():
            part.expose(("node", node.grow_port()), port.name)
        return part, {}


class _FluidTwoPort(Element):
    """A flow element between fluid ports ``a`` and ``b`` that imposes the flow on both."""

    def port_list(self):
        return [Port("a", THERMOFLUID), Port("b", THERMOFLUID)]

    def fixed_causality(self):
        return {"a": FLOW_OUT, "b": FLOW_OUT}


class Orifice(_FluidTwoPort):
    """A compressible-flow orifice between ports ``a`` and ``b`` (an R-field of fixed causality).

    Mass flow :func:`orifice_mass_flow` (thesis eq 9-12), enthalpy flow ``m_dot c_p T_up``.
    It transports enthalpy without loss (throttling is isenthalpic), so its ledger
    dissipation is zero; it reports the mass and enthalpy it passed as ``<name>.m_passed``
    and ``<name>.H_passed`` (quadratures, positive a -> b) and ``<name>.mdot``.

    Parameters
    ----------
    area : float
        Orifice area (m^2); or give ``area_law(v)`` (a modulated R: vent, check valve).
    cd : float
        Discharge coefficient (eq 9).
    reg : float
        Width of the laminar regularisation in ``s`` (dimensionless, see orifice_mass_flow).

    Examples
    --------
    >>> from pbc_bond import BondGraph, simulate
    >>> from pbc_bond.components.pneumatic import GasVolume, Orifice, PressureSource
    >>> g = BondGraph("fill").add(PressureSource("s", p=5e5), Orifice("o", area=1e-6, cd=0.8), GasVolume("V", V0=1e-3))
    >>> _ = g.connect("s", "o.a"); _ = g.connect("o.b", "V")     # flow from a to b is positive
    >>> r = simulate(g, 0.5)
    >>> choked = 0.6847 * 0.8 * 1e-6 * 5e5 / (287.0 * 293.0) ** 0.5     # cd A p0 psi* / sqrt(R T0), gamma 1.4
    >>> round(float(r["o.mdot"][0]) / choked, 3), round(float(r["o.m_passed"][-1]) * 1e3, 2)   # choked; mass passed (g)
    (1.0, 0.47)
    """

    kind = "orifice"
    SERIES_UNITS = {"mdot": "kg/s", "area": "m^2", "m_passed": "kg", "H_passed": "J"}
    role = Role.DISSIPATOR
    PARAMS = (Parameter("area", 0.0, "m^2", POS, "orifice area"),
              Parameter("cd", 1.0, "1", (0.0, 1.0), "discharge coefficient"),
              Parameter("reg", 1e-4, "1", (1e-12, 0.1), "regularisation width")) + GAS_PARAMS

    def __init__(self, name: str, area_law: Modulus | None = None, max_step: float | None = None,
                 **params) -> None:
        self.area_law = area_law
        self.max_step_hint = max_step  # (a clocked area: the solver must not step over a pulse)
        super().__init__(name, **params)

    def drawn_law(self):
        return "area" if self.area_law is not None else None

    def law(self, ctx):
        ea, eb = ctx.e("a"), ctx.e("b")
        area = self.area_law(ctx.ref) if self.area_law else ctx.param("area")
        mdot, T_up = orifice_mass_flow(ea[0], ea[1], eb[0], eb[1], area, ctx.param("cd"),
                                       ctx.param("gamma"), ctx.param("R"), ctx.param("reg"))
        hdot = mdot * ctx.param("cp") * T_up
        ctx.set_f("a", cs.vertcat(mdot, hdot))
        ctx.set_f("b", -cs.vertcat(mdot, hdot))
        ctx.output("mdot", mdot)
        ctx.output("area", area)
        ctx.integral("m_passed", mdot)
        ctx.integral("H_passed", hdot)

    def analogue_part(self, ctx):
        """Orifice -> a behavioural resistor with the same law (eq 9-12) on a series
        1-junction between ``a`` and ``b``: volume flow ``Q = m_dot(p_a, p_b)/rho_ref`` with
        ``rho_ref`` the density at the operating point of the element on the ``a`` side (the
        upstream side of forward flow).  A modulated area (vent, check valve) keeps its law:
        positions and pressures it reads exist in the analogue too, so a position-switched vent
        becomes a switch driven by the integral of the inductor current (the ball position)."""
        p_a, T_a = ctx.operating_point_at(self.name, "a")
        gam, Rg, cd, reg = (self.value_of(k) for k in ("gamma", "R", "cd", "reg"))
        rho = p_a / (Rg * T_a)
        if ctx.law == "exact":
            return self._exact_part(ctx)

        def flow(e, v):
            area = self.area_law(v) if self.area_law else self.value_of("area")
            # floored at 1 Pa: a circuit solver starts Newton from all-zero node voltages,
            # outside the law's domain (p > 0); physical pressures are unaffected
            pa, pb = cs.fmax(v("a.e"), 1.0), cs.fmax(v("b.e"), 1.0)
            mdot, _ = orifice_mass_flow(pa, T_a, pb, T_a, area, cd, gam, Rg, reg)
            return mdot / rho

        ctx.linearised(self.name, "resistor with the mass-flow law (eq 9-12) over the density at p_op",
                       f"the upstream temperature at T = {T_a:.4g} K", (p_a, T_a),
                       "mass-flow error of a gas that expanded (or was compressed) isentropically from p_op",
                       lambda r: abs(r ** ((gam - 1) / (2 * gam)) - 1))
        return _series_part(self.name, _R("R", VOLUME_FLOW, flow_law=flow))

    def _exact_part(self, ctx):
        return _exact_orifice_part(self, ctx)


def _exact_orifice_part(orifice: "Orifice", ctx):
    """The orifice of an exact analogue (``law="exact"``): enthalpy flow ``m_dot c_p T_up`` of
    eq 9-12 with each side's temperature ``T_0 (p/p_0)^((gamma-1)/gamma)`` on the isentrope
    through the initial state of the element at that side."""
    gam, Rg, cd, reg, cp = (orifice.value_of(k) for k in ("gamma", "R", "cd", "reg", "cp"))
    (pa0, Ta0), (pb0, Tb0) = ctx.operating_point_at(orifice.name, "a"), ctx.operating_point_at(orifice.name, "b")
    k = (gam - 1) / gam
    ctx.condition(f"the gas on each side of '{orifice.name}' that flows through it is on the isentrope of that "
                  "side's initial state (a volume that only lets gas out; a reservoir)")

    def flow(e, v):
        area = orifice.area_law(v) if orifice.area_law else orifice.value_of("area")
        pa, pb = cs.fmax(v("a.e"), 1.0), cs.fmax(v("b.e"), 1.0)  # (a circuit solver starts from 0 V)
        mdot, T_up = orifice_mass_flow(pa, Ta0 * (pa / pa0) ** k, pb, Tb0 * (pb / pb0) ** k, area, cd, gam, Rg, reg)
        return mdot * cp * T_up

    return _series_part(orifice.name, _R("R", VOLUME_FLOW, flow_law=flow))


def _capacitor_error(r: float, gam: float, law) -> float:
    """Relative pressure error of an analogue gas volume at ``r = p/p_op`` of the pneumatic one.

    The pneumatic volume (eq 7) let out to ``r < 1`` has followed its isentrope, gas fraction
    ``x = 1 - r^(1/gamma)`` gone; let in to ``r > 1`` with gas at its own temperature it has
    gained ``x = (r - 1)/gamma``.  The analogue's charge is ``q = -x V`` (out) or ``x V`` (in)
    and ``law(q/V)`` its pressure ratio."""
    x = -(1 - r ** (1 / gam)) if r < 1 else (r - 1) / gam
    y = law(x)
    return abs(y / r - 1) if 0 < y < math.inf else math.inf


class GasColumn(_FluidTwoPort):
    """The inertance of the gas in a long pipe between ports ``a`` and ``b``: a "gas slug".

    A column of length ``length`` and bore ``area`` at the reference density ``rho`` (taken
    constant: the column is short in time compared with its compression) is accelerated by the
    pressure difference and slowed by a linear wall friction ``friction`` (Pa per kg/s):
    ``length * dm_dot/dt = area * (p_a - p_b) - area * friction * m_dot``.  Its volume-flow
    inertance is ``rho * length / area``, the pneumatic twin of an inductor; unlike the ball in
    a tube it carries a steady flow.

    Enthalpy is carried upwind (``m_dot c_p T_up``) and the kinetic energy of the column,
    ``length m_dot^2 / (2 rho area)``, is taken from (given back to) the enthalpy delivered at
    ``b``, so the energy ledger closes; friction heats the gas, which stays in the stream
    (adiabatic pipe).  Outputs ``<name>.mdot``, quadratures ``<name>.m_passed``.

    Parameters
    ----------
    length, area : float
        Pipe length (m) and bore area (m^2).
    rho : float
        Reference density of the column (kg/m^3).
    friction : float
        Linear friction coefficient (Pa s/kg), >= 0.
    mdot0 : float
        Initial mass flow a -> b (kg/s).
    """

    kind = "gas column"
    SERIES_UNITS = {"mdot": "kg/s", "m_passed": "kg"}
    role = Role.STORAGE
    PARAMS = (Parameter("length", None, "m", (1e-6, math.inf), "pipe length"),
              Parameter("area", None, "m^2", (1e-12, math.inf), "bore area"),
              Parameter("rho", 1.2, "kg/m^3", (1e-6, math.inf), "reference density of the column"),
              Parameter("friction", 0.0, "Pa s/kg", POS, "linear wall friction"),
              Parameter("mdot0", 0.0, "kg/s", doc="initial mass flow a -> b"),
              Parameter("reg", 1e-6, "kg/s", (1e-15, 1.0), "flow width of the upwind blend")) + GAS_PARAMS

    def law(self, ctx):
        L, A, rho, fr = (ctx.param(k) for k in ("length", "area", "rho", "friction"))
        mdot = ctx.state("mdot", ctx.param("mdot0"), nominal=1e-3)
        ea, eb = ctx.e("a"), ctx.e("b")
        dmdot = A * (ea[0] - eb[0] - fr * mdot) / L
        ctx.der("mdot", dmdot)
        T_up = eb[1] + (ea[1] - eb[1]) * smooth_step(mdot, ctx.param("reg"))
        h_in = mdot * ctx.param("cp") * T_up
        E = L * mdot**2 / (2 * rho * A)
        dE = L * mdot * dmdot / (rho * A)
        ctx.set_f("a", cs.vertcat(mdot, h_in))
        ctx.set_f("b", -cs.vertcat(mdot, h_in - dE))
        ctx.energy(E)
        ctx.output("mdot", mdot)
        ctx.integral("m_passed", mdot)

    def analogue_part(self, ctx):
        """Gas column -> an inertance ``rho length / area`` in series (a 1-junction) between
        ``a`` and ``b``, with the friction as a series resistance ``friction / rho``."""
        if ctx.law == "exact":
            raise BondGraphError(f"analogue law='exact': gas column '{self.name}' has no exact analogue in enthalpy "
                                 "flow (use the default law)")
        rho, L, A = self.value_of("rho"), self.value_of("length"), self.value_of("area")
        return _series_part(self.name, _I("L", VOLUME_FLOW, m=rho * L / A, p0=self.value_of("mdot0") * L / A),
                            _R("friction", VOLUME_FLOW, r=self.value_of("friction") / rho))


class PressureSource(Element):
    """A reservoir at fixed pressure and temperature (atmosphere, supply line): a fluid Se.

    It reports the mass it delivered as ``<name>.m_delivered`` (quadrature).

    Examples
    --------
    >>> from pbc_bond.components.pneumatic import PressureSource
    >>> s = PressureSource("supply", p=652.9e3, T=293.0)      # 80 psig, absolute Pa
    >>> s.port_list()[0].domain.name, s.fixed_causality()
    ('thermofluid', {'p': 'effort_out'})
    """

    kind = "pressure source"
    SERIES_UNITS = {"m_delivered": "kg"}
    role = Role.SOURCE
    PARAMS = (Parameter("p", 101325.0, "Pa", (0.0, math.inf), "pressure"),
              Parameter("T", 293.0, "K", POSITIVE, "temperature"))

    def port_list(self):
        return [Port("p", THERMOFLUID)]

    def fixed_causality(self):
        return {"p": EFFORT_OUT}

    def law(self, ctx):
        ctx.set_e("p", cs.vertcat(ctx.param("p"), ctx.param("T")))
        ctx.integral("m_delivered", -ctx.f("p")[0])

    def operating_point(self):
        return self.value_of("p"), self.value_of("T")

    def analogue_part(self, ctx):
        """Reservoir -> an effort source at its pressure (the supply voltage of the analogue)."""
        from pbc_bond.graph import BondGraph
        part = BondGraph(self.name)
        part.add(_Se("Se", VOLUME_FLOW, e=self.value_of("p")))
        part.expose("Se.p", "p")
        return part, {}
