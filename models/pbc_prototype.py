"""The Chapter III pneumatic boost converter prototype, assembled as a bond graph.

Exhaust chamber (piston + tubing 1, at supply pressure) -> solenoid orifice -> tubing 2 (at
atmosphere) -> inlet orifice -> ball-in-tube cell (V1 | ball | V2, vent, leak) -> check valve
-> tank (500 cc + adjuster + tubing, at supply pressure).  Thesis Fig 3-2/3-3, Table 3-2,
Appendix B.  Only the public API of pbc_bond is used.

Named outputs per event (:func:`event_outputs`): tank pressure rise, reclaimed energy
(eq 29) and the enthalpy the check valve actually passed, exhaust energy (eq 32), efficiency
(eq 34), and the full energy ledger.
"""
from __future__ import annotations

import math
from functools import lru_cache
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from pbc_bond import BondGraph, Model, simulate
from pbc_bond.cache import compiled
from pbc_bond.components.compounds import ball_tube_cell, check_valve, one_way_orifice
from pbc_bond.components.generic import TF, One
from pbc_bond.components.mechanical import Damper, EndStop, Mass, restitution_damping
from pbc_bond.components.pneumatic import (GasVolume, Orifice, PressureSource, adiabatic_compression_work,
                                           adiabatic_expansion_energy)
from pbc_bond.domains import TRANSLATION, VOLUME_FLOW
from pbc_bond.errors import ParameterError
from pbc_bond.params import load_parameters
from pbc_bond.units import psig_to_pa

PARAMETER_FILE = Path(__file__).with_name("parameters") / "pbc_prototype.toml"


@lru_cache(maxsize=None)
def parameters(path: Path = PARAMETER_FILE):
    """The parameter file, in SI (read once).  Another file than the shipped one must have its
    every entry, each of the same dimension (checked when it is loaded)."""
    if Path(path) != PARAMETER_FILE:
        return load_parameters(path, like=parameters(PARAMETER_FILE))
    return load_parameters(path)


@dataclass(frozen=True)
class PrototypeOptions:
    """Named modelling choices where the thesis does not pin the model down.

    Attributes
    ----------
    cd_on : str
        Which areas eq 9's discharge coefficient c_d = 0.8 multiplies.  ``"geometric"``
        (default): the areas taken from geometry (vent slot, leak gap, check-valve curtain
        2 pi r y), not the "effective" areas derived from flow coefficients C_v by eq 13
        (solenoid, inlet), which already contain the discharge losses.  ``"all"``: every area
        (eq 9 read literally).  ``"none"``: no area.
    leak_area : str
        ``"appendix"``: 1.6*0.99 mm^2 (App. B, = Table 3-2's 1.60 mm^2); ``"gap_inch"``: eq 24
        with a radial gap of 0.00105 inch; ``"gap_mm"``: eq 24 with 0.00105 mm as printed.
    vent : str
        ``"slot"`` (area shared across the 3.175 mm slot as the equator passes) or ``"step"``
        (eq 20-22 switch at z_vent = L1 - D/2).
    check_valve : str
        ``"dynamic"`` (eq 25-26 disk dynamics), ``"quasi_static"`` (the disk's static
        equilibrium), or ``"ideal"``: a diagnostic valve, not the rig's, that opens fully
        (``A_cv_max``) within 100 Pa above the cracking pressure (the idealisation of
        :mod:`pbc_bond.models.bound`).
    cp_law : str
        ``"cp"``: eq 7 with (gamma-1) c_p, c_p = 1012 J/(kg K) (thesis); ``"gamma_R"``:
        c_p = gamma R/(gamma-1), thermodynamically consistent with the ideal gas.
    body : str
        ``"ball"`` (the prototype) or ``"slug"``: the thesis's alternative inertia, a cylinder
        of ``L_slug`` and ``rho_slug`` (parameter file) in the same tube, with the ball's leak
        and damping unless given (graph parameters ``A_leak``, ``b``).
    drive : str
        ``"orifices"`` (default): App. B's chain, exhaust chamber (piston + tubing 1, at supply
        pressure) -> solenoid -> tubing 2 (at atmosphere) -> inlet -> V1, with the Table 3-2
        effective areas (and eq 15's m_exhaust into V1).  ``"eq3"``: eq 3 read literally,
        ``V1 = A z + V_exhaust`` with V_exhaust "the volume of the piston chamber being exhausted
        in addition to any dead volume in the valve, tubing, or boost converter": one volume
        under the ball, all at supply pressure ("all volumes initiate at atmospheric pressure
        except for the discharging exhaust volume"), no restriction before the ball.
        ``"eq18"``: eq 18 read literally, ``m_exhaust = A_exhaust psi(P_exhaust, P1)``: the
        exhaust chamber feeds V1 through the solenoid's effective area alone; tubing 2 and the
        bottom dead volumes belong to V1 (eq 3's "dead volume in the valve, tubing"), at
        atmosphere, and the inlet area of Table 3-2, which no equation uses, is not applied.
    exhaust : str
        ``"fixed"`` (default): the exhausting chamber is a fixed volume (piston chamber + tubing
        1) at supply pressure that empties through the solenoid, as eq 3/15/32 treat it.
        ``"piston"``: the rig's actuator.  "A 4-way solenoid valve ... controls the actuation of
        a 2-way pneumatic cylinder ... and routes the exhaust to the pneumatic boost converter"
        (III.A): the same valve that opens the exhaust path feeds the supply to the cylinder's
        other chamber, and the piston (mass ``m_piston``, viscous seal friction ``b_piston``,
        graph parameters) sweeps the exhausting chamber while it drains, so the exhaust
        pressure is held up for as long as the piston moves.  The drive chamber starts at
        atmosphere (``V_drive_dead``: the valve-to-cylinder tubing, as long as tubing 1) and
        fills through an orifice of the solenoid's area; the piston stops at the end of its
        152.4 mm stroke.  Eq 32's exhaust energy, the thesis's efficiency reference, is not
        changed: it counts the chamber's gas only.
    """

    cd_on: str = "geometric"
    leak_area: str = "appendix"
    vent: str = "slot"
    check_valve: str = "dynamic"
    cp_law: str = "cp"
    body: str = "ball"
    drive: str = "orifices"
    exhaust: str = "fixed"


