"""The compass certificate (pbc_bond.fit.compass): stationary at a kink with its one-sided
slopes, not stationary where the budget ends on a slope, bounds respected."""
import numpy as np
import pytest

from pbc_bond.fit.compass import compass_search


def test_a_kinked_minimum_is_compass_stationary_with_its_one_sided_slopes():
    f = lambda u: 3.0 * max(0.3 - u[0], 0.0) + 0.5 * max(u[0] - 0.3, 0.0) + abs(u[1] - 0.7)
    x0 = np.array([0.3043, 0.69])
    c = compass_search(f, x0, f(x0))
    assert c.stationary and c.mesh >= 1e-4
    assert abs(c.x[0] - 0.3) <= c.mesh and abs(c.x[1] - 0.7) <= c.mesh
    (l0, r0), (l1, r1) = c.slopes
    assert l0 < 0 < r0 and l1 < 0 < r1
    assert c.evaluations <= 60


def test_a_slope_the_budget_cannot_descend_is_not_stationary():
    f = lambda u: float(u[0])
    c = compass_search(f, np.array([0.9]), 0.9, max_evals=10)
    assert not c.stationary and c.evaluations == 10 and c.x[0] < 0.9  # five polls of 2


def test_on_a_bound_only_the_inside_is_polled():
    f = lambda u: float(u[0])
    c = compass_search(f, np.array([0.0]), 0.0)
    assert c.stationary and c.x[0] == 0.0
    assert c.slopes[0][0] is None and c.slopes[0][1] == pytest.approx(1.0)


def test_a_failed_neighbour_is_no_improvement():
    f = lambda u: float("nan") if u[0] > 0.5 else (0.5 - u[0])
    c = compass_search(f, np.array([0.5]), 0.0)
    assert c.stationary and c.x[0] == 0.5 and c.slopes[0][1] is None
