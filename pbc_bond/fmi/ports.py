"""A graph's exposed power ports as FMU inputs and outputs: a subsystem as a component.

A graph with :meth:`~pbc_bond.graph.BondGraph.expose`\\ d ports (the PBC cell, a converter
stage) is open: the outside decides what happens at each of them.  :func:`close_ports` closes
a copy of it with a :class:`BoundarySource` on each exposed port named: the source imposes the
port's effort (all its components: a thermofluid port's pressure *and* temperature) or its
flow, and its parameters become the FMU's inputs (:func:`pbc_bond.fmi.content.port_inputs`);
the conjugate variables (the flow into the subsystem, or the effort at the port) are the
source's outputs, so the FMU outputs them.

Boundary causality
------------------
Which of effort or flow the outside imposes at each port is chosen so that the inside keeps
the causality of a closed model: every storage integral, no algebraic loop.  The candidates
are tried in order, effort before flow at each port (an orifice or any element of fixed flow
causality takes an imposed effort; a storage such as a gas volume takes an imposed flow); a
candidate is accepted when SCAP (:func:`pbc_bond.causality.assign_causality`) assigns it
without conflict and without derivative causality, and the DAE built from it has no algebraic
unknown.  If no candidate is, :class:`~pbc_bond.errors.FMUExportError` names the port and why
each causality fails there.
"""
from __future__ import annotations

import itertools
from collections.abc import Sequence

import casadi as cs

from ..domains import THERMOFLUID, Domain
from ..element import EFFORT_OUT, FLOW_OUT, Element, Parameter, Role, port
from ..errors import BondGraphError, FMUExportError
from ..graph import BondGraph, PortRef

#: the two boundary causalities, in the order they are tried: what the outside imposes
IMPOSED = ("effort", "flow")

#: at most this many exposed ports are closed at once (2**n candidates)
MAX_PORTS = 8

#: the start value of each imposed component where 0 is no physical state of the domain
#: (a reservoir's pressure and temperature: those of :class:`~pbc_bond.components.pneumatic.PressureSource`)
REFERENCE_EFFORT = {THERMOFLUID.name: (101325.0, 293.0)}


class BoundarySource(Element):
    """The outside of an exposed port: a source of every effort or every flow component of its domain.

    Parameters (the FMU's inputs) are named after the domain's components (``pressure``,
    ``temperature`` or ``mass_flow``, ``enthalpy_flow`` on a thermofluid port; ``voltage`` or
    ``current`` on an electrical one), in the domain's units; a flow is the flow *into* the
    subsystem.  Outputs: the conjugate components, the flow into the subsystem (for an
    imposed effort) or the effort at the port (for an imposed flow).

    Parameters
    ----------
    name : str
    domain : Domain
        The exposed port's domain.
    imposes : str
        ``"effort"`` or ``"flow"``.
    """

    kind = "boundary source"
    role = Role.SOURCE

    def __init__(self, name: str, domain: Domain, imposes: str, **params) -> None:
        if imposes not in IMPOSED:
            raise ValueError(f"boundary source '{name}': imposes must be 'effort' or 'flow', not {imposes!r}")
        self.domain, self.imposes = domain, imposes
        effort = (domain.efforts, domain.effort_units)
        flow = (domain.flows, domain.flow_units)
        if imposes == "effort":
            (given, units), other = effort, flow
            start, what = REFERENCE_EFFORT.get(domain.name, (0.0,) * domain.dim), "at the port"
        else:
            (given, units), other = flow, effort
            start, what = (0.0,) * domain.dim, "into the port"
        self.PARAMS = tuple(Parameter(c, float(v), u, doc=f"{c} imposed {what}") for c, u, v in zip(given, units, start))
        self.SERIES_UNITS = dict(zip(*other))
        super().__init__(name, **params)

    @property
    def components(self) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """(the imposed components, the conjugate components) by name."""
        d = self.domain
        return (d.efforts, d.flows) if self.imposes == "effort" else (d.flows, d.efforts)

    def port_list(self):
        return [port("p", self.domain)]

    def fixed_causality(self):
        return {"p": EFFORT_OUT if self.imposes == "effort" else FLOW_OUT}

    def law(self, ctx):
        given, other = self.components
        value = cs.vertcat(*[ctx.param(c) for c in given])
        if self.imposes == "effort":
            ctx.set_e("p", value)
            conjugate = -ctx.f("p")  # (power-in convention: the flow into the source is out of the subsystem)
        else:
            ctx.set_f("p", -value)
            conjugate = ctx.e("p")
        for k, c in enumerate(other):
            ctx.output(c, conjugate[k])


