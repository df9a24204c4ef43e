"""Hole-aware cliques (paper, Section VI): the triangle with a triangular hole."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import Delaunay

from vcc_cliques import (
    CpsatCliqueCoverParams,
    cpsat_clique_cover,
    cpsat_max_clique,
    greedy_clique_cover,
    hull_witnesses,
    in_hull_support,
    repair_clique,
)

OUTER = np.array([[-3.0, 0.0], [3.0, 0.0], [0.0, 3.0 * np.sqrt(3.0)]])


def _cross(o, a, b):
    return (a[..., 0] - o[..., 0]) * (b[..., 1] - o[..., 1]) - (a[..., 1] - o[..., 1]) * (
        b[..., 0] - o[..., 0]
    )


def triangle_with_hole(n=100, eps=0.1, seed=2):
    """``n`` uniform samples of an equilateral triangle minus a concentric triangular
    hole scaled by ``eps`` (the paper's figure) and their exact visibility graph."""
    hole = OUTER.mean(0) + (OUTER - OUTER.mean(0)) * eps
    rng = np.random.default_rng(seed)
    pts = []
    outer_t, hole_t = Delaunay(OUTER), Delaunay(hole)
    while len(pts) < n:
        x = rng.random(2) * [6.0, 5.2] - [3.0, 0.0]
        if outer_t.find_simplex(x) >= 0 and hole_t.find_simplex(x) < 0:
            pts.append(x)
    pts = np.array(pts)
    p = np.broadcast_to(pts[:, None], (n, n, 2))
    q = np.broadcast_to(pts[None], (n, n, 2))
    blocked = np.zeros((n, n), dtype=bool)
    for i in range(3):  # a segment crosses the (convex) hole iff it crosses an edge
        a = np.broadcast_to(hole[i], p.shape)
        b = np.broadcast_to(hole[(i + 1) % 3], p.shape)
        blocked |= (_cross(a, b, p) * _cross(a, b, q) < 0) & (_cross(p, q, a) * _cross(p, q, b) < 0)
    adj = ~blocked
    np.fill_diagonal(adj, False)
    return pts, adj, hole


def encloses(pts, clique, x):
    return Delaunay(pts[clique]).find_simplex(x) >= 0


def test_plain_maximum_clique_encloses_the_hole_hole_aware_does_not():
    pts, adj, hole = triangle_with_hole()
    centre = hole.mean(0)
    plain = cpsat_max_clique(adj).clique
    assert encloses(pts, plain, centre)
    assert hull_witnesses(pts, adj, plain)  # samples inside that miss a member
    params = CpsatCliqueCoverParams(min_clique_size=1, max_cliques=1, hole_aware=True)
    (aware,) = cpsat_clique_cover(adj, params, points=pts)
    assert not encloses(pts, aware, centre)
    assert not hull_witnesses(pts, adj, aware)
    # Measured: 64 plain, 58 hole-aware (the paper's figure, 100 samples: 63 and 56).
    assert 0.7 * len(plain) <= len(aware) < len(plain)
    (greedy,) = greedy_clique_cover(adj, 1, 64, max_cliques=1, points=pts, hole_aware=True)
    assert not encloses(pts, greedy, centre) and not hull_witnesses(pts, adj, greedy)
    assert len(greedy) <= len(aware)


def test_hole_aware_cover_has_no_witnesses():
    pts, adj, hole = triangle_with_hole(n=80, eps=0.15, seed=1)
    for mode in ("partition", "overlap"):
        cover = greedy_clique_cover(adj, 5, 16, points=pts, hole_aware=True, mode=mode, max_cliques=4)
        assert cover
        for c in cover:
            assert not hull_witnesses(pts, adj, c)


def test_in_hull_support_is_caratheodory():
    rng = np.random.default_rng(0)
    pts = rng.random((30, 3))
    x = pts[:5].mean(0)
    s = in_hull_support(pts, x)
    assert s is not None and len(s) <= 4
    lam = np.linalg.lstsq(np.vstack([pts[s].T, np.ones(len(s))]), np.append(x, 1), rcond=None)[0]
    assert np.all(lam >= -1e-9)
    assert in_hull_support(pts, np.array([2.0, 2.0, 2.0])) is None


def test_witness_needs_an_unseen_member():
    # Four corners of a square and its centre, everything mutually visible: the centre
    # is inside the hull of the corners but sees them all, so it is no witness.
    pts = np.array([[0, 0], [1, 0], [0, 1], [1, 1], [0.5, 0.5]], dtype=float)
    adj = ~np.eye(5, dtype=bool)
    assert hull_witnesses(pts, adj, np.arange(4)) == []
    adj[4, 0] = adj[0, 4] = False
    (w,) = hull_witnesses(pts, adj, np.arange(4))
    assert w.vertex == 4 and w.unseen.tolist() == [0]
    fixed = repair_clique(pts, adj, np.arange(4))
    assert 0 not in fixed.tolist() and not hull_witnesses(pts, adj, fixed)


def test_hole_aware_needs_points():
    with pytest.raises(ValueError):
        greedy_clique_cover(np.zeros((3, 3), dtype=bool), 1, hole_aware=True)


def test_hole_free_clique_takes_another_start_when_repair_shrinks_the_largest():
    from vcc_cliques import hole_free_clique

    # A: a square around a witness w that does not see A's corner 0; B: a square far
    # away with nothing inside. Repair shrinks A to 3, so the answer is B (4).
    a = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]]
    b = [[10.0, 0.0], [11.0, 0.0], [11.0, 1.0], [10.0, 1.0]]
    pts = np.array(a + b + [[1.0, 1.0]])
    adj = np.ones((9, 9), dtype=bool)
    np.fill_diagonal(adj, False)
    adj[8, 0] = adj[0, 8] = False
    clique_a, clique_b = np.arange(4), np.arange(4, 8)
    assert repair_clique(pts, adj, clique_a).size == 3
    assert list(hole_free_clique(pts, adj, [clique_a, clique_b])) == [4, 5, 6, 7]
    assert hole_free_clique(pts, adj, [clique_a]).size == 3


def test_multistart_cliques_lists_what_multistart_max_clique_chooses_from():
    from vcc_cliques import multistart_cliques, multistart_max_clique

    rng = np.random.default_rng(3)
    adj = rng.random((60, 60)) < 0.5
    adj = np.triu(adj, 1)
    adj = adj | adj.T
    cliques = multistart_cliques(adj, None, 16)
    assert max(cliques, key=len).tolist() == multistart_max_clique(adj, None, 16).tolist()
    assert len(multistart_cliques(adj, None, 16, prune=False)) >= len(cliques)
    for c in cliques:
        assert adj[np.ix_(c, c)].sum() == c.size * (c.size - 1)