#: the ideal check valve's full opening, Pa above the cracking pressure
IDEAL_VALVE_DP = 100.0

# graph-level (symbolic) parameters: can be swept and fitted without recompiling
SYMBOLIC = ("p_supply", "p_tank0", "L2", "b", "A_leak", "A_vent", "A_sol", "A_inlet", "A_cv_max", "e_ceiling", "c_d",
            "m_piston", "b_piston")


def build(options: PrototypeOptions = PrototypeOptions(), parameter_file: Path = PARAMETER_FILE) -> BondGraph:
    """Assemble the prototype bond graph.

    Graph-level parameters (SI): ``p_supply`` (supply pressure, absolute, also the initial
    exhaust pressure), ``p_tank0`` (initial tank pressure), ``L2``, ``b``, ``A_leak``,
    ``A_vent``, ``A_sol``, ``A_inlet``, ``A_cv_max``, ``e_ceiling``, ``c_d``.
    """
    P = parameters(parameter_file)
    v = lambda k: P[k].value
    g = BondGraph("pbc")
    p_supply = g.param("p_supply", psig_to_pa(80.0), "Pa", (v("P_atm") * 1.0001, 5e6),
                       "supply pressure, absolute (initial exhaust and line pressure)")
    p_tank0 = g.param("p_tank0", psig_to_pa(80.0), "Pa", (v("P_atm"), 5e6), "initial tank pressure, absolute")
    D = v("D")
    L2 = g.param("L2", v("L2"), "m", (D - v("h_vent") + 1e-4, 1.0),
                 "vent-to-top length; the ball (D) must fit above the vent slot")
    b = g.param("b", v("b"), "N s/m", (0.0, 10.0), "effective ball damping (eq 1, 35)")
    if options.leak_area == "appendix":
        a_leak0 = v("A_leak")
    elif options.leak_area in ("gap_inch", "gap_mm"):
        gap = P["R_gap"].raw * (0.0254 if options.leak_area == "gap_inch" else 1e-3)
        a_leak0 = math.pi / 4 * ((D + 2 * gap) ** 2 - D**2)  # eq 24
    else:
        raise ParameterError(f"option leak_area must be appendix|gap_inch|gap_mm, not {options.leak_area!r}")
    A_leak = g.param("A_leak", a_leak0, "m^2", (0.0, 1e-4), "leak area around the ball")
    A_vent = g.param("A_vent", v("A_vent"), "m^2", (1e-7, math.pi * D**2 / 4), "total vent area (App. B)")
    A_sol = g.param("A_sol", v("A_sol"), "m^2", (1e-8, 1e-4), "effective solenoid area (from its C_v, eq 13)")
    A_inlet = g.param("A_inlet", v("A_inlet"), "m^2", (1e-8, 1e-4), "effective inlet area (from its C_v, eq 13)")
    A_cv_max = g.param("A_cv_max", v("A_cv_max"), "m^2", (1e-8, 1e-4),
                       "check valve's maximum effective area (App. B, from its C_v, eq 13)")
    e_ceiling = g.param("e_ceiling", v("e_ceiling"), "1", (0.01, 1.0), "ball/ceiling restitution")
    c_d = g.param("c_d", v("c_d"), "1", (0.05, 1.0), "discharge coefficient")
    if options.cd_on not in ("geometric", "all", "none"):
        raise ParameterError(f"option cd_on must be geometric|all|none, not {options.cd_on!r}")
    cd_geo = 1.0 if options.cd_on == "none" else c_d  # vent, leak, check valve
    cd_eff = c_d if options.cd_on == "all" else 1.0  # C_v-derived solenoid and inlet areas
    gam, R = v("gamma"), v("R_air")
    cp = v("cp_air") if options.cp_law == "cp" else gam * R / (gam - 1)
    gas = {"gamma": gam, "R": R, "cp": cp}
    T0, p_atm = v("T_room"), v("P_atm")

    # geometry (App. B)
    A = math.pi * D**2 / 4
    h = v("h_vent")
    L_total = v("L1") + L2 + h
    if options.body == "ball":
        V_body = 4 / 3 * math.pi * (D / 2) ** 3
        V_bb = 1 / 3 * math.pi * (D / 2) ** 3  # App. B: the ball's lower cap below z = 0
        L_body, m_ball, slug = D, v("rho_steel") * math.pi / 6 * D**3, None
    elif options.body == "slug":
        L_body = slug = v("L_slug")
        V_body, V_bb = A * L_body, 0.0
        m_ball = v("rho_slug") * A * L_body
    else:
        raise ParameterError(f"option body must be ball|slug, not {options.body!r}")
    V_pbc = A * L_total + v("V_dead_top") - V_body - V_bb
    A_tub = math.pi * v("R_tubing") ** 2
    V_exhaust = math.pi / 4 * v("D_piston") ** 2 * v("L_piston") + A_tub * v("L_tubing1")
    V_tank = v("V_tank_vessel") + math.pi / 4 * v("D_adjuster") ** 2 * v("L_adjuster") + A_tub * v("L_tank_tubing")

    if options.drive not in ("orifices", "eq3", "eq18"):
        raise ParameterError(f"option drive must be orifices|eq3|eq18, not {options.drive!r}")
    eq3 = options.drive == "eq3"
    V1_0 = v("V_dead_bot") + V_bb + (V_exhaust + A_tub * v("L_tubing2") if eq3 else 0.0)
    if options.drive == "eq18":  # tubing 2 is dead volume of V1 (eq 3's wording), fed through A_exhaust
        V1_0 += A_tub * v("L_tubing2")
    k_stop = v("k_ball_stop")
    cell = ball_tube_cell(
        "cell", D=D, m_ball=m_ball, b=b, g_acc=v("g"), L1=v("L1"), h_vent=h, A_vent=A_vent,
        z_ceiling=L_total - L_body, V1_0=V1_0, V2_0=V_pbc, p_atm=p_atm, T0=T0,
        p1_0=p_supply if eq3 else None, inlet=not eq3,
        A_leak=A_leak, cd=cd_geo, gas=gas, k_stop=k_stop,
        c_floor=restitution_damping(v("e_floor"), k_stop, m_ball),
        c_ceiling=restitution_damping(e_ceiling, k_stop, m_ball),
        vent=options.vent, face=options.check_valve == "dynamic", slug_length=slug,
    )
    valve = _check_valve(P, options, A_cv_max, p_tank0, cd_geo, gas)
    dyn = options.check_valve == "dynamic"
    g.add(GasVolume("tank", ("in",), wall=dyn, V0=V_tank, p0=p_tank0, T0=T0, **gas), cell, valve)
    if options.exhaust not in ("fixed", "piston"):
        raise ParameterError(f"option exhaust must be fixed|piston, not {options.exhaust!r}")
    if eq3 and options.exhaust == "piston":
        raise ParameterError("option exhaust='piston' needs a solenoid path: use drive='orifices' or 'eq18'")
    if not eq3:
        _add_exhaust_chain(g, P, options, p_supply, V_exhaust, A_sol, A_inlet, cd_eff, gas)
    g.connect("cell.outlet", "cv.inlet")
    g.connect("cv.outlet", "tank.in")
    if dyn:
        g.connect("cell.face", "cv.face_in")
        g.connect("cv.face_out", "tank.wall")
    g.meta = {"V_tank": V_tank, "V_exhaust": V_exhaust, "gamma": gam, "P_atm": p_atm, "A": A,
              "m_ball": m_ball, "options": asdict(options)}
    return g


