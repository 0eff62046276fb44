"""The law context of one element: what :meth:`~pbc_bond.element.Element.law` is handed
(the :class:`~pbc_bond.element.LawContext` protocol), writing into a :class:`Collector`."""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Mapping

import casadi as cs

from ..element import EFFORT_OUT, FLOW_OUT, Bounds, Element, EventSpec
from ..errors import BondGraphError
from ..graph import Bond, PortRef
from .variables import broadcast

if TYPE_CHECKING:
    from .collect import Collector


@dataclass
class StateBlock:
    """States declared by one law call: one state, or one per element of a batch."""

    names: list[str]
    symbol: cs.SX
    initial: cs.SX
    nominal: cs.SX
    elements: list[str]
    derivative: cs.SX | None = None


class NotBatchable(Exception):
    """A batched law asked for something only the element-by-element context offers."""


class Setters:
    """The four output setters of a law context, all through its ``_assign``."""

    def set_e(self, port: str, expr) -> None:
        self._assign(port, "e", expr)

    def set_f(self, port: str, expr) -> None:
        self._assign(port, "f", expr)

    def set_e_derivative(self, port: str, quantity) -> None:
        self._assign(port, "e", quantity, derivative=True)

    def set_f_derivative(self, port: str, quantity) -> None:
        self._assign(port, "f", quantity, derivative=True)


class ElementContext(Setters):
    """The :class:`~pbc_bond.element.LawContext` handed to one element's law (each request
    is recorded in the :class:`~.collect.Collector` at once)."""

    def __init__(self, builder: "Collector", el: Element) -> None:
        self.b = builder
        self.el = el
        self.t = builder.t

    # ports --------------------------------------------------------------
    def _bond(self, port: str) -> Bond:
        try:
            return self.b.port_bond[(self.el.name, port)]
        except KeyError:
            raise BondGraphError(f"element '{self.el.name}' has no connected port '{port}'") from None

    def causality(self, port: str) -> str:
        self._bond(port)  # an unconnected port raises, naming the element
        return self.b.causality_of(self.el.name, port)

    def sign(self, port: str) -> int:
        bond = self._bond(port)
        return 1 if bond.head == PortRef(self.el.name, port) else -1

    def e(self, port: str) -> cs.SX:
        return self.b.vars.sym((self._bond(port).name, "e"))

    def f(self, port: str) -> cs.SX:
        f = self.b.vars.sym((self._bond(port).name, "f"))
        return f if self.sign(port) > 0 else -f  # (a Python int times SX costs ~25 us in casadi's wrapper)

    def _assign(self, port: str, var: str, expr, derivative: bool = False) -> None:
        bond = self._bond(port)
        want = EFFORT_OUT if var == "e" else FLOW_OUT
        if self.causality(port) != want:
            raise BondGraphError(
                f"element '{self.el.name}' tried to set the {var} of port '{port}', which its causality "
                f"({self.causality(port)}) makes an input"
            )
        key = (bond.name, var)
        idx = self.b.vars.index(key)
        if self.b.status[idx].any():
            raise BondGraphError(f"bond variable {key} defined twice (by '{self.el.name}')")
        x = cs.SX(expr)
        if x.numel() not in (1, len(idx)):
            raise BondGraphError(f"element '{self.el.name}' set the {var} of port '{port}' to an expression "
                                 f"of {x.numel()} entries; the bond carries {len(idx)}")
        x = broadcast(x, len(idx))
        if var == "f" and self.sign(port) < 0:
            x = -x
        self.b.add_definition(idx, x, [self.el.name] * len(idx), derivative)

    # parameters, states, refs ------------------------------------------------
    def param(self, name: str, bounds: Bounds | None = None) -> cs.SX:
        return self.b.param_expr(self.el, name, bounds)

    def state(self, name: str, initial, nominal=None) -> cs.SX:
        full = f"{self.el.name}.{name}"
        if full in self.b.state_at:
            raise BondGraphError(f"state '{full}' declared twice")
        sym = cs.SX.sym(full)
        init = cs.SX(initial)
        nom = cs.SX(nominal) if nominal is not None else cs.fmax(cs.fabs(init), 1e-300)
        self.b.add_states(StateBlock([full], sym, init, nom, [self.el.name]))
        return sym

    def der(self, name: str, expr) -> None:
        block, _ = self.b.state_at[f"{self.el.name}.{name}"]
        self.b.state_blocks[block].derivative = cs.SX(expr)

    def ref(self, name: str) -> cs.SX:
        """A graph variable by name (:mod:`pbc_bond.names`; in the element's scope first)."""
        return self.b.ref(name, self.el)

    def energy(self, expr) -> None:
        self.b.energy.append(([self.el.name], cs.SX(expr)))

    def dissipation(self, expr) -> None:
        """Declare this element's internal dissipated power (a storage with losses)."""
        self.b.dissipation[self.el.name] = cs.SX(expr)

    def integral(self, name: str, expr) -> None:
        """Integrate ``expr`` as a quadrature of the DAE, reported as ``"<element>.<name>"``."""
        self.b.integrals[f"{self.el.name}.{name}"] = cs.SX(expr)

    def output(self, name: str, expr) -> None:
        self.b.extra_outputs[f"{self.el.name}.{name}"] = cs.SX(expr)

    def event(self, indicator, reset: Mapping[str, cs.SX], direction: int = -1, name: str = "") -> None:
        full = {f"{self.el.name}.{k}" if "." not in k else k: cs.SX(v) for k, v in reset.items()}
        self.b.events.append(EventSpec(name or f"{self.el.name}.event{len(self.b.events)}",
                                       cs.SX(indicator), full, direction, self.el.name))

