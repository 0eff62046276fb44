"""Buck-boost and Cuk converters: inverting output near -D/(1-D) V_in; command line catalogue."""
import json

import pytest

from pbc_bond.cli import main
from pbc_bond.models import converters as cv


@pytest.mark.parametrize("name", ["buck_boost", "cuk"])
@pytest.mark.parametrize("duty", [0.3, 0.5, 0.8])
def test_inverting_converters_reach_the_ideal_ratio(name, duty):
    s = cv.steady_output(name, duty=duty)
    assert s["v_out_mean_V"] < 0
    # within 3 % of the ideal conversion ratio (measured -0.37/+0.48 % at D = 0.3, -0.58/-0.43 %
    # at 0.5, -2.50/-2.77 % at 0.8, where the conduction losses pull it down)
    assert s["v_out_mean_V"] == pytest.approx(s["ideal_V"], rel=0.03)


@pytest.mark.parametrize("name", ["buck_boost", "cuk"])
@pytest.mark.parametrize("duty", [0.5, 0.8])
def test_conduction_loss_model_predicts_the_output(name, duty):
    # the averaged model with switch and diode resistance (ideal inductors, no switch-node
    # capacitance, ideal edges): within 1 % (measured -0.36/-0.21 % at D = 0.5, -0.50/-0.78 % at
    # 0.8; the 20 ns PWM edges shorten the effective on-time by about one edge time)
    s = cv.steady_output(name, duty=duty)
    assert s["v_out_mean_V"] == pytest.approx(cv.loss_model_output(name, duty=duty), rel=0.01)


@pytest.mark.parametrize("name", ["buck_boost", "cuk"])
def test_the_diode_dissipates(name):
    """A passive diode books a positive loss: its conduction loss ``~ I^2 / g_on`` over the run
    (a diode conducting at 0 V, as a centred smooth knee does, booked a negative one)."""
    s = cv.steady_output(name, t_end=2e-3)
    ledger = s["result"].ledger()
    assert ledger.dissipated["D"] > 0
    assert min(ledger.dissipated.values()) >= 0


def test_list_models_names_every_model(capsys):
    assert main(["list-models"]) == 0
    out = capsys.readouterr().out
    for name in ("pbc_prototype", "pbc_lossless", "boost", "buck_boost", "cuk"):
        assert name in out


def test_run_model_with_a_parameter(capsys):
    assert main(["run", "cuk", "--param", "duty=0.4", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["duty"] == 0.4 and out["v_out_mean_V"] < 0


@pytest.mark.parametrize("name", ["buck_boost", "cuk"])
def test_converters_match_ngspice_within_one_percent_of_range(name):
    import numpy as np

    from pbc_bond.spice import netlist, run_ngspice
    s = cv.steady_output(name, duty=0.5, t_end=3e-3)
    g, r = s["graph"], s["result"]
    v = g.meta
    # the converters' ngspice options (cv.SPICE_OPTIONS: at ngspice's reltol 1e-6 it aborts at the
    # first switch-off, at 1e-4 with abstol 1e-12 A at the buck-boost's 1 nF switch node)
    sr = run_ngspice(netlist(g), v["t_end"], v["t_end"] / 2000, max_step=v["period"] * 0.5 / 20, **cv.SPICE_OPTIONS)
    ours = r.effort("C_out", "p")
    assert np.max(np.abs(np.interp(r.t, sr.t, sr.effort("C_out", "p")) - ours)) / np.ptp(ours) < 0.01
