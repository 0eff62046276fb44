"""From a causal bond graph to a semi-explicit index-1 casadi DAE.

The package, one module per concern:

* :mod:`.context` — the law context of one element (:class:`~pbc_bond.element.LawContext`);
* :mod:`.batching` — identical elements' laws called once, on vectors;
* :mod:`.collect` — what the laws define, and the names they refer to
  (:mod:`pbc_bond.names`) resolved to symbols;
* :mod:`.ordering` — substitution order and tearing of algebraic loops;
* :mod:`.assembly` — the DAE, its ledger (:class:`.dae.LedgerSpec`) and checks;
* :mod:`.variables`, :mod:`.dae` — the bond-variable vector and the result types.

Each element's law, called for the causality SCAP gave it, defines the output variable of
each of its ports as a casadi expression of its inputs.  Those definitions form a directed
graph over bond variables.  Its cycles are algebraic loops: they are torn (greedy
feedback-vertex choice) and the tear variables become algebraic unknowns ``z`` with residuals
``z - def(z) = 0``.  Storages in derivative causality get their output as an algebraic unknown
too, with the residual ``z - dQ/dt``, ``dQ/dt`` obtained by automatic differentiation
(``jtimes``) along the ODE; this is index 1 as long as ``Q`` depends on states only, and an
error naming the storage otherwise.  Everything else is resolved by sequential substitution
(``casadi.substitute_inplace``), so no expression is duplicated.

Generation is vectorised where it can be, because a casadi call from Python costs 5-25 us
and a graph of 10 000 sections has 10^5 bond variables:

* all bond variables are one symbol vector ``W``, and every element's power in, every bond
  variable as an output, and the dependency graph (the Jacobian sparsity of the definitions)
  are computed with a handful of casadi calls, not one per bond;
* elements that declare an :meth:`~pbc_bond.element.Element.batch_signature` (the linear
  generic elements) and share it, their causality, bond orientations and parameter kinds
  are *batched*: their law is called once, with vectors for ports, parameters and states.
  A law that asks a batch for something it cannot vectorise (a reference, an event, ...)
  is simply called element by element instead;
* because a batched law is elementwise and reads only its own elements' ports, the
  dependencies of a batch's definitions follow from the symbols of its first row; the
  Jacobian sparsity is computed only for the definitions made element by element.
"""
from .assembly import build_dae
from .batching import BATCH_MIN
from .dae import DAE, LedgerRole, LedgerSeries, LedgerSpec

__all__ = ["DAE", "build_dae", "BATCH_MIN", "LedgerRole", "LedgerSeries", "LedgerSpec"]
