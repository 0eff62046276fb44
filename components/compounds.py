"""Compound components that recur across pneumatic converters (PBC, buck-boost, Ćuk).

Each function returns a :class:`~pbc_bond.graph.BondGraph` with exposed ports; adding it to
a graph flattens it under its name.  A change here changes every converter that uses it.
Parameters may be floats or casadi expressions of the parent graph's parameters.
"""
from __future__ import annotations

import math
from typing import Mapping

import casadi as cs

from pbc_bond.domains import TRANSLATION, VOLUME_FLOW
from pbc_bond.errors import ParameterError
from pbc_bond.graph import BondGraph
from pbc_bond.smooth import clamp01, ramp

from .generic import TF, C, One, Zero
from .groups import Ambient, Ball, GasProperties, Leak, Stops, TubeGeometry
from .mechanical import Damper, EndStop, Mass
from .pneumatic import GasVolume, Orifice, PressureSource

Gas = Mapping[str, object]  # {"gamma": ..., "R": ..., "cp": ...}


def _add_sliding_body(g: BondGraph, body: Mass, b: object, area: object, lower: str, upper: str,
                      parts: tuple = ()) -> None:
    """Add a body sliding in a bore: on a 1-junction ``j`` with a damper ``b``, ``parts``
    (springs, end stops) and two area transformers, ``lower`` (gas below pushes it up)
    and ``upper`` (gas above pushes it down); their ``p2`` ports are left for the volumes.

    The ball in its tube and the check-valve disk in its seat are both such a body.
    """
    g.add(One("j", TRANSLATION), body, Damper("damper", b), *parts,
          TF(lower, TRANSLATION, VOLUME_FLOW, m=area), TF(upper, TRANSLATION, VOLUME_FLOW, m=area))
    for el in (body.name, "damper", *(p.name for p in parts)):
        g.connect("j", el)
    g.connect(f"{lower}.p1", "j")
    g.connect("j", f"{upper}.p1")


def _add_spring_loaded_body(g: BondGraph, body: str, *, m: object, area: object, k: object, preload: object,
                            b: object, x_max: object, k_stop: object, c_stop: object, closing_force0: object,
                            stop_width: float, lower: str, upper: str, seat_max_order: int | None = None) -> None:
    """A sliding body (no gravity) held on its seat at lift 0 by a preloaded spring (``preload``
    = force at lift 0, stiffness ``k``), its lift limited to ``[0, x_max]`` by two compliant
    stops: the check-valve disk and the Ćuk's coupling piston.  It starts in equilibrium on its
    seat under the net closing force ``closing_force0`` (its lift ``z`` is then -penetration;
    the stops measure from the state at t = 0)."""
    seat_pen0 = closing_force0 / k_stop + stop_width / 2
    _add_sliding_body(
        g, Mass(body, m=m, g=0.0, z0=-seat_pen0), b, area, lower, upper,
        parts=(C("spring", TRANSLATION, c=1.0 / k, q0=preload / k),
               EndStop("seat", max_order=seat_max_order, gap=-seat_pen0, k=k_stop, c=c_stop, width=stop_width,
                       direction=-1.0),
               EndStop("limiter", gap=x_max + seat_pen0, k=k_stop, c=c_stop, width=stop_width, direction=1.0)))


def coupling_piston(name: str, *, area: object, m: object, k: object, preload: object, b: object,
                    x_max: object, k_stop: object, c_stop: object, stop_width: float = 1e-5) -> BondGraph:
    """A free piston on a preloaded spring between two gas volumes: the pneumatic *series*
    capacitor (the Ćuk's coupling capacitor C1, compliance ``area^2 / k``).

    It passes volume but no gas: gas on side ``a`` pushing it by ``dV`` pushes ``dV`` out of
    side ``b``.  The spring holds it on its seat (lift 0, towards ``a``) with ``preload`` until
    ``(p_a - p_b) area`` exceeds it; its stroke is ``x_max``.  Exposed: ``a`` and ``b``, volume-flow
    ports for the two volumes' walls (``GasVolume(..., wall=True)``).
    """
    g = BondGraph(name)
    _add_spring_loaded_body(g, "piston", m=m, area=area, k=k, preload=preload, b=b, x_max=x_max,
                            k_stop=k_stop, c_stop=c_stop, closing_force0=preload, stop_width=stop_width,
                            lower="face_a", upper="face_b")
    g.expose("face_a.p2", "a")
    g.expose("face_b.p2", "b")
    return g


