"""Hybrid simulation with events, the energy ledger on random graphs, compound components."""
import numpy as np
import pytest

from pbc_bond import BondGraph, simulate
from pbc_bond.components.generic import C, I, One, R, Se, Sf, Zero
from pbc_bond.components.mechanical import Mass
from pbc_bond.domains import ELECTRICAL


def test_bouncing_ball_on_an_event_floor():
    h, e, g0 = 1.0, 0.8, 9.81
    g = BondGraph("ball")
    g.add(Mass("ball", event_floor=True, m=0.1, g=g0, z0=h, restitution=e), One("j"), R("air", r=0.0))
    g.connect("j", "ball"); g.connect("j", "air")
    res = simulate(g, 2.5, n_out=251, rtol=1e-11, atol=1e-11)
    v1 = np.sqrt(2 * g0 * h)
    t_hits = [np.sqrt(2 * h / g0)]
    for k in range(1, 4):
        t_hits.append(t_hits[-1] + 2 * e**k * v1 / g0)
    got = [ev["t"] for ev in res.event_log][:4]
    assert np.allclose(got, t_hits, rtol=1e-8)
    # kinetic energy removed at the first impact: (1 - e^2) m g h
    assert res.event_log[0]["energy_removed"] == pytest.approx((1 - e**2) * 0.1 * g0 * h, rel=1e-7)
    # position between the first and second impact is the analytic parabola
    t = res.t
    sel = (t > t_hits[0]) & (t < t_hits[1])
    z_exact = e * v1 * (t[sel] - t_hits[0]) - g0 / 2 * (t[sel] - t_hits[0]) ** 2
    assert np.max(np.abs(res["ball.z"][sel] - z_exact)) < 1e-7
    assert res.ledger().relative_closure < 1e-6


def random_graph(seed: int) -> BondGraph:
    """A random valid electrical network: a tree of 0/1-junctions with R, C, I leaves and sources."""
    rng = np.random.default_rng(seed)
    g = BondGraph(f"rand{seed}")
    g.add(Se("V", ELECTRICAL, e=float(rng.uniform(0.5, 5))), One("j0", ELECTRICAL))
    g.connect("V", "j0")
    junctions = ["j0"]
    n = int(rng.integers(4, 12))
    for k in range(n):
        parent = junctions[int(rng.integers(len(junctions)))]
        kind = rng.choice(["R", "C", "I", "J"])
        name = f"{kind}{k}"
        if kind == "J":
            jt = Zero if g.elements[parent].kind == "1" else One
            g.add(jt(name, ELECTRICAL))
            g.connect(parent, name)
            junctions.append(name)
            # every junction gets a resistor so no junction is left dangling
            g.add(R(f"Rj{k}", ELECTRICAL, r=float(rng.uniform(0.5, 5))))
            g.connect(name, f"Rj{k}")
        elif kind == "R":
            g.add(R(name, ELECTRICAL, r=float(rng.uniform(0.2, 5))))
            g.connect(parent, name)
        elif kind == "C":
            g.add(C(name, ELECTRICAL, c=float(rng.uniform(0.2, 2)), q0=float(rng.uniform(-1, 1))))
            g.connect(parent, name)
        else:
            g.add(I(name, ELECTRICAL, m=float(rng.uniform(0.2, 2)), p0=float(rng.uniform(-1, 1))))
            g.connect(parent, name)
    return g


@pytest.mark.parametrize("seed", range(12))
def test_random_graphs_conserve_power_and_close_the_ledger(seed):
    g = random_graph(seed)
    res = simulate(g, 3.0, n_out=61, rtol=1e-11, atol=1e-11)
    led = res.ledger()
    assert led.relative_closure <= 1e-6
    powers = [np.max(np.abs(res[f"{n}.P_in"])) for n in g.elements]
    assert led.junction_power <= 1e-8 * max(powers)


def rc_stage(name: str, r: float, c: float) -> BondGraph:
    s = BondGraph(name)
    s.add(One("j", ELECTRICAL), R("R", ELECTRICAL, r=r), Zero("n", ELECTRICAL), C("C", ELECTRICAL, c=c))
    s.connect("j", "R"); s.connect("j", "n"); s.connect("n", "C")
    s.expose(("j", s.elements["j"].grow_port()), "in")
    s.expose(("n", s.elements["n"].grow_port()), "out")
    return s


def test_compound_components_flatten_with_a_prefix():
    g = BondGraph("two stages")
    g.add(Se("V", ELECTRICAL, e=1.0), rc_stage("s1", 1.0, 1.0), rc_stage("s2", 1.0, 1.0), R("load", ELECTRICAL, r=1e9))
    g.connect("V", "s1.in"); g.connect("s1.out", "s2.in"); g.connect("s2.out", "load")
    assert "s2.C" in g.elements and "s1.R" in g.elements
    res = simulate(g, 20.0, n_out=41)
    assert res["s2.C.q"][-1] == pytest.approx(1.0, rel=1e-3)  # nearly charged after 20 s
    # the same flat graph written by hand
    h = BondGraph("flat")
    h.add(Se("V", ELECTRICAL, e=1.0), One("j1"), R("R1", r=1.0), Zero("n1"), C("C1", c=1.0),
          One("j2"), R("R2", r=1.0), Zero("n2"), C("C2", c=1.0), R("load", r=1e9))
    h.connect("V", "j1"); h.connect("j1", "R1"); h.connect("j1", "n1"); h.connect("n1", "C1")
    h.connect("n1", "j2"); h.connect("j2", "R2"); h.connect("j2", "n2"); h.connect("n2", "C2"); h.connect("n2", "load")
    ref = simulate(h, 20.0, n_out=41)
    assert np.max(np.abs(res["s2.C.q"] - ref["C2.q"])) < 1e-8


def test_c_field_two_port_matches_two_coupled_capacitors():
    """A 2-port C-field with H = q1^2/2c + q2^2/2c + q1 q2/k behaves as its gradient says."""
    from pbc_bond.components.generic import CField
    from pbc_bond.domains import GENERIC
    c, kc = 1.0, 4.0
    H = lambda q, p: q[0] ** 2 / (2 * c) + q[1] ** 2 / (2 * c) + q[0] * q[1] / kc
    g = BondGraph("field")
    g.add(CField("F", [("a", GENERIC), ("b", GENERIC)], H, x0=[1.0, 0.0]), R("Ra", r=1.0), R("Rb", r=2.0))
    g.connect("F.a", "Ra"); g.connect("F.b", "Rb")
    res = simulate(g, 3.0, n_out=61, rtol=1e-11, atol=1e-11)
    from scipy.linalg import expm
    K = np.array([[1 / c, 1 / kc], [1 / kc, 1 / c]])
    A = -np.diag([1 / 1.0, 1 / 2.0]) @ K  # q' = -e/R, e = K q
    exact = np.array([expm(A * t) @ [1.0, 0.0] for t in res.t])
    assert np.max(np.abs(res["F.q_a"] - exact[:, 0])) < 1e-7
    assert res.ledger().relative_closure < 1e-6
