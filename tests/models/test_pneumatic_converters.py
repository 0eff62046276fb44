"""Converters composed from the PBC's parts: the pneumatic buck-boost and Ćuk draw a vacuum; the
electrical converters mapped to the volume-flow domain; the shared compounds; the slug."""
import numpy as np
import pytest

from pbc_bond.models import pneumatic_converters as pc


@pytest.fixture(scope="module")
def vacuum():
    return pc.run(rtol=1e-10)


def test_pneumatic_buck_boost_drives_the_load_below_atmosphere(vacuum):
    assert vacuum.vacuum_kPa > 10.0  # final load pressure at least 10 kPa below atmosphere
    assert vacuum.p_load_min < vacuum.p_load_end < vacuum.p_atm
    # the energy comes from the supply (the exhaust line), not from the load
    assert vacuum.E_supply > 0 and vacuum.X_supply > 0
    assert 0 < vacuum.efficiency_pct < 100


def test_pneumatic_buck_boost_ledger_closes_and_mass_is_conserved(vacuum):
    r = vacuum.result
    assert vacuum.ledger_closure < 1e-6
    gas = ["node", "load", "cell.V1", "cell.V2"]
    m = sum(r[f"{n}.m"] for n in gas)
    sources = ["supply", "atm_reset", "atm_load", "atm_top", "cell.atm1", "cell.atm2"]
    delivered = sum(r[f"{s}.m_delivered"] for s in sources)
    assert np.max(np.abs(m - m[0] - delivered)) < 1e-7 * m[0]


@pytest.fixture(scope="module")
def cuk():
    return pc.run(topology="cuk", rtol=1e-10)


def test_pneumatic_cuk_drives_the_load_below_atmosphere(cuk):
    assert cuk.vacuum_kPa > 10.0
    assert cuk.p_load_min < cuk.p_load_end < cuk.p_atm
    assert cuk.E_supply > 0 and 0 < cuk.efficiency_pct < 100
    # the piston (C1) passes volume, not gas: node b's gas leaves by the check valve only
    r = cuk.result
    assert r["cv.orifice.m_passed"][-1] > 0
    assert np.all(np.diff(r["cv.orifice.m_passed"]) > -1e-12)


def test_pneumatic_cuk_ledger_closes_and_mass_is_conserved(cuk):
    r = cuk.result
    assert cuk.ledger_closure < 1e-6
    gas = ["node", "load", "cell.V1", "cell.V2", "nodeb"]
    m = sum(r[f"{n}.m"] for n in gas)
    sources = ["supply", "atm_reset", "atm_load", "atm_top", "atm_cv", "cell.atm1", "cell.atm2"]
    delivered = sum(r[f"{s}.m_delivered"] for s in sources)
    assert np.max(np.abs(m - m[0] - delivered)) < 1e-7 * m[0]


def test_pneumatic_cuk_vacuum_grows_with_the_coupling_piston():
    """C1's swept volume (the piston's bore at a fixed stroke) is what each stroke pumps."""
    small = pc.run(topology="cuk", t_end=2.5, d_piston=0.02)
    large = pc.run(topology="cuk", t_end=2.5, d_piston=0.03)
    assert large.vacuum_kPa > small.vacuum_kPa + 2.0


def test_each_stroke_pulls_the_load_down():
    r = pc.run(t_end=0.5)  # one stroke: the valve opens at t ~ 0
    p = r.result["load.p"]
    assert p[-1] < p[0] - 5e3


@pytest.mark.parametrize("name", ["buck_boost", "cuk"])
def test_volume_flow_analogue_is_the_circuit_in_another_domain(name):
    from pbc_bond.models import converters as cv
    _, hyd = pc.hydraulic_analogue(name, 12.0, duty=0.5)  # same numbers as the circuit's 12 V
    el = cv.steady_output(name, duty=0.5)
    assert hyd["p_out_gauge_Pa"] == pytest.approx(el["v_out_mean_V"], rel=1e-9)
    # the same energy flows: efficiency (load power / supply power, steady window) and ledger
    assert 0.9 < el["efficiency"] < 1
    assert hyd["efficiency"] == pytest.approx(el["efficiency"], rel=1e-9)
    assert el["ledger_relative_closure"] < 1e-6 and hyd["ledger_relative_closure"] < 1e-6


@pytest.mark.parametrize("name", ["buck_boost", "cuk"])
def test_volume_flow_analogue_draws_the_load_below_atmosphere(name):
    _, hyd = pc.hydraulic_analogue(name, 50e3, duty=0.5)
    assert hyd["p_out_gauge_Pa"] < 0
    assert abs(hyd["p_out_gauge_Pa"] / hyd["ideal_gauge_Pa"] - 1) < 0.03  # as the circuit (test_converters)


def test_cell_and_check_valve_are_shared_by_all_three(monkeypatch):
    """A change to the cell or the check valve changes the PBC, the lossless PBC and the pneumatic
    buck-boost and Ćuk alike: all four build them through the same compound functions."""
    from pbc_bond.components import compounds
    from pbc_bond.models import pbc_lossless, pbc_prototype
    calls = []
    for fname in ("ball_tube_cell", "check_valve", "one_way_orifice"):
        orig = getattr(compounds, fname)

        def spy(*a, _orig=orig, _name=fname, **k):
            calls.append(_name)
            return _orig(*a, **k)
        monkeypatch.setattr(compounds, fname, spy)
        for mod in (pbc_prototype, pbc_lossless, pc):
            if hasattr(mod, fname):
                monkeypatch.setattr(mod, fname, spy)
    pbc_prototype.build(); pbc_lossless.build(); pc.buck_boost(); pc.cuk()
    assert calls.count("ball_tube_cell") == 4
    assert calls.count("check_valve") == 3 and "one_way_orifice" in calls
