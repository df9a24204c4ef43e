"""The ``greedy`` clique cover (vcc_cliques) against networkx's exact maximum clique."""

from __future__ import annotations

from types import SimpleNamespace

import networkx as nx
import numpy as np
import pytest
import scipy.sparse as sp

from vcc_cliques import (
    GreedyCliqueCover,
    GreedyCliqueCoverParams,
    dense_adjacency,
    greedy_clique_cover,
    greedy_max_clique,
    multistart_max_clique,
)
from vcc_pipeline import CollisionChecker, RunContext


class _BoxChecker(CollisionChecker):
    def __init__(self, n=2):
        super().__init__()
        self.lower, self.upper = np.zeros(n), np.ones(n)


def make_ctx():
    config = SimpleNamespace(seed=0, coverage_threshold=0.9, stages={})
    return RunContext(config=config, checker=_BoxChecker())


def gnp(n, p, seed):
    rng = np.random.default_rng(seed)
    upper = np.triu(rng.random((n, n)) < p, 1)
    return upper | upper.T


def geometric(n, radius, seed, dim=2):
    rng = np.random.default_rng(seed)
    pts = rng.random((n, dim))
    adj = np.linalg.norm(pts[:, None] - pts[None], axis=2) < radius
    np.fill_diagonal(adj, False)
    return adj


def exact_max_clique_size(adj, vertices=None):
    g = nx.from_numpy_array(adj.astype(int))
    if vertices is not None:
        g = g.subgraph([int(v) for v in vertices])
    if g.number_of_nodes() == 0:
        return 0
    clique, _ = nx.max_weight_clique(g, weight=None)
    return len(clique)


def is_clique(adj, c):
    sub = adj[np.ix_(c, c)]
    return bool(np.all(sub | np.eye(len(c), dtype=bool)))


def assert_valid_cover(adj, cliques, s_min):
    remaining = np.ones(adj.shape[0], dtype=bool)
    for c in cliques:
        assert c.dtype.kind == "i" and c.ndim == 1
        assert len(c) >= s_min
        assert np.all(remaining[c]), "cliques must be disjoint"
        assert is_clique(adj, c)
        # Maximal in the graph that remained when it was extracted.
        others = np.flatnonzero(remaining)
        others = others[~np.isin(others, c)]
        assert not np.any(np.all(adj[np.ix_(others, c)], axis=1)), "clique not maximal"
        remaining[c] = False


# -- greedy_max_clique -----------------------------------------------------------------
@pytest.mark.parametrize("seed", range(12))
def test_max_clique_is_maximal_and_never_beats_optimum(seed):
    adj = gnp(30, 0.2 + 0.05 * (seed % 6), seed)
    c = greedy_max_clique(adj)
    assert is_clique(adj, c) and np.all(np.diff(c) > 0)
    outside = np.setdiff1d(np.arange(30), c)
    assert not np.any(np.all(adj[np.ix_(outside, c)], axis=1))
    assert 1 <= len(c) <= exact_max_clique_size(adj)


def test_max_clique_respects_candidates_mask_or_indices():
    adj = gnp(40, 0.4, 1)
    mask = np.zeros(40, dtype=bool)
    mask[::2] = True
    a = greedy_max_clique(adj, mask)
    b = greedy_max_clique(adj, np.flatnonzero(mask)[::-1])  # order does not matter
    np.testing.assert_array_equal(a, b)
    assert np.all(mask[a]) and is_clique(adj, a)
    assert greedy_max_clique(adj, np.zeros(40, dtype=bool)).size == 0


@pytest.mark.parametrize("seed", range(8))
def test_finds_planted_clique(seed):
    rng = np.random.default_rng(100 + seed)
    adj = gnp(80, 0.1, seed)
    planted = np.sort(rng.choice(80, size=15, replace=False))
    adj[np.ix_(planted, planted)] = True
    np.fill_diagonal(adj, False)
    np.testing.assert_array_equal(greedy_max_clique(adj), planted)


def test_first_clique_close_to_optimum_on_random_geometric_graphs():
    plain, multi = [], []
    for seed in range(40):
        adj = geometric(60, 0.2 + 0.005 * seed, seed)
        opt = exact_max_clique_size(adj)
        plain.append(len(greedy_max_clique(adj)) / opt)
        multi.append(len(multistart_max_clique(adj)) / opt)
    assert max(plain) <= 1.0 and max(multi) <= 1.0
    assert np.mean(plain) >= 0.8, np.mean(plain)  # measured: 0.96
    assert np.mean(multi) >= 0.97, np.mean(multi)  # measured: 1.0 (all 40 optimal)
    assert all(m >= p for m, p in zip(multi, plain))


def hub_graph():
    """A hub (vertex 0) adjacent to a perfect matching on 1..30, and an 8-clique on
    31..38 whose vertices have lower degree than the hub."""
    adj = np.zeros((39, 39), dtype=bool)
    adj[0, 1:31] = adj[1:31, 0] = True
    for i in range(1, 31, 2):
        adj[i, i + 1] = adj[i + 1, i] = True
    adj[31:39, 31:39] = True
    np.fill_diagonal(adj, False)
    return adj


def test_multistart_escapes_a_misleading_hub():
    adj = hub_graph()
    assert greedy_max_clique(adj).tolist() == [0, 1, 2]
    assert multistart_max_clique(adj).tolist() == list(range(31, 39))
    assert multistart_max_clique(adj, restarts=0).tolist() == [0, 1, 2]
    cover = greedy_clique_cover(adj, 3, restarts=8)
    assert [c.tolist() for c in cover[:2]] == [list(range(31, 39)), [0, 1, 2]]
    assert_valid_cover(adj, cover, 3)


