"""The ledger's relative closure is relative to the energy that moved, not to the net entries."""
import math

import pytest

from pbc_bond import simulate
from pbc_bond.components.electrical import Capacitor, Circuit, Inductor, Resistor, VoltageSource


def _lc():
    c = Circuit("lc")
    c.add(Capacitor("C", 1.0, v0=1.0), "a", "0")
    c.add(Inductor("L", 1.0), "a", "0")
    return c


def test_a_lossless_oscillator_back_at_its_start_closes():
    r = simulate(_lc(), 2 * math.pi, n_out=401, rtol=1e-9, atol=1e-12)
    led = r.ledger()
    assert max(abs(v) for v in led.stored.values()) < 1e-6  # every net entry ~0 ...
    assert led.peak_swing == pytest.approx(0.5, rel=1e-4)  # ... but 0.5 J swung C <-> L
    assert led.relative_closure == pytest.approx(abs(led.closure) / led.peak_swing)
    assert led.relative_closure < 1e-6


def test_a_source_into_a_resistor_is_relative_to_the_energy_supplied():
    c = Circuit("rv")
    c.add(VoltageSource("V", 2.0), "a", "0")
    c.add(Resistor("R", 4.0), "a", "b")
    c.add(Capacitor("C", 1e-3), "b", "0")
    led = simulate(c, 0.1, n_out=101, rtol=1e-10, atol=1e-12).ledger()
    assert led.scale == pytest.approx(max(led.supplied["V"], led.peak_swing))
    assert led.relative_closure == pytest.approx(abs(led.closure) / led.supplied["V"])
