"""Thermofluid components: orifice law (eq 9-12), adiabatic compression, check valve."""
import math

import numpy as np
import pytest

from pbc_bond import BondGraph, ParameterError, simulate
from pbc_bond.components.compounds import check_valve
from pbc_bond.components.generic import TF, One
from pbc_bond.components.mechanical import Mass
from pbc_bond.components.pneumatic import GasVolume, Orifice
from pbc_bond.domains import TRANSLATION, VOLUME_FLOW

GAS = {"gamma": 1.4, "R": 287.0, "cp": 1012.0}


def eq9(pu, pd, T, area, cd, gamma=1.4, R=287.0):
    """Thesis eq 9-12 written out independently of the component."""
    c1 = math.sqrt(gamma / R * (2 / (gamma + 1)) ** ((gamma + 1) / (gamma - 1)))
    c2 = math.sqrt(2 * gamma / (R * (gamma - 1)))
    pcr = (2 / (gamma + 1)) ** (gamma / (gamma - 1))
    r = pd / pu
    if r <= pcr:
        return cd * area * c1 * pu / math.sqrt(T)
    return cd * area * c2 * pu / math.sqrt(T) * r ** (1 / gamma) * math.sqrt(1 - r ** ((gamma - 1) / gamma))


def two_volumes(pa, pb, Ta=293.0, Tb=293.0, area=1e-6, cd=0.8, V=1.0):
    g = BondGraph("two volumes")
    g.add(GasVolume("A", V0=V, p0=pa, T0=Ta, **GAS), GasVolume("B", V0=V, p0=pb, T0=Tb, **GAS),
          Orifice("o", area=area, cd=cd, **GAS))
    g.connect("A.fluid", "o.a"); g.connect("o.b", "B.fluid")
    return g


@pytest.mark.parametrize("pa,pb", [(600e3, 101e3), (101e3, 600e3), (300e3, 250e3), (250e3, 300e3)],
                         ids=["choked a->b", "choked b->a", "subsonic a->b", "subsonic b->a"])
def test_orifice_flow_between_large_volumes_matches_eq_9_to_12(pa, pb):
    res = simulate(two_volumes(pa, pb), 1e-3, n_out=3)
    mdot = res["o.mdot"][0]
    expect = eq9(max(pa, pb), min(pa, pb), 293.0, 1e-6, 0.8) * (1 if pa > pb else -1)
    assert mdot == pytest.approx(expect, rel=1e-6)
    # enthalpy flow carries the upstream temperature
    assert res.flow("o", "a", 1)[0] == pytest.approx(expect * 1012.0 * 293.0, rel=1e-6)


def test_orifice_upwind_temperature():
    res = simulate(two_volumes(300e3, 200e3, Ta=350.0, Tb=250.0), 1e-4, n_out=2)
    assert res.flow("o", "a", 1)[0] / res["o.mdot"][0] == pytest.approx(1012.0 * 350.0, rel=1e-6)


def test_orifice_flow_is_c1_and_finite_at_zero_pressure_difference():
    import casadi as cs
    from pbc_bond.components.pneumatic import orifice_mass_flow
    pa = cs.SX.sym("pa")
    m, _ = orifice_mass_flow(pa, 293.0, 2e5, 293.0, 1e-6, 0.8, 1.4, 287.0, 1e-4)
    dm = cs.Function("dm", [pa], [cs.jacobian(m, pa)])
    slopes = [float(dm(2e5 + d)) for d in (-1e-3, 0.0, 1e-3)]
    assert all(np.isfinite(slopes)) and slopes[1] > 0
    assert slopes[0] == pytest.approx(slopes[1], rel=1e-4) and slopes[2] == pytest.approx(slopes[1], rel=1e-4)


def test_adiabatic_compression_by_a_mass_follows_p_v_gamma():
    """A free piston (mass, no gravity) launched into a sealed volume: p V^gamma stays constant."""
    A = 1e-4
    g = BondGraph("piston")
    g.add(GasVolume("gas", ("port",), wall=True, V0=1e-5, p0=1e5, T0=293.0, **GAS),
          Orifice("shut", area=0.0, **GAS), GasVolume("dummy", V0=1e-5, **GAS),
          TF("area", TRANSLATION, VOLUME_FLOW, m=A), One("j", TRANSLATION), Mass("piston", m=0.05, g=0.0, v0=5.0))
    g.connect("gas.port", "shut.a"); g.connect("shut.b", "dummy.fluid")
    g.connect("j", "piston"); g.connect("j", "area.p1"); g.connect("area.p2", "gas.wall")
    res = simulate(g, 0.02, n_out=401, rtol=1e-10, atol=1e-10)
    pv = res["gas.p"] * res["gas.V"] ** 1.4
    assert np.max(np.abs(pv / pv[0] - 1)) < 1e-6
    assert res["gas.V"].min() < 0.8e-5  # it really was compressed
    assert res.ledger().relative_closure < 1e-6


