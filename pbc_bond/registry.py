"""The model catalogue contract: what a shipped model declares so that every tool can use it.

A model registers one :class:`ModelEntry`: its name, a one-line doc, its parameters
(:class:`ModelParameter`: name, default, SI unit, bounds, doc, or a set of choices), a builder
``build(values) -> BondGraph``, a runner ``run(values) -> ModelRun`` (one signature for every
model: ``values`` holds every declared parameter, SI, defaults filled in), the series a reader
wants to see (:attr:`ModelEntry.quantities`) and the derived quantities its summary reports.
The command line (``list-models``, ``params``, ``run``, ``draw``, ``analogue``, ``export``,
``sweep``...) iterates :data:`REGISTRY` and never names a model.

User values are validated here, once: unknown names get a did-you-mean among the model's own
parameters, a value is a number with an optional unit (:func:`pbc_bond.units.parse_quantity`)
or one of the declared choices, and it must lie in the declared bounds.
"""
from __future__ import annotations

import importlib
import math
from dataclasses import dataclass, field
from difflib import get_close_matches
from typing import Callable, Iterator, Mapping

from .errors import ParameterError
from .units import UnitError, parse_quantity

Value = float | str | None


class UnknownModelError(ParameterError):
    """A model name that is not in the catalogue."""


@dataclass(frozen=True)
class ModelParameter:
    """One parameter a model accepts.

    Attributes
    ----------
    name : str
    default : float, str or callable
        SI value, a choice, or ``f(values) -> value`` when the default follows other parameters
        (say which in ``doc``).
    unit : str
        SI unit of a numeric parameter (``"1"`` dimensionless); ignored for choices.
    bounds : (float, float)
        Allowed range, SI.
    open_bounds : (bool, bool)
        Whether each end is excluded (a capacitance of 0 is impossible: ``(True, False)``).
    doc : str
    choices : tuple of str
        Non-empty for an option that takes one of these words.
    """

    name: str
    default: Value | Callable[[dict], Value]
    unit: str = "1"
    bounds: tuple[float, float] = (-math.inf, math.inf)
    open_bounds: tuple[bool, bool] = (False, False)
    doc: str = ""
    choices: tuple[str, ...] = ()

    def parse(self, text: str | float, model: str) -> Value:
        """A user's value (a string from the command line or a file, or a number), checked."""
        where = f"model '{model}': parameter '{self.name}'"
        unit = "" if self.unit == "1" else f" ({self.unit})"
        if self.choices:
            if str(text) not in self.choices:
                raise ParameterError(f"{where} must be one of {', '.join(self.choices)}, not {text!r}")
            return str(text)
        if isinstance(text, (int, float)) and not isinstance(text, bool):
            value = float(text)
        else:
            try:
                value = parse_quantity(str(text), self.unit)
            except UnitError as exc:
                raise ParameterError(f"{where}{unit}: {exc}") from None
        self.check(value, model)
        return value

    def check(self, value: float, model: str) -> None:
        """Raise a :class:`ParameterError` naming the parameter if ``value`` is out of bounds."""
        lo, hi = self.bounds
        (lo_open, hi_open) = self.open_bounds
        bad = (not math.isfinite(value) or value < lo or value > hi
               or (lo_open and value == lo) or (hi_open and value == hi))
        if bad:
            unit = "" if self.unit == "1" else f" {self.unit}"
            raise ParameterError(f"model '{model}': parameter '{self.name}' = {value:g}{unit} is outside "
                                 f"its allowed range {self.interval()}")

    def interval(self) -> str:
        """The bounds as an interval, e.g. ``(0, inf) F`` or ``[0, 1]``."""
        lo, hi = self.bounds
        left = "(" if self.open_bounds[0] or lo == -math.inf else "["
        right = ")" if self.open_bounds[1] or hi == math.inf else "]"
        unit = "" if self.unit == "1" else f" {self.unit}"
        return f"{left}{lo:g}, {hi:g}{right}{unit}"

    def as_dict(self, value: Value) -> dict:
        """For ``pbc-bond params MODEL --json`` (``value``: the default, evaluated)."""
        if self.choices:
            return {"name": self.name, "value": value, "choices": list(self.choices), "doc": self.doc}
        lo, hi = self.bounds
        return {"name": self.name, "value": value, "unit": self.unit,
                "bounds": [None if math.isinf(lo) else lo, None if math.isinf(hi) else hi],
                "open_bounds": list(self.open_bounds), "doc": self.doc}


