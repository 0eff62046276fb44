"""A user's own model as a catalogue entry: a file, a module or an installed package's entry point.

Every model command (``run``, ``params``, ``draw``, ``analogue``, ``export``, ``sweep``, ``mc``,
``optimise``) takes a *model reference* wherever it takes a catalogued model's name:

* ``path/to/model.py:build`` -- the function ``build`` of a Python file (imported once per
  process under a private module name; the file's directory is not added to ``sys.path``);
* ``package.module:build`` -- the function ``build`` of an importable module;
* an entry point of the group :data:`ENTRY_POINT_GROUP` (``pbc_bond.models``) that an installed
  package declares, listed by ``pbc-bond list-models`` under the entry point's name::

      [project.entry-points."pbc_bond.models"]
      my_rc = "my_package.models:build"

The object named is a :class:`~pbc_bond.registry.ModelEntry`, or a function of no arguments
returning a :class:`~pbc_bond.graph.BondGraph` or a ``ModelEntry``.  A graph becomes an entry
generated from the graph itself (:func:`graph_entry`): its parameters are the graph's numeric
parameters (:meth:`~pbc_bond.graph.BondGraph.parameter_table`: ``R.r``, graph-level names), with
their units, bounds and docs, plus ``t_end`` (default ``graph.meta["t_end"]``, else 1 s); a run
simulates the compiled graph and reports the final value of every state and the ledger's
closure; a sweep or a Monte Carlo varies any of those parameters without recompiling and reports
the states' final values.
"""
from __future__ import annotations

import hashlib
import importlib
import importlib.util
import math
import sys
from dataclasses import replace
from pathlib import Path
from typing import Callable, Mapping

from .errors import ParameterError
from .registry import ExportHints, ModelEntry, ModelParameter, ModelRun, Quantity, SweepSpec, UnknownModelError

#: the entry-point group through which installed packages register models
ENTRY_POINT_GROUP = "pbc_bond.models"

#: the simulated time of a generated entry whose graph does not set ``graph.meta["t_end"]``
DEFAULT_T_END = 1.0

_LOADED: dict[str, ModelEntry] = {}


def is_reference(name: str) -> bool:
    """Whether ``name`` names a user model (``FILE.py:FUNCTION`` or ``module:FUNCTION``)."""
    return ":" in name


def load_reference(ref: str) -> ModelEntry:
    """The catalogue entry of ``FILE.py:FUNCTION`` or ``module:FUNCTION`` (loaded once per process).

    Raises
    ------
    UnknownModelError
        The file or module cannot be imported, has no such function, or the function returns
        neither a graph nor an entry; the message names the reference and what to do.
    """
    if ref not in _LOADED:
        _LOADED[ref] = entry_from(ref, _resolve_object(ref))
    return _LOADED[ref]


def _resolve_object(ref: str) -> object:
    target, _, attr = ref.rpartition(":")
    if not target or not attr:
        raise UnknownModelError(f"model '{ref}': a model reference is FILE.py:FUNCTION or module:FUNCTION")
    if target.endswith(".py") or "/" in target or "\\" in target:
        module = _import_file(ref, Path(target))
    else:
        try:
            module = importlib.import_module(target)
        except ImportError as exc:
            raise UnknownModelError(f"model '{ref}': cannot import module '{target}' ({exc})") from None
    if not hasattr(module, attr):
        public = [n for n, v in vars(module).items() if callable(v) and not n.startswith("_")
                  and getattr(v, "__module__", None) == module.__name__]
        raise UnknownModelError(f"model '{ref}': '{target}' defines no '{attr}'; its functions: "
                                f"{', '.join(public) or '(none)'}")
    return getattr(module, attr)