def cv_graph(p_up, p_down, quasi_static=False):
    A_cs = math.pi * 1.94e-3**2
    k = 56.0
    m_d = 3.39e-8
    g = BondGraph("cv test")
    cv = check_valve("cv", r=1.94e-3, face_area=A_cs, m_disk=m_d, k=k, preload=5e3 * A_cs,
                     b=2 * 0.1 * math.sqrt(k * m_d), x_max=5.33e-4, k_stop=2e5, c_stop=0.01, cd=0.8, gas=GAS,
                     closing_force0=5e3 * A_cs + A_cs * (p_down - p_up), quasi_static=quasi_static)
    g.add(GasVolume("up", ("out",), wall=not quasi_static, V0=1.0, p0=p_up, **GAS),
          GasVolume("down", ("in",), wall=not quasi_static, V0=1.0, p0=p_down, **GAS), cv)
    g.connect("up.out", "cv.inlet"); g.connect("cv.outlet", "down.in")
    if not quasi_static:
        g.connect("up.wall", "cv.face_in"); g.connect("cv.face_out", "down.wall")
    return g


@pytest.mark.parametrize("quasi_static", [False, True], ids=["dynamic", "quasi-static"])
def test_check_valve_stays_shut_below_cracking_pressure(quasi_static):
    res = simulate(cv_graph(653e3 + 4e3, 653e3, quasi_static), 0.01, n_out=51)
    assert abs(res["cv.orifice.m_passed"][-1]) < 1e-12
    res = simulate(cv_graph(653e3 + 20e3, 653e3, quasi_static), 0.01, n_out=51)
    assert res["cv.orifice.m_passed"][-1] > 1e-6


def test_negative_volume_is_refused_with_its_range():
    with pytest.raises(ParameterError, match=r"'A.V0' = -1e-05 m\^3 is outside its allowed range"):
        simulate(two_volumes(2e5, 1e5, V=-1e-5), 1e-3)


def test_missing_parameter_is_named():
    g = BondGraph()
    g.add(Mass("m1"), One("j", TRANSLATION))
    g.connect("j", "m1")
    with pytest.raises(ParameterError, match=r"'m1.m'.*no value"):
        simulate(g, 1.0)


def _u_tube(cp):
    from pbc_bond.components.pneumatic import GasColumn
    gas = {"gamma": 1.4, "R": 287.0, "cp": cp}
    V, p0, dp, T0 = 1e-3, 2e5, 200.0, 293.0
    rho = p0 / (287.0 * T0)
    g = BondGraph("u_tube")
    g.add(GasVolume("V1", ("out",), V0=V, p0=p0 + dp, T0=T0, **gas),
          GasVolume("V2", ("in",), V0=V, p0=p0 - dp, T0=T0, **gas),
          GasColumn("pipe", length=5.0, area=1e-4, rho=rho, **gas))
    g.connect("V1.out", "pipe.a"); g.connect("pipe.b", "V2.in")
    C, Lv = V / (1.4 * p0), rho * 5.0 / 1e-4
    return g, 2 * np.pi * np.sqrt(Lv * C / 2)


def test_gas_column_oscillates_between_two_volumes_at_the_lc_period():
    """Inertance rho l/A against two capacitances V/(gamma p) in series (linearised eq 7);
    with c_p = gamma R/(gamma-1) the small-amplitude period is 2 pi sqrt(L C/2)."""
    g, T = _u_tube(1.4 * 287.0 / 0.4)
    r = simulate(g, 3 * T, n_out=3001, rtol=1e-10, atol=1e-12)
    x = r["V1.p"] - r["V2.p"]
    i = np.where((x[:-1] > 0) & (x[1:] <= 0))[0]
    tz = r.t[i] + (r.t[i + 1] - r.t[i]) * x[i] / (x[i] - x[i + 1])
    assert len(tz) >= 2 and np.all(np.abs(np.diff(tz) / T - 1) < 5e-4)
    assert r.ledger().relative_closure < 1e-6
    m = r["V1.m"] + r["V2.m"]
    assert np.max(np.abs(m - m[0])) < 1e-12 * m[0]