def _check_valve(P, options: PrototypeOptions, A_cv_max, p_tank0, cd_geo, gas: dict) -> BondGraph:
    """The check valve (App. B, eq 25-26): the disk, its static equilibrium, or the ideal valve."""
    v = lambda k: P[k].value
    if options.check_valve not in ("dynamic", "quasi_static", "ideal"):
        raise ParameterError(f"option check_valve must be dynamic|quasi_static|ideal, not {options.check_valve!r}")
    if options.check_valve == "ideal":
        return one_way_orifice("cv", a_max=A_cv_max, p_crack=v("P_crack"), dp_full=IDEAL_VALVE_DP, cd=cd_geo, gas=gas)
    r_cv = v("r_cv")
    A_cs = math.pi * r_cv**2
    m_cv = math.pi * v("R_disk") ** 2 * v("t_disk") * v("rho_disk")
    k_cv, k_cvs = v("k_cv"), v("k_cv_stop")
    return check_valve(
        "cv", r=r_cv, face_area=A_cs, m_disk=m_cv, k=k_cv, preload=v("P_crack") * A_cs,
        b=2 * v("zeta_cv") * math.sqrt(k_cv * m_cv), x_max=A_cv_max / (2 * math.pi * r_cv), k_stop=k_cvs,
        c_stop=restitution_damping(v("e_cv_stop"), k_cvs, m_cv), cd=cd_geo, gas=gas,
        closing_force0=v("P_crack") * A_cs + A_cs * (p_tank0 - v("P_atm")),
        quasi_static=options.check_valve == "quasi_static",
    )


