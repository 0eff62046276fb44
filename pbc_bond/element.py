"""Elements, ports and parameters: the vocabulary every component is written in.

An :class:`Element` declares everything the engine ever asks of it; reading this module
alone tells what an element can do.  The engine never probes an element for an attribute:
every hook below has a documented default on :class:`Element`, and a component overrides
the ones it needs.

* its ports (:meth:`Element.port_list`, each with a :class:`~pbc_bond.domains.Domain`) and,
  for junctions, how it grows one (:meth:`Element.grow_port`);
* its parameters (:class:`Parameter`: default, SI unit, allowed :class:`Bounds`);
* the causalities it accepts (the SCAP rules: fixed, preferred, arbitrary, propagation);
* its constitutive law, written in :meth:`Element.law` against a :class:`LawContext`
  for whatever causality it was given (and :meth:`Element.batch_signature` if it may be
  called once for many identical elements);
* its role in the energy ledger (:class:`Role`) and its structural family (:class:`Family`:
  junction, transformer, gyrator or other), both typed;
* the simulation's maximum step it imposes (:attr:`Element.max_step_hint`, a clock), the
  instants its law changes fast (:attr:`Element.time_events`, a clock's edges: FMU time
  events) and the highest BDF order its stiff modes allow (:attr:`Element.max_order_hint`);
* its compound scope (:attr:`Element.scope`), set when a compound is flattened;
* what a drawing shows for its law (:meth:`Element.drawn_law`, :attr:`Element.label_units`);
* its SPICE card, the SPICE value of its states and, for junctions, its wiring
  (:meth:`Element.spice`, :meth:`Element.spice_state`, :meth:`Element.spice_wiring`);
* its analogue in another domain (:meth:`Element.reflected`, :meth:`Element.analogue_part`,
  :meth:`Element.operating_point`, :attr:`Element.DOMAIN_ATTRIBUTES`);
* the one copy operation (:meth:`Element.copy`) used by flattening, analogues and
  reflections.

Sign convention: inside a law every port variable is seen in the *power-in* convention
(flow positive into the element), whatever the direction the user drew the bond in; the
engine applies the bond's orientation.
"""
from __future__ import annotations

import dataclasses
import enum
import math
import re
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, ClassVar, Hashable, Literal, Mapping, NamedTuple, Protocol

import casadi as cs

from .domains import Domain
from .errors import ParameterError

if TYPE_CHECKING:  # (the hooks' argument types; importing them here would be circular)
    from .analogue import PartContext
    from .graph import BondGraph
    from .spice import SpiceContext

#: the element imposes the effort on this port (it receives the flow)
EFFORT_OUT = "effort_out"
#: the element imposes the flow on this port (it receives the effort)
FLOW_OUT = "flow_out"


def opposite(c: str) -> str:
    """The other causality: ``FLOW_OUT`` for ``EFFORT_OUT`` and back."""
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


