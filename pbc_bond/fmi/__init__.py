"""Export a bond graph as an FMI 2.0 or 3.0 Model-Exchange FMU.

One generated C source serves both versions: casadi's code generation writes the model's
functions (right-hand side, outputs, event indicators and resets, initial states, the exact
Jacobian, the clocks' time events) into ``model_functions.c``, and our wrapper
(``wrapper.c``, package data) implements the FMI API on top of them, for FMI 2.0 or 3.0 by
``-DFMI_VERSION``; gcc compiles both into the FMU's ``binaries/``, and the sources go into
``sources/``.  No Python runs inside the FMU.  Model Exchange (not Co-Simulation): the
importing tool integrates the model.

What the FMU carries is described in :mod:`pbc_bond.fmi.content` (variables, events) and
:mod:`pbc_bond.fmi.description` (the model description, the default experiment); how it is
built in :mod:`pbc_bond.fmi.build`; a catalogued model's parameters and options in
:mod:`pbc_bond.fmi.aliases`; input tables for FMPy in :mod:`pbc_bond.fmi.signals`.

Events
------
* A clock's switching edges (:attr:`pbc_bond.element.Element.time_events`, e.g.
  :func:`pbc_bond.components.signals.pwm`) are *time events* (``nextEventTime``): the
  importer's integrator stops at the start of each edge and restarts there, so that it
  resolves the edge with fresh small steps instead of stepping into it.
* A state event (``ctx.event``: an impact's reset) is an event indicator; at the event the
  FMU applies the reset if the indicator has crossed zero in its direction and is still moving
  that way (so a reset that reverses the motion fires once).

A model as a component
----------------------
``ports=`` names the places where an importer's system model drives the bond graph:

* **Exposed ports** of a graph (:meth:`~pbc_bond.graph.BondGraph.expose`: the PBC cell's
  ``inlet``/``outlet``, or a part cut out of a model by :func:`pbc_bond.fmi.ports.subsystem`).
  Each is closed by a boundary source (:mod:`pbc_bond.fmi.ports`) that imposes every effort
  component of the port's domain (a thermofluid port's pressure and temperature, in Pa and K)
  or every flow component (mass and enthalpy flow into the part, kg/s and W); those are the
  FMU's inputs (``<port>.pressure``, ...), and the conjugate components are outputs
  (``<port>.mass_flow``: the flow into the part at an imposed effort, ``<port>.pressure`` the
  effort at an imposed flow).  Which one the outside imposes is chosen per port, effort first:
  the first choice for which SCAP assigns causality without conflict and without derivative
  causality, and the DAE has no algebraic unknown (an orifice's end takes an effort, a gas
  volume's port a flow).  A port set no choice can close is refused, naming the port and why
  each causality fails there; every open exposed port must be named.
* **Boundary source elements** already in the graph (a supply reservoir, an effort or flow
  source): the values they impose become inputs and their bonds' flows and efforts outputs;
  they keep their causality, so the inside is the closed model's.  A value that also sets an
  initial state (a volume's initial pressure) is refused.

The inputs' start values (``params=``, e.g. ``{"exhaust.pressure": ...}``) are what the pilot
run (the states' nominals) holds them at; each ledger quadrature's nominal is also raised to the
largest state nominal of its unit (:func:`pbc_bond.fmi.ports.component_nominals`), because that
run does not know the importer's drive.

Measured (``tests/models/test_fmu_cell.py``): the prototype's inlet orifice, cell and dynamic
check valve cut out of ``pbc_prototype``, exported with ports ``exhaust`` (tubing 2's side),
``tank`` and ``tank_wall`` (the disk's back face) and driven by plain ``fmpy.simulate_fmu(F,
input=...)`` with the full run's pressures and temperatures there passes the full model's
check-valve mass within 1.9e-6 (FMI 2.0 and 3.0).  FMPy's Model-Exchange driver sets inputs in
CVode's root function, not its right-hand side, so the drive is given held at its means over
100 us intervals (:func:`pbc_bond.fmi.signals.held_input`): a linearly interpolated table makes
the right-hand side jump within a step and CVode stops (mxstep) before the valve opens.

Defaults an importer reads
--------------------------
FMPy's ``simulate_fmu(F)`` reads the default experiment's ``stopTime`` and ``tolerance``
(its CVode's relative tolerance; the absolute one is ``tolerance * nominal`` of each state)
and, for Model Exchange, ignores ``stepSize``: its output interval is ``10**(round(log10(T))
- 3)``, doubled until at most 1000 intervals, with at most 500 CVode steps per interval and a
largest step of ``T / 50``.  The FMU's ``tolerance`` is therefore the one the model needs in
such an integrator (BDF up to order 5, finite-difference Jacobian), and the states' nominals
are their peak magnitudes over a densely sampled pilot run, not below the engine's nominals: an
absolute tolerance far below a state's real scale (a brief excursion missed by the sampling)
makes the importer's integrator chase round-off in a stiff mode until it fails.
"""
from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ..errors import FMUExportError
from ..graph import BondGraph
from .build import PROVENANCE_FILE, build_fmu
from .content import build_content, check_exportable, port_inputs, select_outputs, series_names
from .description import Experiment, model_description
from .ports import close_ports, component_nominals
from .units import fmi_unit, si_base_exponents