def _import_file(ref: str, path: Path):
    if not path.is_file():
        raise UnknownModelError(f"model '{ref}': no file {path}")
    resolved = path.resolve()
    name = "_pbc_bond_user_" + hashlib.sha1(str(resolved).encode()).hexdigest()[:12]
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, resolved)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except Exception as exc:  # the user's file: any error it raises is theirs, named in one line
        del sys.modules[name]
        raise UnknownModelError(f"model '{ref}': importing {path} failed: {type(exc).__name__}: {exc} "
                                "(--debug shows the traceback)") from exc
    return module


def entry_from(name: str, obj: object) -> ModelEntry:
    """A catalogue entry named ``name`` from a ``ModelEntry``, or a function returning a graph or
    an entry."""
    from .graph import BondGraph
    if isinstance(obj, ModelEntry):
        return replace(obj, name=name)
    if not callable(obj):
        raise UnknownModelError(f"model '{name}': {type(obj).__name__} is neither a function nor a ModelEntry")
    try:
        made = obj()
    except Exception as exc:  # the user's builder
        raise UnknownModelError(f"model '{name}': calling it failed: {type(exc).__name__}: {exc} "
                                "(--debug shows the traceback)") from exc
    if isinstance(made, ModelEntry):
        return replace(made, name=name)
    if isinstance(made, BondGraph):
        return graph_entry(name, obj, made)
    raise UnknownModelError(f"model '{name}': the function returned a {type(made).__name__}; a model function "
                            "returns a BondGraph or a pbc_bond.registry.ModelEntry")


