"""The thesis's measured and simulated data (Table 3-3, Appendix B ``exp_tests``), shipped as CSV."""
from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

DATA = Path(__file__).with_name("data")


@dataclass(frozen=True)
class Table33Row:
    supply_psig: float
    L2_mm: float
    dP_sim_kPa: float
    dP_exp_kPa: float
    E_sim_J: float
    E_exp_J: float
    eta_sim_pct: float
    eta_exp_pct: float
    err_pct: float

    @property
    def recommended(self) -> bool:
        """The thesis's recommended operating range: 80 psig and 66-130 mm."""
        return self.supply_psig == 80 and 66.0 <= self.L2_mm <= 130.0


def _rows(name: str):
    with open(DATA / name) as fh:
        return list(csv.DictReader(line for line in fh if not line.startswith("#")))


def table_3_3() -> list[Table33Row]:
    """The 12 rows of Table 3-3."""
    return [Table33Row(*(float(r[k]) for k in r)) for r in _rows("table_3_3.csv")]


def exp_trials_80psig() -> dict[float, list[float]]:
    """Measured tank pressure rise (kPa) of each trial, by L2 (mm); missing trials dropped.

    The two 91.44 mm sets are merged (the thesis found no difference between the adjusters).
    """
    out: dict[float, list[float]] = {}
    for r in _rows("exp_tests_80psig.csv"):
        trials = [float(r[f"trial{i}"]) for i in range(1, 7) if r[f"trial{i}"].strip()]
        out.setdefault(float(r["L2_mm"]), []).extend(trials)
    return out
