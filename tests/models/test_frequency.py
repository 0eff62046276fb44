"""The converters in the frequency domain: CCM control-to-output transfer functions against the
averaged-switch literature (both methods), the DC gain against the steady state's slope, the switched
method against a modulated transient, the PSS against a long transient, and the pss/bode commands."""
from __future__ import annotations

import json

import casadi as cs
import numpy as np
import pytest

from pbc_bond import Model, periodic_steady_state, simulate, switched_response, transfer_function
from pbc_bond.cli import main
from pbc_bond.components.electrical import VoltageSource
from pbc_bond.models import boost_converter as bc
from pbc_bond.models import converters as cv

#: the ideal converter the literature formulas describe: small switch-node capacitance, low
#: conduction losses (the defaults' 10 mohm switch and 1e3 S diode damp the resonance)
NEAR_IDEAL = {"C_sw": 1e-9, "r_on": 1e-3, "g_on": 1e4, "width": 1e-3}


def erickson(kind: str, Vg, D, L, C, R, f):
    """Ideal CCM control-to-output (Erickson & Maksimovic, Table 8.2; DC gain = dV/dD of the
    conversion ratio: boost ``V/D'``, buck-boost ``V/(D D')``)."""
    Dp, s = 1 - D, 2j * np.pi * f
    if kind == "boost":
        V = Vg / Dp
        G0, wz = V / Dp, Dp**2 * R / L
    else:
        V = -Vg * D / Dp
        G0, wz = V / (D * Dp), Dp**2 * R / (D * L)
    w0, Q = Dp / np.sqrt(L * C), Dp * R * np.sqrt(C / L)
    return G0 * (1 - s / wz) / (1 + s / (Q * w0) + (s / w0) ** 2)


def cuk_textbook(Vg, D, L1, C1, L2, C, R, f):
    """The ideal Cuk converter's state-space averaged model (Middlebrook & Cuk), states
    (i_L1, v_C1, i_L2, v_out), linearised by hand: v_out/d."""
    Dp = 1 - D
    v1 = Vg / Dp
    v = -D * v1
    i2 = v / R
    i1 = -D * i2 / Dp
    A = np.array([[0, -Dp / L1, 0, 0], [Dp / C1, 0, D / C1, 0], [0, -D / L2, 0, -1 / L2], [0, 0, 1 / C, -1 / (R * C)]])
    B = np.array([v1 / L1, (i2 - i1) / C1, -v1 / L2, 0.0])
    return np.array([np.linalg.solve(2j * np.pi * fk * np.eye(4) - A, B)[3] for fk in f])


def _case(name):
    if name == "boost":
        v = {**bc.values("steady"), **NEAR_IDEAL}
        f = np.logspace(np.log10(50), np.log10(0.1 / v["period"]), 13)
        return (bc.build("steady", **NEAR_IDEAL), v["period"], "C_load.v", f,
                erickson("boost", v["V_in"], v["duty"], v["L"], v["C_load"], v["R_load"], f))
    near = {k: x for k, x in NEAR_IDEAL.items() if k in cv.DEFAULTS}  # the converters' diode has no 'width'
    v = {**cv.DEFAULTS, **near}
    f = np.logspace(np.log10(50), np.log10(0.1 / v["period"]), 13)
    g = cv.BUILDERS[name](**near)
    lit = (erickson("bb", v["V_in"], v["duty"], v["L"], v["C"], v["R"], f) if name == "buck_boost" else
           cuk_textbook(v["V_in"], v["duty"], v["L"], v["C1"], v["L"], v["C"], v["R"], f))
    return g, v["period"], "C_out.v", f, lit


@pytest.mark.parametrize("name", ["boost", "buck_boost", "cuk"])
@pytest.mark.parametrize("method", ["averaged", "switched"])
def test_ccm_control_to_output_matches_the_literature(name, method):
    g, T, out, f, lit = _case(name)
    b = transfer_function(g, "duty", [out], f, method=method, period=T, t0=0.75 * T)
    ratio = b.response.of(out) / lit
    assert np.max(np.abs(20 * np.log10(np.abs(ratio)))) < 1.0
    assert np.max(np.abs(np.degrees(np.angle(ratio)))) < 5.0


