"""Clique cover ``cpsat``: repeated exact maximum clique with OR-Tools CP-SAT.

Each maximum clique is the paper's integer program (Section IV)::

    maximise sum_i b_i   s.t.  b_i + b_j <= 1 for every non-edge {i, j},  b binary

made stronger before it reaches the solver:

1. **Pruning.** The greedy clique (``vcc_cliques.greedy``, multi-start) gives a lower
   bound ``L``; a vertex in a clique of more than ``L`` vertices has degree ``>= L``, so
   the ``L``-core is all the solver sees (often a small part of a late-iteration graph).
2. **Clique inequalities.** The non-edge constraints are replaced by at-most-one
   constraints over cliques of the complement graph (independent sets of the
   visibility graph) that together cover *every* non-edge (an edge-clique cover of the
   complement, not only a vertex partition): each is grown greedily from an uncovered
   non-edge to a maximal complement clique, preferring vertices with most uncovered
   non-edges to the set. This is the same feasible set with a much tighter LP
   relaxation (the LP bound of the pairwise model is about K / 2).
3. **Warm start.** The greedy clique is the solution hint.

A solve stops at ``time_limit_s``; the best clique found is then used (never smaller
than the greedy one) and the gap (objective bound - value) is reported through
``ctx.warn("clique_cover", ...)``.

Determinism. With several workers CP-SAT's portfolio races its subsolvers, so which of
several maximum cliques it returns, and what it has found when a time limit stops it,
depend on thread timing. ``deterministic = true`` (the default) sets
``interleave_search`` (the subsolvers run in deterministic batches spread over
``num_workers`` threads: the same result for any number of workers) and turns the time
limit into a *deterministic* time limit (``max_deterministic_time = time_limit_s``, CP-SAT's
work units, roughly seconds) with a wall-clock backstop of ``wall_factor x time_limit_s``.
Same graph and seed then give the same clique. ``deterministic = false`` uses CP-SAT's
default parallel portfolio and a wall-clock limit: usually faster to a proof, not
repeatable when there are ties or the limit is hit. The seed of each solve is derived
from the run's seed, the iteration and the clique's index.

``hole_aware`` adds the paper's Section-VI condition by lazy constraint generation:
after a solve, :func:`vcc_cliques.holes.hull_witnesses` looks for samples inside the
clique's hull that do not see a member; for each, a cut (a clique containing the
witness's support must contain the witness, or must not contain a member the witness
does not see) is added and the model is solved again, up to ``hole_rounds`` times; the
last clique is then repaired as the greedy backend does. The result is a maximum clique
among those without such witnesses when the rounds suffice.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from vcc_pipeline import param

from .cover import CoverParams, CoverState, dense_adjacency, truncated_cover
from .greedy import multistart_max_clique
from .holes import hull_witnesses, repair_clique

__all__ = [
    "CpsatCliqueCover",
    "CpsatCliqueCoverParams",
    "MaxCliqueResult",
    "complement_clique_cover",
    "core_vertices",
    "cpsat_clique_cover",
    "cpsat_max_clique",
]


@dataclass(frozen=True)
class CpsatCliqueCoverParams(CoverParams):
    time_limit_s: float = param(
        10.0, "limit per maximum-clique solve (deterministic time if deterministic)", gt=0
    )
    num_workers: int = param(2, "CP-SAT worker threads", ge=1)
    deterministic: bool = param(
        True,
        "interleaved search and a deterministic time limit: the same clique for the "
        "same graph and seed (false: CP-SAT's racing portfolio, wall-clock limit)",
    )
    wall_factor: float = param(
        3.0, "deterministic: wall-clock backstop, in multiples of time_limit_s", ge=1
    )
    warm_start: bool = param(
        True, "hint the multi-start greedy clique and prune to its core", 
    )
    greedy_restarts: int = param(
        64, "restarts of the greedy clique used as warm start and lower bound", ge=0
    )
    hole_rounds: int = param(
        20, "hole_aware: largest number of re-solves with new cuts per clique", ge=0
    )


@dataclass
class MaxCliqueResult:
    """One maximum-clique solve: the clique, CP-SAT's bound on the optimum, whether it
    was proven optimal, and the solver's wall time (all solves of it, in seconds)."""

    clique: np.ndarray
    bound: int
    optimal: bool
    wall_time_s: float = 0.0
    rounds: int = 0
    info: dict = field(default_factory=dict)

    @property
    def gap(self) -> int:
        return max(0, self.bound - int(self.clique.size))


def core_vertices(adj: np.ndarray, vertices: np.ndarray, k: int) -> np.ndarray:
    """The ``k``-core of the subgraph on ``vertices``: repeatedly drop vertices with
    fewer than ``k`` neighbours left. Returns the kept vertices, sorted."""
    keep = np.asarray(vertices, dtype=np.intp)
    if k <= 0 or keep.size == 0:
        return keep
    sub = adj[np.ix_(keep, keep)]
    alive = np.ones(keep.size, dtype=bool)
    deg = sub.sum(axis=1, dtype=np.intp)
    while True:
        drop = alive & (deg < k)
        if not drop.any():
            break
        alive &= ~drop
        deg -= sub[:, drop].sum(axis=1, dtype=np.intp)
    return keep[alive]


