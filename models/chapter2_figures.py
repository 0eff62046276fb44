"""Thesis Chapter II figures from our models: boost converter (Fig 2-2..2-5) and lossless
PBC (Fig 2-7, 2-8, 2-9, 2-10, 2-11)."""
from __future__ import annotations

import numpy as np

from pbc_bond.plotting import panels, pyplot, save, traces
from pbc_bond.units import pa_to_psig

from .boost_converter import BoostRun
from .pbc_lossless import LosslessRun


def _finish(fig, path: str | None):
    """Save and close (returns the path), or return the figure when ``path`` is None."""
    if path is None:
        fig.tight_layout()
        return fig
    return save(fig, path)


def boost_figures(run: BoostRun, path: str | None = None, spice=None):
    """Fig 2-2 load voltage, 2-3 inductor current, 2-4 energy exchange, 2-5 its zoom at switch-off."""
    v = run.graph.meta
    fig, ax = panels(4, f"Boost converter, {v['period'] * 1e3:g} ms period, duty {v['duty']:g} (Fig 2-2..2-5)",
                     sharex=False)
    ours = {"pbc-bond": run.v_out}
    if spice is not None:
        ours["ngspice"] = np.interp(run.t, spice.t, spice.effort("C_load", "p"))
    traces(ax[0], run.t, ours, "load voltage (V)", title="Fig 2-2: voltage across the load",
           styles=["-", "--"])
    cur = {"pbc-bond": run.i_L}
    if spice is not None:
        cur["ngspice"] = np.interp(run.t, spice.t, spice.flow("L", "p"))
    traces(ax[1], run.t, cur, "inductor current (A)", title="Fig 2-3: inductor current", styles=["-", "--"])
    traces(ax[2], run.t, {"E_L = L i^2/2 (eq 5)": run.E_L, "E_C = C v^2/2 (eq 6)": run.E_C}, "energy (J)",
           title="Fig 2-4: inductor/capacitor energy exchange")
    t_off = v["duty"] * v["period"]
    w = (run.t > t_off - 0.1 * t_off) & (run.t < t_off + 0.5 * t_off)
    traces(ax[3], run.t[w] * 1e3, {"E_L": run.E_L[w], "E_C": run.E_C[w]}, "energy (J)",
           xlabel="time (ms)", title="Fig 2-5: zoom at switch opening")
    return _finish(fig, path)


def lossless_figures(run: LosslessRun, path: str | None = None):
    """Fig 2-7 P2 spike, 2-8 ball velocity, 2-10 the four energies, 2-11 their zoom."""
    r = run.result
    E = run.energies()
    fig, ax = panels(4, "Lossless pneumatic boost converter (Fig 2-7, 2-8, 2-10, 2-11)", sharex=False)
    traces(ax[0], r.t, {"P2": pa_to_psig(r["cell.V2.p"])}, "P2 (psig)",
           title="Fig 2-7: pressure spike in V2 when the ball seals the vent")
    traces(ax[1], r.t, {"ball velocity": r["cell.ball.v"]}, "velocity (m/s)", title="Fig 2-8: ball velocity")
    series = {"V1 potential (eq 14)": E["E_V1"], "V2 potential (eq 14)": E["E_V2"],
              "ball (eq 16)": E["E_ball"], "reclaimed (eq 17)": E["E_reclaimed"]}
    traces(ax[2], r.t, series, "energy (J)", title="Fig 2-10: pneumatic energy exchange")
    n = np.searchsorted(r.t, 0.06)
    traces(ax[3], r.t[:n], {k: val[:n] for k, val in series.items()}, "energy (J)",
           title="Fig 2-11: first cycles")
    return _finish(fig, path)


def sweep_figure(L1: np.ndarray, L2: np.ndarray, E: np.ndarray, path: str | None = None):
    """Fig 2-9: reclaimed energy over L1 x L2 (a heat map)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    im = ax.pcolormesh(L1 * 1e3, L2 * 1e3, E, shading="auto", cmap="viridis")
    fig.colorbar(im, ax=ax, label="energy reclaimed (J)")
    i = np.unravel_index(np.argmax(E), E.shape)
    ax.plot(L1[i] * 1e3, L2[i] * 1e3, "r*", ms=12, label=f"best: L1={L1[i]*1e3:.0f} mm, L2={L2[i]*1e3:.1f} mm")
    ax.set_xlabel("L1, bottom to vent (mm)")
    ax.set_ylabel("L2, vent to top (mm)")
    ax.set_title("Fig 2-9: energy reclaimed by tube lengths (lossless PBC)")
    ax.legend(loc="upper left", fontsize=8)
    return _finish(fig, path)
