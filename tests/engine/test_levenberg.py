"""The bounded Levenberg-Marquardt polish (pbc_bond.fit.levenberg) driven through lockstep:
it finds a least-squares minimum inside the cube and on its face, keeps to its evaluation
budget, reports a failed start, and gives the same points however the batches are evaluated."""
import numpy as np
import pytest

from pbc_bond.fit.levenberg import levenberg_steps
from pbc_bond.fit.lockstep import Search, lockstep


def _rosenbrock(u):  # residuals of Rosenbrock's valley, minimum at u = (0.6, 0.36) in the cube
    return np.array([10.0 * (u[1] - u[0] ** 2), 0.6 - u[0]])


def _run(res, u0, budget, **kw):
    calls = []

    def evaluate(U):
        calls.append(len(U))
        return np.array([res(u) for u in U])
    out = lockstep([Search(levenberg_steps(u0, budget, **kw), lambda y: y)], evaluate)[0]
    return out, calls


def test_finds_the_minimum_of_a_curved_valley_within_its_budget():
    (u, f, n, why), calls = _run(_rosenbrock, [0.05, 0.9], 200, h=1e-6)
    assert why == "converged"
    assert u == pytest.approx([0.6, 0.36], abs=1e-4) and f < 1e-8
    assert n == sum(calls) and n <= 200
    assert set(calls[1:]) <= {2, 3}  # Jacobian batches of d points, trial batches of 3 dampings


def test_a_minimum_outside_the_cube_ends_on_its_face_with_that_parameter_held():
    res = lambda u: np.array([u[0] - 1.4, 3.0 * (u[1] - 0.25) + 0.5 * (u[0] - 1.4)])
    (u, f, n, why), _ = _run(res, [0.2, 0.8], 100, h=1e-6)
    assert why == "converged"
    assert u[0] == 1.0
    assert u[1] == pytest.approx(0.25 - 0.5 * (1.0 - 1.4) / 3.0, abs=1e-6)  # the face's own minimum


def test_the_budget_stops_it_and_says_so():
    (u, f, n, why), calls = _run(_rosenbrock, [0.05, 0.9], 12, h=1e-6)
    assert why == "budget" and n <= 12 and sum(calls) == n


def test_a_start_that_does_not_integrate_is_reported_failed():
    (u, f, n, why), calls = _run(lambda u: np.array([np.nan, 1.0]), [0.5, 0.5], 50)
    assert why == "failed" and n == 1 and f == np.inf


def test_the_same_points_whether_batches_are_evaluated_together_or_one_by_one():
    starts = [[0.05, 0.9], [0.9, 0.1], [0.3, 0.3]]
    together = lockstep([Search(levenberg_steps(s, 80), lambda y: y) for s in starts],
                        lambda U: np.array([_rosenbrock(u) for u in U]))
    alone = [lockstep([Search(levenberg_steps(s, 80), lambda y: y)],
                      lambda U: np.array([_rosenbrock(u) for u in U]))[0] for s in starts]
    for a, b in zip(together, alone):
        assert np.array_equal(a[0], b[0]) and a[1:] == b[1:]


def test_no_free_parameter_is_the_point_itself():
    (u, f, n, why), calls = _run(lambda u: np.array([3.0, 4.0]), [], 50)
    assert why == "converged" and n == 1 and f == 25.0 and calls == [1]
