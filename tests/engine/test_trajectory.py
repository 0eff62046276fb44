"""Model owns its trajectories: one name lookup, unscaled trajectories (numeric and symbolic)
and a step function; simulate() validates its arguments and solves graphs without states."""
import os
import signal
import threading

import casadi as cs
import numpy as np
import pytest

from pbc_bond import ParameterError, simulate
from pbc_bond.components.electrical import Circuit, Resistor, VoltageSource
from pbc_bond.simulate import SolverOptions

from ._circuits import lc, rc as _rc


def test_locate_names_every_kind_and_suggests_close_names():
    m = _rc()
    assert m.locate("C.q") == ("state", m.dae.x_names.index("C.q"))
    assert m.locate("V.supplied")[0] == "quadrature"
    assert m.locate(m.dae.y_names[0])[0] == "output"
    with pytest.raises(ParameterError, match=r"'C.qq' is not a state.*did you mean \['C.q'"):
        m.locate("C.qq")


def test_trajectory_numeric_symbolic_and_stepwise_agree_with_simulate():
    m = _rc()
    p = m.parameters({"R.r": 500.0})
    grid = np.linspace(0, 2e-3, 5)
    o = SolverOptions(1e-10, 1e-12)
    tr = m.trajectory(p, grid, o)
    exact = 1e-6 * (1 - np.exp(-grid / (500.0 * 1e-6)))
    assert np.allclose(tr.x[m.x_index["C.q"]], exact, rtol=1e-7, atol=1e-15)
    P = cs.MX.sym("p", m.np_)
    sym = m.trajectory(P, grid, o)
    row = m.series(sym, P, ["C.q", "V.supplied"])
    F = cs.Function("F", [P], [row[0], row[1]])
    q, sup = (np.asarray(v).ravel() for v in F(p))
    assert np.allclose(q, tr.x[m.x_index["C.q"]], rtol=1e-12)
    res = simulate(m, 2e-3, n_out=5, params={"R.r": 500.0}, rtol=1e-10, atol=1e-12)
    assert np.allclose(sup, res["V.supplied"], rtol=1e-8)
    x, z = tr.x[:, 0], np.zeros(0)
    for t0, t1 in zip(grid[:-1], grid[1:]):
        x, z, _ = m.step(x, z, p, t0, t1, o)
    assert x[m.x_index["C.q"]] == pytest.approx(exact[-1], rel=1e-7)


def test_a_step_honours_max_step_in_seconds_whatever_its_length(monkeypatch):
    """The step runs on the normalised integrator (tau in [0, 1]): max_step is a bound in seconds,
    kept by integrating an interval longer than it in equal pieces, each within it, and not imposed
    on an interval shorter than it (the bound on tau once made a 10 ms step take 1e-5 s steps and a
    10 s step 10 ms ones)."""
    m = _rc(R=1e3, C=1e-3)  # tau_RC = 1 s
    p = m.parameters({})
    x0, nom = m.start(p)
    pieces = []
    once = m._step_once

    def record(x, z, p_, t0, t1, o, nom_):
        pieces.append((t0, t1, o.max_step))
        return once(x, z, p_, t0, t1, o, nom_)
    monkeypatch.setattr(m, "_step_once", record)
    o = SolverOptions(1e-9, 1e-12, 100000, 0.3)
    x1, _, q = m.step(x0, None, p, 0.0, 2.0, o, nom)
    assert len(pieces) == 7 and all(b - a <= 0.3 for a, b, _ in pieces)  # ceil(2 / 0.3) pieces
    assert pieces[0][0] == 0.0 and pieces[-1][1] == 2.0 and all(pieces[k][1] == pieces[k + 1][0] for k in range(6))
    assert all(ms is None for _, _, ms in pieces)  # the pieces themselves are not bounded again
    assert x1[m.x_index["C.q"]] == pytest.approx(1e-3 * (1 - np.exp(-2.0)), rel=1e-7)
    assert q[m.locate("V.supplied")[1]] == pytest.approx(1.0 * 1e-3 * (1 - np.exp(-2.0)), rel=1e-6)
    pieces.clear()
    m.step(x0, None, p, 0.0, 0.1, o, nom)
    assert pieces == [(0.0, 0.1, None)]  # shorter than the bound: one call, unbounded


@pytest.mark.parametrize("kwargs, match", [
    ({"t_end": 0.0}, "t_end must be > t_start"),
    ({"t_end": -1.0}, "t_end must be > t_start"),
    ({"t_end": float("nan")}, "t_end must be finite"),
    ({"t_end": 1e-3, "n_out": 1}, "n_out must be an integer >= 2"),
    ({"t_end": 1e-3, "n_out": 0}, "n_out must be an integer >= 2"),
    ({"t_end": 1e-3, "t_grid": [0.0, 2e-3, 1e-3]}, r"t_grid must be strictly increasing; t_grid\[2\]"),
    ({"t_end": 1e-3, "t_grid": [0.0, float("inf")]}, "t_grid has a non-finite time"),
    ({"t_end": 1e-3, "t_grid": [0.0]}, "t_grid needs at least 2 times"),
    ({"t_end": 1e-3, "rtol": -1e-6}, "rtol must be > 0"),
    ({"t_end": 1e-3, "atol": 0.0}, "atol must be > 0"),
    ({"t_end": 1e-3, "max_step": -1.0}, "max_step must be > 0"),
])
def test_simulate_rejects_bad_arguments_naming_them(kwargs, match):
    with pytest.raises(ValueError, match=match):
        simulate(_rc(), **kwargs)


def test_a_graph_without_states_is_solved_algebraically():
    """A source on a resistor: no state; the outputs and the ledger still come out."""
    c = Circuit("static")
    c.add(VoltageSource("V", 2.0), "a", "0")
    c.add(Resistor("R", 4.0), "a", "0")
    res = simulate(c, 1.0, n_out=5)
    assert np.allclose(res["R.P_in"], 1.0)  # V^2 / R
    assert np.allclose(res["R.dissipated"], np.linspace(0, 1, 5), rtol=1e-8)
    assert abs(res.ledger().relative_closure) < 1e-8


def test_an_empty_graph_is_an_error_naming_it():
    from pbc_bond import BondGraph
    with pytest.raises(ParameterError, match="graph 'nothing' has no elements"):
        simulate(BondGraph("nothing"), 1.0)


def test_ctrl_c_during_an_integration_is_a_keyboard_interrupt():
    m = lc(1e-6, 1e-6)
    timer = threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            simulate(m, 50.0, n_out=3, max_num_steps=10**9, rtol=1e-12, atol=1e-12)  # ~minutes without Ctrl-C
    finally:
        timer.cancel()
