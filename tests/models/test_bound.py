"""The energy bound of one reclaiming stroke (pbc_bond.models.bound) against full simulations.

The bound says: with the ball's energy at sealing, no leak and a perfect check valve cannot
deliver more than ``max_rise`` in one stroke.  A full simulation with the leak closed and the
ideal check valve (``PrototypeOptions(check_valve="ideal")``, fully open 100 Pa above the
cracking pressure) must reclaim at most that in its first stroke, and not much less (the
bound is tight, not vacuous).  It replaces the strict xfail on the thesis's Sim column (<= 10 %):
the bound shows which rows of that column the printed model cannot reach.
"""
import json

import numpy as np
import pytest

from pbc_bond.cli import main
from pbc_bond.models import bound
from pbc_bond.models import pbc_prototype as pp
from pbc_bond.units import psig_to_pa

IDEAL = pp.PrototypeOptions(check_valve="ideal")
OPEN = {"A_leak": 0.0, "A_cv_max": 1e-4}


def _first_stroke(supply_pa, L2):
    """Tank rise by the ball's first stop after sealing, and the net work V1 did after sealing."""
    ev = pp.run_event(supply_pa, L2, 0.26, options=IDEAL, extra=OPEN, n_out=8001)
    r, P, meta = ev.result, pp.parameters(), pp.model(IDEAL).graph.meta
    vel = r["cell.ball.p"] / meta["m_ball"]
    gap = r["cell.ball.z"] + P["D"].value / 2 - P["L1"].value - P["h_vent"].value
    k = int(np.argmax(gap >= 0))
    stop = k + int(np.argmax(vel[k:] <= 0))
    sl = slice(k, stop + 1)
    w1 = float(np.trapezoid((r["cell.V1.p"][sl] - P["P_atm"].value) * meta["A"] * vel[sl], r.t[sl]))
    return float(r["tank.p"][stop] - r["tank.p"][0]), w1


@pytest.mark.parametrize("psig,L2", [(80, 0.1422), (80, 0.1041), (80, 0.0660), (70, 0.1168)])
def test_simulation_reclaims_at_most_what_the_bound_allows(psig, L2):
    p = psig_to_pa(psig)
    dP, w1 = _first_stroke(p, L2)
    seal = bound.sealing_state(p, L2, 0.26, IDEAL, OPEN)
    c = bound.StrokeConstants.of(seal, p, 0.26, IDEAL)
    allowed = bound.max_rise(seal.KE + max(w1, 0.0), c)
    assert 0.0 < dP <= allowed
    assert dP > 0.4 * allowed  # a bound, not a vacuous one
    assert abs(w1) < 0.02 * seal.KE  # V1 is vented once V2 is sealed: the ball's KE is the budget


def test_energy_needed_grows_with_the_rise_and_adds_up():
    seal = bound.sealing_state(psig_to_pa(80), 0.1422)
    c = bound.StrokeConstants.of(seal, psig_to_pa(80))
    e0, e1 = bound.energy_needed(0.0, c), bound.energy_needed(2000.0, c)
    assert e1["total"] > e0["total"] > 0
    assert e1["push_out"] > 0 == e0["push_out"]
    for e in (e0, e1):
        assert e["total"] == pytest.approx(e["compression"] + e["push_out"] + e["gravity"] + e["damping"])
        assert e["damping"] > 0 and e["gravity"] > 0
    # no damping: the bound is the adiabatic work net of the atmosphere plus the lift
    free = bound.energy_needed(0.0, bound.StrokeConstants(**{**c.__dict__, "b": 0.0}))
    assert free["damping"] == 0.0
    assert bound.max_rise(e1["total"], c) == pytest.approx(2000.0, abs=0.01)


def test_bound_json_has_12_rows_and_the_approach_does_not_depend_on_L2(capsys):
    assert main(["bound", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["rows"]) == 12
    for r in out["rows"]:
        assert {"supply_psig", "L2_mm", "E_available_J", "E_needed_sim_J", "E_needed_exp_J"} <= set(r)
        assert r["E_needed_sim_J"] > 0 and r["E_available_J"] > 0
    assert {"pbc_bond", "casadi", "python", "model", "parameters"} <= set(out["provenance"])
    e80 = [r["E_available_J"] for r in out["rows"] if r["supply_psig"] == 80]
    assert max(e80) - min(e80) < 0.005 * max(e80)
    # the long rows of the thesis's Sim column need more than the printed drive gives
    long80 = [r for r in out["rows"] if r["supply_psig"] == 80 and r["L2_mm"] > 140]
    assert long80[0]["E_needed_sim_J"] > long80[0]["E_available_J"]
