"""A model's DAE as a behavioural SPICE netlist, and ngspice's AC analysis of it.

An independent check of a linearisation: ngspice finds the operating point with its own
Newton iteration, differentiates the behavioural sources itself and solves the small-signal
circuit at each frequency.  The netlist (any :class:`~pbc_bond.linear.System`, e.g. the
averaged model of a converter) has

* per state ``x_i``: a node whose voltage is ``x_i / s_i`` and a capacitor of ``s_i`` F fed by
  a B source of current ``f_i(x, z, u)``, so ``C dV/dt = dx_i/dt = f_i``;
* per algebraic unknown ``z_j``: a node (voltage ``z_j / s_j``) fed by a B source of current
  ``g_j(x, z, u) k_j`` with nothing else attached but a 1e12 ohm leak: KCL is ``g_j = 0``;
* the input: a voltage source ``DC u0 AC 1``; each output: a B voltage source ``y = h(x, z, u)``.

The scales ``s`` are the operating point's magnitudes and ``k_j`` normalises each residual's
largest derivative, so ngspice's absolute tolerances fit every row.
"""
from __future__ import annotations

import io
from typing import Mapping, Sequence

import casadi as cs
import numpy as np

from .infix import to_infix
from .linear import equilibrium, system_of
from .spice import ngspice_batch


def ac_netlist(model, input: str, outputs: Sequence[str], f_Hz: tuple[float, float], points_per_decade: int = 20,
               params: Mapping[str, float] | None = None) -> str:
    """The netlist text (module docstring) with an ``.ac dec`` analysis from ``f_Hz[0]`` to ``f_Hz[1]``
    and ``.nodeset`` at the model's equilibrium (ngspice converges from there to its own)."""
    s = system_of(model)
    p = s.parameter_vector(params)
    iu = s.input_index(input)
    eq = equilibrium(s, params)
    u = cs.SX.sym("u_in")
    pn = [u if i == iu else float(p[i]) for i in range(len(p))]
    psub = cs.vertcat(*pn) if pn else cs.SX(0, 1)
    h = cs.vertcat(*[s.output_expr(o) for o in outputs])
    fn = cs.Function("net", [s.x, s.z, s.p, s.t], [s.ode, s.alg, h])
    xs, zs = cs.SX.sym("xn", s.nx), cs.SX.sym("zn", s.nz)
    sx = [float(v) for v in np.where(np.abs(eq.x) > 0, np.abs(eq.x), 1.0)]
    sz = [float(v) for v in np.where(np.abs(eq.z) > 0, np.abs(eq.z), 1.0)]
    gz = np.array(cs.Function("gz", [s.x, s.z, s.p, s.t], [cs.jacobian(s.alg, s.z)])(eq.x, eq.z, p, 0.0), float) \
        if s.nz else np.zeros((0, 0))
    k = 1.0 / np.maximum(np.max(np.abs(gz * np.array(sz)[None, :]), axis=1), 1e-300) if s.nz else np.zeros(0)
    f, g, y = fn(xs * cs.DM(sx), zs * cs.DM(sz), psub, 0.0)
    names = {f"xn_{i}": f"V(x{i})" for i in range(s.nx)}
    names.update({f"zn_{j}": f"V(z{j})" for j in range(s.nz)})
    names["u_in"] = "V(u)"
    if s.nx == 1:
        names = {("xn" if k_ == "xn_0" else k_): v for k_, v in names.items()}
    if s.nz == 1:
        names = {("zn" if k_ == "zn_0" else k_): v for k_, v in names.items()}
    lines = [f"* {input} -> {', '.join(outputs)}: behavioural netlist of the model's DAE (pbc_bond.spice_ac)"]
    lines.append(f"Vu u 0 DC {float(p[iu])!r} AC 1")
    for i in range(s.nx):
        lines += [f"* state {s.x_names[i]} = V(x{i}) * {sx[i]!r}",
                  f"Cx{i} x{i} 0 {sx[i]!r}", f"Bx{i} 0 x{i} I={to_infix(f[i], names)}"]
    for j in range(s.nz):
        lines += [f"* algebraic {s.z_names[j]} = V(z{j}) * {sz[j]!r}",
                  f"Bz{j} 0 z{j} I={to_infix(g[j] * float(k[j]), names)}", f"Rz{j} z{j} 0 1e12"]
    for m, o in enumerate(outputs):
        lines.append(f"By{m} y{m} 0 V={to_infix(y[m], names)}")
    nodeset = [f"V(x{i})={float(eq.x[i] / sx[i])!r}" for i in range(s.nx)] + [f"V(z{j})={float(eq.z[j] / sz[j])!r}"
                                                                        for j in range(s.nz)]
    lines.append(".nodeset " + " ".join(nodeset))
    lines.append(".options reltol=1e-9 abstol=1e-15 vntol=1e-12 gmin=1e-18")
    lines.append(f".ac dec {points_per_decade} {f_Hz[0]!r} {f_Hz[1]!r}")
    return "\n".join(lines) + "\n"


def ngspice_ac(model, input: str, outputs: Sequence[str], f_Hz: tuple[float, float], points_per_decade: int = 20,
               params: Mapping[str, float] | None = None, timeout_s: float = 120.0) -> tuple[np.ndarray, np.ndarray]:
    """Run :func:`ac_netlist` in ``ngspice -b``: ``(f_Hz, H)``, ``H`` complex (frequencies x outputs).

    Raises
    ------
    MissingDependencyError
        If ngspice is not installed.
    SolverError
        If ngspice fails (its log's end in the message).
    """
    net = ac_netlist(model, input, outputs, f_Hz, points_per_decade, params)
    vecs = " ".join(f"v(y{m})" for m in range(len(outputs)))
    deck = lambda out: net + "\n".join([".control", "set wr_singlescale", "run", f"wrdata {out} {vecs}", ".endc",
                                         ".end", ""])
    _, written = ngspice_batch(deck, timeout_s)
    data = np.loadtxt(io.StringIO(written), ndmin=2)
    f = data[:, 0]
    H = data[:, 1::2] + 1j * data[:, 2::2]
    return f, H