def switched_valve(name: str, *, a_max: object, control, cd: object, gas: Gas, reg: float = 1e-4) -> BondGraph:
    """An actively switched valve: an orifice of area ``a_max * control(v)``.

    ``control`` is a signal in [0, 1] (e.g. :func:`pbc_bond.components.signals.pwm`, or any
    expression of the graph's variables); a clock's ``max_step`` is handed to the solver so no
    pulse is stepped over.  The pneumatic twin of :class:`~pbc_bond.components.electrical.Switch`.
    Exposed: ``inlet``, ``outlet``.
    """
    g = BondGraph(name)
    valve = Orifice("orifice", area_law=lambda v: a_max * control(v), cd=cd, reg=reg,
                    max_step=getattr(control, "max_step", None), **gas)
    valve.time_events = getattr(control, "time_events", ())  # (a clock's edges: FMU time events)
    g.add(valve)
    g.expose("orifice.a", "inlet")
    g.expose("orifice.b", "outlet")
    return g


def one_way_orifice(name: str, *, a_max: object, p_crack: object, dp_full: object, cd: object,
                    gas: Gas, reg: float = 1e-4, width: float = 1e-3) -> BondGraph:
    """A quasi-static check valve: an orifice whose area opens with the pressure difference.

    ``area = a_max * clamp01((p_in - p_out - p_crack) / dp_full)`` (C1 clamp, exactly closed
    below ``p_crack``): the static equilibrium of a spring-loaded disk (thesis eq 25 with the
    disk's inertia neglected), and with ``p_crack = 0`` and a small ``dp_full`` the ideal
    one-way valve of Chapter II (eq 18, flow only for P2 > P_s).  Exposed: ``inlet``, ``outlet``.

    Examples
    --------
    >>> from pbc_bond.components.compounds import one_way_orifice
    >>> gas = {"gamma": 1.4, "R": 287.0, "cp": 1012.0}
    >>> cv = one_way_orifice("cv", a_max=2.89e-6, p_crack=0.0, dp_full=1e3, cd=1.0, gas=gas)
    >>> sorted(cv.exposed)                                   # connect cv.inlet and cv.outlet
    ['inlet', 'outlet']
    """
    g = BondGraph(name)

    def area(v):
        dp = v("orifice.a.e")[0] - v("orifice.b.e")[0]
        return a_max * clamp01((dp - p_crack) / dp_full, width)

    g.add(Orifice("orifice", area_law=area, cd=cd, reg=reg, **gas))
    g.expose("orifice.a", "inlet")
    g.expose("orifice.b", "outlet")
    return g


#: stability wedges of BDF1..5: the largest angle (deg) from the negative real axis of an
#: eigenvalue h*lambda the method is stable for at every step size (A(alpha)-stability)
BDF_STABLE_ANGLE = {1: 90.0, 2: 90.0, 3: 86.03, 4: 73.35, 5: 51.84}


def stable_bdf_order(zeta: float) -> int:
    """The highest BDF order stable for a mode of damping ratio ``zeta`` at any step size.

    The mode's eigenvalues sit at ``arccos(zeta)`` from the negative real axis; BDF5 is stable
    only within 51.8 deg (``zeta > 0.62``), BDF4 within 73.4 deg (``zeta > 0.29``).  A stiff
    mode outside the wedge of the order in use grows whenever the step lands in the unstable
    band, and the integrator fails with repeated error-test failures.
    """
    angle = math.degrees(math.acos(min(max(zeta, 0.0), 1.0)))
    return max(q for q, alpha in BDF_STABLE_ANGLE.items() if angle < alpha or q <= 2)


