"""Transfer functions of a switched graph by two methods that check each other.

* ``"averaged"``: the state-space averaged model (:func:`pbc_bond.averaging.averaged`)
  linearised at its equilibrium (:func:`pbc_bond.linear.linearise`): a rational transfer
  function, exact for the averaged model at every frequency, a model of the switched
  converter well below the switching frequency.
* ``"switched"``: the switched model's own small-signal response about its periodic steady
  state (:func:`pbc_bond.pss.periodic_steady_state`, :func:`pbc_bond.switched.switched_response`),
  valid up to half the switching frequency.
"""
from __future__ import annotations

import time as _time
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from .errors import ParameterError
from .switched import FrequencyResponse

METHODS = ("averaged", "switched")


@dataclass
class Bode:
    """A transfer function and the operating point it was taken at.

    Attributes
    ----------
    response : FrequencyResponse
    operating_point : dict
        The input's value and each output's value (averaged: at the equilibrium; switched:
        its mean over the period), and the states (averaged: ``"states"`` at the equilibrium;
        switched: ``"x0"``, the periodic state at ``t0``), SI.
    pss : PeriodicSteadyState or None
        The periodic steady state (switched method).
    system : StateSpace or None
        The averaged model's state-space system (averaged method).
    """

    response: FrequencyResponse
    operating_point: dict
    pss: object = None
    system: object = None


def transfer_function(graph, input: str, outputs: Sequence[str], f_Hz: Sequence[float], method: str = "averaged",
                      period: float | None = None, t0: float = 0.0, params: Mapping[str, float] | None = None,
                      quasi_static: Sequence[str] | None = None, tol: float = 1e-8,
                      monodromy: str = "auto") -> Bode:
    """``outputs / input`` of a switched graph at ``f_Hz`` (module docstring).

    Parameters
    ----------
    graph : BondGraph
        A graph with clocked switches (:meth:`~pbc_bond.element.Element.averaged_phases`).
    input : str
        A parameter (``"duty"``, ``"V_in.e"``) or a source's name.
    outputs : sequence of str
        Series names (states, outputs, aliases such as ``"C_out.v"``).
    f_Hz : sequence of float
    method : "averaged" or "switched"
    period : float, optional
        The switching period (s); default: the clocks' own.
    t0 : float
        Start of the shooting period (switched method).
    params : mapping, optional
        Parameter values by name (SI).
    quasi_static : sequence of str, optional
        States the averaged model holds quasi-static (default: found).
    tol : float
        Periodic steady state tolerance (switched method).
    monodromy : str
        How the shooting forms its monodromy matrix (switched method;
        :func:`pbc_bond.pss.periodic_steady_state`).

    Returns
    -------
    Bode
    """
    from .averaging import averaged
    from .linear import linearise
    if method not in METHODS:
        raise ParameterError(f"transfer_function: method must be one of {', '.join(METHODS)}, not {method!r}")
    f = np.asarray(f_Hz, float)
    t_wall = _time.perf_counter()
    if method == "averaged":
        am = averaged(graph, quasi_static)
        ss = linearise(am, [input], list(outputs), params=params)
        H = ss.frequency_response(f)[:, :, 0]
        op = {input: float(ss.u_op[0]), **dict(zip(outputs, map(float, ss.y_op))),
              "states": dict(zip(ss.states, map(float, ss.x_op)))}
        return Bode(FrequencyResponse(f, H, input, list(outputs), method, _time.perf_counter() - t_wall), op,
                    system=ss)
    from .pss import periodic_steady_state
    from .simulate import _model_of
    from .switched import switched_response
    if period is None:
        from .averaging import switches
        clocks = {T for _, T, _, _ in switches(graph).values()}
        period = clocks.pop() if len(clocks) == 1 else None
        if period is None:
            raise ParameterError("transfer_function: give the switching period (the clocks declare none, or several)")
    if f.size and f.max() >= 0.5 / period:
        raise ParameterError(f"transfer_function: the switched method is valid below half the switching frequency "
                             f"({0.5 / period:g} Hz); the highest frequency asked is {f.max():g} Hz")
    model = _model_of(graph, False)
    pss = periodic_steady_state(model, period, params=params, t0=t0, tol=tol, monodromy=monodromy)
    fr = switched_response(model, pss, input, outputs, f)
    system_input = model.dae.p_names[_input_index(model, input)]
    op = {input: float(pss.params[model.dae.p_names.index(system_input)]), **{o: pss.mean(o) for o in outputs},
          "x0": dict(pss.x0)}
    fr.wall_s = _time.perf_counter() - t_wall
    return Bode(fr, op, pss=pss)


def _input_index(model, name: str) -> int:
    from .linear import system_of
    return system_of(model).input_index(name)
