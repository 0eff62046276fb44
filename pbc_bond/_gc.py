"""A pause of Python's garbage collector around allocation-heavy, acyclic work."""
from __future__ import annotations

import gc
from contextlib import contextmanager
from typing import Iterator


@contextmanager
def gc_paused() -> Iterator[None]:
    """Pause the cyclic garbage collector inside the block (restored as it was found).

    SCAP and DAE generation allocate ~10^6 small objects on a 10 000-section graph, none of
    them in reference cycles; the collector's passes over them cost up to 30 % of the time.
    """
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()
