"""The API reference of pbc-bond, generated from the code when the site is built.

:data:`MODULES` lists the public modules; a module's public names are its ``__all__`` or, without
one, the classes, functions and constants it defines whose names do not start with ``_``.  Each
module gets a page ``api/modules/<module>``, each public name one page, ``api/<module>.<name>``,
under the module it is documented in first
(``pbc_bond.BondGraph``, not again as ``pbc_bond.graph.BondGraph``).  The page of an element
class carries its *contract*, read from the class itself (:mod:`pbc_bond.element`): its ports
with their domain and causal preference, its parameters with unit, bounds, default and doc, and
its law's docstring; the page of a compound (a function returning a graph) lists the ports it
exposes and its parameters.  Nothing here is written by hand, so the pages cannot drift.

As a Sphinx extension (``extensions = ["pbc_api"]``) it writes the pages into ``api/`` of the
source directory when the builder starts; :func:`write_pages` is the same for tests.
"""
from __future__ import annotations

import importlib
import inspect
import math
import re
import types
from dataclasses import dataclass
from pathlib import Path

#: the public modules, in the order of the reference's index: (title, modules)
MODULES: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("Engine", ("pbc_bond", "pbc_bond.graph", "pbc_bond.element", "pbc_bond.domains", "pbc_bond.simulate",
                "pbc_bond.result", "pbc_bond.series", "pbc_bond.errors", "pbc_bond.smooth", "pbc_bond.units",
                "pbc_bond.params", "pbc_bond.io", "pbc_bond.grids", "pbc_bond.native_log", "pbc_bond.cache")),
    ("Studies, fits and exports", ("pbc_bond.fit", "pbc_bond.sweep", "pbc_bond.executors", "pbc_bond.studies",
                                   "pbc_bond.fmu", "pbc_bond.fmi.signals", "pbc_bond.spice", "pbc_bond.analogue", "pbc_bond.draw",
                                   "pbc_bond.plotting")),
    ("Models and the catalogue", ("pbc_bond.registry", "pbc_bond.user_models", "pbc_bond.models",
                                  "pbc_bond.models.catalog", "pbc_bond.models.model_fit",
                                  "pbc_bond.models.pbc_prototype",
                                  "pbc_bond.models.pbc_lossless", "pbc_bond.models.boost_converter",
                                  "pbc_bond.models.converters", "pbc_bond.models.pneumatic_converters",
                                  "pbc_bond.models.pbc_fit", "pbc_bond.models.calibration",
                                  "pbc_bond.models.table33", "pbc_bond.models.bound",
                                  "pbc_bond.models.analogue_comparison", "pbc_bond.models.chapter2_figures",
                                  "pbc_bond.models.thesis_data")),
    ("Components", ("pbc_bond.components", "pbc_bond.components.generic", "pbc_bond.components.electrical",
                    "pbc_bond.components.mechanical", "pbc_bond.components.pneumatic",
                    "pbc_bond.components.compounds", "pbc_bond.components.groups",
                    "pbc_bond.components.signals")),
)


#: the names a user calls: each has an ``Examples`` section, run by tests/docs/test_docstring_examples.py
EXAMPLES_REQUIRED: tuple[str, ...] = (
    "pbc_bond.BondGraph", "pbc_bond.new", "pbc_bond.Model", "pbc_bond.simulate", "pbc_bond.Result",
    "pbc_bond.Ledger", "pbc_bond.assign_causality", "pbc_bond.build_dae", "pbc_bond.export_fmu",
    "pbc_bond.draw", "pbc_bond.optimise", "pbc_bond.fit.fit", "pbc_bond.fit.Measurement",
    "pbc_bond.fit.Experiment", "pbc_bond.sweep.sweep", "pbc_bond.analogue.analogue", "pbc_bond.spice.netlist",
    "pbc_bond.spice.write_deck", "pbc_bond.spice.run_ngspice", "pbc_bond.registry.catalog",
    "pbc_bond.components.generic.Se", "pbc_bond.components.generic.Sf", "pbc_bond.components.generic.C",
    "pbc_bond.components.generic.I", "pbc_bond.components.generic.R", "pbc_bond.components.generic.TF",
    "pbc_bond.components.generic.GY", "pbc_bond.components.generic.Zero", "pbc_bond.components.generic.One",
    "pbc_bond.components.electrical.Circuit", "pbc_bond.components.electrical.Resistor",
    "pbc_bond.components.electrical.Capacitor", "pbc_bond.components.electrical.Inductor",
    "pbc_bond.components.electrical.VoltageSource", "pbc_bond.components.electrical.Switch",
    "pbc_bond.components.electrical.Diode", "pbc_bond.components.signals.pwm",
    "pbc_bond.components.mechanical.Mass", "pbc_bond.components.mechanical.Damper",
    "pbc_bond.components.mechanical.EndStop", "pbc_bond.components.pneumatic.GasVolume",
    "pbc_bond.components.pneumatic.Orifice", "pbc_bond.components.pneumatic.PressureSource",
    "pbc_bond.components.compounds.ball_tube_cell", "pbc_bond.components.compounds.one_way_orifice",
    "pbc_bond.user_models.graph_entry",
)


