"""Unit conversion at the edges.  The engine works in SI only.

The thesis's own helpers (Appendix B, ``psikpa``/``kpaPSI``) use 14.7 psi for atmosphere and
6.89475729 kPa/psi; :func:`psig_to_pa` and :func:`pa_to_psig` reproduce them exactly.
"""
from __future__ import annotations

PSI = 6894.75729  # Pa per psi (thesis Appendix B)
PSI_ATM = 14.7  # psi, the thesis's atmosphere in its gauge conversion

_FACTORS = {
    "1": 1.0, "": 1.0,
    "m": 1.0, "mm": 1e-3, "cm": 1e-2, "in": 0.0254, "inch": 0.0254,
    "m^2": 1.0, "mm^2": 1e-6, "m^3": 1.0, "mm^3": 1e-9, "cc": 1e-6, "L": 1e-3,
    "kg": 1.0, "g": 1e-3, "kg/mm^3": 1e9, "kg/m^3": 1.0,
    "s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9, "Hz": 1.0, "kHz": 1e3,
    "N": 1.0, "mN": 1e-3,
    "N/m": 1.0, "mN/mm": 1.0, "N s/m": 1.0, "mN s/mm": 1.0,
    "N/m^1.5": 1.0,
    "Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "bar": 1e5, "Pa s": 1.0,
    "K": 1.0, "J/(kg K)": 1.0, "m/s^2": 1.0, "mm/s^2": 1e-3,
    "V": 1.0, "mV": 1e-3, "A": 1.0, "ohm": 1.0, "mohm": 1e-3, "Mohm": 1e6, "S": 1.0, "F": 1.0, "uF": 1e-6, "nF": 1e-9, "pF": 1e-12, "H": 1.0, "uH": 1e-6, "mH": 1e-3,
    "deg": 3.141592653589793 / 180.0, "rad": 1.0,
}


def to_si(value: float, unit: str) -> float:
    """Convert ``value`` in ``unit`` to SI.  Gauge psi (``psig``) becomes absolute Pa.

    Raises
    ------
    KeyError
        With the list of known units, if ``unit`` is not one of them.
    """
    if unit == "psig":
        return psig_to_pa(value)
    if unit == "psi":
        return value * PSI
    if unit not in _FACTORS:
        raise KeyError(f"unknown unit {unit!r}; known: {sorted(_FACTORS)} and 'psig', 'psi'")
    return value * _FACTORS[unit]


def psig_to_pa(psig: float) -> float:
    """Gauge psi -> absolute Pa, as the thesis's ``psikpa``: (psi + 14.7) * 6.89475729 kPa."""
    return (psig + PSI_ATM) * PSI


def pa_to_psig(pa: float) -> float:
    """Absolute Pa -> gauge psi, as the thesis's ``kpaPSI``."""
    return pa / PSI - PSI_ATM


def pa_to_kpa(pa: float) -> float:
    return pa * 1e-3
