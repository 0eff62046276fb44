"""DAE generation: batched (vectorised) generation gives the same DAE as element by element."""
import casadi as cs
import numpy as np
import pytest

from pbc_bond import BondGraph, Model, build_dae, simulate
from pbc_bond.components.generic import C, I, One, R, Se, Zero
from pbc_bond.domains import ELECTRICAL

from .test_events_ledger_compound import random_graph


def ladder(n: int) -> BondGraph:
    g = BondGraph(f"ladder{n}")
    g.add(Se("V", ELECTRICAL, e=1.0))
    prev = "V"
    for k in range(n):
        g.add(One(f"j{k}", ELECTRICAL), R(f"R{k}", ELECTRICAL, r=0.1 * (k + 1)),
              I(f"L{k}", ELECTRICAL, m=1e-3, p0=1e-4 * k), Zero(f"n{k}", ELECTRICAL),
              C(f"C{k}", ELECTRICAL, c=1e-3 * (1 + k % 3)))
        g.connect(prev, f"j{k}")
        g.connect(f"j{k}", f"R{k}"); g.connect(f"j{k}", f"L{k}"); g.connect(f"j{k}", f"n{k}")
        g.connect(f"n{k}", f"C{k}")
        prev = f"n{k}"
    g.add(R("load", ELECTRICAL, r=10.0))
    g.connect(prev, "load")
    return g


def _evaluate(dae, x_by_name: dict, t: float = 0.3):
    """ode, outputs and quadratures by name at the given states (defaults for parameters), with
    the algebraic unknowns (tear variables of loops, derivative causality) solved for."""
    x = np.array([x_by_name[n] for n in dae.x_names])
    z = np.zeros(0)
    if dae.z.numel():
        g = cs.Function("g", [dae.z, dae.x, dae.p, dae.t], [dae.alg])
        z = np.asarray(cs.rootfinder("rf", "newton", g, {"abstol": 1e-14})(np.zeros(dae.z.numel()), x,
                                                                             dae.p_default, t)).ravel()
    f = cs.Function("f", [dae.x, dae.z, dae.p, dae.t], [dae.ode, dae.y, dae.quad, dae.x0])
    ode, y, q, x0 = (np.asarray(v).ravel() for v in f(x, z, dae.p_default, t))
    return (dict(zip(dae.x_names, ode)), dict(zip(dae.y_names, y)), dict(zip(dae.q_names, q)),
            dict(zip(dae.x_names, x0)))


@pytest.mark.parametrize("graph", [ladder(7), *[random_graph(s) for s in range(12)]], ids=lambda g: g.name)
def test_batched_generation_equals_element_by_element(graph):
    scalar, batched = build_dae(graph, batch=False), build_dae(graph, batch=True)
    assert sorted(scalar.x_names) == sorted(batched.x_names)
    assert sorted(scalar.y_names) == sorted(batched.y_names)
    assert sorted(scalar.q_names) == sorted(batched.q_names)
    assert dict(zip(scalar.p_names, scalar.p_default)) == dict(zip(batched.p_names, batched.p_default))
    rng = np.random.default_rng(len(scalar.x_names))
    x = {n: float(rng.normal()) for n in scalar.x_names}
    for a, b in zip(_evaluate(scalar, x), _evaluate(batched, x)):
        assert a.keys() == b.keys()
        for k in a:
            assert b[k] == pytest.approx(a[k], rel=1e-12, abs=1e-12), k


def test_ladder_is_batched_and_simulates_like_element_by_element():
    g = ladder(7)
    d = build_dae(g)
    names = {s.name() for s in cs.symvar(d.x)}
    assert any(n.startswith("batch") for n in names)  # the storages were generated as vectors
    r1 = simulate(Model(g, batch=False), 0.05, n_out=11, rtol=1e-10, atol=1e-10)
    r2 = simulate(Model(g, batch=True), 0.05, n_out=11, rtol=1e-10, atol=1e-10)
    for n in ("C6.q", "L3.p", "R2.dissipated", "load.P_in"):
        assert np.allclose(r1[n], r2[n], rtol=1e-9, atol=1e-12), n
    assert r2.ledger().relative_closure < 1e-6


class _PullR(R):
    """A resistor whose law reads another element's state: cannot be vectorised as it is."""

    def batch_signature(self):
        return ()

    def law(self, ctx):
        ctx.set_f("p", ctx.e("p") / ctx.param("r") * (1 + 0 * ctx.ref("C.q")))


class _PullRBatchedByParent(R):
    """Same, relying on R's signature: a subclass with its own law is never batched."""

    def law(self, ctx):
        ctx.set_f("p", ctx.e("p") / ctx.param("r") * (1 + 0 * ctx.ref("C.q")))


