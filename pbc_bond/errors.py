"""Exceptions raised by pbc-bond.

Every error names the element, port, bond or parameter at fault and says what to do.
"""
from __future__ import annotations


class BondGraphError(Exception):
    """Base class of all pbc-bond errors."""


class ConnectionError_(BondGraphError):
    """A port is unconnected, connected twice, or connected to a port of another domain."""


class ParameterError(BondGraphError):
    """An unknown, missing or out-of-range parameter."""


class CausalityError(BondGraphError):
    """The graph cannot be given a consistent causality (over-constrained, or a high-index DAE)."""


class SolverError(BondGraphError):
    """The integrator failed; the message says at what time and in which state."""


# public alias that does not shadow the builtin when imported with *
BondConnectionError = ConnectionError_


class OutputPathError(BondGraphError):
    """An output file cannot be written: a missing or read-only directory, a bad suffix, a device,
    or a failed write (the previous file is then left unchanged)."""


class FMUExportError(BondGraphError):
    """The graph has something an FMU built by casadi cannot carry (algebraic unknowns, a
    two-sided event), or the FMU could not be built; the message names the element or cause."""


class MissingDependencyError(BondGraphError):
    """A program or optional package the call needs is not installed (the message says how to
    install it)."""
