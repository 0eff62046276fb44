"""What the calibrated model says (models/calibrated_claims.py): the jackknife error, the
parabola's maximiser, and a small run of the readings from a parameter file with two folds."""
import math

import numpy as np
import pytest

from pbc_bond import ParameterError
from pbc_bond.models import calibrated
from pbc_bond.models.calibrated_claims import _argmax_parabola, claims, jackknife_se


def test_jackknife_se_is_the_textbook_formula():
    v = [1.0, 2.0, 4.0]
    m = np.mean(v)
    assert jackknife_se(v) == pytest.approx(math.sqrt(2 / 3 * sum((x - m) ** 2 for x in v)), rel=1e-12)
    assert jackknife_se([1.0, np.nan]) is None and jackknife_se([3.0]) is None


def test_the_parabola_finds_the_vertex_between_grid_points():
    x = np.linspace(0, 10, 11)
    assert _argmax_parabola(x, -(x - 3.3) ** 2) == pytest.approx(3.3, abs=1e-12)
    assert _argmax_parabola(x, x) == 10.0  # on the edge: the grid point


def _file(tmp_path, folds):
    """A parameter file with the committed options and estimate and ``folds`` fold estimates."""
    data = calibrated.load()
    est = calibrated.estimate(data)
    lines = ["[provenance]", 'status = "test"', "success = true", "", "[options]"]
    lines += [f'{k} = "{v}"' for k, v in data["options"].items()]
    lines += ["", "[parameters]"] + [f'{k} = {{ value = {v!r}, unit = "", ci95 = [] }}' for k, v in est.items()]
    lines += ["", "[validation]"]
    for i, scale in enumerate(folds):
        f = ", ".join(f"{k} = {v * scale!r}" for k, v in est.items())
        lines += ["", "[[validation.rows]]", "supply_psig = 80.0", f"L2_mm = {91.44 + i}", f"fold_estimate = {{ {f} }}"]
    p = tmp_path / "cal.toml"
    p.write_text("\n".join(lines) + "\n")
    return p


def test_a_small_run_reads_the_file_and_gives_each_reading_with_its_jackknife(tmp_path):
    out = claims(_file(tmp_path, [1.0, 1.05]), l2_grid_mm=(66.0, 91.44, 116.8), a_cv_grid_mm2=(1.5, 3.0, 6.0),
                 damping_l2_mm=(91.44,))
    assert out["failed_points"] == 0 and out["folds"] == 2
    d = out["damping"]["rows"][0]
    # not ordered: at the calibrated b (0.05) the reclaimed energy is insensitive to the ball's damping
    # and can even fall without it (0.998 at 91.44 mm: the strokes' timing against the vent moves)
    assert d["E_no_damping_J"] > 0 and d["E_calibrated_J"] > 0
    assert 0.5 < d["ratio"] < 3.0
    assert d["ratio"] == pytest.approx(d["E_no_damping_J"] / d["E_calibrated_J"], rel=1e-12)
    assert d["ratio_jackknife_se"] is not None and d["ratio_jackknife_se"] >= 0
    assert 66.0 <= out["best_L2"]["L2_mm"] <= 116.8
    assert out["best_L2"]["E_reclaimed_J"] == pytest.approx(max(out["best_L2"]["E_grid_J"]), rel=1e-12)
    assert 1.5 <= out["best_A_cv_max"]["A_cv_max_mm2"] <= 6.0


def test_a_file_without_fold_estimates_is_refused_by_name(tmp_path):
    with pytest.raises(ParameterError, match="no fold estimates"):
        claims(_file(tmp_path, []))
