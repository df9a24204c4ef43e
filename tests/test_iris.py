"""The ``iris`` inflator: regions are obstacle-free (checked by LP) and contain their seed."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog

from vcc_pipeline.checker import CollisionChecker
from vcc_pipeline.errors import StageError
from vcc_pipeline.geometry import Ellipsoid, Region
from vcc_polytope.checker import PolytopeChecker
from vcc_polytope.iris import IrisInflator, IrisParams, inflate_region
from vcc_polytope.scene import load_scene, scene_from_dict

ROOT = Path(__file__).resolve().parents[1]


class FakeContext:
    """What the inflator uses of a RunContext."""

    def __init__(self, checker, iteration=3):
        self.checker = checker
        self.iteration = iteration
        self.warnings: list[tuple[str, str]] = []

    def warn(self, stage, message):
        self.warnings.append((stage, message))

    def rng(self, stage, *stream):
        return np.random.default_rng([7, self.iteration, *stream])

    def memo(self, key, make):
        memo = self.__dict__.setdefault("_memo", {})
        if key not in memo:
            memo[key] = make()
        return memo[key]


def interior_depth(A1, b1, A2, b2) -> float:
    """Radius of the largest ball inside {A1 x <= b1} and {A2 x <= b2} (capped at 1);
    negative when they do not meet. Zero means they touch without common interior."""
    A = np.vstack([A1, A2])
    b = np.concatenate([b1, b2])
    norms = np.linalg.norm(A, axis=1)
    n = A.shape[1]
    c = np.zeros(n + 1)
    c[-1] = -1.0
    res = linprog(
        c,
        A_ub=np.hstack([A, norms[:, None]]),
        b_ub=b,
        bounds=[(None, None)] * n + [(None, 1.0)],
        method="highs",
    )
    assert res.status == 0, res.message
    return float(res.x[-1])


def assert_region_free(region: Region, scene, tol=1e-7):
    for k, ob in enumerate(scene.obstacles):
        # Cheap exact skip: a region row that has every obstacle vertex on its far side.
        if np.any((ob.vertices @ region.A.T).min(axis=0) >= region.b - 1e-12):
            continue
        depth = interior_depth(region.A, region.b, ob.A, ob.b)
        assert depth <= tol, f"region meets obstacle {k} ({ob.name}) with depth {depth}"


def random_ellipsoids(rng, centers, scale):
    out = []
    n = centers.shape[1]
    for c in centers:
        Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
        radii = scale * rng.uniform(0.1, 1.0, n)
        out.append(Ellipsoid(center=c, matrix=(Q / radii**2) @ Q.T))
    return out


def free_points(checker, rng, count):
    q = rng.uniform(checker.lower, checker.upper, (50 * count, checker.dimension))
    return q[checker.check_points(q)][:count]


def run_and_check(checker, rng, count, scale, lp_scene=None, order="distance"):
    centers = free_points(checker, rng, count)
    ells = random_ellipsoids(rng, centers, scale)
    ctx = FakeContext(checker)
    regions = IrisInflator(IrisParams(order=order)).inflate(ctx, ells, centers, [])
    assert len(regions) == count and not ctx.warnings
    for r, e in zip(regions, ells):
        assert r.contains(e.center[None])[0]
        np.testing.assert_array_equal(r.seed, e.center)
        assert r.iteration == 3 and r.dimension == checker.dimension
        np.testing.assert_allclose(np.linalg.norm(r.A, axis=1), 1.0)
        assert_region_free(r, lp_scene or checker.padded_scene)
        # Inside the domain.
        assert (
            interior_depth(
                r.A,
                r.b,
                np.vstack([np.eye(r.dimension), -np.eye(r.dimension)]),
                np.concatenate([checker.upper, -checker.lower]),
            )
            > 0
        )
    return regions


# -- exact cases ------------------------------------------------------------------------
def test_tangent_hyperplane_at_the_closest_point():
    scene = scene_from_dict(
        {"domain": {"lower": [-5, -5], "upper": [5, 5]}, "obstacles": [{"lower": [2, 1], "upper": [3, 2]}]}
    )
    A, b = inflate_region(scene, np.zeros(2), np.eye(2))
    # Closest point (2, 1): normal (2, 1)/sqrt(5), offset sqrt(5); then the domain box.
    np.testing.assert_allclose(A[0], np.array([2, 1]) / np.sqrt(5))
    assert b[0] == pytest.approx(np.sqrt(5))
    np.testing.assert_array_equal(A[1:], np.vstack([np.eye(2), -np.eye(2)]))
    np.testing.assert_array_equal(b[1:], [5, 5, 5, 5])


def test_the_metric_steers_the_hyperplane():
    scene = scene_from_dict(
        {"domain": {"lower": [-5, -5], "upper": [5, 5]}, "obstacles": [{"lower": [1, 1], "upper": [4, 4]}]}
    )
    # Round metric: the corner (1, 1) is nearest, normal (1, 1).
    A, _ = inflate_region(scene, np.zeros(2), np.eye(2))
    np.testing.assert_allclose(A[0], np.array([1, 1]) / np.sqrt(2))
    # Long along x: the corner is still nearest, but the normal E (x* - c) turns to
    # (0.01, 1), so the region extends far along x.
    A, b = inflate_region(scene, np.zeros(2), np.diag([0.01, 1.0]))
    np.testing.assert_allclose(A[0], np.array([0.01, 1.0]) / np.hypot(0.01, 1.0))
    assert b[0] == pytest.approx(A[0] @ [1.0, 1.0])
    # A box straddling the x-axis' far side: the nearest point is on its left face.
    scene = scene_from_dict(
        {"domain": {"lower": [-5, -5], "upper": [5, 5]}, "obstacles": [{"lower": [2, -1], "upper": [3, 4]}]}
    )
    A, b = inflate_region(scene, np.zeros(2), np.diag([0.01, 1.0]))
    np.testing.assert_allclose(A[0], [1.0, 0.0], atol=1e-12)
    assert b[0] == pytest.approx(2.0)


def test_excluded_obstacles_add_no_hyperplane():
    obs = [
        {"lower": [1, -1], "upper": [2, 1]},
        {"lower": [3, -1], "upper": [4, 1]},
        {"lower": [3, -3], "upper": [3.5, -2]},
    ]
    scene = scene_from_dict({"domain": {"lower": [-5, -5], "upper": [5, 5]}, "obstacles": obs})
    A, b = inflate_region(scene, np.zeros(2), np.eye(2))
    # x <= 1 excludes both boxes behind it: one hyperplane plus the domain.
    assert A.shape[0] == 1 + 4
    np.testing.assert_allclose(A[0], [1.0, 0.0])


def test_distance_order_lets_a_near_face_exclude_obstacles_behind_it():
    # A tall block whose face is near the seed but whose vertices are far, and a bush
    # behind it whose nearest vertex is nearer than the block's.
    obs = [
        {"lower": [1, -0.5, 0], "upper": [2, 0.5, 10]},
        {"lower": [2.2, -0.2, 0], "upper": [2.6, 0.2, 0.8]},
    ]
    scene = scene_from_dict({"domain": {"lower": [-5, -5, 0], "upper": [5, 5, 10]}, "obstacles": obs})
    c = np.array([0.0, 0.0, 5.0])
    A, b = inflate_region(scene, c, np.eye(3), "distance")
    assert A.shape[0] == 1 + 6
    np.testing.assert_allclose(A[0], [1.0, 0.0, 0.0], atol=1e-12)
    A, b = inflate_region(scene, c, np.eye(3), "vertex")
    assert A.shape[0] == 2 + 6  # the bush, seen first, adds its own hyperplane
    with pytest.raises(ValueError):
        inflate_region(scene, c, np.eye(3), "nearest")


def test_iris_params():
    from vcc_pipeline.errors import ConfigError
    from vcc_pipeline.params import parse_params

    kw = dict(file="p.toml", section="inflator", base_dir=ROOT)
    assert parse_params(IrisParams, {}, **kw).order == "distance"
    assert parse_params(IrisParams, {"order": "vertex"}, **kw).order == "vertex"
    with pytest.raises(ConfigError, match="inflator.order"):
        parse_params(IrisParams, {"order": "random"}, **kw)


def test_center_in_collision_is_skipped_with_a_warning():
    checker = PolytopeChecker(load_scene(ROOT / "scenes" / "rooms2d.toml"))
    ells = [
        Ellipsoid(np.array([5.0, 1.0]), np.eye(2)),  # inside a wall
        Ellipsoid(np.array([2.0, 1.0]), np.eye(2)),  # free
        Ellipsoid(np.array([4.85, 4.0]), np.eye(2)),
    ]  # on a wall's face
    ctx = FakeContext(checker)
    regions = IrisInflator().inflate(ctx, ells, np.zeros((0, 2)), [])
    assert len(regions) == 1 and regions[0].seed.tolist() == [2.0, 1.0]
    assert len(ctx.warnings) == 2
    assert all(stage == "inflator" and "collision" in msg for stage, msg in ctx.warnings)


def test_requires_the_polytope_checker():
    class Other(CollisionChecker):
        lower = np.zeros(2)
        upper = np.ones(2)

    with pytest.raises(StageError, match="ConvexObstacles"):
        IrisInflator().inflate(
            FakeContext(Other()), [Ellipsoid(np.ones(2) / 2, np.eye(2))], np.zeros((0, 2)), []
        )


def test_no_ellipsoids_no_regions():
    checker = PolytopeChecker(load_scene(ROOT / "scenes" / "rooms2d.toml"))
    assert IrisInflator().inflate(FakeContext(checker), [], np.zeros((0, 2)), []) == []


def test_degenerate_metric_is_regularised():
    checker = PolytopeChecker(load_scene(ROOT / "scenes" / "rooms2d.toml"))
    e = Ellipsoid(np.array([2.0, 1.0]), np.array([[1.0, 0.0], [0.0, 0.0]]))  # singular
    (r,) = IrisInflator().inflate(FakeContext(checker), [e], np.zeros((0, 2)), [])
    assert r.contains(e.center[None])[0]
    assert_region_free(r, checker.padded_scene)


# -- regions free and seeded, on 2-D, 3-D and 4-D scenes ------------------------------
@pytest.mark.parametrize("order", ["distance", "vertex"])
def test_rooms2d_regions(order):
    checker = PolytopeChecker(load_scene(ROOT / "scenes" / "rooms2d.toml"))
    run_and_check(checker, np.random.default_rng(0), 25, scale=4.0, order=order)


def test_random_2d_polytopes():
    from scipy.spatial import ConvexHull

    rng = np.random.default_rng(1)
    obs = []
    for _ in range(10):
        pts = rng.uniform(0, 10, 2) + rng.normal(scale=0.8, size=(7, 2))
        eq = ConvexHull(pts).equations
        obs.append({"A": eq[:, :-1].tolist(), "b": (-eq[:, -1]).tolist()})
    scene = scene_from_dict({"domain": {"lower": [0, 0], "upper": [10, 10]}, "obstacles": obs})
    run_and_check(PolytopeChecker(scene), rng, 20, scale=5.0)


def test_village_subset_regions():
    village = load_scene(ROOT / "scenes" / "village.toml")
    # The village's south-west corner: obstacles are clipped or dropped.
    sub = scene_from_dict(
        {
            "domain": {"lower": [-0.5, -0.5, 0.0], "upper": [12.5, 12.5, 10.0]},
            "obstacles": [
                {"lower": s.lower.tolist(), "upper": s.upper.tolist(), "name": s.name}
                for s in village.sources
            ],
        }
    )
    assert 30 < sub.num_obstacles < village.num_obstacles
    checker = PolytopeChecker(sub)
    run_and_check(checker, np.random.default_rng(2), 12, scale=6.0)


def test_full_village_regions_against_the_checker():
    checker = PolytopeChecker(load_scene(ROOT / "scenes" / "village.toml"))
    rng = np.random.default_rng(3)
    centers = free_points(checker, rng, 8)
    for e in random_ellipsoids(rng, centers, 8.0):
        A, b = inflate_region(checker.padded_scene, e.center, e.matrix)
        assert np.all(A @ e.center <= b)
        # Uniform samples of the region (by rejection from the domain) are all free.
        q = rng.uniform(checker.lower, checker.upper, (20000, 3))
        q = q[np.all(q @ A.T <= b, axis=1)]
        assert q.shape[0] > 0 and checker.check_points(q).all()


@pytest.mark.parametrize("order", ["distance", "vertex"])
def test_4d_regions(order):
    four = load_scene(ROOT / "scenes" / "boxes4d.toml")
    simplex = {
        "A": [[1.0, 1.0, 1.0, 1.0], [-1, 0, 0, 0], [0, -1, 0, 0], [0, 0, -1, 0], [0, 0, 0, -1]],
        "b": [0.3, 0, 0, 0, 0],
    }
    obs = [{"lower": s.lower.tolist(), "upper": s.upper.tolist()} for s in four.sources]
    scene = scene_from_dict(
        {"domain": {"lower": [0.0] * 4, "upper": [1.0] * 4}, "obstacles": obs + [simplex]}
    )
    run_and_check(PolytopeChecker(scene), np.random.default_rng(4), 15, scale=0.5, order=order)


def test_padding_keeps_regions_away_from_obstacles():
    scene = load_scene(ROOT / "scenes" / "rooms2d.toml")
    checker = PolytopeChecker(scene, padding=0.2)
    regions = run_and_check(checker, np.random.default_rng(5), 10, scale=4.0)
    # Free of the padded obstacles, hence at distance >= 0.2 from the real ones.
    for r in regions:
        for ob in scene.obstacles:
            grown_b = ob.b + 0.2 - 1e-9
            assert interior_depth(r.A, r.b, ob.A, grown_b) <= 1e-7
