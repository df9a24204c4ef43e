"""The exact polytope checker: points, segments (touching counts) and visibility graphs."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.spatial import ConvexHull

from vcc_pipeline.checker import CollisionChecker
from vcc_pipeline.errors import ConfigError
from vcc_pipeline.params import parse_params
from vcc_polytope.checker import PolytopeChecker
from vcc_polytope.plugin import PolytopeCheckerParams, PolytopeVisibility, vcc_register_backends
from vcc_polytope.scene import scene_from_dict

ROOT = Path(__file__).resolve().parents[1]


def make(obstacles, lower, upper, padding=0.0):
    scene = scene_from_dict({"domain": {"lower": list(lower), "upper": list(upper)}, "obstacles": obstacles})
    return PolytopeChecker(scene, padding=padding)


def box(lo, hi):
    return {"lower": [float(x) for x in lo], "upper": [float(x) for x in hi]}


def hull(points):
    """An H-polytope obstacle: the convex hull of ``points``."""
    eq = ConvexHull(points).equations
    return {"A": eq[:, :-1].tolist(), "b": (-eq[:, -1]).tolist()}


def seg(checker, a, b):
    return bool(checker.check_segments(np.array([a], float), np.array([b], float))[0])


SQUARE = make([box((0, 0), (1, 1))], (-5, -5), (5, 5))
CUBE = make([box((0, 0, 0), (1, 1, 1))], (-5, -5, -5), (5, 5, 5))
TRIANGLE = make([{"A": [[0.0, -1.0], [-2.0, 1.0], [2.0, 1.0]], "b": [-6.5, 3.5, 13.5]}], (0, 0), (10, 10))


# -- segments: hand-made cases --------------------------------------------------------
@pytest.mark.parametrize(
    "a, b, free",
    [
        ((-1, 0.5), (-0.5, 0.5), True),  # misses
        ((-1, 0.5), (2, 0.5), False),  # crosses
        ((0.2, 0.2), (0.8, 0.7), False),  # fully inside
        ((-1, 0.5), (0, 0.5), False),  # ends on a face
        ((0, 0.5), (1, 0.5), False),  # both endpoints on the boundary
        ((0, -1), (0, 2), False),  # runs along a face (on it)
        ((-1e-6, -1), (-1e-6, 2), True),  # parallel to a face, just outside
        ((-1, 1), (1, -1), False),  # through the vertex (0, 0) only
        ((-1, 1 - 1e-6), (1 - 1e-6, -1), True),  # just past the vertex
        ((-1, 1 + 1e-6), (1 + 1e-6, -1), False),  # cuts the corner
        ((1, 1), (1, 1), False),  # a point on a corner
        ((-2, 3), (3, -2), False),  # through the interior diagonal-wise
        ((1.5, -1), (1.5, 3), True),  # parallel, well outside
        ((-1, 1), (2, 1), False),  # along the top face's line
        ((-1, 1 + 1e-7), (2, 1 + 1e-7), True),  # just above it
    ],
)
def test_square_segments(a, b, free):
    assert seg(SQUARE, a, b) is free
    assert seg(SQUARE, b, a) is free  # direction does not matter


@pytest.mark.parametrize(
    "a, b, free",
    [
        ((-1, 1, 0.5), (1, -1, 0.5), False),  # grazes the edge x = y = 0
        ((-1, 1 + 2e-6, 0.5), (1, -1 + 2e-6, 0.5), False),  # cuts the edge: inside
        ((-1, 1 - 2e-6, 0.5), (1, -1 - 2e-6, 0.5), True),  # passes the edge outside
        ((-1, -1, 0.5), (1, 1, 0.5), False),  # through the interior
        ((0, 2, 1), (2, 0, 1), False),  # touches the vertex (1, 1, 1)
        ((0, 2, 0), (2, 0, 2), False),  # touches the vertex (1, 1, 1) only
        ((0, 2 + 1e-7, 0), (2, 1e-7, 2), True),  # misses it by 1e-7
        ((0.5, 0.5, -1), (0.5, 0.5, 0), False),  # ends on the bottom face
        ((1, -1, 2), (1, 2, 2), True),  # in the plane x = 1 but above
        ((1, -1, 1), (1, 2, 1), False),  # along the top-right edge line
        ((0.2, 0.3, 0.4), (0.6, 0.7, 0.8), False),  # inside
    ],
)
def test_cube_segments(a, b, free):
    assert seg(CUBE, a, b) is free
    assert seg(CUBE, b, a) is free


def test_h_polytope_segments():
    # The triangle with corners (1.5, 6.5), (3.5, 6.5), (2.5, 8.5).
    assert not seg(TRIANGLE, (2.5, 8.5), (2.5, 9.5))  # starts at the apex
    assert not seg(TRIANGLE, (1.5, 9.5), (3.5, 7.5))  # through the apex
    assert seg(TRIANGLE, (1.5, 9.5 + 1e-6), (3.5, 7.5 + 1e-6))
    assert not seg(TRIANGLE, (1.0, 5.5), (3.0, 9.5))  # along the left edge's line
    assert seg(TRIANGLE, (1.0 - 1e-6, 5.5), (3.0 - 1e-6, 9.5))
    assert not seg(TRIANGLE, (0.5, 6.5), (5.0, 6.5))  # along the bottom edge
    assert not seg(TRIANGLE, (2.0, 7.0), (3.0, 7.0))  # inside
    assert seg(TRIANGLE, (0.5, 8.0), (1.5, 9.0))


def test_padding_grows_obstacles_for_segments_and_points():
    padded = make([box((0, 0), (1, 1))], (-5, -5), (5, 5), padding=0.1)
    assert padded.padding == 0.1 and padded.scene.padding == 0.0
    assert not seg(padded, (-0.05, -1), (-0.05, 2))
    assert not seg(padded, (-0.1, -1), (-0.1, 2))  # on the padded face
    assert seg(padded, (-0.11, -1), (-0.11, 2))
    assert not padded.check_points(np.array([[-0.09, -0.09]]))[0]  # faces pushed out
    assert padded.check_points(np.array([[-0.2, 0.5]]))[0]
    half = make([{"A": [[0.0, -1.0]], "b": [-6.5]}], (0, 0), (10, 10), padding=0.5)
    assert not half.check_points(np.array([[5.0, 6.1]]))[0]  # y >= 6.5 grown to y >= 6
    assert half.check_points(np.array([[5.0, 5.9]]))[0]


def test_negative_padding_is_refused():
    with pytest.raises(ValueError):
        PolytopeChecker(SQUARE.scene, padding=-0.1)


# -- points ---------------------------------------------------------------------------
def test_points():
    pts = np.array(
        [
            [0.5, 0.5],  # inside
            [0.0, 0.3],  # on a face
            [1.0, 1.0],  # on a corner
            [-1e-6, 0.5],  # just outside
            [3.0, 3.0],  # free
            [5.0, -5.0],  # domain corner: free
            [5.1, 0.0],  # outside the domain: not free
        ]
    )
    np.testing.assert_array_equal(SQUARE.check_points(pts), [False, False, False, True, True, True, False])
    assert [list(x) for x in SQUARE.obstacles_at(pts[:2])] == [[0], [0]]
    apex = np.array([[2.5, 8.5], [2.5, 8.5 + 1e-6], [2.0, 7.0]])
    np.testing.assert_array_equal(TRIANGLE.check_points(apex), [False, True, False])


def test_checker_attributes():
    from vcc_pipeline.capabilities import ConvexObstacles

    assert isinstance(SQUARE, ConvexObstacles)
    assert isinstance(SQUARE, CollisionChecker)
    assert SQUARE.dimension == 2 and SQUARE.scene.num_obstacles == 1
    assert 0 < SQUARE.tol < 1e-7
    empty = make([], (0, 0), (1, 1))
    assert empty.check_points(np.array([[0.5, 0.5]])).all()
    assert empty.visibility_graph(np.random.default_rng(0).random((5, 2))).nnz == 20


# -- visibility graphs: fast == generic -----------------------------------------------
def random_scene(rng, n, boxes, polys, padding=0.0):
    obs = []
    for _ in range(boxes):
        c = rng.uniform(0, 10, n)
        h = rng.uniform(0.2, 1.5, n)
        obs.append(box(c - h, c + h))
    for _ in range(polys):
        c = rng.uniform(0, 10, n)
        obs.append(hull(c + rng.normal(scale=1.0, size=(3 * n + 2, n))))
    return make(obs, [0.0] * n, [10.0] * n, padding=padding)


def check_graph(checker, pts):
    fast = checker.visibility_graph(pts)
    slow = CollisionChecker.visibility_graph(checker, pts)
    assert isinstance(fast, sp.csr_array) and fast.dtype == bool
    assert fast.shape == (len(pts), len(pts))
    assert (fast != fast.T).nnz == 0 and fast.diagonal().sum() == 0
    assert (fast != slow).nnz == 0
    return fast


@pytest.mark.parametrize(
    "n, boxes, polys, padding",
    [
        (2, 12, 3, 0.0),
        (3, 40, 4, 0.0),
        (3, 30, 2, 0.2),
        (4, 20, 3, 0.0),
        (3, 0, 6, 0.0),
    ],
)
def test_fast_graph_equals_pairwise(n, boxes, polys, padding):
    rng = np.random.default_rng(n * 100 + boxes + polys)
    checker = random_scene(rng, n, boxes, polys, padding)
    # Mostly free points, plus some in collision and some outside the domain.
    pts = rng.uniform(-0.5, 10.5, size=(150, n))
    g = check_graph(checker, pts)
    assert 0 < g.nnz < 150 * 149
    outside = ~np.all((pts >= 0) & (pts <= 10), axis=1)
    assert g[np.flatnonzero(outside)].nnz == 0


def test_fast_graph_equals_pairwise_on_touching_lattice():
    """Lattice points and integer boxes: many segments touch faces, edges, corners."""
    obs = [box((1, 1, 0), (2, 2, 3)), box((3, 0, 1), (4, 4, 2)), box((0, 3, 2), (2, 4, 2))]
    obs.append(
        {"A": [[1.0, 1.0, 1.0], [-1, 0, 0], [0, -1, 0], [0, 0, -1]], "b": [1.0, -0.0, -0.0, -0.0]}
    )  # the corner simplex at the origin
    checker = make(obs, (0, 0, 0), (4, 4, 3))
    g = np.mgrid[0:5, 0:5, 0:4].reshape(3, -1).T.astype(float)
    check_graph(checker, g)
    check_graph(make(obs, (0, 0, 0), (4, 4, 3), padding=0.5), g)


def test_fast_graph_on_village_sample():
    from vcc_polytope.scene import load_scene

    checker = PolytopeChecker(load_scene(ROOT / "scenes" / "village.toml"))
    rng = np.random.default_rng(5)
    q = rng.uniform(checker.lower, checker.upper, (600, 3))
    q = q[checker.check_points(q)][:150]
    check_graph(checker, q)


# -- the plugin -------------------------------------------------------------------------
def test_registration():
    specs = {(b.stage, b.name): b for b in vcc_register_backends()}
    vis = specs[("visibility", "polytope")]
    iris = specs[("inflator", "iris")]
    from vcc_pipeline.capabilities import ConvexObstacles, ConvexScene

    assert vis.provides == (ConvexObstacles,) and iris.requires == (ConvexObstacles,)
    assert vis.requires == (ConvexScene,)
    assert vis.params is PolytopeCheckerParams
    scene = specs[("scene", "polytope")].factory(None).load(ROOT / "scenes" / "rooms2d.toml")
    checker = vis.factory(PolytopeCheckerParams(padding=0.05)).checker(scene)
    assert isinstance(checker, PolytopeChecker) and checker.padding == 0.05


def test_registered_through_entry_points():
    from vcc_pipeline.registry import load_registry

    reg = load_registry()
    assert reg.get("visibility", "polytope").spec.factory is PolytopeVisibility
    assert "vcc_polytope.plugin" in reg.get("inflator", "iris").origin


def test_checker_params():
    kw = dict(file="p.toml", section="visibility", base_dir=ROOT)
    assert parse_params(PolytopeCheckerParams, {}, **kw).padding == 0.0
    assert parse_params(PolytopeCheckerParams, {"padding": 0.1}, **kw).padding == 0.1
    with pytest.raises(ConfigError, match="visibility.padding"):
        parse_params(PolytopeCheckerParams, {"padding": -1.0}, **kw)
    with pytest.raises(ConfigError, match="visibility.edge_step.*unknown key"):
        parse_params(PolytopeCheckerParams, {"edge_step": 0.05}, **kw)
    assert dataclasses.fields(PolytopeCheckerParams)[0].metadata["help"]
