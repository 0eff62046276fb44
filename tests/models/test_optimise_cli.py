"""``pbc-bond optimise``: a run stopped early says so in its first line and exits 3; the answer
is never worse than the best point of its own screen."""
import json

from pbc_bond.cli import EXIT_NOT_CONVERGED, main


def test_an_optimisation_stopped_early_exits_3_and_says_not_converged_first(capsys):
    rc = main(["optimise", "pbc_lossless", "--design", "L2", "--starts", "2", "--max-iter", "1"])
    out, err = capsys.readouterr()
    assert rc == EXIT_NOT_CONVERGED == 3
    assert out.splitlines()[0].startswith("not converged: ") and "Maximum_Iterations_Exceeded" in out.splitlines()[0]
    assert "best point found" in out and "maximum of" not in out
    assert err.startswith("optimise: screening 3 designs")  # progress on stderr while it runs


def test_a_wall_time_stop_exits_3_and_json_keeps_the_screen(capsys):
    rc = main(["optimise", "pbc_lossless", "--design", "L2", "--starts", "4", "--max-wall-s", "5", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 3 and out["success"] is False and out["status"].startswith("not converged: ")
    assert "wall-time budget" in out["status"]
    if out["screen"]["evaluated"]:
        assert out["objective_value"] >= out["screen"]["best_objective"]
