"""Pneumatic converters composed from the PBC's parts: a buck-boost that draws a vacuum.

The electrical buck-boost (supply -> switch -> node; inductor node -> ground; diode from the
output to the node) inverts its input.  Its pneumatic twin, assembled from the same compounds
as the prototype (:func:`~pbc_bond.components.compounds.ball_tube_cell`,
:func:`~pbc_bond.components.compounds.check_valve`,
:func:`~pbc_bond.components.compounds.switched_valve`):

* **switch**: a valve from the exhaust/supply line into a small manifold (the node), opened by a
  PWM clock;
* **inductor**: the ball in its tube, driven by the manifold pressure from below against
  atmosphere-vented air above;
* **diode**: a check valve from the load volume into the manifold;
* the vent at the top of the ball's stroke is the inductor's return path to "ground"
  (atmosphere): a ball cannot carry a steady flow, so the gas it pulls out of the load is
  dumped when the ball passes the vent;
* a **reset valve** (a second switched valve, manifold -> atmosphere, open late in each
  period) lets the gas trapped below the ball out so that gravity returns it to the floor for
  the next stroke (without it the ball floats on that air at the vent).

When the valve closes, the ball coasts on, the gas below it expands below atmosphere, and the
check valve lets the load's gas follow: the load is driven below atmosphere while the energy
comes from the supply (the exhaust).  Parameters: ``parameters/pneumatic_buck_boost.toml``
and, for the ball, tube and valves, the prototype's file.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from pbc_bond import BondGraph, simulate
from pbc_bond.components.compounds import ball_tube_cell, check_valve, coupling_piston, switched_valve
from pbc_bond.components.groups import Ambient, Ball, Leak, Stops, TubeGeometry
from pbc_bond.components.mechanical import restitution_damping
from pbc_bond.components.pneumatic import GasColumn, GasVolume, Orifice, PressureSource
from pbc_bond.components.signals import pwm
from pbc_bond.params import load_parameters, merge_overrides

from . import pbc_prototype as pp

PARAMETER_FILE = Path(__file__).with_name("parameters") / "pneumatic_buck_boost.toml"
CUK_PARAMETER_FILE = Path(__file__).with_name("parameters") / "pneumatic_cuk.toml"


@lru_cache(maxsize=None)
def cuk_parameters() -> dict[str, float]:
    """The Ćuk's own values (SI), on top of :func:`parameters`."""
    return {k: e.value for k, e in load_parameters(CUK_PARAMETER_FILE).items()}


@lru_cache(maxsize=None)
def parameters() -> dict[str, float]:
    """This converter's values and the prototype's, in SI."""
    out = {k: e.value for k, e in pp.parameters().items()}
    out.update({k: e.value for k, e in load_parameters(PARAMETER_FILE).items()})
    return out


def _values(name: str, overrides: dict, extra: dict | None = None) -> dict:
    v = dict(parameters())
    v.update(extra or {})
    return merge_overrides(v, overrides, f"pneumatic {name}")


def _gas(v: dict) -> dict:
    return {"gamma": v["gamma"], "R": v["R_air"], "cp": v["cp_air"]}


def _add_ball_drive(g: BondGraph, v: dict, node_ports: tuple[str, ...], face: bool) -> None:
    """The inductor and switch both converters share: the PBC's ball-in-tube cell, fed from the
    supply through a PWM-switched valve into a manifold ``node`` (ports ``sw``, ``cell``,
    ``reset`` and ``node_ports``), and the reset valve that lets the gas under the ball out so
    that it falls back for the next stroke.  The tube's top (``cell.outlet``) is closed."""
    gas = _gas(v)
    T0, p_atm = v["T_room"], v["P_atm"]
    tube = TubeGeometry(D=v["D"], L1=v["L1"], L2=v["L2"], h_vent=v["h_vent"], A_vent=v["A_vent"],
                        V_dead_top=v["V_dead_top"], V_dead_bot=v["V_dead_bot"])
    cell = ball_tube_cell(
        "cell", tube=tube, ball=Ball(rho=v["rho_steel"], b=v["b"], g=v["g"]),
        stops=Stops(k=v["k_ball_stop"], e_floor=v["e_floor"], e_ceiling=v["e_ceiling"]),
        ambient=Ambient(p_atm=p_atm, T0=T0), leak=Leak(A_leak=v["A_leak"], cd=v["c_d"]), gas=gas,
        vent="slot", face=face)
    clock = pwm(v["period"], v["duty"], v["edge"])
    sw = switched_valve("sw", a_max=v["A_sol"], control=clock, cd=1.0, gas=gas)
    reset = switched_valve("reset", a_max=v["A_sol"], cd=1.0, gas=gas,
                           control=pwm(v["period"], v["reset_duty"], v["edge"], delay=v["reset_delay"] * v["period"]))
    g.add(cell, sw, reset, PressureSource("atm_reset", p=p_atm, T=T0),
          PressureSource("supply", p=v["p_supply"], T=T0),
          GasVolume("node", ("sw", *node_ports, "cell", "reset"), V0=v["V_node"], p0=p_atm, T0=T0, **gas),
          Orifice("inlet", area=v["A_inlet"], cd=1.0, **gas),
          Orifice("cap", area=0.0, **gas),  # the tube's closed top
          PressureSource("atm_top", p=p_atm, T=T0))
    g.connect("supply", "sw.inlet")
    g.connect("sw.outlet", "node.sw")
    g.connect("node.reset", "reset.inlet")
    g.connect("reset.outlet", "atm_reset")
    g.connect("node.cell", "inlet.a")
    g.connect("inlet.b", "cell.inlet")
    g.connect("cell.outlet", "cap.a")
    g.connect("cap.b", "atm_top")


