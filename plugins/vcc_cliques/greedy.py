"""Clique cover ``greedy``: repeated greedy maximum clique on the remaining graph.

Each clique is grown by :func:`greedy_max_clique`: take the candidate of highest degree
*inside the current candidate set*, keep its neighbours, repeat (a static degree order
finds cliques under half the optimum on real visibility graphs). The clique's vertices
are removed and the next clique is grown, until one has fewer than ``min_clique_size``
vertices (a truncated cover, as in the paper's TruncatedCliqueCover).

Even with dynamic degrees a single greedy run is easily misled on visibility graphs: on
500-point graphs of the Village scene it finds 0.71 of the maximum clique on average
(0.43 at worst), so later iterations find no clique of 10 while cliques of 15 to 20
exist, and the run stalls. ``restarts`` (default 64) adds greedy runs started at
vertices spread over the graph (:func:`multistart_max_clique`); the best clique is kept,
never smaller than the plain greedy's. On those graphs it reaches 0.99 of the optimum
and covers 2.5 times as many vertices. ``restarts = 0`` is the plain greedy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vcc_pipeline import param

from .cover import CoverParams, CoverState, dense_adjacency, truncated_cover
from .holes import repair_clique

__all__ = [
    "GreedyCliqueCover",
    "GreedyCliqueCoverParams",
    "dense_adjacency",
    "greedy_max_clique",
    "greedy_clique_cover",
    "hole_free_clique",
    "multistart_cliques",
    "multistart_max_clique",
]


@dataclass(frozen=True)
class GreedyCliqueCoverParams(CoverParams):
    restarts: int = param(
        64,
        "extra greedy runs per clique, each started at the highest-degree vertex not "
        "yet in a clique found for it (0: the plain greedy from the whole graph only)",
        ge=0,
    )


def greedy_max_clique(
    adj: np.ndarray,
    candidates: np.ndarray | None = None,
    degrees: np.ndarray | None = None,
) -> np.ndarray:
    """A maximal clique of ``adj`` inside ``candidates``, found greedily.

    ``adj`` is a dense symmetric boolean adjacency with an empty diagonal;
    ``candidates`` a boolean mask or an index array of the vertices allowed (all when
    ``None``). Repeatedly takes the candidate of highest degree *within the current
    candidate set* (lowest index on ties) and keeps only its neighbours as candidates,
    until none are left. Degrees are updated incrementally, so one clique costs
    O(|candidates|^2) boolean operations. ``degrees`` (length K, optional) gives each
    vertex's degree inside ``candidates`` when the caller already maintains it (only
    the candidates' entries are read). Returns the clique's vertex indices, sorted.
    """
    k = adj.shape[0]
    if candidates is None:
        cand = np.arange(k)
    else:
        c = np.asarray(candidates)
        cand = np.flatnonzero(c) if c.dtype == bool else np.unique(c.astype(np.intp))
    if cand.size == 0:
        return np.zeros(0, dtype=np.intp)
    # Degrees inside the candidate set, kept aligned with ``cand`` (sorted ascending,
    # so argmax's first maximum is the lowest vertex index).
    if degrees is not None:
        deg = np.asarray(degrees)[cand].astype(np.intp)
    else:
        deg = adj[cand][:, cand].sum(axis=1, dtype=np.intp)
    clique = []
    while cand.size:
        if deg.min() == cand.size - 1:
            # The candidates are pairwise adjacent: the greedy would take them all.
            clique.extend(cand.tolist())
            break
        v = cand[deg.argmax()]
        clique.append(v)
        keep = adj[v, cand]
        kept = cand[keep]
        if kept.size == 0:
            break
        num_dropped = cand.size - kept.size  # v included
        if num_dropped == 1:
            deg = deg[keep] - adj[v, kept]
        elif num_dropped < kept.size:
            sub = adj[cand[~keep]][:, kept]
            deg = deg[keep] - sub.sum(axis=0, dtype=np.intp)
        else:
            deg = adj[kept][:, kept].sum(axis=1, dtype=np.intp)
        cand = kept
    return np.sort(np.asarray(clique, dtype=np.intp))


def multistart_max_clique(
    adj: np.ndarray,
    candidates: np.ndarray | None = None,
    restarts: int = 64,
    degrees: np.ndarray | None = None,
    cache: dict[int, np.ndarray] | None = None,
) -> np.ndarray:
    """The largest of the plain greedy clique and greedy cliques grown from up to
    ``restarts`` start vertices, each start the highest-degree candidate not yet in
    any clique found by this call (so the starts spread over the graph).

    A greedy run from start ``v`` is :func:`greedy_max_clique` on ``v``'s neighbours,
    plus ``v``. The starts stop early once no unexplored vertex can lie in a larger
    clique (a clique through ``v`` has at most ``degree(v) + 1`` vertices). ``degrees``
    is as for :func:`greedy_max_clique`. ``cache`` (start vertex -> clique) lets a caller
    that shrinks the candidate set reuse start cliques that are still inside it (they
    stay maximal cliques of the smaller graph); new ones are stored in it. Deterministic:
    ties go to the clique found first. Returns the clique's vertex indices, sorted.
    """
    cliques = multistart_cliques(adj, candidates, restarts, degrees, cache)
    return max(cliques, key=len)  # the first of the largest


def multistart_cliques(
    adj: np.ndarray,
    candidates: np.ndarray | None = None,
    restarts: int = 64,
    degrees: np.ndarray | None = None,
    cache: dict[int, np.ndarray] | None = None,
    prune: bool = True,
) -> list[np.ndarray]:
    """Every clique :func:`multistart_max_clique` grows, in the order found (the plain
    greedy one first). ``prune = False`` keeps starting from unexplored vertices even
    where no larger clique can come of them (for callers that shrink the cliques
    afterwards, such as the hole-aware cover)."""
    k = adj.shape[0]
    if candidates is None:
        cand = np.ones(k, dtype=bool)
    else:
        c = np.asarray(candidates)
        cand = np.zeros(k, dtype=bool)
        cand[np.flatnonzero(c) if c.dtype == bool else c.astype(np.intp)] = True
    idx = np.flatnonzero(cand)
    if degrees is None:
        deg = np.full(k, -1, dtype=np.intp)
        deg[idx] = adj[idx][:, idx].sum(axis=1, dtype=np.intp)
    else:
        deg = np.where(cand, np.asarray(degrees), -1)
    found = [greedy_max_clique(adj, idx, deg)]
    best = found[0].size
    explored = np.zeros(k, dtype=bool)
    explored[found[0]] = True
    for _ in range(restarts):
        v = int(np.where(explored, -1, deg).argmax())
        if deg[v] < 0 or (prune and deg[v] + 1 <= best):
            break  # no unexplored candidate can be in a larger clique
        clique = cache.get(v) if cache is not None else None
        if clique is None:
            inner = greedy_max_clique(adj, cand & adj[v])
            clique = np.sort(np.append(inner, v)).astype(np.intp)
            if cache is not None:
                cache[v] = clique
        explored[clique] = True
        explored[v] = True
        found.append(clique)
        best = max(best, clique.size)
    return found


def hole_free_clique(
    points: np.ndarray, adj: np.ndarray, cliques: list[np.ndarray], tol: float = 1e-9
) -> np.ndarray:
    """The largest of ``cliques`` after :func:`repair_clique`: repaired largest first,
    stopping once the best repaired clique is at least as large as the next raw one
    (repair only removes vertices). Ties go to the clique found first."""
    best = np.zeros(0, dtype=np.intp)
    for _, i in sorted((-c.size, i) for i, c in enumerate(cliques)):
        if cliques[i].size <= best.size:
            break
        fixed = repair_clique(points, adj, cliques[i], tol)
        if fixed.size > best.size:
            best = fixed
    return best


def greedy_clique_cover(
    adj: np.ndarray,
    min_clique_size: int,
    restarts: int = 0,
    *,
    mode: str = "partition",
    max_cliques: int | None = None,
    points: np.ndarray | None = None,
    hole_aware: bool = False,
    hole_tolerance: float = 1e-9,
) -> list[np.ndarray]:
    """Truncated clique cover: greedy maximum cliques (multi-start when ``restarts``
    > 0), each removed from the graph as ``mode`` says (see :mod:`vcc_cliques.cover`),
    until the clique found has fewer than ``min_clique_size`` vertices or
    ``max_cliques`` were found. ``hole_aware`` (needs ``points``) keeps the largest
    clique after :func:`vcc_cliques.holes.repair_clique` among all start cliques
    (:func:`hole_free_clique`)."""
    if hole_aware and points is None:
        raise ValueError("hole_aware needs the points")
    cache: dict[int, np.ndarray] = {}

    def find(state: CoverState) -> np.ndarray:
        # Start cliques that lost a vertex or an edge are recomputed when next needed.
        if state.cliques:
            last = state.cliques[-1]
            for v in list(cache):
                c = cache[v]
                if not state.candidates[c].all() or np.isin(c, last).sum() >= 2:
                    del cache[v]
        if hole_aware:
            # The largest repaired clique of every start, not the repaired largest one:
            # repair can shrink a clique below s_min and end the cover while other
            # cliques of the same graph are witness-free.
            cliques = multistart_cliques(
                state.work, state.candidates, restarts, state.degrees, cache, prune=False
            )
            return hole_free_clique(points, state.adj, cliques, hole_tolerance)
        if restarts > 0:
            return multistart_max_clique(state.work, state.candidates, restarts, state.degrees, cache)
        return greedy_max_clique(state.work, state.candidates, state.degrees)

    return truncated_cover(adj, find, min_clique_size, mode, max_cliques)


class GreedyCliqueCover:
    """Repeated greedy maximum clique (degrees recomputed in the candidate set),
    multi-start unless ``restarts = 0``."""

    def __init__(self, params: GreedyCliqueCoverParams) -> None:
        self.params = params

    def cover(self, ctx, graph, points) -> list[np.ndarray]:
        p = self.params
        adj = dense_adjacency(graph)
        return greedy_clique_cover(
            adj,
            p.min_clique_size,
            p.restarts,
            mode=p.mode,
            max_cliques=p.max_cliques,
            points=None if points is None else np.asarray(points, dtype=float),
            hole_aware=p.hole_aware,
            hole_tolerance=p.hole_tolerance,
        )