def complement_clique_cover(adj: np.ndarray) -> list[np.ndarray]:
    """Cliques of the complement of ``adj`` (independent sets of ``adj``) covering
    every non-edge, each grown greedily to a maximal one from an uncovered non-edge.

    Growth prefers the candidate with most uncovered non-edges to the set so far
    (ties: most non-edges overall, then lowest index), and goes on past the last
    uncovered non-edge until the set is maximal (a maximal set gives a stronger
    inequality). Deterministic. Indices are positions in ``adj``.
    """
    m = adj.shape[0]
    non = ~adj
    np.fill_diagonal(non, False)
    uncovered = non.copy()
    cdeg = non.sum(axis=1, dtype=np.int64)
    tie = cdeg * (m + 1) + (m - np.arange(m))  # larger is better
    big = (m + 1) * (m + 1) + 1
    out = []
    for u in range(m):
        while uncovered[u].any():
            members = [u]
            cand = non[u].copy()
            score = uncovered[u].astype(np.int64)
            while cand.any():
                key = np.where(cand, score * big + tie, -1)
                w = int(key.argmax())
                members.append(w)
                cand &= non[w]
                score += uncovered[w]
            idx = np.asarray(members, dtype=np.intp)
            uncovered[np.ix_(idx, idx)] = False
            out.append(np.sort(idx))
    return out


def cpsat_max_clique(
    adj: np.ndarray,
    candidates: np.ndarray | None = None,
    *,
    hint: np.ndarray | None = None,
    time_limit_s: float = 10.0,
    num_workers: int = 2,
    seed: int = 0,
    deterministic: bool = True,
    wall_factor: float = 3.0,
    cuts: list[tuple[np.ndarray, np.ndarray]] = (),
    prune: bool = True,
) -> MaxCliqueResult:
    """A maximum clique of ``adj`` inside ``candidates`` (mask or indices; all when
    ``None``) by CP-SAT, see the module note.

    ``hint`` is a known clique (warm start; with ``prune`` the solver only sees the
    core that could hold a larger one, and the hint is returned when nothing larger
    exists). ``cuts`` are extra constraints ``sum_{S} b - sum_{T} b <= |S| - 1`` given
    as pairs (S, T) of vertex arrays (vertices outside the model count as 0). When the
    limit stops the solve, the best clique found (or the hint, if larger) is returned
    with ``optimal = False`` and CP-SAT's bound.
    """
    from ortools.sat.python import cp_model

    k = adj.shape[0]
    if candidates is None:
        cand = np.arange(k, dtype=np.intp)
    else:
        c = np.asarray(candidates)
        cand = np.flatnonzero(c) if c.dtype == bool else np.unique(c.astype(np.intp))
    hint = np.zeros(0, dtype=np.intp) if hint is None else np.sort(np.asarray(hint, np.intp))
    lb = int(hint.size)
    verts = core_vertices(adj, cand, lb) if (prune and lb > 0) else cand
    if verts.size <= lb:  # nothing larger than the hint can exist
        return MaxCliqueResult(hint, lb, True, info={"model_vertices": int(verts.size)})
    sub = adj[np.ix_(verts, verts)]
    t0 = time.perf_counter()
    sets = complement_clique_cover(sub)
    t_cover = time.perf_counter() - t0
    model = cp_model.CpModel()
    b = [model.new_bool_var(f"b{int(v)}") for v in verts]
    for s in sets:
        model.add_at_most_one(b[i] for i in s)
    pos = {int(v): i for i, v in enumerate(verts)}
    for s_vert, t_vert in cuts:
        s_in = [pos[int(v)] for v in s_vert if int(v) in pos]
        if len(s_in) < len(s_vert):
            continue  # a support vertex is outside the model: the cut holds already
        t_in = [pos[int(v)] for v in t_vert if int(v) in pos]
        model.add(sum(b[i] for i in s_in) - sum(b[i] for i in t_in) <= len(s_in) - 1)
    model.maximize(sum(b))
    in_model = np.isin(hint, verts)
    if hint.size and in_model.all():
        hint_set = set(hint.tolist())
        for i, v in enumerate(verts):
            model.add_hint(b[i], int(v) in hint_set)
    solver = cp_model.CpSolver()
    prm = solver.parameters
    prm.num_workers = int(num_workers)
    prm.random_seed = int(seed) % (2**31 - 1)
    if deterministic:
        prm.interleave_search = True
        prm.max_deterministic_time = float(time_limit_s)
        prm.max_time_in_seconds = float(time_limit_s) * float(wall_factor)
    else:
        prm.max_time_in_seconds = float(time_limit_s)
    t1 = time.perf_counter()
    status = solver.solve(model)
    wall = time.perf_counter() - t1
    info = {
        "model_vertices": int(verts.size),
        "at_most_ones": len(sets),
        "cover_time_s": t_cover,
        "status": solver.status_name(status),
        "deterministic_time": solver.deterministic_time,
    }
    best = hint
    bound = k
    optimal = False
    if status in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        found = verts[[i for i in range(len(b)) if solver.boolean_value(b[i])]]
        if found.size > best.size:
            best = np.sort(found).astype(np.intp)
        bound = int(np.floor(solver.best_objective_bound + 1e-6))
        optimal = status == cp_model.OPTIMAL
    elif status == cp_model.INFEASIBLE:  # only through cuts: the hint stands
        bound, optimal = lb, True
    else:
        bound = int(np.floor(solver.best_objective_bound + 1e-6)) if b else lb
    bound = max(bound, int(best.size))
    if optimal:
        bound = int(best.size)
    return MaxCliqueResult(best, bound, optimal, wall, info=info)