@pytest.mark.parametrize("seed", range(6))
def test_multistart_never_worse_than_plain_and_never_beats_optimum(seed):
    adj = gnp(40, 0.3 + 0.05 * seed, seed)
    plain = greedy_max_clique(adj)
    multi = multistart_max_clique(adj, restarts=16)
    assert is_clique(adj, multi)
    assert len(plain) <= len(multi) <= exact_max_clique_size(adj)
    mask = np.zeros(40, dtype=bool)
    mask[seed::2] = True
    sub = multistart_max_clique(adj, mask, restarts=16)
    assert np.all(mask[sub]) and is_clique(adj, sub)
    assert len(sub) <= exact_max_clique_size(adj, np.flatnonzero(mask))


def test_ties_go_to_lowest_index():
    # Two disjoint triangles and an isolated vertex: the lower triangle comes first.
    adj = np.zeros((7, 7), dtype=bool)
    for tri in ([4, 5, 6], [1, 2, 3]):
        for i in tri:
            for j in tri:
                adj[i, j] = i != j
    cover = greedy_clique_cover(adj, 1)
    assert [c.tolist() for c in cover] == [[1, 2, 3], [4, 5, 6], [0]]


# -- cover -------------------------------------------------------------------------------
@pytest.mark.parametrize("restarts", [0, 4, 64])
@pytest.mark.parametrize("seed", range(6))
def test_cover_valid_and_no_clique_beats_the_remaining_optimum(seed, restarts):
    adj = gnp(35, 0.5, seed)
    s_min = 3
    cover = greedy_clique_cover(adj, s_min, restarts)
    assert_valid_cover(adj, cover, s_min)
    remaining = np.ones(35, dtype=bool)
    for c in cover:
        assert len(c) <= exact_max_clique_size(adj, np.flatnonzero(remaining))
        remaining[c] = False
    # It stopped because the greedy clique of the rest is below s_min.
    assert len(multistart_max_clique(adj, remaining, restarts)) < s_min
    assert [c.tolist() for c in greedy_clique_cover(adj, s_min, restarts)] == [
        c.tolist() for c in cover
    ]  # deterministic


def test_cover_backend_on_sparse_graph_and_points():
    adj = geometric(300, 0.15, 3)
    graph = sp.csr_array(adj)
    cover = GreedyCliqueCover(GreedyCliqueCoverParams(min_clique_size=5)).cover(
        make_ctx(), graph, np.zeros((300, 2))
    )
    assert [c.tolist() for c in cover] == [c.tolist() for c in greedy_clique_cover(adj, 5, restarts=64)]
    assert cover and all(len(c) >= 5 for c in cover)
    assert_valid_cover(adj, cover, 5)
    sizes = [len(c) for c in cover]
    assert sizes[0] == max(sizes)
    # Same cover from the dense matrix and from the upper triangle only.
    upper = sp.csr_array(np.triu(adj))
    for g in (adj, upper):
        again = GreedyCliqueCover(GreedyCliqueCoverParams(min_clique_size=5)).cover(make_ctx(), g, None)
        assert [c.tolist() for c in again] == [c.tolist() for c in cover]


def test_complete_and_empty_graphs():
    full = ~np.eye(20, dtype=bool)
    assert [c.tolist() for c in greedy_clique_cover(full, 10)] == [list(range(20))]
    empty = np.zeros((5, 5), dtype=bool)
    assert [c.tolist() for c in greedy_clique_cover(empty, 1)] == [[0], [1], [2], [3], [4]]
    assert greedy_clique_cover(empty, 2) == []
    assert greedy_clique_cover(np.zeros((0, 0), dtype=bool), 1) == []


def test_no_clique_gives_empty_cover():
    ctx = make_ctx()
    out = GreedyCliqueCover(GreedyCliqueCoverParams(min_clique_size=10)).cover(
        ctx, sp.csr_array(np.zeros((8, 8), dtype=bool)), np.zeros((8, 2))
    )
    assert out == []  # the runner reports the empty cover


def test_dense_adjacency_cleans_input():
    a = np.array([[1, 1, 0], [0, 0, 0], [0, 1, 0]])
    d = dense_adjacency(sp.csr_array(a))
    assert d.dtype == bool and not d.diagonal().any()
    np.testing.assert_array_equal(d, d.T)
    with pytest.raises(ValueError):
        dense_adjacency(np.zeros((2, 3)))


@pytest.mark.parametrize("restarts", [0, 64])
def test_cover_of_1500_vertices(restarts):
    # Its speed (about 0.03 s plain, 0.4 s with 64 restarts) is measured in
    # benchmarks/bench_cliques.py, not asserted here.
    adj = geometric(1500, 0.3, 0, dim=3)
    cover = greedy_clique_cover(adj, 10, restarts)
    assert len(cover) > 40
    seen = np.zeros(1500, dtype=bool)
    for c in cover:
        assert c.size >= 10 and adj[np.ix_(c, c)].sum() == c.size * (c.size - 1)
        assert not seen[c].any()  # partition: disjoint cliques
        seen[c] = True


def test_plugin_declares_greedy():
    from vcc_cliques import plugin

    specs = {s.name: s for s in plugin.vcc_register_backends()}
    spec = specs["greedy"]
    assert spec.stage == "clique_cover"
    params = spec.factory(spec.params()).params
    assert params.min_clique_size == 10 and params.restarts == 64
