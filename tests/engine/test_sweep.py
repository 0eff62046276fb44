"""Parameter sweeps: one compiled function mapped over a grid, serial == threads == simulate."""
import numpy as np
import pytest

from pbc_bond import ParameterError, simulate
from pbc_bond.sweep import sweep

from ._circuits import rc as _rc


def test_sweep_modes_agree_with_each_other_and_with_simulate():
    m = _rc()
    r = np.linspace(500, 2000, 6)
    out = {mode: sweep(m, {"R.r": r}, 1e-3, ["C.q", "V.supplied"], parallel=mode, rtol=1e-10, atol=1e-12)
           for mode in ("serial", "map", "thread")}
    assert np.allclose(out["serial"].values, out["thread"].values, rtol=1e-12, atol=0)
    assert np.allclose(out["serial"].values, out["map"].values, rtol=1e-12, atol=0)
    exact = 1e-6 * (1 - np.exp(-1e-3 / (r * 1e-6)))
    assert np.allclose(out["thread"].values[:, 0], exact, rtol=1e-7)
    res = simulate(m, 1e-3, n_out=3, params={"R.r": r[2]}, rtol=1e-10, atol=1e-12)
    assert out["thread"].values[2, 1] == pytest.approx(res["V.supplied"][-1], rel=1e-8)


def test_sweep_names_unknown_outputs_and_parameters():
    m = _rc()
    with pytest.raises(ParameterError, match="C.nope"):
        sweep(m, {"R.r": [1.0]}, 1e-3, ["C.nope"])
    with pytest.raises(ParameterError, match="R.x"):
        sweep(m, {"R.x": [1.0]}, 1e-3, ["C.q"])
