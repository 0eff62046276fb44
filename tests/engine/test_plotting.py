"""plot_series: chosen series with units, a readable time axis and the operating conditions."""
import numpy as np
import pytest

from pbc_bond import simulate
from pbc_bond.components.electrical import Capacitor, Circuit, Inductor, Resistor, VoltageSource
from pbc_bond.errors import OutputPathError
from pbc_bond.plotting import display_scale, plot_series


@pytest.fixture(scope="module")
def result():
    c = Circuit("rlc")
    c.place(VoltageSource("V1", 2.0), "in", "0")
    c.place(Resistor("R1", 10.0), "in", "mid")
    c.place(Inductor("L1", 1e-3), "mid", "out")
    c.place(Capacitor("C1", 1e-5), "out", "0")
    return simulate(c, 10e-3, n_out=101)


def test_panels_carry_units_time_in_ms_and_conditions(result, tmp_path):
    fig = plot_series(result, ["v(out)", "L1.i"], title="rlc", conditions="V1 = 2 V",
                      labels={"L1.i": "inductor current"}, display={"L1.i": "mA"})
    axes = fig.axes
    assert fig._suptitle.get_text() == "rlc: V1 = 2 V"
    assert axes[0].get_ylabel() == "v(out) (V)" and axes[1].get_ylabel() == "inductor current (mA)"
    assert axes[1].get_xlabel() == "time (ms)"
    t, y = axes[1].lines[0].get_data()
    assert t[-1] == pytest.approx(10.0) and np.allclose(y, 1e3 * result["L1.i"])


def test_saved_atomically_and_bad_inputs_named(result, tmp_path):
    out = tmp_path / "p.png"
    plot_series(result, ["C1.v"], path=str(out))
    assert out.read_bytes()[:4] == b"\x89PNG"
    with pytest.raises(KeyError, match="C1.vv"):
        plot_series(result, ["C1.vv"])
    with pytest.raises(OutputPathError, match="--plot .*missing"):
        plot_series(result, ["C1.v"], path=str(tmp_path / "missing" / "p.png"))
    with pytest.raises(ValueError, match="at least one"):
        plot_series(result, [])


def test_display_scale_handles_gauge_offsets():
    factor, offset = display_scale("Pa", "psig")
    from pbc_bond.units import psig_to_pa
    assert (psig_to_pa(70.0) - offset) / factor == pytest.approx(70.0, rel=1e-12)
    assert display_scale("m", "mm") == (pytest.approx(1e-3), 0.0)


def test_offset_units_are_converted_as_offsets():
    """K -> degC subtracts 273.15 (pint's offset conversion), it does not divide by it."""
    from pbc_bond import BondGraph
    from pbc_bond.components.pneumatic import GasVolume, Orifice
    from pbc_bond.units import from_si, to_si
    gas = {"gamma": 1.4, "R": 287.0, "cp": 1004.5}
    g = BondGraph("two_tanks")
    g.add(GasVolume("A", V0=1e-3, p0=3e5, T0=293.15, **gas), GasVolume("B", V0=1e-3, p0=1e5, T0=293.15, **gas),
          Orifice("o", area=1e-6, **gas))
    g.connect("A.fluid", "o.a")
    g.connect("o.b", "B.fluid")
    res = simulate(g, 1e-3, n_out=11)
    assert res.unit("A.T") == "K"
    fig = plot_series(res, ["A.T", "A.p"], display={"A.T": "degC", "A.p": "psig"})
    _, y = fig.axes[0].lines[0].get_data()
    assert np.allclose(y, res["A.T"] - 273.15) and y[0] == pytest.approx(20.0)
    assert fig.axes[0].get_ylabel() == "A.T (degC)"
    from pbc_bond.units import pa_to_psig
    assert np.allclose(fig.axes[1].lines[0].get_data()[1], pa_to_psig(res["A.p"]))
    assert to_si(20.0, "degC") == pytest.approx(293.15) and to_si(68.0, "degF") == pytest.approx(293.15)
    assert from_si(293.15, "degF", expect="K") == pytest.approx(68.0)
    assert display_scale("K", "degC") == (pytest.approx(1.0), pytest.approx(273.15))
