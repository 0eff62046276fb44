"""Many runs of one catalogued model: factorial grids, Monte Carlo samples, their statistics.

A model that can run many points at once declares a :class:`~pbc_bond.registry.SweepSpec` on
its catalogue entry: a compiled :class:`~pbc_bond.simulate.Model` whose graph parameters vary
without recompiling, the series whose final values each point yields, and how the model's
derived quantities (the prototype's ΔP, reclaimed energy, efficiency) follow from them.
:func:`evaluate_points` validates every point through the registry (units, bounds, defaults
that follow other parameters), runs them with :func:`pbc_bond.sweep.sweep` on the chosen
executor, and returns the derived quantities in point order.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from itertools import product
from typing import Mapping, Sequence

import numpy as np

from .errors import ParameterError
from .grids import decimal_linspace
from .registry import ModelEntry

_RANGE = re.compile(r"^\s*([^:]+):([^:]+):(\d+)\s*$")
_DIST = re.compile(r"^\s*(normal|uniform)\(\s*([^,()]+)\s*,\s*([^,()]+)\s*\)\s*$")


@dataclass
class StudyResult:
    """The outcome of :func:`evaluate_points`.

    Attributes
    ----------
    varied : dict
        ``{parameter: array}`` of the parameters that differ between points (SI).
    outputs : dict
        ``{quantity: array}``, the model's derived quantities per point (NaN where it failed).
    failed : list of dict
        ``{"index", "parameters", "error"}`` per failed point.
    wall_s : float
        Time of the evaluation (compilation included).
    workers : int
    executor : str
    """

    varied: dict[str, np.ndarray]
    outputs: dict[str, np.ndarray]
    failed: list[dict] = field(default_factory=list)
    wall_s: float = 0.0
    workers: int = 1
    executor: str = "serial"

    @property
    def n(self) -> int:
        return len(next(iter(self.outputs.values()))) if self.outputs else 0

    def rows(self) -> list[dict]:
        """One dict per point: the varied parameters and the outputs."""
        keys = [*self.varied, *self.outputs]
        cols = [*self.varied.values(), *self.outputs.values()]
        return [{k: float(c[i]) for k, c in zip(keys, cols)} for i in range(self.n)]


def parse_range(flag: str, text: str) -> tuple[str, str, str, int] | tuple[str, str]:
    """``NAME=START:STOP:N`` -> ``(name, start, stop, n)``; ``NAME=VALUE`` -> ``(name, value)``."""
    name, sep, value = text.partition("=")
    if not sep or not name.strip() or not value.strip():
        raise ParameterError(f"{flag} needs NAME=START:STOP:N or NAME=VALUE, got {text!r}")
    m = _RANGE.match(value)
    if m:
        n = int(m.group(3))
        if n < 1:
            raise ParameterError(f"{flag} {text!r}: N must be at least 1")
        return name.strip(), m.group(1).strip(), m.group(2).strip(), n
    if ":" in value:
        raise ParameterError(f"{flag} {text!r}: a range is START:STOP:N (N a whole number of points)")
    return name.strip(), value.strip()


def factorial_grid(entry: ModelEntry, items: Sequence[str], flag: str = "--param") -> list[dict]:
    """The full factorial grid of ``NAME=START:STOP:N`` ranges (and fixed ``NAME=VALUE``), as the
    list of per-point user values (SI floats or the fixed texts)."""
    axes: dict[str, list] = {}
    for item in items:
        parsed = parse_range(flag, item)
        name = parsed[0]
        if name in axes:
            raise ParameterError(f"{flag}: '{name}' is given twice")
        p = entry.parameter(name)
        if len(parsed) == 2:
            axes[name] = [parsed[1]]
            continue
        if p.choices:
            raise ParameterError(f"{flag} {item!r}: '{name}' is an option ({'|'.join(p.choices)}): give one "
                                 f"value, {name}=VALUE")
        lo, hi = (p.parse(x, entry.name) for x in parsed[1:3])
        axes[name] = [float(x) for x in decimal_linspace(lo, hi, parsed[3])]
    names = list(axes)
    return [dict(zip(names, combo)) for combo in product(*(axes[n] for n in names))]


def parse_distribution(entry: ModelEntry, text: str) -> tuple[str, str, float, float]:
    """``NAME=normal(MEAN,SD)`` or ``NAME=uniform(LO,HI)`` -> ``(name, kind, a, b)`` in SI."""
    name, sep, value = text.partition("=")
    m = _DIST.match(value) if sep else None
    if m is None:
        raise ParameterError(f"--dist needs NAME=normal(MEAN,SD) or NAME=uniform(LO,HI), got {text!r}")
    p = entry.parameter(name.strip())
    if p.choices:
        raise ParameterError(f"--dist: '{p.name}' is an option ({'|'.join(p.choices)}), not a number")
    kind = m.group(1)
    a = p.parse(m.group(2), entry.name)
    b = _parse_spread(p, m.group(3), entry.name) if kind == "normal" else p.parse(m.group(3), entry.name)
    if kind == "normal" and not b > 0:
        raise ParameterError(f"--dist {text!r}: the standard deviation must be positive")
    if kind == "uniform" and not b > a:
        raise ParameterError(f"--dist {text!r}: uniform(LO,HI) needs LO < HI")
    return p.name, kind, a, b


def _parse_spread(p, text: str, model: str) -> float:
    """A standard deviation in the parameter's unit (not bounds-checked: it is a spread)."""
    from .units import UnitError, parse_quantity
    try:
        return parse_quantity(text, p.unit)
    except UnitError as exc:
        raise ParameterError(f"model '{model}': --dist '{p.name}' standard deviation: {exc}") from None


