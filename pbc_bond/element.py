"""Elements, ports and parameters: the vocabulary every component is written in.

An :class:`Element` declares

* its ports (each with a :class:`~pbc_bond.domains.Domain`),
* its parameters (:class:`Parameter`: default, SI unit, allowed range),
* the causalities it accepts (the SCAP rules: fixed, preferred, propagation),
* its constitutive law, written in :meth:`Element.law` against a :class:`LawContext`
  for whatever causality it was given,
* its role in the energy ledger (``source``, ``storage``, ``dissipator``, ``conserving``).

Sign convention: inside a law every port variable is seen in the *power-in* convention
(flow positive into the element), whatever the direction the user drew the bond in; the
engine applies the bond's orientation.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Hashable, Mapping, NamedTuple, Protocol

import casadi as cs

from .domains import Domain
from .errors import ParameterError

#: the element imposes the effort on this port (it receives the flow)
EFFORT_OUT = "effort_out"
#: the element imposes the flow on this port (it receives the effort)
FLOW_OUT = "flow_out"


def opposite(c: str) -> str:
    return FLOW_OUT if c == EFFORT_OUT else EFFORT_OUT


class CausalConflict(Exception):
    """Raised by an element's propagation rule; the engine turns it into a CausalityError."""


class Port(NamedTuple):
    """A power port of an element (a named tuple: graphs of 10 000 sections create 100 000 of
    them, and a frozen dataclass costs several times more to create)."""

    name: str
    domain: Domain


_PORTS: dict[tuple[str, int], Port] = {}


def _shared(name: str, domain: Domain) -> Port | None:
    hit = _PORTS.get((name, id(domain)))
    return hit if hit is not None and hit.domain is domain else None


def _interned(p: Port) -> Port:
    """One shared :class:`Port` per (name, domain): ports are immutable, and a 10 000-section
    graph would otherwise keep 100 000 equal ones alive for the garbage collector to scan."""
    hit = _shared(p.name, p.domain)
    if hit is None:
        hit = _PORTS[(p.name, id(p.domain))] = p
    return hit


def port(name: str, domain: Domain) -> Port:
    """The shared :class:`Port` ``(name, domain)`` (what ``Port(name, domain)`` gives, without
    creating a new one each time)."""
    return _shared(name, domain) or _interned(Port(name, domain))


@dataclass(frozen=True)
class Parameter:
    """A parameter declaration.

    Attributes
    ----------
    name : str
    default : float or None
        ``None`` means the user must give it.
    unit : str
        SI unit (documentation; values are SI).
    bounds : (float, float)
        Closed allowed range, checked before every simulation.
    doc : str
    """

    name: str
    default: float | None = None
    unit: str = "1"
    bounds: tuple[float, float] = (-math.inf, math.inf)
    doc: str = ""


ParamValue = Any  # float, int, or a casadi SX expression of graph-level parameters


class LawContext(Protocol):
    """What an element's law can ask the engine for (implemented in :mod:`pbc_bond.equations`)."""

    t: cs.SX

    def causality(self, port: str) -> str: ...
    def e(self, port: str) -> cs.SX: ...
    def f(self, port: str) -> cs.SX: ...
    def set_e(self, port: str, expr: cs.SX) -> None: ...
    def set_f(self, port: str, expr: cs.SX) -> None: ...
    def set_e_derivative(self, port: str, quantity: cs.SX) -> None: ...
    def set_f_derivative(self, port: str, quantity: cs.SX) -> None: ...
    def sign(self, port: str) -> int: ...
    def param(self, name: str) -> cs.SX: ...
    def state(self, name: str, initial: cs.SX, nominal: float | cs.SX | None = None) -> cs.SX: ...
    def der(self, name: str, expr: cs.SX) -> None: ...
    def ref(self, name: str) -> cs.SX: ...
    def energy(self, expr: cs.SX) -> None: ...
    def output(self, name: str, expr: cs.SX) -> None: ...
    def event(self, indicator: cs.SX, reset: Mapping[str, cs.SX], direction: int = -1,
              name: str = "") -> None: ...


