"""Energy domains: what a bond carries as effort and flow, and what its power is.

A domain with more than one effort/flow component is a multibond.  The thermofluid
domain is a *pseudo* bond graph (convection bond graph): effort (p, T), flow (m_dot, H_dot);
its energy flow is the enthalpy flow H_dot, not a product of effort and flow.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import casadi as cs


@dataclass(frozen=True)
class Domain:
    """An energy domain.

    Attributes
    ----------
    name : str
        Identifier used in error messages (``"electrical"``...).
    efforts, flows : tuple of str
        Names of effort and flow components (same length: the bond's dimension).
    effort_units, flow_units : tuple of str
        SI units of each component.
    power : callable
        ``power(e, f) -> SX`` energy flow along the bond (W).
    """

    name: str
    efforts: tuple[str, ...]
    flows: tuple[str, ...]
    effort_units: tuple[str, ...]
    flow_units: tuple[str, ...]
    power: Callable[[cs.SX, cs.SX], cs.SX]
    #: the bond's dimension (number of effort components); set from ``efforts``
    dim: int = field(init=False, repr=False, compare=False)
    #: one effort, one flow and power ``e * f`` (the engine's vectorised fast path)
    scalar: bool = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "dim", len(self.efforts))
        object.__setattr__(self, "scalar", len(self.efforts) == 1 and self.power is _product)

    def __repr__(self) -> str:  # pragma: no cover - cosmetic
        return f"Domain({self.name})"


def _dot(e: cs.SX, f: cs.SX) -> cs.SX:
    return cs.dot(e, f)


def _product(e: cs.SX, f: cs.SX) -> cs.SX:
    """Power of a one-dimensional bond (``e * f``: one casadi call, where ``dot`` takes several)."""
    return e * f


GENERIC = Domain("generic", ("e",), ("f",), ("1",), ("1",), _product)
ELECTRICAL = Domain("electrical", ("voltage",), ("current",), ("V",), ("A",), _product)
TRANSLATION = Domain("mechanical_translation", ("force",), ("velocity",), ("N",), ("m/s",), _product)
ROTATION = Domain("mechanical_rotation", ("torque",), ("angular_velocity",), ("N m",), ("rad/s",), _product)
VOLUME_FLOW = Domain("volume_flow", ("pressure",), ("volume_flow",), ("Pa",), ("m^3/s",), _product)
THERMOFLUID = Domain(
    "thermofluid",
    ("pressure", "temperature"),
    ("mass_flow", "enthalpy_flow"),
    ("Pa", "K"),
    ("kg/s", "W"),
    lambda e, f: f[1],
)

ALL_DOMAINS = {d.name: d for d in (GENERIC, ELECTRICAL, TRANSLATION, ROTATION, VOLUME_FLOW, THERMOFLUID)}


def compatible(a: Domain, b: Domain) -> bool:
    """Two ports may be bonded if their domains are equal, or one is generic with the same dimension."""
    if a == b:
        return True
    return (a is GENERIC and b.dim == 1) or (b is GENERIC and a.dim == 1)
