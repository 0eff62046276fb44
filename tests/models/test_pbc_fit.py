"""``pbc-bond fit --json``: the keys the issue names, a converged fit with a sensible interval,
and the data-vs-model plot."""
import json

import pytest

from pbc_bond.cli import main


@pytest.fixture(scope="module")
def fit_json(tmp_path_factory):
    import os
    d = tmp_path_factory.mktemp("fit")
    cwd = os.getcwd()
    os.chdir(d)  # casadi's JIT writes its sources into the working directory
    try:
        import io
        from contextlib import redirect_stdout
        buf = io.StringIO()
        with redirect_stdout(buf):
            rc = main(["fit", "--json", "--plot", str(d / "fit.png")])
        return rc, json.loads(buf.getvalue()), d / "fit.png"
    finally:
        os.chdir(cwd)


def test_fit_json_has_the_named_keys(fit_json):
    rc, out, _ = fit_json
    assert rc == 0 and out["success"]
    for key in ("b", "ci95", "status", "iterations", "wall_s", "mean_abs_err_vs_exp_pct"):
        assert key in out
    assert len(out["ci95"]) == 2 and out["ci95"][0] < out["b"] < out["ci95"][1]
    assert set(out["mean_abs_err_vs_exp_pct"]) == {"recommended", "all"}


def test_fitted_b_is_physical_and_near_the_hand_tuned_value(fit_json):
    _, out, _ = fit_json
    # the thesis tuned b = 0.26 by hand; ours must land in its bounds and hold 0.26 in its interval
    assert 0.0 < out["b"] < 2.0
    assert out["ci95"][0] < 0.26 < out["ci95"][1]


def test_fit_writes_the_data_vs_model_plot(fit_json):
    _, _, png = fit_json
    assert png.exists() and png.stat().st_size > 20_000



def test_a_fit_that_fails_inside_ipopt_is_reported_not_raised(monkeypatch, capsys):
    """An integrator failure at an IPOPT trial point leaves no statistics: the report says so
    (success false, the reason in status, null intervals) instead of crashing."""
    import numpy as np

    from pbc_bond.fit import FitResult
    from pbc_bond.models import pbc_fit as pf
    failed = FitResult(["b", "A_inlet"], np.array([0.26, 6.16e-6]), np.array([0.26, 6.16e-6]), False,
                       'error: CVode returned "CV_ERR_FAILURE" (no estimate: the start values are reported)',
                       7, 1.0, float("nan"), np.zeros(0), np.zeros(0), np.zeros(0))
    monkeypatch.setattr(pf, "fit_prototype", lambda *a, **k: failed)
    assert main(["fit", "--params", "b,A_inlet", "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["success"] is False and "CV_ERR_FAILURE" in out["status"]
    assert out["ci95"] is None and out["ci95_all"]["A_inlet"] is None and out["std_error"]["b"] is None
    assert out["mean_abs_err_vs_exp_pct"] == {"recommended": None, "all": None}
    assert main(["fit", "--params", "b,A_inlet", "--quiet"]) == 1
    assert "no interval" in capsys.readouterr().out


def test_the_fit_objective_evaluates_where_an_unbounded_step_ran_out_of_steps(tmp_path, monkeypatch):
    """b = 0.23 on all 80 psig rows: with an unbounded integrator step the 104.1 mm run
    exhausted 200 000 steps (CV_TOO_MUCH_WORK); the fits and scans bound the step."""
    import numpy as np

    from pbc_bond.models import pbc_fit as pf

    monkeypatch.chdir(tmp_path)  # (JIT sources)
    f = pf.brute_force_scan(np.array([0.23, 0.26]))
    assert np.all(np.isfinite(f)) and f[0] > 0 and f[1] > 0


def test_the_fit_objective_evaluates_where_one_unbroken_integration_ran_out_of_steps(tmp_path, monkeypatch):
    """b = 0.25, A_inlet = 7 mm^2, A_cv_max = 3.75 mm^2 on the 70 psig, 91.6 mm row: integrated
    in one piece the event took 470 000 steps (CV_TOO_MUCH_WORK at 200 000); in the fits'
    50 ms segments it takes ~9 500."""
    import numpy as np

    from pbc_bond.fit import residual_function
    from pbc_bond.models import pbc_fit as pf

    monkeypatch.chdir(tmp_path)  # (JIT sources)
    m = pf.fit_model()
    e = [x for x in pf.experiments("all") if x.name == "70psig_L2_91.60mm"]
    R, _, _ = residual_function(m, ["b", "A_inlet", "A_cv_max"], e, max_step=pf.MAX_STEP, segment=pf.SEGMENT)
    assert np.isfinite(float(R([0.25, 7e-6, 3.75e-6])))
