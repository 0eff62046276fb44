"""Every dissipative element is passive for every input: ``e . f >= 0`` (power in >= 0).

Each law is evaluated the way the engine evaluates it: the element's :meth:`law` is called
with a law context whose port variables are casadi symbols, and the expressions it sets are
compiled to a casadi Function and evaluated at points hypothesis draws over the whole input
range (and the whole parameter range the element declares).  A pneumatic orifice sits on a
convection bond whose ``e . f`` is not a power; its passivity is that gas flows from the
higher to the lower pressure (``m_dot (p_a - p_b) >= 0``, so the entropy it produces is
>= 0), and a one-way element passes no flow at all against its direction.
"""
from __future__ import annotations

import inspect

import casadi as cs
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from pbc_bond import simulate
from pbc_bond.components import compounds, electrical, generic, mechanical, pneumatic
from pbc_bond.domains import ELECTRICAL
from pbc_bond.element import EFFORT_OUT, FLOW_OUT
from pbc_bond.errors import BondGraphError

AIR = {"gamma": 1.4, "R": 287.0, "cp": 1012.0}
EXAMPLES = settings(max_examples=150, deadline=None)


class Probe:
    """A law context with symbolic port variables; :meth:`evaluate` compiles what the law set."""

    def __init__(self, element, causality: dict[str, str], dims: dict[str, int] | None = None,
                 refs: dict[str, str] | None = None) -> None:
        self.el, self._causality = element, causality
        dims = dims or {}
        self.t = cs.SX.sym("t")
        self.inputs = {p: cs.SX.sym(f"{p}_in", dims.get(p, 1)) for p in causality}
        self.refs = {k: self.inputs[p] for k, p in (refs or {}).items()}
        self.extra: dict[str, cs.SX] = {}
        self.set: dict[str, cs.SX] = {}
        self.dissipated = None

    # --- the LawContext protocol, as far as the dissipators use it
    def causality(self, p):
        return self._causality[p]

    def e(self, p):
        return self.inputs[p]

    def f(self, p):
        return self.inputs[p]

    def set_e(self, p, x):
        self.set[p] = x

    def set_f(self, p, x):
        self.set[p] = x

    def sign(self, p):
        return 1

    def param(self, name, bounds=None):  # (bounds: a range the law needs; the engine checks it)
        return self.el.value_of(name)

    def ref(self, name):
        if name not in self.refs and name not in self.extra:
            self.extra[name] = cs.SX.sym(name.replace(".", "_"))
        return self.refs.get(name, self.extra.get(name))

    def state(self, name, initial, nominal=None):
        return self.ref(f"{self.el.name}.{name}")

    def dissipation(self, x):
        self.dissipated = x

    def der(self, *a): pass
    def energy(self, *a): pass
    def output(self, *a): pass
    def integral(self, *a): pass

    def evaluate(self, port_values: dict[str, object], ref_values: dict[str, float] | None = None):
        """Run the law and return ``{port: value it set}`` (and ``"dissipation"``) as floats."""
        self.el.law(self)
        ins = list(self.inputs) + list(self.extra)
        outs = list(self.set) + (["dissipation"] if self.dissipated is not None else [])
        exprs = [self.set[p] for p in self.set] + ([self.dissipated] if self.dissipated is not None else [])
        fn = cs.Function("law", [self.inputs[p] for p in self.inputs] + [self.extra[k] for k in self.extra],
                         [cs.SX(x) for x in exprs])
        vals = {**port_values, **(ref_values or {})}
        res = fn(*[vals[k] for k in ins])
        res = res if isinstance(res, (list, tuple)) else [res]
        return {k: np.array(v).ravel() for k, v in zip(outs, res)}


def one_port_power(element, x: float, ref_values=None) -> float:
    """``e f`` of a one-port dissipator given its input ``x`` in its own causality."""
    causality = element.fixed_causality().get("p", FLOW_OUT)
    probe = Probe(element, {"p": causality})
    y = float(probe.evaluate({"p": x}, ref_values)["p"][0])
    assert np.isfinite(y)
    return x * y


wide = st.floats(-1e6, 1e6, allow_nan=False)
positive = st.floats(1e-9, 1e9, allow_nan=False)
unit = st.floats(0.0, 1.0)
pressure = st.floats(1e2, 1e7)
temperature = st.floats(50.0, 1000.0)


