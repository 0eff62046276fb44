"""Parameter files: TOML tables of values with units, converted to SI at load time.

Each entry is ``name = { value = 19.05, unit = "mm", doc = "...", source = "Table 3-2" }``;
a bare number is taken as SI.  Sections (``[geometry]``) only group entries, except in a file
of alternative parameter *sets* (:func:`load_parameter_sets`).  Units are converted by
:func:`pbc_bond.units.to_si` only here and at the command line.

Every error names the file and the entry, and says what to do.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Mapping

from .errors import ParameterError
from .units import UnitError, to_si

_ENTRY_KEYS = {"value", "unit", "doc", "source"}


@dataclass(frozen=True)
class ParamEntry:
    """One entry of a parameter file.

    Attributes
    ----------
    name : str
    value : float
        SI value.
    raw : float
        The value as written in the file.
    unit : str
        The unit it was written in (``"SI"`` for a bare number).
    doc, source : str
    """

    name: str
    value: float  # SI
    raw: float
    unit: str
    doc: str = ""
    source: str = ""


class MissingEntryError(ParameterError, KeyError):
    """A parameter file (or a builder's values) has no entry a reader asked for."""

    def __str__(self) -> str:  # (KeyError would print the message quoted)
        return str(self.args[0]) if self.args else ""


class ParameterFile(dict):
    """The entries of a parameter file (``{name: ParamEntry or word}``); a missing entry is a
    :class:`MissingEntryError` naming the file, the entry and the closest names."""

    def __init__(self, path, entries: Mapping) -> None:
        super().__init__(entries)
        self.path = str(path)

    def __missing__(self, name):
        from difflib import get_close_matches
        near = get_close_matches(str(name), list(self), n=1)
        hint = f" (did you mean '{near[0]}'?)" if near else ""
        raise MissingEntryError(f"parameter file {self.path} has no entry '{name}'{hint}; add it, e.g. "
                                f"{name} = {{ value = ..., unit = \"...\" }}")


def merge_overrides(defaults: Mapping, overrides: Mapping, what: str) -> dict:
    """``{**defaults, **overrides}`` for a model builder's keyword overrides; an override that
    is not a default's name is a ParameterError naming it (with the closest name), not ignored."""
    unknown = [k for k in overrides if k not in defaults]
    if unknown:
        from difflib import get_close_matches
        near = get_close_matches(unknown[0], list(defaults), n=1)
        hint = f" (did you mean '{near[0]}'?)" if near else ""
        raise ParameterError(f"{what}: no parameter '{unknown[0]}'{hint}; its parameters: {', '.join(defaults)}")
    return {**defaults, **overrides}


def _read(path: str | Path) -> dict:
    p = Path(path)
    try:
        text = p.read_text()
    except FileNotFoundError:
        raise ParameterError(f"parameter file {p} does not exist: give the path of a .toml file") from None
    except (IsADirectoryError, PermissionError, UnicodeDecodeError) as exc:
        raise ParameterError(f"parameter file {p} cannot be read ({type(exc).__name__}): give a readable "
                             ".toml file") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"parameter file {p}: not valid TOML ({exc})") from None


