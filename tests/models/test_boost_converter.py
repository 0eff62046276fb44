"""Chapter II boost converter: eq 1 inductor ramp, ideal ratio at steady state, ngspice."""
import json

import numpy as np
import pytest

from pbc_bond.cli import main
from pbc_bond.models import boost_converter as bc
from pbc_bond.spice import netlist, run_ngspice


@pytest.fixture(scope="module")
def thesis():
    return bc.run("thesis")


@pytest.fixture(scope="module")
def steady():
    return bc.run("steady")


def test_thesis_set_inductor_ramps_as_eq1_until_switch_opens(thesis):
    v = thesis.graph.meta
    ramp = v["V_in"] * v["duty"] * v["period"] / v["L"]  # (1/L) int v_d over the on-time
    assert thesis.i_L.max() == pytest.approx(ramp, rel=0.02)
    # ... and the stored energy goes to the capacitor as a voltage spike well above the supply
    assert thesis.v_out.max() > 10 * v["V_in"]
    assert thesis.E_C.max() == pytest.approx(thesis.E_L.max(), rel=0.15)


def test_steady_set_reaches_the_ideal_conversion_ratio(steady):
    s = steady.summary()
    assert s["v_out_mean_last20pct_V"] == pytest.approx(s["ideal_ratio_V"], rel=0.02)


@pytest.mark.parametrize("name", ["thesis", "steady"])
def test_ledger_closes(name, thesis, steady):
    run = {"thesis": thesis, "steady": steady}[name]
    assert run.result.ledger().relative_closure < 1e-6


@pytest.mark.parametrize("name", ["thesis", "steady"])
def test_boost_matches_ngspice_within_one_percent_of_range(name, thesis, steady):
    run = {"thesis": thesis, "steady": steady}[name]
    v = run.graph.meta
    T = float(run.t[-1])
    # steady set: reltol 1e-4 as for the inverting converters; the passive diode conducts exactly
    # g_off below 0 V, so its Jacobian is ~0 where the switch node starts each switch-off, and
    # ngspice's Newton at reltol 1e-6 gives up there ("timestep too small" at the
    # first edge).  The thesis set (one slow pulse) keeps reltol 1e-6
    sr = run_ngspice(netlist(run.graph), T, T / 4000, max_step=v["period"] * min(v["duty"], 1 - v["duty"]) / 20,
                     reltol=1e-4 if name == "steady" else 1e-6)
    for ours, theirs in ((run.v_out, sr.effort("C_load", "p")), (run.i_L, sr.flow("L", "p"))):
        assert np.max(np.abs(np.interp(run.t, sr.t, theirs) - ours)) / np.ptp(ours) < 0.01


def test_cli_boost_json(capsys):
    assert main(["boost", "--set", "steady", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["v_out_mean_last20pct_V"] == pytest.approx(out["ideal_ratio_V"], rel=0.02)
