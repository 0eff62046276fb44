"""``modelDescription.xml`` of an :class:`~pbc_bond.fmi.content.FmuContent`, FMI 2.0 or 3.0.

Value references follow the wrapper's layout (``wrapper.c``): 0 time, then the parameters,
inputs, states, state derivatives, outputs and event indicators.  The default experiment
carries the stop time, the relative tolerance the model needs in the importer's integrator
(``tolerance``, which FMPy's ``simulate_fmu`` reads) and an output interval (``stepSize``).
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass

from .content import FmuContent, Variable
from .units import si_base_exponents


@dataclass(frozen=True)
class Layout:
    """The first value reference of each block."""

    p: int
    u: int
    x: int
    dx: int
    y: int
    z: int
    end: int

    @classmethod
    def of(cls, c: FmuContent) -> "Layout":
        p = 1
        u = p + len(c.parameters)
        x = u + len(c.inputs)
        dx = x + len(c.states)
        y = dx + len(c.states)
        z = y + len(c.outputs)
        return cls(p, u, x, dx, y, z, z + len(c.indicators))


@dataclass(frozen=True)
class Experiment:
    stop_time: float
    tolerance: float
    step_size: float


def _num(v: float) -> str:
    return repr(float(v))


def _attrs(v: Variable, with_start: bool) -> dict[str, str]:
    a = {}
    if v.unit:
        a["unit"] = v.unit
    if with_start and v.start is not None:
        a["start"] = _num(v.start)
    if v.min is not None:
        a["min"] = _num(v.min)
    if v.max is not None:
        a["max"] = _num(v.max)
    if v.nominal is not None:
        a["nominal"] = _num(v.nominal)
    return a


def _rows(c: FmuContent, lay: Layout):
    """(vr, variable, causality, variability, initial, with start, derivative-of vr) in vr order."""
    rows = [(0, Variable("time", "simulation time", "s"), "independent", "continuous", None, False, None)]
    rows += [(lay.p + i, v, "parameter", "tunable", "exact", True, None) for i, v in enumerate(c.parameters)]
    rows += [(lay.u + i, v, "input", "continuous", None, True, None) for i, v in enumerate(c.inputs)]
    for i, v in enumerate(c.states):
        rows.append((lay.x + i, v, "local", "continuous", "calculated" if v.calculated else "exact",
                     not v.calculated, None))
    for i, v in enumerate(c.states):
        der = Variable(f"der({v.name})", f"time derivative of {v.name}")
        rows.append((lay.dx + i, der, "local", "continuous", "calculated", False, lay.x + i))
    rows += [(lay.y + i, v, "output", "continuous", "calculated", False, None) for i, v in enumerate(c.outputs)]
    rows += [(lay.z + i, v, "local", "continuous", "calculated", False, None) for i, v in enumerate(c.indicators)]
    return rows


def _units(root: ET.Element, units: set[str]) -> None:
    used = sorted(u for u in units if si_base_exponents(u) is not None)
    if not used:
        return
    defs = ET.SubElement(root, "UnitDefinitions")
    for u in used:
        unit = ET.SubElement(defs, "Unit", {"name": u})
        ET.SubElement(unit, "BaseUnit", {b: str(e) for b, e in si_base_exponents(u).items()})


def _experiment(root: ET.Element, e: Experiment) -> None:
    ET.SubElement(root, "DefaultExperiment", {"startTime": "0.0", "stopTime": _num(e.stop_time),
                                              "tolerance": _num(e.tolerance), "stepSize": _num(e.step_size)})


#: the tool name of the FMU's annotations
TOOL = "pbc-bond"


def _structure(parent: ET.Element, structure: Mapping[str, str]) -> None:
    """``<Structure><Option name= value=/>...``: the model options the FMU was built with."""
    st = ET.SubElement(parent, "Structure")
    for k, v in structure.items():
        ET.SubElement(st, "Option", {"name": k, "value": v})


def model_description(c: FmuContent, version: int, token: str, experiment: Experiment,
                      provenance: Mapping, description: str, structure: Mapping[str, str] | None = None) -> bytes:
    """The XML text (UTF-8) of the model description for FMI ``version`` (2 or 3).

    ``structure`` (``{option: value}``): recorded as an annotation of tool :data:`TOOL`
    (FMI 2.0 ``VendorAnnotations/Tool``, FMI 3.0 ``Annotations/Annotation``).
    """
    lay = Layout.of(c)
    rows = _rows(c, lay)
    tool = f"pbc-bond {provenance['pbc_bond']} (casadi {provenance['casadi']} code generation)"
    common = {"modelName": c.ident, "description": description, "generationTool": tool,
              "variableNamingConvention": "flat"}
    if version == 2:
        root = ET.Element("fmiModelDescription", {"fmiVersion": "2.0", **common, "guid": token,
                                                  "numberOfEventIndicators": str(len(c.indicators))})
        ET.SubElement(root, "ModelExchange", {"modelIdentifier": c.ident, "needsExecutionTool": "false",
                                              "completedIntegratorStepNotNeeded": "true",
                                              "canNotUseMemoryManagementFunctions": "true",
                                              "providesDirectionalDerivative": "true"})
        _units(root, c.units)
        _experiment(root, experiment)
        if structure:
            _structure(ET.SubElement(ET.SubElement(root, "VendorAnnotations"), "Tool", {"name": TOOL}), structure)
        mv = ET.SubElement(root, "ModelVariables")
        index = {}
        for k, (vr, v, causality, variability, initial, with_start, der) in enumerate(rows, start=1):
            index[vr] = k
            a = {"name": v.name, "valueReference": str(vr), "causality": causality, "variability": variability}
            if v.description:
                a["description"] = v.description
            if initial and causality != "parameter":
                a["initial"] = initial
            sv = ET.SubElement(mv, "ScalarVariable", a)
            real = _attrs(v, with_start)
            if der is not None:
                real["derivative"] = str(index[der])
            ET.SubElement(sv, "Real", real)
        ms = ET.SubElement(root, "ModelStructure")
        outs = ET.SubElement(ms, "Outputs")
        for i in range(len(c.outputs)):
            ET.SubElement(outs, "Unknown", {"index": str(index[lay.y + i])})
        ders = ET.SubElement(ms, "Derivatives")
        for i in range(len(c.states)):
            ET.SubElement(ders, "Unknown", {"index": str(index[lay.dx + i])})
        init = ET.SubElement(ms, "InitialUnknowns")
        unknown = [lay.x + i for i, v in enumerate(c.states) if v.calculated]
        unknown += [lay.dx + i for i in range(len(c.states))] + [lay.y + i for i in range(len(c.outputs))]
        for vr in sorted(unknown, key=index.get):
            ET.SubElement(init, "Unknown", {"index": str(index[vr])})
    else:
        root = ET.Element("fmiModelDescription", {"fmiVersion": "3.0", **common, "instantiationToken": token})
        ET.SubElement(root, "ModelExchange", {"modelIdentifier": c.ident, "needsCompletedIntegratorStep": "false",
                                              "providesDirectionalDerivatives": "true"})
        _units(root, c.units)
        _experiment(root, experiment)
        mv = ET.SubElement(root, "ModelVariables")
        for vr, v, causality, variability, initial, with_start, der in rows:
            a = {"name": v.name, "valueReference": str(vr), "causality": causality, "variability": variability}
            if v.description:
                a["description"] = v.description
            if initial and causality != "parameter":
                a["initial"] = initial
            a.update(_attrs(v, with_start))
            if der is not None:
                a["derivative"] = str(der)
            ET.SubElement(mv, "Float64", a)
        ms = ET.SubElement(root, "ModelStructure")
        for i in range(len(c.outputs)):
            ET.SubElement(ms, "Output", {"valueReference": str(lay.y + i)})
        for i in range(len(c.states)):
            ET.SubElement(ms, "ContinuousStateDerivative", {"valueReference": str(lay.dx + i)})
        unknown = [lay.x + i for i, v in enumerate(c.states) if v.calculated]
        unknown += [lay.dx + i for i in range(len(c.states))] + [lay.y + i for i in range(len(c.outputs))]
        for vr in sorted(unknown):
            ET.SubElement(ms, "InitialUnknown", {"valueReference": str(vr)})
        for i in range(len(c.indicators)):
            ET.SubElement(ms, "EventIndicator", {"valueReference": str(lay.z + i)})
        if structure:
            _structure(ET.SubElement(ET.SubElement(root, "Annotations"), "Annotation", {"type": TOOL}), structure)
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)
