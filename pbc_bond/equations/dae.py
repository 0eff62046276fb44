"""The generated DAE and the specification of its energy ledger."""
from __future__ import annotations

import enum
from dataclasses import dataclass, field
from functools import cached_property
from typing import Mapping, NamedTuple, Sequence

import casadi as cs
import numpy as np

from ..element import Bounds, EventSpec
from ..errors import ParameterError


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


class LedgerSeries(NamedTuple):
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
    groups : mapping
        ``{LedgerRole: (series names, elements)}``, two parallel sequences per role (kept
        compact: a 10 000-section ladder has 50 000 series; :meth:`of` and :attr:`series`
        give them as :class:`LedgerSeries`).
    event_losses : mapping
    """

    groups: Mapping[LedgerRole, tuple[Sequence[str], Sequence[str]]]
    event_losses: Mapping[str, float] = field(default_factory=dict)

    def of(self, role: LedgerRole) -> list[LedgerSeries]:
        """The series of one role, in DAE order."""
        names, elements = self.groups.get(role, ((), ()))
        return [LedgerSeries(n, e, role) for n, e in zip(names, elements)]

    @property
    def series(self) -> list[LedgerSeries]:
        """Every series, role by role."""
        return [s for role in LedgerRole for s in self.of(role)]

    def with_event_losses(self, losses: Mapping[str, float]) -> "LedgerSpec":
        """This specification with the event losses of one simulation."""
        return LedgerSpec(self.groups, dict(losses))


class ParameterRanges:
    """The allowed ranges of a DAE's parameter checks, one row per checked name.

    Parameters
    ----------
    checks : list
        :attr:`DAE.param_checks`: ``(names, expression, bounds, unit)``.
    """

    def __init__(self, checks: list[tuple[list[str], cs.SX, tuple[float, float], str]]) -> None:
        rows = [(name, Bounds.of(bounds), unit) for names, _, bounds, unit in checks for name in names]
        self.rows = rows
        self.lo = np.array([b[0] for _, b, _ in rows], dtype=float)
        self.hi = np.array([b[1] for _, b, _ in rows], dtype=float)
        self.lo_open = np.array([b.open[0] for _, b, _ in rows], dtype=bool)
        self.hi_open = np.array([b.open[1] for _, b, _ in rows], dtype=bool)
        self.nonzero = np.array([b.nonzero for _, b, _ in rows], dtype=bool)

    def check(self, values: np.ndarray) -> None:
        """Raise a :class:`~pbc_bond.errors.ParameterError` naming the first value outside
        its range (NaN and infinities included); ``values`` are the checks' expressions
        evaluated, stacked in order."""
        v = np.asarray(values, dtype=float)
        bad = (~np.isfinite(v) | (v < self.lo) | (v > self.hi) | (self.lo_open & (v == self.lo))
               | (self.hi_open & (v == self.hi)) | (self.nonzero & (v == 0)))
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            name, bounds, unit = self.rows[k]
            raise ParameterError(
                f"parameter '{name}' = {v[k]:.6g} {unit} is outside its allowed range {bounds} {unit}; "
                "give a value inside it")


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
    ledger_spec: "LedgerSpec" = field(default_factory=lambda: LedgerSpec({}))

    @cached_property
    def parameter_ranges(self) -> ParameterRanges:
        """The allowed ranges of :attr:`param_checks` (open or closed ends, see
        :class:`~pbc_bond.element.Bounds`)."""
        return ParameterRanges(self.param_checks)

