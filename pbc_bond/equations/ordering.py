"""Ordering and tearing: the definitions of the bond variables in an order where each
depends only on earlier ones, and the variables torn out of algebraic loops."""
from __future__ import annotations

import networkx as nx
import numpy as np
import casadi as cs

from .variables import BondVariables, cat


def tear(graph: nx.DiGraph) -> list:
    """Greedy tearing: return nodes whose removal makes ``graph`` acyclic."""
    tears = []
    work = graph.copy()
    while True:
        cyclic = [c for c in nx.strongly_connected_components(work)
                  if len(c) > 1 or any(work.has_edge(n, n) for n in c)]
        if not cyclic:
            return tears
        for comp in cyclic:
            sub = work.subgraph(comp)
            best = max(comp, key=lambda n: (sub.in_degree(n) * sub.out_degree(n), str(n)))
            tears.append(best)
            work.remove_edges_from(list(work.in_edges(best)))


def dependency_edges(vars_: BondVariables, def_rows_var: np.ndarray, vdef: cs.SX,
                      blocks: list[tuple[list[int], cs.SX, tuple[np.ndarray, np.ndarray] | None]] | None = None,
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Edges (row it depends on, row) between the definitions ``W[def_rows_var] = vdef``.

    From the edges batches already know (``blocks``: per definition block its variables,
    expressions and edges or None) and the Jacobian sparsity of the other definitions (of all
    of them without ``blocks``).
    """
    row_of = np.full(vars_.n, -1, dtype=np.int64)
    row_of[def_rows_var] = np.arange(len(def_rows_var))
    srcs, dsts = [], []
    unknown = [(idx, x) for idx, x, deps in blocks if deps is None] if blocks is not None else None
    if blocks is not None:
        for _, _, deps in blocks:
            if deps is not None:
                srcs.append(row_of[deps[0]])
                dsts.append(row_of[deps[1]])
    if unknown is None or unknown:
        expr = vdef if unknown is None else cat([x for _, x in unknown])
        var = def_rows_var if unknown is None else np.array([i for idx, _ in unknown for i in idx], dtype=np.int64)
        rows, cols = cs.jacobian_sparsity(expr, vars_.W).get_triplet()
        rows, cols = np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64)
        srcs.append(row_of[cols] if len(cols) else np.zeros(0, dtype=np.int64))
        dsts.append(row_of[var[rows]] if len(rows) else np.zeros(0, dtype=np.int64))
    src = np.concatenate(srcs) if srcs else np.zeros(0, dtype=np.int64)
    dst = np.concatenate(dsts) if dsts else np.zeros(0, dtype=np.int64)
    keep = src >= 0
    return src[keep], dst[keep]


def substitution_order(vars_: BondVariables, def_rows_var: np.ndarray, vdef: cs.SX,
                        blocks: list[tuple[list[int], cs.SX, tuple[np.ndarray, np.ndarray] | None]] | None = None,
                        ) -> tuple[list[int], list[int]]:
    """Rows of the definitions in an order where each depends only on earlier ones, and the
    rows torn out of algebraic loops.

    Kahn's algorithm on the :func:`dependency_edges` settles every row that is not on or
    behind a cycle (all of them, in a graph without algebraic loops); the rest, usually few,
    are torn and sorted with networkx.
    """
    n_def = len(def_rows_var)
    if n_def == 0:
        return [], []
    src, dst = dependency_edges(vars_, def_rows_var, vdef, blocks)
    order_e = np.argsort(src, kind="stable")
    succ = dst[order_e].tolist()
    ptr = np.concatenate([[0], np.cumsum(np.bincount(src, minlength=n_def))]).tolist()
    indeg = np.bincount(dst, minlength=n_def).tolist()
    stack = [i for i in range(n_def) if indeg[i] == 0]
    order: list[int] = []
    while stack:
        u = stack.pop()
        order.append(u)
        for j in range(ptr[u], ptr[u + 1]):
            v = succ[j]
            indeg[v] -= 1
            if indeg[v] == 0:
                stack.append(v)
    if len(order) == n_def:
        return order, []
    settled = np.zeros(n_def, dtype=bool)
    settled[order] = True
    rest = np.flatnonzero(~settled)
    dep = nx.DiGraph()
    label = {int(r): (*vars_.key_of(int(def_rows_var[r])), int(r)) for r in rest}
    dep.add_nodes_from(label.values())
    inner = ~settled[src] & ~settled[dst]
    dep.add_edges_from((label[int(s)], label[int(d)]) for s, d in zip(src[inner], dst[inner]))
    tears = tear(dep)
    acyclic = dep.copy()
    for n in tears:
        acyclic.remove_edges_from(list(acyclic.in_edges(n)))
    tearset = set(tears)
    order += [n[2] for n in nx.topological_sort(acyclic) if n not in tearset]
    return order, [n[2] for n in tears]

