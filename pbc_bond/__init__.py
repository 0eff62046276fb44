"""pbc-bond: acausal bond-graph modelling of energy converters on casadi.

Public API
----------
BondGraph, new          assemble a graph (verbs: add, connect, expose, param)
assign_causality        SCAP, returns a Causality
build_dae               the casadi DAE of a graph
draw                    render a graph as a bond graph (matplotlib)
Model, simulate         compile once, simulate with cvodes/idas; Result with a Ledger
domains, smooth, units  energy domains, smooth regularisations, unit helpers at the edges
io                      the one writer of every output file (atomic), provenance
optimise                design optimisation with exact sensitivities, multistart (pbc_bond.optimise)
export_fmu              an FMI 2.0 or 3.0 Model-Exchange FMU of a graph (pbc_bond.fmi)
linearise, equilibrium  named state-space systems from exact Jacobians (pbc_bond.linear)
periodic_steady_state   a clocked model's periodic steady state by Newton shooting (pbc_bond.pss)
averaged                the state-space averaged model of a switched graph (pbc_bond.averaging)
switched_response       small-signal response of a switched model about its PSS (pbc_bond.switched)
transfer_function       either of them as a Bode (pbc_bond.frequency)
"""
from . import domains, io, smooth, units
from .causality import Causality, assign_causality
from .draw import Drawing, draw
from .element import EFFORT_OUT, FLOW_OUT, Element, Parameter, Port
from .equations import DAE, build_dae
from .errors import (BondConnectionError, BondGraphError, CausalityError, FMUExportError,
                     OutputPathError, ParameterError, SolverError)
from .fmi import export_fmu
from .graph import BondGraph, PortRef, new
from .result import Ledger, Result
from .simulate import Model, simulate
from .optimise import OptimiseResult, optimise, verify_grid  # noqa: E402  (the function shadows its module name)
from .linear import StateSpace, equilibrium, linearise
from .pss import PeriodicSteadyState, periodic_steady_state
from .averaging import AveragedModel, averaged
from .switched import FrequencyResponse, switched_response
from .frequency import Bode, transfer_function

__all__ = [
    "BondGraph", "new", "PortRef", "Element", "Parameter", "Port", "EFFORT_OUT", "FLOW_OUT",
    "assign_causality", "Causality", "build_dae", "DAE", "Model", "simulate", "Result", "Ledger",
    "BondGraphError", "BondConnectionError", "CausalityError", "FMUExportError", "OutputPathError",
    "ParameterError", "SolverError", "export_fmu",
    "draw", "Drawing", "domains", "io", "smooth", "units", "optimise", "OptimiseResult", "verify_grid",
    "linearise", "equilibrium", "StateSpace", "periodic_steady_state", "PeriodicSteadyState", "averaged",
    "AveragedModel", "switched_response", "FrequencyResponse", "transfer_function", "Bode",
]
__version__ = "0.1.0"