# ----------------------------------------------------------------------------- electrical / generic
@EXAMPLES
@given(x=wide, r=st.floats(0.0, 1e9), causality=st.sampled_from([FLOW_OUT, EFFORT_OUT]))
def test_linear_resistor_and_damper(x, r, causality):
    for el in (generic.R("R", ELECTRICAL, r=max(r, 1e-12)), mechanical.Damper("b", r)):
        if causality == FLOW_OUT and el.value_of("r") == 0:
            continue  # admittance form of a short: not a law the engine builds
        probe = Probe(el, {"p": causality})
        y = float(probe.evaluate({"p": x})["p"][0])
        assert x * y >= 0


@EXAMPLES
@given(v=wide | st.floats(-0.1, 0.1), g_on=positive, g_off=st.floats(0.0, 1e3), v_f=st.floats(0.0, 10.0),
       width=st.floats(1e-9, 1.0))
def test_diode_is_passive_for_every_voltage(v, g_on, g_off, v_f, width):
    d = electrical.Diode("D", g_on=g_on, g_off=g_off, v_f=v_f, width=width)
    assert one_port_power(d, v) >= 0


@pytest.mark.parametrize("v", [0.0, -1e-12, -0.02, -1e3])
def test_diode_passes_no_forward_current_at_or_below_zero_volts(v):
    # the converters' diode (ideal knee, 10 mV wide): i(0) = 0 and only g_off v in reverse
    i = float(electrical.diode_current(v, 1e3, 1e-6, 0.0, 1e-2))
    assert i == pytest.approx(1e-6 * v, abs=1e-18)


def test_diode_law_is_c1_with_exact_derivative():
    x = cs.SX.sym("x")
    i = electrical.diode_current(x, 1e3, 1e-6, 0.0, 1e-2)
    di = cs.Function("di", [x], [cs.jacobian(i, x)])
    for v0 in (0.0, 1e-2):  # the two joints of the knee
        left, right = float(di(v0 - 1e-12)), float(di(v0 + 1e-12))
        assert left == pytest.approx(right, abs=1e-6)
    h = 1e-7
    for v0 in (-0.3, 3e-3, 0.2):
        fd = (float(electrical.diode_current(v0 + h, 1e3, 1e-6, 0.0, 1e-2))
              - float(electrical.diode_current(v0 - h, 1e3, 1e-6, 0.0, 1e-2))) / (2 * h)
        assert float(di(v0)) == pytest.approx(fd, rel=1e-6, abs=1e-9)


def test_diode_refuses_a_negative_knee():
    c = electrical.Circuit("neg_knee")
    c.add(electrical.VoltageSource("V", 1.0), "a", "0")
    c.add(electrical.Diode("D", v_f=-0.1), "a", "b")
    c.add(electrical.Capacitor("C", 1e-6), "b", "0")
    with pytest.raises(BondGraphError, match="D.v_f"):
        simulate(c, 1e-3)


@EXAMPLES
@given(x=wide, s=unit, r_on=st.floats(1e-6, 1e3), r_off=st.floats(1e3, 1e12),
       causality=st.sampled_from([FLOW_OUT, EFFORT_OUT]))
def test_switch_is_passive_at_every_control_level(x, s, r_on, r_off, causality):
    sw = electrical.Switch("SW", lambda v: v("s"), r_on=r_on, r_off=r_off)
    probe = Probe(sw, {"p": causality})
    y = float(probe.evaluate({"p": x}, {"s": s})["p"][0])
    assert x * y >= 0


@EXAMPLES
@given(seed=st.integers(0, 2**31 - 1), e=st.lists(wide, min_size=3, max_size=3))
def test_r_field_with_a_positive_semidefinite_conductance(seed, e):
    a = np.random.default_rng(seed).normal(size=(3, 3))
    G = a @ a.T  # the passive linear R-field: e . G e >= 0
    rf = generic.RField("G", [(n, ELECTRICAL) for n in "abc"], lambda ev, par: cs.mtimes(cs.DM(G), ev))
    probe = Probe(rf, {n: FLOW_OUT for n in "abc"})
    out = probe.evaluate({n: v for n, v in zip("abc", e)})
    assert sum(x * float(out[n][0]) for n, x in zip("abc", e)) >= -1e-9 * (1 + np.dot(e, e) * np.abs(G).max())


