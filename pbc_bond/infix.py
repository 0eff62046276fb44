"""Print a scalar casadi SX expression as an infix string for another tool (SPICE).

A constitutive law is written once, as a casadi expression; this module walks the
expression graph and writes the same law in the target's syntax, so the SPICE netlist of a
nonlinear element cannot drift from the law we simulate.
"""
from __future__ import annotations

from typing import Callable, Mapping

import casadi as cs

from .errors import BondGraphError

_BINARY = {cs.OP_ADD: "+", cs.OP_SUB: "-", cs.OP_MUL: "*", cs.OP_DIV: "/"}
_UNARY = {cs.OP_SQRT: "sqrt", cs.OP_EXP: "exp", cs.OP_LOG: "ln", cs.OP_TANH: "tanh",
          cs.OP_SIN: "sin", cs.OP_COS: "cos", cs.OP_FABS: "abs", cs.OP_FLOOR: "floor",
          cs.OP_CEIL: "ceil", cs.OP_TAN: "tan", cs.OP_ATAN: "atan", cs.OP_SINH: "sinh",
          cs.OP_COSH: "cosh", cs.OP_SIGN: "sgn"}


def to_infix(expr, names: Mapping[str, str], max_nodes: int = 20000) -> str:
    """Infix text of a scalar expression in ngspice B-source syntax.

    Parameters
    ----------
    expr : casadi.SX or float
        Scalar expression.
    names : mapping
        Symbol name -> text that replaces it (e.g. ``{"t": "time", "v": "V(n1,n2)"}``).
    max_nodes : int
        Guard against an expression that expands exponentially as a tree.

    Raises
    ------
    BondGraphError
        For an unknown symbol or an operation the target has no equivalent for.
    """
    x = cs.SX(expr)
    if x.numel() != 1:
        raise BondGraphError(f"to_infix needs a scalar expression, got shape {x.shape}")
    count = [0]

    def w(e: cs.SX) -> str:
        count[0] += 1
        if count[0] > max_nodes:
            raise BondGraphError("expression too large to print as a tree (shared subexpressions)")
        if e.is_constant():
            return repr(float(e))
        if e.is_symbolic():
            n = e.name()
            if n not in names:
                raise BondGraphError(
                    f"expression uses '{n}', which has no equivalent in the netlist; "
                    f"known: {', '.join(sorted(names)) or '(none)'}")
            return names[n]
        op = e.op()
        a = w(e.dep(0))
        if op in _BINARY:
            return f"({a}{_BINARY[op]}{w(e.dep(1))})"
        if op in _UNARY:
            return f"{_UNARY[op]}({a})"
        if op == cs.OP_NEG:
            return f"(-{a})"
        if op == cs.OP_SQ:
            return f"({a}*{a})"
        if op == cs.OP_TWICE:
            return f"(2*{a})"
        if op == cs.OP_INV:
            return f"(1/{a})"
        if op in (cs.OP_POW, cs.OP_CONSTPOW):
            return f"pow({a},{w(e.dep(1))})"
        if op == cs.OP_FMAX:
            return f"max({a},{w(e.dep(1))})"
        if op == cs.OP_FMIN:
            return f"min({a},{w(e.dep(1))})"
        if op == cs.OP_FMOD:
            b = w(e.dep(1))
            return f"({a}-{b}*floor({a}/{b}))"
        # logic as arithmetic on ngspice's unit step u(x) (1 for x > 0): B-source Newton
        # iterations differentiate these cleanly, unlike the ternary operator
        if op == cs.OP_LT:
            return f"u({w(e.dep(1))}-{a})"
        if op == cs.OP_LE:
            return f"(1-u({a}-{w(e.dep(1))}))"
        if op == cs.OP_NOT:
            return f"(1-{a})"
        if op == cs.OP_EQ:
            return f"(1-u({a}-{w(e.dep(1))})-u({w(e.dep(1))}-{a}))"
        if op == cs.OP_AND:
            return f"({a}*{w(e.dep(1))})"
        if op == cs.OP_OR:
            return f"(1-(1-{a})*(1-{w(e.dep(1))}))"
        if op == cs.OP_IF_ELSE_ZERO:
            return f"({a}*{w(e.dep(1))})"
        raise BondGraphError(f"casadi operation code {op} has no netlist equivalent (expression {e})")

    return w(x)


def spice_namer(names: Mapping[str, str]) -> Callable[[object], str]:
    """A one-argument printer bound to a symbol table."""
    return lambda expr: to_infix(expr, names)
