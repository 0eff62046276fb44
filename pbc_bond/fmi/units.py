"""SI units as an FMU declares them: a unit name and its ``<BaseUnit>`` exponents."""
from __future__ import annotations

import math

#: pint's base units -> the attributes of an FMI ``<BaseUnit>``
_FMI_BASE = {"kilogram": "kg", "meter": "m", "second": "s", "ampere": "A", "kelvin": "K", "mole": "mol",
             "candela": "cd", "radian": "rad"}
_DIMENSIONLESS = {"1", "ratio", ""}


def si_base_exponents(unit: str) -> dict[str, int] | None:
    """SI base-unit exponents of a coherent SI unit (``"J/(kg K)"``, ``"m^3/s"``, ``"N s/m"``),
    through the units layer (pint).

    Returns ``None`` for a string that is not a unit, or not a coherent SI one (``"?"``,
    ``"effort"``, ``"mm"``); ``{}`` for a dimensionless unit.
    """
    text = unit.strip()
    if text in _DIMENSIONLESS:
        return {}
    from ..units import _registry
    try:
        q = _registry().Quantity(1.0, text.replace("^", "**")).to_base_units()
    except Exception:  # pint raises several kinds (UndefinedUnitError, DefinitionSyntaxError...)
        return None
    items = dict(q.unit_items())
    if not math.isclose(q.magnitude, 1.0, rel_tol=1e-12) or not set(items) <= set(_FMI_BASE):
        return None
    return {_FMI_BASE[b]: int(round(e)) for b, e in items.items() if round(e)}


def fmi_unit(unit: str) -> str | None:
    """The unit name to write into the FMU (``"1"`` for dimensionless), or None if not SI."""
    if si_base_exponents(unit) is None:
        return None
    return "1" if unit.strip() in _DIMENSIONLESS else unit.strip()
