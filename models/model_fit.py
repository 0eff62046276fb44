"""``pbc-bond fit MODEL --data FILE.csv --estimate NAME[=LO:HI],...``: any catalogued model, or a
user's model file, fitted to measured trajectories.

The data file has the format ``pbc-bond run MODEL --csv`` writes: a column ``t [s]``, then one
column per measured series, ``name [unit]`` (comment lines ``#`` skipped).  Each column is one
:class:`~pbc_bond.fit.Measurement` of kind ``"series"`` at the file's times after 0; the
series must be states, outputs, algebraic variables or quadratures of the compiled model
(``C.q``, ``tank.p``).  The model is the entry's compiled form (its
:class:`~pbc_bond.registry.SweepSpec`), so a model that runs one point at a time cannot be
fitted this way: the command says so.
"""
from __future__ import annotations

import csv
import json
import math

import numpy as np

from pbc_bond.cli import UsageError
from pbc_bond.errors import ParameterError


def read_data(path: str) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """``(t, {series: values})`` from a CSV with ``t [s]`` first and ``name [unit]`` columns."""
    try:
        with open(path, newline="") as fh:
            rows = [r for r in csv.reader(line for line in fh if not line.startswith("#")) if r]
    except OSError as exc:
        raise UsageError(f"--data {path}: cannot read it ({exc.strerror})") from None
    if len(rows) < 2 or not rows[0] or rows[0][0].split(" [")[0].strip() != "t":
        raise UsageError(f"--data {path}: needs a header 't [s],name [unit],...' and at least one row "
                         "(the format of `pbc-bond run MODEL --csv`)")
    names = [h.rsplit(" [", 1)[0].strip() for h in rows[0]]
    try:
        table = np.array([[float(x) for x in r] for r in rows[1:]])
    except ValueError as exc:
        raise UsageError(f"--data {path}: not a number ({exc})") from None
    if table.shape[1] != len(names):
        raise UsageError(f"--data {path}: {table.shape[1]} values per row for {len(names)} columns")
    return table[:, 0], {n: table[:, k] for k, n in enumerate(names) if k}


def _estimate_spec(entry, text: str, values: dict) -> dict[str, tuple[float, float, float]]:
    spec = {}
    for item in (t.strip() for t in text.split(",") if t.strip()):
        name, sep, rng = item.partition("=")
        p = entry.parameter(name.strip())
        if p.choices:
            raise UsageError(f"--estimate: '{p.name}' is an option, not a number")
        if sep:
            lo, colon, hi = rng.partition(":")
            if not colon:
                raise UsageError(f"--estimate {item!r}: a box is NAME=LO:HI")
            lo_hi = (p.parse(lo, entry.name), p.parse(hi, entry.name))
        elif all(math.isfinite(b) for b in p.bounds):
            lo_hi = tuple(p.bounds)
        else:
            raise UsageError(f"--estimate {p.name}: give its range, {p.name}=LO:HI (its allowed range "
                             f"{p.interval()} is not finite)")
        start = min(max(float(values[p.name]), lo_hi[0]), lo_hi[1])
        spec[p.name] = (start, *lo_hi)
    if not spec:
        raise UsageError("--estimate needs at least one parameter name")
    return spec


def main(args) -> int:
    """Fit the model named by ``args.model`` to ``args.data``; exit status 1 unless converged."""
    from pbc_bond.cli import model_values
    from pbc_bond.fit import Experiment, Measurement, fit
    from pbc_bond.io import provenance
    from pbc_bond.registry import catalog
    from pbc_bond.user_models import check_applies
    entry = catalog().get(args.model)
    check_applies(entry, "fit")
    if not args.data or not args.estimate:
        raise UsageError(f"fit {args.model}: give the measurements (--data FILE.csv) and the parameters to "
                         "estimate (--estimate NAME[=LO:HI],...)")
    values = model_values(entry, args)
    spec = _estimate_spec(entry, args.estimate, values)
    t, series = read_data(args.data)
    model = entry.sweep.model(values)
    bad = [n for n in spec if n not in model.p_index]
    if bad:
        raise UsageError(f"--estimate: {', '.join(bad)} cannot be fitted (fixed when the model is compiled); "
                         f"these can: {', '.join(model.p_index)}")
    keep = t > 0
    measurements = []
    for name, y in series.items():
        try:
            model.locate(name)
        except ParameterError as exc:
            raise UsageError(f"--data column '{name}': {exc}") from None
        # without --sigma: an absolute 1 % of the column's largest value (a relative sigma would give the
        # samples near zero -- a charge from rest -- almost all the weight; Measurement documents the trap)
        sigma = args.sigma if args.sigma is not None else 0.01 * float(np.max(np.abs(y[keep])) or 1.0)
        measurements.append(Measurement(name, y[keep], sigma, "series", t[keep]))
    fixed = {n: float(values[n]) for n in model.p_index if n in values and n not in spec}
    exp = Experiment("data", fixed, float(t[-1]), measurements)
    res = fit(model, spec, [exp], max_wall_s=args.max_wall_s)
    out = {"model": entry.name, "success": bool(res.success), "status": res.status,
           "estimate": dict(zip(res.names, map(float, res.estimate))),
           "std_error": None if res.std_error is None else dict(zip(res.names, map(float, res.std_error))),
           "ci95": None if res.ci95 is None else {n: [float(a), float(b)] for n, (a, b) in zip(res.names, res.ci95)},
           "wall_s": res.wall_s,
           "provenance": provenance(entry.name, {"data": str(args.data), "estimate": list(spec)}, fixed)}
    if args.json:
        print(json.dumps(out, indent=2))
        return 0 if res.success else 1
    head = "converged" if res.success else "did NOT converge"
    print(f"fit of {entry.name} to {args.data} {head}: {res.status} ({len(measurements)} series, {int(keep.sum())} "
          f"times, {res.wall_s:.1f} s)")
    for k, n in enumerate(res.names):
        unit = entry.parameters[n].unit
        if out["ci95"] is None:
            print(f"  {n} = {res.estimate[k]:.6g} {unit}")
        else:
            lo, hi = out["ci95"][n]
            print(f"  {n} = {res.estimate[k]:.6g} {unit}  (95 % CI {lo:.6g} .. {hi:.6g}, se {out['std_error'][n]:.3g})")
    return 0 if res.success else 1