def _add_exhaust_chain(g: BondGraph, P, options: PrototypeOptions, p_supply, V_exhaust, A_sol, A_inlet,
                       cd_eff, gas: dict) -> None:
    """Exhaust chamber -> solenoid -> (eq18: V1 | orifices: tubing 2 -> inlet -> V1), with the
    actuator's piston behind the chamber for ``exhaust="piston"``."""
    v = lambda k: P[k].value
    T0, p_atm = v("T_room"), v("P_atm")
    piston = options.exhaust == "piston"
    g.add(GasVolume("exhaust", ("out",), wall=piston, V0=V_exhaust, p0=p_supply, T0=T0, **gas),
          Orifice("solenoid", area=A_sol, cd=cd_eff, **gas))
    if piston:
        _add_actuator(g, P, p_supply, A_sol * cd_eff, gas)
    g.connect("exhaust.out", "solenoid.a")
    if options.drive == "eq18":
        g.connect("solenoid.b", "cell.inlet")
        return
    g.add(GasVolume("tubing2", ("in", "out"), V0=math.pi * v("R_tubing") ** 2 * v("L_tubing2"), p0=p_atm, T0=T0,
                    **gas),
          Orifice("inlet", area=A_inlet, cd=cd_eff, **gas))
    g.connect("solenoid.b", "tubing2.in")
    g.connect("tubing2.out", "inlet.a")
    g.connect("inlet.b", "cell.inlet")


