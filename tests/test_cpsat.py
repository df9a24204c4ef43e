"""The ``cpsat`` clique cover (vcc_cliques) against networkx's exact maximum clique,
time limits, and the options shared with ``greedy`` (mode, max_cliques)."""

from __future__ import annotations

import time
from types import SimpleNamespace

import networkx as nx
import numpy as np
import pytest
import scipy.sparse as sp

from vcc_cliques import (
    CpsatCliqueCover,
    CpsatCliqueCoverParams,
    GreedyCliqueCover,
    GreedyCliqueCoverParams,
    complement_clique_cover,
    core_vertices,
    cpsat_clique_cover,
    cpsat_max_clique,
    greedy_clique_cover,
)
from vcc_pipeline import CollisionChecker, RunContext


class _BoxChecker(CollisionChecker):
    def __init__(self, n=2):
        super().__init__()
        self.lower, self.upper = np.zeros(n), np.ones(n)


def make_ctx(seed=0):
    stages = {"clique_cover": SimpleNamespace(backend="cpsat")}
    config = SimpleNamespace(seed=seed, coverage_threshold=0.9, stages=stages)
    return RunContext(config=config, checker=_BoxChecker())


def gnp(n, p, seed):
    rng = np.random.default_rng(seed)
    upper = np.triu(rng.random((n, n)) < p, 1)
    return upper | upper.T


def geometric(n, radius, seed, dim=2):
    pts = np.random.default_rng(seed).random((n, dim))
    adj = np.linalg.norm(pts[:, None] - pts[None], axis=2) < radius
    np.fill_diagonal(adj, False)
    return pts, adj


def omega(adj, vertices=None):
    g = nx.from_numpy_array(adj.astype(int))
    if vertices is not None:
        g = g.subgraph([int(v) for v in vertices])
    if g.number_of_nodes() == 0:
        return 0
    return len(nx.max_weight_clique(g, weight=None)[0])


def is_clique(adj, c):
    return bool(np.all(adj[np.ix_(c, c)] | np.eye(len(c), dtype=bool)))


@pytest.mark.parametrize("seed", range(10))
def test_max_clique_matches_networkx(seed):
    n, p = (40, 0.3 + 0.05 * (seed % 7)) if seed < 7 else (120, 0.1)
    adj = gnp(n, p, seed)
    res = cpsat_max_clique(adj, time_limit_s=10)
    assert res.optimal and res.gap == 0
    assert is_clique(adj, res.clique) and len(res.clique) == omega(adj)


@pytest.mark.parametrize("seed", range(4))
def test_max_clique_on_geometric_graphs_and_candidates(seed):
    _, adj = geometric(150, 0.25, seed)
    mask = np.zeros(150, dtype=bool)
    mask[seed::2] = True
    for cand in (None, mask):
        res = cpsat_max_clique(adj, cand, time_limit_s=10)
        assert res.optimal and is_clique(adj, res.clique)
        if cand is not None:
            assert mask[res.clique].all()
        assert len(res.clique) == omega(adj, None if cand is None else np.flatnonzero(mask))


def test_hint_is_kept_when_optimal():
    _, adj = geometric(80, 0.3, 1)
    first = cpsat_max_clique(adj)
    again = cpsat_max_clique(adj, hint=first.clique)
    assert again.optimal and again.clique.tolist() == first.clique.tolist()


def test_complement_cover_covers_every_non_edge_with_independent_sets():
    adj = gnp(60, 0.4, 3)
    sets = complement_clique_cover(adj)
    covered = np.zeros_like(adj)
    for s in sets:
        assert not adj[np.ix_(s, s)].any()  # independent in adj
        covered[np.ix_(s, s)] = True
        # maximal: no outside vertex is non-adjacent to all of s
        out = np.setdiff1d(np.arange(60), s)
        assert not np.any(np.all(~adj[np.ix_(out, s)], axis=1))
    non = ~adj & ~np.eye(60, dtype=bool)
    assert np.all(covered[non])


def test_core_vertices():
    adj = np.zeros((6, 6), dtype=bool)
    for i, j in [(0, 1), (1, 2), (0, 2), (2, 3), (3, 4)]:
        adj[i, j] = adj[j, i] = True
    assert core_vertices(adj, np.arange(6), 2).tolist() == [0, 1, 2]
    assert core_vertices(adj, np.arange(6), 3).tolist() == []


