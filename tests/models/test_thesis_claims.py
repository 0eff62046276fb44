"""The thesis's own claims, checked with our prototype model (Chapter III.C / IV).

* "removing the effects of viscous damping would nearly double the amount of energy
  reclaimed": we read "nearly double" as a ratio between 1.5 and 2.5 and check it in the
  recommended range of L2 (66-104 mm), at 80 psig;
* the alternative inertia, a cylindrical slug in the same tube: it must run, close its ledger
  and reclaim energy; its number is reported beside the ball's (docs/reproduction.md).
"""
import pytest

from pbc_bond.models import pbc_prototype as pp
from pbc_bond.units import psig_to_pa


@pytest.mark.parametrize("L2", [0.06604, 0.09144, 0.10414])
def test_removing_damping_nearly_doubles_the_reclaimed_energy(L2):
    damped = pp.run_event(psig_to_pa(80), L2, 0.26)
    free = pp.run_event(psig_to_pa(80), L2, 0.0)
    ratio = free.E_reclaimed / damped.E_reclaimed
    assert 1.5 < ratio < 2.5, ratio


def test_slug_alternative_reclaims_energy_and_closes_its_ledger():
    slug = pp.PrototypeOptions(body="slug")
    ev = pp.run_event(psig_to_pa(80), 0.09144, 0.26, options=slug)
    ball = pp.run_event(psig_to_pa(80), 0.09144, 0.26)
    assert ev.ledger.relative_closure < 1e-6
    assert ev.E_reclaimed > 0
    assert ev.E_reclaimed != pytest.approx(ball.E_reclaimed, rel=1e-3)  # a different body, a different result
    m = pp.build(slug).meta["m_ball"]
    assert m == pytest.approx(2.7e-6 * 1e9 * 3.14159265 / 4 * 0.01905**2 * 0.0381, rel=1e-6)


def test_slug_covers_the_vent_while_it_passes():
    """Both vent paths are closed while the slug's side covers the slot (a ball's equator
    hands the slot from V2 to V1 instead)."""
    import numpy as np
    ev = pp.run_event(psig_to_pa(80), 0.09144, 0.26, options=pp.PrototypeOptions(body="slug"))
    r = ev.result
    L1, L_s, h = 0.559, 0.0381, 0.003175
    z = r["cell.ball.z"]
    both = (z < L1 - 0.001) & (z + L_s > L1 + h + 0.001)  # bottom face below the slot, top face above
    assert np.any(both)
    assert np.max(r["cell.vent1.area"][both]) < 1e-12 and np.max(r["cell.vent2.area"][both]) < 1e-12