def test_dc_gain_is_the_slope_of_the_periodic_steady_state():
    """The small-signal DC gain is d<v_out>/dD of the switched model's own steady states (central
    difference of two periodic steady states): |V|/(D D'), not |V|/(D D'^2)."""
    T = cv.DEFAULTS["period"]
    model = Model(cv.buck_boost())
    # integrated at 1e-10 so that Newton can meet the 1e-9 cycle-to-cycle tolerance (at 1e-9 the
    # residual stalls at the integration noise, 3e-8 in L.p at D = 0.5)
    tight = {"tol": 1e-9, "rtol": 1e-10, "atol": 1e-10}
    means = [periodic_steady_state(model, T, params={"duty": d}, t0=0.75 * T, **tight).mean("C_out.v")
             for d in (0.495, 0.505)]
    slope = (means[1] - means[0]) / 0.01
    pss = periodic_steady_state(model, T, t0=0.75 * T, **tight)
    H0 = switched_response(model, pss, "duty", ["C_out.v"], [1.0]).H[0, 0]
    assert H0.real == pytest.approx(slope, rel=2e-3) and abs(H0.imag) < 1e-2 * abs(H0.real)
    V = pss.mean("C_out.v")
    assert abs(H0) == pytest.approx(abs(V) / (0.5 * 0.5), rel=0.01)


@pytest.mark.parametrize("fm, window", [(800.0, 2), (20e3, 20)])
def test_switched_response_matches_a_modulated_transient(fm, window):
    """Line-to-output at 800 Hz (the double pole) and at 20 kHz (0.4 fs): the supply modulated by
    50 mV, the transient started on the periodic orbit and run 600 periods (the homogeneous part
    decays as 0.989^600 = 1.5e-3), the output's component at ``fm`` over the last ``window`` modulation
    periods (a whole number of switching periods too)."""
    T, a = cv.DEFAULTS["period"], 0.05
    model = Model(cv.buck_boost())
    pss = periodic_steady_state(model, T, t0=0.0)
    H = switched_response(model, pss, "V_in", ["C_out.v"], [fm]).H[0, 0]
    g = cv.buck_boost()
    g.elements["V_in"] = VoltageSource("V_in", 12.0, law=lambda v: 12.0 + a * cs.sin(2 * np.pi * fm * v("t")))
    t_end, Tw = 600 * T, window / fm
    res = simulate(Model(g), t_end, n_out=600 * 40 + 1, x0=pss.x0, rtol=1e-9, atol=1e-9)
    k = res.t >= t_end - Tw - 1e-12
    t, y = res.t[k], res["C_out.v"][k]
    Y = 2 * np.trapezoid((y - y.mean()) * np.exp(-2j * np.pi * fm * t), t) / Tw  # = H a / j for a sin(w t)
    assert Y * 1j / a == pytest.approx(H, rel=5e-3)
    if fm < 1e3:
        assert abs(H) > 3.0  # the resonance: 12 dB above the DC line gain D/D' = 1
    else:  # near half the switching frequency the averaged model is 1.3 dB low; the switched one is not
        from pbc_bond import averaged, linearise
        Ha = linearise(averaged(cv.buck_boost()), ["V_in"], ["C_out.v"]).transfer("C_out.v", "V_in", [fm])[0]
        assert 20 * np.log10(abs(H / Ha)) > 1.0


def _json(capsys, argv, status=0):
    assert main(argv) == status
    return json.loads(capsys.readouterr().out)


def test_pss_cli_against_a_long_transient(capsys):
    d = _json(capsys, ["pss", "buck_boost", "--json"])
    for key in ("period_s", "converged", "newton_iterations", "residual", "periods_simulated", "wall_s", "mean",
                "ripple", "x0", "provenance"):
        assert key in d
    T = d["period_s"]
    assert d["converged"] and d["residual"] <= 1e-7 and set(d["x0"]) == {"L.p", "C_sw.q", "C_out.q"}
    # the transient: 800 periods (the envelope decays as |0.989|^n: 1.7e-4 of the start is left)
    n = 800
    res = simulate(cv.buck_boost(), n * T, n_out=n * 20 + 1, rtol=1e-9, atol=1e-11)
    k = res.t >= (n - 1) * T - 1e-12
    last = np.trapezoid(res["C_out.v"][k], res.t[k]) / T
    assert d["mean"]["v_out"] == pytest.approx(last, rel=5e-3)
    assert d["periods_simulated"] <= n / 10
    assert d["ripple"]["v_out"] == pytest.approx(np.ptp(res["C_out.v"][k]), rel=0.05)


