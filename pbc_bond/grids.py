"""Numbers as a reader sees them: evenly spaced grids whose points print short.

``numpy.linspace(0, 0.01, 2001)[3]`` is ``1.5000000000000002e-05``, one unit in the last
place from the ``1.5e-05`` a reader expects, and printed with every digit (the CSV writes the
shortest decimal that reads back as the same float, Python's ``repr``).  :func:`decimal_linspace`
gives each point as the nearest float to its 15-significant-digit decimal: the grid moves by at
most a few units in the last place and prints as the decimals it stands for.
"""
from __future__ import annotations

import numpy as np

#: significant digits a grid point keeps (a float carries 15 exactly)
GRID_DIGITS = 15


def decimal_linspace(start: float, stop: float, num: int) -> np.ndarray:
    """``numpy.linspace(start, stop, num)`` with each point rounded to :data:`GRID_DIGITS`
    significant digits (the ends are ``start`` and ``stop`` exactly).

    Examples
    --------
    >>> [repr(float(t)) for t in decimal_linspace(0.0, 0.01, 2001)[2:4]]
    ['1e-05', '1.5e-05']
    >>> [repr(float(x)) for x in decimal_linspace(0.0, 0.2, 6)]
    ['0.0', '0.04', '0.08', '0.12', '0.16', '0.2']
    """
    grid = np.linspace(start, stop, num)
    rounded = np.array([float(f"{x:.{GRID_DIGITS}g}") for x in grid.tolist()]) if num else grid
    if num:
        rounded[0], rounded[-1] = grid[0], grid[-1]
    # rounding to 15 digits keeps the order of points more than 1e-14 (relative) apart
    return rounded if num < 2 or np.all(np.diff(rounded) > 0) or start >= stop else grid