def _add_actuator(g: BondGraph, P, p_supply, a_valve, gas: dict) -> None:
    """The exhausting cylinder's piston and drive chamber (option ``exhaust="piston"``).

    supply -> valve (area ``a_valve``) -> drive chamber | piston | exhaust chamber: the piston
    (graph parameters ``m_piston``, ``b_piston``) on a 1-junction with its seal friction and
    two area transformers (bore ``D_piston``), stopped at z = 0 and at the end of its stroke.
    """
    v = lambda k: P[k].value
    A_p = math.pi / 4 * v("D_piston") ** 2
    m_p = g.param("m_piston", v("m_piston"), "kg", (1e-3, 10.0), "actuator piston and rod mass")
    b_p = g.param("b_piston", v("b_piston"), "N s/m", (0.0, 1e3), "actuator seal friction, viscous")
    k = v("k_ball_stop")
    T0, p_atm = v("T_room"), v("P_atm")
    V_drive = math.pi * v("R_tubing") ** 2 * v("L_tubing1")
    g.add(PressureSource("supply", p=p_supply, T=T0), Orifice("valve_p", area=a_valve, **gas),
          GasVolume("drive", ("in",), wall=True, V0=V_drive, p0=p_atm, T0=T0, **gas),
          One("piston_j", TRANSLATION), Mass("piston", m=m_p, g=0.0), Damper("piston_seal", b_p),
          EndStop("piston_start", gap=0.0, k=k, c=restitution_damping(0.3, k, v("m_piston")), width=1e-5, direction=-1.0),
          EndStop("piston_end", gap=v("L_piston") * 0.98, k=k, c=restitution_damping(0.3, k, v("m_piston")), width=1e-5,
                  direction=1.0),
          TF("piston_drive", TRANSLATION, VOLUME_FLOW, m=A_p), TF("piston_exhaust", TRANSLATION, VOLUME_FLOW, m=A_p))
    g.connect("supply", "valve_p.a")
    g.connect("valve_p.b", "drive.in")
    for el in ("piston", "piston_seal", "piston_start", "piston_end"):
        g.connect("piston_j", el)
    g.connect("drive.wall", "piston_drive.p2")
    g.connect("piston_drive.p1", "piston_j")
    g.connect("piston_j", "piston_exhaust.p1")
    g.connect("piston_exhaust.p2", "exhaust.wall")


# ------------------------------------------------------------------------ model cache & outputs
def model(options: PrototypeOptions = PrototypeOptions()) -> Model:
    """The compiled prototype (one per option set, in :mod:`pbc_bond.cache`)."""
    return compiled(("pbc_prototype", options), lambda: Model(build(options)))


def exhaust_energy(p_exhaust: float, V_exhaust: float, p_atm: float, gamma: float) -> float:
    """Potential energy of the exhaust gas, thesis eq 32 (= eq 14 of Chapter II)."""
    return adiabatic_expansion_energy(p_exhaust, V_exhaust, p_atm, gamma)


@dataclass
class EventResult:
    supply_pa: float
    L2: float
    b: float
    dP_tank: float  # Pa
    E_reclaimed: float  # J, eq 29
    H_check_valve: float  # J, enthalpy passed by the check valve
    E_exhaust: float  # J, eq 32
    efficiency: float  # eq 34 (fraction)
    ledger: object
    result: object = field(repr=False, default=None)


def check_inputs(supply_pa: float, L2: float, b: float) -> None:
    """Bad input gets an error naming the parameter and its allowed range."""
    P = parameters()
    D, h, p_atm = P["D"].value, P["h_vent"].value, P["P_atm"].value
    if not supply_pa > p_atm:
        raise ParameterError(f"supply pressure {supply_pa/1e3:.4g} kPa abs is not above atmosphere "
                             f"({p_atm/1e3:.4g} kPa): give a supply in ({p_atm/1e3:.4g}, 5000] kPa abs")
    if not L2 > D - h:
        raise ParameterError(f"L2 = {L2*1e3:.4g} mm is too short for the {D*1e3:.4g} mm ball: "
                             f"L2 must exceed D - h_vent = {(D-h)*1e3:.4g} mm (allowed range "
                             f"({(D-h)*1e3:.4g}, 1000] mm)")
    if b < 0:
        raise ParameterError(f"damping b = {b} N s/m is negative: allowed range [0, 10] N s/m")


