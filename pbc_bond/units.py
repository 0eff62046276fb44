"""Units at the edges (parameter files, the command line).  The engine works in SI only.

Conversions and dimension checks go through `pint <https://pint.readthedocs.io>`_, created on
first use.  Two families are handled here before pint, because pint has no gauge units and the
thesis uses its own psi factor: ``psig`` (gauge psi, absolute Pa out) and ``psi``; the thesis's
helpers (Appendix B, ``psikpa``/``kpaPSI``) use 14.7 psi for atmosphere and 6.89475729 kPa/psi,
and :func:`psig_to_pa` / :func:`pa_to_psig` reproduce them exactly.

Unit strings follow pint's grammar with ``^`` for powers (``mm^2``, ``N s/m``, ``J/(kg K)``,
``kg/mm^3``, ``uF``, ``mohm``); ``"1"`` and ``""`` are dimensionless.  Offset units (``degC``,
``degF``, ``psig``) convert as offsets in both directions (:func:`to_si`, :func:`from_si`).
"""
from __future__ import annotations

import math
import re
from functools import lru_cache

PSI = 6894.75729  # Pa per psi (thesis Appendix B)
PSI_ATM = 14.7  # psi, the thesis's atmosphere in its gauge conversion

#: units pint does not know, or that must keep the thesis's factors: unit -> (SI of 1 unit, offset, SI unit)
_SPECIAL = {"psig": (PSI, PSI_ATM * PSI, "Pa"), "psi": (PSI, 0.0, "Pa")}

_NUMBER = re.compile(r"^\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*(.*?)\s*$")


class UnitError(ValueError):
    """A unit that is unknown, or of another dimension than the quantity needs."""


@lru_cache(maxsize=1)
def _registry():
    import pint
    return pint.UnitRegistry()


#: unit symbols as users write them: a symbol that differs from one of these only in case
#: (``MM`` for ``mm``, ``KPA`` for ``kPa``, ``Ms`` for ``ms``) is refused, not read as another unit
COMMON_SYMBOLS = ("m", "mm", "cm", "km", "um", "nm", "in", "ft", "s", "ms", "us", "ns", "min", "h", "Hz", "kHz",
                  "MHz", "kg", "g", "mg", "N", "kN", "mN", "Pa", "kPa", "MPa", "GPa", "hPa", "bar", "mbar", "psi",
                  "psig", "atm", "J", "kJ", "mJ", "W", "kW", "mW", "V", "mV", "kV", "uV", "A", "mA", "uA", "kA",
                  "ohm", "mohm", "kohm", "Mohm", "S", "mS", "uS", "F", "mF", "uF", "nF", "pF", "H", "mH", "uH",
                  "nH", "K", "degC", "degF", "rad", "deg", "rpm", "L", "mL", "C", "Wb", "mol", "percent", "MW", "GW",
                  "MJ", "GJ", "MN", "GHz", "mHz", "mK", "kWh")
_BY_LOWER: dict[str, list[str]] = {}
for _sym in COMMON_SYMBOLS:
    _BY_LOWER.setdefault(_sym.lower(), []).append(_sym)
_BY_LOWER["nm"] = ["nm", "N m"]  # "Nm" is a newton metre written without its space
_TOKEN = re.compile(r"[A-Za-z_]+")


def check_case(unit: str) -> None:
    """Refuse a unit written in the wrong case: each symbol that is not one of
    :data:`COMMON_SYMBOLS` but equals one of them ignoring case.

    Raises
    ------
    UnitError
        Naming the symbol and the spelling(s) meant (``'MM': did you mean 'mm'?``).
    """
    for tok in _TOKEN.findall(unit):
        if tok in COMMON_SYMBOLS:
            continue
        meant = _BY_LOWER.get(tok.lower())
        if meant:
            alts = " or ".join(f"'{unit.replace(tok, m)}'" for m in meant)
            raise UnitError(f"unit {unit!r}: '{tok}' is refused, units are case-sensitive (it would not be "
                            f"{meant[0]}); did you mean {alts}?")


