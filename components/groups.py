"""Parameter groups of the compound components: small frozen dataclasses with units, bounds and
defaults, so that ``ball_tube_cell("cell")`` builds the Chapter III prototype's cell and a user
changes only what differs (``ball_tube_cell("cell", tube=TubeGeometry(L2=0.12))``).

Every field is SI and declares its unit, allowed range and source (:func:`quantity`); values
that are floats are checked when a group is made, casadi expressions (graph parameters) are
checked by the graph at simulation time.  The defaults are the prototype's (thesis Table 3-2
and Appendix B), the same numbers as ``models/parameters/pbc_prototype.toml`` (a test holds the
two together).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any

from pbc_bond.errors import ParameterError

from .mechanical import restitution_damping


def quantity(default: float, unit: str, bounds: tuple[float, float] = (0.0, math.inf), doc: str = "",
             source: str = "", open_low: bool = False) -> Any:
    """A dataclass field with its unit, allowed range (closed, or open below) and source."""
    return field(default=default, metadata={"unit": unit, "bounds": bounds, "doc": doc, "source": source,
                                            "open_low": open_low})


class ParameterGroup:
    """Base of the groups: bounds checked on creation, :meth:`describe` lists the fields."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or isinstance(value, bool):
                continue  # a casadi expression: the graph checks its parameters
            lo, hi = f.metadata["bounds"]
            low_bad = value <= lo if f.metadata["open_low"] else value < lo
            if not math.isfinite(value) or low_bad or value > hi:
                left = "(" if f.metadata["open_low"] else "["
                raise ParameterError(f"{type(self).__name__}.{f.name} = {value:g} {f.metadata['unit']} is outside "
                                     f"its allowed range {left}{lo:g}, {hi:g}]: {f.metadata['doc']}")

    @classmethod
    def describe(cls) -> list[dict]:
        """``[{name, default, unit, bounds, doc, source}]`` of the group's fields."""
        return [{"name": f.name, "default": f.default, "unit": f.metadata["unit"], "bounds": f.metadata["bounds"],
                 "doc": f.metadata["doc"], "source": f.metadata["source"]} for f in fields(cls)]

    def but(self, **changes: Any):
        """A copy with some fields changed."""
        return replace(self, **changes)


@dataclass(frozen=True)
class GasProperties(ParameterGroup):
    """The working gas (air, an ideal gas)."""

    gamma: float = quantity(1.4, "1", (1.0, 5 / 3), "heat capacity ratio", "App. B", open_low=True)
    R: float = quantity(287.0, "J/(kg K)", doc="specific gas constant", source="App. B", open_low=True)
    cp: float = quantity(1012.0, "J/(kg K)", doc="specific heat at constant pressure", source="App. B",
                         open_low=True)

    def as_kwargs(self) -> dict:
        """``{"gamma", "R", "cp"}`` as the pneumatic elements take them."""
        return {"gamma": self.gamma, "R": self.R, "cp": self.cp}


@dataclass(frozen=True)
class Ambient(ParameterGroup):
    """The atmosphere the vents open to, and the initial gas temperature."""

    p_atm: float = quantity(101.325e3, "Pa", doc="atmospheric pressure, absolute", source="App. B", open_low=True)
    T0: float = quantity(293.0, "K", doc="room (and initial gas) temperature", source="Table 3-2", open_low=True)


@dataclass(frozen=True)
class TubeGeometry(ParameterGroup):
    """The tube, its vent slot and dead volumes (thesis Fig 3-2, Table 3-2, App. B).

    The derived quantities follow App. B: the ball's lower cap (a quarter of its volume) sits
    below z = 0 in V1's dead volume; V2 is the tube above the ball plus the top dead volume.
    """

    D: float = quantity(19.05e-3, "m", doc="tube and ball diameter", source="Table 3-2", open_low=True)
    L1: float = quantity(559e-3, "m", doc="bottom of tube to vent", source="Table 3-2", open_low=True)
    L2: float = quantity(91.44e-3, "m", doc="vent to top (varied 53.3-142.2 mm)", source="Table 3-2", open_low=True)
    h_vent: float = quantity(3.175e-3, "m", doc="height of the vent slot", source="App. B", open_low=True)
    A_vent: float = quantity(140.467e-6, "m^2", doc="total vent area", source="App. B", open_low=True)
    V_dead_top: float = quantity(1224.96e-9, "m^3", doc="dead volume between ball and O-ring", source="App. B")
    V_dead_bot: float = quantity(106.88e-9, "m^3", doc="dead volume between inlet and ball", source="App. B")

    @property
    def area(self):
        """Bore area ``A = pi D^2 / 4`` (eq 3)."""
        return math.pi * self.D**2 / 4

    @property
    def length(self):
        """Inner length of the tube, ``L1 + L2 + h_vent``."""
        return self.L1 + self.L2 + self.h_vent

    @property
    def V_ball(self):
        return math.pi / 6 * self.D**3

    @property
    def z_ceiling(self):
        """The ball's position at the ceiling (its top touches the tube's top)."""
        return self.length - self.D

    @property
    def V1_0(self):
        """V1 with the ball on the floor: bottom dead volume and the space around the ball's lower cap."""
        return self.V_dead_bot + self.V_ball / 4

    @property
    def V2_0(self):
        """V2 with the ball on the floor: the tube above it and the top dead volume (eq 5)."""
        return self.area * self.length + self.V_dead_top - self.V_ball - self.V_ball / 4


@dataclass(frozen=True)
class Ball(ParameterGroup):
    """The moving body: a steel ball of the tube's diameter, its damping and gravity (eq 1-2)."""

    rho: float = quantity(7.9e3, "kg/m^3", doc="density of the 440C ball", source="App. B", open_low=True)
    b: float = quantity(0.26, "N s/m", (0.0, 10.0), "effective ball damping, tuned in the thesis", "III.C")
    g: float = quantity(9.80665, "m/s^2", (0.0, math.inf), "gravity", "App. B")

    def mass(self, D):
        """``rho pi D^3 / 6``."""
        return self.rho * math.pi / 6 * D**3


@dataclass(frozen=True)
class Stops(ParameterGroup):
    """The floor and ceiling: compliant, damped end stops (not in the thesis: ours)."""

    k: float = quantity(2.0e6, "N/m", doc="end-stop stiffness", source="ours", open_low=True)
    e_floor: float = quantity(0.5, "1", (0.0, 1.0), "ball/floor coefficient of restitution", "ours", open_low=True)
    e_ceiling: float = quantity(0.5, "1", (0.0, 1.0), "ball/ceiling coefficient of restitution", "ours",
                                open_low=True)
    width: float = quantity(1e-5, "m", doc="smoothing width of the contact law", source="ours", open_low=True)

    def damping(self, e, m):
        """Contact damping giving restitution ``e`` to mass ``m`` (:func:`restitution_damping`)."""
        return restitution_damping(e, self.k, m)


@dataclass(frozen=True)
class Leak(ParameterGroup):
    """The annular leak around the ball (eq 19, 24) and the discharge coefficient of the cell's
    geometric areas (eq 9)."""

    A_leak: float = quantity(1.584e-6, "m^2", (0.0, 1e-4), "leak area around the ball (1.6 x 0.99 mm^2)", "App. B")
    cd: float = quantity(0.8, "1", (0.0, 1.0), "discharge coefficient of vent and leak", "Table 3-2",
                         open_low=True)
