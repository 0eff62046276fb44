"""Parameter files: TOML tables of values with units, converted to SI at load time.

Each entry is ``name = { value = 19.05, unit = "mm", doc = "...", source = "Table 3-2" }``;
a bare number is taken as SI.  Units are converted by :func:`pbc_bond.units.to_si` only here.
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

from .errors import ParameterError
from .units import to_si


@dataclass(frozen=True)
class ParamEntry:
    name: str
    value: float  # SI
    raw: float
    unit: str
    doc: str = ""
    source: str = ""


def load_parameters(path: str | Path) -> dict[str, ParamEntry]:
    """Load a parameter file; values are returned in SI (sections only group entries)."""
    data = tomllib.loads(Path(path).read_text())
    out: dict[str, ParamEntry] = {}
    for section, table in data.items():
        items = table.items() if isinstance(table, dict) and not _is_entry(table) else [(section, table)]
        out.update(_convert(path, items))
    return out


def load_parameter_sets(path: str | Path) -> dict[str, dict[str, ParamEntry]]:
    """Load a file whose sections are alternative parameter *sets* (``{set: {name: entry}}``)."""
    data = tomllib.loads(Path(path).read_text())
    return {section: _convert(path, table.items()) for section, table in data.items()}


def _convert(path, items) -> dict[str, ParamEntry]:
    out: dict[str, ParamEntry] = {}
    for name, entry in items:
        if isinstance(entry, (int, float)):
            out[name] = ParamEntry(name, float(entry), float(entry), "SI")
            continue
        if not _is_entry(entry):
            raise ParameterError(f"{path}: entry '{name}' needs 'value' and 'unit'")
        try:
            si = to_si(float(entry["value"]), entry["unit"])
        except KeyError as exc:
            raise ParameterError(f"{path}: parameter '{name}': {exc}") from None
        out[name] = ParamEntry(name, si, float(entry["value"]), entry["unit"],
                               entry.get("doc", ""), entry.get("source", ""))
    return out


def _is_entry(x) -> bool:
    return isinstance(x, dict) and "value" in x and "unit" in x
