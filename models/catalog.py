"""Every shipped model, registered once in :data:`pbc_bond.registry.REGISTRY`.

Each entry declares its parameters (SI, with units, bounds and docs: from the model's graph
parameters or its parameter file), a builder and a runner with the registry's one signature
``run(values) -> ModelRun``, the series a reader wants plotted, and the derived quantities its
summary reports.  The command line reads only this catalogue.
"""
from __future__ import annotations

import math
from dataclasses import fields
from typing import Iterable, Mapping

from pbc_bond.registry import (REGISTRY, ExportHints, FrequencySpec, ModelEntry, ModelParameter, ModelRun, Quantity,
                               SweepSpec)
from pbc_bond.units import pa_to_psig, si_unit

POSITIVE = ((0.0, math.inf), (True, False))
FRACTION = ((0.0, 1.0), (True, True))


def _graph_parameters(graph, skip: Iterable[str] = ()) -> list[ModelParameter]:
    """The graph-level parameters a builder declares (``BondGraph.param``), as model parameters."""
    return [ModelParameter(n, gp.value, gp.spec.unit, gp.spec.bounds, doc=gp.spec.doc)
            for n, gp in graph.params.items() if n not in skip]


def _entry_parameters(entries: Mapping, bounds: Mapping[str, tuple] = {}) -> list[ModelParameter]:
    """Parameters from a parameter file's entries (``{name: ParamEntry}``); ``bounds`` gives
    ``{name: ((lo, hi), (lo_open, hi_open))}``, positive quantities by default."""
    out = []
    for name, e in entries.items():
        (lo_hi, opened) = bounds.get(name, POSITIVE if e.value > 0 else ((-math.inf, math.inf), (False, False)))
        unit = si_unit(e.unit) if e.unit != "SI" else "1"
        out.append(ModelParameter(name, e.value, unit, lo_hi, opened, doc=e.doc))
    return out


def _set_graph_values(graph, values: Mapping) -> object:
    for name in graph.params:
        if isinstance(values.get(name), float):
            graph.set_param(name, values[name])
    return graph


def _choices(name: str, default: str, choices: tuple[str, ...], doc: str) -> ModelParameter:
    return ModelParameter(name, default, choices=choices, doc=doc)


# ---------------------------------------------------------------------------------- prototype
_PROTOTYPE_CHOICES = {
    "cd_on": ("geometric", "all", "none"), "leak_area": ("appendix", "gap_inch", "gap_mm"),
    "vent": ("slot", "step"), "check_valve": ("dynamic", "quasi_static", "ideal"), "cp_law": ("cp", "gamma_R"),
    "body": ("ball", "slug"), "drive": ("orifices", "eq3", "eq18"), "exhaust": ("fixed", "piston"),
}


def _prototype_options(values: Mapping):
    from . import pbc_prototype as pp
    return pp.PrototypeOptions(**{f.name: values[f.name] for f in fields(pp.PrototypeOptions)})


def _prototype_parameters() -> tuple[ModelParameter, ...]:
    from . import pbc_prototype as pp
    graph = pp.build()
    out = _graph_parameters(graph, skip=("p_tank0",))
    # parameters that only some options declare (the exhaust piston's)
    out += _graph_parameters(pp.build(pp.PrototypeOptions(exhaust="piston")), skip=(*graph.params, "p_tank0"))
    p_tank0 = graph.params["p_tank0"]
    out.append(ModelParameter("p_tank0", lambda v: v["p_supply"], "Pa", p_tank0.spec.bounds,
                              doc="initial tank pressure, absolute (default: p_supply)"))
    opts = pp.PrototypeOptions()
    out += [_choices(f.name, getattr(opts, f.name), _PROTOTYPE_CHOICES[f.name], f"option {f.name} (PrototypeOptions)")
            for f in fields(pp.PrototypeOptions)]
    out.append(ModelParameter("t_end", 0.4, "s", POSITIVE[0], POSITIVE[1], doc="simulated time of one event"))
    return tuple(out)


def _prototype_build(values: Mapping):
    from . import pbc_prototype as pp
    return _set_graph_values(pp.build(_prototype_options(values)), values)