class Bounds(tuple):
    """An allowed range ``(lo, hi)`` whose ends are closed (included) or open (excluded).

    A tuple of the two floats (so ``lo, hi = bounds`` works), with :attr:`open` telling
    which ends are excluded: ``Bounds(0, inf, open=(True, False))`` is ``(0, inf)``, a
    capacitance or a mass that may not be zero; :attr:`nonzero` excludes zero inside the
    range (a transformer's modulus, of either sign).

    Parameters
    ----------
    lo, hi : float
    open : (bool, bool)
        Whether ``lo`` and ``hi`` are excluded.
    nonzero : bool
        Whether zero is excluded.
    """

    open: tuple[bool, bool]
    nonzero: bool

    def __new__(cls, lo: float = -math.inf, hi: float = math.inf,
                open: tuple[bool, bool] = (False, False), nonzero: bool = False) -> "Bounds":
        new = super().__new__(cls, (float(lo), float(hi)))
        new.open = (bool(open[0]), bool(open[1]))
        new.nonzero = bool(nonzero)
        return new

    @classmethod
    def of(cls, bounds: "tuple[float, float] | Bounds") -> "Bounds":
        """``bounds`` as :class:`Bounds` (a plain pair is closed at both ends)."""
        return bounds if isinstance(bounds, Bounds) else cls(bounds[0], bounds[1])

    def admits(self, value: float) -> bool:
        """Whether ``value`` lies in the range (NaN never does)."""
        lo, hi = self
        lo_ok = value > lo if self.open[0] else value >= lo
        hi_ok = value < hi if self.open[1] else value <= hi
        return bool(lo_ok and hi_ok and not (self.nonzero and value == 0))

    def __str__(self) -> str:
        """The interval, e.g. ``(0, inf)`` or ``[0, 1]`` (an infinite end is always open)."""
        lo, hi = self
        left = "(" if self.open[0] or lo == -math.inf else "["
        right = ")" if self.open[1] or hi == math.inf else "]"
        text = f"{left}{lo:g}, {hi:g}{right}"
        return text + " except 0" if self.nonzero else text

    def __repr__(self) -> str:
        return f"Bounds({self[0]!r}, {self[1]!r}, open={self.open!r}, nonzero={self.nonzero!r})"

    def __reduce__(self):
        return (Bounds, (self[0], self[1], self.open, self.nonzero))


#: ``[0, inf)``, closed at zero: a quantity that may vanish (a damping, a loss)
NONNEGATIVE = Bounds(0.0, math.inf)
#: ``(0, inf)``, open at zero: a quantity the laws divide by (a capacitance, a mass, a
#: resistance, an absolute temperature)
POSITIVE = Bounds(0.0, math.inf, open=(True, False))
#: any value but zero: a modulus of either sign
NONZERO = Bounds(-math.inf, math.inf, nonzero=True)


@dataclass(frozen=True)
class Parameter:
    """A parameter declaration.

    Attributes
    ----------
    name : str
    default : float or None
        ``None`` means the user must give it.
    unit : str
        SI unit (documentation; values are SI).  A quantity of the port's domain in braces
        (``"{resistance}"``, ``"{momentum}"``, ``"{p1.effort}/{p2.effort}"`` for an element
        with several ports) takes its unit from that domain (:meth:`Element.resolve_unit`):
        a generic R's ``r`` is in ohm on an electrical port and in N s/m on a mechanical one.
    bounds : Bounds or (float, float)
        Allowed range, checked before every simulation; a plain pair is closed at both
        ends, a :class:`Bounds` says which ends are open (:data:`POSITIVE` for a value the
        law divides by).
    doc : str
    """

    name: str
    default: float | None = None
    unit: str = "1"
    bounds: Bounds = Bounds()
    doc: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "bounds", Bounds.of(self.bounds))


class Role(str, enum.Enum):
    """An element's role in the energy ledger (a ``str``: ``Role.SOURCE == "source"``)."""

    #: delivers energy (its supplied energy is a quadrature ``<name>.supplied``)
    SOURCE = "source"
    #: stores energy (declares it with ``ctx.energy``)
    STORAGE = "storage"
    #: absorbs energy (its dissipated energy is a quadrature ``<name>.dissipated``)
    DISSIPATOR = "dissipator"
    #: neither stores nor dissipates (junctions, TF, GY, signals): its power in is zero
    CONSERVING = "conserving"


class Family(str, enum.Enum):
    """What the engine needs to know of an element's structure (analogues and drawings
    treat these specially); every other element is :attr:`OTHER`."""

    #: 0-junction: common effort
    ZERO = "0"
    #: 1-junction: common flow
    ONE = "1"
    #: transformer ``e1 = m e2``
    TRANSFORMER = "TF"
    #: gyrator ``e1 = r f2``
    GYRATOR = "GY"
    OTHER = "other"

    @property
    def is_junction(self) -> bool:
        return self in (Family.ZERO, Family.ONE)


ParamValue = Any  # float, int, or a casadi SX expression of graph-level parameters