def sample(entry: ModelEntry, dists: Sequence[tuple[str, str, float, float]], n: int, seed: int | None) -> list[dict]:
    """``n`` points drawn from independent distributions (``numpy.random.default_rng(seed)``).

    A normal draw outside the parameter's bounds is redrawn (a truncated normal): a damping or an
    area cannot be negative however wide its uncertainty."""
    if n < 1:
        raise ParameterError("--samples must be at least 1")
    rng = np.random.default_rng(seed)
    cols: dict[str, np.ndarray] = {}
    for name, kind, a, b in dists:
        p = entry.parameter(name)
        if kind == "uniform":
            cols[name] = rng.uniform(a, b, n)
            continue
        x = rng.normal(a, b, n)
        for _ in range(100):
            bad = ~_inside(p, x)
            if not bad.any():
                break
            x[bad] = rng.normal(a, b, int(bad.sum()))
        else:
            raise ParameterError(f"--dist {name}: normal({a:g}, {b:g}) lies almost entirely outside the "
                                 f"allowed range {p.interval()}")
        cols[name] = x
    return [{k: float(v[i]) for k, v in cols.items()} for i in range(n)]


def _inside(p, x: np.ndarray) -> np.ndarray:
    lo, hi = p.bounds
    ok = (x >= lo) & (x <= hi)
    if p.open_bounds[0]:
        ok &= x > lo
    if p.open_bounds[1]:
        ok &= x < hi
    return ok


def evaluate_points(entry: ModelEntry, points: Sequence[Mapping[str, object]], executor=None,
                    workers: int | None = None, quiet: bool = False, checkpoint=None,
                    label: str = "sweep") -> StudyResult:
    """Run ``points`` (user values per point) and return the model's derived quantities
    (``label``: the progress bar's, e.g. ``"mc"``).

    ``checkpoint`` (a ``.json`` path) keeps the finished points and resumes from them
    (:func:`pbc_bond.sweep.sweep`).

    Raises
    ------
    ParameterError
        The model declares no sweep, a point is invalid (named), or a parameter that is fixed when
        the model is compiled (an option, the end time) differs between points.
    """
    from .sweep import sweep
    spec = entry.sweep
    if spec is None:
        raise ParameterError(f"model '{entry.name}' runs one point at a time (its parameters are fixed when it is "
                             "built): use `pbc-bond run` per point; models with sweeps: "
                             "see `pbc-bond list-models`")
    values = [entry.values(pt) for pt in points]
    first = values[0]
    model = spec.model(first)
    sweepable = set(model.p_index)
    varied = [n for n in first if any(v[n] != first[n] for v in values[1:])]
    fixed_at_build = [n for n in varied if n not in sweepable]
    if fixed_at_build:
        raise ParameterError(f"model '{entry.name}': {', '.join(fixed_at_build)} cannot vary between points (fixed "
                             f"when the model is compiled); these can: {', '.join(sorted(sweepable))}")
    graph_values = {n: np.array([v[n] for v in values], float) for n in first if n in sweepable}
    res = sweep(model, graph_values, spec.t_end(first), list(spec.outputs), executor=executor, workers=workers,
                rtol=spec.rtol, atol=spec.rtol, max_step=spec.max_step, quiet=quiet, parallel="serial",
                checkpoint=checkpoint, label=label)
    finals = {o: res.values[:, k] for k, o in enumerate(spec.outputs)}
    derived = spec.derive(model, graph_values, finals)
    failed = [{"index": i, "parameters": pars, "error": err} for i, pars, err in res.failed]
    executor_name = res.mode if res.mode not in ("serial", "map", "thread") else "serial"
    return StudyResult({n: graph_values[n] for n in varied}, derived, failed, res.wall_s, res.workers, executor_name)


def statistics(x: np.ndarray) -> dict:
    """Mean, standard deviation, 5/50/95 percentiles of the finite values (and how many)."""
    x = np.asarray(x, float)
    ok = x[np.isfinite(x)]
    if not len(ok):
        return {"n": 0, "mean": None, "sd": None, "p5": None, "p50": None, "p95": None}
    p5, p50, p95 = np.percentile(ok, [5, 50, 95])
    sd = float(np.std(ok, ddof=1)) if len(ok) > 1 else 0.0
    return {"n": int(len(ok)), "mean": float(np.mean(ok)), "sd": sd, "p5": float(p5), "p50": float(p50),
            "p95": float(p95)}


def finite_or_none(x: float) -> float | None:
    """``x`` as a float, or ``None`` if it is missing or not finite (for JSON)."""
    return float(x) if x is not None and math.isfinite(x) else None