def _prototype_run(values: Mapping) -> ModelRun:
    from . import pbc_prototype as pp
    options = _prototype_options(values)
    declared = pp.model(options).graph.params  # compiled once per option set
    graph_params = {n: values[n] for n in declared if n in values and n not in ("p_supply", "L2", "b", "p_tank0")}
    ev = pp.run_event(values["p_supply"], values["L2"], values["b"], p_tank0=values["p_tank0"],
                      options=options, t_end=values["t_end"], extra=graph_params)
    summary = {"dP_kPa": ev.dP_tank / 1e3, "E_reclaimed_J": ev.E_reclaimed, "E_exhaust_J": ev.E_exhaust,
               "H_check_valve_J": ev.H_check_valve, "eta_pct": 100 * ev.efficiency,
               "ledger_relative_closure": ev.ledger.relative_closure}
    return ModelRun(ev.result, summary, f"{pa_to_psig(values['p_supply']):.0f} psig, L2 = "
                                        f"{values['L2'] * 1e3:.1f} mm, b = {values['b']:g} N s/m")


def _prototype_model(values: Mapping):
    from . import pbc_prototype as pp
    return pp.model(_prototype_options(values))


def _prototype_derive(model, params: Mapping, finals: Mapping) -> dict:
    from . import pbc_prototype as pp
    meta = model.graph.meta
    dP = finals["tank.p"] - params["p_tank0"]
    E_rec = dP * meta["V_tank"] / (meta["gamma"] - 1)  # eq 29
    E_exh = pp.exhaust_energy(params["p_supply"], meta["V_exhaust"], meta["P_atm"], meta["gamma"])  # eq 32
    return {"dP_kPa": dP / 1e3, "E_reclaimed_J": E_rec, "H_check_valve_J": finals["cv.orifice.H_passed"],
            "eta_pct": 100 * E_rec / E_exh}


REGISTRY.register(ModelEntry(
    "pbc_prototype", "Chapter III prototype: one reclamation event from rest (Table 3-2, App. B)",
    _prototype_parameters, _prototype_build, _prototype_run,
    quantities=(Quantity("tank.p", "tank pressure", "Pa", "kPa"), Quantity("cell.ball.z", "ball position", "m", "mm"),
                Quantity("cell.V1.p", "pressure under the ball", "Pa", "kPa"),
                Quantity("cell.V2.p", "pressure above the ball", "Pa", "kPa")),
    derived={"dP_kPa": "tank pressure rise (kPa)", "E_reclaimed_J": "reclaimed energy, eq 29 (J)",
             "E_exhaust_J": "exhaust energy, eq 32 (J)", "H_check_valve_J": "enthalpy through the check valve (J)",
             "eta_pct": "efficiency, eq 34 (%)", "ledger_relative_closure": "energy ledger closure (1)"},
    sweep=SweepSpec(_prototype_model, ("tank.p", "cv.orifice.H_passed"), _prototype_derive, rtol=1e-8, max_step=1e-3,
                    objective="E_reclaimed_J", derive_uses=("p_tank0", "p_supply"),
                    design_bounds={"L2": (0.0533, 0.1422),  # Table 3-3's range
                                   "A_cv_max": (0.5e-6, 11.82e-6)}),  # up to the seat's cross-section
    # FMPy's defaults (BDF5, 1 ms output intervals) run it when the check-valve disk's momentum has a nominal
    # of its scale (pbc_bond.fmi.pilot_run, content.state_nominal), not a round-off-level absolute tolerance
    export=ExportHints(tolerance=1e-8)))


# ---------------------------------------------------------------------------------- lossless
def _lossless_parameters() -> tuple[ModelParameter, ...]:
    from . import pbc_lossless as pl
    return (*_graph_parameters(pl.build()),
            _choices("geometry", "eq10", pl.GEOMETRIES, "eq10: eq 8-10 literally; sphere: the ball's volume out of V2"),
            ModelParameter("t_end", pl.value("t_end"), "s", POSITIVE[0], POSITIVE[1], doc="simulated time"))


def _lossless_build(values: Mapping):
    from . import pbc_lossless as pl
    return _set_graph_values(pl.build(values["geometry"]), values)


def _lossless_run(values: Mapping) -> ModelRun:
    from . import pbc_lossless as pl
    graph_params = {n: values[n] for n in pl.model(values["geometry"]).graph.params}  # compiled once, cached
    r = pl.run(graph_params, t_end=values["t_end"], geometry=values["geometry"])
    summary = {"E_exhaust_J": r.E_exhaust, "E_reclaimed_J": r.E_reclaimed, "efficiency_pct": r.efficiency_pct,
               "ledger_relative_closure": r.result.ledger().relative_closure}
    return ModelRun(r.result, summary, f"exhaust {pa_to_psig(values['p_exhaust']):.0f} psig, supply "
                                       f"{pa_to_psig(values['p_supply']):.0f} psig, L1 = {values['L1'] * 1e3:.0f} mm, "
                                       f"L2 = {values['L2'] * 1e3:.0f} mm")


