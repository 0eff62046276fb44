"""The ``pbc-bond`` command line.

The engine knows no model: each module named in ``pbc_bond.models.CLI_MODULES`` adds its
sub-commands through a ``register_cli(subparsers)`` function.
"""
from __future__ import annotations

import argparse
import importlib
import sys

from .errors import BondGraphError


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="pbc-bond", description="bond-graph models of energy converters")
    sub = ap.add_subparsers(dest="command", required=True)
    models = importlib.import_module("pbc_bond.models")
    for name in getattr(models, "CLI_MODULES", ()):
        importlib.import_module(f"pbc_bond.models.{name}").register_cli(sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except BondGraphError as exc:
        print(f"pbc-bond: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