#: id(PARAMS tuple) -> (the tuple, {name: Parameter}); the tuple is kept so its id stays unique
_PARAM_INDEX: dict[int, tuple[tuple[Parameter, ...], dict[str, Parameter]]] = {}


class Element:
    """Base class of all bond-graph elements.

    Subclasses set :attr:`kind`, :attr:`role`, :attr:`PARAMS` and implement :meth:`port_list`,
    :meth:`law` and the causality hooks.

    Parameters
    ----------
    name : str
        Unique name in its graph.
    **params
        Parameter values (SI floats or casadi expressions of graph-level parameters).
    """

    kind: str = "element"
    role: str = "conserving"  # source | storage | dissipator | conserving
    PARAMS: tuple[Parameter, ...] = ()
    #: ``{name: Port}``, built on first use of :attr:`ports` (a class default, not an instance
    #: ``__dict__`` entry: reading ``__dict__`` would make Python 3.11+ materialise one dict
    #: per element, which the garbage collector then scans on every full collection)
    _ports_cache: dict[str, Port] | None = None

    def __init__(self, name: str, **params: ParamValue) -> None:
        if not name or "/" in name:
            raise ValueError(f"invalid element name {name!r}")
        self.name = name
        self.values: dict[str, ParamValue] = {}
        if params:
            self.set(**params)

    # ---------------------------------------------------------------- parameters
    @property
    def parameters(self) -> dict[str, Parameter]:
        """``{name: Parameter}`` of :attr:`PARAMS`, one dict per distinct PARAMS tuple (shared
        by all elements of a class; fields that set their own PARAMS get their own)."""
        params = self.PARAMS
        hit = _PARAM_INDEX.get(id(params))
        if hit is None or hit[0] is not params:
            hit = _PARAM_INDEX[id(params)] = (params, {p.name: p for p in params})
        return hit[1]

    def set(self, **params: ParamValue) -> "Element":
        """Set parameter values; unknown names raise a :class:`ParameterError`."""
        known = self.parameters
        for k, v in params.items():
            if k not in known:
                raise ParameterError(
                    f"element '{self.name}' ({self.kind}) has no parameter '{k}'; "
                    f"its parameters are: {', '.join(known) or '(none)'}"
                )
            self.values[k] = v
        return self

    def value_of(self, pname: str) -> ParamValue:
        """The value set for ``pname`` or its default; error if neither exists."""
        if pname in self.values:
            return self.values[pname]
        d = self.parameters[pname].default
        if d is None:
            p = self.parameters[pname]
            raise ParameterError(
                f"parameter '{self.name}.{pname}' ({p.doc or p.unit}) has no value and no default; "
                f"give it when creating '{self.name}' or with params={{'{self.name}.{pname}': ...}} "
                f"(allowed range {list(p.bounds)} {p.unit})"
            )
        return d

    # ---------------------------------------------------------------- ports
    def port_list(self) -> list[Port]:
        raise NotImplementedError

    @property
    def ports(self) -> dict[str, Port]:
        """``{name: Port}`` from :meth:`port_list`, cached (call :meth:`_ports_changed` when
        the port list changes; copies start without the cache)."""
        cache = self._ports_cache
        if cache is None:
            cache = self._ports_cache = {p.name: _interned(p) for p in self.port_list()}
        return cache

    def _ports_changed(self) -> None:
        self._ports_cache = None

    def _port_added(self, port: Port) -> None:
        """Keep the cached port dict in step with one new port (cheaper than rebuilding it);
        ``port`` must come from :func:`port` (shared)."""
        cache = self._ports_cache
        if cache is not None:
            cache[port.name] = port

    def __copy__(self) -> "Element":
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        new._ports_changed()  # a copy may get another domain or more ports
        return new

    # ---------------------------------------------------------------- causality (SCAP)
    def fixed_causality(self) -> dict[str, str]:
        """Ports whose causality is imposed by the element (sources, fixed-causality laws)."""
        return {}

    def preferred_causality(self) -> dict[str, str]:
        """Integral causality of storages."""
        return {}

    def arbitrary_causality(self) -> dict[str, str]:
        """What to pick for a free port (resistors): default imposes the flow (admittance form)."""
        return {}

    def propagate(self, assigned: dict[str, str | None]) -> dict[str, str]:
        """Causalities forced by those already assigned (junction, TF, GY rules).

        Raises
        ------
        CausalConflict
            If the assignment violates the element's constraint.
        """
        return {}

    def accepts_derivative(self) -> bool:
        """Whether a storage can take derivative causality (needs an invertible law)."""
        return False

    # ---------------------------------------------------------------- analogue hooks
    def reflected(self, modulus: ParamValue, domain: Domain) -> "Element":
        """This element seen through a transformer ``e1 = modulus * e2`` from the other side.

        Used by :func:`pbc_bond.analogue.analogue` to move a mechanical body behind its
        piston area ``A`` into the volume-flow domain (``m -> m/A^2``, ``b -> b/A^2``, ...).
        Elements that can be reflected override this; the default refuses.
        """
        raise NotImplementedError(f"element '{self.name}' ({self.kind}) has no rule to be reflected "
                                  "through a transformer")

    def _copy_in(self, domain: Domain, **values: ParamValue) -> "Element":
        """A shallow copy with ``domain`` and some parameter values replaced (for the hooks)."""
        import copy
        new = copy.copy(self)
        new.values = dict(self.values)
        new.values.update(values)
        if hasattr(self, "_ports"):
            new._ports = list(self._ports)
        new.domain = domain
        return new

    # ---------------------------------------------------------------- law
    def law(self, ctx: LawContext) -> None:
        raise NotImplementedError

    def batch_signature(self) -> Hashable | None:
        """What must be equal for elements of this class to share one vectorised law call.

        ``None`` (the default): the law is always called element by element.  A class whose
        law is elementwise (casadi operations only, no Python branching on values, row ``j``
        of every output depending on row ``j`` of the inputs alone: the engine derives a
        batch's dependencies from its first row) returns a hashable of whatever changes the
        law's structure (which optional laws are set...);
        the engine adds the causality, bond orientations and parameter kinds.  A subclass
        that overrides :meth:`law` is never batched through its parent's signature.
        """
        return None

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"