def _seat_order_hint(m_disk: object, k_stop: object, c_stop: object, b: object) -> int:
    """BDF order for a disk resting on its compliant seat (a permanently engaged, stiff, lightly
    damped contact: 2.3e6 rad/s at damping ratio 0.36 in the prototype); 4 if the values are
    symbolic (graph parameters), BDF4's wedge covering damping ratios above 0.29."""
    try:
        zeta = (float(c_stop) + float(b)) / (2 * math.sqrt(float(k_stop) * float(m_disk)))
    except (TypeError, RuntimeError, ValueError):
        return 4
    return stable_bdf_order(zeta)


def check_valve(name: str, *, r: object, face_area: object, m_disk: object, k: object, preload: object,
                b: object, x_max: object, k_stop: object, c_stop: object, cd: object, gas: Gas,
                closing_force0: object, stop_width: float = 2e-6, quasi_static: bool = False,
                reg: float = 1e-4) -> BondGraph:
    """A spring-loaded disk check valve, thesis eq 23, 25-26: the "nonlinear check-valve TF".

    The disk (mass ``m_disk``) is pushed open by the upstream pressure on ``face_area`` and
    closed by the downstream pressure and a preloaded spring (``preload`` = cracking pressure
    x face area, force at zero lift); its lift is limited to ``[0, x_max]`` by two compliant
    stops; the orifice area is ``2 pi r y`` (eq 26).  With ``quasi_static=True`` the lift is the
    static equilibrium, clamped smoothly, instead of the disk dynamics (eq 25).

    Exposed ports: ``inlet``, ``outlet`` (fluid), and for the dynamic valve ``face_in``,
    ``face_out`` (volume-flow ports that couple the disk face to the upstream and downstream
    volumes' walls).
    ``closing_force0`` is the net closing force at t = 0, used to start the disk in
    equilibrium on its seat.
    """
    if quasi_static:
        return one_way_orifice(name, a_max=2 * cs.pi * r * x_max, p_crack=preload / face_area,
                               dp_full=k * x_max / face_area, cd=cd, gas=gas, reg=reg)
    g = BondGraph(name)
    # the disk rests on its stiff seat for most of an event: cap the integrator's BDF order so
    # that its seat mode stays inside the method's stability wedge (1 of 300 prototype design
    # points failed with CV_ERR_FAILURE at BDF5, see docs/reliability.md)
    _add_spring_loaded_body(g, "disk", m=m_disk, area=face_area, k=k, preload=preload, b=b, x_max=x_max,
                            k_stop=k_stop, c_stop=c_stop, closing_force0=closing_force0,
                            stop_width=stop_width, lower="face_up", upper="face_down",
                            seat_max_order=_seat_order_hint(m_disk, k_stop, c_stop, b))
    g.add(Orifice("orifice", area_law=lambda v: 2 * cs.pi * r * ramp(v("disk.z"), stop_width), cd=cd,
                  reg=reg, **gas))
    g.expose("face_up.p2", "face_in")
    g.expose("face_down.p2", "face_out")
    g.expose("orifice.a", "inlet")
    g.expose("orifice.b", "outlet")
    return g


#: the cell's values that a caller may give directly, replacing what the groups derive
CELL_VALUES = ("D", "m_ball", "b", "g_acc", "L1", "h_vent", "A_vent", "z_ceiling", "V1_0", "V2_0", "p_atm", "T0",
               "A_leak", "cd", "k_stop", "c_floor", "c_ceiling", "stop_width")


