"""All bond variables of a graph as one symbol vector, and the concatenations the
generation uses (casadi calls from Python are costly: see :mod:`pbc_bond.equations`)."""
from __future__ import annotations

import casadi as cs

from ..graph import BondGraph

VarKey = tuple[str, str]  # (bond name, "e" | "f")


def broadcast(expr, k: int) -> cs.SX:
    """``expr`` as a column of ``k`` rows (a scalar is repeated)."""
    x = cs.SX(expr)
    if x.numel() == 1 and k != 1:
        return cs.repmat(x, k, 1)
    return cs.vec(x)


class BondVariables:
    """All bond variables of a graph as one symbol vector, bond by bond, effort then flow.

    Per bond (in ``graph.bonds`` order): ``offset[i]`` of its effort in :attr:`W` (its flow
    follows at ``offset[i] + dim[i]``), ``dim[i]``, and whether both ends have the scalar
    product ``e * f`` as power (``scalar[i]``, the fast path of :func:`~pbc_bond.equations.assembly.powers`).
    """

    def __init__(self, graph: BondGraph) -> None:
        self.bond_index: dict[str, int] = {}
        self.offset: list[int] = []
        self.dim: list[int] = []
        self.scalar: list[bool] = []
        names: list[str] = []
        n = 0
        bi, off, dims, scalar = self.bond_index, self.offset, self.dim, self.scalar
        for i, b in enumerate(graph.bonds):
            nm, dim = b.name, b.dim
            bi[nm] = i
            off.append(n)
            dims.append(dim)
            scalar.append(b.scalar)
            if dim == 1:
                names += (nm + ".e", nm + ".f")
            else:
                names += [f"{nm}.{var}{k}" for var in ("e", "f") for k in range(dim)]
            n += 2 * dim
        self.names = names
        self.n = n
        self.W = cs.SX.sym("bondvar", n)
        self._prefix = "bondvar_"  # (casadi names the entries of W bondvar_0, bondvar_1, ...)
        self._cache: dict[VarKey, cs.SX] = {}

    def indices_in(self, expr: cs.SX) -> list[int]:
        """Indices in :attr:`W` of the bond variables ``expr`` depends on (from the names of its
        symbols, ``bondvar_<i>``: linear in the size of ``expr``, not of W)."""
        prefix = self._prefix
        return [int(n[len(prefix):]) for n in (v.name() for v in cs.symvar(expr)) if n.startswith(prefix)]

    def slot(self, key: VarKey) -> tuple[int, int]:
        """``(offset, dim)`` of one bond variable in :attr:`W`."""
        i = self.bond_index[key[0]]
        d = self.dim[i]
        return (self.offset[i] if key[1] == "e" else self.offset[i] + d), d

    def sym(self, key: VarKey) -> cs.SX:
        if key not in self._cache:
            a, d = self.slot(key)
            self._cache[key] = self.W[a] if d == 1 else self.W[a:a + d]
        return self._cache[key]

    def index(self, key: VarKey) -> list[int]:
        a, d = self.slot(key)
        return list(range(a, a + d))

    def key_of(self, i: int) -> VarKey:
        name = self.names[i]
        bond, _, var = name.rpartition(".")
        return bond, var[0]


def cat(parts: list[cs.SX]) -> cs.SX:
    """The column concatenation of ``parts`` (each flattened column-major).

    Dense parts are written into one preallocated column by nonzero slices.  casadi's vertcat
    costs ~0.3 us per entry on a 10^5-entry SX, about 8x more."""
    parts = [p if p.size2() == 1 else cs.vec(p) for p in (cs.SX(q) if not isinstance(q, cs.SX) else q for q in parts)]
    if not parts:
        return cs.SX(0, 1)
    if len(parts) == 1:
        return parts[0]
    if not all(p.is_dense() for p in parts):
        return cs.vertcat(*parts)
    out = cs.SX(cs.Sparsity.dense(sum(p.size1() for p in parts), 1))
    a = 0
    for p in parts:
        n = p.size1()
        if n:
            out.nz[a:a + n] = p
        a += n
    return out