def test_gas_column_analogue_is_an_inductor():
    from pbc_bond.analogue import analogue
    g, T = _u_tube(1.4 * 287.0 / 0.4)
    a = analogue(g, "electrical", capacitance="linear")
    L = a.elements["pipe.L"]
    assert L.kind == "I" and L.value_of("m") == pytest.approx(2e5 / (287.0 * 293.0) * 5.0 / 1e-4)
    r = simulate(a, 3 * T, n_out=3001, rtol=1e-10, atol=1e-12)
    x = r.effort("V1.C", "p") - r.effort("V2.C", "p")
    i = np.where((x[:-1] > 0) & (x[1:] <= 0))[0]
    tz = r.t[i] + (r.t[i + 1] - r.t[i]) * x[i] / (x[i] - x[i + 1])
    assert np.all(np.abs(np.diff(tz) / T - 1) < 1e-4)  # the linear LC circuit itself


def test_adiabatic_compression_work_is_the_closed_form_and_the_expansion_energy_reversed():
    from pbc_bond.components.pneumatic import adiabatic_compression_work, adiabatic_expansion_energy
    p0, V0, p1, g = 101325.0, 2.4e-5, 653e3, 1.4
    W = adiabatic_compression_work(p0, V0, p1, g)
    assert W == pytest.approx(p0 * V0 / (g - 1) * ((p1 / p0) ** ((g - 1) / g) - 1), rel=1e-13)
    V1 = V0 * (p0 / p1) ** (1 / g)
    assert W == pytest.approx((p1 * V1 - p0 * V0) / (g - 1), rel=1e-13)  # the change of p V/(gamma-1)
    assert adiabatic_expansion_energy(p1, V1, p0, g) == pytest.approx(W, rel=1e-13)


def test_a_check_valve_that_does_not_crack_passes_no_gas():
    """60 psig, L2 = 120 mm: the ball never lifts the prototype's check-valve disk off its seat.

    The tank's pressure still moves (by -6.9e-4 Pa): the disk face is part of the tank's wall,
    and the disk settles a few nm deeper into its compliant seat as the cell's pressure changes.
    That is the adiabatic compression law of the tank's volume change, not a reverse leak: the
    tank's gas mass is unchanged to the last bit and the valve passed exactly nothing."""
    from pbc_bond.models import pbc_prototype as pp
    from pbc_bond.units import psig_to_pa
    ev = pp.run_event(psig_to_pa(60.0), 0.120)
    r = ev.result
    assert r["cv.orifice.m_passed"][-1] == 0.0 and np.all(r["cv.orifice.mdot"] == 0.0)
    assert r["tank.m"][-1] == r["tank.m"][0]
    p, V, gam = r["tank.p"], r["tank.V"], pp.model().graph.meta["gamma"]
    assert ev.dP_tank != 0.0
    # p V^gamma = const (measured to 7e-6 of the 6.9e-4 Pa; the tolerance is the integrator's
    # rtol 1e-9 on the ~5e5 Pa tank pressure, ~1e-3 of the change)
    assert ev.dP_tank == pytest.approx(p[0] * ((V[0] / V[-1]) ** gam - 1), rel=1e-3)


def test_check_valve_caps_the_bdf_order_for_its_seat_mode():
    """The disk resting on its seat is a stiff mode at 69 deg from the negative real axis
    (damping ratio 0.36), outside BDF5's stability wedge (51.8 deg): the check valve caps the
    integrator at BDF4, and the design point that failed with CV_ERR_FAILURE at BDF5
    (rtol = atol = 1e-7, n_out = 9) integrates."""
    from pbc_bond.components.compounds import stable_bdf_order
    from pbc_bond.models import pbc_prototype as pp
    from pbc_bond.units import psig_to_pa
    assert [stable_bdf_order(z) for z in (0.0, 0.2, 0.36, 0.7)] == [2, 3, 4, 5]
    assert pp.model().max_order == 4
    assert pp.model(pp.PrototypeOptions(check_valve="quasi_static")).max_order == 5
    extra = {"A_leak": 4.1403686808130335e-07, "A_inlet": 5.406872309170176e-06,
             "A_cv_max": 5.044205720403032e-06, "A_sol": 1.1414877996683522e-05}
    ev = pp.run_event(psig_to_pa(70.0), 0.1043, b=0.3848951131832072, extra=extra, n_out=9, rtol=1e-7)
    assert ev.ledger.relative_closure < 1e-5