@dataclass(frozen=True)
class Quantity:
    """A series a reader of a run wants to see: the Result name, a label, its SI unit and the
    unit it reads best in (``display``, e.g. ``"kPa"`` for a pressure; default the SI unit)."""

    series: str
    label: str
    unit: str
    display: str = ""

    def scaled(self, values):
        """``values`` (SI) in :attr:`display` units, and that unit."""
        from .units import from_si
        unit = self.display or self.unit
        return from_si(values, unit, expect=self.unit), unit


def _t_end(values: Mapping) -> float:
    return float(values["t_end"])


@dataclass(frozen=True)
class SweepSpec:
    """How a model runs many points at once (:mod:`pbc_bond.studies`).

    Attributes
    ----------
    model : callable
        ``(values) -> Model``: the compiled model for the structural options in ``values``
        (cached in :mod:`pbc_bond.cache`); its graph parameters vary between points.
    outputs : tuple of str
        The series whose final values each point yields.
    derive : callable
        ``(model, parameters, finals) -> {quantity: array}``: the derived quantities of every
        point, from the graph parameters' arrays and the outputs' final values (arrays, SI).
    t_end : callable
        ``(values) -> float``: the simulated time (default: the ``t_end`` parameter).
    rtol : float
        Relative and absolute tolerance of the sweep's integrations.
    max_step : float, optional
        Step bound of the integrations.
    objective : str
        The derived quantity a design study maximises by default.
    derive_uses : tuple of str
        The parameters :attr:`derive` reads (a design study cannot vary them: the objective would
        treat them as constants).
    design_bounds : mapping
        ``{parameter: (lo, hi)}`` (SI): the range a builder can change, the default box of a
        design study (a parameter not listed uses its declared bounds, if finite).
    """

    model: Callable[[dict], object]
    outputs: tuple[str, ...]
    derive: Callable[[object, dict, dict], dict]
    t_end: Callable[[Mapping], float] = _t_end
    rtol: float = 1e-8
    max_step: float | None = None
    objective: str = ""
    derive_uses: tuple[str, ...] = ()
    design_bounds: Mapping[str, tuple[float, float]] = field(default_factory=dict)


@dataclass(frozen=True)
class ExportHints:
    """How an exported FMU's default experiment should run the model.

    Attributes
    ----------
    tolerance : float
        Relative tolerance of the default experiment: what the importer's integrator needs (a
        BDF of order up to 5 with a finite-difference Jacobian, FMPy's CVode) to reproduce
        ``pbc-bond run MODEL --csv``.
    intervals : int
        Output intervals over ``t_end``: the default experiment's ``stepSize`` is
        ``t_end / intervals``.
    importer_note : str
        Why an importer's defaults cannot run the FMU and the setting that does, if so;
        ``export`` prints it and the FMU's description carries it ("" when the defaults run it).
    """

    tolerance: float = 1e-8
    intervals: int = 1000
    importer_note: str = ""


def _period_parameter(values: Mapping) -> float:
    return float(values["period"])


def _start_of_period(values: Mapping) -> float:
    return 0.0