def test_pss_cli_not_converged_says_so_first(capsys):
    assert main(["pss", "buck_boost", "--max-iter", "1", "--tol", "1e-12"]) == 1
    assert capsys.readouterr().out.splitlines()[0].startswith("not converged: ")


def test_bode_cli_json_csv_plot(tmp_path, capsys):
    csv, png = tmp_path / "bb.csv", tmp_path / "bb.png"
    d = _json(capsys, ["bode", "buck_boost", "--input", "duty", "--output", "v_out", "--points", "7",
                       "--csv", str(csv), "--plot", str(png), "--json"])
    for key in ("f_Hz", "mag_dB", "phase_deg", "method", "input", "output", "operating_point", "wall_s", "provenance"):
        assert key in d
    assert d["method"] == "averaged" and len(d["f_Hz"]) == 7 and d["f_Hz"][0] == pytest.approx(50.0)
    assert d["f_Hz"][-1] == pytest.approx(5000.0) and d["operating_point"]["duty"] == 0.5
    v = cv.DEFAULTS
    lit = erickson("bb", v["V_in"], v["duty"], v["L"], v["C"], v["R"], np.array(d["f_Hz"]))
    assert np.max(np.abs(np.array(d["mag_dB"]) - 20 * np.log10(np.abs(lit)))) < 1.0
    lines = open(csv).read().splitlines()
    assert lines[0].startswith("# provenance: ") and lines[1] == "f [Hz],mag [dB],phase [deg],re,im"
    assert len(lines) == 9 and png.stat().st_size > 0


@pytest.mark.parametrize("method", ["averaged", "switched"])
def test_bode_cli_at_the_defaults_matches_the_ideal_buck_boost(capsys, method):
    """The issue's command at the catalogue defaults (no overrides; the conduction losses and the
    1 nF switch node included): within 1 dB and 10 degrees of the ideal CCM formula from 50 Hz to fs/10."""
    d = _json(capsys, ["bode", "buck_boost", "--input", "duty", "--output", "v_out", "--method", method,
                       "--points", "13", "--json"])
    v = cv.DEFAULTS
    f = np.array(d["f_Hz"])
    assert d["method"] == method and f[0] == pytest.approx(50.0) and f[-1] == pytest.approx(0.1 / v["period"])
    lit = erickson("bb", v["V_in"], v["duty"], v["L"], v["C"], v["R"], f)
    ratio = 10 ** (np.array(d["mag_dB"]) / 20) * np.exp(1j * np.radians(d["phase_deg"])) / lit
    assert np.max(np.abs(20 * np.log10(np.abs(ratio)))) < 1.0
    assert np.max(np.abs(np.degrees(np.angle(ratio)))) < 10.0


def test_bode_cli_user_errors(capsys):
    assert main(["bode", "buck_boost", "--input", "dutty", "--output", "v_out"]) == 2
    assert "declares the inputs duty, V_in, i_load" in capsys.readouterr().err
    assert main(["bode", "buck_boost", "--input", "duty", "--output", "v_out", "--method", "switched",
                 "--fmax", "30000"]) == 2
    assert "half the switching frequency" in capsys.readouterr().err
    assert main(["bode", "pbc_lossless", "--input", "duty", "--output", "v_out"]) == 2
    assert "declares no small-signal" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["buck_boost", "cuk"])
def test_averaged_converter_in_ngspice_ac_matches_our_bode(name):
    from pbc_bond import averaged, linearise
    from pbc_bond.spice import ngspice_available
    from pbc_bond.spice_ac import ngspice_ac
    if not ngspice_available():
        pytest.skip("ngspice not installed")
    am = averaged(cv.BUILDERS[name]())
    f, H = ngspice_ac(am, "duty", ["C_out.v"], (50.0, 5000.0), 10)
    ours = linearise(am, ["duty"], ["C_out.v"]).transfer("C_out.v", "duty", f)
    assert np.max(np.abs(20 * np.log10(np.abs(H[:, 0] / ours)))) < 1e-3
    assert np.max(np.abs(np.degrees(np.angle(H[:, 0] / ours)))) < 1e-2