__all__ = ["export_fmu", "FMUExportError", "PROVENANCE_FILE", "si_base_exponents", "fmi_unit", "series_names",
           "pilot_run", "FMI_VERSIONS"]

#: the FMI versions :func:`export_fmu` writes
FMI_VERSIONS = (2, 3)


def _as_model(model_or_graph):
    from ..graph import BondGraph
    from ..simulate import Model
    if isinstance(model_or_graph, Model):
        return model_or_graph
    if isinstance(model_or_graph, BondGraph):
        return Model(model_or_graph)
    raise TypeError(f"export_fmu: expected a Model or a BondGraph, not {type(model_or_graph).__name__}")


#: samples of the pilot run (:func:`pilot_run`): dense enough to catch a peak that lasts
#: 1/10000 of the run (the prototype's check-valve disk opens for about 1 ms of 0.4 s; at 201
#: samples its momentum's sampled peak was 3000 times below the true one)
PILOT_SAMPLES = 20001


def pilot_run(model, values: np.ndarray, t_end: float, tolerance: float) -> dict[str, float]:
    """Nominal magnitudes of the states and quadratures: their largest ``|value|`` over a pilot
    ``simulate`` to ``t_end`` at :data:`PILOT_SAMPLES` instants (empty if it failed; the
    engine's nominals are used then).

    An importer's absolute tolerance of a state is ``rtol * nominal`` (FMPy's is); the
    engine's nominals come from initial values (a capacitor starting empty gets its
    capacitance) and a ledger quadrature has none.  A state's FMU nominal is not below the
    engine's (:func:`pbc_bond.fmi.content.state_nominal`).
    """
    from ..errors import SolverError
    from ..simulate import simulate
    d = model.dae
    try:
        r = simulate(model, t_end, n_out=PILOT_SAMPLES, params=dict(zip(d.p_names, values)), rtol=tolerance, atol=tolerance)
    except SolverError:
        return {}
    out = {}
    for n in (*d.x_names, *d.q_names):
        if n in r.series:
            peak = float(np.max(np.abs(r.series[n])))
            if np.isfinite(peak) and peak > 0:
                out[n] = peak
    return out


def _identifier(name: str) -> str:
    """``name`` as a C identifier and casadi Function name: a letter, then letters, digits, single underscores."""
    ident = re.sub(r"_+", "_", re.sub(r"\W", "_", name)).strip("_")
    return ident if re.match(r"[A-Za-z]", ident) else f"m_{ident}".rstrip("_")


