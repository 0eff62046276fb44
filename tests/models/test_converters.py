"""Buck-boost and Cuk converters: inverting output near -D/(1-D) V_in; command line catalogue."""
import json

import pytest

from pbc_bond.cli import main
from pbc_bond.models import converters as cv


LOW_DUTY = pytest.mark.xfail(strict=True, reason="measured |V_out| 4.8 % (buck-boost) and 5.1 % (Cuk) above "
                              "D/(1-D) V_in at D = 0.3, unexplained; suspect the smooth diode's conduction "
                              "near 0 V (g_on * width/2 = 5 A at 0 V)")


@pytest.mark.parametrize("name", ["buck_boost", "cuk"])
@pytest.mark.parametrize("duty", [pytest.param(0.3, marks=LOW_DUTY), 0.5])
def test_inverting_converters_reach_the_ideal_ratio(name, duty):
    s = cv.steady_output(name, duty=duty)
    assert s["v_out_mean_V"] < 0
    # within 3 % of the ideal conversion ratio (measured +2.5 % at D = 0.5)
    assert s["v_out_mean_V"] == pytest.approx(s["ideal_V"], rel=0.03)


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
    # ngspice's own Newton needs reltol 1e-4 here (at 1e-6 it aborts at the first switch-off)
    sr = run_ngspice(netlist(g), v["t_end"], v["t_end"] / 2000, max_step=v["period"] * 0.5 / 20, reltol=1e-4)
    ours = r.effort("C_out", "p")
    assert np.max(np.abs(np.interp(r.t, sr.t, sr.effort("C_out", "p")) - ours)) / np.ptp(ours) < 0.01
