"""Simulation results: named time series and the energy ledger."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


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
    series: dict[str, np.ndarray]
    stats: dict = field(default_factory=dict)
    ledger_spec: dict = field(default_factory=dict)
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
        """The energy ledger from ``t[0]`` to ``t[-1]`` (see :class:`Ledger`)."""
        spec = self.ledger_spec
        supplied = {n: float(self.series[f"{n}.supplied"][-1]) for n in spec.get("source", [])}
        dissipated = {n: float(self.series[f"{n}.dissipated"][-1]) for n in spec.get("dissipator", [])}
        for name, loss in spec.get("event_losses", {}).items():
            dissipated[name] = loss
        stored = {}
        for n, key in spec.get("energy", {}).items():
            e = self.series[key]
            stored[n] = float(e[-1] - e[0])
        total = sum(supplied.values()) - sum(dissipated.values()) - sum(stored.values())
        mags = [abs(v) for v in (*supplied.values(), *dissipated.values(), *stored.values())]
        scale = max(mags) if mags else 0.0
        jp = 0.0
        for n in spec.get("conserving", []):
            key = f"{n}.P_in"
            if key in self.series:
                jp = max(jp, float(np.max(np.abs(self.series[key]))))
        return Ledger(supplied, dissipated, stored, total, scale, jp)