def export_fmu(model_or_graph, path, params: Mapping[str, float] | None = None,
               outputs: Sequence[str] | None = None, t_end: float = 1.0, tolerance: float = 1e-8,
               name: str | None = None, output_interval: float | None = None, fmi_version: int = 2,
               note: str = "", aliases: Sequence = (), ports: Sequence[str] = (),
               structure: Mapping[str, str] | None = None) -> Path:
    """Write an FMI Model-Exchange FMU of a bond graph; returns its path.

    Parameters
    ----------
    model_or_graph : Model or BondGraph
    path : str or PathLike
        The ``.fmu`` file; checked before anything is built, written atomically.
    params : mapping, optional
        Parameter values (SI) overriding the graph's, validated as ``simulate`` does; they are
        the FMU parameters' start values (all stay tunable).
    outputs : sequence of str, optional
        Series to expose (names of ``Result.names``); default: all of them.
    t_end : float
        Stop time of the FMU's default experiment (s).
    tolerance : float
        Relative tolerance of the default experiment (what FMPy's ``simulate_fmu`` uses).
    name : str, optional
        Model identifier (default: the graph's name, made a C identifier).
    output_interval : float, optional
        The default experiment's ``stepSize`` (s); default ``t_end / 1000``.
    fmi_version : int
        2 (FMI 2.0, what every importer takes) or 3 (FMI 3.0).
    note : str
        A sentence for the FMU's description (what an importer needs to run it).
    aliases : sequence of Alias
        Model parameters that replace the graph parameters they set
        (:func:`pbc_bond.fmi.aliases.registry_aliases`: ``V_in`` for ``V_in.e``); one without
        targets is an inert parameter (starting at its ``value``) or, with ``stop``, the stop
        parameter: starting at ``t_end``, a time event where the FMU requests termination
        unless the importer's stop time is not later.
    ports : sequence of str
        Exposed ports of the graph (closed by boundary sources: :func:`pbc_bond.fmi.ports.close_ports`)
        and boundary source elements (:func:`pbc_bond.fmi.content.port_inputs`) whose imposed
        values become FMU inputs, their conjugate variables outputs (a subsystem as a component).
    structure : mapping, optional
        ``{option: value}``: the model options the graph was built with (a catalogued model's
        choice parameters, :func:`pbc_bond.fmi.aliases.structure`).  They are no FMU variables
        (they select the equations); the FMU records them in its ``description``, in an
        annotation of tool ``pbc-bond`` (``<Structure><Option name= value=/>``: FMI 2.0
        ``VendorAnnotations``, FMI 3.0 ``Annotations``) and in its provenance.

    Notes
    -----
    The FMU carries its provenance (:func:`pbc_bond.io.provenance`: versions, model, options,
    the parameter values of the export) as JSON at :data:`PROVENANCE_FILE`, and names pbc-bond
    in ``generationTool``.

    Raises
    ------
    FMUExportError
        Algebraic unknowns, a two-sided event, an unknown output name, an FMI version other
        than 2 or 3, FMPy (the FMI headers) or gcc missing, or a compilation failure; an open
        exposed port not among ``ports``, or ports no boundary causality can close.
    OutputPathError
        A bad ``path``.

    Examples
    --------
    >>> from pbc_bond import BondGraph
    >>> from pbc_bond.components.generic import Se, R, C, One
    >>> g = BondGraph("rc").add(Se("V", e=5.0), R("R", r=1e3), C("C", c=1e-6), One("j"))
    >>> for a, b in (("V", "j"), ("j", "R"), ("j", "C")):
    ...     _ = g.connect(a, b)
    >>> from pbc_bond import export_fmu
    >>> path = export_fmu(g, "rc.fmu", t_end=5e-3)    # FMI 2.0; every parameter tunable, outputs as Result.names
    >>> import zipfile
    >>> "modelDescription.xml" in zipfile.ZipFile(path).namelist()
    True

    Run it with FMPy's defaults: ``fmpy.simulate_fmu("rc.fmu")``.
    """
    from ..io import check_output_path, provenance, write_bytes
    target = check_output_path(path, (".fmu",), what="export_fmu(path)")
    if fmi_version not in FMI_VERSIONS:
        raise FMUExportError(f"export_fmu: fmi_version must be 2 or 3, not {fmi_version!r}")
    if not (t_end > 0 and math.isfinite(t_end)):
        raise FMUExportError(f"export_fmu: t_end must be a positive number of seconds, not {t_end!r}")
    if isinstance(model_or_graph, BondGraph):  # exposed ports: closed by boundary sources
        model_or_graph, ports, _ = close_ports(model_or_graph, ports)
    model = _as_model(model_or_graph)
    check_exportable(model)
    values = np.asarray(model.parameters(params), float)
    inputs, conjugates = port_inputs(model, ports) if ports else ([], [])
    conjugates += list(ports)  # the sources' own outputs (a boundary source's conjugate variables)
    aliases = [a for a in aliases if not set(a.targets) & set(inputs)]  # an input is no parameter
    # the stop parameter starts at the default experiment's stop time
    aliases = [dataclasses.replace(a, value=float(t_end)) if a.stop else a for a in aliases]
    structure = {str(k): str(v) for k, v in (structure or {}).items()}
    chosen = select_outputs(model, outputs)
    if outputs is not None and conjugates:
        have = {c.name for c in chosen}
        chosen += [i for i in select_outputs(model, None)
                   if i.name not in have and i.name.rsplit(".", 1)[0] in conjugates]
    nominals = pilot_run(model, values, t_end, tolerance)
    if inputs:  # (the pilot holds the inputs at their start values: it does not know the drive)
        nominals = component_nominals(model, values, nominals)
    ident = _identifier(name or model.graph.name)
    content = build_content(model, values, chosen, nominals, ident, aliases, inputs)
    step = float(output_interval) if output_interval is not None else t_end / 1000
    prov = provenance(model.graph.name, {"t_end": t_end, "tolerance": tolerance, "output_interval": step,
                                         "fmi": f"{fmi_version}.0 model exchange", "inputs": inputs,
                                         "structure": structure},
                      dict(zip(model.dae.p_names, values)))
    text = f"pbc-bond model '{prov['model']}'"
    if structure:
        text += " built with " + ", ".join(f"{k}={v}" for k, v in structure.items())
    text += f"; provenance: {PROVENANCE_FILE}" + (f". {note}" if note else "")
    experiment = Experiment(float(t_end), float(tolerance), step)
    data = build_fmu(content, fmi_version,
                     lambda token: model_description(content, fmi_version, token, experiment, prov, text, structure),
                     prov)
    write_bytes(target, data, what="export_fmu(path)")
    return target
