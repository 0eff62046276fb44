"""SPICE netlists from bond graphs, run in ngspice, against our own simulation (1 % of range)."""
import numpy as np
import pytest

from pbc_bond import BondGraph, BondGraphError, simulate
from pbc_bond.components.electrical import Capacitor, Circuit, Inductor, Resistor, VoltageSource
from pbc_bond.components.generic import GY, TF, C, I, One, R, Se, Zero
from pbc_bond.components.mechanical import Mass
from pbc_bond.domains import ELECTRICAL
from pbc_bond.spice import netlist, ngspice_available, run_ngspice



def _dev(t, ours, st, theirs):
    return np.max(np.abs(np.interp(t, st, theirs) - ours)) / np.ptp(ours)


def test_ngspice_is_installed():
    assert ngspice_available(), "ngspice missing: .ci/run installs it with apt-get install -y ngspice"


@pytest.mark.parametrize("Rv", [0.5, 2.0, 8.0], ids=["under", "critical", "over"])
def test_series_rlc_matches_ngspice(Rv):
    c = Circuit("rlc")
    c.add(VoltageSource("V", 1.0), "in", "0")
    c.add(Resistor("R", Rv), "in", "m")
    c.add(Inductor("L", 1e-3), "m", "out")
    c.add(Capacitor("C", 1e-3), "out", "0")  # critical at R = 2 sqrt(L/C) = 2
    res = simulate(c, 0.02, n_out=801, rtol=1e-10, atol=1e-12)
    sr = run_ngspice(netlist(c), 0.02, 2e-5)
    assert _dev(res.t, res.effort("C", "p"), sr.t, sr.effort("C", "p")) < 0.01
    assert _dev(res.t, res.flow("L", "p"), sr.t, sr.flow("L", "p")) < 0.01


def test_rc_parallel_branches_match_ngspice():
    c = Circuit("rc2")
    c.add(VoltageSource("V", 5.0), "a", "0")
    c.add(Resistor("R1", 100.0), "a", "b")
    c.add(Capacitor("C1", 1e-5), "b", "0")
    c.add(Resistor("R2", 220.0), "b", "c")
    c.add(Capacitor("C2", 4.7e-6, v0=1.0), "c", "0")
    res = simulate(c, 0.01, n_out=501, rtol=1e-10, atol=1e-12)
    sr = run_ngspice(netlist(c), 0.01, 1e-5)
    for el in ("C1", "C2"):
        assert _dev(res.t, res.effort(el, "p"), sr.t, sr.effort(el, "p")) < 0.01
    assert res.effort("C2", "p")[0] == pytest.approx(1.0)


def test_raw_bond_graph_with_transformer_and_gyrator_matches_ngspice():
    """A graph built from junctions (not the circuit helper): Se-1-R, TF, 0-C, GY, 1-I-R."""
    g = BondGraph("chain")
    g.add(Se("V", ELECTRICAL, e=2.0), One("j1", ELECTRICAL), R("R1", ELECTRICAL, r=10.0),
          TF("tf", ELECTRICAL, m=2.0), Zero("j2", ELECTRICAL), C("C", ELECTRICAL, c=1e-4),
          GY("gy", ELECTRICAL, r=5.0), One("j3", ELECTRICAL), I("L", ELECTRICAL, m=0.05),
          R("R2", ELECTRICAL, r=3.0))
    g.connect("V", "j1"); g.connect("j1", "R1"); g.connect("j1", "tf.p1"); g.connect("tf.p2", "j2")
    g.connect("j2", "C"); g.connect("j2", "gy.p1"); g.connect("gy.p2", "j3")
    g.connect("j3", "L"); g.connect("j3", "R2")
    res = simulate(g, 0.05, n_out=501, rtol=1e-10, atol=1e-12)
    sr = run_ngspice(netlist(g), 0.05, 5e-5)
    assert _dev(res.t, res.effort("C", "p"), sr.t, sr.effort("C", "p")) < 0.01
    assert _dev(res.t, res.flow("L", "p"), sr.t, sr.flow("L", "p")) < 0.01


def test_netlist_names_an_element_without_a_spice_card():
    g = BondGraph("nl")
    g.add(Se("F", e=1.0), Mass("c", m=1.0, g=0.0, event_floor=True))
    g.connect("F", "c")
    with pytest.raises(BondGraphError, match="'c'"):
        netlist(g)


def test_netlist_refuses_unconnected_ports():
    c = Circuit("open")
    c.add(Resistor("R", 1.0))
    with pytest.raises(BondGraphError, match="R.p"):
        netlist(c)
