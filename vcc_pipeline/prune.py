"""Fewer regions after the run: drop those the coverage threshold does not need.

``[pipeline] prune = "greedy"``: the regions are put in greedy set-cover order over the
coverage backend's own samples when it offers them (:class:`CoverageSamples`), else
over free samples drawn for this purpose (each next region covers the most samples
not covered yet); the shortest prefix of that order that still satisfies the run's
coverage backend is kept (bisection: the covered share grows with the prefix), and
regions are added back where the kept ones of an overlap component would otherwise
fall apart (the fewest regions along shortest paths in the overlap graph). The kept
regions stay in their original order.

``prune = "cpsat"``: the same, with the greedy prefix replaced by the fewest regions that
cover alpha's share of the samples, solved by CP-SAT from the greedy set (when that is
smaller and satisfies the coverage backend; needs ``ortools``, the ``[cpsat]`` extra).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol, runtime_checkable

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import breadth_first_order, connected_components

__all__ = [
    "CoverageSamples",
    "greedy_order",
    "shortest_satisfying_prefix",
    "reconnect",
    "prune_indices",
    "exact_cover",
]


@runtime_checkable
class CoverageSamples(Protocol):
    """A coverage backend whose estimate is the share of a fixed set of free samples
    (``monte-carlo``): pruning orders the regions over those samples."""

    def samples(self, ctx) -> np.ndarray: ...


def greedy_order(member: np.ndarray) -> list[int]:
    """Region indices in greedy set-cover order over the samples of ``member`` (N, R):
    each next region covers the most samples not covered yet (ties: the lower index);
    regions that add nothing follow in index order."""
    n, r = member.shape
    gain = member.sum(axis=0).astype(np.int64)
    uncovered = np.ones(n, dtype=bool)
    order: list[int] = []
    chosen = np.zeros(r, dtype=bool)
    while len(order) < r:
        g = np.where(chosen, -1, gain)
        k = int(np.argmax(g))
        if g[k] <= 0:
            break
        order.append(k)
        chosen[k] = True
        newly = uncovered & member[:, k]
        uncovered &= ~newly
        gain -= member[newly].sum(axis=0)
    order.extend(int(k) for k in np.flatnonzero(~chosen))
    return order


def shortest_satisfying_prefix(order: Sequence[int], satisfied: Callable[[list[int]], bool]) -> int:
    """The least k >= 1 with ``satisfied(sorted(order[:k]))`` (bisection; ``len(order)``
    must satisfy). ``satisfied`` must be monotone in k, as coverage is."""
    lo, hi = 1, len(order)
    while lo < hi:
        mid = (lo + hi) // 2
        if satisfied(sorted(order[:mid])):
            hi = mid
        else:
            lo = mid + 1
    return hi


def reconnect(kept: set[int], graph: sp.csr_array, labels: np.ndarray) -> set[int]:
    """``kept`` plus the fewest regions (greedily, shortest paths in ``graph``) that make
    the kept regions of each component of ``graph`` (``labels``) connected again."""
    kept = set(kept)
    graph = sp.csr_array(graph)
    for comp in np.unique(labels[sorted(kept)]) if kept else []:
        while True:
            nodes = sorted(k for k in kept if labels[k] == comp)
            sub = graph[nodes][:, nodes]
            count, parts = connected_components(sub, directed=False)
            if count <= 1:
                break
            # grow from the first piece to the nearest kept region of another piece
            piece = {nodes[i] for i in np.flatnonzero(parts == parts[0])}
            path = _path_to_other(graph, piece, set(nodes) - piece)
            kept.update(path)
    return kept


def _path_to_other(graph: sp.csr_array, sources: set[int], targets: set[int]) -> list[int]:
    """The nodes of a shortest path from any of ``sources`` to any of ``targets``."""
    r = graph.shape[0]
    # a virtual source joined to every source node: one breadth-first search
    rows = np.array(sorted(sources))
    link = sp.csr_array(
        (np.ones(rows.size, dtype=bool), (np.zeros(rows.size, dtype=int), rows)), shape=(1, r)
    )
    big = sp.block_array([[sp.csr_array((1, 1), dtype=bool), link], [link.T, graph]], format="csr")
    order, pred = breadth_first_order(big, 0, directed=False, return_predecessors=True)
    hit = next(int(v) - 1 for v in order if int(v) - 1 in targets)
    path, v = [], hit + 1
    while v > 0:
        path.append(v - 1)
        v = int(pred[v])
    return path


def prune_indices(
    member: np.ndarray,
    graph: sp.csr_array,
    labels: np.ndarray,
    satisfied: Callable[[list[int]], bool],
    required: np.ndarray | None = None,
    method: str = "greedy",
    alpha: float | None = None,
) -> tuple[list[int], int]:
    """The indices of the regions to keep (sorted) and how many of them were added back
    for connectivity. ``satisfied(indices)`` asks the coverage backend about a subset;
    ``required`` (P, R) marks the regions holding configurations the user needs: each
    such configuration keeps one region that holds it (the first). ``method = "cpsat"``
    replaces the greedy prefix by :func:`exact_cover` of ``alpha``'s share of the samples
    when that set is smaller and satisfies the coverage backend."""
    order = greedy_order(member)
    k = shortest_satisfying_prefix(order, satisfied)
    cover = set(order[:k])
    if method == "cpsat" and alpha is not None:
        m = member.shape[0]
        need = next(h for h in range(m + 1) if h / m >= alpha) if m else 0
        exact, _ = exact_cover(member, need, sorted(cover))
        if exact is not None and len(exact) < len(cover) and satisfied(sorted(exact)):
            cover = set(exact)
    for row in required if required is not None else []:
        holders = np.flatnonzero(row)
        if holders.size and not cover.intersection(holders.tolist()):
            cover.add(int(holders[0]))
    kept = reconnect(cover, graph, labels)
    return sorted(kept), len(kept) - len(cover)


def exact_cover(member: np.ndarray, need: int, hint: Sequence[int] = (), max_time: float = 10.0):
    """The fewest regions whose union holds at least ``need`` of the samples of ``member``
    (N, R), by CP-SAT (``ortools``, imported here), started from ``hint`` (a feasible
    set, e.g. greedy's). One worker and a deterministic time limit (``max_time``, in
    CP-SAT's deterministic seconds), so the answer does not depend on the machine.
    Returns ``(indices, optimal)``; ``(None, False)`` when no solution was found."""
    from ortools.sat.python import cp_model

    n, r = member.shape
    model = cp_model.CpModel()
    x = [model.new_bool_var(f"x{k}") for k in range(r)]
    # samples covered by the same regions are one row, weighted by their count
    rows, counts = np.unique(member, axis=0, return_counts=True)
    y = []
    for row, count in zip(rows, counts):
        holders = np.flatnonzero(row)
        if holders.size == 0:
            continue
        v = model.new_bool_var("")
        model.add_bool_or([x[k] for k in holders]).only_enforce_if(v)
        y.append((v, int(count)))
    model.add(sum(c * v for v, c in y) >= int(need))
    model.minimize(sum(x))
    chosen = set(int(k) for k in hint)
    for k in range(r):
        model.add_hint(x[k], k in chosen)
    solver = cp_model.CpSolver()
    solver.parameters.num_workers = 1
    solver.parameters.max_deterministic_time = float(max_time)
    solver.parameters.random_seed = 0
    status = solver.solve(model)
    if status not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        return None, False
    return [k for k in range(r) if solver.value(x[k])], status == cp_model.OPTIMAL