def cpsat_clique_cover(
    adj: np.ndarray,
    params: CpsatCliqueCoverParams,
    *,
    points: np.ndarray | None = None,
    seed: int = 0,
    warn=None,
    results: list[MaxCliqueResult] | None = None,
) -> list[np.ndarray]:
    """Truncated clique cover by repeated :func:`cpsat_max_clique` (see the module
    note). ``warn(message)`` receives a message for every solve stopped by the time
    limit (with its gap); ``results`` (a list) receives every solve's result."""
    p = params
    if p.hole_aware and points is None:
        raise ValueError("hole_aware needs the points")

    def find(state: CoverState) -> np.ndarray:
        index = len(state.cliques)
        hint = None
        if p.warm_start:
            hint = multistart_max_clique(
                state.work, state.candidates, p.greedy_restarts, state.degrees
            )
            if p.hole_aware:
                hint = repair_clique(points, state.adj, hint, p.hole_tolerance)
        solve_seed = (seed * 1_000_003 + index * 7919) % (2**31 - 1)
        cuts: list[tuple[np.ndarray, np.ndarray]] = []
        total_wall = 0.0
        rounds = 0
        while True:
            res = cpsat_max_clique(
                state.work,
                state.candidates,
                hint=hint,
                time_limit_s=p.time_limit_s,
                num_workers=p.num_workers,
                seed=solve_seed,
                deterministic=p.deterministic,
                wall_factor=p.wall_factor,
                cuts=cuts,
            )
            total_wall += res.wall_time_s
            if not p.hole_aware:
                break
            witnesses = hull_witnesses(points, state.adj, res.clique, p.hole_tolerance)
            if not witnesses:
                break
            if rounds >= p.hole_rounds:
                fixed = repair_clique(points, state.adj, res.clique, p.hole_tolerance)
                res = MaxCliqueResult(fixed, res.bound, False, info=res.info)
                if warn is not None:
                    warn(
                        f"clique {index}: {len(witnesses)} hole witnesses left after "
                        f"{rounds} rounds of cuts; repaired to {fixed.size} vertices"
                    )
                break
            for w in witnesses:
                cuts.extend(_hole_cuts(w, state))
            rounds += 1
        res.wall_time_s = total_wall
        res.rounds = rounds
        if results is not None:
            results.append(res)
        if not res.optimal and warn is not None:
            warn(
                f"clique {index}: time limit {p.time_limit_s:g} s reached; clique of "
                f"{res.clique.size}, bound {res.bound}, gap {res.gap}"
            )
        return res.clique

    return truncated_cover(adj, find, p.min_clique_size, p.mode, p.max_cliques)


def _hole_cuts(w, state: CoverState) -> list[tuple[np.ndarray, np.ndarray]]:
    """Cuts that forbid witness ``w``: "support => vertex" when the vertex is still a
    candidate of the partition-mode graph; otherwise "not support + an unseen member"
    for each member it does not see."""
    v = w.vertex
    if state.mode == "partition" and state.candidates[v]:
        return [(w.support, np.array([v], dtype=np.intp))]
    empty = np.zeros(0, dtype=np.intp)
    return [
        (np.union1d(w.support, [u]), empty)
        for u in w.unseen
    ]


class CpsatCliqueCover:
    """Repeated exact maximum clique (OR-Tools CP-SAT), see :mod:`vcc_cliques.cpsat`."""

    def __init__(self, params: CpsatCliqueCoverParams) -> None:
        self.params = params
        self.last_results: list[MaxCliqueResult] = []

    def cover(self, ctx, graph, points) -> list[np.ndarray]:
        adj = dense_adjacency(graph)
        seed = int(ctx.seed) * 65_537 + int(ctx.iteration)
        self.last_results = []
        return cpsat_clique_cover(
            adj,
            self.params,
            points=None if points is None else np.asarray(points, dtype=float),
            seed=seed,
            warn=lambda msg: ctx.warn("clique_cover", msg),
            results=self.last_results,
        )
