"""Design optimisation: maximum power transfer (a static source-resistor-load chain: the load
takes most power at R_load = R_source), with a constraint that moves the optimum onto a bound,
checked against a brute-force grid."""
import numpy as np
import pytest

import pbc_bond
from pbc_bond import ParameterError
from pbc_bond.components.electrical import Circuit, Resistor, VoltageSource


def _divider():
    c = Circuit("divider")
    c.add(VoltageSource("V", 2.0), "a", "0")
    c.add(Resistor("Rs", 1.0), "a", "b")
    c.add(Resistor("RL", 3.0), "b", "0")
    return pbc_bond.Model(c)


def test_maximum_power_transfer_and_the_grid_agree():
    m = _divider()
    r = pbc_bond.optimise(m, "RL.dissipated", {"RL.r": (0.1, 10.0)}, t_end=1.0, starts=4, workers=1)
    # P = V^2 RL / (Rs + RL)^2, maximal (1 W) at RL = Rs = 1 ohm
    assert r.success and r.design["RL.r"] == pytest.approx(1.0, rel=1e-4)
    assert r.objective_value == pytest.approx(1.0, rel=1e-8) and r.on_bound == []
    g = r.verify_grid(200, workers=1)
    assert g["points"] >= 200 and g["failed"] == 0
    assert r.objective_value >= g["grid_best_objective"] and g["grid_best_objective"] > 0.99


def test_a_constraint_puts_the_optimum_on_it_and_bounds_are_reported():
    m = _divider()
    cap = lambda v: v["RL.P_in"]  # the load's power, at most 0.5 W
    r = pbc_bond.optimise(m, "RL.dissipated", {"RL.r": (2.0, 10.0)}, t_end=1.0, outputs=["RL.P_in"],
                          starts=3, workers=1)
    assert r.design["RL.r"] == pytest.approx(2.0, abs=1e-6) and r.on_bound == ["RL.r"]
    c = pbc_bond.optimise(m, "RL.dissipated", {"RL.r": (0.1, 10.0)}, t_end=1.0, outputs=["RL.P_in"],
                          constraints=[(cap, 0.0, 0.5)], starts=3, workers=1)
    assert c.objective_value == pytest.approx(0.5, rel=1e-6)
    with pytest.raises(ParameterError, match="'R.x' is not a parameter"):
        pbc_bond.optimise(m, "RL.dissipated", {"R.x": (0.1, 1.0)}, t_end=1.0)


def test_the_answer_is_never_worse_than_the_screen_and_an_early_stop_is_not_converged():
    m = _divider()
    r = pbc_bond.optimise(m, "RL.dissipated", {"RL.r": (0.1, 10.0)}, t_end=1.0, starts=6, workers=1)
    assert r.success and r.screen.points == 7 and r.screen.evaluated == 7
    assert r.objective_value >= r.screen.best_objective
    lines: list[str] = []
    stopped = pbc_bond.optimise(m, "RL.dissipated", {"RL.r": (0.1, 10.0)}, t_end=1.0, starts=6, workers=1,
                                max_iter=1, progress=lines.append)
    assert not stopped.success and stopped.status.startswith("not converged: ")
    assert "Maximum_Iterations_Exceeded" in stopped.status
    assert stopped.objective_value >= stopped.screen.best_objective
    assert lines[0].startswith("screening 7 designs") and any(l.startswith("local search 1/") for l in lines)
    assert stopped.as_dict()["screen"]["best_objective"] == stopped.screen.best_objective


def test_an_optimum_at_a_kink_is_certified_by_compass_polls():
    """The load power held closest to 0.75 W, ``-|P - 0.75|``, peaks where its slope jumps
    (RL = 3 ohm on the branch above the matched load): IPOPT cannot meet its KKT test there; the
    answer is compass stationary, with one-sided slopes of opposite sign."""
    import casadi as cs
    m = _divider()
    target = lambda v: -cs.fabs(v["RL.P_in"] - 0.75)
    r = pbc_bond.optimise(m, target, {"RL.r": (1.5, 10.0)}, t_end=1.0, outputs=["RL.P_in"], starts=4, workers=1)
    # P = 4 RL / (1 + RL)^2 = 0.75 at RL = 3 (and 1/3, outside the box)
    assert r.success, r.status
    assert r.design["RL.r"] == pytest.approx(3.0, rel=1e-3) and r.objective_value == pytest.approx(0.0, abs=1e-4)
    best = r.local_optima[0]
    assert best.certificate is not None and best.certificate["stationary"], best.status
    left, right = best.certificate["slopes"]["RL.r"]
    # dP/dRL at 3 ohm = 4 (1 - RL) / (1 + RL)^3 = -0.125 per ohm: the objective rises at +0.125, falls at -0.125
    assert left == pytest.approx(0.125, rel=0.05) and right == pytest.approx(-0.125, rel=0.05)
    assert "compass stationary" in best.status
