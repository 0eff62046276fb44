"""The lossless PBC against its electrical analogue (emitted by analogue()) and ngspice."""
import numpy as np
import pytest

from pbc_bond.cli import main
from pbc_bond.spice import ngspice_available


@pytest.fixture(scope="module")
def cmp():
    from pbc_bond.models import analogue_comparison as ac
    return ac.compare(spice=ngspice_available())


def test_launch_is_exact_while_v1_is_closed(cmp):
    # until the vent opens V1 is a closed adiabatic volume: the isentropic capacitor is exact
    s = cmp.series()
    w = cmp.t <= cmp.t_vent
    v_p, v_e = s["pneumatic"]["v"][w], s["electrical"]["v"][w]
    assert np.max(np.abs(v_e - v_p)) < 1e-3 * np.max(v_p)
    assert abs(np.max(s["electrical"]["v"]) / np.max(s["pneumatic"]["v"]) - 1) < 1e-3


def test_analogue_ledger_closes(cmp):
    assert cmp.electrical.ledger().relative_closure < 1e-6


def test_analogue_delivers_gas_to_the_supply(cmp):
    from pbc_bond.models import analogue_comparison as ac
    r = ac.reclaimed(cmp)
    assert r["pneumatic_kg"] > 0 and r["analogue_kg"] > 0
    # the linearised flow densities make the analogue over-deliver; keep it within a factor 1.5
    assert 1 / 1.5 < r["analogue_kg"] / r["pneumatic_kg"] < 1.5


@pytest.mark.skipif(not ngspice_available(), reason="ngspice not installed (CI installs it)")
def test_ngspice_matches_our_simulation_of_the_analogue(cmp):
    for key in ("v", "P2", "P1"):
        assert cmp.deviation_pct[key] < 1.0, (key, cmp.deviation_pct)


def test_cli_writes_the_analogue_netlist(tmp_path, capsys):
    out = tmp_path / "pbc.cir"
    assert main(["analogue", "pbc_lossless", "--to", "electrical", "--netlist", str(out)]) == 0
    text = out.read_text()
    assert "Lcell_ball" in text and "V(z_cell_ball)" in text  # the ball's inductor, the vent on its position
    assert "21 bonds" in capsys.readouterr().out