@dataclass(frozen=True)
class Name:
    """One public name: where it is documented and what it is."""

    module: str
    name: str
    obj: object

    @property
    def qualified(self) -> str:
        return f"{self.module}.{self.name}"

    @property
    def kind(self) -> str:
        if inspect.isclass(self.obj):
            return "class"
        if callable(self.obj):
            return "function"
        if isinstance(self.obj, types.ModuleType):
            return "module"
        return "data"


def module_names(module: str) -> list[str]:
    """The public names of ``module`` (``__all__``, or what it defines without a leading ``_``)."""
    mod = importlib.import_module(module)
    if hasattr(mod, "__all__"):
        return list(mod.__all__)
    out = []
    for n, v in vars(mod).items():
        if n.startswith("_") or isinstance(v, types.ModuleType):
            continue
        if (inspect.isclass(v) or inspect.isfunction(v)) and v.__module__ == module:
            out.append(n)
    return out


def public_names() -> list[Name]:
    """Every public name, each once, at the first module of :data:`MODULES` that lists it."""
    seen: set[int | str] = set()
    out = []
    for _, modules in MODULES:
        for module in modules:
            mod = importlib.import_module(module)
            for n in module_names(module):
                obj = getattr(mod, n)
                if isinstance(obj, types.ModuleType):
                    continue  # a submodule: it has its own page
                key = id(obj) if (inspect.isclass(obj) or callable(obj)) else f"{module}.{n}"
                if key in seen:
                    continue
                seen.add(key)
                out.append(Name(module, n, obj))
    return out


# ------------------------------------------------------------------------------ rst helpers
def _title(text: str, char: str = "=") -> str:
    return f"{text}\n{char * len(text)}\n"


def _cell(text: object) -> str:
    s = " ".join(str(text).split()) or " "
    return s.replace("|", "\\|").replace("*", "\\*").replace("`", "'")


def _table(header: list[str], rows: list[list[object]]) -> str:
    out = [".. list-table::", "   :header-rows: 1", ""]
    for row in [header, *rows]:
        out.append(f"   * - {_cell(row[0])}")
        out += [f"     - {_cell(c)}" for c in row[1:]]
    return "\n".join(out) + "\n"


def _bounds(b) -> str:
    lo, hi = b
    left = "(" if getattr(b, "open", (False, False))[0] or lo == -math.inf else "["
    right = ")" if getattr(b, "open", (False, False))[1] or hi == math.inf else "]"
    return f"{left}{lo:g}, {hi:g}{right}" + (", not 0" if getattr(b, "nonzero", False) else "")


_CAUSALITY = {"effort_out": "imposes the effort", "flow_out": "imposes the flow"}


def _causal(element, port: str) -> str:
    for rule, what in ((element.fixed_causality(), "fixed"), (element.preferred_causality(), "preferred (integral)"),
                       (element.arbitrary_causality(), "either; default")):
        if port in rule:
            return f"{what}: {_CAUSALITY.get(rule[port], rule[port])}"
    return "set by propagation (the element's constraint rule)"


def _parameter_rows(params) -> list[list[object]]:
    return [[p.name, p.unit, _bounds(p.bounds), "required" if p.default is None else f"{p.default!r}", p.doc]
            for p in params]