class LawContext(Protocol):
    """Everything an element's law can ask the engine for (implemented in
    :mod:`pbc_bond.equations.context`, element by element and for batches).

    Port variables are in the power-in convention.  Names given to :meth:`state`,
    :meth:`output` and :meth:`integral` are the element's own (the engine prefixes them with
    ``"<element>."``); :meth:`ref` takes any graph variable.
    """

    #: the time symbol
    t: cs.SX

    def causality(self, port: str) -> str:
        """:data:`EFFORT_OUT` or :data:`FLOW_OUT`: what SCAP gave ``port``."""
    def e(self, port: str) -> cs.SX:
        """The effort on ``port``."""
    def f(self, port: str) -> cs.SX:
        """The flow into the element through ``port``."""
    def set_e(self, port: str, expr: cs.SX) -> None:
        """Define the effort of an effort-out ``port``."""
    def set_f(self, port: str, expr: cs.SX) -> None:
        """Define the flow of a flow-out ``port``."""
    def set_e_derivative(self, port: str, quantity: cs.SX) -> None:
        """Derivative causality: the effort of ``port`` is ``d quantity / dt``."""
    def set_f_derivative(self, port: str, quantity: cs.SX) -> None:
        """Derivative causality: the flow of ``port`` is ``d quantity / dt``."""
    def sign(self, port: str) -> int:
        """+1 if the bond at ``port`` points into the element, -1 if out of it."""
    def param(self, name: str, bounds: Bounds | None = None) -> cs.SX:
        """This element's parameter ``name`` (a symbol, or the expression it was given).

        ``bounds``: a range this law needs beyond the declared one (:data:`POSITIVE` for a
        value it divides by in this causality), checked before integrating as well."""
    def state(self, name: str, initial: cs.SX, nominal: float | cs.SX | None = None) -> cs.SX:
        """Declare a state ``"<element>.<name>"`` with its initial value (and scale)."""
    def der(self, name: str, expr: cs.SX) -> None:
        """The time derivative of the state ``name``."""
    def ref(self, name: str) -> cs.SX:
        """Any graph variable by name (:mod:`pbc_bond.names`): ``"t"``, a parameter, a port
        variable ``"elem.port.e"``, a state or output ``"elem.q"``; inside a compound,
        names resolve in its :attr:`Element.scope` first."""
    def energy(self, expr: cs.SX) -> None:
        """The energy this element stores (for the ledger; storages)."""
    def dissipation(self, expr: cs.SX) -> None:
        """The power a storage dissipates internally (booked as ``"<element>.dissipated"``)."""
    def integral(self, name: str, expr: cs.SX) -> None:
        """Integrate ``expr`` as a quadrature reported as ``"<element>.<name>"``."""
    def output(self, name: str, expr: cs.SX) -> None:
        """A named output ``"<element>.<name>"``."""
    def event(self, indicator: cs.SX, reset: Mapping[str, cs.SX], direction: int = -1,
              name: str = "") -> None:
        """A zero crossing of ``indicator`` (in ``direction``) that resets states
        (``{state name: new value}``)."""


#: id(PARAMS tuple) -> (the tuple, {name: Parameter}, whether a unit names a domain quantity);
#: the tuple is kept so its id stays unique
_PARAM_INDEX: dict[int, tuple[tuple[Parameter, ...], dict[str, Parameter], bool]] = {}
#: (id(PARAMS), the ports' domains) -> (the tuple, {name: Parameter with resolved unit})
_RESOLVED: dict[tuple, tuple[tuple[Parameter, ...], dict[str, Parameter]]] = {}
_QUANTITY = re.compile(r"\{(?:(\w+)\.)?(\w+)\}")
_RATIO = re.compile(r"^(\{[\w.]+\})/(\{[\w.]+\})$")


