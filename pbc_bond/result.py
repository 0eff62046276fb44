"""Simulation results: named time series and the energy ledger."""
from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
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

    @property
    def eager_names(self) -> list[str]:
        """The names integrated rather than computed from them (states, algebraic variables, quadratures)."""
        return list(self._eager)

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
        Largest instantaneous ``|power in|`` of any junction/TF/GY on the output grid (W).
    peak_swing : float
        Largest excursion ``max_t |E(t) - E(t0)|`` of any one storage's energy on the output
        grid (J): the energy that moved through the system even if it came back.

    Examples
    --------
    >>> from pbc_bond import BondGraph
    >>> from pbc_bond.components.generic import Se, R, C, One
    >>> g = BondGraph("rc").add(Se("V", e=5.0), R("R", r=1e3), C("C", c=1e-6), One("j"))
    >>> for a, b in (("V", "j"), ("j", "R"), ("j", "C")):
    ...     _ = g.connect(a, b)
    >>> from pbc_bond import simulate
    >>> led = simulate(g, 5e-3).ledger()
    >>> supplied = sum(led.supplied.values())
    >>> round((sum(led.stored.values()) + sum(led.dissipated.values())) / supplied, 6)
    1.0
    """

    supplied: dict[str, float]
    dissipated: dict[str, float]
    stored: dict[str, float]
    closure: float
    scale: float
    junction_power: float
    peak_swing: float = 0.0

    @property
    def relative_closure(self) -> float:
        """``|closure|`` over the energy that moved: ``max(scale, peak_swing)``.

        The largest net entry alone (``scale``) is no measure for a run that returns to its
        start: a lossless oscillator's net entries are all ~0, so its integration error (4e-6
        of the energy it exchanged) read as a closure of 1.7.  The peak stored-energy swing is
        a lower bound of the throughput ``sum int |P| dt`` (each joule that swings through a
        storage passes its port) that needs no extra quadrature, so adding it changes no
        integration; with ``scale`` it covers runs where energy goes straight from a source
        to a resistor and nothing is stored.
        """
        ref = max(self.scale, self.peak_swing)
        return abs(self.closure) / ref if ref > 0 else abs(self.closure)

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

    Examples
    --------
    >>> from pbc_bond import BondGraph
    >>> from pbc_bond.components.generic import Se, R, C, One
    >>> g = BondGraph("rc").add(Se("V", e=5.0), R("R", r=1e3), C("C", c=1e-6), One("j"))
    >>> for a, b in (("V", "j"), ("j", "R"), ("j", "C")):
    ...     _ = g.connect(a, b)
    >>> from pbc_bond import simulate
    >>> r = simulate(g, 5e-3, n_out=3)
    >>> r.series_names()[:3], r.unit("R.dissipated")
    (['C.q', 'V.e', 'V.f'], 'J')
    >>> print(r.ledger().table().splitlines()[0])   # doctest: +NORMALIZE_WHITESPACE
    kind element energy [J]
    """

    t: np.ndarray
    series: Mapping[str, np.ndarray]
    stats: dict = field(default_factory=dict)
    #: which series make the energy ledger (:class:`~pbc_bond.equations.LedgerSpec`)
    ledger_spec: "LedgerSpec | None" = None
    event_log: list = field(default_factory=list)
    graph: object = None
    #: what produced this result (:func:`pbc_bond.io.provenance`); written on top of
    #: :meth:`to_csv`.  Attach it with :meth:`attach_provenance` or by assignment.
    provenance: dict | None = None

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.series[name]
        except KeyError:
            pass
        alias = self.series_info().get(name)
        if alias is not None and alias.source is not None:
            return alias.sign * self.series[alias.source]
        import difflib
        close = difflib.get_close_matches(name, self.names, n=5)
        raise KeyError(f"no series '{name}' in this result; close names: {close}") from None

    def __contains__(self, name: str) -> bool:
        return name in self.series or name in self.series_info()

    @property
    def names(self) -> list[str]:
        """Every series name: the bond-level and element series, then the aliases
        (``C1.v``, ``L1.i``, ``v(out)``; see :mod:`pbc_bond.series`)."""
        return list(self.series_info())

    def series_names(self, bonds: bool = False) -> list[str]:
        """The series a reader looks at first, grouped: states, element quantities and aliases
        (``C1.v``, ``L1.i``, ``v(out)``), element outputs, energies, powers; with ``bonds`` the
        bond-level variables (``"V.p>j.p1.e"``) follow.  :attr:`names` lists them all in the
        order of the compiled model.

        Examples
        --------
        >>> from pbc_bond import BondGraph, simulate
        >>> from pbc_bond.components.generic import Se, R, C, One
        >>> g = BondGraph("rc").add(Se("V", e=1.0), R("R", r=1e3), C("C", c=1e-6), One("j"))
        >>> for a, b in (("V", "j"), ("j", "R"), ("j", "C")):
        ...     _ = g.connect(a, b)
        >>> r = simulate(g, 1e-3, n_out=3)
        >>> r.series_names()[:3]
        ['C.q', 'V.e', 'V.f']
        >>> [n for n in r.series_names(bonds=True) if ">" in n][:1]
        ['V.p>j.p1.e']
        """
        from .series import BOND_RANK, series_rank
        info = self.series_info()
        eager = set(self.series.eager_names if isinstance(self.series, Series) else self.series)
        ranked = sorted(((series_rank(self.graph, n, i, n in eager), k, n) for k, (n, i) in enumerate(info.items())))
        return [n for rank, _, n in ranked if bonds or rank < BOND_RANK]

    def series_info(self) -> dict:
        """``{name: SeriesInfo(name, unit, description, source, sign)}`` for every series and alias."""
        cached = self.__dict__.get("_series_info")
        if cached is None or cached[0] != len(self.series):
            from .series import series_catalog
            cached = (len(self.series), series_catalog(self.graph, list(self.series)))
            self.__dict__["_series_info"] = cached
        return cached[1]

    def unit(self, name: str) -> str:
        """SI unit of a series or alias (``"?"`` where no element declares it)."""
        if name == "t":
            return "s"
        if name not in self.series_info():
            self[name]  # raises the KeyError with close names
        return self.series_info()[name].unit

    @property
    def units(self) -> dict[str, str]:
        """``{name: unit}`` for every name of :attr:`names`."""
        return {n: i.unit for n, i in self.series_info().items()}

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
        stored, swing = {}, 0.0
        for s in spec.of(LedgerRole.STORED):
            e = self.series[s.name]
            stored[s.element] = float(e[-1] - e[0])
            swing = max(swing, float(np.max(np.abs(e - e[0]))))
        total = sum(supplied.values()) - sum(dissipated.values()) - sum(stored.values())
        mags = [abs(v) for v in (*supplied.values(), *dissipated.values(), *stored.values())]
        scale = max(mags) if mags else 0.0
        jp = 0.0
        for s in spec.of(LedgerRole.CONSERVING_POWER):
            if s.name in self.series:
                jp = max(jp, float(np.max(np.abs(self.series[s.name]))))
        return Ledger(supplied, dissipated, stored, total, scale, jp, swing)

    # ------------------------------------------------------------------ trajectories out
    def attach_provenance(self, model_name: str, options: Mapping | None = None,
                          parameters: Mapping | None = None) -> "Result":
        """Set :attr:`provenance` (:func:`pbc_bond.io.provenance`) and return ``self``.

        ``parameters`` are the SI values the simulation used; without them, the simulated
        graph's stored parameter values (``graph.parameter_table()``) are recorded, which are
        the values used unless ``simulate(..., params=...)`` overrode some: pass those.
        """
        from .io import provenance
        if parameters is None and self.graph is not None:
            parameters = {k: v for k, (v, _) in self.graph.parameter_table().items() if v is not None}
        self.provenance = provenance(model_name, options, parameters)
        return self

    def _columns(self, names: Sequence[str] | None) -> list[str]:
        chosen = self.names if names is None else list(names)
        for n in chosen:
            if n not in self:
                self[n]  # raises the KeyError with close names
        return chosen

    def column_header(self, name: str) -> str:
        """``"name [unit]"``, the CSV/DataFrame column label of a series (``"t [s]"`` for time)."""
        return f"{name} [{self.unit(name)}]"

    def to_csv(self, path, names: Sequence[str] | None = None, provenance: bool = True) -> str:
        """Write the trajectories as CSV, atomically; returns ``path``.

        The first column is ``t [s]``, then one column ``name [unit]`` per series (all of
        :attr:`names` by default).  If :attr:`provenance` is set and ``provenance`` is true,
        the first line is ``# provenance: {json}``: read the file with
        ``pandas.read_csv(path, comment="#")`` or ``numpy.genfromtxt(..., names=True)``.
        Values are SI, each printed as the shortest decimal that reads back as the same float
        (Python's ``repr``).
        """
        import csv
        import io as _io
        import json
        from .io import check_output_path, write_text
        check_output_path(path, (".csv", ".txt"), what="to_csv(path)")
        cols = self._columns(names)
        data = np.column_stack([self.t] + [np.broadcast_to(np.asarray(self[n], float), self.t.shape)
                                           for n in cols])
        buf = _io.StringIO()
        if provenance and self.provenance:
            buf.write("# provenance: " + json.dumps(self.provenance, separators=(",", ":")) + "\n")
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow([self.column_header("t")] + [self.column_header(n) for n in cols])
        writer.writerows([[repr(float(v)) for v in row] for row in data])
        write_text(path, buf.getvalue(), what="to_csv(path)")
        return path

    def to_dataframe(self, names: Sequence[str] | None = None, units_in_columns: bool = False):
        """A pandas DataFrame indexed by ``t`` (s), one column per series (the optional extra
        ``pbc-bond[data]``).  Column labels are the names, or ``name [unit]`` with
        ``units_in_columns``; ``df.attrs["units"]`` maps names to units and
        ``df.attrs["provenance"]`` carries :attr:`provenance`."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("Result.to_dataframe needs pandas: pip install 'pbc-bond[data]'") from None
        cols = self._columns(names)
        label = self.column_header if units_in_columns else (lambda n: n)
        df = pd.DataFrame({label(n): np.asarray(self[n], float) for n in cols},
                          index=pd.Index(np.asarray(self.t, float), name="t"))
        df.attrs["units"] = {"t": "s", **{n: self.unit(n) for n in cols}}
        if self.provenance:
            df.attrs["provenance"] = self.provenance
        return df