def test_time_limit_honoured_with_gap_warning():
    adj = gnp(400, 0.7, 0)  # a hard instance: not proven in a fraction of a second
    ctx = make_ctx()
    params = CpsatCliqueCoverParams(
        min_clique_size=2,
        max_cliques=1,
        time_limit_s=0.3,
        deterministic=False,
        greedy_restarts=4,
    )
    backend = CpsatCliqueCover(params)
    start = time.perf_counter()
    (clique,) = backend.cover(ctx, sp.csr_array(adj), None)
    elapsed = time.perf_counter() - start
    assert is_clique(adj, clique)
    assert elapsed < 0.3 + 2.5, elapsed  # the limit plus model building
    (res,) = backend.last_results
    assert not res.optimal and res.gap > 0 and res.bound > len(clique)
    assert any("gap" in w.message and w.stage == "clique_cover" for w in ctx.warnings)


def test_deterministic_limit_is_repeatable():
    adj = gnp(300, 0.6, 1)
    params = CpsatCliqueCoverParams(min_clique_size=2, max_cliques=2, time_limit_s=0.2, num_workers=2)
    a = cpsat_clique_cover(adj, params, seed=5)
    b = cpsat_clique_cover(adj, params, seed=5)
    assert [c.tolist() for c in a] == [c.tolist() for c in b]


@pytest.mark.parametrize("seed", range(3))
def test_cover_partition_each_clique_is_maximum_of_the_rest(seed):
    _, adj = geometric(120, 0.3, seed)
    params = CpsatCliqueCoverParams(min_clique_size=3)
    cover = cpsat_clique_cover(adj, params, seed=0)
    remaining = np.ones(120, dtype=bool)
    for c in cover:
        assert remaining[c].all() and is_clique(adj, c) and len(c) >= 3
        assert len(c) == omega(adj, np.flatnonzero(remaining))
        remaining[c] = False
    assert omega(adj, np.flatnonzero(remaining)) < 3
    greedy = greedy_clique_cover(adj, 3, 64)
    assert len(cover[0]) >= len(greedy[0])


@pytest.mark.parametrize("backend", ["greedy", "cpsat"])
def test_overlap_mode_shares_vertices_never_edges(backend):
    _, adj = geometric(100, 0.3, 4)
    if backend == "greedy":
        cover = greedy_clique_cover(adj, 4, 16, mode="overlap")
        part = greedy_clique_cover(adj, 4, 16, mode="partition")
    else:
        mk = lambda m: CpsatCliqueCoverParams(min_clique_size=4, mode=m)  # noqa: E731
        cover = cpsat_clique_cover(adj, mk("overlap"))
        part = cpsat_clique_cover(adj, mk("partition"))
    used = np.zeros_like(adj)
    for c in cover:
        assert is_clique(adj, c) and len(c) >= 4
        block = np.ix_(c, c)
        assert not (used[block] & ~np.eye(len(c), dtype=bool)).any(), "edge reused"
        used[block] = True
    counts = np.bincount(np.concatenate(cover), minlength=100)
    assert counts.max() > 1  # vertices are shared
    assert len(cover) > len(part)
    assert len(np.unique(np.concatenate(part))) == sum(len(c) for c in part)


def test_overlap_terminates_with_singletons():
    adj = np.zeros((3, 3), dtype=bool)
    adj[0, 1] = adj[1, 0] = True
    cover = greedy_clique_cover(adj, 1, 0, mode="overlap")
    assert sorted(c.tolist() for c in cover) == [[0, 1], [2]]


@pytest.mark.parametrize("backend", ["greedy", "cpsat"])
def test_max_cliques(backend):
    _, adj = geometric(100, 0.3, 2)
    if backend == "greedy":
        cls, prm = GreedyCliqueCover, GreedyCliqueCoverParams
    else:
        cls, prm = CpsatCliqueCover, CpsatCliqueCoverParams
    full = cls(prm(min_clique_size=3)).cover(make_ctx(), sp.csr_array(adj), None)
    two = cls(prm(min_clique_size=3, max_cliques=2)).cover(make_ctx(), adj, None)
    assert len(full) > 2 and len(two) == 2
    assert [c.tolist() for c in two] == [c.tolist() for c in full[:2]]


def test_plugin_declares_the_cover_backends_and_toml_params():
    from vcc_cliques import plugin
    from vcc_pipeline.params import parse_params

    specs = {s.name: s for s in plugin.vcc_register_backends()}
    assert set(specs) == {"greedy", "cpsat", "singletons"}
    assert all(s.stage == "clique_cover" for s in specs.values())
    p = parse_params(
        specs["cpsat"].params,
        {"min_clique_size": 5, "mode": "overlap", "max_cliques": 3, "time_limit_s": 2},
        file=None,
        section="clique_cover",
        base_dir=".",
    )
    assert (p.min_clique_size, p.mode, p.max_cliques, p.time_limit_s) == (5, "overlap", 3, 2.0)
    d = specs["cpsat"].params()
    assert (d.num_workers, d.deterministic, d.mode, d.max_cliques) == (2, True, "partition", None)