def _cell_values(tube: TubeGeometry, ball: Ball, stops: Stops, ambient: Ambient, leak: Leak,
                 explicit: Mapping[str, object], name: str) -> dict:
    """The cell's low-level values: derived from the groups, replaced one by one by ``explicit``."""
    unknown = sorted(set(explicit) - set(CELL_VALUES))
    if unknown:
        raise ParameterError(f"ball_tube_cell '{name}': unknown argument(s) {unknown}; give groups (tube=, ball=, "
                             f"stops=, gas=, ambient=, leak=) or any of {', '.join(CELL_VALUES)}")
    m = explicit.get("m_ball", ball.mass(explicit.get("D", tube.D)))
    v = {"D": tube.D, "m_ball": m, "b": ball.b, "g_acc": ball.g, "L1": tube.L1, "h_vent": tube.h_vent,
         "A_vent": tube.A_vent, "z_ceiling": tube.z_ceiling, "V1_0": tube.V1_0, "V2_0": tube.V2_0,
         "p_atm": ambient.p_atm, "T0": ambient.T0, "A_leak": leak.A_leak, "cd": leak.cd, "k_stop": stops.k,
         "c_floor": stops.damping(stops.e_floor, m), "c_ceiling": stops.damping(stops.e_ceiling, m),
         "stop_width": stops.width}
    v.update(explicit)
    return v


