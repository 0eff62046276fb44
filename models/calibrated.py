"""The calibrated prototype's parameter file: what ``pbc-bond calibrate`` found and how well it predicts.

``calibrate`` writes it (:func:`write`, atomically through :mod:`pbc_bond.io`); ``table33``, Fig
3-13 and notebook 04 read it (:func:`load`) and never refit.  The file is TOML:

``[provenance]``
    versions, the search's budget, evaluations (all the result needed, and those computed by the
    run that wrote the file: fewer when it resumed from a checkpoint), that run's wall time,
    status and success;
``[options]``
    the :class:`~pbc_bond.models.pbc_prototype.PrototypeOptions` of the calibrated model;
``[parameters]``
    each fitted parameter: ``value`` (SI), ``unit``, ``ci95`` (empty on a bound);
``[validation]``
    mean |(Exp-Sim)/Sim| in sample, cross-validated and on the 70 psig hold-out, and
    ``[[validation.rows]]``: per measured condition the measured mean, the calibrated rise, its
    95 % band, the leave-one-condition-out prediction, the 80 psig fit's prediction and the
    fold's own estimate (``fold_estimate``: the parameters fitted without that condition).
"""
from __future__ import annotations

import json
import math
import tomllib
from datetime import datetime, timezone
from pathlib import Path

#: where ``pbc-bond calibrate`` writes by default, and where table33 reads
DEFAULT_FILE = Path(__file__).resolve().parent / "parameters" / "pbc_prototype_calibrated.toml"
UNITS = {"b": "N s/m", "b_piston": "N s/m", "A_leak": "m^2", "A_cv_max": "m^2", "m_piston": "kg", "e_ceiling": "1"}


def _value(v) -> str:
    """A TOML value (strings JSON-escaped, which TOML's basic strings accept; None as "none")."""
    if v is None:
        return '"none"'
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        if isinstance(v, float) and not math.isfinite(v):
            return '"nan"' if math.isnan(v) else ('"inf"' if v > 0 else '"-inf"')
        return repr(v)
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return json.dumps(str(v))


def _pct(d: dict) -> dict:
    return {k: (None if d[k] is None else float(d[k])) for k in ("recommended", "all")}


def render(rep: dict) -> str:
    """The parameter file's text for a ``calibrate`` report (:func:`pbc_bond.models.calibration.report`)."""
    prov = rep["provenance"]
    lines = ["# The prototype calibrated to the measurements, written by `pbc-bond calibrate` (do not edit:",
             "# rerun calibrate).  SI values; docs/reproduction.md, 'The calibrated prototype'.", "",
             "[provenance]"]
    meta = {"written_utc": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "pbc_bond": prov["pbc_bond"], "casadi": prov["casadi"], "python": prov["python"],
            "model": prov["model"], "status": rep["status"], "success": rep["success"],
            "evaluations": rep["evaluations"], "evaluations_this_run": rep["evaluations_this_run"],
            "wall_s": round(float(rep["wall_s"]), 1),
            "workers": rep["workers"], "budget": rep["budget"], "objective": rep["objective"]}
    lines += [f"{k} = {_value(v)}" for k, v in meta.items()]
    lines += ["", "[options]"] + [f"{k} = {_value(v)}" for k, v in rep["options"].items()]
    lines += ["", "[parameters]"]
    for n in rep["params"]:
        ci = rep["ci95"][n]
        lines.append(f"{n} = {_value({'value': rep['estimate'][n], 'unit': UNITS.get(n, ''), 'ci95': ci or []})}")
    lines += ["", "[validation]",
              f"in_sample_pct = {_value(_pct(rep['mean_abs_err_vs_exp_pct']))}",
              f"cv_pct = {_value(_pct(rep['cv_mean_abs_err_pct']))}",
              f"holdout_70psig_pct = {_value(rep['holdout_70psig_mean_abs_err_pct'])}",
              f"holdout_objective = {_value(rep['holdout']['objective'])}",
              f"holdout_full_optimum_objective = {_value(rep['holdout']['full_optimum_objective'])}"]
    folds = {(f["supply_psig"], f["L2_mm"]): f for f in rep["cv_folds"]}
    for r in rep["rows"]:
        f = folds[(r["supply_psig"], r["L2_mm"])]
        row = {"supply_psig": r["supply_psig"], "L2_mm": r["L2_mm"], "measured_kPa": r["exp_kPa"],
               "calibrated_kPa": r["sim_kPa"], "band95_kPa": r["band95_kPa"], "cv_kPa": r["cv_kPa"],
               "holdout_kPa": r["holdout_kPa"], "fold_objective": f["fold_objective"],
               "full_optimum_fold_objective": f["full_optimum_fold_objective"], "fold_estimate": f["estimate"]}
        lines += ["", "[[validation.rows]]"] + [f"{k} = {_value(v)}" for k, v in row.items()]
    return "\n".join(lines) + "\n"


def write(rep: dict, path=DEFAULT_FILE) -> Path:
    """Write the parameter file of ``rep`` atomically; returns the path."""
    from pbc_bond.io import write_text
    return write_text(path, render(rep), what="--out")


def load(path=DEFAULT_FILE) -> dict:
    """The parameter file as a dict (``"none"`` read back as None); a missing or bad file is a
    one-line :class:`~pbc_bond.errors.ParameterError` naming it and what to do."""
    from pbc_bond.errors import ParameterError
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text())
    except FileNotFoundError:
        raise ParameterError(f"calibrated parameter file {p} does not exist; run `pbc-bond calibrate` "
                             "(it writes it)") from None
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ParameterError(f"calibrated parameter file {p}: {exc}; rerun `pbc-bond calibrate`") from None
    fix = lambda v: None if v == "none" else ({k: fix(x) for k, x in v.items()} if isinstance(v, dict)
                                             else [fix(x) for x in v] if isinstance(v, list) else v)
    data = fix(data)
    for key in ("provenance", "options", "parameters", "validation"):
        if key not in data:
            raise ParameterError(f"calibrated parameter file {p}: no [{key}] table; rerun `pbc-bond calibrate`")
    return data


def estimate(data: dict) -> dict[str, float]:
    """The file's parameter values (SI)."""
    return {n: float(e["value"]) for n, e in data["parameters"].items()}


def options(data: dict):
    """The file's :class:`~pbc_bond.models.pbc_prototype.PrototypeOptions`."""
    from . import pbc_prototype as pp
    return pp.PrototypeOptions(**data["options"])
