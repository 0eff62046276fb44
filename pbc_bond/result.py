"""Simulation results: named time series and the energy ledger."""
from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .equations.dae import LedgerSpec


class Series(Mapping):
    """Named time series, some computed on first access.

    The outputs of a simulation (every bond's effort and flow, every element's power and
    energy) are many more rows than most callers read; converting them all to numpy costs
    more than the integration of a small model.  ``lazy`` rows are computed when read: one
    by one with ``compute_row(i)`` for the first few reads, then all at once with
    ``compute_all()`` (one matrix, a row per name).
    """

    ROW_BY_ROW = 8  # reads served row by row before computing every row at once

    def __init__(self, eager: dict[str, np.ndarray], lazy: list[str] | None = None,
                 compute_all: Callable[[], np.ndarray] | None = None,
                 compute_row: Callable[[int], np.ndarray] | None = None) -> None:
        self._eager = dict(eager)
        self._lazy = {n: i for i, n in enumerate(lazy or []) if n not in self._eager}
        self._compute_all = compute_all
        self._compute_row = compute_row
        self._rows: np.ndarray | None = None
        self._some: dict[int, np.ndarray] = {}

    def __getitem__(self, name: str) -> np.ndarray:
        if name in self._eager:
            return self._eager[name]
        i = self._lazy[name]  # KeyError for unknown names, as a dict
        if self._rows is not None:
            return self._rows[i]
        if i not in self._some:
            if self._compute_row is not None and len(self._some) < self.ROW_BY_ROW:
                self._some[i] = self._compute_row(i)
            else:
                self._rows = self._compute_all()
                return self._rows[i]
        return self._some[i]

    def __iter__(self) -> Iterator[str]:
        yield from self._eager
        yield from self._lazy

    def __len__(self) -> int:
        return len(self._eager) + len(self._lazy)

    def __contains__(self, name: object) -> bool:
        return name in self._eager or name in self._lazy

    def __reduce__(self):  # pickled (to another process) with every row computed
        return (Series, (dict(self.items()),))


@dataclass
class Ledger:
    """Energy ledger of a simulation from its first to its last output time.

    Attributes
    ----------
    supplied : dict
        Energy delivered by each source (J), integrated as a quadrature of the DAE.
    dissipated : dict
        Energy absorbed by each resistor (J), quadratures; events that reset states
        (impacts) appear as ``"<element>.event"``.
    stored : dict
        Change of stored energy of each storage (J), from its states.
    closure : float
        ``sum(supplied) - sum(dissipated) - sum(stored)`` (J).
    scale : float
        The largest energy flow in the ledger, against which ``closure`` is relative.
    junction_power : float
        Largest instantaneous |power in| of any junction/TF/GY on the output grid (W).
    """

    supplied: dict[str, float]
    dissipated: dict[str, float]
    stored: dict[str, float]
    closure: float
    scale: float
    junction_power: float

    @property
    def relative_closure(self) -> float:
        return abs(self.closure) / self.scale if self.scale > 0 else abs(self.closure)

    def table(self) -> str:
        """A printable table of the ledger."""
        rows = [("supplied", k, v) for k, v in self.supplied.items()]
        rows += [("stored (change)", k, v) for k, v in self.stored.items()]
        rows += [("dissipated", k, v) for k, v in self.dissipated.items()]
        w = max([len(r[1]) for r in rows] + [10])
        out = [f"{'kind':<16} {'element':<{w}} {'energy [J]':>14}"]
        out += [f"{a:<16} {b:<{w}} {c:>14.6g}" for a, b, c in rows]
        out.append(f"closure {self.closure:.3e} J (relative {self.relative_closure:.2e})")
        return "\n".join(out)


@dataclass
class Result:
    """Named time series of one simulation.

    ``result["C1.q"]`` is a state, ``result["<bond>.e"]`` a bond effort, ``result["R1.P_in"]``
    an element's power in, ``result["C1.E"]`` a stored energy, ``result["R1.dissipated"]`` a
    ledger quadrature.  :meth:`effort` and :meth:`flow` give port variables in the element's
    power-in convention.
    """

    t: np.ndarray
    series: Mapping[str, np.ndarray]
    stats: dict = field(default_factory=dict)
    #: which series make the energy ledger (:class:`~pbc_bond.equations.LedgerSpec`)
    ledger_spec: "LedgerSpec | None" = None
    event_log: list = field(default_factory=list)
    graph: object = None

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.series[name]
        except KeyError:
            import difflib
            close = difflib.get_close_matches(name, list(self.series), n=5)
            raise KeyError(f"no series '{name}' in this result; close names: {close}") from None

    def __contains__(self, name: str) -> bool:
        return name in self.series

    @property
    def names(self) -> list[str]:
        return list(self.series)

    def _port_series(self, element: str, port: str, var: str, index: int | None) -> np.ndarray:
        from .graph import PortRef
        g = self.graph
        bond = g.bond_at(PortRef(element, port))
        if bond is None:
            raise KeyError(f"'{element}.{port}' is not a connected port")
        sign = 1.0 if var == "e" or bond.head == PortRef(element, port) else -1.0
        key = f"{bond.name}.{var}" if index is None else f"{bond.name}.{var}{index}"
        if key not in self.series:
            key = f"{bond.name}.{var}0"
        return sign * self.series[key]

    def effort(self, element: str, port: str, index: int | None = None) -> np.ndarray:
        """Effort on ``element.port`` (component ``index`` of a multibond)."""
        return self._port_series(element, port, "e", index)

    def flow(self, element: str, port: str, index: int | None = None) -> np.ndarray:
        """Flow into ``element`` through ``port`` (power-in convention)."""
        return self._port_series(element, port, "f", index)

    def ledger(self) -> Ledger:
        """The energy ledger from ``t[0]`` to ``t[-1]`` (see :class:`Ledger`), from the series
        its :class:`~pbc_bond.equations.LedgerSpec` names."""
        from .equations.dae import LedgerRole
        spec = self.ledger_spec
        if spec is None:
            raise ValueError("this result carries no ledger specification (it was not made by simulate)")
        supplied = {s.element: float(self.series[s.name][-1]) for s in spec.of(LedgerRole.SUPPLIED)}
        dissipated = {s.element: float(self.series[s.name][-1]) for s in spec.of(LedgerRole.DISSIPATED)}
        for name, loss in spec.event_losses.items():
            dissipated[name] = loss
        stored = {}
        for s in spec.of(LedgerRole.STORED):
            e = self.series[s.name]
            stored[s.element] = float(e[-1] - e[0])
        total = sum(supplied.values()) - sum(dissipated.values()) - sum(stored.values())
        mags = [abs(v) for v in (*supplied.values(), *dissipated.values(), *stored.values())]
        scale = max(mags) if mags else 0.0
        jp = 0.0
        for s in spec.of(LedgerRole.CONSERVING_POWER):
            if s.name in self.series:
                jp = max(jp, float(np.max(np.abs(self.series[s.name]))))
        return Ledger(supplied, dissipated, stored, total, scale, jp)
