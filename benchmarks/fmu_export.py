"""Benchmark: FMU export and first simulation in FMPy, per catalogued model and FMI version.

    python benchmarks/fmu_export.py [--models boost,buck_boost,pbc_lossless,pbc_prototype] [--json]

For each model and FMI version: the wall time of ``pbc-bond export MODEL --fmu F --fmi V``'s
work (build, pilot run for the states' nominals, casadi code generation, gcc, packing), of the
first ``fmpy.simulate_fmu(F)`` with FMPy's defaults (a model whose export names an importer
setting runs with it), the number of FMU events, and how many of the outputs shared with
``pbc-bond run MODEL --csv`` end within 1e-3 of their range.  Prints the machine's load.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import tempfile
import time

import numpy as np


def one(name: str, version: int, work: str) -> dict:
    import fmpy
    from pbc_bond.fmi import export_fmu
    from pbc_bond.fmi.aliases import registry_aliases
    from pbc_bond.registry import catalog
    entry = catalog().get(name)
    values = entry.values()
    t0 = time.perf_counter()
    graph = entry.build(values)
    known = registry_aliases(entry, values, graph)
    path = export_fmu(graph, os.path.join(work, f"{name}{version}.fmu"), t_end=float(values["t_end"]),
                      tolerance=entry.export.tolerance, name=name, fmi_version=version,
                      output_interval=float(values["t_end"]) / entry.export.intervals,
                      note=entry.export.importer_note, aliases=known.aliases, structure=known.structure)
    export_s = time.perf_counter() - t0
    hint = re.search(r"output_interval=([0-9.e-]+)", entry.export.importer_note)
    t0 = time.perf_counter()
    res = fmpy.simulate_fmu(str(path), output_interval=float(hint.group(1)) if hint else None)
    sim_s = time.perf_counter() - t0
    events = len(fmpy.simulate_fmu(str(path), output=[], record_events=True,
                                   output_interval=float(hint.group(1)) if hint else None)["time"])
    run = entry.run(values).result
    peak: dict[str, float] = {}
    for n in run.names:
        peak[run.unit(n)] = max(peak.get(run.unit(n), 0.0), float(np.max(np.abs(run[n]))))
    shared = agree = 0
    for n in res.dtype.names[1:]:
        if n not in run or float(np.max(np.abs(run[n]))) <= 1e-9 * peak[run.unit(n)]:
            continue
        shared += 1
        agree += abs(res[n][-1] - run[n][-1]) <= 1e-3 * max(np.ptp(run[n]), 1e-300)
    return {"model": name, "fmi": version, "export_s": round(export_s, 1), "first_simulation_s": round(sim_s, 1),
            "samples_with_events": events, "shared": shared, "agree_1e-3_of_range": int(agree),
            "fmpy_defaults": hint is None}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--models", default="boost,buck_boost,pbc_lossless,pbc_prototype")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    load = os.getloadavg()
    rows = []
    with tempfile.TemporaryDirectory() as work:
        for name in a.models.split(","):
            for version in (2, 3):
                rows.append(one(name, version, work))
                if not a.json:
                    print(rows[-1], flush=True)
    out = {"load_before": [round(x, 2) for x in load], "load_after": [round(x, 2) for x in os.getloadavg()],
           "cores": os.cpu_count(), "rows": rows}
    print(json.dumps(out, indent=1) if a.json else f"load average before {out['load_before']}, after "
                                                    f"{out['load_after']} on {out['cores']} cores")


if __name__ == "__main__":
    main()
