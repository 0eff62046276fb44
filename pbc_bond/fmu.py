"""FMU export: see :mod:`pbc_bond.fmi` (this module keeps the old import path)."""
from __future__ import annotations

from .errors import FMUExportError
from .fmi import FMI_VERSIONS, PROVENANCE_FILE, export_fmu, pilot_run, series_names, si_base_exponents

__all__ = ["export_fmu", "FMUExportError", "PROVENANCE_FILE", "si_base_exponents", "series_names", "pilot_run",
           "FMI_VERSIONS"]
