"""Result series: outputs computed when read, the same values as computed eagerly."""
import pickle

import numpy as np

from pbc_bond import BondGraph, Model, simulate
from pbc_bond.components.generic import C, One, R, Se
from pbc_bond.domains import ELECTRICAL
from pbc_bond.result import Series


def test_series_serves_rows_one_by_one_then_all_at_once():
    rows = np.arange(40.0).reshape(20, 2)
    calls = []
    s = Series({"x": np.ones(2)}, [f"y{i}" for i in range(20)],
               lambda: (calls.append("all"), rows)[1], lambda i: (calls.append(i), rows[i])[1])
    assert len(s) == 21 and "y3" in s and list(s)[:2] == ["x", "y0"]
    got = [s[f"y{i}"] for i in range(20)]
    assert all(np.array_equal(g, rows[i]) for i, g in enumerate(got))
    assert calls == list(range(Series.ROW_BY_ROW)) + ["all"]
    assert dict(pickle.loads(pickle.dumps(s))).keys() == dict(s).keys()  # pickled with every row


def test_lazy_outputs_equal_the_mapped_output_function():
    g = BondGraph("rc")
    g.add(Se("V", ELECTRICAL, e=1.0), One("j", ELECTRICAL), R("R", ELECTRICAL, r=1.0), C("C", ELECTRICAL, c=1.0))
    g.connect("V", "j"); g.connect("j", "R"); g.connect("j", "C")
    m = Model(g)
    res = simulate(m, 1.0, n_out=11)
    d = m.dae
    p = np.array(d.p_default)
    X = np.vstack([res[n] for n in d.x_names])
    Y = np.asarray(m._y.map(11)(X, np.zeros((0, 11)), np.tile(p[:, None], (1, 11)), res.t))
    for i, n in enumerate(d.y_names):
        assert np.allclose(res[n], Y[i], rtol=0, atol=1e-15), n