def _numeric(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(float(value))


def graph_parameters(graph) -> list[ModelParameter]:
    """The graph's numeric parameters (graph-level and ``element.param``) as model parameters.

    Examples
    --------
    >>> from pbc_bond import BondGraph
    >>> from pbc_bond.components.generic import Se, R, C, One
    >>> from pbc_bond.domains import ELECTRICAL
    >>> g = BondGraph("rc").add(Se("V", ELECTRICAL, e=5.0), R("R", ELECTRICAL, r=1e3), C("C", ELECTRICAL, c=1e-6),
    ...                         One("j", ELECTRICAL))
    >>> from pbc_bond.user_models import graph_parameters
    >>> [(p.name, p.default, p.unit) for p in graph_parameters(g)][1]     # units from the ports' domain
    ('R.r', 1000.0, 'ohm')
    """
    out = []
    for name, (value, spec) in graph.parameter_table().items():
        if _numeric(value):
            b = spec.bounds
            out.append(ModelParameter(name, float(value), spec.unit, (b[0], b[1]), b.open, doc=spec.doc))
    return out


def graph_entry(name: str, build: Callable[[], object], graph=None) -> ModelEntry:
    """A catalogue entry generated from a graph-returning function.

    Parameters
    ----------
    name : str
        The entry's name (the reference the user typed, or an entry point's name).
    build : callable
        ``() -> BondGraph``; called once per build (a fresh graph each time).
    graph : BondGraph, optional
        A graph ``build()`` returned (to avoid building it again).

    Examples
    --------
    >>> from pbc_bond import BondGraph
    >>> from pbc_bond.components.generic import Se, R, C, One
    >>> def rc():
    ...     g = BondGraph("rc").add(Se("V", e=5.0), R("R", r=1e3), C("C", c=1e-6), One("j"))
    ...     g.connect("V", "j"); g.connect("j", "R"); g.connect("j", "C")
    ...     g.meta["t_end"] = 5e-3
    ...     return g
    >>> from pbc_bond.user_models import graph_entry
    >>> entry = graph_entry("rc", rc)
    >>> run = entry.run({"R.r": 2000.0})          # generic elements: R in units of effort/flow ("1")
    >>> round(run.summary["C.q"] / 5e-6, 3)   # q/(C V) = 1 - exp(-5 ms / 2 ms)
    0.918
    """
    from .cache import compiled
    from .simulate import Model, simulate
    graph = build() if graph is None else graph
    t_end = float(graph.meta.get("t_end", DEFAULT_T_END))
    key = ("user_model", name, id(build))

    def model():
        return compiled(key, lambda: Model(graph))

    def parameters() -> tuple[ModelParameter, ...]:
        return (*graph_parameters(graph),
                ModelParameter("t_end", t_end, "s", (0.0, math.inf), (True, False), doc="simulated time"))

    def builder(values: Mapping) -> object:
        g = build()
        for n, (value, _) in g.parameter_table().items():
            if _numeric(value) and n in values and values[n] != value:
                g.set_param(n, values[n])
        return g

    def graph_values(m, values: Mapping) -> dict[str, float]:
        return {n: float(values[n]) for n in m.p_index if n in values}

    def runner(values: Mapping) -> ModelRun:
        m = model()
        res = simulate(m, float(values["t_end"]), params=graph_values(m, values))
        summary = {n: float(res[n][-1]) for n in m.dae.x_names}
        summary["ledger_relative_closure"] = res.ledger().relative_closure
        return ModelRun(res, summary, f"t_end = {values['t_end']:g} s")

    def derive(m, params: Mapping, finals: Mapping) -> dict:
        return dict(finals)

    # an open graph (exposed ports not bonded: a component) has no states until its ports are closed (export --ports)
    is_open = any(ref not in graph.connections for ref in graph.exposed.values())
    states = [] if is_open else list(compiled(key, lambda: Model(graph)).dae.x_names)
    units = _series_units(graph, states)
    return ModelEntry(
        name, (build.__doc__ or "").strip().splitlines()[0] if build.__doc__ else f"graph '{graph.name}' (user model)",
        parameters, builder, runner,
        quantities=tuple(Quantity(s, s, units.get(s, "")) for s in states[:4]),
        derived={**{s: f"final value of state {s} ({units.get(s, '?')})" for s in states},
                 "ledger_relative_closure": "energy ledger closure (1)"},
        sweep=SweepSpec(lambda values: model(), tuple(states), derive, t_end=lambda v: float(v["t_end"]), rtol=1e-9,
                        objective=states[0] if states else ""),
        export=ExportHints(tolerance=1e-9, intervals=1000))


def _series_units(graph, names) -> dict[str, str]:
    from .series import series_catalog
    return {n: i.unit for n, i in series_catalog(graph, list(names)).items()}


def entry_point_entries() -> tuple[list[ModelEntry], dict[str, str]]:
    """The models installed packages declare in :data:`ENTRY_POINT_GROUP`: ``(entries, broken)``,
    ``broken`` mapping an entry point's name to why it could not be loaded (a broken package
    must not stop the other models)."""
    from importlib.metadata import entry_points
    entries, broken = [], {}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        try:
            entries.append(entry_from(ep.name, ep.load()))
        except Exception as exc:  # a third-party package: report it, keep the catalogue usable
            broken[ep.name] = f"entry point '{ep.name}' = '{ep.value}' ({ENTRY_POINT_GROUP}) failed to load: " \
                              f"{type(exc).__name__}: {exc}"
    return entries, broken


def not_applicable(entry: ModelEntry, command: str) -> str | None:
    """Why ``command`` does not apply to ``entry`` (one line), or ``None`` if it does."""
    if command in ("sweep", "mc", "optimise", "fit") and entry.sweep is None:
        return (f"model '{entry.name}' runs one point at a time (its parameters are fixed when it is built), so "
                f"`{command}` does not apply: use `pbc-bond run {entry.name} --param ...` per point")
    return None


#: the commands a model may support, in the order ``list-models`` shows them
COMMANDS = ("run", "params", "draw", "analogue", "export", "sweep", "mc", "optimise", "fit")


def supported(entry: ModelEntry) -> list[str]:
    """The commands of :data:`COMMANDS` that apply to ``entry``."""
    return [c for c in COMMANDS if not_applicable(entry, c) is None]


def check_applies(entry: ModelEntry, command: str) -> None:
    """Raise a one-line :class:`~pbc_bond.errors.ParameterError` if ``command`` does not apply."""
    why = not_applicable(entry, command)
    if why:
        raise ParameterError(why)