def _lossless_model(values: Mapping):
    from . import pbc_lossless as pl
    return pl.model(values["geometry"])


def _lossless_derive(model, params: Mapping, finals: Mapping) -> dict:
    from pbc_bond.components.pneumatic import adiabatic_expansion_energy
    meta = model.graph.meta
    E_exh = adiabatic_expansion_energy(params["p_exhaust"], meta["V_exhaust"], meta["P_atm"], meta["gamma"])  # eq 14
    E_rec = finals["cv.orifice.H_passed"]  # eq 17
    return {"E_exhaust_J": E_exh, "E_reclaimed_J": E_rec, "efficiency_pct": 100 * E_rec / E_exh}


REGISTRY.register(ModelEntry(
    "pbc_lossless", "Chapter II lossless PBC: exhaust energy (eq 14), reclaimed enthalpy (eq 17), efficiency",
    _lossless_parameters, _lossless_build, _lossless_run,
    quantities=(Quantity("cell.ball.z", "ball position", "m", "mm"),
                Quantity("cell.V1.p", "pressure under the ball", "Pa", "kPa"),
                Quantity("cell.V2.p", "pressure above the ball", "Pa", "kPa"),
                Quantity("cv.orifice.H_passed", "reclaimed enthalpy", "J")),
    derived={"E_exhaust_J": "exhaust energy, eq 14 (J)", "E_reclaimed_J": "reclaimed enthalpy, eq 17 (J)",
             "efficiency_pct": "efficiency (%)", "ledger_relative_closure": "energy ledger closure (1)"},
    sweep=SweepSpec(_lossless_model, ("cv.orifice.H_passed",), _lossless_derive, rtol=1e-8,
                    objective="efficiency_pct", derive_uses=("p_exhaust",),
                    design_bounds={"L1": (0.125, 0.35), "L2": (0.025, 0.035)}),  # Fig 2-9's map
    export=ExportHints(tolerance=1e-9)))


# ---------------------------------------------------------------------------------- electrical
_CIRCUIT_BOUNDS = {"duty": FRACTION, "v_f": ((0.0, math.inf), (False, False)),
                   "i_load": ((-math.inf, math.inf), (False, False))}


def _boost_parameters() -> tuple[ModelParameter, ...]:
    from . import boost_converter as bc
    sets = bc.parameter_sets()
    out = [_choices("set", "thesis", tuple(sets), "parameter set: thesis (Ch. II values) or steady (10 us period)")]
    for p in _entry_parameters(sets["thesis"], _CIRCUIT_BOUNDS):
        out.append(ModelParameter(p.name, _from_set(p.name), p.unit, p.bounds, p.open_bounds,
                                  doc=f"{p.doc} (default: the set's value)"))
    return tuple(out)


def _from_set(name: str):
    def default(values: Mapping) -> float:
        from . import boost_converter as bc
        return bc.values(str(values["set"]))[name]
    return default


def _boost_build(values: Mapping):
    from . import boost_converter as bc
    return bc.build(values["set"], **{k: v for k, v in values.items() if k != "set"})


def _boost_run(values: Mapping) -> ModelRun:
    from . import boost_converter as bc
    r = bc.run(values["set"], **{k: v for k, v in values.items() if k != "set"})
    base = bc.values(str(values["set"]))
    changed = [k for k, v in values.items() if k in base and v != base[k]]
    which = f"{values['set']} set" + (f" with {', '.join(changed)} changed" if changed else "")
    return ModelRun(r.result, r.summary(), f"{which}: V_in = {values['V_in']:g} V, duty "
                                           f"{values['duty']:g}, period {values['period'] * 1e3:g} ms")


_CIRCUIT_QUANTITIES = (Quantity("C_load.v", "output voltage", "V"), Quantity("L.i", "inductor current", "A"))


def _mid_off(values: Mapping) -> float:
    """The middle of the first off-time (the PWM is on from 0 to duty * period): a shooting
    period starts away from the edges."""
    return 0.5 * (1.0 + values["duty"]) * values["period"]


def _frequency(supply: str, outputs: Mapping[str, str], load: bool = True) -> FrequencySpec:
    """``load``: the graph parameter ``i_load`` (a current drawn from the output) is an input, the
    output impedance's (``converters.load_current``)."""
    inputs = {"duty": "duty", supply: "V_in.e", **({"i_load": "i_load"} if load else {})}
    return FrequencySpec(inputs, outputs, t0=_mid_off)