def load_parameters(path: str | Path, expect: Mapping[str, str] | None = None,
                    words: Mapping[str, tuple[str, ...]] | None = None,
                    like: Mapping[str, ParamEntry] | None = None) -> ParameterFile:
    """Load a parameter file; values are returned in SI.

    Parameters
    ----------
    path : str or Path
    expect : mapping, optional
        ``{name: SI unit}`` of the entries the reader knows: an entry of another dimension is an
        error naming it, and so is an entry not in ``expect`` or ``words`` (a typo would otherwise
        be ignored).
    words : mapping, optional
        ``{name: choices}`` of entries that take a word (``body = "slug"``); returned as strings.
    like : mapping, optional
        A reference file's entries (the one a model ships): the file must have every one of
        them (a missing entry is named at load time, not when a model first reads it), each of
        the same dimension, and no others.

    Returns
    -------
    ParameterFile
        ``{name: ParamEntry or word}``; reading a missing name raises :class:`MissingEntryError`.
    """
    if like is not None:
        from .units import si_unit
        ref = {n: ("1" if e.unit == "SI" else si_unit(e.unit)) for n, e in like.items() if isinstance(e, ParamEntry)}
        expect = {**ref, **(expect or {})}
        out = load_parameters(path, expect, words)
        missing = [n for n in like if n not in out]
        if missing:
            raise MissingEntryError(f"parameter file {path} lacks {len(missing)} required entr"
                                    f"{'y' if len(missing) == 1 else 'ies'}: {', '.join(missing)} (every entry of "
                                    f"the model's own file is needed)")
        return out
    data = _read(path)
    words = dict(words or {})
    known = None if expect is None else {**expect, **dict.fromkeys(words, "1")}
    out: dict[str, ParamEntry | str] = {}
    for section, table in data.items():
        items = table.items() if isinstance(table, dict) and not _is_entry(table) else [(section, table)]
        items = list(items)
        for name, entry in items:
            if name in words:
                out[name] = _word(path, name, entry, words[name])
        out.update(_convert(path, [(n, e) for n, e in items if n not in words], known))
    return ParameterFile(path, out)


def _word(path, name: str, entry, choices: tuple[str, ...]) -> str:
    if entry not in choices:
        raise ParameterError(f"parameter file {path}: entry '{name}' must be one of {', '.join(choices)}, "
                             f"not {entry!r}")
    return entry


def load_parameter_sets(path: str | Path) -> dict[str, dict[str, ParamEntry]]:
    """Load a file whose sections are alternative parameter *sets* (``{set: {name: entry}}``)."""
    data = _read(path)
    for section, table in data.items():
        if not isinstance(table, dict):
            raise ParameterError(f"parameter file {path}: '{section}' must be a [section] of entries")
    return {section: ParameterFile(f"{path} [{section}]", _convert(path, table.items()))
            for section, table in data.items()}


def _convert(path, items: Iterable, expect: Mapping[str, str] | None = None) -> dict[str, ParamEntry]:
    out: dict[str, ParamEntry] = {}
    for name, entry in items:
        where = f"parameter file {path}: entry '{name}'"
        if expect is not None and name not in expect:
            from difflib import get_close_matches
            near = get_close_matches(name, list(expect), n=1)
            hint = f" (did you mean '{near[0]}'?)" if near else ""
            raise ParameterError(f"{where} is not a parameter of this model{hint}; known: {', '.join(expect)}")
        if isinstance(entry, bool) or not isinstance(entry, (int, float, dict)):
            raise ParameterError(f"{where} must be a number (SI) or {{ value = ..., unit = \"...\" }}, "
                                 f"not {entry!r}")
        if isinstance(entry, dict):
            out[name] = _entry(where, name, entry, None if expect is None else expect[name])
        else:
            _finite(where, entry)
            out[name] = ParamEntry(name, float(entry), float(entry), "SI")
    return out


def _entry(where: str, name: str, entry: dict, si_unit: str | None) -> ParamEntry:
    missing = {"value", "unit"} - set(entry)
    if missing:
        raise ParameterError(f"{where} needs 'value' and 'unit' (missing: {', '.join(sorted(missing))})")
    extra = set(entry) - _ENTRY_KEYS
    if extra:
        raise ParameterError(f"{where} has unknown keys {sorted(extra)}; an entry takes {sorted(_ENTRY_KEYS)}")
    raw = entry["value"]
    if isinstance(raw, bool) or not isinstance(raw, (int, float)):
        raise ParameterError(f"{where}: value {raw!r} is not a number")
    _finite(where, raw)
    try:
        si = to_si(float(raw), str(entry["unit"]), expect=si_unit)
    except UnitError as exc:
        raise ParameterError(f"{where}: {exc}") from None
    return ParamEntry(name, si, float(raw), str(entry["unit"]), str(entry.get("doc", "")),
                      str(entry.get("source", "")))


def _finite(where: str, x: float) -> None:
    if not math.isfinite(x):
        raise ParameterError(f"{where}: value {x} is not finite")


def _is_entry(x) -> bool:
    return isinstance(x, dict) and "value" in x and "unit" in x