def element_contract(cls) -> str:
    """The contract section of an element class's page."""
    out = [_title("Contract", "-")]
    try:
        element = cls("x")
        ports = element.port_list()
    except Exception:  # needs constructor arguments (a law, a control signal, ports): say so
        element, ports = None, []
    if ports:
        out.append("Ports (with the default constructor arguments):\n")
        out.append(_table(["port", "domain", "causality"],
                          [[p.name, p.domain.name, _causal(element, p.name)] for p in ports]))
    elif element is not None and type(element).grow_port is not _base_grow_port():
        out.append("Ports: one per bond, grown as bonds reach it (a junction).\n")
    else:
        out.append("Ports: given by the constructor's arguments (see the signature and the example).\n")
    if cls.PARAMS:
        out.append("Parameters (SI):\n")
        out.append(_table(["name", "unit", "bounds", "default", "doc"], _parameter_rows(cls.PARAMS)))
    law = cls.__dict__.get("law") or next((k.__dict__["law"] for k in cls.__mro__ if "law" in k.__dict__), None)
    doc = inspect.getdoc(law) if law is not None else None
    if doc:
        out.append(f"Law ({cls.__name__}.law):\n")
        out.append("\n".join(f"   {line}" for line in ["::", "", *[f"   {ln}" for ln in doc.splitlines()]]) + "\n")
    eqs = sorted(set(re.findall(r"\beqs? ?\d+(?:[-–]\d+)?(?:, \d+(?:[-–]\d+)?)*", " ".join(
        filter(None, (inspect.getdoc(cls), doc))))))
    if eqs:
        out.append(f"Thesis equations the law implements: {'; '.join(eqs)} (see the description above).\n")
    out.append(f"Ledger role: ``{cls.role.value}``; family: ``{cls.family.value}``.\n")
    return "\n".join(out)


def _base_grow_port():
    from pbc_bond.element import Element
    return Element.grow_port


def compound_contract(func) -> str:
    """The ports and parameters of a compound built with its defaults, if it has them."""
    from pbc_bond.graph import BondGraph
    try:
        g = func("x")
    except Exception:
        return ""
    if not isinstance(g, BondGraph):
        return ""
    out = [_title("Contract", "-"), "Exposed ports (built with its defaults, name ``x``):\n"]
    rows = []
    for port, ref in g.exposed.items():
        el = g.elements[ref.element]
        dom = el.ports[ref.port].domain.name if ref.port in el.ports else "?"
        rows.append([port, f"{ref.element.removeprefix('x.')}.{ref.port}", dom])
    out.append(_table(["port", "inner port", "domain"], rows) if rows else "(none)\n")
    params = [[n.removeprefix("x."), p.unit, _bounds(p.bounds), f"{v!r}" if isinstance(v, (int, float)) else "symbolic",
               p.doc] for n, (v, p) in g.parameter_table().items()]
    if params:
        out.append("Parameters of the built graph (SI):\n")
        out.append(_table(["name", "unit", "bounds", "value", "doc"], params))
    return "\n".join(out)


def page(n: Name) -> str:
    """The rst of one name's page."""
    from pbc_bond.element import Element
    directive = {"class": "autoclass", "function": "autofunction", "data": "autodata"}[n.kind]
    body = [_title(n.qualified), f".. currentmodule:: {n.module}\n", f".. {directive}:: {n.name}"]
    if n.kind == "class":
        body.append("   :members:\n   :show-inheritance:\n")
    else:
        body.append("")
    if n.kind == "class" and issubclass(n.obj, Element):
        body.append(element_contract(n.obj))
    elif n.kind == "function" and n.module.startswith("pbc_bond.components.compounds"):
        body.append(compound_contract(n.obj))
    return "\n".join(body) + "\n"


def module_page(module: str, names: list[Name]) -> str:
    body = [_title(module), f".. automodule:: {module}"]
    if any(n.qualified == module for n in names):  # a function of the package shadows the module's name
        body.append("   :no-index:")
    body.append("")
    mine = [n for n in names if n.module == module]
    if mine:
        body += [".. toctree::", "   :maxdepth: 1", ""] + [f"   /api/{n.qualified}" for n in mine]
    return "\n".join(body) + "\n"


def write_pages(outdir: Path) -> list[Path]:
    """Write ``index.rst``, a page per module and a page per public name into ``outdir``."""
    (outdir / "modules").mkdir(parents=True, exist_ok=True)
    names = public_names()
    written = []
    index = [_title("API reference"),
             "Every public name of ``pbc_bond``, ``pbc_bond.components`` and ``pbc_bond.models``, "
             "generated from the code (element pages carry the element's declared contract).\n"]
    for title, modules in MODULES:
        index += [_title(title, "-"), ".. toctree::", "   :maxdepth: 1", ""]
        index += [f"   modules/{m}" for m in modules] + [""]
        for m in modules:
            path = outdir / "modules" / f"{m}.rst"
            path.write_text(module_page(m, names))
            written.append(path)
    for n in names:
        path = outdir / f"{n.qualified}.rst"
        path.write_text(page(n))
        written.append(path)
    (outdir / "index.rst").write_text("\n".join(index) + "\n")
    return written


def _builder_inited(app) -> None:
    write_pages(Path(app.srcdir) / "api")


def setup(app):
    app.connect("builder-inited", _builder_inited)
    return {"version": "1", "parallel_read_safe": True}
