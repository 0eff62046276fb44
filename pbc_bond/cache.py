"""The one cache of compiled models.

Compiling a model (building its DAE, integrators and, with JIT, C code) is the expensive step a
sweep, a fit or a table of runs wants to do once.  Models keep their compiled forms here, keyed
by what determines them (the model's name and its structural options), instead of in module
globals: one place to see what is cached, and one call to drop it (:func:`clear`, e.g. after a
parameter file changed, or in a test that needs a fresh compile).
"""
from __future__ import annotations

from typing import Callable, Hashable, TypeVar

T = TypeVar("T")

_COMPILED: dict[Hashable, object] = {}


def compiled(key: Hashable, factory: Callable[[], T]) -> T:
    """The object cached under ``key``, made by ``factory()`` on first use."""
    if key not in _COMPILED:
        _COMPILED[key] = factory()
    return _COMPILED[key]  # type: ignore[return-value]


def clear(prefix: Hashable | None = None) -> int:
    """Drop cached models (all, or those whose key is ``prefix`` or a tuple starting with it);
    returns how many were dropped."""
    keys = [k for k in _COMPILED
            if prefix is None or k == prefix or (isinstance(k, tuple) and k and k[0] == prefix)]
    for k in keys:
        del _COMPILED[k]
    return len(keys)


def cached_keys() -> list[Hashable]:
    """What is cached now."""
    return list(_COMPILED)
