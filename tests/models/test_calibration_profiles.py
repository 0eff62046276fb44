"""Profiles of the calibration objective (models/calibration_profiles.py) on the synthetic
stand-in: a parameter the rises do not depend on has a flat profile; one they do depend on has
a profile that rises past the threshold on both sides of the optimum and holds it inside."""
import numpy as np

from pbc_bond.models import calibration as cal
from pbc_bond.models.calibration_profiles import profiles

from .calibration_synthetic import TINY, Synthetic


class IgnoresCeiling(Synthetic):
    """The synthetic rises with e_ceiling's coordinate replaced by a constant."""

    def compute(self, thetas, need):
        t = np.array(thetas, float)
        t[:, self.names.index("e_ceiling")] = 0.4
        return Synthetic.compute(self, t, need)


def test_a_parameter_the_data_do_not_see_is_flat_and_one_they_do_is_bounded():
    sim = IgnoresCeiling()
    c = cal.calibrate(budget=TINY, simulator=sim)
    prof = profiles(sim, cal.Space(c.names), c.estimate, c.optimum.objective, points=7, evals=30,
                    names=["e_ceiling", "b"])
    flat, b = prof["e_ceiling"], prof["b"]
    assert flat.flat and np.ptp(flat.objective) <= 1e-9 * c.optimum.objective + 1e-12
    assert flat.interval == (cal.BOUNDS["e_ceiling"][0], cal.BOUNDS["e_ceiling"][1])
    assert not b.flat and b.objective.max() > b.threshold
    assert b.threshold > c.optimum.objective
    assert len(b.values) == 7 and b.values[0] == cal.BOUNDS["b"][0] and b.values[-1] == cal.BOUNDS["b"][1]
    if b.interval is not None:  # the optimum's own grid cell lies inside the interval
        assert b.interval[0] - (b.values[1] - b.values[0]) <= c.estimate[0] <= b.interval[1] + (b.values[1] - b.values[0])
    d = b.as_dict()
    assert set(d) == {"values", "objective", "threshold", "interval95", "flat", "interval_reaches_bound"}


def test_a_one_parameter_profile_is_the_objective_on_the_grid():
    sim = Synthetic(names=("b",))
    c = cal.calibrate(("b",), budget=TINY, simulator=sim)
    p = profiles(sim, cal.Space(["b"]), c.estimate, c.optimum.objective, points=5)["b"]
    space = cal.Space(["b"])
    direct = [cal.objective(sim(space.to_theta(np.array([g]))), sim.rows) for g in np.linspace(0, 1, 5)]
    assert np.allclose(p.objective, direct, rtol=1e-12)


def test_calibrate_profiles_flag_adds_a_profile_per_parameter(tmp_path, monkeypatch, capsys):
    """``pbc-bond calibrate --profiles --json`` (the synthetic model in place of the prototype)."""
    import json

    from pbc_bond.cli import main
    monkeypatch.setattr(cal, "Simulator", lambda names, options=None, jit=True, workers=1, executor=None:
                        Synthetic(names))
    rc = main(["calibrate", "--profiles", "--json", "--starts", "12", "--polish", "2", "--max-evals", "40",
               "--restart-evals", "10", "--out", str(tmp_path / "c.toml"), "--checkpoint", str(tmp_path / "ck.json")])
    out = json.loads(capsys.readouterr().out)
    assert rc == (0 if out["success"] else 1)
    assert set(out["profiles"]) == set(cal.PARAMS)
    for p in out["profiles"].values():
        assert len(p["values"]) == len(p["objective"]) == 7 and p["threshold"] > out["objective"]
    assert main(["calibrate", "--profiles", "--select"]) == 2
    assert "does not combine with --select" in capsys.readouterr().err
