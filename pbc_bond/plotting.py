"""Plotting helpers (matplotlib, headless): figures with labelled, unit-bearing axes.

Models compose their thesis figures from these; nothing here knows a model.
"""
from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np


def pyplot():
    """matplotlib.pyplot on the non-interactive Agg backend (works without a screen)."""
    import matplotlib
    if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def panels(n: int, title: str = "", width: float = 8.0, height: float = 2.6, sharex: bool = True):
    """A column of ``n`` axes; returns ``(fig, axes)``."""
    plt = pyplot()
    fig, axes = plt.subplots(n, 1, figsize=(width, height * n + 0.6), sharex=sharex, squeeze=False)
    if title:
        fig.suptitle(title)
    return fig, list(axes[:, 0])


def traces(ax, t: np.ndarray, series: Mapping[str, np.ndarray], ylabel: str, xlabel: str = "time (s)",
           title: str = "", styles: Sequence[str] | None = None) -> None:
    """Plot named series against time with labelled axes and a grid."""
    for i, (name, y) in enumerate(series.items()):
        ax.plot(t, y, styles[i] if styles else "-", lw=1.2, label=name)
    ax.set_ylabel(ylabel)
    ax.set_xlabel(xlabel)
    if title:
        ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.4)
    if len(series) > 1:
        ax.legend(fontsize=8)


def time_axis(t: np.ndarray) -> tuple[float, str]:
    """``(scale, label)`` for a time axis in the unit that reads best: s, ms or us by the span."""
    span = float(np.max(t) - np.min(t)) if len(t) else 0.0
    for scale, unit in ((1.0, "s"), (1e3, "ms"), (1e6, "us")):
        if span * scale >= 1.0:
            return scale, f"time ({unit})"
    return 1e6, "time (us)"


def save(fig, path: str, dpi: int = 120, what: str = "--plot") -> str:
    """Lay out and save ``fig`` atomically (:func:`pbc_bond.io.save_figure`), close it, return ``path``."""
    from .io import save_figure
    fig.tight_layout()
    save_figure(fig, path, what=what, dpi=dpi)
    return path


def psig_twin(ax, label: str = "psig"):
    """Add a right-hand axis in gauge psi to an axis whose data are absolute pressures in kPa.

    Uses the thesis's conversion (:func:`pbc_bond.units.pa_to_psig`), so both scales agree
    with the figures of the thesis.
    """
    from .units import pa_to_psig, psig_to_pa
    sec = ax.secondary_yaxis("right", functions=(lambda kpa: pa_to_psig(np.asarray(kpa) * 1e3),
                                                 lambda psig: psig_to_pa(np.asarray(psig)) * 1e-3))
    sec.set_ylabel(label)
    return sec