class Element:
    """Base class of all bond-graph elements.

    Subclasses set :attr:`kind`, :attr:`role`, :attr:`PARAMS` and implement :meth:`port_list`,
    :meth:`law` and the causality hooks they need; every other hook below has a default that
    the engine relies on (it never looks for an attribute an element might lack), so a
    component overrides only what it does differently:

    ============================  =====================================  ====================
    hook                          asked by                               default
    ============================  =====================================  ====================
    :meth:`grow_port`             :meth:`BondGraph.connect`              None (fixed ports)
    :attr:`family`                analogues, drawings                    ``Family.OTHER``
    :attr:`max_step_hint`         :func:`pbc_bond.simulate.simulate`     None
    :attr:`max_order_hint`        :class:`pbc_bond.simulate.Model`       None
    :attr:`time_events`           :func:`pbc_bond.fmi.export_fmu`        ``()`` (no clock)
    :attr:`scope`                 :mod:`pbc_bond.names`                  ``()``
    :meth:`batch_signature`       :mod:`pbc_bond.equations.batching`     None (not batched)
    :meth:`spice`                 :func:`pbc_bond.spice.netlist`         no card (refused)
    :meth:`spice_state`           netlists of laws that read a state     None
    :meth:`spice_wiring`          netlists (junctions)                   None
    :meth:`reflected`             :func:`pbc_bond.analogue.analogue`     refused
    :meth:`analogue_part`         analogues (multibond elements)         None (keep the law)
    :meth:`operating_point`       analogue rules                         None
    :meth:`averaged_phases`       :func:`pbc_bond.averaging.averaged`    None (not clocked)
    :meth:`constant_modulus`      analogues (reflection through a TF)    None
    :attr:`DOMAIN_ATTRIBUTES`     :meth:`copy` (``domain=``)             ``()``
    :meth:`drawn_law`             :func:`pbc_bond.draw.element_label`    None
    :attr:`label_units`           drawings                               True
    :attr:`SERIES_UNITS`          result catalogs                        ``{}``
    ============================  =====================================  ====================

    Parameters
    ----------
    name : str
        Unique name in its graph.
    **params
        Parameter values (SI floats or casadi expressions of graph-level parameters).
    """

    #: the label of the element's type in messages and drawings (never compared by the engine)
    kind: str = "element"
    #: role in the energy ledger
    role: Role = Role.CONSERVING
    #: structure the engine treats specially (junctions, transformers, gyrators)
    family: Family = Family.OTHER
    PARAMS: tuple[Parameter, ...] = ()
    #: the largest integration step the element tolerates (a clock's pulse), or None
    max_step_hint: float | None = None
    #: the highest BDF order the integrator may use, or None (5): an element with a stiff,
    #: lightly damped mode outside BDF5's stability wedge lowers it (a check valve's seat)
    max_order_hint: int | None = None
    #: the instants at which the element's law changes fast (a clock's switching edges), as
    #: :class:`TimeEvents`: an exported FMU stops the importer's integrator there (FMI time
    #: events), so that it restarts at each edge instead of stepping into it; ``()``: none
    time_events: tuple["TimeEvents", ...] = ()
    #: whether the element switches between conducting and blocking (a PWM switch, a switched
    #: valve): a solver failure on its node suggests a small node capacitance
    switching: ClassVar[bool] = False
    #: compound prefixes, innermost first (``("cell.V2.", "cell.")``): the element's laws
    #: resolve names in these scopes first.  Set by :meth:`copy` when a compound is flattened.
    scope: tuple[str, ...] = ()
    #: names of the attributes that hold the domains of the element's ports;
    #: :meth:`copy` with ``domain=`` replaces them (analogues)
    DOMAIN_ATTRIBUTES: ClassVar[tuple[str, ...]] = ()
    #: whether a drawing shows parameter units (False for generic elements, whose units
    #: depend on the domain they are used in)
    label_units: ClassVar[bool] = True
    #: SI units of the element's states and outputs by short name (``{"p": "Pa"}``), for
    #: result catalogs (:mod:`pbc_bond.series`)
    SERIES_UNITS: ClassVar[Mapping[str, str]] = {}
    #: ``{name: Port}``, built on first use of :attr:`ports` (a class default, not an instance
    #: ``__dict__`` entry: reading ``__dict__`` would make Python 3.11+ materialise one dict
    #: per element, which the garbage collector then scans on every full collection)
    _ports_cache: dict[str, Port] | None = None
    #: ``(PARAMS, port dict, {name: Parameter with resolved unit})`` (:attr:`parameters`)
    _units_cache: tuple | None = None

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
        """``{name: Parameter}`` of :attr:`PARAMS` with their units resolved for this element's
        port domains (:meth:`resolve_unit`): the one place every reader of a parameter's unit
        (``BondGraph.parameter_table``, drawings, FMUs, range errors) takes it from.  One dict
        per distinct PARAMS tuple and domains (shared by all elements of a class in a domain;
        fields that set their own PARAMS get their own)."""
        params = self.PARAMS
        hit = _PARAM_INDEX.get(id(params))
        if hit is None or hit[0] is not params:
            hit = _PARAM_INDEX[id(params)] = (params, {p.name: p for p in params},
                                              any("{" in p.unit for p in params))
        if not hit[2]:
            return hit[1]
        mine = self._units_cache  # valid while the PARAMS and the port dict are the same objects
        if mine is not None and mine[0] is params and mine[1] is self._ports_cache:
            return mine[2]
        key = (id(params), tuple(p.domain for p in self.ports.values()))
        res = _RESOLVED.get(key)
        if res is None or res[0] is not params:
            res = _RESOLVED[key] = (params, {p.name: dataclasses.replace(p, unit=self.resolve_unit(p.unit))
                                             for p in params})
        self._units_cache = (params, self._ports_cache, res[1])
        return res[1]

    def resolve_unit(self, unit: str) -> str:
        """``unit`` with each ``{quantity}`` or ``{port.quantity}`` replaced by its unit in that
        port's domain (:meth:`pbc_bond.domains.Domain.unit`; the element's only port when none
        is named); a quotient of equal units is ``"1"``.

        Raises
        ------
        ParameterError
            A port the element does not have, several ports and none named, or a quantity a
            multibond domain has no single unit for.
        """
        if "{" not in unit:
            return unit
        ports = self.ports

        def one(m: re.Match) -> str:
            pname, quantity = m.group(1), m.group(2)
            if pname is None and len(ports) != 1:
                raise ParameterError(f"element '{self.name}' ({self.kind}): unit {unit!r} must name the port of "
                                     f"'{{{quantity}}}' ('{{p1.{quantity}}}'): it has ports {', '.join(ports)}")
            if pname is not None and pname not in ports:
                raise ParameterError(f"element '{self.name}' ({self.kind}): unit {unit!r} names port '{pname}', "
                                     f"which it does not have (ports: {', '.join(ports)})")
            domain = ports[pname].domain if pname else next(iter(ports.values())).domain
            try:
                return domain.unit(quantity)
            except ValueError as exc:
                raise ParameterError(f"element '{self.name}' ({self.kind}): {exc}") from None

        ratio = _RATIO.match(unit)
        if ratio:  # a modulus between two ports: "1" when both sides have the same unit
            from .domains import quotient
            return quotient(_QUANTITY.sub(one, ratio.group(1)), _QUANTITY.sub(one, ratio.group(2)))
        return _QUANTITY.sub(one, unit)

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

    def grow_port(self) -> str | None:
        """Add a port and return its name, for a connection that names none (junctions grow
        one per bond); the default, an element with a fixed port list, grows none (None)."""
        return None

    # ---------------------------------------------------------------- copy
    def copy(self, *, prefix: str = "", domain: Domain | None = None,
             values: Mapping[str, ParamValue] | None = None) -> "Element":
        """The one way an element is copied (flattening a compound, analogues, reflections).

        A shallow copy: the containers the element owns (its parameter values, a junction's
        port list: every list and dict attribute) are copied, the rest (laws, domains) shared.

        Parameters
        ----------
        prefix : str
            Rename the copy ``prefix + name`` and put it in that compound scope (the scope
            is prepended to :attr:`scope`'s prefixed entries: ``"cell."`` on an element of
            scope ``("V2.",)`` gives ``("cell.V2.", "cell.")``).
        domain : Domain, optional
            Move the copy's ports to ``domain`` (the attributes in :attr:`DOMAIN_ATTRIBUTES`).
        values : mapping, optional
            Parameter values replaced in the copy (unchecked: the hooks that call this know
            their element's parameters).
        """
        new = object.__new__(type(self))
        d = new.__dict__
        for k, v in self.__dict__.items():
            d[k] = v.copy() if type(v) is list or type(v) is dict else v
        d.pop("_ports_cache", None)  # a copy may get another domain or more ports
        if values:
            new.values.update(values)
        if prefix:
            new.name = prefix + self.name
            new.scope = (*(prefix + sc for sc in self.scope), prefix)
        if domain is not None:
            for attr in self.DOMAIN_ATTRIBUTES:
                setattr(new, attr, domain)
        return new

    def __copy__(self) -> "Element":
        return self.copy()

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
        Elements that can be reflected override this (with :meth:`copy`); the default refuses.
        """
        raise NotImplementedError(f"element '{self.name}' ({self.kind}) has no rule to be reflected "
                                  "through a transformer")

    def analogue_part(self, ctx: "PartContext") -> "tuple[BondGraph, Mapping[str, str]] | None":
        """The one-dimensional sub-graph that replaces this element in an analogue.

        Returns ``(part, orientation)``: ``part`` a compound whose exposed ports carry this
        element's port names, ``orientation`` ``{port: "in" | "out"}`` for ports whose bond
        must point into/out of the part.  ``ctx`` gives operating points
        (:class:`pbc_bond.analogue.PartContext`).  The default, None, keeps the element
        (with its law) and moves it to the analogue's domain: an element with multibond
        ports must override this.
        """
        return None

    def operating_point(self) -> tuple | None:
        """The element's own operating point ``(p, T)`` for analogues (a gas volume's state
        at t = 0, a reservoir's pressure); None (the default) if it has none."""
        return None

    def constant_modulus(self) -> ParamValue | None:
        """A transformer's or gyrator's modulus if it is constant (a parameter), None if it
        is modulated or the element has none (the default).  Analogues reflect mechanics
        through constant transformers only."""
        return None

    def averaged_phases(self) -> "tuple[ParamValue | str, float | None, Element, Element] | None":
        """A clocked switch's ``(duty, period, closed, open)``: its clock's duty (a value, or the
        name of the graph parameter the clock reads), its period (s, or None) and copies of the
        element held closed and held open, for the state-space averaged model
        (:func:`pbc_bond.averaging.averaged`); None (the default) for an element that does not
        switch on a clock."""
        return None

    # ---------------------------------------------------------------- SPICE hooks
    def spice(self, sp: "SpiceContext") -> None:
        """Print this element as SPICE cards (``sp.card(...)``, see
        :class:`pbc_bond.spice.SpiceContext`).  The default raises NotImplementedError: an
        element without a card cannot be in a netlist; an element may also raise it for a
        configuration it cannot print (the message is reported with its name)."""
        raise NotImplementedError(f"element '{self.name}' ({self.kind}) has no SPICE card")

    def spice_state(self, state: str, sp: "SpiceContext") -> cs.SX | None:
        """The SPICE expression of the state ``state`` (for laws that refer to it, e.g. a
        capacitor's charge ``c V``); None (the default) if it has none."""
        return None

    def spice_wiring(self) -> Literal["parallel", "series"] | None:
        """How a junction joins its ports' terminals in a netlist: ``"parallel"`` (a
        0-junction), ``"series"`` (a 1-junction); None (the default): not a junction, the
        element prints itself with :meth:`spice`."""
        return None

    # ---------------------------------------------------------------- drawing hooks
    def drawn_law(self) -> str | None:
        """The parameter a modulating or nonlinear law replaces, drawn as ``name=f(..)``
        (``"*"``: a law that replaces no single parameter, drawn as "nonlinear law"); None
        (the default) if the element follows its parameters."""
        return None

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


@dataclass(frozen=True)
class TimeEvents:
    """The instants ``phase + k * period`` (every integer ``k``, each phase) at which an
    element's law changes fast; period and phases are floats or expressions of graph-level
    parameters (s)."""

    period: "ParamValue"
    phases: tuple["ParamValue", ...]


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
