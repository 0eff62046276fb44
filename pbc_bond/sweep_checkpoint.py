"""A sweep's checkpoint: the points that finished, rewritten atomically as chunks finish.

The file is JSON (written through :func:`pbc_bond.io.write_json`, so a kill while it is
written leaves the previous version whole)::

    {"kind": "pbc-bond sweep checkpoint", "version": 1, "sweep": "<digest>", "n_points": N,
     "n_values": K, "done": {"<index>": [values or null for NaN], ...},
     "failed": {"<index>": "error", ...}}

``sweep`` is a digest of everything that decides the values (the full parameter vector of
every point, the outputs, the time span, the tolerances): a checkpoint of another sweep is
refused by name instead of being mixed in.
"""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Sequence

import numpy as np

from .errors import ParameterError
from .io import check_output_path, write_json

KIND = "pbc-bond sweep checkpoint"


def sweep_digest(P: np.ndarray, outputs: Sequence[str], t_end: float, **options) -> str:
    """A digest of what decides a sweep's values (grid, outputs, time span, options)."""
    h = hashlib.sha256(np.ascontiguousarray(P, dtype=float).tobytes())
    h.update(json.dumps({"shape": list(P.shape), "outputs": list(outputs), "t_end": float(t_end),
                         **{k: (None if v is None else float(v)) for k, v in sorted(options.items())}},
                        sort_keys=True).encode())
    return h.hexdigest()


class Checkpoint:
    """The finished points of one sweep, kept in a file (see the module docstring)."""

    def __init__(self, path: Path, digest: str, n: int, done: dict[int, list], failed: dict[int, str]) -> None:
        self.path, self.digest, self.n = path, digest, n
        self._done, self._failed = done, failed

    @classmethod
    def open(cls, path, P: np.ndarray, outputs: Sequence[str], t_end: float, **options) -> "Checkpoint":
        """Read ``path`` if it exists (it must be this sweep's), else start an empty one."""
        target = check_output_path(path, (".json",), what="--resume")
        digest = sweep_digest(P, outputs, t_end, **options)
        n = P.shape[1]
        if not os.path.exists(target):
            return cls(target, digest, n, {}, {})
        try:
            data = json.loads(Path(target).read_text())
        except (OSError, ValueError) as exc:
            raise ParameterError(f"--resume {str(path)!r}: not a readable sweep checkpoint ({exc}); "
                                 "remove it or give another file") from None
        if not isinstance(data, dict) or data.get("kind") != KIND:
            raise ParameterError(f"--resume {str(path)!r}: not a pbc-bond sweep checkpoint; remove it or give another file")
        if data.get("sweep") != digest or data.get("n_points") != n:
            raise ParameterError(f"--resume {str(path)!r}: the checkpoint belongs to another sweep (grid, outputs, "
                                 "time span or tolerances differ); remove it or give another file")
        done = {int(k): v for k, v in data.get("done", {}).items()}
        failed = {int(k): str(v) for k, v in data.get("failed", {}).items()}
        return cls(target, digest, n, done, failed)

    def done(self) -> np.ndarray:
        """Mask of the points already evaluated (values or a recorded failure)."""
        m = np.zeros(self.n, bool)
        m[list(self._done)] = True
        return m

    def todo(self) -> np.ndarray:
        """Indices of the points still to run, in grid order."""
        return np.flatnonzero(~self.done())

    def values(self, n_values: int) -> np.ndarray:
        """``(n_values, n_points)``: the recorded values (NaN where none)."""
        Y = np.full((n_values, self.n), np.nan)
        for i, v in self._done.items():
            Y[:, i] = [np.nan if x is None else x for x in v]
        return Y

    def failures(self) -> list[tuple[int, str]]:
        return sorted(self._failed.items())

    def record(self, indices: Sequence[int], values: np.ndarray, failures: Sequence[tuple[int, str]]) -> None:
        """Add finished points (columns of ``values``) and rewrite the file atomically."""
        for j, i in enumerate(indices):
            self._done[int(i)] = [None if not np.isfinite(x) else float(x) for x in np.asarray(values)[:, j]]
        for i, err in failures:
            self._failed[int(i)] = err
        write_json(self.path, {"kind": KIND, "version": 1, "sweep": self.digest, "n_points": self.n,
                               "n_values": len(next(iter(self._done.values()), [])),
                               "done": {str(i): v for i, v in sorted(self._done.items())},
                               "failed": {str(i): e for i, e in sorted(self._failed.items())}}, what="--resume")