def _copy(graph: BondGraph) -> BondGraph:
    """An independent copy of ``graph`` (same class, element copies, the same parameter symbols)."""
    new = object.__new__(type(graph))
    new.__dict__.update(graph.__dict__)
    new.elements = {n: el.copy() for n, el in graph.elements.items()}
    new.bonds = list(graph.bonds)
    new._connected = dict(graph._connected)
    new._bond_names = set(graph._bond_names)
    new.exposed = dict(graph.exposed)
    new.aliases = dict(graph.aliases)
    new.params = dict(graph.params)
    new.meta = dict(graph.meta)
    new._derived = {}
    new._version = graph.version + 1
    return new


def _attempt(graph: BondGraph, refs: dict[str, PortRef], choice: Sequence[str]):
    """The Model of ``graph`` closed with ``choice`` at ``refs``, or the reason it is refused."""
    from ..causality import assign_causality
    from ..simulate import Model
    g = _copy(graph)
    for (name, ref), imposes in zip(refs.items(), choice):
        g.exposed.pop(name)
        g.add(BoundarySource(name, g.elements[ref.element].ports[ref.port].domain, imposes))
        g.connect(PortRef(name, "p"), ref, name=f"{name}>{ref}")
    try:
        caus = assign_causality(g)
    except BondGraphError as exc:
        return None, _first_sentence(str(exc))
    if caus.derivative:
        return None, f"storage(s) {', '.join(caus.derivative)} in derivative causality"
    try:
        model = Model(g)
    except BondGraphError as exc:
        return None, _first_sentence(str(exc))
    if model.dae.z.numel():
        return None, f"algebraic loop ({', '.join(model.dae.z_names[:3])})"
    return model, ""


def _first_sentence(text: str) -> str:
    return text.split(". ")[0].split("; ")[0].rstrip(".")


def close_ports(graph: BondGraph, ports: Sequence[str]):
    """Close the exposed ports among ``ports`` with boundary sources (see the module docstring).

    Parameters
    ----------
    graph : BondGraph
    ports : sequence of str
        Names of exposed ports of ``graph`` and of boundary source elements in it (those are
        kept as they are).  Every exposed port must be named: an open port left open has no
        causality.

    Returns
    -------
    (Model or BondGraph, list of str, dict)
        The closed graph's Model (``graph`` itself when no exposed port is named), the
        source element of each name of ``ports`` (a boundary source is named after its port),
        and ``{exposed port: "effort" or "flow"}``: what the outside imposes there.

    Raises
    ------
    FMUExportError
        An exposed port left out, a port named like an element of the graph, too many
        ports, or a port set no boundary causality can close (naming the port and why).
    """
    exposed = [n for n in ports if n in graph.exposed]
    bonded = [n for n in exposed if graph.exposed[n] in graph.connections]
    if bonded:
        raise FMUExportError(f"exposed port '{bonded[0]}' of '{graph.name}' ({graph.exposed[bonded[0]]}) is bonded "
                             "inside the graph: only an open port can be a boundary")
    left = sorted(n for n, ref in graph.exposed.items() if n not in ports and ref not in graph.connections)
    if left:
        raise FMUExportError(f"graph '{graph.name}': exposed port(s) {', '.join(left)} are open; name every open "
                             f"port among the ports (--ports {','.join(sorted({*exposed, *left}))})")
    if not exposed:
        return graph, list(ports), {}
    clash = [n for n in exposed if n in graph.elements]
    if clash:
        raise FMUExportError(f"exposed port '{clash[0]}' of '{graph.name}' has the name of one of its elements: "
                             "expose it under another name")
    if len(exposed) > MAX_PORTS:
        raise FMUExportError(f"graph '{graph.name}': {len(exposed)} exposed ports; at most {MAX_PORTS} are closed at once")
    refs = {n: graph.exposed[n] for n in exposed}
    failures: dict[tuple[str, ...], str] = {}
    for choice in itertools.product(IMPOSED, repeat=len(refs)):
        model, why = _attempt(graph, refs, choice)
        if model is not None:
            return model, list(ports), dict(zip(refs, choice))
        failures[choice] = why
    # name the port the refusals speak of (with the other ports at their first choice)
    first = (IMPOSED[0],) * len(refs)
    blamed = []
    for k, name in enumerate(refs):
        tried = {imp: first[:k] + (imp,) + first[k + 1:] for imp in IMPOSED}
        reasons = {imp: failures[t] for imp, t in tried.items()}
        speaks = all(name in r or refs[name].element in r for r in reasons.values())
        blamed.append((not speaks, k, name, reasons))
    _, _, name, reasons = min(blamed)
    text = "; ".join(f"{imp} imposed: {r}" for imp, r in reasons.items())
    raise FMUExportError(f"port '{name}' of '{graph.name}' cannot be exported: no boundary causality leaves the inside "
                         f"free of derivative causality and algebraic loops ({text})")


