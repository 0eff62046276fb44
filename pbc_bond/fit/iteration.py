"""The base of IPOPT iteration callbacks (casadi's ``iteration_callback``): nlpsol's outputs in,
one flag out (return 1 from :meth:`eval` to stop IPOPT)."""
from __future__ import annotations

import casadi as cs


class IterationCallback(cs.Callback):
    """An IPOPT iteration callback for an NLP of ``nx`` variables and ``ng`` constraints.

    A subclass sets its own attributes, then calls ``self.construct(name, {})``, and implements
    ``eval(arg)`` (``arg[0]`` the iterate ``x``, ``arg[1]`` the objective ``f``) returning
    ``[0]`` to go on or ``[1]`` to stop.
    """

    def __init__(self, nx: int, ng: int = 0) -> None:
        cs.Callback.__init__(self)
        self.nx, self.ng = nx, ng

    def get_n_in(self):
        return cs.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return cs.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        name = cs.nlpsol_out(i)
        if name in ("x", "lam_x"):
            return cs.Sparsity.dense(self.nx, 1)
        if name == "f":
            return cs.Sparsity.dense(1, 1)
        if name in ("g", "lam_g") and self.ng:
            return cs.Sparsity.dense(self.ng, 1)
        return cs.Sparsity(0, 0)
