"""Clique cover ``cpsat``: repeated exact maximum clique with OR-Tools CP-SAT.

Each maximum clique is the paper's integer program (Section IV)::

    maximise sum_i b_i   s.t.  b_i + b_j <= 1 for every non-edge {i, j},  b binary

made stronger before it reaches the solver:

1. **Warm start and pruning.** The multi-start greedy clique (``vcc_cliques.greedy``)
   gives a lower bound ``L`` and the hint; a vertex of a clique larger than ``L`` has
   degree ``>= L``, so only the ``L``-core is searched.
2. **Decomposition by a smallest-last order** ``v_1, ..., v_m``: the maximum clique is
   the largest of ``{v_i}`` plus a maximum clique among ``v_i``'s later neighbours (at
   most the degeneracy of the graph many). A subproblem goes to CP-SAT only when the
   core of those neighbours that could hold a clique larger than the best so far is
   not empty; most are pruned without a solve, the others are small (tens of
   vertices). Each solve is the integer program on the subgraph with
   ``sum b >= best`` added, so a subproblem that cannot improve ends with a quick
   infeasibility proof. (One CP-SAT model of the whole 1,000-vertex Village graph was
   not proven in 30 s; the decomposition proves it in under a second.)
3. **Clique inequalities.** In each model the non-edge constraints are replaced by
   at-most-one constraints over cliques of the complement graph (independent sets of
   the visibility graph) that together cover *every* non-edge (an edge-clique cover of
   the complement, not only a vertex partition), each grown greedily from an uncovered
   non-edge to a maximal complement clique: the same feasible set, a much tighter LP
   relaxation.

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
Same graph and seed then give the same clique. Measured solves take milliseconds of
deterministic time each, so the deterministic limit is far from the wall-clock time
spent building models; ``time_limit_s`` bounds all subproblem solves of one clique
together, and the wall-clock backstop is also checked between subproblems.
``deterministic = false`` uses CP-SAT's default parallel portfolio and a wall-clock
limit: usually faster to a proof, not repeatable when there are ties or the limit is
hit. The seed of each solve is derived from the iteration's ``ctx.rng("clique_cover")``
stream and the clique's index.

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
    "degeneracy_order",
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
    wall_factor: float = param(3.0, "deterministic: wall-clock backstop, in multiples of time_limit_s", ge=1)
    warm_start: bool = param(
        True,
        "hint the multi-start greedy clique and prune to its core",
    )
    greedy_restarts: int = param(64, "restarts of the greedy clique used as warm start and lower bound", ge=0)
    hole_rounds: int = param(20, "hole_aware: largest number of re-solves with new cuts per clique", ge=0)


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


def degeneracy_order(adj: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """``vertices`` in smallest-last order: repeatedly take the vertex of least degree
    among those left (ties: lowest index). Each vertex then has at most the graph's
    degeneracy neighbours later in the order."""
    vertices = np.asarray(vertices, dtype=np.intp)
    sub = adj[np.ix_(vertices, vertices)]
    deg = sub.sum(axis=1, dtype=np.int64)
    big = np.int64(1) << 40
    out = np.empty(vertices.size, dtype=np.intp)
    for i in range(vertices.size):
        v = int(deg.argmin())
        out[i] = v
        deg -= sub[v]
        deg[v] = big
    return vertices[out]


def _solve_subproblem(
    cp_model, adj, verts, target, hint, limit, workers, seed, det, wall_factor, cuts, root=-1
):
    """CP-SAT on the subgraph ``verts``: a clique of at least ``target`` vertices,
    as large as possible. Returns (clique or None, bound, status name, det. time)."""
    sub = adj[np.ix_(verts, verts)]
    sets = complement_clique_cover(sub)
    model = cp_model.CpModel()
    b = [model.new_bool_var(f"b{int(v)}") for v in verts]
    for st in sets:
        if st.size > 1:
            model.add_at_most_one(b[i] for i in st)
    pos = {int(v): i for i, v in enumerate(verts)}
    for s_vert, t_vert in cuts:
        # ``root`` is in every clique of this subproblem (b = 1), other vertices
        # outside the model are not (b = 0).
        s_in = [pos[int(v)] for v in s_vert if int(v) in pos]
        s_root = sum(1 for v in s_vert if int(v) == root)
        if len(s_in) + s_root < len(s_vert):
            continue  # a support vertex is outside every clique here: the cut holds
        t_in = [pos[int(v)] for v in t_vert if int(v) in pos]
        t_root = sum(1 for v in t_vert if int(v) == root)
        rhs = len(s_vert) - 1 - s_root + t_root
        if not s_in:
            if rhs < 0:  # the root alone violates it: nothing here is allowed
                return None, int(target) - 1, "INFEASIBLE", 0.0, 0
            continue
        model.add(sum(b[i] for i in s_in) - sum(b[i] for i in t_in) <= rhs)
    model.add(sum(b) >= int(target))
    model.maximize(sum(b))
    if hint is not None and hint.size >= target and np.isin(hint, verts).all():
        hs = set(hint.tolist())
        for i, v in enumerate(verts):
            model.add_hint(b[i], int(v) in hs)
    solver = cp_model.CpSolver()
    prm = solver.parameters
    prm.num_workers = int(workers)
    prm.random_seed = int(seed) % (2**31 - 1)
    if det:
        prm.interleave_search = True
        prm.max_deterministic_time = float(limit)
        prm.max_time_in_seconds = float(limit) * float(wall_factor)
    else:
        prm.max_time_in_seconds = float(limit)
    status = solver.solve(model)
    name = solver.status_name(status)
    if status == cp_model.INFEASIBLE:
        return None, int(target) - 1, name, solver.deterministic_time, len(sets)
    if status in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        found = np.sort(verts[[i for i in range(len(b)) if solver.boolean_value(b[i])]])
        bound = (
            found.size if status == cp_model.OPTIMAL else int(np.floor(solver.best_objective_bound + 1e-6))
        )
        return found.astype(np.intp), bound, name, solver.deterministic_time, len(sets)
    return None, int(verts.size), name, solver.deterministic_time, len(sets)


def _candidate_indices(k: int, candidates: np.ndarray | None) -> np.ndarray:
    """Sorted vertex indices from a mask, an index array, or None (all ``k``)."""
    if candidates is None:
        return np.arange(k, dtype=np.intp)
    c = np.asarray(candidates)
    return np.flatnonzero(c) if c.dtype == bool else np.unique(c.astype(np.intp))


def _later_neighbourhoods(adj: np.ndarray, verts: np.ndarray, min_size: int) -> list:
    """``(v_i, later neighbours of v_i)`` along the smallest-last order of ``verts``,
    those with at least ``min_size`` later neighbours, most promising (largest) first."""
    order = degeneracy_order(adj, verts)
    later_sets = []
    for i, v in enumerate(order):
        later = order[i + 1 :][adj[v, order[i + 1 :]]]
        if later.size >= min_size:
            later_sets.append((int(v), np.sort(later)))
    # Most promising (largest neighbourhoods) first: a larger best prunes the rest.
    later_sets.sort(key=lambda t: (-t[1].size, t[0]))
    return later_sets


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
) -> MaxCliqueResult:
    """A maximum clique of ``adj`` inside ``candidates`` (mask or indices; all when
    ``None``) by CP-SAT, see the module note.

    ``hint`` is a known clique (lower bound and warm start). The problem is split by
    the smallest-last order ``v_1, ..., v_m``: the maximum clique is the largest of
    ``{v_i}`` plus a maximum clique of ``v_i``'s later neighbours, and a subproblem
    goes to CP-SAT only when the core of those neighbours that could hold a clique
    larger than the best so far is not empty (most are pruned without a solve). Each
    solve asks for a clique one larger than the best (so a subproblem that cannot
    improve ends with a quick infeasibility proof) and maximises its size. ``cuts``
    are extra constraints ``sum_{S} b - sum_{T} b <= |S| - 1``, pairs (S, T) of vertex
    arrays. ``time_limit_s`` bounds all solves together; when it is reached, the best
    clique found is returned with ``optimal = False`` and the bound (the largest that
    an unsolved subproblem could still give).
    """
    from ortools.sat.python import cp_model

    cand = _candidate_indices(adj.shape[0], candidates)
    best = np.zeros(0, dtype=np.intp) if hint is None else np.sort(np.asarray(hint, np.intp))
    if best.size == 0 and cand.size:
        best = cand[:1].copy()
    t_start = time.perf_counter()
    verts = core_vertices(adj, cand, best.size)  # degree >= |best| to beat it
    later_sets = _later_neighbourhoods(adj, verts, best.size)
    used = 0.0
    unsolved_bound = 0
    solves = infeasible = 0
    ams = 0
    for v, later in later_sets:
        if later.size < best.size:
            continue
        core = core_vertices(adj, later, best.size - 1)  # clique of |best| in it
        if core.size < best.size:
            continue
        left = time_limit_s - used
        wall_left = time_limit_s * wall_factor - (time.perf_counter() - t_start)
        if deterministic and wall_left <= 1e-3:
            left = 0.0  # the wall-clock backstop
        if left <= 1e-3:
            unsolved_bound = max(unsolved_bound, 1 + int(core.size))
            continue
        sub_hint = None
        if best.size and v in best:
            sub_hint = best[best != v]
        found, bound, status, dtime, n_sets = _solve_subproblem(
            cp_model,
            adj,
            core,
            best.size,
            sub_hint,
            left,
            num_workers,
            seed + solves,
            deterministic,
            wall_factor,
            cuts,
            v,
        )
        solves += 1
        ams += n_sets
        used += dtime if deterministic else 0.0
        if not deterministic:
            used = time.perf_counter() - t_start
        if found is not None and found.size + 1 > best.size:
            best = np.sort(np.append(found, v)).astype(np.intp)
        if status == "INFEASIBLE":
            infeasible += 1
        elif status != "OPTIMAL":
            unsolved_bound = max(unsolved_bound, 1 + int(bound))
    bound = max(int(best.size), unsolved_bound)
    info = {
        "model_vertices": int(verts.size),
        "subproblems": len(later_sets),
        "solves": solves,
        "infeasible": infeasible,
        "at_most_ones": ams,
        "deterministic_time": used if deterministic else None,
    }
    wall = time.perf_counter() - t_start
    return MaxCliqueResult(best, bound, bound == best.size, wall, info=info)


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
            hint = multistart_max_clique(state.work, state.candidates, p.greedy_restarts, state.degrees)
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
                if hint is not None and hint.size > fixed.size:
                    fixed = hint
                res = MaxCliqueResult(fixed, res.bound, False, info=res.info)
                if warn is not None:
                    warn(
                        f"clique {index}: {len(witnesses)} hole witnesses left after "
                        f"{rounds} rounds of cuts; kept a clique of {fixed.size} "
                        "without witnesses"
                    )
                break
            for w in witnesses:
                cuts.extend(_hole_cuts(w, state))
            rounds += 1
            # The repaired clique is a witness-free lower bound for the next round.
            fixed = repair_clique(points, state.adj, res.clique, p.hole_tolerance)
            if hint is None or fixed.size > hint.size:
                hint = fixed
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
    return [(np.union1d(w.support, [u]), empty) for u in w.unseen]


class CpsatCliqueCover:
    """Repeated exact maximum clique (OR-Tools CP-SAT), see :mod:`vcc_cliques.cpsat`."""

    def __init__(self, params: CpsatCliqueCoverParams) -> None:
        self.params = params
        self.last_results: list[MaxCliqueResult] = []

    def cover(self, ctx, graph, points) -> list[np.ndarray]:
        adj = dense_adjacency(graph)
        seed = int(ctx.rng("clique_cover").integers(0, 2**31 - 1))
        self.last_results = []
        return cpsat_clique_cover(
            adj,
            self.params,
            points=None if points is None else np.asarray(points, dtype=float),
            seed=seed,
            warn=lambda msg: ctx.warn("clique_cover", msg),
            results=self.last_results,
        )