# ------------------------------------------------------------------- reusable causal rules
def exactly_one(ports: list[str], assigned: dict[str, str | None], special: str, element: str,
                what: str) -> dict[str, str]:
    """Propagation rule "exactly one port has causality ``special``" (0- and 1-junctions)."""
    strong = None
    free = []
    for p in ports:  # (one pass: SCAP applies this rule ~100 000 times on a large ladder)
        c = assigned[p]
        if c is None:
            free.append(p)
        elif c == special:
            if strong is not None:
                specials = [q for q in ports if assigned[q] == special]
                raise CausalConflict(f"{what} of '{element}' is imposed by more than one bond (ports {specials})")
            strong = p
    if strong is not None:
        return dict.fromkeys(free, opposite(special))
    if not free:
        raise CausalConflict(f"nothing imposes the {what} of '{element}' (ports {ports})")
    if len(free) == 1:
        return {free[0]: special}
    return {}


def paired(a: str, b: str, assigned: dict[str, str | None], same: bool, element: str) -> dict[str, str]:
    """Two-port rule: TF (``same=False``: one effort in, one out) or GY (``same=True``)."""
    ca, cb = assigned[a], assigned[b]
    want = (lambda c: c) if same else opposite
    if ca is not None and cb is not None:
        if cb != want(ca):
            kind = "gyrator" if same else "transformer"
            raise CausalConflict(f"{kind} '{element}' has ports {a}={ca} and {b}={cb}")
        return {}
    if ca is not None:
        return {b: want(ca)}
    if cb is not None:
        return {a: want(cb)}
    return {}


Modulus = Callable[[Callable[[str], cs.SX]], cs.SX]
"""A modulating expression: a function of a look-up ``v(name)`` of graph variables."""


@dataclass
class StateSpec:
    """Internal: one state declared by a law."""

    name: str
    symbol: cs.SX
    initial: cs.SX
    nominal: cs.SX | float
    derivative: cs.SX | None = None
    element: str = ""


@dataclass
class EventSpec:
    """Internal: one zero-crossing indicator and its state reset."""

    name: str
    indicator: cs.SX
    reset: dict[str, cs.SX] = field(default_factory=dict)
    direction: int = -1
    element: str = ""