@dataclass(frozen=True)
class FrequencySpec:
    """A switched model's small-signal interface (``pbc-bond pss``, ``pbc-bond bode``).

    Attributes
    ----------
    inputs : mapping
        ``{input name: model parameter}`` (``{"duty": "duty", "V_in": "V_in.e"}``): the signals
        a transfer function may start from.
    outputs : mapping
        ``{output name: series}`` (``{"v_out": "C_out.v"}``): what a transfer function or a
        periodic steady state reports.
    period : callable
        ``(values) -> s``: the clock's period (default: the ``period`` parameter).
    t0 : callable
        ``(values) -> s``: where a shooting period starts (away from the switching edges).
    quasi_static : tuple of str, optional
        States the averaged model holds quasi-static per phase (default: found by
        :func:`pbc_bond.averaging.averaged`).
    monodromy : str
        How the shooting forms its monodromy matrix (:data:`pbc_bond.pss.MONODROMY`: ``"auto"``,
        ``"sensitivity"`` or ``"finite_difference"``).
    averaged_refusal : str, optional
        Why the averaged model does not describe this converter: ``bode --method averaged``
        refuses with it (None: the averaged method applies).
    switched_tol : float
        The cycle-to-cycle tolerance of the periodic steady state ``bode --method switched``
        linearises about (one its runs can meet).
    """

    inputs: Mapping[str, str]
    outputs: Mapping[str, str]
    period: Callable[[Mapping], float] = _period_parameter
    t0: Callable[[Mapping], float] = _start_of_period
    quasi_static: tuple[str, ...] | None = None
    monodromy: str = "auto"
    averaged_refusal: str | None = None
    switched_tol: float = 1e-8


@dataclass
class ModelRun:
    """What :meth:`ModelEntry.run` returns.

    Attributes
    ----------
    result : Result
        The simulation (or the main simulation of a multi-run model).
    summary : dict
        The derived quantities (name -> SI float or text), as declared by the entry.
    conditions : str
        The operating conditions in words, for titles.
    """

    result: object
    summary: dict
    conditions: str = ""


@dataclass(frozen=True)
class ModelEntry:
    """One shipped model.

    Attributes
    ----------
    name, doc : str
    parameters : callable
        ``() -> tuple[ModelParameter, ...]`` (called once, on first use: some models read their
        parameter file or build their graph to know them).
    builder : callable
        ``(values) -> BondGraph``.
    runner : callable
        ``(values) -> ModelRun``.
    quantities : tuple of Quantity
        The series plotted (and exported) by default.
    derived : mapping
        ``{summary key: doc with unit}`` of what the runner's summary reports.
    sweep : SweepSpec, optional
        How the model runs many points at once (sweeps, Monte Carlo); ``None``: one at a time.
    export : ExportHints
        The default experiment of an exported FMU.
    frequency : FrequencySpec, optional
        Its small-signal inputs and outputs (a switched converter); ``None``: not declared.
    """

    name: str
    doc: str
    parameters_of: Callable[[], tuple[ModelParameter, ...]]
    builder: Callable[[dict], object]
    runner: Callable[[dict], ModelRun]
    quantities: tuple[Quantity, ...] = ()
    derived: Mapping[str, str] = field(default_factory=dict)
    sweep: SweepSpec | None = None
    export: ExportHints = ExportHints()
    frequency: FrequencySpec | None = None

    @property
    def parameters(self) -> dict[str, ModelParameter]:
        return _parameters(self)

    def parameter(self, name: str) -> ModelParameter:
        """The declared parameter ``name``; a did-you-mean error among this model's own otherwise."""
        params = self.parameters
        if name not in params:
            near = get_close_matches(name, list(params), n=1)
            hint = f"did you mean '{near[0]}'? " if near else ""
            raise ParameterError(f"model '{self.name}' has no parameter '{name}'; {hint}"
                                 f"its parameters: {', '.join(params) or '(none)'} (pbc-bond params {self.name})")
        return params[name]

    def values(self, given: Mapping[str, str | float] | None = None) -> dict[str, Value]:
        """Every parameter's value: ``given`` (parsed and checked), the others' defaults (a default
        that follows other parameters is evaluated from their final values)."""
        parsed = {name: self.parameter(name).parse(text, self.name) for name, text in (given or {}).items()}
        params = self.parameters
        out: dict[str, Value] = {n: p.default for n, p in params.items() if not callable(p.default)}
        out.update(parsed)
        for n, p in params.items():
            if n not in parsed and callable(p.default):
                out[n] = p.default(out)
        return out

    def file_values(self, path) -> dict[str, float | str]:
        """The values of a user parameter file (the format of ``models/parameters/*.toml``):
        units converted and dimension-checked, unknown entries rejected by name, bounds checked."""
        from .params import load_parameters
        params = self.parameters
        numeric = {n: p.unit for n, p in params.items() if not p.choices}
        words = {n: p.choices for n, p in params.items() if p.choices}
        out: dict[str, float | str] = {}
        for name, entry in load_parameters(path, expect=numeric, words=words).items():
            value = entry if isinstance(entry, str) else entry.value
            try:
                out[name] = params[name].parse(value, self.name)
            except ParameterError as exc:
                raise ParameterError(f"parameter file {path}: entry '{name}': {exc}") from None
        return out

    def build(self, given: Mapping[str, str | float] | None = None):
        return self.builder(self.values(given))

    def run(self, given: Mapping[str, str | float] | None = None) -> ModelRun:
        return self.runner(self.values(given))


