"""The Chapter III prototype: conservation, robustness, bad input, and the thesis targets."""
import json

import numpy as np
import pytest

from pbc_bond import ParameterError
from pbc_bond.cli import main
from pbc_bond.models import pbc_prototype as pp
from pbc_bond.models import table33
from pbc_bond.units import psig_to_pa

SUPPLY = psig_to_pa(80.0)


@pytest.fixture(scope="module")
def event():
    return pp.run_event(SUPPLY, 0.09144)


def test_mass_is_conserved():
    r = pp.run_event(SUPPLY, 0.09144, rtol=1e-10).result
    names = [n for n in r.names if n.endswith(".m") and not n.endswith(".disk.m")]
    delivered = [n for n in r.names if n.endswith(".m_delivered")]
    total = sum(r[n] for n in names) - sum(r[n] for n in delivered)
    assert len(names) == 5 and len(delivered) == 2
    assert np.max(np.abs(total / total[0] - 1)) < 1e-9


def test_energy_ledger_closes(event):
    led = event.ledger
    assert led.relative_closure <= 1e-6
    assert led.dissipated["cell.damper"] > 0
    assert event.E_reclaimed > 0
    # the eq 29 estimate and the enthalpy the valve passed agree to the tank's (tiny) volume change
    assert event.H_check_valve == pytest.approx(event.E_reclaimed, rel=1e-3)


def test_eq3_drive_is_one_unrestricted_volume_under_the_ball(event):
    """Option drive="eq3" (V1 = A z + V_exhaust, no solenoid or inlet): the same exhaust gas
    launches the ball harder, so more is reclaimed than through the orifice chain; mass and
    energy still balance."""
    ev = pp.run_event(SUPPLY, 0.09144, options=pp.PrototypeOptions(drive="eq3"))
    g = pp.model(pp.PrototypeOptions(drive="eq3")).graph
    assert "solenoid" not in g.elements and "inlet" not in g.elements
    assert ev.result["cell.V1.p"][0] == pytest.approx(SUPPLY)
    assert ev.E_reclaimed > 2 * event.E_reclaimed
    assert ev.ledger.relative_closure <= 1e-6


def test_eq18_drive_feeds_V1_through_the_solenoid_alone(event):
    """Option drive="eq18": the exhaust chamber -> A_exhaust -> V1, tubing 2 part of V1 at
    atmosphere, no inlet orifice.  One restriction instead of two: a harder launch than the
    default chain, a softer one than eq3; mass and energy balance."""
    opt = pp.PrototypeOptions(drive="eq18")
    g = pp.model(opt).graph
    assert "solenoid" in g.elements and "inlet" not in g.elements and "tubing2" not in g.elements
    ev = pp.run_event(SUPPLY, 0.09144, options=opt)
    eq3 = pp.run_event(SUPPLY, 0.09144, options=pp.PrototypeOptions(drive="eq3"))
    assert ev.result["cell.V1.p"][0] == pytest.approx(101325.0, rel=1e-3)
    assert event.E_reclaimed < ev.E_reclaimed < eq3.E_reclaimed
    assert ev.ledger.relative_closure <= 1e-6


def test_upstroke_budget_the_drive_does_not_depend_on_L2():
    """The ball reaches the vent with the same energy whatever L2; the gas it must compress
    grows with L2, and at the long end the peak V2 pressure only just passes the supply's."""
    short, long_ = pp.upstroke_budget(0.0914), pp.upstroke_budget(0.1422)
    assert short["KE_seal_J"] == pytest.approx(long_["KE_seal_J"], rel=0.01)
    assert long_["W_adiabatic_J"] > 1.4 * short["W_adiabatic_J"]
    assert short["p2_peak_kPa"] > long_["p2_peak_kPa"] > SUPPLY / 1e3
    assert long_["E_reclaimed_J"] < short["E_reclaimed_J"]


def test_exhaust_energy_is_eq_32():
    V = pp.model().graph.meta["V_exhaust"]
    pa = 101325.0
    assert pp.exhaust_energy(SUPPLY, V, pa, 1.4) == pytest.approx(
        (SUPPLY - pa * (SUPPLY / pa) ** (1 / 1.4)) * V / 0.4, rel=1e-12)


@pytest.mark.parametrize("L2", [0.040, 0.200])
@pytest.mark.parametrize("supply", [300e3, 900e3])
@pytest.mark.parametrize("b", [0.0, 1.0])
def test_no_nan_or_negative_temperature_over_the_operating_envelope(L2, supply, b):
    ev = pp.run_event(supply, L2, b, t_end=0.3, n_out=301, rtol=1e-7)
    r = ev.result
    for n in r.names:
        assert np.all(np.isfinite(r[n])), n
    temps = [r[n] for n in r.names if n.endswith(".T") and "atm" not in n]
    assert min(t.min() for t in temps) > 0


@pytest.mark.parametrize("args,match", [
    ((SUPPLY, 0.010, 0.26), r"L2 = 10 mm is too short.*allowed range"),
    ((90e3, 0.09, 0.26), r"supply pressure 90 kPa.*not above atmosphere"),
    ((SUPPLY, 0.09, -0.1), r"damping b = -0.1.*allowed range"),
])
def test_bad_input_names_the_parameter_and_range(args, match):
    with pytest.raises(ParameterError, match=match):
        pp.run_event(*args)


