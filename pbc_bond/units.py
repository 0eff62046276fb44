"""Units at the edges (parameter files, the command line).  The engine works in SI only.

Conversions and dimension checks go through `pint <https://pint.readthedocs.io>`_, created on
first use.  Two families are handled here before pint, because pint has no gauge units and the
thesis uses its own psi factor: ``psig`` (gauge psi, absolute Pa out) and ``psi``; the thesis's
helpers (Appendix B, ``psikpa``/``kpaPSI``) use 14.7 psi for atmosphere and 6.89475729 kPa/psi,
and :func:`psig_to_pa` / :func:`pa_to_psig` reproduce them exactly.

Unit strings follow pint's grammar with ``^`` for powers (``mm^2``, ``N s/m``, ``J/(kg K)``,
``kg/mm^3``, ``uF``, ``mohm``); ``"1"`` and ``""`` are dimensionless.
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


@lru_cache(maxsize=None)
def _si(unit: str) -> tuple[float, float, str, str]:
    """``(factor, offset, dimensionality, SI unit text)`` of ``unit``: ``SI = value*factor + offset``."""
    if unit in _SPECIAL:
        factor, offset, si_unit = _SPECIAL[unit]
        return factor, offset, _si(si_unit)[2], si_unit
    text = unit.strip()
    if text in ("", "1", "-"):
        return 1.0, 0.0, "dimensionless", "1"
    ureg = _registry()
    try:
        q = ureg.Quantity(1.0, text.replace("^", "**")).to_base_units()
    except Exception as exc:  # pint raises several kinds (UndefinedUnitError, DefinitionSyntaxError...)
        raise UnitError(f"unknown unit {unit!r} ({type(exc).__name__}); write units as e.g. mm, mm^2, "
                        "kPa, psig, N s/m, J/(kg K), uF") from None
    dim = str(q.dimensionality)
    return float(q.magnitude), 0.0, dim, f"{q.units:~}"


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