_PARAMS: dict[str, dict[str, ModelParameter]] = {}


def _parameters(entry: ModelEntry) -> dict[str, ModelParameter]:
    if entry.name not in _PARAMS:
        _PARAMS[entry.name] = {p.name: p for p in entry.parameters_of()}
    return _PARAMS[entry.name]


class ModelRegistry:
    """The catalogue of models, in registration order."""

    def __init__(self) -> None:
        self._entries: dict[str, ModelEntry] = {}
        #: ``{entry-point name: why it failed to load}`` (:mod:`pbc_bond.user_models`)
        self.broken: dict[str, str] = {}

    def register(self, entry: ModelEntry) -> ModelEntry:
        if entry.name in self._entries:
            raise ValueError(f"model '{entry.name}' is registered twice")
        self._entries[entry.name] = entry
        return entry

    def get(self, name: str) -> ModelEntry:
        """The entry ``name``: a registered model, or a user's model reference ``FILE.py:FUNCTION``
        / ``module:FUNCTION`` (:mod:`pbc_bond.user_models`); an :class:`UnknownModelError`
        listing the known ones otherwise."""
        from . import user_models
        if name not in self._entries and name in self.broken:
            raise UnknownModelError(self.broken[name])
        if name not in self._entries and user_models.is_reference(name):
            return user_models.load_reference(name)
        if name not in self._entries:
            near = get_close_matches(name, list(self._entries), n=1)
            hint = f"did you mean '{near[0]}'? " if near else ""
            raise UnknownModelError(f"unknown model '{name}'; {hint}known models: {', '.join(self._entries)} "
                                    "(pbc-bond list-models)")
        return self._entries[name]

    def names(self) -> list[str]:
        return list(self._entries)

    def __iter__(self) -> Iterator[ModelEntry]:
        return iter(self._entries.values())

    def __contains__(self, name: object) -> bool:
        return name in self._entries


#: the catalogue every tool reads; filled by the modules named in ``pbc_bond.models.MODEL_MODULES``
REGISTRY = ModelRegistry()


_ENTRY_POINTS_LOADED = False


def catalog() -> ModelRegistry:
    """:data:`REGISTRY` with every shipped model registered, and the models installed packages
    declare in the entry-point group ``pbc_bond.models`` (:mod:`pbc_bond.user_models`).

    Examples
    --------
    >>> from pbc_bond.registry import catalog
    >>> reg = catalog()
    >>> "pbc_prototype" in reg, reg.get("boost").parameter("duty").unit
    (True, '1')
    """
    global _ENTRY_POINTS_LOADED
    models = importlib.import_module("pbc_bond.models")
    for name in models.MODEL_MODULES:
        importlib.import_module(f"pbc_bond.models.{name}")
    if not _ENTRY_POINTS_LOADED:
        _ENTRY_POINTS_LOADED = True
        from .user_models import entry_point_entries
        entries, broken = entry_point_entries()
        for entry in entries:
            if entry.name not in REGISTRY:
                REGISTRY.register(entry)
        REGISTRY.broken.update(broken)
    return REGISTRY
