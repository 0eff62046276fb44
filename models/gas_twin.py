"""A gas twin of a converter's volume-flow analogue: the output capacitor a gas vessel, the load
an orifice, both sized to the linear twin's operating point.

:func:`pbc_bond.analogue.analogue` maps the electrical converter into the volume-flow domain law
for law, so its small-signal behaviour is the electrical one scaled by the supply.  A real
pneumatic load differs in two laws, both nonlinear:

* the vessel (volume ``V0``, air at atmosphere when empty, adiabatic): gauge pressure
  ``p(q) = P_atm ((V0/(V0 - q))^gamma - 1)`` of the gas volume ``q`` pushed in (eq 7 integrated,
  as the analogue of :class:`~pbc_bond.components.pneumatic.GasVolume` writes it); sized so that
  its compliance *at atmosphere* is the linear twin's ``C``: ``V0 = gamma P_atm C``.  At the
  operating point ``p_abs`` its compliance is ``C (P_atm/p_abs)^(1 + 1/gamma)``;
* the orifice: ``Q = k dp / (dp^2 + dp_reg^2)^(1/4)`` (turbulent, ``Q ~ sqrt(dp)``, smooth
  through zero), sized so that it passes the linear load's flow at the ideal output pressure.
  Its incremental resistance there is twice its static one, ``2 dp/Q``.

The elements are built in the electrical domain (the converter's own builders place them) and
the whole circuit is mapped by ``analogue``; numbers are SI in both.
"""
from __future__ import annotations

from pbc_bond.analogue import analogue
from pbc_bond.components.generic import C, R
from pbc_bond.domains import ELECTRICAL

from . import converters as cv

P_ATM, GAMMA = 101325.0, 1.4
#: pressure drop below which the orifice law is laminar (Pa)
DP_REG = 100.0


def gas_load(c, v: dict):
    """Place the vessel ``C_out`` and the orifice ``R_load`` at node ``out`` (module docstring)."""
    V0 = GAMMA * P_ATM * v["C"]
    p_op = -v["duty"] / (1 - v["duty"]) * v["V_in"]  # the ideal output (gauge): both loads share it
    k = (p_op**2 + DP_REG**2) ** 0.25 / v["R"]  # Q(p_op) = |p_op| / R
    work = lambda q: P_ATM * V0**GAMMA / (GAMMA - 1) * (V0 - q) ** (1 - GAMMA) - P_ATM * q
    c.add(C("C_out", ELECTRICAL, c=V0 / (GAMMA * P_ATM), q0=0.0,
            law=lambda q, par: P_ATM * ((V0 / (V0 - q)) ** GAMMA - 1), energy=lambda q, par: work(q) - work(0.0)),
          "out", "0")
    c.add(R("R_load", ELECTRICAL, flow_law=lambda e, look: k * e / (e**2 + DP_REG**2) ** 0.25), "out", "0")
    c.meta = {**v, "V0": V0, "k_orifice": k, "p_op": p_op}
    return c


def gas_twin(name: str, p_in_gauge: float = 50e3, **overrides):
    """The gas twin of converter ``name`` (``"buck_boost"`` or ``"cuk"``) with its supply at
    ``p_in_gauge`` (Pa above atmosphere), in the volume-flow domain."""
    circuit = cv.BUILDERS[name](V_in=p_in_gauge, load=gas_load, **overrides)
    g = analogue(circuit, "volume_flow", name=f"{name}_gas_twin")
    g.meta = dict(circuit.meta)
    return g


def linear_twin(name: str, p_in_gauge: float = 50e3, **overrides):
    """The volume-flow analogue of converter ``name`` (every law kept)."""
    circuit = cv.BUILDERS[name](V_in=p_in_gauge, **overrides)
    g = analogue(circuit, "volume_flow", name=f"{name}_volume_flow")
    g.meta = dict(circuit.meta)
    return g


