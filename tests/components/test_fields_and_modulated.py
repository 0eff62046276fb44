"""Multiport fields (I-field, R-field) and the modulated two-ports (MTF, MGY) against
equivalent plain graphs and closed forms."""
import casadi as cs
import numpy as np
import pytest

from pbc_bond import BondGraph, simulate
from pbc_bond.components.generic import MGY, MTF, C, I, IField, One, R, RField, Se, Zero
from pbc_bond.domains import ELECTRICAL


def _two_loops(inertia):
    """Two sources, each driving its own R-L loop; ``inertia(g)`` adds the inductances."""
    g = BondGraph("loops")
    g.add(Se("V1", ELECTRICAL, e=1.0), Se("V2", ELECTRICAL, e=-0.5), R("R1", ELECTRICAL, r=2.0),
          R("R2", ELECTRICAL, r=3.0), One("j1", ELECTRICAL), One("j2", ELECTRICAL))
    g.connect("V1", "j1"); g.connect("j1", "R1"); g.connect("V2", "j2"); g.connect("j2", "R2")
    inertia(g)
    return g


def test_uncoupled_i_field_equals_two_inductors():
    def field(g):
        g.add(IField("L", [("a", ELECTRICAL), ("b", ELECTRICAL)],
                     lambda p, par: p[0] ** 2 / (2 * 0.5) + p[1] ** 2 / (2 * 0.2), [0.0, 0.0]))
        g.connect("j1", "L.a"); g.connect("j2", "L.b")

    def plain(g):
        g.add(I("La", ELECTRICAL, m=0.5), I("Lb", ELECTRICAL, m=0.2))
        g.connect("j1", "La"); g.connect("j2", "Lb")

    r1 = simulate(_two_loops(field), 2.0, n_out=201, rtol=1e-11, atol=1e-13)
    r2 = simulate(_two_loops(plain), 2.0, n_out=201, rtol=1e-11, atol=1e-13)
    assert np.max(np.abs(r1["L.p_a"] - r2["La.p"])) < 1e-10
    assert np.max(np.abs(r1["L.p_b"] - r2["Lb.p"])) < 1e-10


def test_coupled_i_field_is_a_mutual_inductance():
    """Flux linkages lambda = L i with a mutual term, energy lambda^T L^-1 lambda / 2: the loop
    currents follow L di/dt = V - R i, i(t) = (1 - exp(-L^-1 R t)) R^-1 V."""
    from scipy.linalg import expm
    Lm = np.array([[0.5, 0.2], [0.2, 0.4]])
    Linv = np.linalg.inv(Lm)
    Rm, V = np.diag([2.0, 3.0]), np.array([1.0, -0.5])

    def field(g):
        g.add(IField("L", [("a", ELECTRICAL), ("b", ELECTRICAL)],
                     lambda p, par: 0.5 * cs.mtimes([p.T, cs.DM(Linv), p]), [0.0, 0.0]))
        g.connect("j1", "L.a"); g.connect("j2", "L.b")

    r = simulate(_two_loops(field), 2.0, n_out=41, rtol=1e-11, atol=1e-13)
    i = Linv @ np.vstack([r["L.p_a"], r["L.p_b"]])
    exact = np.column_stack([(np.eye(2) - expm(-Linv @ Rm * t)) @ np.linalg.solve(Rm, V) for t in r.t])
    assert np.max(np.abs(i - exact)) < 1e-8
    assert np.min(i[1]) < -1e-3 and np.max(np.abs(i[1] - exact[1])) < 1e-8  # the coupled loop too
    assert r.ledger().relative_closure < 1e-6


def test_r_field_equals_its_resistor_network():
    """A 2-port conductance matrix G (reciprocal) in admittance form against a pi network."""
    G = np.array([[1.5, -0.5], [-0.5, 1.0]])

    def build(with_field):
        g = BondGraph("rfield")
        g.add(Se("V1", ELECTRICAL, e=2.0), Se("V2", ELECTRICAL, e=1.0), R("Rs1", ELECTRICAL, r=0.3),
              R("Rs2", ELECTRICAL, r=0.7), C("C1", ELECTRICAL, c=0.1), C("C2", ELECTRICAL, c=0.2),
              One("s1", ELECTRICAL), One("s2", ELECTRICAL), Zero("n1", ELECTRICAL), Zero("n2", ELECTRICAL))
        g.connect("V1", "s1"); g.connect("s1", "Rs1"); g.connect("s1", "n1"); g.connect("n1", "C1")
        g.connect("V2", "s2"); g.connect("s2", "Rs2"); g.connect("s2", "n2"); g.connect("n2", "C2")
        if with_field:
            g.add(RField("G", [("a", ELECTRICAL), ("b", ELECTRICAL)], lambda e, par: cs.mtimes(cs.DM(G), e)))
            g.connect("n1", "G.a"); g.connect("n2", "G.b")
        else:  # pi network: shunts G11+G12, G22+G12 and a series 1/(-G12)
            g.add(R("Ga", ELECTRICAL, r=1 / (G[0, 0] + G[0, 1])), R("Gb", ELECTRICAL, r=1 / (G[1, 1] + G[0, 1])),
                  R("Gab", ELECTRICAL, r=-1 / G[0, 1]), One("sab", ELECTRICAL))
            g.connect("n1", "Ga"); g.connect("n2", "Gb")
            g.connect("n1", "sab"); g.connect("sab", "Gab"); g.connect("sab", "n2")
        return g

    r1 = simulate(build(True), 3.0, n_out=101, rtol=1e-11, atol=1e-13)
    r2 = simulate(build(False), 3.0, n_out=101, rtol=1e-11, atol=1e-13)
    assert np.max(np.abs(r1["C1.q"] - r2["C1.q"])) < 1e-10
    assert np.max(np.abs(r1["C2.q"] - r2["C2.q"])) < 1e-10
    assert r1.ledger().relative_closure < 1e-6


def test_modulated_transformer_and_gyrator_follow_their_modulus():
    """MTF e1 = m(t) e2 and MGY e1 = r(t) f2 with time-varying moduli: the port relations hold at
    every output time, and power passes through unchanged (the ledger closes)."""
    g = BondGraph("mod")
    g.add(Se("V", ELECTRICAL, e=1.0), One("j", ELECTRICAL), R("Rin", ELECTRICAL, r=0.5),
          MTF("T", lambda v: 1.0 + 0.5 * cs.sin(3 * v("t")), ELECTRICAL),
          MGY("G", lambda v: 2.0 + v("t"), ELECTRICAL), One("k", ELECTRICAL), C("Cl", ELECTRICAL, c=0.3),
          R("Rl", ELECTRICAL, r=2.0))
    g.connect("V", "j"); g.connect("j", "Rin"); g.connect("j", "T.p1"); g.connect("T.p2", "G.p1")
    g.connect("G.p2", "k"); g.connect("k", "Cl"); g.connect("k", "Rl")
    r = simulate(g, 2.0, n_out=101, rtol=1e-11, atol=1e-13)
    m = 1.0 + 0.5 * np.sin(3 * r.t)
    rg = 2.0 + r.t
    e1, e2 = r.effort("T", "p1"), r.effort("T", "p2")
    assert np.max(np.abs(e1 - m * e2)) < 1e-9
    # gyrator, power-in convention: e1 = -r f2_in, e2 = r f1_in
    assert np.max(np.abs(r.effort("G", "p1") + rg * r.flow("G", "p2"))) < 1e-9
    assert np.max(np.abs(r.effort("G", "p2") - rg * r.flow("G", "p1"))) < 1e-9
    assert r.ledger().relative_closure < 1e-6
