"""Draw a bond graph as a bond graph: half-arrows, causal strokes, labelled elements.

Conventions (Karnopp, Margolis & Rosenberg):

* a bond is a line; the **half-arrow** sits at the end towards which power is positive
  (the bond's head);
* the **causal stroke** is a short bar across the end of the bond at the element that
  *receives* the effort (:meth:`pbc_bond.causality.Causality.stroke_end`);
* a multibond (a domain with more than one effort, e.g. thermofluid (p, T | m_dot, H_dot))
  is drawn as a double line;
* elements are written ``kind:name`` with their parameters underneath; junctions as a bold
  ``0`` or ``1``.  Elements of one compound component (name prefix ``"cell."``) are framed
  together.

Layout: graphviz ``dot`` (left to right, compounds as clusters) when the ``dot`` program
is on the PATH, otherwise networkx's Kamada-Kawai layout.  The drawing itself is plain
matplotlib.
"""
from __future__ import annotations

import math
import shutil
import subprocess
from dataclasses import dataclass, field

import numpy as np

from .causality import Causality, assign_causality
from .errors import MissingDependencyError
from .graph import BondGraph
from .plotting import pyplot

@dataclass
class Drawing:
    """What :func:`draw` drew (the figure, and the geometry for inspection or tests).

    Attributes
    ----------
    fig, ax
        The matplotlib figure and axes.
    positions : dict
        Element name -> (x, y) centre.
    bonds : dict
        Bond name -> ((x_tail, y_tail), (x_head, y_head)) of the drawn line.
    strokes : dict
        Bond name -> (x, y) centre of its causal stroke (absent when drawn without causality).
    layout : str
        ``"graphviz"`` or ``"kamada_kawai"``/``"spring"``.
    """

    fig: object
    ax: object
    positions: dict[str, tuple[float, float]]
    bonds: dict[str, tuple[tuple[float, float], tuple[float, float]]] = field(default_factory=dict)
    strokes: dict[str, tuple[float, float]] = field(default_factory=dict)
    layout: str = ""

    def save(self, path: str, dpi: int = 130) -> str:
        from .io import save_figure
        save_figure(self.fig, path, close=False, dpi=dpi, bbox_inches="tight")
        return path


# ----------------------------------------------------------------------------- labels
def _compound(name: str) -> str:
    return name.rsplit(".", 1)[0] if "." in name else ""


def _short(name: str) -> str:
    return name.rsplit(".", 1)[-1]


def _format_value(value: object, unit: str) -> str:
    if isinstance(value, (int, float)):
        v = float(value)
        txt = f"{v:.3g}" if v == 0 or 1e-3 <= abs(v) < 1e4 else f"{v:.2e}"
        return txt if unit in ("1", "") else f"{txt} {unit}"
    s = str(value)
    return s if len(s) <= 14 else s[:12] + "…"


def element_label(graph: BondGraph, name: str, params: int = 2) -> str:
    """``kind:name`` and up to ``params`` parameter values (the label :func:`draw` writes).

    A parameter replaced by a modulating or nonlinear law
    (:meth:`~pbc_bond.element.Element.drawn_law`) is shown as ``name=f(..)``; units are
    shown for elements whose :attr:`~pbc_bond.element.Element.label_units` is true (not for
    generic elements, whose units depend on the domain they are used in).
    """
    el = graph.elements[name]
    if el.family.is_junction:
        return el.kind
    lines = [f"{el.kind}:{_short(name)}"]
    replaced = el.drawn_law()
    show_units = el.label_units
    if replaced is not None and params:
        lines.append(f"{replaced}=f(..)" if replaced != "*" else "nonlinear law")
    for p in el.parameters.values():
        if len(lines) - 1 >= params:
            break
        if p.name == replaced or not (p.name in el.values or p.default is not None):
            continue
        val = el.values.get(p.name, p.default)
        if callable(val):
            continue
        lines.append(f"{p.name}={_format_value(val, p.unit if show_units else '1')}")
    return "\n".join(lines)


def _label_size(label: str) -> tuple[float, float]:
    """Approximate label extent in inches at 8 pt (width, height)."""
    rows = label.split("\n")
    return 0.075 * max(len(r) for r in rows) + 0.12, 0.16 * len(rows) + 0.08