def _check_valve(name: str, v: dict):
    """The prototype's check valve, quasi-static (its disk's 6.5 kHz dynamics are not what a
    converter's period of a second resolves)."""
    r_cv, A_cs = v["r_cv"], math.pi * v["r_cv"] ** 2
    m_cv = math.pi * v["R_disk"] ** 2 * v["t_disk"] * v["rho_disk"]
    k_cv = v["k_cv"]
    x_max = v["A_cv_max"] / (2 * math.pi * r_cv)
    return check_valve(name, r=r_cv, face_area=A_cs, m_disk=m_cv, k=k_cv, preload=v["P_crack"] * A_cs,
                       b=2 * v["zeta_cv"] * math.sqrt(k_cv * m_cv), x_max=x_max, k_stop=v["k_cv_stop"],
                       c_stop=0.0, cd=v["c_d"], gas=_gas(v), closing_force0=0.0, quasi_static=True)


def _add_load(g: BondGraph, v: dict, port: str) -> None:
    """The load volume to be evacuated, ``load`` (ports ``port`` and ``use``), leaking to
    atmosphere through ``use`` (the vacuum's consumer)."""
    gas, T0, p_atm = _gas(v), v["T_room"], v["P_atm"]
    g.add(GasVolume("load", (port, "use"), V0=v["V_load"], p0=p_atm, T0=T0, **gas),
          Orifice("use", area=v["A_use"], cd=1.0, **gas), PressureSource("atm_load", p=p_atm, T=T0))
    g.connect("load.use", "use.a")
    g.connect("use.b", "atm_load")


def buck_boost(**overrides: float) -> BondGraph:
    """The pneumatic buck-boost (vacuum) converter.  ``overrides``: any parameter, SI."""
    v = _values("buck_boost", overrides)
    g = BondGraph("pneumatic_buck_boost")
    _add_ball_drive(g, v, ("cv",), face=False)
    g.add(_check_valve("cv", v))
    _add_load(g, v, "cv")
    g.connect("load.cv", "cv.inlet")
    g.connect("cv.outlet", "node.cv")
    g.meta = dict(v)
    return g


def cuk(**overrides: float) -> BondGraph:
    """The pneumatic Ćuk (vacuum) converter.  ``overrides``: any parameter, SI.

    The electrical Ćuk: supply -> L1 -> node a, switch a -> ground, coupling capacitor C1
    a -> b, diode b -> ground, L2 b -> output, output capacitor and load.  From the PBC's parts:

    * **L1 and the switch**: the ball in its tube and its vent, driven as in the buck-boost
      (:func:`_add_ball_drive`); node a is the gas above the ball (V2);
    * **C1**: a free piston on a preloaded spring (:func:`~pbc_bond.components.compounds.coupling_piston`)
      whose a side is V2's wall (the cell's ``face``) and whose b side bounds node b: it passes
      volume, not gas;
    * **diode**: the prototype's check valve from node b to atmosphere;
    * **L2**: a pipe (:class:`~pbc_bond.components.pneumatic.GasColumn`) from the load to node b;
    * output capacitor and load: the load volume and its leak, as in the buck-boost.

    Each stroke: the ball passes the vent and compresses V2, the piston sweeps node b's gas out
    through the check valve; as the ball falls back V2 vents, the spring returns the piston, and
    node b, expanded, draws the load's gas in through L2.  Like the buck-boost, the ball carries
    the flow of one stroke at a time, not a steady current.
    """
    v = _values("cuk", overrides, cuk_parameters())
    gas, T0, p_atm = _gas(v), v["T_room"], v["P_atm"]
    g = BondGraph("pneumatic_cuk")
    _add_ball_drive(g, v, (), face=True)
    A_p = math.pi * v["d_piston"] ** 2 / 4
    m_p, k_p = v["m_piston"], v["k_piston"]
    piston = coupling_piston("c1", area=A_p, m=m_p, k=k_p, preload=v["p_preload"] * A_p,
                             b=2 * v["zeta_piston"] * math.sqrt(k_p * m_p), x_max=v["x_piston"],
                             k_stop=v["k_piston_stop"],
                             c_stop=restitution_damping(v["e_piston_stop"], v["k_piston_stop"], m_p))
    rho0 = p_atm / (v["R_air"] * T0)
    L, d = v["L_column"], v["d_column"]
    poiseuille = 128 * v["mu_air"] * L / (math.pi * d**4)  # laminar pipe resistance, Pa s/m^3
    g.add(piston, _check_valve("cv", v), PressureSource("atm_cv", p=p_atm, T=T0),
          GasVolume("nodeb", ("cv", "l2"), wall=True, V0=v["V_b_dead"] + A_p * v["x_piston"], p0=p_atm,
                    T0=T0, **gas),
          GasColumn("l2", length=L, area=math.pi * d**2 / 4, rho=rho0, friction=poiseuille / rho0, **gas))
    _add_load(g, v, "l2")
    g.connect("cell.face", "c1.a")
    g.connect("c1.b", "nodeb.wall")
    g.connect("nodeb.cv", "cv.inlet")
    g.connect("cv.outlet", "atm_cv")
    g.connect("load.l2", "l2.a")
    g.connect("l2.b", "nodeb.l2")
    g.meta = dict(v)
    return g


