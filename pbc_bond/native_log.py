"""What the C libraries under casadi (SUNDIALS' CVODES and IDAS) write to the process's stderr.

SUNDIALS reports through its own error handler straight to file descriptor 2 ("At t = ...,
mxstep steps taken before reaching tout", "the corrector convergence test failed
repeatedly"), bypassing Python's ``sys.stderr``.  On a run that succeeds these lines are noise;
on one that fails they are the solver's own account.  :func:`native_stderr` redirects fd 2 into
a temporary file around an integration; afterwards the SUNDIALS lines are kept on the returned
:class:`NativeLog` (shown on stderr only when :func:`show` is on: ``pbc-bond --debug``), and any
other line (a Python warning, another library) is written to stderr as it would have been.
"""
from __future__ import annotations

import os
import re
import sys
import tempfile
import threading
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Iterator

#: a line SUNDIALS (or casadi's SUNDIALS interface) writes
SUNDIALS_LINE = re.compile(r"CVODE|IDAS?\b|KINSOL|SUNDIALS|mxstep|\btout\b|error test failed|convergence test failed",
                           re.IGNORECASE)

_SHOW = False
#: fd 2 is one per process: one block redirects it at a time (a nested or concurrent block captures nothing
#: itself; its lines land in the outer block's file)
_REDIRECT = threading.Lock()


def show(flag: bool = True) -> None:
    """Whether captured SUNDIALS lines are also written to stderr (``pbc-bond --debug``)."""
    global _SHOW
    _SHOW = bool(flag)


@dataclass
class NativeLog:
    """The SUNDIALS lines one :func:`native_stderr` block captured."""

    lines: list[str] = field(default_factory=list)

    def summary(self) -> str:
        """``"SUNDIALS said (N lines): <last line>"``, or ``""`` if it said nothing."""
        if not self.lines:
            return ""
        return f"SUNDIALS said ({len(self.lines)} line{'s' if len(self.lines) > 1 else ''}): {self.lines[-1]}"


@contextmanager
def native_stderr() -> Iterator[NativeLog]:
    """Capture what C code writes to file descriptor 2 during the block.

    Examples
    --------
    >>> import os
    >>> with native_stderr() as log:
    ...     _ = os.write(2, b"[CVODES WARNING]  CVode\\n  At t = 0.1, mxstep steps taken before reaching tout.\\n")
    >>> log.summary()
    'SUNDIALS said (2 lines): At t = 0.1, mxstep steps taken before reaching tout.'
    """
    log = NativeLog()
    if not _REDIRECT.acquire(blocking=False):  # another thread redirects fd 2 now: its capture sees these lines
        yield log
        return
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):  # no usable fd 2 (an embedded interpreter): nothing to capture
        _REDIRECT.release()
        yield log
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield log
        finally:
            try:
                sys.stderr.flush()
            except (OSError, ValueError):
                pass
            finally:  # fd 2 comes back even if a Ctrl-C lands in the flush
                os.dup2(saved, 2)
                os.close(saved)
                _REDIRECT.release()
            tmp.seek(0)
            text = tmp.read().decode("utf-8", errors="replace")
            other = []
            for line in text.splitlines():
                (log.lines if SUNDIALS_LINE.search(line) else other).append(line.strip() if SUNDIALS_LINE.search(line)
                                                                            else line)
            log.lines = [ln for ln in log.lines if ln]
            passed = other + (log.lines if _SHOW else [])
            if passed:
                sys.stderr.write("\n".join(passed) + "\n")
                sys.stderr.flush()
