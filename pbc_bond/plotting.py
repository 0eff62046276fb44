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


def display_scale(si_unit: str, display: str) -> tuple[float, float]:
    """``(factor, offset)`` with ``value_in_display = (value_si - offset) / factor``
    (``"Pa"`` in ``"psig"``: the thesis's gauge offset; :func:`pbc_bond.units.to_si`)."""
    from .units import to_si
    offset = to_si(0.0, display, expect=si_unit)
    return to_si(1.0, display, expect=si_unit) - offset, offset


def plot_series(result, names: Sequence[str], title: str = "", conditions: str = "",
                labels: Mapping[str, str] | None = None, display: Mapping[str, str] | None = None,
                path: str | None = None, what: str = "--plot"):
    """One panel per series of a Result, with its unit on the axis and a readable time axis.

    Parameters
    ----------
    result : Result
    names : sequence of str
        Series or aliases (``"v(out)"``, ``"L.i"``, ``"tank.p"``); units from ``result.unit``.
    title, conditions : str
        The figure title, and the operating conditions appended to it (``"70 psig, L2 =
        116.8 mm"``).
    labels : mapping, optional
        Axis label per name (default: the name).
    display : mapping, optional
        Unit to show a series in (``{"tank.p": "kPa", "cell.ball.z": "mm", "tank.T": "degC"}``),
        converted from its SI unit by :func:`pbc_bond.units.from_si` (offset units such as
        ``degC`` and ``psig`` as offsets); the default is the SI unit.
    path : str, optional
        Save the figure there (atomically) and close it.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (closed if saved).
    """
    if not names:
        raise ValueError("plot_series: give at least one series name")
    if path is not None:
        from .io import FIGURE_SUFFIXES, check_output_path
        check_output_path(path, FIGURE_SUFFIXES, what=what)
    for n in names:
        result[n]  # a KeyError naming the series and close names, before a figure exists
    labels, display = dict(labels or {}), dict(display or {})
    scale, t_label = time_axis(result.t)
    heading = ": ".join(x for x in (title, conditions) if x)
    fig, axes = panels(len(names), heading)
    for ax, n in zip(axes, names):
        unit = result.unit(n)
        y = np.asarray(result[n], float)
        if n in display and display[n] != unit:
            from .units import from_si
            y, unit = from_si(y, display[n], expect=unit), display[n]  # offsets too: K -> degC
        traces(ax, result.t * scale, {n: y}, f"{labels.get(n, n)} ({unit})", xlabel=t_label)
    if path is not None:
        save(fig, path, what=what)
    return fig
