"""A hybrid example with a relay (hysteresis), against its closed form.

An RC charged through a relay-switched 10 V source (a thermostat): on below 4 V, off above 6 V.
With tau = RC, the first switch-off is at tau ln(10/4), then the capacitor discharges for
tau ln(6/4) and charges for tau ln(6/4) (= ln((10-4)/(10-6))), forever.
"""
import math

import numpy as np
import pytest

from pbc_bond import ParameterError, simulate
from pbc_bond.components.electrical import Capacitor, Circuit, Resistor, VoltageSource
from pbc_bond.components.signals import Relay


def thermostat():
    c = Circuit("thermostat")
    c.add(VoltageSource("V", law=lambda v: 10.0 * v("relay.s")), "a", "0")
    c.add(Resistor("R", 1e3), "a", "b")
    c.add(Capacitor("C", 1e-3), "b", "0")
    c.add(Relay("relay", lambda v: v("C.q") / 1e-3, low=4.0, high=6.0))
    return c


def test_relay_switching_times_match_the_closed_form():
    r = simulate(thermostat(), 5.0, n_out=501, rtol=1e-11, atol=1e-13)
    times = [e["t"] for e in r.event_log]
    names = [e["event"] for e in r.event_log]
    expected = [math.log(2.5)]
    while expected[-1] + math.log(1.5) < 5.0:
        expected.append(expected[-1] + math.log(1.5))
    assert len(times) == len(expected)
    assert np.max(np.abs(np.array(times) - expected)) < 1e-7
    assert names[0] == "relay.off" and names[1] == "relay.on" and names[2] == "relay.off"
    v = r["C.q"] / 1e-3
    assert np.max(v[r.t > 1.0]) < 6.0 + 1e-6 and np.min(v[r.t > 1.0]) > 4.0 - 1e-6
    assert r.ledger().relative_closure < 1e-6


def test_relay_thresholds_must_be_ordered():
    with pytest.raises(ParameterError, match="relay 'r'"):
        Relay("r", lambda v: v("t"), low=2.0, high=1.0)