@dataclass
class VacuumRun:
    """One run of the pneumatic buck-boost.

    Energies (J): ``E_supply`` enthalpy drawn from the supply (the ledger's entry);
    ``X_supply`` the exergy of that gas, ``m R T ln(p_s/p_atm)`` (what an ideal isothermal
    machine could get from it); ``E_vacuum`` the exergy of the load's final vacuum,
    ``V (p_atm - p) - p V ln(p_atm/p)`` (isothermal).
    """

    result: object = field(repr=False)
    p_load_min: float  # Pa abs
    p_load_end: float  # Pa abs
    E_supply: float
    X_supply: float
    E_vacuum: float
    ledger_closure: float
    p_atm: float

    @property
    def vacuum_kPa(self) -> float:
        """Final load pressure below atmosphere (kPa, positive = vacuum)."""
        return (self.p_atm - self.p_load_end) / 1e3

    @property
    def efficiency_pct(self) -> float:
        """Vacuum exergy stored in the load over the exergy drawn from the supply."""
        return 100 * self.E_vacuum / self.X_supply

    def summary(self) -> dict:
        return {"p_load_end_kPa": self.p_load_end / 1e3, "p_load_min_kPa": self.p_load_min / 1e3,
                "vacuum_kPa": self.vacuum_kPa, "E_supply_J": self.E_supply, "X_supply_J": self.X_supply,
                "E_vacuum_J": self.E_vacuum, "efficiency_pct": self.efficiency_pct,
                "ledger_relative_closure": self.ledger_closure}


def vacuum_exergy(p: float, V: float, p_atm: float) -> float:
    """Isothermal exergy of a vessel ``V`` at ``p < p_atm``: ``V (p_atm - p) - p V ln(p_atm/p)``."""
    return V * (p_atm - p) - p * V * math.log(p_atm / p)


TOPOLOGIES = {"buck_boost": buck_boost, "cuk": cuk}


def run(t_end: float | None = None, n_out: int = 3001, rtol: float = 1e-9, topology: str = "buck_boost",
        **overrides) -> VacuumRun:
    """Simulate ``t_end`` (default: the file's, 5 periods) from rest, load at atmosphere.
    ``topology``: ``"buck_boost"`` or ``"cuk"``."""
    if topology not in TOPOLOGIES:
        raise KeyError(f"no pneumatic topology {topology!r}; known: {sorted(TOPOLOGIES)}")
    g = TOPOLOGIES[topology](**overrides)
    v = g.meta
    T = v["t_end"] if t_end is None else t_end
    res = simulate(g, T, n_out=n_out, rtol=rtol, atol=rtol)
    p = res["load.p"]
    led = res.ledger()
    m_in = float(res["supply.m_delivered"][-1])
    X = m_in * v["R_air"] * v["T_room"] * math.log(v["p_supply"] / v["P_atm"])
    return VacuumRun(res, float(np.min(p)), float(p[-1]), float(led.supplied["supply"]), X,
                     vacuum_exergy(float(p[-1]), v["V_load"], v["P_atm"]), led.relative_closure, v["P_atm"])


def hydraulic_analogue(name: str, p_in_gauge: float, **overrides):
    """An electrical converter (:mod:`.converters`) mapped by :func:`pbc_bond.analogue.analogue`
    into the volume-flow domain, with its supply at ``p_in_gauge`` (Pa above atmosphere).

    Efforts are gauge pressures (the electrical ground is atmosphere), flows volume flows; every
    law is kept, so its output is the electrical one scaled by ``p_in_gauge / V_in``: a load
    *below atmosphere* for the inverting topologies.  Returns ``(graph, steady dict)``.
    """
    from pbc_bond.analogue import analogue
    from . import converters as cv
    circuit = cv.BUILDERS[name](V_in=p_in_gauge, **overrides)
    g = analogue(circuit, "volume_flow", name=f"{name}_volume_flow")
    v = circuit.meta
    res, p_mean = cv.settle(g, v["t_end"])
    return g, {"p_out_gauge_Pa": p_mean,
               "ideal_gauge_Pa": -v["duty"] / (1 - v["duty"]) * p_in_gauge,
               "ledger_relative_closure": res.ledger().relative_closure,
               "efficiency": cv.steady_efficiency(res), "result": res}
