"""The drake checker agrees with Drake's own SceneGraphCollisionChecker."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pydrake")

from vcc_drake.checker import DrakeChecker  # noqa: E402

FLIPPER = Path(__file__).resolve().parents[1] / "scenes" / "flipper3.urdf"


@pytest.fixture(scope="module")
def checker():
    return DrakeChecker(FLIPPER, edge_step=0.05, num_threads=2)


def test_points_agree_with_drake(checker):
    rng = np.random.default_rng(0)
    pts = rng.uniform(checker.lower, checker.upper, size=(400, 3))
    ours = checker.check_points(pts)
    theirs = np.array([checker.drake_checker.CheckConfigCollisionFree(q) for q in pts], bool)
    np.testing.assert_array_equal(ours, theirs)
    assert 0.3 < ours.mean() < 0.99  # the scene has obstacles and free space
    outside = checker.upper + 0.1
    assert not checker.check_points(outside[None, :]).any()


def test_segments_agree_with_drake(checker):
    rng = np.random.default_rng(1)
    a = rng.uniform(checker.lower, checker.upper, size=(150, 3))
    b = rng.uniform(checker.lower, checker.upper, size=(150, 3))
    ours = checker.check_segments(a, b)
    theirs = np.array([checker.drake_checker.CheckEdgeCollisionFree(x, y) for x, y in zip(a, b)], bool)
    free_ends = checker.check_points(a) & checker.check_points(b)
    np.testing.assert_array_equal(ours, theirs & free_ends)
    assert ours.any() and not ours.all()
    assert checker.check_segments(a[:1], a[:1]).tolist() == checker.check_points(a[:1]).tolist()


def test_visibility_graph_symmetric_and_matches_segments(checker):
    rng = np.random.default_rng(2)
    pts = rng.uniform(checker.lower, checker.upper, size=(200, 3))
    pts = pts[checker.check_points(pts)][:40]
    g = checker.visibility_graph(pts).toarray()
    assert g.shape == (40, 40) and g.dtype == bool
    assert (g == g.T).all() and not g.diagonal().any()
    iu, ju = np.triu_indices(40, 1)
    seg = checker.check_segments(pts[iu], pts[ju])
    np.testing.assert_array_equal(g[iu, ju], seg)
    assert 0 < g.sum() < 40 * 39


def test_coarse_to_fine_graph_equals_drakes_visibility_graph(checker):
    rng = np.random.default_rng(3)
    pts = rng.uniform(checker.lower, checker.upper, size=(70, 3))
    pts[:3] = checker.upper + 0.1  # outside the limits: no edges
    assert checker.graph_method == "coarse-to-fine"
    ours = checker.visibility_graph(pts).toarray()
    checker.graph_method = "drake"
    try:
        theirs = checker.visibility_graph(pts).toarray()
    finally:
        checker.graph_method = "coarse-to-fine"
    np.testing.assert_array_equal(ours, theirs)
    free = checker.check_points(pts)
    assert not ours[~free].any() and ours.sum() > 0


def test_coarse_to_fine_graph_in_small_batches(checker, monkeypatch):
    import vcc_drake.checker as mod

    rng = np.random.default_rng(4)
    pts = rng.uniform(checker.lower, checker.upper, size=(30, 3))
    whole = checker.visibility_graph(pts).toarray()
    monkeypatch.setattr(mod, "_GRAPH_BATCH", 3000)  # many chunks of edges
    np.testing.assert_array_equal(checker.visibility_graph(pts).toarray(), whole)