REGISTRY.register(ModelEntry(
    "boost", "Chapter II electrical boost converter (Fig 2-1..2-5), parameter sets thesis|steady",
    _boost_parameters, _boost_build, _boost_run, quantities=_CIRCUIT_QUANTITIES,
    # boost_converter.run's own tolerance: the FMU under FMPy's defaults then ends within 1e-3 of each column's
    # range of `run --csv` (the switch node's ringing through each off-phase included)
    export=ExportHints(tolerance=1e-7),
    frequency=_frequency("V_in", {"v_out": "C_load.v", "i_L": "L.i"}),
    derived={"v_out_peak_V": "peak output voltage (V)", "i_L_peak_A": "peak inductor current (A)",
             "v_out_mean_last20pct_V": "mean output voltage over the last 20 % (V)",
             "ideal_ratio_V": "ideal V_in/(1-D) (V)", "ledger_relative_closure": "energy ledger closure (1)"}))

_CONVERTER_UNITS = {"V_in": "V", "L": "H", "C": "F", "C1": "F", "R": "ohm", "period": "s", "duty": "1",
                    "r_on": "ohm", "r_off": "ohm", "g_on": "S", "g_off": "S", "edge": "s", "C_sw": "F", "i_load": "A",
                    "t_end": "s"}
_CONVERTER_DOCS = {"V_in": "supply voltage", "L": "inductance (each inductor)", "C": "output capacitance",
                   "C1": "coupling capacitance (Cuk)", "R": "load resistance", "period": "PWM period",
                   "duty": "PWM duty cycle", "r_on": "closed switch resistance", "r_off": "open switch resistance",
                   "g_on": "diode on conductance", "g_off": "diode off conductance", "edge": "switch edge time",
                   "C_sw": "switch-node capacitance",
                   "i_load": "load current drawn from the output node (the output impedance's input)",
                   "t_end": "simulated time"}


def _converter_parameters(skip: tuple[str, ...] = ()) -> tuple[ModelParameter, ...]:
    from . import converters as cv
    out = []
    for name, value in cv.DEFAULTS.items():
        if name in skip:
            continue
        (lo_hi, opened) = _CIRCUIT_BOUNDS.get(name, POSITIVE)
        out.append(ModelParameter(name, value, _CONVERTER_UNITS[name], lo_hi, opened, doc=_CONVERTER_DOCS[name]))
    return tuple(out)


def _converter(name: str, doc: str) -> None:
    def build(values: Mapping):
        from . import converters as cv
        return cv.BUILDERS[name](**values)

    def run(values: Mapping) -> ModelRun:
        from . import converters as cv
        s = cv.steady_output(name, **values)
        res = s.pop("result")
        s.pop("graph")
        return ModelRun(res, s, f"V_in = {values['V_in']:g} V, duty {values['duty']:g}, "
                                f"period {values['period'] * 1e6:g} us, R = {values['R']:g} ohm")

    REGISTRY.register(ModelEntry(
        name, doc, _converter_parameters, build, run,
        quantities=(Quantity("C_out.v", "output voltage", "V"),
                    Quantity("L.i" if name == "buck_boost" else "L2.i", "inductor current", "A")),
        frequency=_frequency("V_in", {"v_out": "C_out.v", "i_L": "L.i"} if name == "buck_boost" else
                             {"v_out": "C_out.v", "i_L": "L2.i", "i_L1": "L1.i", "i_L2": "L2.i", "v_C1": "C1.v"}),
        derived={"v_out_mean_V": "mean output voltage over the last 20 % (V)", "ideal_V": "ideal -V_in D/(1-D) (V)",
                 "efficiency": "load power / supply power (1)", "ledger_relative_closure": "energy ledger closure (1)"}))


_converter("buck_boost", "electrical buck-boost converter, PWM, inverting (Ch. IV's next topology)")
_converter("cuk", "electrical Cuk converter, PWM, inverting (Ch. IV's next topology)")


# ---------------------------------------------------------------------------------- pneumatic
def _pneumatic_parameters(topology: str) -> tuple[ModelParameter, ...]:
    from pbc_bond.params import load_parameters
    from . import pbc_prototype as pp
    from . import pneumatic_converters as pc
    entries = dict(pp.parameters())
    entries.update(load_parameters(pc.PARAMETER_FILE))
    if topology == "cuk":
        entries.update(load_parameters(pc.CUK_PARAMETER_FILE))
    return tuple(_entry_parameters(entries, {"duty": FRACTION, "reset_duty": FRACTION, "reset_delay": FRACTION}))


