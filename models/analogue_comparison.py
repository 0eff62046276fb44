"""The PBC and its electrical analogue side by side (thesis Fig 2-2 vs 2-7, 2-3 vs 2-8).

The lossless PBC (:mod:`.pbc_lossless`) is simulated as the thermofluid bond graph; the same
graph is mapped by :func:`pbc_bond.analogue.analogue` to an electrical circuit
(:func:`.pbc_lossless.electrical_analogue`), which we simulate and run through ngspice; the
electrical boost converter (:mod:`.boost_converter`) is the circuit the thesis compares with.
Everything is plotted in natural units: time over the "charging" time (the ball reaching
the vent / the switch on-time), efforts over the source effort, flows and energies over their
peaks.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pbc_bond import simulate
from pbc_bond.components.pneumatic import adiabatic_expansion_energy
from pbc_bond.spice import SpiceResult, netlist, run_ngspice

from . import boost_converter as bc
from . import pbc_lossless as pl


@dataclass
class AnalogueComparison:
    """Pneumatic PBC, its electrical analogue (ours and ngspice) over one window."""

    t: np.ndarray
    pneumatic: object
    electrical: object
    spice: SpiceResult | None
    A: float
    t_vent: float  # s, when the ball's equator reaches the vent (the "switch" opening)
    deviation_pct: dict = field(default_factory=dict)  # ngspice vs ours, % of range

    def series(self) -> dict[str, dict[str, np.ndarray]]:
        """Ball velocity, P2, P1 from each run (SI)."""
        pn, el = self.pneumatic, self.electrical
        out = {
            "pneumatic": {"v": pn["cell.ball.v"], "P2": pn["cell.V2.p"], "P1": pn["cell.V1.p"]},
            "electrical": {"v": el["cell.ball.v"], "P2": el.effort("cell.V2.C", "p"), "P1": el.effort("cell.V1.C", "p")},
        }
        if self.spice is not None:
            s = self.spice
            f = lambda y: np.interp(self.t, s.t, y)
            out["ngspice"] = {"v": f(s.flow("cell.ball", "p")) / self.A, "P2": f(s.effort("cell.V2.C", "p")),
                              "P1": f(s.effort("cell.V1.C", "p"))}
        return out


#: the ngspice settings the analogue needs (a 1 us step bound through the vent's switching; the
#: analogue's tiny charges need a tight abstol and no shunt conductance)
SPICE_OPTIONS = {"max_step": 1e-6, "reltol": 1e-5, "rshunt": 1e15, "abstol": 1e-15}
#: the first exchange cycle, where the comparison is made
T_EXCHANGE = 0.025


def compare(t_end: float = T_EXCHANGE, n_out: int = 5001, spice: bool = True, rtol: float = 1e-10) -> AnalogueComparison:
    """Run the three over ``[0, t_end]`` (default: the first exchange cycle, 25 ms)."""
    pn = simulate(pl.model(), t_end, n_out=n_out, rtol=rtol, atol=rtol)
    graph = pl.electrical_analogue()
    el = simulate(graph, t_end, n_out=n_out, rtol=rtol, atol=rtol)
    meta = pl.model().graph.meta
    A = meta["A"]
    frac = pn["cell.ball.z"] + pl.value("D") / 2 - pl.value("L1")
    t_vent = float(pn.t[np.argmax(frac >= 0)])
    cmp = AnalogueComparison(pn.t, pn, el, None, A, t_vent)
    if spice:
        sr = run_ngspice(netlist(graph), t_end, t_end / (n_out - 1), **SPICE_OPTIONS)
        cmp.spice = sr
        s = cmp.series()
        for key in ("v", "P2", "P1"):
            ours, theirs = s["electrical"][key], s["ngspice"][key]
            cmp.deviation_pct[key] = float(100 * np.max(np.abs(theirs - ours)) / np.ptp(ours))
    return cmp


def reclaimed(cmp: AnalogueComparison) -> dict:
    """Gas delivered to the supply: mass (pneumatic), charge x supply density (analogue)."""
    pn, el = cmp.pneumatic, cmp.electrical
    p_sup = pl.value("p_supply")
    rho_s = p_sup / (pl.value("R_air") * pl.value("T_room"))
    Q = np.concatenate([[0.0], np.cumsum(0.5 * (el.flow("cv.orifice.R", "p")[1:] + el.flow("cv.orifice.R", "p")[:-1])
                                         * np.diff(el.t))])
    return {"pneumatic_kg": float(pn["cv.orifice.m_passed"][-1]), "analogue_kg": float(rho_s * Q[-1])}


def figure(cmp: AnalogueComparison, boost: bc.BoostRun | None = None, path: str | None = None):
    """Three panels in natural units: effort, flow, energy; boost converter beside the PBC."""
    from pbc_bond.plotting import panels, save
    meta = pl.model().graph.meta
    p_atm, gam = meta["P_atm"], meta["gamma"]
    p_ex = pl.value("p_exhaust")
    s = cmp.series()
    tau = cmp.t / cmp.t_vent
    fig, ax = panels(3, "PBC and its electrical analogue in natural units (cf. Fig 2-2 vs 2-7, 2-3 vs 2-8)",
                     sharex=False, height=2.8)
    styles = {"pneumatic": "-", "electrical": "--", "ngspice": ":"}
    labels = {"pneumatic": "PBC (thermofluid graph)", "electrical": "electrical analogue (pbc-bond)",
              "ngspice": "electrical analogue (ngspice)"}
    vmax = np.max(np.abs(s["pneumatic"]["v"]))
    for k, d in s.items():
        ax[0].plot(tau, (d["P2"] - p_atm) / (p_ex - p_atm), styles[k], lw=1.2, label=labels[k] + ": P2")
        ax[1].plot(tau, d["v"] / vmax, styles[k], lw=1.2, label=labels[k] + ": ball velocity")
    pn, el = cmp.pneumatic, cmp.electrical
    E_ref = adiabatic_expansion_energy(p_ex, meta["V_exhaust"], p_atm, gam)
    ax[2].plot(tau, 0.5 * meta["m_ball"] * pn["cell.ball.v"] ** 2 / E_ref, "-", label="PBC: ball kinetic")
    ax[2].plot(tau, adiabatic_expansion_energy(pn["cell.V2.p"], pn["cell.V2.V"], p_atm, gam) / E_ref, "-",
               label="PBC: V2 potential (eq 14)")
    L = meta["m_ball"] / cmp.A**2
    ax[2].plot(tau, 0.5 * L * el.flow("cell.ball", "p") ** 2 / E_ref, "--", label="analogue: inductor L i^2/2")
    ax[2].plot(tau, el["cell.V2.C.E"] / E_ref, "--", label="analogue: V2 capacitor")
    if boost is not None:
        v = boost.graph.meta
        tb = boost.t / (v["duty"] * v["period"])
        w = tb <= tau[-1]
        ax[0].plot(tb[w], boost.v_out[w] / v["V_in"], "k-", lw=0.8, alpha=0.5, label="boost converter: v_out/V_in")
        ax[1].plot(tb[w], boost.i_L[w] / np.max(boost.i_L), "k-", lw=0.8, alpha=0.5, label="boost converter: i_L")
        Eb = np.max(boost.E_L)
        ax[2].plot(tb[w], boost.E_L[w] / Eb, "k-", lw=0.8, alpha=0.5, label="boost: E_L / E_L,max")
        ax[2].plot(tb[w], boost.E_C[w] / Eb, "k--", lw=0.8, alpha=0.5, label="boost: E_C / E_L,max")
    ax[0].set_ylabel("effort / source effort\n(gauge P / gauge P_exhaust)")
    ax[1].set_ylabel("flow / peak flow")
    ax[2].set_ylabel("energy / exhaust energy\n(boost: / E_L,max)")
    for a in ax:
        a.set_xlabel("time / charging time (ball at vent; switch on-time)")
        a.grid(True, alpha=0.4)
        a.legend(fontsize=7)
    return fig if path is None else save(fig, path)
