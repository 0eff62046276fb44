"""The calibration's pieces (search, statistics, data) and the ``pbc-bond calibrate --json`` contract."""
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from pbc_bond.cli import main
from pbc_bond.errors import ParameterError
from pbc_bond.models import calibrated, calibration as cal

from .calibration_synthetic import TINY, Synthetic, run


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


def test_calibrate_json_keys_and_the_same_estimate_on_1_and_2_workers(tmp_path, monkeypatch, capsys):
    """The real model with a tiny budget: the named keys, and workers 1 and 2 agree to 1e-9."""
    monkeypatch.chdir(tmp_path)  # casadi's JIT writes its sources into the working directory
    flags = ["--starts", "3", "--polish", "1", "--max-evals", "7", "--restart-evals", "0", "--compass-evals", "0"]
    rc = main(["calibrate", "--json", "--workers", "2", "--out", str(tmp_path / "cal.toml"),
               "--checkpoint", str(tmp_path / "ck.json")] + flags)
    out = json.loads(capsys.readouterr().out)
    assert rc == (0 if out["success"] else 1)
    assert {"params", "estimate", "ci95", "status", "success", "wall_s", "mean_abs_err_vs_exp_pct",
            "cv_mean_abs_err_pct", "holdout_70psig_mean_abs_err_pct", "local_optima", "options",
            "provenance", "cv_folds", "evaluations"} <= set(out)
    assert out["params"] == list(cal.PARAMS)
    for n in out["params"]:
        lo, hi = cal.BOUNDS[n][:2]
        assert lo <= out["estimate"][n] <= hi
        assert out["ci95"][n] is None or len(out["ci95"][n]) == 2
    assert set(out["mean_abs_err_vs_exp_pct"]) == set(out["cv_mean_abs_err_pct"]) == {"recommended", "all"}
    assert len(out["cv_folds"]) == 11
    assert {"supply_psig", "L2_mm", "measured_kPa", "predicted_kPa", "fold_objective",
            "full_optimum_fold_objective"} <= set(out["cv_folds"][0])
    assert out["options"]["exhaust"] == "piston"
    assert not out["success"] and "not converged" in out["status"]  # 7 simplex evaluations cannot converge
    assert calibrated.load(tmp_path / "cal.toml")["provenance"]["success"] is False
    c1 = cal.calibrate(budget=cal.Budget(3, 1, 7, 0, compass_evals=0), workers=1)
    assert c1.estimate == pytest.approx(np.array([out["estimate"][n] for n in cal.PARAMS]), rel=1e-9)


