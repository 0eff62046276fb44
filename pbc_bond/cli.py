"""The ``pbc-bond`` command line.

The engine knows no model: each module named in ``pbc_bond.models.CLI_MODULES`` adds its
sub-commands through a ``register_cli(subparsers)`` function, and the model catalogue
(:mod:`pbc_bond.registry`) says which models exist.

Contract for a sub-command:

* declare every file it writes with :func:`output_option`: the path is checked (directory,
  permissions, file type) before the command computes anything, and the command writes it
  through :mod:`pbc_bond.io` (atomically);
* raise a :class:`~pbc_bond.errors.BondGraphError` (or :class:`UsageError`) for a user's slip: it
  becomes one line ``pbc-bond: error: ...`` and exit status 2 (``--debug`` shows the traceback);
* an interrupt (Ctrl-C) ends any command with ``pbc-bond: interrupted`` and status 130; what was
  not finished is not written;
* a search that stops before it converges (``optimise`` at its ``--max-wall-s`` or IPOPT's
  iteration limit) exits with status 3 (:data:`EXIT_NOT_CONVERGED`) and its first line of
  output starts with ``not converged:``.
"""
from __future__ import annotations

import argparse
import importlib
import sys
from typing import Iterable, Sequence

from .errors import BondGraphError
from .units import UnitError

#: exit status of a user error, and of an interrupt (128 + SIGINT)
EXIT_USER, EXIT_INTERRUPT, EXIT_INTERNAL = 2, 130, 1
#: exit status of a search stopped before it converged (its first output line: "not converged: ...")
EXIT_NOT_CONVERGED = 3


class UsageError(BondGraphError):
    """A combination of flags that cannot work together, or a flag's value a command refuses."""


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Help texts show each flag's default (once: a help that names its default keeps its own words)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        return text if "default" in text else super()._get_help_string(action)


def output_option(parser: argparse.ArgumentParser, flag: str, suffixes: Iterable[str] | None,
                  help: str, default: str | None = None, required: bool = False) -> None:
    """Add an output-file flag whose path :func:`main` checks before the command runs.

    Parameters
    ----------
    parser : argparse.ArgumentParser
    flag : str
        ``"--plot"``, ``"--csv"``, ...
    suffixes : iterable of str or None
        Allowed file types (``(".png", ".svg")``); ``None`` allows any.
    help : str
    default : str, optional
    required : bool
    """
    action = parser.add_argument(flag, default=default, metavar="FILE", help=help, required=required)
    outputs = parser.get_default("_outputs") or ()
    parser.set_defaults(_outputs=(*outputs, (action.dest, flag, None if suffixes is None else tuple(suffixes))))


def _number(kind, text: str, low: float, inclusive: bool, what: str):
    import math
    try:
        x = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not {'a whole number' if kind is int else 'a number'}") from None
    if not (math.isfinite(x) and (x >= low if inclusive else x > low)):
        raise argparse.ArgumentTypeError(f"{x} must be {what}")
    return x


def positive_int(text: str) -> int:
    """argparse type: a whole number >= 1."""
    return _number(int, text, 1, True, "at least 1")


def non_negative_int(text: str) -> int:
    """argparse type: a whole number >= 0."""
    return _number(int, text, 0, True, "0 or more")


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    return _number(float, text, 0.0, False, "a positive number")


def add_model_params(parser: argparse.ArgumentParser) -> None:
    """``--param NAME=VALUE`` (repeatable) and ``--params-file FILE.toml`` for a model command."""
    parser.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                        help="a model parameter: a bare number is SI as `pbc-bond params MODEL` lists it; a unit "
                             "suffix is converted (L2=91.4mm, p_supply=80psig); repeatable")
    parser.add_argument("--params-file", default=None, metavar="FILE.toml",
                        help="model parameters from a TOML file in the format of models/parameters/*.toml "
                             "(units converted at load; --param overrides it)")


def model_values(entry, args) -> dict:
    """The values a model command runs with: the model's defaults, then ``--params-file``, then
    ``--param`` (each parsed and checked by the registry)."""
    given: dict[str, object] = {}
    if args.params_file:
        given.update(entry.file_values(args.params_file))
    for item in args.param:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise UsageError(f"--param needs NAME=VALUE, got {item!r}")
        given[name.strip()] = value.strip()
    return entry.values(given)


def parser() -> argparse.ArgumentParser:
    from . import __version__
    ap = argparse.ArgumentParser(prog="pbc-bond", description="bond-graph models of energy converters",
                                 formatter_class=HelpFormatter)
    ap.add_argument("--version", action="version", version=f"pbc-bond {__version__}")
    ap.add_argument("--debug", action="store_true", help="show the Python traceback of an error")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    models = importlib.import_module("pbc_bond.models")
    for name in models.CLI_MODULES:
        importlib.import_module(f"pbc_bond.models.{name}").register_cli(_Subparsers(sub))
    return ap


class _Subparsers:
    """The sub-parser factory handed to ``register_cli``: every sub-command shows its defaults."""

    def __init__(self, sub) -> None:
        self._sub = sub

    def add_parser(self, name: str, **kw) -> argparse.ArgumentParser:
        kw.setdefault("formatter_class", HelpFormatter)
        if "help" in kw and "description" not in kw:
            kw["description"] = kw["help"]
        return self._sub.add_parser(name, **kw)


def _check_outputs(args) -> None:
    from .io import check_output_path
    options = vars(args)
    for dest, flag, suffixes in options.get("_outputs", ()):
        path = options.get(dest)
        if path:
            check_output_path(path, suffixes, what=flag)


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; returns the exit status (0 success, 2 user error, 130 interrupted)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    from .native_log import show
    show(debug)  # SUNDIALS' own messages reach stderr only with --debug
    try:
        args = parser().parse_args(argv)
        _check_outputs(args)
        from .interrupt import sigint_guard
        with sigint_guard():  # a Ctrl-C stops the command within a step, wherever it lands
            return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("pbc-bond: interrupted", file=sys.stderr)
        return EXIT_INTERRUPT
    except (BondGraphError, UnitError, OSError) as exc:
        if debug:
            raise
        print(f"pbc-bond: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USER
    except SystemExit:
        raise
    except Exception as exc:  # a bug, not a user error: still one line unless --debug
        if debug:
            raise
        print(f"pbc-bond: internal error: {type(exc).__name__}: {_one_line(exc)} "
              "(rerun with --debug for the traceback, and please report it)", file=sys.stderr)
        return EXIT_INTERNAL


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return " ".join(text.split())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