# ----------------------------------------------------------------------------- layouts
def _graphviz_layout(graph: BondGraph, labels: dict[str, str]) -> dict[str, tuple[float, float]]:
    ids = {name: f"n{i}" for i, name in enumerate(graph.elements)}
    clusters: dict[str, list[str]] = {}
    for name in graph.elements:
        clusters.setdefault(_compound(name), []).append(name)
    lines = ["graph G {", "rankdir=LR; nodesep=0.25; ranksep=0.45;", "node [shape=box, fixedsize=true];"]

    def node(name: str) -> str:
        w, h = _label_size(labels[name])
        return f'{ids[name]} [width={w:.3f}, height={h:.3f}];'

    for k, (cluster, members) in enumerate(sorted(clusters.items())):
        if cluster:
            lines.append(f"subgraph cluster_{k} {{ margin=10;")
        lines += [node(m) for m in members]
        if cluster:
            lines.append("}")
    for b in graph.bonds:
        lines.append(f"{ids[b.tail.element]} -- {ids[b.head.element]};")
    lines.append("}")
    out = subprocess.run(["dot", "-Tplain"], input="\n".join(lines), capture_output=True, text=True,
                         timeout=60, check=True).stdout
    back = {v: k for k, v in ids.items()}
    pos = {}
    for row in out.splitlines():
        parts = row.split()
        if parts and parts[0] == "node":
            pos[back[parts[1]]] = (float(parts[2]), float(parts[3]))
    return pos


def _networkx_layout(graph: BondGraph) -> tuple[dict[str, tuple[float, float]], str]:
    import networkx as nx
    g = nx.Graph()
    g.add_nodes_from(graph.elements)
    g.add_edges_from((b.tail.element, b.head.element) for b in graph.bonds)
    n = max(len(g), 2)
    scale = 0.9 * math.sqrt(n) + 1.0
    try:
        pos = nx.kamada_kawai_layout(g, scale=scale)
        how = "kamada_kawai"
    except ImportError:  # scipy missing
        pos = nx.spring_layout(g, seed=0, scale=scale)
        how = "spring"
    return {k: (float(v[0]), float(v[1])) for k, v in pos.items()}, how


# ----------------------------------------------------------------------------- geometry
def _clip(centre: np.ndarray, towards: np.ndarray, half: tuple[float, float]) -> np.ndarray:
    """Where the ray centre -> towards leaves the box of half-size ``half``."""
    d = towards - centre
    if not np.any(d):
        return centre
    sx = half[0] / abs(d[0]) if d[0] else math.inf
    sy = half[1] / abs(d[1]) if d[1] else math.inf
    return centre + min(sx, sy, 1.0) * d


def draw(graph: BondGraph, ax=None, causal: bool | Causality = True, layout: str = "auto",
         params: int = 2, title: str | None = None) -> Drawing:
    """Render ``graph`` as a bond graph with matplotlib.

    Parameters
    ----------
    graph : BondGraph
    ax : matplotlib axes, optional
        Draw into these axes; a new figure otherwise (sized to the graph).
    causal : bool or Causality
        ``True``: run SCAP and draw causal strokes; a :class:`Causality` to draw a given
        assignment; ``False``: power directions only (e.g. for an incomplete graph).
    layout : {"auto", "graphviz", "networkx"}
        ``"auto"`` uses graphviz when ``dot`` is installed.
    params : int
        How many parameter values to print under each element (0: none).
    title : str, optional
        Defaults to the graph's name.

    Returns
    -------
    Drawing

    Raises
    ------
    CausalityError, BondConnectionError
        If ``causal=True`` and the graph has no valid causal assignment (unconnected port,
        conflict); draw with ``causal=False`` to see such a graph.

    Examples
    --------
    >>> from pbc_bond import BondGraph
    >>> from pbc_bond.components.generic import Se, R, C, One
    >>> g = BondGraph("rc").add(Se("V", e=5.0), R("R", r=1e3), C("C", c=1e-6), One("j"))
    >>> for a, b in (("V", "j"), ("j", "R"), ("j", "C")):
    ...     _ = g.connect(a, b)
    >>> from pbc_bond import draw
    >>> d = draw(g, layout="networkx")
    >>> d.save("rc.png")                    # half-arrows and causal strokes
    'rc.png'
    """
    causality = assign_causality(graph) if causal is True else (causal or None)
    labels = {n: element_label(graph, n, params) for n in graph.elements}
    if layout not in ("auto", "graphviz", "networkx"):
        raise ValueError(f"draw: layout must be 'auto', 'graphviz' or 'networkx', not {layout!r}")
    use_gv = layout == "graphviz" or (layout == "auto" and shutil.which("dot") is not None)
    if use_gv:
        if shutil.which("dot") is None:
            raise MissingDependencyError("draw(layout='graphviz') needs graphviz's 'dot' program (Debian: "
                                         "apt-get install graphviz), or use layout='networkx'")
        pos, how = _graphviz_layout(graph, labels), "graphviz"
    else:
        pos, how = _networkx_layout(graph)
    xs = np.array([p[0] for p in pos.values()] or [0.0])
    ys = np.array([p[1] for p in pos.values()] or [0.0])
    span_x, span_y = float(np.ptp(xs)) + 1.5, float(np.ptp(ys)) + 1.0
    plt = pyplot()
    if ax is None:
        fig, ax = plt.subplots(figsize=(min(max(span_x, 4.0), 30.0), min(max(span_y, 2.5), 20.0)))
    else:
        fig = ax.figure
    drawing = Drawing(fig, ax, pos, layout=how)

    _draw_frames(ax, plt, graph, pos)
    _draw_bonds(ax, graph, pos, labels, causality, drawing)
    _draw_labels(ax, graph, pos, labels)
    ax.set_xlim(xs.min() - 1.0, xs.max() + 1.0)
    ax.set_ylim(ys.min() - 0.8, ys.max() + 0.8)
    ax.set_aspect("equal")
    ax.axis("off")
    legend = "half-arrow: positive power direction;  red bar: causal stroke (end receiving effort)"
    if causality is None:
        legend = "half-arrow: positive power direction (drawn without causality)"
    ax.set_title(f"{title if title is not None else graph.name}\n{legend}", fontsize=8)
    return drawing