def ball_tube_cell(name: str, *, tube: TubeGeometry = TubeGeometry(), ball: Ball = Ball(), stops: Stops = Stops(),
                   gas: Gas | GasProperties = GasProperties(), ambient: Ambient = Ambient(), leak: Leak = Leak(),
                   vent: str = "slot", face: bool = True, reg: float = 1e-4, p1_0: object = None,
                   inlet: bool = True, slug_length: object = None, **explicit: object) -> BondGraph:
    """The ball-in-tube "inertance + vent" cell: the PBC's inductor and switch.

    A ball (mass ``m_ball``, damping ``b``, gravity; thesis eq 1-2) divides a tube of area
    ``A = pi D^2/4`` into V1 below (``V1_0 + A z``, eq 3-4) and V2 above (``V2_0 - A z``,
    eq 5-6).  A vent slot of height ``h_vent`` starting at ``L1`` joins the volume on each side
    of the ball's equator to atmosphere (eq 20-22): with ``vent="slot"`` the area below the
    equator is ``A_vent * clamp((z + D/2 - L1)/h_vent)`` (the rest above it); with
    ``vent="step"`` the whole area switches at ``z_vent = L1 - D/2`` (eq 22), regularised over
    0.1 mm.  A leak ``A_leak`` joins V1 and V2 (eq 19, 24).  Floor (z = 0) and ceiling
    (``z_ceiling``) are compliant, damped end stops.

    V1 starts at ``p1_0`` (default ``p_atm``), V2 at ``p_atm``, both at ``T0``.

    With ``slug_length`` the moving body is a cylindrical slug of that length instead of a
    ball (``z`` its bottom face): the slot vents V2 until the slug's top face passes it, is
    covered while the slug passes, and vents V1 once the bottom face has passed (the slot
    laws of eq 20-22 applied to the two faces instead of the ball's equator).

    Parameters
    ----------
    name : str
    tube, ball, stops, gas, ambient, leak : parameter groups (:mod:`pbc_bond.components.groups`)
        Defaults: the Chapter III prototype's, so ``ball_tube_cell("cell")`` is its cell; change
        only what differs, e.g. ``tube=TubeGeometry(L2=0.12)``.  ``gas`` may also be a mapping
        ``{"gamma", "R", "cp"}``.
    **explicit
        Any of :data:`CELL_VALUES` (SI floats or casadi expressions of the parent graph's
        parameters), replacing the value the groups give: ``z_ceiling``, ``V1_0`` and ``V2_0``
        for another geometry, ``c_floor``/``c_ceiling`` as damping coefficients, ``b`` as a
        graph parameter...

    Exposed ports: ``inlet`` (V1, fluid; omitted with ``inlet=False``, when V1 itself holds the
    exhaust gas as in Chapter II), ``outlet`` (V2, fluid) and, if ``face``, ``face`` (V2's wall,
    for a check-valve disk).

    Examples
    --------
    >>> from pbc_bond.components.compounds import ball_tube_cell
    >>> from pbc_bond.components.groups import TubeGeometry
    >>> cell = ball_tube_cell("cell")                        # the prototype's cell (Table 3-2 defaults)
    >>> sorted(cell.exposed)                                 # fluid ports inlet/outlet, the ball's face
    ['face', 'inlet', 'outlet']
    >>> longer = ball_tube_cell("cell", tube=TubeGeometry(L2=0.12))   # change only what differs
    >>> "cell.ball" in longer.elements or "ball" in longer.elements
    True
    """
    v = _cell_values(tube, ball, stops, ambient, leak, explicit, name)
    gas = gas.as_kwargs() if isinstance(gas, GasProperties) else gas
    D, L1, h_vent, A_vent, p_atm, T0, cd = (v[k] for k in ("D", "L1", "h_vent", "A_vent", "p_atm", "T0", "cd"))
    k_stop, stop_width = v["k_stop"], v["stop_width"]
    A = cs.pi * D**2 / 4
    g = BondGraph(name)
    if vent not in ("slot", "step"):
        raise ValueError(f"ball_tube_cell '{name}': vent must be 'slot' or 'step', not {vent!r}")
    width = h_vent if vent == "slot" else 1e-4
    shift = 0.0 if vent == "slot" else 0.5

    def opened(edge):  # fraction of the slot below the body's edge at height z + edge
        return lambda v: clamp01((v("ball.z") + edge - L1) / width + shift, 1e-3)

    if slug_length is None:
        to_v1 = opened(D / 2)  # the ball's equator splits the slot between V1 and V2
        to_v2 = lambda v: 1 - to_v1(v)
    else:
        to_v1 = opened(0.0)  # below the slug's bottom face: V1
        to_v2 = lambda v: 1 - opened(slug_length)(v)  # above its top face: V2
    v2wall = Zero("V2wall", VOLUME_FLOW)
    _add_sliding_body(
        g, Mass("ball", m=v["m_ball"], g=v["g_acc"]), v["b"], A, "area1", "area2",
        parts=(EndStop("floor", gap=0.0, k=k_stop, c=v["c_floor"], width=stop_width, direction=-1.0),
               EndStop("ceiling", gap=v["z_ceiling"], k=k_stop, c=v["c_ceiling"], width=stop_width, direction=1.0)))
    g.add(
        v2wall,
        GasVolume("V1", ("inlet", "vent", "leak") if inlet else ("vent", "leak"), wall=True, V0=v["V1_0"],
                  p0=p_atm if p1_0 is None else p1_0, T0=T0, **gas),
        GasVolume("V2", ("vent", "leak", "outlet"), wall=True, V0=v["V2_0"], p0=p_atm, T0=T0, **gas),
        Orifice("leak", area=v["A_leak"], cd=cd, reg=reg, **gas),
        Orifice("vent1", area_law=lambda v: A_vent * to_v1(v), cd=cd, reg=reg, **gas),
        Orifice("vent2", area_law=lambda v: A_vent * to_v2(v), cd=cd, reg=reg, **gas),
        PressureSource("atm1", p=p_atm, T=T0),
        PressureSource("atm2", p=p_atm, T=T0),
    )
    g.connect("V1.wall", "area1.p2")
    g.connect("area2.p2", "V2wall")
    g.connect("V2wall", "V2.wall")
    g.connect("V1.leak", "leak.a")
    g.connect("leak.b", "V2.leak")
    g.connect("V1.vent", "vent1.a")
    g.connect("vent1.b", "atm1")
    g.connect("V2.vent", "vent2.a")
    g.connect("vent2.b", "atm2")
    if inlet:
        g.expose("V1.inlet", "inlet")
    g.expose("V2.outlet", "outlet")
    if face:
        g.expose(("V2wall", v2wall.grow_port()), "face")
    return g