@EXAMPLES
@given(q=st.floats(-1e-2, 1e-2), v=st.floats(-1e2, 1e2), k=positive, c=st.floats(0.0, 1e6),
       width=st.floats(1e-9, 1e-3), gap=st.floats(-1e-3, 1e-3), direction=st.sampled_from([-1.0, 1.0]))
def test_end_stop_damper_dissipates(q, v, k, c, width, gap, direction):
    stop = mechanical.EndStop("stop", gap=gap, k=k, c=c, width=width, direction=direction)
    probe = Probe(stop, {"p": EFFORT_OUT})
    out = probe.evaluate({"p": v}, {"stop.q": q})
    assert out["dissipation"][0] >= 0


# ----------------------------------------------------------------------------- pneumatic
def orifice_flow(orifice, pa, Ta, pb, Tb, refs=None, ref_values=None):
    probe = Probe(orifice, {"a": FLOW_OUT, "b": FLOW_OUT}, dims={"a": 2, "b": 2}, refs=refs)
    out = probe.evaluate({"a": [pa, Ta], "b": [pb, Tb]}, ref_values)
    assert np.all(np.isfinite(out["a"]))
    np.testing.assert_array_equal(out["a"], -out["b"])  # what leaves a enters b
    return out["a"]  # (m_dot, H_dot) a -> b


@EXAMPLES
@given(pa=pressure, pb=pressure, Ta=temperature, Tb=temperature, area=st.floats(0.0, 1e-3), cd=unit,
       reg=st.floats(1e-12, 0.1))
def test_orifice_flows_from_high_to_low_pressure(pa, pb, Ta, Tb, area, cd, reg):
    o = pneumatic.Orifice("o", area=area, cd=cd, reg=reg, **AIR)
    mdot, hdot = orifice_flow(o, pa, Ta, pb, Tb)
    assert mdot * (pa - pb) >= 0 and hdot * (pa - pb) >= 0
    if pa == pb:
        assert mdot == 0


@EXAMPLES
@given(p_out=pressure, dp=st.floats(-1e6, 0.0), T=temperature, a_max=st.floats(1e-9, 1e-3),
       p_crack=st.floats(0.0, 1e5), dp_full=st.floats(1.0, 1e6))
def test_one_way_orifice_passes_nothing_backwards(p_out, dp, T, a_max, p_crack, dp_full):
    g = compounds.one_way_orifice("cv", a_max=a_max, p_crack=p_crack, dp_full=dp_full, cd=0.8, gas=AIR)
    refs = {"orifice.a.e": "a", "orifice.b.e": "b"}
    p_in = max(p_out + dp, 1.0)
    mdot, hdot = orifice_flow(g.elements["orifice"], p_in, T, p_out, T, refs=refs)
    assert mdot == 0 and hdot == 0  # exactly: the area is exactly 0 below the cracking pressure
    mdot_fwd, _ = orifice_flow(g.elements["orifice"], p_out + abs(dp) + p_crack + dp_full, T, p_out, T,
                               refs=refs)
    assert mdot_fwd > 0


@EXAMPLES
@given(pa=pressure, pb=pressure, T=temperature, z=st.floats(-1e-3, 0.0))
def test_seated_check_valve_disk_seals_both_ways(pa, pb, T, z):
    g = compounds.check_valve("cv", r=2e-3, face_area=1.3e-5, m_disk=1e-4, k=100.0, preload=0.1, b=0.01,
                              x_max=3e-4, k_stop=1e5, c_stop=1.0, cd=0.8, gas=AIR, closing_force0=0.1)
    mdot, _ = orifice_flow(g.elements["orifice"], pa, T, pb, T, ref_values={"disk.z": z})
    assert mdot == 0


def test_every_dissipator_in_components_is_covered():
    """A new dissipative element class must get its passivity test here."""
    covered = {generic.R, generic.RField, electrical.Diode, electrical.Switch, pneumatic.Orifice}
    found = {obj for mod in (generic, electrical, mechanical, pneumatic, compounds)
             for _, obj in inspect.getmembers(mod, inspect.isclass)
             if getattr(obj, "role", None) == "dissipator" and obj.__module__.startswith(
                 ("pbc_bond.components", "components"))}
    assert found == covered
    # factories of dissipators return covered classes (the switched valve and the one-way orifice
    # are orifices with an area law; the end stop books its damping as a dissipation, tested above)
    assert {type(mechanical.Damper("b", 1.0)), type(electrical.Resistor("r", 1.0))} <= covered
