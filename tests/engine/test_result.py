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


# ----------------------------------------------------------------------------- names, units, CSV
import json  # noqa: E402

import pytest  # noqa: E402

from pbc_bond.components.electrical import Capacitor, Circuit, Inductor, Resistor, VoltageSource  # noqa: E402
from pbc_bond.errors import OutputPathError  # noqa: E402


def _rlc_circuit():
    c = Circuit("rlc")
    c.place(VoltageSource("V1", 2.0), "in", "0")
    c.place(Resistor("R1", 10.0), "in", "mid")
    c.place(Inductor("L1", 1e-3), "mid", "out")
    c.place(Capacitor("C1", 1e-5), "out", "0")
    return c


@pytest.fixture(scope="module")
def rlc_result():
    return simulate(_rlc_circuit(), 2e-3, n_out=201, rtol=1e-10, atol=1e-12)


def test_aliases_are_the_circuit_quantities(rlc_result):
    r, c = rlc_result, _rlc_circuit()
    assert np.allclose(r["C1.v"], r["C1.q"] / 1e-5)
    assert np.allclose(r["v(out)"], r["C1.v"]) and np.allclose(r["v(in)"], 2.0)
    assert np.allclose(r["L1.i"], r["L1.p"] / 1e-3)
    assert np.allclose(r["R1.v"], 10.0 * r["R1.i"])  # power-in convention on a resistor
    assert np.allclose(r["V1.i"], r["L1.i"])  # a source's current is the one it delivers
    assert np.allclose(r["R1.i"], r["L1.i"])
    assert "C1.v" in r and "v(out)" in r and "v(nowhere)" not in r
    with pytest.raises(KeyError, match="v\\(out\\)"):
        r["v(outt)"]


def test_names_stay_a_list_with_bond_level_names_first(rlc_result):
    r = rlc_result
    names = r.names
    assert isinstance(names, list) and names[:len(r.series)] == list(r.series)
    assert {"C1.v", "C1.q", "L1.i", "v(out)", "v(mid)"} <= set(names)


def test_units_come_from_domains_and_storage_rules(rlc_result):
    u = rlc_result.units
    assert u["C1.q"] == "C" and u["L1.p"] == "Wb" and u["C1.v"] == "V" and u["L1.i"] == "A"
    assert u["v(out)"] == "V" and u["R1.P_in"] == "W" and u["C1.E"] == "J"
    assert u["R1.dissipated"] == "J" and rlc_result.unit("t") == "s"
    assert all(v == "V" for k, v in u.items() if k.endswith(".e"))
    assert "?" not in u.values()


def test_gas_volume_series_carry_their_units():
    from pbc_bond.components.pneumatic import GasVolume, Orifice, PressureSource
    g = BondGraph("tank")
    g.add(PressureSource("S", p=300e3), Orifice("O", area=1e-6), GasVolume("V", V0=1e-4))
    g.connect("S", ("O", "a")); g.connect(("O", "b"), "V")
    r = simulate(g, 0.05, n_out=11)
    assert r.unit("V.p") == "Pa" and r.unit("V.T") == "K" and r.unit("V.m") == "kg"
    assert r["V.p"][-1] > r["V.p"][0] and "?" not in r.units.values()


def test_to_csv_header_units_and_provenance(rlc_result, tmp_path):
    r = rlc_result
    r.attach_provenance("rlc", {"rtol": 1e-10})
    path = tmp_path / "rlc.csv"
    r.to_csv(path, ["C1.v", "L1.i", "v(out)"])
    lines = path.read_text().splitlines()
    prov = json.loads(lines[0].removeprefix("# provenance: "))
    assert prov["model"] == "rlc" and prov["parameters"]["C1.c"] == 1e-5 and "casadi" in prov
    assert lines[1] == "t [s],C1.v [V],L1.i [A],v(out) [V]"
    data = np.loadtxt(path, delimiter=",", skiprows=2)
    assert data.shape == (201, 4)
    assert np.array_equal(data[:, 0], r.t) and np.array_equal(data[:, 1], r["C1.v"])  # exact round trip


def test_to_csv_without_provenance_starts_with_time(rlc_result, tmp_path):
    from pbc_bond.result import Result
    bare = Result(rlc_result.t, rlc_result.series, graph=rlc_result.graph)
    bare.to_csv(tmp_path / "a.csv")
    first = (tmp_path / "a.csv").read_text().splitlines()[0].split(",")
    assert first[0] == "t [s]" and len(first) == 1 + len(bare.names)


def test_to_csv_refuses_a_bad_path_and_an_unknown_name(rlc_result, tmp_path):
    with pytest.raises(OutputPathError, match="to_csv.*does not exist"):
        rlc_result.to_csv(tmp_path / "no" / "x.csv")
    with pytest.raises(OutputPathError, match="to_csv.*\\.csv"):
        rlc_result.to_csv(tmp_path / "x.png")
    with pytest.raises(KeyError, match="C1.vv"):
        rlc_result.to_csv(tmp_path / "x.csv", ["C1.vv"])
    assert list(tmp_path.iterdir()) == []


def test_to_dataframe_and_missing_pandas(rlc_result, monkeypatch):
    pd = pytest.importorskip("pandas")
    df = rlc_result.to_dataframe(["C1.v", "L1.i"])
    assert list(df.columns) == ["C1.v", "L1.i"] and df.index.name == "t"
    assert df.attrs["units"]["L1.i"] == "A" and np.array_equal(df["C1.v"].to_numpy(), rlc_result["C1.v"])
    assert list(rlc_result.to_dataframe(["C1.v"], units_in_columns=True).columns) == ["C1.v [V]"]
    import builtins
    real = builtins.__import__
    monkeypatch.setattr(builtins, "__import__",
                        lambda n, *a, **k: (_ for _ in ()).throw(ImportError(n)) if n == "pandas" else real(n, *a, **k))
    with pytest.raises(ImportError, match=r"pip install 'pbc-bond\[data\]'"):
        rlc_result.to_dataframe()
    assert pd is not None
