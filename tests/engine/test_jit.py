"""JIT compilation (casadi + gcc) changes speed, not results."""
import shutil

import numpy as np
import pytest

from pbc_bond import Model, simulate
from pbc_bond.components.electrical import Capacitor, Circuit, Diode, Resistor, VoltageSource


@pytest.mark.skipif(shutil.which("gcc") is None, reason="no C compiler (CI installs gcc)")
def test_jit_model_gives_the_same_trajectory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # casadi writes its JIT sources into the working directory
    c = Circuit("rdc")
    c.add(VoltageSource("V", 5.0), "a", "0")
    c.add(Resistor("R", 100.0), "a", "b")
    c.add(Diode("D", g_on=10.0, g_off=1e-6, v_f=0.6, width=0.01), "b", "c")
    c.add(Capacitor("C", 1e-4), "c", "0")
    plain = simulate(Model(c), 0.05, n_out=101, rtol=1e-10, atol=1e-12)
    fast = simulate(Model(c, jit=True), 0.05, n_out=101, rtol=1e-10, atol=1e-12)
    assert np.max(np.abs(fast["C.q"] - plain["C.q"])) < 1e-12
    assert fast["C.q"][-1] > 0.5 * 4.4e-4  # it charged towards 5 V - 0.6 V