def test_six_actuations_keep_the_tank():
    evs = pp.run_actuations(SUPPLY, 0.09144, n=2, t_end=0.3, n_out=301)
    assert evs[1].result["tank.p"][0] == pytest.approx(evs[0].result["tank.p"][-1], rel=1e-12)
    assert evs[1].dP_tank == pytest.approx(evs[0].dP_tank, rel=0.05)


def test_table33_json(tmp_path, capsys):
    plot = tmp_path / "fig313.png"
    assert main(["table33", "--json", "--plot", str(plot)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["rows"]) == 12
    assert set(out["rows"][0]) >= {"supply_psig", "L2_mm", "dP_kPa", "E_J", "eta_pct", "thesis_sim_kPa", "exp_kPa"}
    assert set(out["mean_abs_err_vs_exp_pct"]) == {"recommended", "all"}
    assert out["b"] == 0.26
    assert plot.stat().st_size > 10_000
    for r in out["rows"]:
        assert r["ledger_relative_closure"] <= 1e-6


def test_simulate_command_json(capsys):
    assert main(["simulate", "--supply-psig", "80", "--L2", "91.4", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    ev = out["events"][0]
    assert ev["dP_kPa"] > 0 and ev["ledger"]["relative_closure"] <= 1e-6


def test_simulate_command_reports_bad_input(capsys):
    assert main(["simulate", "--L2", "5"]) == 2
    assert "L2 = 5 mm is too short" in capsys.readouterr().err


def test_per_row_supply_is_implied_by_the_thesis_E_and_eta_columns():
    """eta = E/E_exh (eq 34) and eq 32 give each Sim row's supply; the Exp columns agree."""
    from pbc_bond.models.thesis_data import Table33Row, table_3_3
    from pbc_bond.units import pa_to_psig
    for row in table_3_3():
        p = table33.implied_supply_pa(row)
        assert abs(pa_to_psig(p) - row.supply_psig) < 2.0
        as_exp = Table33Row(row.supply_psig, row.L2_mm, row.dP_exp_kPa, row.dP_exp_kPa, row.E_exp_J, row.E_exp_J,
                            row.eta_exp_pct, row.eta_exp_pct, row.err_pct)
        assert pa_to_psig(table33.implied_supply_pa(as_exp)) == pytest.approx(pa_to_psig(p), abs=0.05)
    assert table33.row_supply_pa(table_3_3()[0], "nominal") == SUPPLY
    with pytest.raises(ValueError, match="supply must be one of"):
        table33.row_supply_pa(table_3_3()[0], "measured")


def test_thesis_error_is_not_meaningful_below_the_sensor_resolution():
    assert table33.thesis_error(2.735, 1e-12) is None
    assert table33.thesis_error(2.735, 0.05) is None  # 50 Pa < 68.9 Pa
    assert table33.thesis_error(2.735, 2.0) == pytest.approx(36.75)


def test_table33_per_row_supply_json(capsys):
    assert main(["table33", "--json", "--supply", "per-row", "--plot", "", "--quiet"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["supply"] == "per-row"
    used = [r["supply_psig_used"] for r in out["rows"]]
    assert len(set(round(u, 3) for u in used)) > 6 and all(abs(u - r["supply_psig"]) < 2 for u, r in zip(used, out["rows"]))
    for r in out["rows"]:
        assert r["err_meaningful"] == (r["err_pct"] is not None)
        assert r["abs_err_rel_exp_pct"] == pytest.approx(100 * abs(r["exp_kPa"] - r["dP_kPa"]) / r["exp_kPa"])
    assert set(out["mean_abs_err_rel_exp_pct"]) == {"recommended", "all"}


def test_piston_exhaust_holds_the_drive_up_and_flattens_the_L2_trend():
    """Option exhaust="piston": the supply drives the actuator's piston through the exhaust
    chamber, so the exhaust pressure stays up while it drains, and the long-L2 row reclaims
    nearly as much as the middle one (the fixed chamber loses most of it there)."""
    opt = pp.PrototypeOptions(exhaust="piston")
    fixed_long, fixed_mid = pp.run_event(SUPPLY, 0.1422), pp.run_event(SUPPLY, 0.0914)
    long_, mid = pp.run_event(SUPPLY, 0.1422, options=opt), pp.run_event(SUPPLY, 0.0914, options=opt)
    i = int(np.searchsorted(mid.result.t, 0.1))
    assert mid.result["exhaust.p"][i] > fixed_mid.result["exhaust.p"][i] + 100e3
    assert long_.dP_tank / mid.dP_tank > 0.8 > 2 * fixed_long.dP_tank / fixed_mid.dP_tank
    for ev in (long_, mid):
        assert ev.ledger.relative_closure <= 1e-6
    assert mid.result["piston.z"].max() < 0.1524  # stopped within its stroke
    with pytest.raises(ParameterError, match="exhaust='piston' needs a solenoid path"):
        pp.build(pp.PrototypeOptions(exhaust="piston", drive="eq3"))