def subsystem(graph: BondGraph, elements, ports: dict[str, str], name: str | None = None) -> BondGraph:
    """The part of ``graph`` made of ``elements``, its cut bonds' inner ends exposed as ``ports``.

    The elements are copied with their names (so the part's series are named as the whole
    graph's), the bonds between them kept with their names, the graph-level parameters shared.

    Parameters
    ----------
    graph : BondGraph
    elements : iterable of str
        Element names of ``graph`` (a compound's elements by prefix: ``"cell."`` takes every
        element whose name starts with it).
    ports : mapping
        ``{exposed name: inner port}`` (``{"tank": "cv.orifice.b"}``): one per bond that joins
        the part to the rest.
    name : str, optional
        The part's name (default ``graph.name + "_part"``).

    Raises
    ------
    FMUExportError
        An unknown element, or a cut bond whose inner end is not among ``ports`` (naming it).
    """
    keep: list[str] = []
    for e in elements:
        found = [n for n in graph.elements if n == e or (e.endswith(".") and n.startswith(e))]
        if not found:
            raise FMUExportError(f"subsystem of '{graph.name}': no element '{e}'")
        keep += [n for n in found if n not in keep]
    inside = set(keep)
    part = _copy(graph)
    part.name = name or f"{graph.name}_part"
    part.elements = {n: part.elements[n] for n in graph.elements if n in inside}
    part.bonds = [b for b in graph.bonds if b.tail.element in inside and b.head.element in inside]
    part._bond_names = {b.name for b in part.bonds}
    part._connected = {r: b for r, b in graph.connections.items() if b.name in part._bond_names}
    part.exposed, part.aliases, part._derived = {}, {}, {}
    wanted = {str(graph.port_ref(p)): n for n, p in ports.items()}
    for b in graph.bonds:
        if (b.tail.element in inside) != (b.head.element in inside):
            end = b.tail if b.tail.element in inside else b.head
            if str(end) not in wanted:
                raise FMUExportError(f"subsystem of '{graph.name}': bond '{b.name}' is cut at '{end}'; name it "
                                     "in ports ({'NAME': '" + str(end) + "'})")
            part.exposed[wanted.pop(str(end))] = end
    if wanted:
        raise FMUExportError(f"subsystem of '{graph.name}': port(s) {', '.join(wanted.values())} at no end of a cut bond")
    part._version += 1
    return part


def component_nominals(model, values, nominals: dict[str, float]) -> dict[str, float]:
    """``nominals`` with each quadrature's raised to the largest state nominal of its unit.

    A component's pilot run (:func:`pbc_bond.fmi.pilot_run`) holds its inputs at their start
    values: it does not know the importer's drive, and a ledger quadrature that stays at
    round-off there (a check-valve damper's dissipation, 1e-23 J, while nothing pushes the
    disk) would get an absolute tolerance the importer's integrator cannot meet once the drive
    moves it.  The stored quantities of the same unit (the gas volumes' internal energies for a
    joule ledger, their masses for a mass passed) give the scale instead.
    """
    from ..series import series_catalog
    from .content import series_names, state_nominal
    d = model.dae
    cat = series_catalog(model.graph, series_names(d))
    engine = cs.Function("nominal", [d.p], [d.x_nominal])(values)
    scale: dict[str, float] = {}
    for i, n in enumerate(d.x_names):
        if n in cat:
            unit = cat[n].unit
            scale[unit] = max(scale.get(unit, 0.0), state_nominal(nominals.get(n), float(engine[i])))
    out = dict(nominals)
    for n in d.q_names:
        unit = cat[n].unit if n in cat else None
        if unit in scale:
            out[n] = max(out.get(n, 0.0), scale[unit])
    return out