def test_calibrate_text_output_shows_every_fold_and_the_hold_outs_check(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    flags = ["--starts", "2", "--polish", "1", "--max-evals", "3", "--restart-evals", "0", "--compass-evals", "0"]
    rc = main(["calibrate", "--out", str(tmp_path / "cal.toml"), "--checkpoint", str(tmp_path / "ck.json"),
               "--quiet"] + flags)
    text = capsys.readouterr().out
    assert rc == 1 and text.startswith("status: NOT successful")  # 3 evaluations per polish cannot converge
    fold_lines = [ln for ln in text.splitlines() if ln.strip().startswith(("80 ", "70 "))]
    assert len(fold_lines) == 11
    hold = [ln for ln in text.splitlines() if ln.strip().startswith("hold-out (80 psig rows)")]
    assert len(hold) == 1 and len(hold[0].replace("(short)", "").split()) == 6  # label (4 words), 2 objectives


def test_a_fold_never_sees_its_left_out_row():
    """Altering the left-out row's data leaves its fold's fit bit-identical (and does move the others')."""
    base = cal.calibrate(budget=TINY, simulator=Synthetic())
    k = 3
    rows = cal.measured_rows()
    r = rows[k]
    rows[k] = cal.Row(r.supply_psig, r.L2_mm, 3 * r.mean_kPa, tuple(3 * v for v in r.trials_kPa))
    moved = cal.calibrate(budget=TINY, simulator=Synthetic(rows=rows))
    assert np.array_equal(moved.folds[k].estimate, base.folds[k].estimate)
    assert moved.folds[k].predicted_kPa == base.folds[k].predicted_kPa
    assert not np.array_equal(moved.estimate, base.estimate)  # the full fit does use that row
    assert any(not np.array_equal(moved.folds[j].estimate, base.folds[j].estimate) for j in range(11) if j != k)


def test_folds_report_the_full_optimum_on_the_fold_and_success_requires_reaching_it():
    c = cal.calibrate(budget=TINY, simulator=Synthetic())
    y = c.sim_kPa
    for i, f in enumerate(c.folds):
        use = [j != i for j in range(11)]
        assert f.full_optimum_fold_objective == pytest.approx(cal.objective(y, c.rows, use), rel=1e-12)
        assert f.reached == (f.fold_objective <= f.full_optimum_fold_objective * 1.001)
    hold_use = [r.supply_psig == 80 for r in c.rows]
    assert c.holdout_full_optimum_objective == pytest.approx(cal.objective(y, c.rows, hold_use), rel=1e-12)
    hold_reached = c.holdout.objective <= c.holdout_full_optimum_objective * 1.001
    assert c.success == (c.optimum.converged and all(f.reached for f in c.folds) and hold_reached)
    rep = cal.report(c)
    assert rep["success"] is c.success and len(rep["cv_folds"]) == 11
    assert rep["holdout"]["reached_full_optimum"] is hold_reached
    assert rep["holdout"]["full_optimum_objective"] == c.holdout_full_optimum_objective


def test_a_hold_out_short_of_the_full_optimum_on_its_rows_fails_the_calibration(monkeypatch):
    """The hold-out's search is checked like a fold's: one that ends above the full-data optimum's
    objective on the 80 psig rows makes the calibration a failure, and the status says so."""
    from dataclasses import replace
    ok = cal.calibrate(budget=TINY, simulator=Synthetic())
    assert ok.holdout.objective <= ok.holdout_full_optimum_objective * 1.001
    search = cal.search

    def short_holdout(*args, **kwargs):  # the same search, its hold-out optimum replaced by a worse point
        opt = search(*args, **kwargs)
        opt["holdout"] = replace(opt["full"], objective=2 * ok.holdout_full_optimum_objective)
        return opt
    monkeypatch.setattr(cal, "search", short_holdout)
    bad = cal.calibrate(budget=TINY, simulator=Synthetic())
    assert not bad.success and "hold-out search short of the full-data optimum" in bad.status
    assert cal.report(bad)["holdout"]["reached_full_optimum"] is False


def test_the_search_is_deterministic_and_independent_of_how_batches_are_split():
    a = cal.calibrate(budget=TINY, simulator=Synthetic())

    class Split(Synthetic):  # evaluates every batch one point at a time, in reverse order
        def compute(self, thetas, need):
            return np.array([Synthetic.compute(self, t[None], m[None])[0] for t, m in zip(thetas[::-1], need[::-1])])[::-1]
    b = cal.calibrate(budget=TINY, simulator=Split())
    assert np.array_equal(a.estimate, b.estimate) and a.evaluations == b.evaluations
    assert [f.predicted_kPa for f in a.folds] == [f.predicted_kPa for f in b.folds]


def test_a_wall_time_cap_stops_without_a_result():
    with pytest.raises(cal.Stopped, match="stopped after"):
        cal.calibrate(budget=TINY, simulator=Synthetic(delay_s=0.02), max_wall_s=0.1)


def test_calibrate_killed_mid_way_resumes_to_the_same_result(tmp_path):
    """SIGKILL a calibration once its checkpoint holds points; --resume ends where an uninterrupted run does."""
    ck = tmp_path / "ck.json"
    root = Path(__file__).resolve().parents[2]
    proc = subprocess.Popen([sys.executable, "-m", "tests.models.calibration_synthetic", str(ck), "0.05"], cwd=root)
    try:
        t0 = time.monotonic()
        while time.monotonic() - t0 < 60:
            if ck.exists() and len(json.loads(ck.read_text())["points"]) > 40:
                break
            assert proc.poll() is None, "the run ended before it could be interrupted"
            time.sleep(0.05)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    finally:
        if proc.poll() is None:
            proc.kill()
    kept = len(json.loads(ck.read_text())["points"])
    full = run()
    assert kept < full.evaluations  # it was stopped mid-way
    resumed = run(checkpoint=ck, resume=True)
    assert np.array_equal(resumed.estimate, full.estimate)
    assert [f.predicted_kPa for f in resumed.folds] == [f.predicted_kPa for f in full.folds]
    assert resumed.evaluations == full.evaluations and resumed.evaluations_this_run == full.evaluations - kept


def test_resume_reuses_points_across_budgets_and_refuses_another_model(tmp_path):
    ck = tmp_path / "ck.json"
    run(checkpoint=ck)
    larger = cal.Budget(starts=16, polish=2, polish_evals=50, restart_evals=10)
    fresh = cal.calibrate(budget=larger, simulator=Synthetic())
    resumed = cal.calibrate(budget=larger, simulator=Synthetic(), checkpoint=ck, resume=True)
    assert np.array_equal(resumed.estimate, fresh.estimate) and resumed.evaluations == fresh.evaluations
    assert resumed.evaluations_this_run < fresh.evaluations  # the smaller run's points were reused
    with pytest.raises(ParameterError, match="another model"):
        cal.calibrate(("b", "A_leak"), TINY, simulator=Synthetic(("b", "A_leak")), checkpoint=ck, resume=True)
    with pytest.raises(ParameterError, match="does not exist"):
        cal.calibrate(budget=TINY, simulator=Synthetic(), checkpoint=tmp_path / "none.json", resume=True)


def test_a_finished_calibration_resumed_computes_nothing(tmp_path):
    """The checkpoint is saved after the last evaluation (the reported optima clipped into their
    bounds, the folds' and the hold-out's predictions), not before them."""
    ck = tmp_path / "ck.json"
    first = run(checkpoint=ck)
    again = run(checkpoint=ck, resume=True)
    assert (again.evaluations_this_run, again.row_simulations_this_run) == (0, 0)
    assert np.array_equal(again.estimate, first.estimate)
    assert np.array_equal(again.holdout_sim_kPa, first.holdout_sim_kPa)


def test_parameter_file_round_trip(tmp_path):
    rep = cal.report(run())
    p = calibrated.write(rep, tmp_path / "c.toml")
    data = calibrated.load(p)
    assert calibrated.estimate(data) == rep["estimate"]
    assert calibrated.options(data) == cal.CALIBRATED
    assert data["validation"]["cv_pct"] == rep["cv_mean_abs_err_pct"]
    assert [r["cv_kPa"] for r in data["validation"]["rows"]] == [f["predicted_kPa"] for f in rep["cv_folds"]]
    with pytest.raises(ParameterError, match="does not exist"):
        calibrated.load(tmp_path / "missing.toml")


def test_select_ranks_candidates_by_honest_cv():
    cands = ((("b",), cal.CALIBRATED), (("b", "A_leak", "A_cv_max"), cal.CALIBRATED))
    rows = cal.select(cands, TINY, make_simulator=lambda n, o: Synthetic(n))
    assert [set(r) >= {"params", "options", "in_sample_pct", "cv_pct"} for r in rows] == [True, True]
    assert sorted(tuple(r["params"]) for r in rows) == sorted(n for n, _ in cands)
    assert rows[0]["cv_pct"]["recommended"] <= rows[1]["cv_pct"]["recommended"]
    for r in rows:
        assert set(r["cv_pct"]) == set(r["in_sample_pct"]) == {"recommended", "all"}


def test_select_keeps_a_checkpoint_per_candidate_and_resumes_each(tmp_path):
    cands = ((("b",), cal.CALIBRATED), (("b", "A_leak"), cal.CALIBRATED))
    base = tmp_path / "sel.json"
    first = cal.select(cands, TINY, make_simulator=lambda n, o: Synthetic(n), checkpoint=base)
    files = sorted(p.name for p in tmp_path.iterdir())
    assert files == ["sel.b+A_leak.piston.json", "sel.b.piston.json"]
    again = cal.select(cands, TINY, make_simulator=lambda n, o: Synthetic(n), checkpoint=base, resume=True)
    assert [r["evaluations_this_run"] for r in again] == [0, 0]  # every point read back
    assert [r["estimate"] for r in again] == [r["estimate"] for r in first]


def test_calibrate_rejects_bad_flags(capsys):
    assert main(["calibrate", "--starts", "0"]) == 2
    assert "--starts must be at least 1" in capsys.readouterr().err


def test_bound_probes_never_raise_a_fits_objective_and_are_reported():
    from dataclasses import replace
    with_probes = cal.calibrate(budget=TINY, simulator=Synthetic())
    without = cal.calibrate(budget=replace(TINY, probe_zone=0.0), simulator=Synthetic())
    pairs = [(with_probes.optimum, without.optimum)] + [(a, b) for a, b in zip(with_probes.folds, without.folds)]
    for a, b in pairs:
        fa = a.objective if isinstance(a, cal.Optimum) else a.fold_objective
        fb = b.objective if isinstance(b, cal.Optimum) else b.fold_objective
        assert fa <= fb
    methods = with_probes.optimum.methods + [m for f in with_probes.folds for m in f.methods]
    assert any(m.startswith("bound probe") for m in methods)
    assert not any(m.startswith("bound probe") for m in without.optimum.methods)


def test_the_compass_stage_never_raises_an_objective_and_decides_converged():
    from dataclasses import replace
    with_compass = cal.calibrate(budget=TINY, simulator=Synthetic())
    without = cal.calibrate(budget=replace(TINY, compass_evals=0), simulator=Synthetic())
    fits = [(with_compass.optimum, without.optimum)] + list(zip(with_compass.folds, without.folds))
    gained = 0
    for a, b in fits:
        fa = a.objective if isinstance(a, cal.Optimum) else a.fold_objective
        fb = b.objective if isinstance(b, cal.Optimum) else b.fold_objective
        assert fa <= fb
        gained += fa < fb
    assert gained > 0  # on this multi-modal surface the polls move some fits
    opt = with_compass.optimum
    polls = [m for m in opt.methods if m.startswith("compass: ")]
    assert polls and opt.converged == ("stationary" in polls[-1])  # the last polls decide
    after = opt.methods[opt.methods.index(polls[-1]) + 1:]
    assert all(m.endswith("(no gain)") for m in after)  # a polish after them that gained is polled again
    assert not any(m.startswith("compass") for m in without.optimum.methods)
    with pytest.raises(ValueError, match="compass_evals"):
        cal.Budget(compass_evals=-1)


def test_a_batch_computes_only_the_rows_asked_for_and_the_checkpoint_keeps_which(tmp_path):
    sim = Synthetic()
    theta = cal.Space(list(cal.PARAMS)).to_theta(np.full(5, 0.4))
    need = np.ones((1, 11), bool)
    need[0, 3] = False
    y = sim.batch(theta[None], need)[0]
    assert np.isnan(y[3]) and np.all(np.isfinite(np.delete(y, 3)))
    assert (sim.evaluations, sim.row_evaluations) == (1, 10)
    ck = cal.Checkpoint(tmp_path / "ck.json", {"params": list(cal.PARAMS), "options": {}, "budget": {}})
    ck.save(sim, force=True)
    again = Synthetic()
    assert ck.load(again) == 1
    key = tuple(float(v) for v in theta)
    assert not again.done[key][3] and again.done[key].sum() == 10
    full = again(theta)  # the missing row alone is computed now
    assert (again.evaluations, again.row_evaluations) == (0, 1)
    assert np.array_equal(np.delete(full, 3), np.delete(y, 3)) and np.isfinite(full[3])


def test_a_folds_own_points_never_integrate_its_left_out_row():
    sim = Synthetic()
    c = cal.calibrate(budget=TINY, simulator=sim)
    masks = [tuple(m) for m in sim.done.values()]
    for k in range(11):  # every fold's search computed points without its row
        assert tuple(j != k for j in range(11)) in masks
    hold = tuple(r.supply_psig == 80 for r in c.rows)
    assert hold in masks  # the hold-out's search computes the 80 psig rows only
    assert sim.row_evaluations < 11 * sim.evaluations


def test_a_damping_inside_its_range_is_probed_on_its_lower_bound_and_another_parameter_is_not():
    sim = Synthetic()
    space = cal.Space(list(cal.PARAMS))
    prob = cal.Problem("full", (True,) * 11)
    u0 = np.full(5, 0.6)  # every parameter far from its bounds
    f0 = cal.objective(sim(space.to_theta(u0)), sim.rows)
    best = {"full": {"u": u0, "f": f0, "n": 0, "ok": False, "how": []}}
    evaluate = cal.Evaluate(sim, space, {"full": prob.use})
    cal._probe_round(sim, evaluate, space, [prob], best, TINY, {"full": prob.use}, 1e-4, None, None, 1e-3)
    probed = [m.split(":")[0] for m in best["full"]["how"] if m.startswith("bound probe")]
    assert sorted(probed) == ["bound probe b=lower", "bound probe b_piston=lower"]
    assert best["full"]["f"] <= f0


def test_only_the_dampings_are_probed_on_their_bounds():
    """Near its bounds a damping is probed on both; an area or the restitution is not probed at all."""
    sim = Synthetic()
    space = cal.Space(list(cal.PARAMS))
    prob = cal.Problem("full", (True,) * 11)
    u0 = np.array([0.5, 0.9, 0.95, 0.05, 0.1])  # b_piston, A_leak, A_cv_max, e_ceiling within 0.2 of a bound
    f0 = cal.objective(sim(space.to_theta(u0)), sim.rows)
    best = {"full": {"u": u0, "f": f0, "n": 0, "ok": False, "how": []}}
    evaluate = cal.Evaluate(sim, space, {"full": prob.use})
    cal._probe_round(sim, evaluate, space, [prob], best, TINY, {"full": prob.use}, 1e-4, None, None, 1e-3)
    probed = [m.split(":")[0] for m in best["full"]["how"] if m.startswith("bound probe")]
    assert sorted(probed) == ["bound probe b=lower", "bound probe b_piston=lower", "bound probe b_piston=upper"]
