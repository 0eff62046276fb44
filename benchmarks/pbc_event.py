"""One 80 psig, L2 = 91.4 mm reclamation event (dynamic check valve): wall time, steps, RHS and
Jacobian evaluations, with and without JIT; and the whole Table 3-3 run.

    python benchmarks/pbc_event.py [--json] [--jit]
"""
from __future__ import annotations

import argparse
import json
import time

from pbc_bond import Model, simulate
from pbc_bond.models import pbc_prototype as pp
from pbc_bond.models import table33
from pbc_bond.units import psig_to_pa


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--jit", action="store_true", help="also time a gcc-compiled DAE")
    a = ap.parse_args()
    out = {}
    variants = [("interpreted", False)] + ([("jit", True)] if a.jit else [])
    for name, jit in variants:
        m = Model(pp.build(), jit=jit)
        params = {"p_supply": psig_to_pa(80), "p_tank0": psig_to_pa(80), "L2": 0.09144, "b": 0.26}
        simulate(m, 0.4, n_out=801, params=params)  # warm-up (builds the integrator)
        t0 = time.perf_counter()
        reps = 5
        for _ in range(reps):
            res = simulate(m, 0.4, n_out=801, params=params)
        out[name] = {"event_wall_s": (time.perf_counter() - t0) / reps, **{k: res.stats.get(k) for k in
                     ("nsteps", "nfevals", "njevals", "nlinsetups", "netfails")}}
    t0 = time.perf_counter()
    table33.run_table()
    out["table33_wall_s"] = time.perf_counter() - t0
    print(json.dumps(out, indent=2) if a.json else "\n".join(f"{k}: {v}" for k, v in out.items()))


if __name__ == "__main__":
    main()