def ideal_output_impedance(D, L, C, R, f):
    """Ideal CCM output impedance of the buck-boost and the boost (averaged model, d and v_g fixed):
    ``L di/dt = ... + D' v``, ``C dv/dt = -D' i - v/R - i_load`` (buck-boost; the boost's signs differ, its
    ``Z_out`` is the same) give ``Z_out = -v/i_load = R || sL/D'^2 || 1/(sC)``."""
    s = 2j * np.pi * f
    return 1.0 / (s * C + 1.0 / R + (1 - D) ** 2 / (s * L))


#: the switched converter's switching losses (the switch node's charge dumped every period, the 20 ns
#: edges) grow with the load current: an output resistance (13.6 mohm at NEAR_IDEAL against the averaged
#: model's 2.9 mohm) that the ideal formula has not; with 5 ns edges and a 0.1 nF node it is 5.1 mohm
ZOUT_NEAR_IDEAL = {"C_sw": 1e-10, "r_on": 1e-3, "g_on": 1e4, "edge": 5e-9}


@pytest.mark.parametrize("method", ["averaged", "switched"])
def test_output_impedance_matches_the_ideal_formula(method):
    """v_out/i_load of the near-ideal buck-boost (i_load drawn from the output node) is ``-Z_out``;
    within 1 dB and 5 degrees of ``R || sL/D'^2 || 1/(sC)`` from 50 Hz to fs/10."""
    v = {**cv.DEFAULTS, **ZOUT_NEAR_IDEAL}
    T = v["period"]
    f = np.logspace(np.log10(50), np.log10(0.1 / T), 13)
    b = transfer_function(cv.buck_boost(**ZOUT_NEAR_IDEAL), "i_load", ["C_out.v"], f, method=method, period=T,
                          t0=0.75 * T)
    ratio = -b.response.of("C_out.v") / ideal_output_impedance(v["duty"], v["L"], v["C"], v["R"], f)
    assert np.max(np.abs(20 * np.log10(np.abs(ratio)))) < 1.0
    assert np.max(np.abs(np.degrees(np.angle(ratio)))) < 5.0


def test_output_resistance_is_the_slope_of_the_periodic_steady_state():
    """Z_out(0) of the switched buck-boost at its defaults against ``-d<v_out>/d i_load`` of two periodic
    steady states (+-50 mA): positive (the conduction and switching losses), and above the averaged
    model's, which has no switching loss."""
    T = cv.DEFAULTS["period"]
    model = Model(cv.buck_boost())
    tight = {"tol": 1e-9, "rtol": 1e-10, "atol": 1e-10}
    means = [periodic_steady_state(model, T, params={"i_load": i}, t0=0.75 * T, **tight).mean("C_out.v")
             for i in (-0.05, 0.05)]
    slope = -(means[1] - means[0]) / 0.1
    pss = periodic_steady_state(model, T, t0=0.75 * T, **tight)
    Z0 = -switched_response(model, pss, "i_load", ["C_out.v"], [1.0]).H[0, 0]
    assert slope > 0 and Z0.real == pytest.approx(slope, rel=2e-3)
    L, Dp = cv.DEFAULTS["L"], 1 - cv.DEFAULTS["duty"]
    assert Z0.imag == pytest.approx(2 * np.pi * L / Dp**2, rel=0.01)  # the inductive part at 1 Hz
    from pbc_bond import averaged, linearise
    Za = -linearise(averaged(cv.buck_boost()), ["i_load"], ["C_out.v"]).transfer("C_out.v", "i_load", [1e-3])[0]
    assert 0 < Za.real < Z0.real


def test_bode_cli_output_impedance(capsys):
    """``pbc-bond bode buck_boost --input i_load --output v_out``: |v_out/i_load| = |Z_out| at the defaults
    within 1 dB of the ideal formula (the losses shift the phase below 200 Hz, not the magnitude)."""
    d = _json(capsys, ["bode", "buck_boost", "--input", "i_load", "--output", "v_out", "--points", "13", "--json"])
    v = cv.DEFAULTS
    lit = ideal_output_impedance(v["duty"], v["L"], v["C"], v["R"], np.array(d["f_Hz"]))
    assert d["input"] == "i_load" and d["operating_point"]["i_load"] == 0.0
    assert np.max(np.abs(np.array(d["mag_dB"]) - 20 * np.log10(np.abs(lit)))) < 1.0
