"""The lossless pneumatic boost converter of Chapter II (Fig 2-6), as a bond graph.

The exhausting piston's gas (40 psig, 152.4 mm x 14.3 mm bore) *is* V1 (eq 8: ``V1 = A z +
V_exhaust``); the ball (no friction) separates it from V2 (eq 10); a position-switched vent
(eq 22 switch at ``z = L1 - D/2``) joins the volume above or below the ball to atmosphere; an
ideal one-way valve (eq 18) lets V2 discharge into the 80 psig supply line, a constant
pressure.  No leak, no damping, elastic floor and ceiling.  Built from the same
``ball_tube_cell`` compound as the Chapter III prototype.

Reclaimed energy: the enthalpy passed by the check valve (eq 17).  Exhaust energy: eq 14.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from pbc_bond import BondGraph, Model, Result, simulate
from pbc_bond.cache import compiled
from pbc_bond.components.compounds import ball_tube_cell, one_way_orifice
from pbc_bond.components.pneumatic import PressureSource, adiabatic_expansion_energy
from pbc_bond.params import load_parameters

PARAMETER_FILE = Path(__file__).with_name("parameters") / "pbc_lossless.toml"


@lru_cache(maxsize=None)
def parameters():
    return load_parameters(PARAMETER_FILE)


def value(name: str) -> float:
    """The SI value of parameter ``name`` of the lossless PBC's parameter file."""
    return parameters()[name].value


GEOMETRIES = ("eq10", "sphere")


def build(geometry: str = "eq10") -> BondGraph:
    """The lossless PBC graph.

    Graph parameters (SI): ``L1``, ``L2``, ``A_vent``, ``A_check``, ``p_exhaust`` and
    ``p_supply`` (absolute).

    Parameters
    ----------
    geometry : str
        ``"eq10"`` (default): eq 8-10 literally, ``V1 = A z + V_exhaust``, ``V2 = A (L1 + L2) - A z``:
        the ball acts as a thin piston and only the gas in V2 stops it (a ceiling stop sits
        2 mm short of V2 = 0).  ``"sphere"``: the ball's own volume is taken out of V2 and it
        hits a ceiling at ``z = L1 + L2 - D`` (then the ball reaches the ceiling on every launch:
        V2 above the vent holds ~1 J of compression work, less than the ball carries).
    """
    if geometry not in GEOMETRIES:
        raise ValueError(f"geometry must be one of {GEOMETRIES}, not {geometry!r}")
    v = value
    g = BondGraph("pbc_lossless")
    D = v("D")
    A = math.pi * D**2 / 4
    L1 = g.param("L1", v("L1"), "m", (D, 2.0), "bottom of tube to vent")
    L2 = g.param("L2", v("L2"), "m", (D + 1e-4, 1.0), "vent to top; the ball must fit above the vent")
    A_vent = g.param("A_vent", v("A_vent"), "m^2", (1e-8, 1e-2), "vent area (ours)")
    A_check = g.param("A_check", v("A_check"), "m^2", (1e-8, 1e-2), "check-valve area (ours)")
    p_exh = g.param("p_exhaust", v("p_exhaust"), "Pa", (v("P_atm") * 1.0001, 5e6), "exhaust pressure, absolute")
    p_sup = g.param("p_supply", v("p_supply"), "Pa", (v("P_atm"), 5e6), "supply line pressure, absolute")
    gas = {"gamma": v("gamma"), "R": v("R_air"), "cp": v("cp_air")}
    T0, p_atm = v("T_room"), v("P_atm")
    V_ball = math.pi / 6 * D**3
    V_exhaust = math.pi / 4 * v("D_piston") ** 2 * v("L_piston")
    m_ball = v("rho_steel") * V_ball
    cell = ball_tube_cell(
        "cell", D=D, m_ball=m_ball, b=0.0, g_acc=v("g"), L1=L1, h_vent=1e-4, A_vent=A_vent,
        z_ceiling=L1 + L2 - (D if geometry == "sphere" else 2e-3),
        V1_0=V_exhaust, V2_0=A * (L1 + L2) - (V_ball if geometry == "sphere" else 0.0), p_atm=p_atm, T0=T0,
        A_leak=0.0, cd=v("c_d"), gas=gas, k_stop=v("k_stop"), c_floor=0.0, c_ceiling=0.0,
        vent="step", face=False, p1_0=p_exh, inlet=False)
    valve = one_way_orifice("cv", a_max=A_check, p_crack=0.0, dp_full=v("dp_check"), cd=v("c_d"), gas=gas)
    g.add(cell, valve, PressureSource("supply", p=p_sup, T=T0))
    g.connect("cell.outlet", "cv.inlet")
    g.connect("cv.outlet", "supply")
    g.meta = {"V_exhaust": V_exhaust, "A": A, "m_ball": m_ball, "P_atm": p_atm, "gamma": gas["gamma"]}
    return g


