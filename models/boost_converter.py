"""The Chapter II electrical boost converter (Fig 2-1), built from the electrical parts.

Circuit: supply ``V_in`` (+ at ``in``) -> inductor ``L`` (``in`` -> ``sw``) -> switch ``SW``
(``sw`` -> ground, PWM) and diode ``D`` (``sw`` -> ``out``) -> load ``C_load || R_load``
(``out`` -> ground).  A small switch-node capacitance ``C_sw`` (the switch's output
capacitance) makes the switch-node voltage a state: without it the node voltage is an
algebraic unknown scaled by ``1/g_off`` when the switch opens, which IDAS cannot converge on.  Parameter sets in ``parameters/boost_converter.toml``: ``thesis`` (as
the thesis states them) and ``steady`` (a 10 us period).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from pbc_bond import Result, simulate
from pbc_bond.components.electrical import (Capacitor, Circuit, Diode, Inductor, Resistor, Switch,
                                            VoltageSource, pwm)
from pbc_bond.components.signals import clock_parameters
from pbc_bond.models.converters import load_current
from pbc_bond.params import ParamEntry, load_parameter_sets, merge_overrides

PARAMETER_FILE = Path(__file__).with_name("parameters") / "boost_converter.toml"


@lru_cache(maxsize=None)
def parameter_sets() -> dict[str, dict[str, ParamEntry]]:
    return load_parameter_sets(PARAMETER_FILE)


def values(set_name: str = "thesis") -> dict[str, float]:
    """The SI values of the boost converter's parameter set ``set_name`` (``thesis`` or ``steady``)."""
    sets = parameter_sets()
    if set_name not in sets:
        raise KeyError(f"no boost parameter set '{set_name}'; sets: {', '.join(sets)}")
    return {k: e.value for k, e in sets[set_name].items()}


def build(set_name: str = "thesis", **overrides: float) -> Circuit:
    """The boost converter graph of a parameter set (SI overrides by name)."""
    v = merge_overrides(values(set_name), overrides, f"boost ({set_name} set)")
    c = Circuit(f"boost_{set_name}")
    c.add(VoltageSource("V_in", v["V_in"]), "in", "0")
    c.add(Inductor("L", v["L"]), "in", "sw")
    clock = pwm(v["period"], v["duty"], v["edge"], symbols=clock_parameters(c, v["period"], v["duty"], v["edge"]))
    c.add(Switch("SW", clock, r_on=v["r_on"], r_off=v["r_off"]), "sw", "0")
    c.add(Capacitor("C_sw", v["C_sw"]), "sw", "0")
    c.add(Diode("D", g_on=v["g_on"], g_off=v["g_off"], v_f=v["v_f"], width=v["width"]), "sw", "out")
    c.add(Capacitor("C_load", v["C_load"]), "out", "0")
    c.add(Resistor("R_load", v["R_load"]), "out", "0")
    load_current(c, "out", v["i_load"])
    c.meta = v
    return c


@dataclass
class BoostRun:
    """One simulation of the boost converter."""

    graph: Circuit
    result: Result
    t: np.ndarray
    v_out: np.ndarray
    i_L: np.ndarray
    E_L: np.ndarray
    E_C: np.ndarray

    def summary(self) -> dict:
        v = self.graph.meta
        n = len(self.t)
        tail = slice(int(0.8 * n), n)
        led = self.result.ledger()
        return {
            "v_out_peak_V": float(np.max(self.v_out)), "i_L_peak_A": float(np.max(self.i_L)),
            "v_out_mean_last20pct_V": float(np.mean(self.v_out[tail])),
            "ideal_ratio_V": v["V_in"] / (1 - v["duty"]),
            "E_L_peak_J": float(np.max(self.E_L)), "E_C_peak_J": float(np.max(self.E_C)),
            "ledger_relative_closure": led.relative_closure,
            "supplied_J": sum(led.supplied.values()), "dissipated_J": sum(led.dissipated.values()),
        }


def run(set_name: str = "thesis", t_end: float | None = None, n_out: int = 4001, **overrides) -> BoostRun:
    """Simulate a parameter set over ``t_end`` (default: the set's ``t_end``)."""
    g = build(set_name, **overrides)
    v = g.meta
    T = t_end if t_end is not None else v["t_end"]
    res = simulate(g, T, n_out=n_out, rtol=1e-7, atol=1e-9)
    v_out = res.effort("C_load", "p")
    i_L = res.flow("L", "p")
    return BoostRun(g, res, res.t, v_out, i_L, res["L.E"], res["C_load.E"])
