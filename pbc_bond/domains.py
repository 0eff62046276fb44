"""Energy domains: what a bond carries as effort and flow, its power, and the units of both.

A one-dimensional domain also names the units of the integrals (momentum ``p = int e dt``,
displacement ``q = int f dt``) and of the three linear laws' parameters (resistance ``e/f``,
capacitance ``q/e``, inertance ``p/f``): an element's parameter declared in one of these
quantities (``Parameter("r", 1.0, "{resistance}")``) takes its unit from the domain of its port
(:meth:`Domain.unit`, :meth:`pbc_bond.element.Element.resolve_unit`).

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
    named_units : tuple of (quantity, unit)
        The units of :data:`QUANTITIES` by name where they read better than the quotients
        (``("resistance", "ohm")``); the others follow from effort and flow (``"V s"``, ``"V/A"``).
    """

    name: str
    efforts: tuple[str, ...]
    flows: tuple[str, ...]
    effort_units: tuple[str, ...]
    flow_units: tuple[str, ...]
    power: Callable[[cs.SX, cs.SX], cs.SX]
    named_units: tuple[tuple[str, str], ...] = ()
    #: the bond's dimension (number of effort components); set from ``efforts``
    dim: int = field(init=False, repr=False, compare=False)
    #: one effort, one flow and power ``e * f`` (the engine's vectorised fast path)
    scalar: bool = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "dim", len(self.efforts))
        object.__setattr__(self, "scalar", len(self.efforts) == 1 and self.power is _product)

    def __repr__(self) -> str:  # pragma: no cover - cosmetic
        return f"Domain({self.name})"

    def unit(self, quantity: str) -> str:
        """The SI unit of ``quantity`` (one of :data:`QUANTITIES`) in this domain.

        Raises
        ------
        ValueError
            An unknown quantity, or a multibond domain (its components have different units).
        """
        if quantity not in QUANTITIES:
            raise ValueError(f"unknown quantity {quantity!r}; quantities of a domain: {', '.join(QUANTITIES)}")
        if self.dim != 1:
            raise ValueError(f"domain '{self.name}' is a multibond: its {quantity} has one unit per component")
        named = dict(self.named_units)
        if quantity in named:
            return named[quantity]
        e, f = self.effort_units[0], self.flow_units[0]
        rules = {"effort": lambda: e, "flow": lambda: f, "momentum": lambda: _product_unit(e, "s"),
                 "displacement": lambda: _product_unit(f, "s"), "resistance": lambda: quotient(e, f),
                 "conductance": lambda: quotient(f, e),
                 "capacitance": lambda: quotient(self.unit("displacement"), e),
                 "inertance": lambda: quotient(self.unit("momentum"), f)}
        return rules[quantity]()


#: the quantities every one-dimensional domain has a unit for
QUANTITIES = ("effort", "flow", "momentum", "displacement", "resistance", "conductance", "capacitance",
              "inertance")


def _product_unit(a: str, b: str) -> str:
    if a == "1":
        return b
    return f"{a} {b}" if "/" not in a else f"({a}) {b}"


def quotient(a: str, b: str) -> str:
    """``a/b`` as a unit string (``"1"`` when equal; parentheses where the grammar needs them)."""
    if a == b:
        return "1"
    if b == "1":
        return a
    wrap = lambda u: f"({u})" if any(c in u for c in " /") else u
    return f"{wrap(a) if '/' in a else a}/{wrap(b)}"


def _dot(e: cs.SX, f: cs.SX) -> cs.SX:
    return cs.dot(e, f)


def _product(e: cs.SX, f: cs.SX) -> cs.SX:
    """Power of a one-dimensional bond (``e * f``: one casadi call, where ``dot`` takes several)."""
    return e * f


GENERIC = Domain("generic", ("e",), ("f",), ("1",), ("1",), _product)  # momentum, displacement, C, I in s
ELECTRICAL = Domain("electrical", ("voltage",), ("current",), ("V",), ("A",), _product,
                    (("momentum", "Wb"), ("displacement", "C"), ("resistance", "ohm"), ("conductance", "S"),
                     ("capacitance", "F"), ("inertance", "H")))
TRANSLATION = Domain("mechanical_translation", ("force",), ("velocity",), ("N",), ("m/s",), _product,
                     (("momentum", "N s"), ("displacement", "m"), ("resistance", "N s/m"),
                      ("conductance", "m/(N s)"), ("capacitance", "m/N"), ("inertance", "kg")))
ROTATION = Domain("mechanical_rotation", ("torque",), ("angular_velocity",), ("N m",), ("rad/s",), _product,
                  (("momentum", "N m s"), ("displacement", "rad"), ("resistance", "N m s/rad"),
                   ("conductance", "rad/(N m s)"), ("capacitance", "rad/(N m)"), ("inertance", "kg m^2")))
VOLUME_FLOW = Domain("volume_flow", ("pressure",), ("volume_flow",), ("Pa",), ("m^3/s",), _product,
                     (("momentum", "Pa s"), ("displacement", "m^3"), ("resistance", "Pa s/m^3"),
                      ("conductance", "m^3/(Pa s)"), ("capacitance", "m^3/Pa"), ("inertance", "kg/m^4")))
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