@pytest.mark.parametrize("cls", [_PullR, _PullRBatchedByParent])
def test_a_law_the_batch_cannot_serve_falls_back_to_element_by_element(cls):
    g = BondGraph("fallback")
    g.add(Se("V", ELECTRICAL, e=2.0), Zero("n", ELECTRICAL), C("C", ELECTRICAL, c=1.0),
          cls("Ra", ELECTRICAL, r=1.0), cls("Rb", ELECTRICAL, r=1.0), One("j", ELECTRICAL),
          R("Rs", ELECTRICAL, r=1.0))
    g.connect("V", "j"); g.connect("j", "Rs"); g.connect("j", "n")
    g.connect("n", "C"); g.connect("n", "Ra"); g.connect("n", "Rb")
    res = simulate(g, 3.0, n_out=31, rtol=1e-10, atol=1e-10)
    # Thevenin: 2 V through 1 ohm into C = 1 F loaded by 0.5 ohm -> tau = 1/3 s, v_inf = 2/3 V
    t = res.t
    assert np.allclose(res["C.q"], 2 / 3 * (1 - np.exp(-3 * t)), atol=1e-8)


def test_batched_storages_in_derivative_causality_merge_like_one_capacitor():
    """Four capacitors on one 0-junction: one integrates, three (a batch) are in derivative
    causality; the node must charge like a single capacitor of the summed capacitance."""
    g = BondGraph("four_c")
    g.add(Se("V", ELECTRICAL, e=1.0), One("j", ELECTRICAL), R("R", ELECTRICAL, r=2.0), Zero("n", ELECTRICAL))
    g.connect("V", "j"); g.connect("j", "R"); g.connect("j", "n")
    cs_ = [0.5, 0.25, 0.125, 0.125]
    for k, c in enumerate(cs_):
        g.add(C(f"C{k}", ELECTRICAL, c=c))
        g.connect("n", f"C{k}")
    d = build_dae(g)
    assert d.z.numel() == 3  # three flows in derivative causality, solved as algebraic unknowns
    res = simulate(g, 3.0, n_out=31, rtol=1e-10, atol=1e-10)
    tau = 2.0 * sum(cs_)
    v = res.effort("C0", "p")
    assert np.allclose(v, 1 - np.exp(-res.t / tau), atol=1e-7)
    assert res.ledger().relative_closure < 1e-6


def test_an_out_of_range_parameter_inside_a_batch_is_named():
    """The range check indexes batched parameters: the message names the one element."""
    g = ladder(6)
    g.set_param("C3.c", -1e-3)
    m = Model(g)
    with pytest.raises(Exception, match=r"'C3\.c' = -0\.001 .* outside its allowed range"):
        m.parameters()


def test_ports_are_shared_and_bonds_know_their_dimension():
    from pbc_bond.components.pneumatic import GasVolume, Orifice
    from pbc_bond.domains import GENERIC, THERMOFLUID
    from pbc_bond.element import Port, port

    g = ladder(3)
    assert g.element("C0").ports["p"] is g.element("C2").ports["p"]  # one object per (name, domain)
    assert port("p", ELECTRICAL) == Port("p", ELECTRICAL) and port("p", ELECTRICAL) is port("p", ELECTRICAL)
    assert port("p", ELECTRICAL) is not port("p", GENERIC)
    assert all(b.dim == 1 and b.scalar for b in g.bonds)
    assert ELECTRICAL.scalar and not THERMOFLUID.scalar and THERMOFLUID.dim == 2
    f = BondGraph("fluid")
    f.add(GasVolume("a", ("out",), V0=1e-6, p0=2e5, T0=293.0), Orifice("o", area=1e-6),
          GasVolume("b", ("in",), V0=1e-6, p0=1e5, T0=293.0))
    bond = f.connect("a.out", "o.a")
    assert bond.dim == 2 and not bond.scalar


@pytest.mark.parametrize("graph", [ladder(5), *[random_graph(s) for s in range(12)]], ids=lambda g: g.name)
def test_batch_dependency_patterns_equal_the_jacobian_sparsity(graph):
    """Batches give their definitions' dependencies from row 0's pattern; the edges must be
    exactly those of the full Jacobian sparsity."""
    from pbc_bond import assign_causality
    from pbc_bond.equations.collect import Collector
    from pbc_bond.equations.ordering import dependency_edges as _dependency_edges
    from pbc_bond.equations.variables import cat as _cat

    b = Collector(graph, assign_causality(graph))
    b.run_laws(batch=True)
    def_var = np.array([i for idx in b.def_idx for i in idx], dtype=np.int64)
    vdef = _cat(b.def_expr)
    known = _dependency_edges(b.vars, def_var, vdef, list(zip(b.def_idx, b.def_expr, b.def_deps)))
    full = _dependency_edges(b.vars, def_var, vdef)
    assert sorted(zip(*map(list, known))) == sorted(zip(*map(list, full)))
    if graph.name.startswith("ladder"):
        assert any(d is not None and len(d[0]) for d in b.def_deps)  # the fast path was taken
