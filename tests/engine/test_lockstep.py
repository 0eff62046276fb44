"""Lockstep rounds (pbc_bond.fit.lockstep): searches that declare the outputs they read are
evaluated with the union of those outputs per point; without declarations ``evaluate`` is
called with the points alone."""
import numpy as np

from pbc_bond.fit.lockstep import Search, lockstep


def _once(point, result):
    """A search that asks for one point and returns the score it was sent."""
    (v,) = yield [np.asarray(point, float)]
    return result, v


def test_each_point_is_evaluated_with_the_outputs_its_search_reads():
    seen = []

    def evaluate(U, need=None):
        seen.append(need.copy())
        return np.array([[1.0, 2.0, 3.0] for _ in U])
    out = lockstep([Search(_once([0.1], "a"), lambda y: y[0], (True, False, False)),
                    Search(_once([0.2], "b"), lambda y: y[2], (False, False, True)),
                    Search(_once([0.3], "c"), lambda y: y[1])], evaluate)
    assert [o[1] for o in out] == [1.0, 3.0, 2.0]
    assert seen[0].tolist() == [[True, False, False], [False, False, True], [True, True, True]]


def test_without_declared_outputs_evaluate_gets_the_points_alone():
    calls = []

    def evaluate(*args):
        calls.append(len(args))
        return np.zeros((len(args[0]), 2))
    lockstep([Search(_once([0.5], "a"), lambda y: y[0])], evaluate)
    assert calls == [1]
