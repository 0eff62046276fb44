"""The pneumatic buck-boost in the frequency domain: its periodic steady state by finite-difference
shooting (``pbc-bond pss``) against a long transient, the switched small-signal DC gain against the
slope of two periodic steady states, and the averaged method's refusal."""
from __future__ import annotations

import json

import numpy as np
import pytest

from pbc_bond import Model, periodic_steady_state, simulate, switched_response
from pbc_bond.cli import main
from pbc_bond.models import pneumatic_converters as pc


def _json(capsys, argv, status=0):
    assert main(argv) == status
    return json.loads(capsys.readouterr().out)


def test_pss_cli_against_a_long_transient(capsys):
    """The transient from the same start (rest, load at atmosphere, t0 mid off-time) meets the shooting's
    cycle-to-cycle tolerance 1e-7 only after 162 periods (measured; 1e-5 after 97): its slowest Floquet
    multiplier is 0.926.  100 periods leave the mean within a few Pa of the settled one."""
    d = _json(capsys, ["pss", "pneumatic_buck_boost", "--json"])
    for key in ("period_s", "converged", "newton_iterations", "residual", "periods_simulated", "wall_s", "mean",
                "ripple", "x0", "provenance"):
        assert key in d
    assert d["converged"] and d["residual"] <= 1e-7 and d["monodromy"] == "finite_difference"
    T, t0, n = d["period_s"], d["t0_s"], 100
    g = pc.buck_boost()
    m = Model(g)
    grid = np.concatenate([t0 + T * np.arange(n), t0 + (n - 1) * T + np.linspace(0, T, 2001)[1:]])
    res = simulate(m, t0 + n * T, t_grid=grid, t_start=t0, rtol=1e-9, atol=1e-9)
    k = res.t >= t0 + (n - 1) * T - 1e-12
    last = np.trapezoid(res["load.p"][k], res.t[k]) / T
    assert d["mean"]["p_load"] == pytest.approx(last, rel=2e-4)  # the contract: 5e-3
    assert d["ripple"]["p_load"] == pytest.approx(np.ptp(res["load.p"][k]), rel=0.01)
    # the transient's own cycle-to-cycle change after 100 periods: still far from the tolerance the
    # shooting met in fewer periods
    x = np.array([res[s] for s in m.dae.x_names])
    a, b = x[:, n - 1], x[:, -1]
    floor = 1e-9 * m.start(m.parameters(None))[1]
    rel = np.abs(b - a) / np.maximum(np.maximum(np.abs(a), np.abs(b)), floor)
    assert rel.max() > 10 * d["tolerance"]
    assert d["periods_simulated"] <= n


def test_switched_dc_gain_is_the_slope_of_the_periodic_steady_state():
    """``load.p / supply.p`` at 0.1 mHz (a hundredth of the slowest mode's corner, 0.01 Hz) against the
    central difference of two periodic steady states at the supply +- 1 %."""
    g = pc.buck_boost()
    m = Model(g)
    T = g.meta["period"]
    t0 = 0.5 * (1 + g.meta["duty"]) * T
    ps = g.meta["p_supply"]
    kw = {"t0": t0, "tol": 1e-7, "monodromy": "finite_difference"}
    pss = periodic_steady_state(m, T, **kw)
    assert pss.converged
    H0 = switched_response(m, pss, "supply.p", ["load.p"], [1e-4]).H[0, 0]
    means = [periodic_steady_state(m, T, params={"supply.p": ps * f}, x0=pss.x0, **kw) for f in (0.99, 1.01)]
    assert all(r.converged for r in means)
    slope = (means[1].mean("load.p") - means[0].mean("load.p")) / (0.02 * ps)
    assert H0.real == pytest.approx(slope, rel=0.02) and abs(H0.imag) < 0.02 * abs(H0.real)


def test_bode_cli_averaged_refuses_a_pneumatic_converter(capsys):
    assert main(["bode", "pneumatic_buck_boost", "--input", "p_supply", "--output", "p_load"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "--method switched" in err and "one full stroke" in err
    assert main(["bode", "pneumatic_cuk", "--input", "duty", "--output", "p_load", "--method", "switched"]) == 2
    assert "declares the inputs p_supply, A_use" in capsys.readouterr().err