def electrical_analogue(geometry: str = "eq10", capacitance: str = "isentropic") -> BondGraph:
    """The electrical analogue of the lossless PBC, by :func:`pbc_bond.analogue.analogue`.

    The ball becomes an inductor ``m/A^2`` in series with its weight ``m g/A``, V1 and V2
    capacitors, the vents switches driven by the ball position (the integral of the inductor
    current over A), the check valve a diode into the supply (an effort source).  Operating
    points, chosen where each element does its work:

    * V1 (the exhaust gas): its initial state (p_exhaust, V1 at rest);
    * V2: on the isentrope from the vent closing (``V = A (L2 + D/2)`` at atmosphere) through
      the supply pressure, i.e. ``(p_supply, A (L2 + D/2) (p_atm/p_supply)^(1/gamma))``: the
      state in which it delivers gas through the check valve;
    * the check valve at the supply's density, the V2 vent at atmosphere's.
    """
    from pbc_bond.analogue import analogue
    g = build(geometry)
    meta, T0 = g.meta, value("T_room")
    p_sup, L2 = g.params["p_supply"].symbol, g.params["L2"].symbol
    D = value("D")
    V_close = meta["A"] * (L2 + D / 2)
    V2_op = V_close * (meta["P_atm"] / p_sup) ** (1 / meta["gamma"])
    return analogue(g, "electrical", name="pbc_lossless_electrical", capacitance=capacitance,
                    operating_point={"cell.V2": (p_sup, T0), "cv.orifice": (p_sup, T0),
                                     "cell.vent2": (meta["P_atm"], T0)},
                    volumes={"cell.V2": V2_op})


def model(geometry: str = "eq10") -> Model:
    """The compiled lossless PBC (one per geometry, in :mod:`pbc_bond.cache`)."""
    return compiled(("pbc_lossless", geometry), lambda: Model(build(geometry)))


@dataclass
class LosslessRun:
    E_exhaust: float  # J, eq 14
    E_reclaimed: float  # J, enthalpy through the check valve, eq 17
    efficiency: float
    result: Result = field(repr=False)
    geometry: str = "eq10"

    @property
    def efficiency_pct(self) -> float:
        return 100 * self.efficiency

    def energies(self) -> dict[str, np.ndarray]:
        """The four energies of Fig 2-10/2-11: V1 and V2 potential (eq 14), ball (eq 16), reclaimed."""
        r, meta = self.result, model(self.geometry).graph.meta
        E = lambda vol: adiabatic_expansion_energy(r[f"cell.{vol}.p"], r[f"cell.{vol}.V"], meta["P_atm"], meta["gamma"])
        ball = r["cell.ball.E"] if "cell.ball.E" in r else 0.5 * meta["m_ball"] * r["cell.ball.v"] ** 2
        return {"E_V1": E("V1"), "E_V2": E("V2"), "E_ball": ball, "E_reclaimed": r["cv.orifice.H_passed"]}


def exhaust_energy(params: dict | None = None, geometry: str = "eq10") -> float:
    """Eq 14 for the exhaust gas of a parameter set."""
    m = model(geometry)
    p = dict(zip(m.dae.p_names, m.parameters(params)))
    meta = m.graph.meta
    return adiabatic_expansion_energy(p["p_exhaust"], meta["V_exhaust"], meta["P_atm"], meta["gamma"])


def run(params: dict | None = None, t_end: float | None = None, n_out: int = 2501, rtol: float = 1e-9,
        geometry: str = "eq10") -> LosslessRun:
    """One lossless event from rest."""
    T = value("t_end") if t_end is None else t_end
    res = simulate(model(geometry), T, n_out=n_out, params=params, rtol=rtol, atol=rtol)
    E_exh = exhaust_energy(params, geometry)
    E_rec = float(res["cv.orifice.H_passed"][-1])
    return LosslessRun(E_exh, E_rec, E_rec / E_exh, res, geometry)
