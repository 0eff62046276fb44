"""``table33`` shows the calibrated model from its parameter file (no refit), and the committed
file's numbers are what its parameters give."""
import json

import numpy as np
import pytest

from pbc_bond.cli import main
from pbc_bond.models import calibrated, calibration as cal, table33

from .calibration_synthetic import run


def test_calibrated_summary_reads_the_file(tmp_path):
    rep = cal.report(run())
    p = calibrated.write(rep, tmp_path / "c.toml")
    s = table33.calibrated_summary(calibrated.load(p), p)
    assert len(s["rows"]) == 12  # Table 3-3's rows (91.4 mm at 80 psig twice)
    by = {(r["supply_psig"], r["L2_mm"]): r for r in rep["rows"]}
    for r in s["rows"]:
        assert r["dP_kPa"] == by[(r["supply_psig"], r["L2_mm"])]["sim_kPa"]
    assert set(s["mean_abs_err_vs_exp_pct"]) == {"recommended", "all"}
    text = table33.format_calibrated(s)
    assert "NOT successful" in text or "converged" in text


def test_table33_refuses_a_missing_calibrated_file(tmp_path, capsys):
    assert main(["table33", "--calibrated", str(tmp_path / "none.toml"), "--plot", ""]) == 2
    assert "does not exist" in capsys.readouterr().err


@pytest.mark.skipif(not calibrated.DEFAULT_FILE.exists(), reason="no calibrated parameter file committed")
def test_the_committed_file_is_what_its_parameters_give():
    data = calibrated.load()
    est = calibrated.estimate(data)
    sim = cal.Simulator(list(est), calibrated.options(data), jit=False)
    y = sim(np.array(list(est.values())))
    stored = {(r["supply_psig"], r["L2_mm"]): r["calibrated_kPa"] for r in data["validation"]["rows"]}
    assert y == pytest.approx([stored[r.key] for r in sim.rows], rel=1e-5)
