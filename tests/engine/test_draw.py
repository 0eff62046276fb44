"""draw(): every bond drawn with its half-arrow end at the head, causal strokes where SCAP puts them."""
import shutil

import numpy as np
import pytest

from pbc_bond import BondConnectionError, BondGraph, assign_causality, draw
from pbc_bond.cli import main
from pbc_bond.components.generic import C, I, One, R, Se, Zero
from pbc_bond.draw import element_label


def rlc():
    g = BondGraph("rlc")
    g.add(Se("V", e=1.0), R("R", r=2.0), I("L", m=1e-3), C("C", c=1e-6), One("j"), Zero("n"), R("Rp", r=5.0))
    g.connect("V", "j"); g.connect("j", "R"); g.connect("j", "L"); g.connect("j", "n")
    g.connect("n", "C"); g.connect("n", "Rp")
    return g


@pytest.mark.parametrize("layout", ["networkx"] + (["graphviz"] if shutil.which("dot") else []))
def test_strokes_sit_at_the_end_receiving_effort(layout):
    g = rlc()
    caus = assign_causality(g)
    d = draw(g, layout=layout)
    assert set(d.bonds) == {b.name for b in g.bonds} == set(d.strokes)
    for b in g.bonds:
        tail_end, head_end = (np.array(p) for p in d.bonds[b.name])
        # the drawn line runs from the tail element towards the head element
        assert np.linalg.norm(tail_end - d.positions[b.tail.element]) < np.linalg.norm(
            tail_end - d.positions[b.head.element])
        at = head_end if caus.stroke_end(b) == b.head else tail_end
        assert np.allclose(d.strokes[b.name], at)
    # integral causality: the C receives flow, so its bond's stroke is at the junction end,
    # the I receives effort, so its stroke is at the I
    bc = next(b for b in g.bonds if b.head.element == "C")
    bl = next(b for b in g.bonds if b.head.element == "L")
    assert np.allclose(d.strokes[bc.name], d.bonds[bc.name][0])
    assert np.allclose(d.strokes[bl.name], d.bonds[bl.name][1])


def test_labels_carry_kind_name_and_parameters():
    g = rlc()
    assert element_label(g, "C") == "C:C\nc=1.00e-06\nq0=0"
    assert element_label(g, "C", params=1) == "C:C\nc=1.00e-06"
    assert element_label(g, "n") == "0"
    assert element_label(g, "L", params=0) == "I:L"


def test_incomplete_graph_draws_without_causality_but_not_with_it():
    g = BondGraph("open")
    g.add(Se("V", e=1.0), One("j"), R("R"))
    g.connect("V", "j")
    d = draw(g, causal=False, layout="networkx")
    assert d.strokes == {} and len(d.bonds) == 1
    with pytest.raises(BondConnectionError, match="R.p"):
        draw(g)


def test_unknown_layout_is_refused():
    with pytest.raises(ValueError, match="layout"):
        draw(rlc(), layout="circo")


def test_cli_draws_the_prototype(tmp_path, capsys):
    out = tmp_path / "pbc.png"
    assert main(["draw", "pbc_prototype", "--out", str(out)]) == 0
    assert out.stat().st_size > 20_000
    assert "30 bonds" in capsys.readouterr().out