def _draw_frames(ax, plt, graph: BondGraph, pos: dict[str, tuple[float, float]]) -> None:
    """A shaded frame, named, around the elements of each compound component."""
    groups: dict[str, list[str]] = {}
    for name in graph.elements:
        if _compound(name):
            groups.setdefault(_compound(name), []).append(name)
    for k, (group, members) in enumerate(sorted(groups.items())):
        bx = [pos[m][0] for m in members]
        by = [pos[m][1] for m in members]
        pad = 0.45
        ax.add_patch(plt.Rectangle((min(bx) - pad, min(by) - pad), max(bx) - min(bx) + 2 * pad,
                                   max(by) - min(by) + 2 * pad, fill=True, alpha=0.07,
                                   color=f"C{k % 10}", lw=1.0, zorder=0))
        ax.text(min(bx) - pad, max(by) + pad, group, fontsize=7, color=f"C{k % 10}", va="bottom",
                style="italic")


def _draw_bonds(ax, graph: BondGraph, pos: dict[str, tuple[float, float]], labels: dict[str, str],
                causality: Causality | None, drawing: Drawing) -> None:
    """Bonds (double lines for multibonds) with their half-arrows and causal strokes."""
    half = {n: tuple(0.5 * s for s in _label_size(labels[n])) for n in graph.elements}
    for b in graph.bonds:
        pt, ph = np.array(pos[b.tail.element]), np.array(pos[b.head.element])
        a = _clip(pt, ph, half[b.tail.element])
        z = _clip(ph, pt, half[b.head.element])
        d = z - a
        length = float(np.hypot(*d))
        if length < 1e-9:
            continue
        u = d / length
        nrm = np.array([-u[1], u[0]])
        multibond = graph.elements[b.tail.element].ports[b.tail.port].domain.dim > 1
        offsets = (-0.03, 0.03) if multibond else (0.0,)
        for o in offsets:
            ax.plot([a[0] + o * nrm[0], z[0] + o * nrm[0]], [a[1] + o * nrm[1], z[1] + o * nrm[1]],
                    color="k", lw=1.0, zorder=2)
        barb = min(0.18, 0.35 * length)
        tip = z - barb * u + 0.6 * barb * nrm
        ax.plot([z[0], tip[0]], [z[1], tip[1]], color="k", lw=1.0, zorder=2)
        drawing.bonds[b.name] = (tuple(a), tuple(z))
        if causality is not None:
            end = causality.stroke_end(b)
            s = z if end == b.head else a
            p1, p2 = s + 0.12 * nrm, s - 0.12 * nrm
            ax.plot([p1[0], p2[0]], [p1[1], p2[1]], color="C3", lw=2.2, zorder=5)
            drawing.strokes[b.name] = (float(s[0]), float(s[1]))



def _draw_labels(ax, graph: BondGraph, pos: dict[str, tuple[float, float]], labels: dict[str, str]) -> None:
    """Element labels; junctions in bold."""
    for name, (x, y) in pos.items():
        el = graph.elements[name]
        junction = el.family.is_junction
        ax.text(x, y, labels[name], ha="center", va="center", zorder=4,
                fontsize=11 if junction else 7, fontweight="bold" if junction else "normal",
                family="monospace" if not junction else None,
                bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.9))