#: the duty is a number in the PWM clock, not a graph parameter: the supply pressure and the consumer's
#: leak area are the inputs; the load pressure (v_out's) and the ball's velocity (the inductor's flow) the outputs
_PNEUMATIC_NOT_AVERAGED = (
    "the averaged model does not describe a pneumatic converter: the ball carries one full stroke per period "
    "(its position swings over the whole tube, a ripple as large as its mean) and its valves run on clocks with "
    "different duties, so no state is slow against the clock; use --method switched (the small-signal response "
    "about the periodic steady state)")


def _pneumatic(topology: str, doc: str) -> None:
    def build(values: Mapping):
        from . import pneumatic_converters as pc
        return pc.TOPOLOGIES[topology](**values)

    def run(values: Mapping) -> ModelRun:
        from . import pneumatic_converters as pc
        r = pc.run(topology=topology, **values)
        return ModelRun(r.result, r.summary(), f"supply {pa_to_psig(values['p_supply']):.0f} psig, duty "
                                               f"{values['duty']:g}, period {values['period']:g} s")

    outputs = {"p_load": "load.p", "v_ball": "cell.ball.v", **({"mdot_L2": "l2.mdot"} if topology == "cuk" else {})}
    REGISTRY.register(ModelEntry(
        f"pneumatic_{topology}", doc, lambda: _pneumatic_parameters(topology), build, run,
        quantities=(Quantity("load.p", "load pressure", "Pa", "kPa"), Quantity("cell.ball.z", "ball position", "m", "mm")),
        frequency=FrequencySpec({"p_supply": "supply.p", "A_use": "use.area"}, outputs, t0=_mid_off,
                                monodromy="finite_difference", averaged_refusal=_PNEUMATIC_NOT_AVERAGED,
                                switched_tol=1e-7),  # its runs' noise floor at rtol 1e-9: ~2e-8
        derived={"vacuum_kPa": "final load pressure below atmosphere (kPa)", "efficiency_pct":
                 "vacuum exergy / supply exergy (%)", "ledger_relative_closure": "energy ledger closure (1)"}))


_pneumatic("buck_boost", "pneumatic buck-boost from the PBC's parts: draws a vacuum")
_pneumatic("cuk", "pneumatic Cuk from the PBC's parts and a coupling piston: draws a vacuum")


def _volume_flow(name: str) -> None:
    def parameters() -> tuple[ModelParameter, ...]:
        return (ModelParameter("p_in_gauge", 50e3, "Pa", POSITIVE[0], POSITIVE[1],
                               doc="supply pressure above atmosphere (the electrical V_in)"),
                *_converter_parameters(skip=("V_in", "i_load")))

    def build(values: Mapping):
        from pbc_bond.analogue import analogue
        from . import converters as cv
        rest = {k: v for k, v in values.items() if k != "p_in_gauge"}
        return analogue(cv.BUILDERS[name](V_in=values["p_in_gauge"], **rest), "volume_flow")

    def run(values: Mapping) -> ModelRun:
        from . import pneumatic_converters as pc
        rest = {k: v for k, v in values.items() if k != "p_in_gauge"}
        _, s = pc.hydraulic_analogue(name, values["p_in_gauge"], **rest)
        return ModelRun(s.pop("result"), s, f"supply {values['p_in_gauge'] / 1e3:g} kPa gauge, duty {values['duty']:g}")

    REGISTRY.register(ModelEntry(
        f"{name}_volume_flow", f"{name.replace('_', '-')} mapped to the volume-flow domain by analogue()",
        parameters, build, run, quantities=(Quantity("C_out.p", "output gauge pressure", "Pa", "kPa"),),
        frequency=_frequency("p_in", {"p_out": "C_out.p", "Q_L": "L.Q"} if name == "buck_boost" else
                             {"p_out": "C_out.p", "Q_L": "L2.Q", "Q_L1": "L1.Q", "Q_L2": "L2.Q"}, load=False),
        derived={"p_out_gauge_Pa": "mean output gauge pressure (Pa)", "ideal_gauge_Pa": "ideal output (Pa)",
                 "efficiency": "load power / supply power (1)", "ledger_relative_closure": "energy ledger closure (1)"}))


_volume_flow("buck_boost")
_volume_flow("cuk")
