"""Closed-form checks of the engine: RC, series RLC (three dampings), mass-spring-damper,
TF/GY chains (lever, DC motor).  Each within 1e-6 relative of the analytic solution."""
import numpy as np
import pytest
from scipy.linalg import expm

from pbc_bond import BondGraph, simulate
from pbc_bond.components.generic import GY, TF, C, I, One, R, Se
from pbc_bond.domains import ELECTRICAL, ROTATION, TRANSLATION

TOL = 1e-6


def rel_err(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


def test_rc_charge():
    g = BondGraph("rc")
    g.add(Se("V", ELECTRICAL, e=5.0), R("R", ELECTRICAL, r=1e3), C("C", ELECTRICAL, c=1e-6), One("j"))
    g.connect("V", "j"); g.connect("j", "R"); g.connect("j", "C")
    res = simulate(g, 5e-3, n_out=101, rtol=1e-11, atol=1e-11)
    exact = 5.0 * 1e-6 * (1 - np.exp(-res.t / 1e-3))
    assert rel_err(res["C.q"], exact) < TOL
    assert res.stats["solver"] == "cvodes"


def _rlc_exact(t, V, Rv, L, Cv):
    a = Rv / (2 * L)
    w0 = 1 / np.sqrt(L * Cv)
    qf = V * Cv
    if np.isclose(a, w0):
        return qf * (1 - (1 + a * t) * np.exp(-a * t))
    if a < w0:
        wd = np.sqrt(w0**2 - a**2)
        return qf * (1 - np.exp(-a * t) * (np.cos(wd * t) + a / wd * np.sin(wd * t)))
    s1, s2 = -a + np.sqrt(a**2 - w0**2), -a - np.sqrt(a**2 - w0**2)
    return qf * (1 - (s2 * np.exp(s1 * t) - s1 * np.exp(s2 * t)) / (s2 - s1))


@pytest.mark.parametrize("Rv", [0.5, 2.0, 8.0], ids=["under", "critical", "over"])
def test_series_rlc_step(Rv):
    L, Cv, V = 1.0, 1.0, 1.0  # critical at R = 2 sqrt(L/C) = 2
    g = BondGraph("rlc")
    g.add(Se("V", ELECTRICAL, e=V), R("R", ELECTRICAL, r=Rv), I("L", ELECTRICAL, m=L),
          C("C", ELECTRICAL, c=Cv), One("j"))
    for el in ("R", "L", "C"):
        g.connect("j", el)
    g.connect("V", "j")
    res = simulate(g, 20.0, n_out=401, rtol=1e-11, atol=1e-11)
    assert rel_err(res["C.q"], _rlc_exact(res.t, V, Rv, L, Cv)) < TOL
    led = res.ledger()
    assert led.relative_closure < 1e-6


def test_mass_spring_damper_free_response():
    m, k, b, x0 = 2.0, 50.0, 1.5, 0.1
    g = BondGraph("msd")
    g.add(I("m", TRANSLATION, m=m), C("k", TRANSLATION, c=1 / k, q0=x0), R("b", TRANSLATION, r=b),
          One("j", TRANSLATION))
    for el in ("m", "k", "b"):
        g.connect("j", el)
    res = simulate(g, 5.0, n_out=501, rtol=1e-11, atol=1e-11)
    # the spring's displacement q obeys m q'' + b q' + k q = 0 with q(0) = x0, q'(0) = 0
    A = np.array([[0, 1], [-k / m, -b / m]])
    exact = np.array([(expm(A * t) @ [x0, 0])[0] for t in res.t])
    assert rel_err(res["k.q"], exact) < TOL


def test_lever_transformer():
    """Force source through a lever (TF) onto a mass with a damper: v' = (n F - b v)/m."""
    F, n, m, b = 3.0, 2.5, 0.7, 1.3
    g = BondGraph("lever")
    g.add(Se("F", TRANSLATION, e=F), TF("lever", TRANSLATION, m=1 / n), One("j", TRANSLATION),
          I("m", TRANSLATION, m=m), R("b", TRANSLATION, r=b))
    g.connect("F", "lever.p1"); g.connect("lever.p2", "j")
    g.connect("j", "m"); g.connect("j", "b")
    res = simulate(g, 3.0, n_out=301, rtol=1e-11, atol=1e-11)
    v_exact = n * F / b * (1 - np.exp(-b / m * res.t))
    assert rel_err(res["m.p"] / m, v_exact) < TOL
    assert res.ledger().junction_power < 1e-9


def test_dc_motor_gyrator():
    V, Ra, La, km, J, bm = 12.0, 1.2, 0.05, 0.08, 0.01, 0.002
    g = BondGraph("motor")
    g.add(Se("V", ELECTRICAL, e=V), One("je", ELECTRICAL), R("Ra", ELECTRICAL, r=Ra), I("La", ELECTRICAL, m=La),
          GY("k", ELECTRICAL, ROTATION, r=km), One("jm", ROTATION), I("J", ROTATION, m=J), R("bm", ROTATION, r=bm))
    g.connect("V", "je"); g.connect("je", "Ra"); g.connect("je", "La"); g.connect("je", "k.p1")
    g.connect("k.p2", "jm"); g.connect("jm", "J"); g.connect("jm", "bm")
    res = simulate(g, 1.0, n_out=201, rtol=1e-11, atol=1e-11)
    A = np.array([[-Ra / La, -km / La], [km / J, -bm / J]])
    Bv = np.array([V / La, 0.0])
    Ai = np.linalg.solve(A, Bv)
    exact = np.array([expm(A * t) @ Ai - Ai for t in res.t])  # x(t) = (e^{At} - I) A^-1 B
    assert rel_err(res["La.p"] / La, exact[:, 0]) < TOL
    assert rel_err(res["J.p"] / J, exact[:, 1]) < TOL
    assert res.ledger().relative_closure < 1e-6
