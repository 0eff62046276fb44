"""Analogues: an RLC in the mechanical and pneumatic domains responds identically; the round
trip returns the same graph; multibond elements are refused by name."""
import numpy as np
import pytest

from pbc_bond import BondGraphError, simulate
from pbc_bond.analogue import analogue
from pbc_bond.components.electrical import Capacitor, Circuit, Inductor, Resistor, VoltageSource
from pbc_bond.domains import ELECTRICAL, TRANSLATION, VOLUME_FLOW


def _rlc():
    c = Circuit("rlc")
    c.add(VoltageSource("V", 1.0), "a", "0")
    c.add(Resistor("R", 0.5), "a", "b")
    c.add(Inductor("L", 1.0), "b", "c")
    c.add(Capacitor("C", 1.0), "c", "0")
    return c


@pytest.mark.parametrize("domain", [TRANSLATION, VOLUME_FLOW], ids=["mechanical", "pneumatic"])
def test_linear_analogue_responds_identically(domain):
    g = _rlc()
    a = analogue(g, domain)
    assert all(p.domain is domain for el in a.elements.values() for p in el.port_list())
    r1 = simulate(g, 20.0, n_out=201, rtol=1e-10, atol=1e-12)
    r2 = simulate(a, 20.0, n_out=201, rtol=1e-10, atol=1e-12)
    assert np.allclose(r1["C.q"], r2["C.q"], rtol=0, atol=1e-12)
    assert np.allclose(r1["L.p"], r2["L.p"], rtol=0, atol=1e-12)


def test_round_trip_returns_the_same_graph():
    g = _rlc()
    back = analogue(analogue(g, VOLUME_FLOW), ELECTRICAL)
    sig = lambda h: (sorted((e.name, e.kind, tuple((p.name, p.domain.name) for p in e.port_list()),
                             tuple(sorted(e.values.items()))) for e in h.elements.values()),
                     [(b.name, str(b.tail), str(b.head)) for b in h.bonds])
    assert sig(back) == sig(g)


def test_multibond_elements_are_refused_by_name():
    from pbc_bond.models import pbc_lossless as pl
    with pytest.raises(BondGraphError, match="cell.V1"):
        analogue(pl.build(), ELECTRICAL)
