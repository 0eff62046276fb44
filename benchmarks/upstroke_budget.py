"""Energy budget of the PBC's first upstroke per L2 (docs/reproduction.md §2.2), from
:func:`pbc_bond.models.pbc_prototype.upstroke_budget`.

    python benchmarks/upstroke_budget.py
"""
from __future__ import annotations

from pbc_bond.models import pbc_prototype as pp

L2_MM = (53.3, 66.0, 78.7, 91.4, 104.1, 116.8, 129.5, 142.2)


def main() -> None:
    rows = [pp.upstroke_budget(L2 / 1e3) for L2 in L2_MM]
    keys = list(rows[0])
    print(" ".join(f"{k:>15s}" for k in keys))
    for row in rows:
        print(" ".join(f"{row[k]:15.3f}" for k in keys))


if __name__ == "__main__":
    main()
