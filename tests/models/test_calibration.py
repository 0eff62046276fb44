"""The calibration's pieces (search, statistics, data) and the ``pbc-bond calibrate --json`` contract."""
import json

import numpy as np
import pytest

from pbc_bond.cli import main
from pbc_bond.models import calibration as cal


def test_halton_starts_fill_the_cube():
    U = cal.halton(64, 5, seed=1)
    assert U.shape == (64, 5) and np.all((U >= 0) & (U < 1))
    # space-filling: every axis has points in each of its 8 bins
    for j in range(5):
        assert len(set((U[:, j] * 8).astype(int))) == 8


def test_nelder_mead_finds_a_bounded_minimum_and_a_corner():
    f = lambda u: float(np.sum((u - np.array([0.3, 0.7])) ** 2))
    u, fv, n, ok = cal.nelder_mead(f, np.array([0.9, 0.1]), max_evals=300, xtol=1e-4)
    assert ok and np.allclose(u, [0.3, 0.7], atol=1e-3) and n <= 300
    g = lambda u: float(np.sum((u - np.array([1.4, -0.5])) ** 2))  # optimum outside: the corner (1, 0)
    u, _, _, _ = cal.nelder_mead(g, np.array([0.5, 0.5]), max_evals=300, xtol=1e-4)
    assert np.allclose(u, [1.0, 0.0], atol=1e-3)


@pytest.mark.parametrize("dof,t", [(5, 2.570582), (10, 2.228139), (50, 2.008559), (1000, 1.962339)])
def test_t_quantile_matches_tables(dof, t):
    assert cal.t_quantile_975(dof) == pytest.approx(t, rel=2e-3)


def test_space_maps_the_bounds_to_the_unit_cube():
    sp = cal.Space(["b", "b_piston"])
    lo, hi = cal.BOUNDS["b_piston"][:2]
    assert sp.to_theta(np.array([0.0, 0.0])).tolist() == pytest.approx([cal.BOUNDS["b"][0], lo])
    assert sp.to_theta(np.array([1.0, 0.5]))[1] == pytest.approx(np.sqrt(lo * hi))  # log scale
    th = np.array([0.3, 17.0])
    assert sp.to_theta(sp.to_unit(th)) == pytest.approx(th)
    with pytest.raises(ValueError, match="cannot fit 'L1'"):
        cal.Space(["L1"])


def test_measured_rows_and_objective():
    rows = cal.measured_rows()
    assert len(rows) == 11
    by = {r.key: r for r in rows}
    assert len(by[(80.0, 91.4)].trials_kPa) == 12 and len(by[(80.0, 53.3)].trials_kPa) == 4
    assert len(by[(70.0, 104.3)].trials_kPa) == cal.TRIALS_70PSIG
    means = np.array([r.mean_kPa for r in rows])
    spread = cal.objective(means, rows)
    assert 0 < spread < cal.objective(1.1 * means, rows)
    assert cal.objective(np.full(11, np.nan), rows) == np.inf
    e = cal.mean_abs_errors(means, rows)
    assert e["all"] == pytest.approx(0.0, abs=1e-9) or e["all"] < 1.0  # Table 3-3's means vs ours, rounded
    zero = means.copy()
    zero[0] = 0.0
    assert cal.mean_abs_errors(zero, rows)["all"] is None  # (Exp - Sim)/Sim not meaningful


def test_calibrate_json_has_the_named_keys(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # casadi's JIT writes its sources into the working directory
    rc = main(["calibrate", "--json", "--starts", "2", "--polish", "1", "--max-evals", "7"])
    out = json.loads(capsys.readouterr().out)
    assert rc == (0 if out["success"] else 1)
    assert {"params", "estimate", "ci95", "status", "success", "wall_s", "mean_abs_err_vs_exp_pct",
            "cv_mean_abs_err_pct", "holdout_70psig_mean_abs_err_pct", "local_optima", "options",
            "provenance"} <= set(out)
    assert out["params"] == list(cal.PARAMS)
    for n in out["params"]:
        lo, hi = cal.BOUNDS[n][:2]
        assert lo <= out["estimate"][n] <= hi
        assert out["ci95"][n] is None or len(out["ci95"][n]) == 2
    assert set(out["mean_abs_err_vs_exp_pct"]) == set(out["cv_mean_abs_err_pct"]) == {"recommended", "all"}
    assert out["local_optima"] and {"estimate", "objective"} == set(out["local_optima"][0])
    assert out["options"]["exhaust"] == "piston"
    assert not out["success"] and "not converged" in out["status"]  # 7 simplex evaluations cannot converge


def test_calibrate_rejects_bad_flags(capsys):
    assert main(["calibrate", "--starts", "0"]) == 2
    assert "--starts must be at least 1" in capsys.readouterr().err
