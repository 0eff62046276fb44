"""The generated DAE and the specification of its energy ledger."""
from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Mapping

import casadi as cs

from ..element import EventSpec


class LedgerRole(str, enum.Enum):
    """What a ledger series is (see :class:`pbc_bond.result.Ledger`)."""

    #: energy delivered by a source (J): a quadrature, read at the last output time
    SUPPLIED = "supplied"
    #: energy absorbed by a dissipator or lost inside a storage (J): a quadrature
    DISSIPATED = "dissipated"
    #: energy stored by a storage (J): an output, its change over the run is booked
    STORED = "stored"
    #: power in of a conserving element (junction, TF, GY) (W): an output, ideally zero
    CONSERVING_POWER = "conserving_power"


@dataclass(frozen=True)
class LedgerSeries:
    """One series of the energy ledger.

    Attributes
    ----------
    name : str
        Its name in a :class:`~pbc_bond.result.Result` (``"R1.dissipated"``).
    element : str
        The element it books.
    role : LedgerRole
    """

    name: str
    element: str
    role: LedgerRole


@dataclass(frozen=True)
class LedgerSpec:
    """Which series of a simulation make its energy ledger, and the energy that state
    resets (impacts) removed, ``{"<element>.event": J}`` (known only after a simulation).

    Attributes
    ----------
    series : tuple of LedgerSeries
    event_losses : mapping
    """

    series: tuple[LedgerSeries, ...]
    event_losses: Mapping[str, float] = field(default_factory=dict)

    def of(self, role: LedgerRole) -> list[LedgerSeries]:
        """The series of one role, in DAE order."""
        return [s for s in self.series if s.role is role]

    def with_event_losses(self, losses: Mapping[str, float]) -> "LedgerSpec":
        """This specification with the event losses of one simulation."""
        return LedgerSpec(self.series, dict(losses))


@dataclass
class DAE:
    """A symbolic semi-explicit DAE ``x' = f(x,z,p,t)``, ``0 = g(x,z,p,t)``, ``q' = l(x,z,p,t)``.

    All arrays are casadi SX column vectors; names are in the matching lists.
    ``param_checks`` holds ``(names, expression, bounds, unit)``: the expression has one row
    per name (a batch of elements shares one entry).
    """

    x: cs.SX
    z: cs.SX
    p: cs.SX
    t: cs.SX
    ode: cs.SX
    alg: cs.SX
    quad: cs.SX
    x0: cs.SX  # function of p
    x_nominal: cs.SX  # function of p
    y: cs.SX  # named outputs
    x_names: list[str]
    z_names: list[str]
    p_names: list[str]
    p_default: list[float]
    q_names: list[str]
    y_names: list[str]
    param_checks: list[tuple[list[str], cs.SX, tuple[float, float], str]]
    events: list[EventSpec]
    ledger: dict[str, list[str]]  # role -> element names (the ledger's series: ledger_spec)
    energy_names: dict[str, str]  # element -> output name of its stored energy
    power_names: dict[str, str]  # element -> output name of its power in
    junctions: list[str] = field(default_factory=list)
    #: every series the energy ledger reads, by name (:class:`LedgerSpec`)
    ledger_spec: "LedgerSpec" = field(default_factory=lambda: LedgerSpec(()))

