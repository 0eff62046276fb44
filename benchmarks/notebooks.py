"""Execute every notebook in notebooks/, report its wall time, optionally store its outputs.

    python benchmarks/notebooks.py            # time each notebook (goal: <= 60 s each here)
    python benchmarks/notebooks.py --write    # also save the executed notebooks (figures inline)
    python benchmarks/notebooks.py 03         # only notebooks whose name contains "03"

Each notebook runs in a temporary working directory (casadi JIT files and figures stay out of
the repository).
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import nbformat
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parents[1] / "notebooks"


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("match", nargs="?", default="")
    ap.add_argument("--write", action="store_true", help="store the executed notebook (with outputs)")
    args = ap.parse_args()
    worst = 0.0
    for path in sorted(ROOT.glob("*.ipynb")):
        if args.match not in path.name:
            continue
        nb = nbformat.read(path, as_version=4)
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": tmp}}).execute()
            wall = time.perf_counter() - t0
        worst = max(worst, wall)
        print(f"{path.name:40s} {wall:6.1f} s{'  (over the 60 s goal)' if wall > 60 else ''}")
        if args.write:
            for c in nb.cells:
                if c.cell_type == "code":
                    c.metadata.pop("execution", None)
            nbformat.write(nb, path)
    print(f"slowest: {worst:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
