"""Electrical buck-boost and Cuk converters (thesis Chapter IV's next topologies), assembled
from the electrical parts with a PWM switch; ideal ratio ``V_out / V_in = -D / (1 - D)``."""
from __future__ import annotations

import numpy as np

from pbc_bond import simulate
from pbc_bond.params import merge_overrides
from pbc_bond.components.electrical import (Capacitor, Circuit, CurrentSource, Diode, Inductor, Resistor,
                                            Switch, VoltageSource, pwm)
from pbc_bond.components.signals import clock_parameters

DEFAULTS = {"V_in": 12.0, "L": 100e-6, "C": 100e-6, "C1": 10e-6, "R": 10.0, "period": 20e-6, "duty": 0.5,
            "r_on": 10e-3, "r_off": 1e6, "g_on": 1e3, "g_off": 1e-6, "edge": 20e-9,
            "C_sw": 1e-9,  # the switch's output capacitance: ~0.1-1 nF for a 12 V / 1 A MOSFET
            "i_load": 0.0,  # a current drawn from the output node: the output impedance's input
            "t_end": 10e-3}

#: ngspice options for these circuits' transients (:class:`pbc_bond.spice.TranOptions`).  With the
#: 1 nF switch node the buck-boost's transient stops ("Timestep too small" at the switch node or
#: the output) at the defaults (reltol 1e-4, abstol 1e-12 A) and, for some duties, run lengths
#: and step bounds, at either option alone; with both these it completed every case tried
#: (both converters, D = 0.2-0.8, 3 and 10 ms, the clock's step bound or period/40)
SPICE_OPTIONS = {"reltol": 2e-4, "abstol": 1e-10}


def _circuit(name: str, v: dict) -> Circuit:
    """A circuit with the supply at node ``in`` (the part every converter starts from)."""
    c = Circuit(name)
    c.add(VoltageSource("V_in", v["V_in"]), "in", "0")
    c.meta = v
    return c


def _switch(c: Circuit, v: dict) -> Switch:
    """The PWM switch; its period, duty and edge are graph parameters (the duty a small-signal input,
    all three an FMU's tunable parameters)."""
    clock = pwm(v["period"], v["duty"], v["edge"], symbols=clock_parameters(c, v["period"], v["duty"], v["edge"]))
    return Switch("SW", clock, r_on=v["r_on"], r_off=v["r_off"])


def _diode(v: dict) -> Diode:
    return Diode("D", g_on=v["g_on"], g_off=v["g_off"], v_f=0.0, width=1e-2)


def load_current(c: Circuit, node: str, i_load: float) -> Circuit:
    """A current source drawing the graph parameter ``i_load`` (A, default 0) from ``node``: the
    small-signal input of the output impedance ``Z_out = -d v_out / d i_load`` (positive at DC
    for a converter with losses; the ideal converter's ``R || sL/D'^2 || 1/(sC)``)."""
    i = c.param("i_load", i_load, "A", doc="load current drawn from the output node")
    return c.add(CurrentSource("I_load", -i), node, "0")  # delivers -i_load into the node


def _load(c: Circuit, v: dict) -> Circuit:
    """Output capacitor and load resistor at node ``out``."""
    c.add(Capacitor("C_out", v["C"]), "out", "0")
    c.add(Resistor("R_load", v["R"]), "out", "0")
    return c


def buck_boost(load=None, **overrides) -> Circuit:
    """Switch in -> sw, inductor sw -> 0, diode out -> sw (inverting), C || R at out.

    ``load(circuit, values)`` places another output capacitor and load at node ``out``
    (:func:`pbc_bond.models.gas_twin.gas_load`); default the linear ``C_out || R_load``."""
    v = merge_overrides(DEFAULTS, overrides, "buck_boost")
    c = _circuit("buck_boost", v)
    c.add(_switch(c, v), "in", "sw")
    c.add(Inductor("L", v["L"]), "sw", "0")
    c.add(Capacitor("C_sw", v["C_sw"]), "sw", "0")
    c.add(_diode(v), "out", "sw")
    return load_current((load or _load)(c, v), "out", v["i_load"])


def cuk(load=None, **overrides) -> Circuit:
    """L1 in -> a, switch a -> 0, coupling C1 a -> b, diode b -> 0, L2 b -> out, C || R at out
    (``load``: as for :func:`buck_boost`)."""
    v = merge_overrides(DEFAULTS, overrides, "cuk")
    c = _circuit("cuk", v)
    c.add(Inductor("L1", v["L"]), "in", "a")
    c.add(_switch(c, v), "a", "0")
    c.add(Capacitor("C_sw", v["C_sw"]), "a", "0")
    c.add(Capacitor("C1", v["C1"]), "a", "b")
    c.add(_diode(v), "b", "0")
    c.add(Inductor("L2", v["L"]), "b", "out")
    return load_current((load or _load)(c, v), "out", v["i_load"])


BUILDERS = {"buck_boost": buck_boost, "cuk": cuk}


def settle(graph, t_end: float):
    """Simulate ``graph`` to ``t_end``: ``(result, mean effort on C_out over the last 20 %)``.

    Shared by the circuits and their analogues in other domains (same element names)."""
    res = simulate(graph, t_end, n_out=2001, rtol=1e-9, atol=1e-11)  # ledger closes to ~1e-7 (1e-8: 2e-6)
    out = res.effort("C_out", "p")
    return res, float(np.mean(out[int(0.8 * len(out)):]))


def steady_efficiency(res) -> float:
    """Power into the load over power from the supply, from the ledger's quadratures over the
    last 20 % of the run (energy differences, so the switching ripple averages out exactly)."""
    k = int(0.8 * len(res.t))
    load = res["R_load.dissipated"][-1] - res["R_load.dissipated"][k]
    supplied = res["V_in.supplied"][-1] - res["V_in.supplied"][k]
    return float(load / supplied)


def steady_output(name: str, **overrides) -> dict:
    """Simulate to ``t_end``; mean output voltage over the last 20 % and the ideal ratio."""
    g = BUILDERS[name](**overrides)
    v = g.meta
    res, v_mean = settle(g, v["t_end"])
    return {"model": name, "duty": v["duty"], "v_out_mean_V": v_mean,
            "ideal_V": -v["duty"] / (1 - v["duty"]) * v["V_in"],
            "ledger_relative_closure": res.ledger().relative_closure, "efficiency": steady_efficiency(res),
            "result": res, "graph": g}


def loss_model_output(name: str, **overrides) -> float:
    """Averaged steady-state output with conduction losses (switch ``r_on``, diode ``1/g_on``).

    Both topologies pass ``I_out/(1 - D)`` through the switch for ``D`` of the period and
    through the diode for the rest (for the Cuk: ``I_L1 + I_L2``), so
    ``V_out = -V_in D/(1-D) / (1 + (D r_on + (1-D) r_D) / ((1-D)^2 R))`` (ideal inductors and
    capacitors; knee voltage 0).
    """
    if name not in BUILDERS:
        raise KeyError(f"unknown converter {name!r}; known: {sorted(BUILDERS)}")
    v = merge_overrides(DEFAULTS, overrides, name)
    D, R = v["duty"], v["R"]
    r_d = 1.0 / v["g_on"]
    ideal = -v["V_in"] * D / (1 - D)
    return ideal / (1 + (D * v["r_on"] + (1 - D) * r_d) / ((1 - D) ** 2 * R))
