"""The one writer of every file pbc-bond produces (figures, JSON, CSV, netlists, FMUs).

Contract
--------
* :func:`check_output_path` validates a target *before* any computation: the directory
  exists and is writable, the target is not a directory or a device, and its suffix is
  one of those allowed.  It raises a one-line :class:`~pbc_bond.errors.OutputPathError`
  naming the path, the flag (or argument) and what to do.
* :func:`atomic_write` writes to a temporary file in the target's directory, flushes and
  fsyncs it, then ``os.replace``\\ s the target.  On any failure (a full disk, an exception
  in the caller's block, an interrupt -- also one seen earlier and swallowed by a library,
  :func:`~pbc_bond.interrupt.refuse_if_interrupted`) the previous file is left byte-identical, the
  temporary file is removed and an error is raised; nothing is ever half-written.
* :func:`write_text`, :func:`write_json`, :func:`write_bytes` and :func:`save_figure` are the
  helpers every writer in the project goes through.
* :func:`provenance` is the block every JSON, CSV header and FMU carries.
"""
from __future__ import annotations

import json
import math
import os
import platform
import stat
import tempfile
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

from .errors import OutputPathError
from .interrupt import refuse_if_interrupted


def _suffix_ok(path: Path, suffixes: Iterable[str]) -> bool:
    name = path.name.lower()
    return any(name.endswith(s.lower() if s.startswith(".") else "." + s.lower()) for s in suffixes)


def check_output_path(path: str | os.PathLike, suffixes: Iterable[str] | None = None,
                      what: str = "--plot") -> Path:
    """Validate an output target before anything is computed; return it as a ``Path``.

    Parameters
    ----------
    path : str or PathLike
        The file to be written.
    suffixes : iterable of str, optional
        Allowed endings (``".png"``, ``"svg"``, ``".tar.gz"``), compared case-insensitively.
        ``None`` allows any.
    what : str
        The flag or argument that named the path, used in the message (``"--plot"``,
        ``"to_csv(path)"``).

    Raises
    ------
    OutputPathError
        The directory is missing or not writable, the target is a directory or not a regular
        file (``/dev/full``), an existing target is read-only, or the suffix is not allowed.
    """
    p = Path(os.fspath(path)).expanduser()
    if not p.name or p.name in (".", ".."):
        raise OutputPathError(f"{what} {str(path)!r}: not a file name; give a file such as out.png")
    if suffixes is not None:
        allowed = list(suffixes)
        if not _suffix_ok(p, allowed):
            raise OutputPathError(f"{what} {str(path)!r}: unsupported file type; use one of "
                                  + ", ".join(s if s.startswith(".") else "." + s for s in allowed))
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise OutputPathError(f"{what} {str(path)!r}: directory {str(parent)!r} does not exist; "
                              "create it or choose another path")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputPathError(f"{what} {str(path)!r}: directory {str(parent)!r} is not writable; "
                              "choose another path")
    if p.exists() or p.is_symlink():
        target = Path(os.path.realpath(p))
        if target.is_dir():
            raise OutputPathError(f"{what} {str(path)!r}: is a directory; give a file name inside it")
        if not target.is_file():
            raise OutputPathError(f"{what} {str(path)!r}: is not a regular file (a device or pipe); "
                                  "give a file path")
        if not os.access(target, os.W_OK):
            raise OutputPathError(f"{what} {str(path)!r}: the existing file is read-only; "
                                  "remove it or choose another path")
    return p


def _new_file_mode(target: Path) -> int:
    """The permission bits the written file gets: those of the file it replaces, else umask's."""
    try:
        return stat.S_IMODE(target.stat().st_mode)
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


@contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "w", encoding: str | None = "utf-8",
                 what: str = "output") -> Iterator[IO[Any]]:
    """Open a temporary file next to ``path``; on success replace ``path`` with it atomically.

    Parameters
    ----------
    path : str or PathLike
        The target (checked with :func:`check_output_path`; a symlink is written through to
        the file it points at).
    mode : {"w", "wb"}
        Text or binary.
    encoding : str, optional
        Text encoding (ignored in binary mode).
    what : str
        Names the flag/argument in error messages.

    Yields
    ------
    file object
        Write to it; do not close it.

    Raises
    ------
    OutputPathError
        The target is not writable, or the write failed (``ENOSPC`` and other ``OSError``\\ s);
        the previous file is unchanged and no temporary file is left behind.  An exception
        raised inside the ``with`` block propagates unchanged, with the same guarantee.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_write: mode must be 'w' or 'wb', not {mode!r}")
    p = check_output_path(path, what=what)
    target = Path(os.path.realpath(p))
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    except OSError as exc:
        raise OutputPathError(f"{what} {str(path)!r}: cannot create a file in {str(target.parent)!r}"
                              f" ({exc.strerror}); choose another path") from None
    try:
        with os.fdopen(fd, mode, **({} if "b" in mode else {"encoding": encoding})) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        refuse_if_interrupted()  # a Ctrl-C seen while the file was made: keep the previous one
        os.chmod(tmp, _new_file_mode(target))
        os.replace(tmp, target)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(exc, OSError) and not isinstance(exc, OutputPathError):
            raise OutputPathError(f"{what} {str(path)!r}: write failed ({exc.strerror or exc}); "
                                  "the previous file, if any, is unchanged") from exc
        raise
    _fsync_dir(target.parent)


def _fsync_dir(directory: Path) -> None:
    """Make the rename durable where the platform allows (best effort)."""
    try:
        dfd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(dfd)
    except OSError:
        pass
    finally:
        os.close(dfd)


def write_text(path: str | os.PathLike, text: str, what: str = "output") -> Path:
    """Write ``text`` to ``path`` atomically; returns the path."""
    with atomic_write(path, "w", what=what) as fh:
        fh.write(text)
    return Path(path)


def write_bytes(path: str | os.PathLike, data: bytes, what: str = "output") -> Path:
    """Write ``data`` to ``path`` atomically; returns the path."""
    with atomic_write(path, "wb", what=what) as fh:
        fh.write(data)
    return Path(path)


def write_json(path: str | os.PathLike, obj: Any, indent: int = 2, what: str = "--json") -> Path:
    """Serialise ``obj`` (numpy scalars/arrays allowed) and write it atomically.

    The object is serialised completely before the file is touched, so an unserialisable
    value leaves the previous file unchanged.
    """
    text = json.dumps(obj, indent=indent, default=_json_default) + "\n"
    return write_text(path, text, what=what)


def _json_default(value: Any) -> Any:
    import numpy as np
    if isinstance(value, (np.ndarray, np.generic)):
        return value.tolist()
    if isinstance(value, (set, frozenset)):
        return sorted(value)
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    raise TypeError(f"cannot write {type(value).__name__} {value!r} to JSON")


def save_figure(fig, path: str | os.PathLike, what: str = "--plot", close: bool = True,
                **savefig_kw: Any) -> Path:
    """Save a matplotlib figure atomically; the format follows the suffix of ``path``.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or PathLike
        ``.png``, ``.svg``, ``.pdf``, ... (any format matplotlib's ``savefig`` knows).
    close : bool
        Close the figure afterwards (frees its memory under pyplot).
    **savefig_kw
        Passed to ``fig.savefig`` (``dpi``, ``bbox_inches``, ...).
    """
    fmt = Path(os.fspath(path)).suffix.lstrip(".").lower() or None
    supported = fig.canvas.get_supported_filetypes()
    if fmt not in supported:
        raise OutputPathError(f"{what} {str(path)!r}: matplotlib cannot write this file type; use one of "
                              + ", ".join("." + s for s in sorted(supported)))
    try:
        with atomic_write(path, "wb", what=what) as fh:
            fig.savefig(fh, format=fmt, **savefig_kw)
    finally:
        if close:
            import matplotlib.pyplot as plt
            plt.close(fig)
    return Path(path)


FIGURE_SUFFIXES = (".png", ".svg", ".pdf", ".jpg", ".jpeg", ".eps", ".ps", ".tif", ".tiff", ".webp")
"""Suffixes :func:`check_output_path` should allow for a figure (formats matplotlib's Agg writes)."""


def _si(value: Any) -> Any:
    """A parameter value as a JSON-safe SI number (non-numbers kept as strings)."""
    from .element import Parameter
    from .params import ParamEntry
    if isinstance(value, ParamEntry):
        value = value.value
    elif isinstance(value, Parameter):
        value = value.default
    if isinstance(value, bool):
        return value
    try:
        f = float(value)
    except (TypeError, ValueError):
        return _jsonable(value)
    return f if math.isfinite(f) else str(f)


def _jsonable(value: Any) -> Any:
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else str(value)
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    import numpy as np
    if isinstance(value, (np.ndarray, np.generic)):
        return _jsonable(value.tolist())
    return repr(value)


def provenance(model_name: str, options: Mapping[str, Any] | None = None,
               parameters: Mapping[str, Any] | None = None) -> dict:
    """What produced an output: versions, model, options and parameter values (SI).

    Returns
    -------
    dict
        ``{"pbc_bond": version, "casadi": version, "python": version, "model": name,
        "options": {...}, "parameters": {name: SI float}}``, JSON-serialisable.
    """
    from . import __version__
    try:
        import casadi
        casadi_version = casadi.__version__
    except ImportError:  # pragma: no cover - casadi is a hard dependency
        casadi_version = "unavailable"
    return {
        "pbc_bond": __version__,
        "casadi": casadi_version,
        "python": platform.python_version(),
        "model": str(model_name),
        "options": _jsonable(dict(options or {})),
        "parameters": {str(k): _si(v) for k, v in dict(parameters or {}).items()},
    }