def event_conditions(supply_pa: float, L2: float) -> dict[str, float]:
    """The parameters of one reclamation event from rest (SI): the supply pressure, the tank
    starting at it (each event of Table 3-3 starts from a tank at supply, III.D) and ``L2``."""
    return {"p_supply": supply_pa, "p_tank0": supply_pa, "L2": L2}


def run_event(supply_pa: float, L2: float, b: float = 0.26, p_tank0: float | None = None,
              options: PrototypeOptions = PrototypeOptions(), t_end: float = 0.4, n_out: int = 801,
              extra: dict | None = None, rtol: float = 1e-9) -> EventResult:
    """Simulate one reclamation event from rest and compute its named outputs."""
    check_inputs(supply_pa, L2, b)
    m = model(options)
    params = {**event_conditions(supply_pa, L2), "b": b}
    if p_tank0 is not None:
        params["p_tank0"] = p_tank0
    params.update(extra or {})
    res = simulate(m, t_end, n_out=n_out, params=params, rtol=rtol, atol=rtol)
    meta = m.graph.meta
    p_tank = res["tank.p"]
    dP = float(p_tank[-1] - p_tank[0])
    E_rec = dP * meta["V_tank"] / (meta["gamma"] - 1)
    E_exh = exhaust_energy(supply_pa, meta["V_exhaust"], meta["P_atm"], meta["gamma"])
    return EventResult(supply_pa, L2, b, dP, E_rec, float(res["cv.orifice.H_passed"][-1]), E_exh,
                       E_rec / E_exh, res.ledger(), res)


def run_actuations(supply_pa: float, L2: float, b: float = 0.26, n: int = 6,
                   options: PrototypeOptions = PrototypeOptions(), **kw) -> list[EventResult]:
    """The experimental protocol: ``n`` consecutive events, ball reset, tank *not* reset."""
    out = []
    p_tank = supply_pa
    for _ in range(n):
        ev = run_event(supply_pa, L2, b, p_tank0=p_tank, options=options, **kw)
        out.append(ev)
        p_tank = float(ev.result["tank.p"][-1])
    return out


def upstroke_budget(L2: float, supply_pa: float | None = None, b: float = 0.26,
                    options: PrototypeOptions = PrototypeOptions()) -> dict:
    """Energy budget of one event's first upstroke (docs/reproduction.md §2.2).

    At the first output point after V2 is sealed (the ball's equator, or the slug's top,
    past the vent slot): the body's kinetic energy, V2's volume and pressure, and the adiabatic
    work that brings that gas to the supply pressure; over the event, the energy reclaimed
    (eq 29) and the damper's loss; from sealing to the first stop, the work V1 does on the body
    and the body on V2, and V2's peak pressure.  Integrals on the output grid (0.5 ms: +-5 %).
    """
    P = parameters()
    D, L1, h, gam = P["D"].value, P["L1"].value, P["h_vent"].value, P["gamma"].value
    supply_pa = psig_to_pa(80.0) if supply_pa is None else supply_pa
    ev = run_event(supply_pa, L2, b, options=options)
    r, meta = ev.result, model(options).graph.meta
    A, m = meta["A"], meta["m_ball"]
    top = D / 2 if options.body == "ball" else P["L_slug"].value
    t, z, vel = r.t, r["cell.ball.z"], r["cell.ball.p"] / m
    seal = int(np.argmax(z + top >= L1 + h))
    stop = seal + int(np.argmax(vel[seal:] <= 0))
    sl = slice(seal, stop + 1)
    p0, V2 = float(r["cell.V2.p"][seal]), float(r["cell.V2.V"][seal])
    return {"L2_mm": 1e3 * L2, "KE_seal_J": 0.5 * m * float(vel[seal]) ** 2, "V2_seal_cc": 1e6 * V2,
            "p2_seal_kPa": p0 / 1e3,
            "W_adiabatic_J": adiabatic_compression_work(p0, V2, supply_pa, gam),
            "E_reclaimed_J": ev.E_reclaimed, "damper_J": ev.ledger.dissipated["cell.damper"],
            "W_V1_on_ball_J": float(np.trapezoid(r["cell.V1.p"][sl] * A * vel[sl], t[sl])),
            "W_ball_on_V2_J": float(np.trapezoid(r["cell.V2.p"][sl] * A * vel[sl], t[sl])),
            "p2_peak_kPa": float(np.max(r["cell.V2.p"][sl])) / 1e3}

