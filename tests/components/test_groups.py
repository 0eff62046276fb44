"""Parameter groups of the compounds: defaults are the prototype's, bounds are enforced, and the
cell built from the groups is the cell built from explicit values."""
import math

import numpy as np
import pytest

from pbc_bond import ParameterError, simulate
from pbc_bond.components.compounds import ball_tube_cell
from pbc_bond.components.groups import Ambient, Ball, GasProperties, Leak, Stops, TubeGeometry
from pbc_bond.models import pbc_prototype as pp

FILE_NAMES = {  # group field -> entry of models/parameters/pbc_prototype.toml
    (TubeGeometry, "D"): "D", (TubeGeometry, "L1"): "L1", (TubeGeometry, "L2"): "L2",
    (TubeGeometry, "h_vent"): "h_vent", (TubeGeometry, "A_vent"): "A_vent",
    (TubeGeometry, "V_dead_top"): "V_dead_top", (TubeGeometry, "V_dead_bot"): "V_dead_bot",
    (Ball, "rho"): "rho_steel", (Ball, "b"): "b", (Ball, "g"): "g",
    (Stops, "k"): "k_ball_stop", (Stops, "e_floor"): "e_floor", (Stops, "e_ceiling"): "e_ceiling",
    (GasProperties, "gamma"): "gamma", (GasProperties, "R"): "R_air", (GasProperties, "cp"): "cp_air",
    (Ambient, "p_atm"): "P_atm", (Ambient, "T0"): "T_room", (Leak, "A_leak"): "A_leak", (Leak, "cd"): "c_d",
}


@pytest.mark.parametrize("group,name", list(FILE_NAMES), ids=lambda x: getattr(x, "__name__", x))
def test_group_defaults_are_the_prototype_parameter_file(group, name):
    entry = pp.parameters()[FILE_NAMES[(group, name)]]
    assert getattr(group(), name) == pytest.approx(entry.value, rel=1e-12)


@pytest.mark.parametrize("make,culprit", [
    (lambda: TubeGeometry(D=0.0), "TubeGeometry.D"), (lambda: TubeGeometry(L2=-0.01), "TubeGeometry.L2"),
    (lambda: Ball(b=-0.1), "Ball.b"), (lambda: Stops(e_floor=1.5), "Stops.e_floor"),
    (lambda: GasProperties(gamma=1.0), "GasProperties.gamma"), (lambda: Ambient(T0=0.0), "Ambient.T0"),
    (lambda: Leak(A_leak=float("nan")), "Leak.A_leak"),
])
def test_out_of_range_group_values_are_refused_by_name(make, culprit):
    with pytest.raises(ParameterError, match=culprit.replace(".", r"\.")):
        make()


def test_unknown_explicit_argument_names_the_cell():
    with pytest.raises(ParameterError, match=r"ball_tube_cell 'cell'.*\['Dd'\]"):
        ball_tube_cell("cell", Dd=0.02)


def test_default_cell_equals_the_cell_from_explicit_prototype_values():
    """ball_tube_cell('cell') with the groups' defaults and the same cell from explicit numbers
    (the derivation written out here independently) give the same ball trajectory."""
    from pbc_bond import BondGraph
    from pbc_bond.components.mechanical import restitution_damping
    from pbc_bond.components.pneumatic import Orifice, PressureSource
    D, L1, L2, h = 19.05e-3, 559e-3, 91.44e-3, 3.175e-3
    A, Vb = math.pi * D**2 / 4, math.pi / 6 * D**3
    m = 7.9e3 * Vb
    Lt = L1 + L2 + h
    explicit = dict(D=D, m_ball=m, b=0.26, g_acc=9.80665, L1=L1, h_vent=h, A_vent=140.467e-6, z_ceiling=Lt - D,
                    V1_0=106.88e-9 + Vb / 4, V2_0=A * Lt + 1224.96e-9 - Vb - Vb / 4, p_atm=101.325e3, T0=293.0,
                    A_leak=1.584e-6, cd=0.8, k_stop=2e6, c_floor=restitution_damping(0.5, 2e6, m),
                    c_ceiling=restitution_damping(0.5, 2e6, m))

    gas = {"gamma": 1.4, "R": 287.0, "cp": 1012.0}

    def run(cell):
        g = BondGraph("t").add(cell, PressureSource("src", p=500e3, T=293.0), PressureSource("top", p=101.325e3, T=293.0),
                               Orifice("inlet", area=6e-6, **gas), Orifice("outlet", area=1e-6, **gas))
        g.connect("src", "inlet.a")
        g.connect("inlet.b", "cell.inlet")
        g.connect("cell.outlet", "outlet.a")
        g.connect("outlet.b", "top")
        return simulate(g, 0.05, n_out=51, rtol=1e-8, atol=1e-10)["cell.ball.z"]

    z_groups = run(ball_tube_cell("cell", face=False))
    z_explicit = run(ball_tube_cell("cell", face=False, gas=gas, **explicit))
    assert np.max(z_groups) > 0.01  # the ball moved
    np.testing.assert_allclose(z_groups, z_explicit, rtol=1e-6, atol=1e-9)  # rounding, amplified by rtol 1e-8


def test_groups_change_only_what_differs():
    longer = TubeGeometry(L2=0.12)
    assert longer.D == TubeGeometry().D and longer.z_ceiling > TubeGeometry().z_ceiling
    assert Ball().but(b=0.1).rho == Ball().rho
    assert {d["name"] for d in TubeGeometry.describe()} >= {"D", "L1", "L2", "A_vent"}