@lru_cache(maxsize=None)
def _si(unit: str) -> tuple[float, float, str, str]:
    """``(factor, offset, dimensionality, SI unit text)`` of ``unit``: ``SI = value*factor + offset``."""
    if unit in _SPECIAL:
        factor, offset, si_unit = _SPECIAL[unit]
        return factor, offset, _si(si_unit)[2], si_unit
    text = unit.strip()
    if text in ("", "1", "-"):
        return 1.0, 0.0, "dimensionless", "1"
    check_case(text)
    ureg = _registry()
    try:
        # two points, so that an offset unit (degC, degF) converts as an offset: SI(0) is the offset
        q0 = ureg.Quantity(0.0, text.replace("^", "**")).to_base_units()
        q1 = ureg.Quantity(1.0, text.replace("^", "**")).to_base_units()
    except Exception as exc:  # pint raises several kinds (UndefinedUnitError, DefinitionSyntaxError...)
        raise UnitError(f"unknown unit {unit!r} ({type(exc).__name__}); write units as e.g. mm, mm^2, "
                        "kPa, psig, N s/m, J/(kg K), uF, degC") from None
    dim = str(q1.dimensionality)
    offset = float(q0.magnitude)
    return float(q1.magnitude) - offset, offset, dim, f"{q1.units:~}"


def dimension(unit: str) -> str:
    """The dimensionality of ``unit`` as pint writes it (``[length] ** 2``, ``dimensionless``)."""
    return _si(unit)[2]


def to_si(value: float, unit: str, expect: str | None = None) -> float:
    """Convert ``value`` in ``unit`` to SI (gauge ``psig`` becomes absolute Pa).

    Parameters
    ----------
    value : float
    unit : str
        The unit ``value`` is written in.
    expect : str, optional
        A unit of the dimension the quantity must have (``"m"``, ``"Pa"``, ``"m^2"``); a unit of
        another dimension raises :class:`UnitError`.

    Raises
    ------
    UnitError
        Unknown unit, or one of the wrong dimension (the message names both).
    """
    factor, offset, dim, _ = _si(unit)
    if expect is not None and dim != dimension(expect):
        raise UnitError(f"unit {unit!r} measures {si_unit(unit)}, but this quantity is in {expect} "
                        f"(a unit of another dimension: check the unit)")
    return value * factor + offset


def from_si(value, unit: str, expect: str | None = None):
    """Convert an SI ``value`` (a number or array) to ``unit``: the inverse of :func:`to_si`,
    offsets included (293.15 K is 20 degC, 652.9 kPa is 80 psig).

    Raises
    ------
    UnitError
        Unknown unit, or one of another dimension than ``expect``.
    """
    factor, offset, dim, _ = _si(unit)
    if expect is not None and dim != dimension(expect):
        raise UnitError(f"unit {unit!r} measures {si_unit(unit)}, but this quantity is in {expect} "
                        f"(a unit of another dimension: check the unit)")
    return (value - offset) / factor


def parse_quantity(text: str, unit: str) -> float:
    """A number with an optional unit suffix, as typed by a user, in SI.

    A bare number is taken as SI (``unit`` is the quantity's SI unit); ``"91.4mm"``,
    ``"80psig"``, ``"7 mm^2"`` are converted, and their dimension checked against ``unit``.

    Raises
    ------
    UnitError
        Not a number, an unknown unit, or a unit of another dimension.
    """
    m = _NUMBER.match(str(text))
    if m is None:
        raise UnitError(f"{text!r} is not a number (give e.g. 0.0914 in SI, or 91.4mm)")
    value, suffix = float(m.group(1)), m.group(2)
    if not math.isfinite(value):
        raise UnitError(f"{text!r} is not a finite number")
    if not suffix:
        return value
    return to_si(value, suffix, expect=unit)


#: SI units a value is reported in, by dimension (the first of a dimension wins)
_PREFERRED = ("1", "m", "m^2", "m^3", "kg", "s", "Hz", "N", "N/m", "N s/m", "Pa", "Pa s", "K", "J", "W",
              "J/(kg K)", "kg/m^3", "m/s^2", "m/s", "kg/s", "m^3/s", "V", "A", "ohm", "S", "F", "H", "N/m^1.5")


@lru_cache(maxsize=None)
def si_unit(unit: str) -> str:
    """The SI unit a value given in ``unit`` is held in (``"mm^2"`` -> ``"m^2"``, ``"uF"`` ->
    ``"F"``, ``"psig"`` -> ``"Pa"``)."""
    dim = dimension(unit)
    for u in _PREFERRED:
        if dimension(u) == dim:
            return u
    return _si(unit)[3]


def psig_to_pa(psig: float) -> float:
    """Gauge psi -> absolute Pa, as the thesis's ``psikpa``: (psi + 14.7) * 6.89475729 kPa."""
    return (psig + PSI_ATM) * PSI


def pa_to_psig(pa: float) -> float:
    """Absolute Pa -> gauge psi, as the thesis's ``kpaPSI``."""
    return pa / PSI - PSI_ATM


def pa_to_kpa(pa: float) -> float:
    """A pressure (difference) in Pa as kPa."""
    return pa * 1e-3
