"""The IOS baseline (paper, Section V) built from plugins: ``singletons`` clique cover,
``sphere`` ellipsoid, ``iris`` with several iterations and regions as obstacles; and a
tiny version of the paper's VCC-vs-IOS comparison (what CI runs)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, HalfspaceIntersection

from vcc_cliques.singletons import SingletonCliqueCover, SingletonCliqueCoverParams
from vcc_ellipsoids.sphere import SphereEllipsoid, SphereEllipsoidParams
from vcc_pipeline.config import load_pipeline
from vcc_pipeline.geometry import Ellipsoid, Region
from vcc_pipeline.runner import Run
from vcc_pipeline.scenes import load_checker
from vcc_polytope.checker import PolytopeChecker
from vcc_polytope.iris import IrisInflator, IrisParams, inflate_region, iris, mvie
from vcc_polytope.scene import scene_from_dict

ROOT = Path(__file__).resolve().parents[1]

SCENE = {
    "domain": {"lower": [0.0, 0.0], "upper": [10.0, 10.0]},
    "obstacles": [
        {"lower": [2.0, 2.0], "upper": [4.0, 8.0]},
        {"lower": [6.0, 1.0], "upper": [8.0, 4.0]},
        {"A": [[1.0, 1.0], [-1.0, 0.0], [0.0, -1.0]], "b": [15.0, -6.0, -6.0]},
    ],
}


class Ctx:
    def __init__(self, checker, iteration=0):
        self.checker = checker
        self.iteration = iteration
        self.warnings: list[tuple[str, str]] = []

    def warn(self, stage, message):
        self.warnings.append((stage, message))

    def memo(self, key, make):
        memo = self.__dict__.setdefault("_memo", {})
        if key not in memo:
            memo[key] = make()
        return memo[key]


def _checker():
    return PolytopeChecker(scene_from_dict(SCENE))


def _area(A, b):
    norms = np.linalg.norm(A, axis=1)
    res = linprog(
        [0, 0, -1],
        A_ub=np.hstack([A, norms[:, None]]),
        b_ub=b,
        bounds=[(None, None)] * 2 + [(0, None)],
        method="highs",
    )
    hs = HalfspaceIntersection(np.hstack([A, -b[:, None]]), res.x[:2])
    return ConvexHull(hs.intersections).volume


def _interior_depth(A1, b1, A2, b2) -> float:
    A = np.vstack([A1, A2])
    b = np.concatenate([b1, b2])
    norms = np.linalg.norm(A, axis=1)
    res = linprog(
        [0, 0, -1],
        A_ub=np.hstack([A, norms[:, None]]),
        b_ub=b,
        bounds=[(None, None)] * 2 + [(None, 1.0)],
        method="highs",
    )
    return float(res.x[-1]) if res.status == 0 else -1.0


def _obstacle_free(checker, A, b, rng):
    # Every obstacle's interior is disjoint from the region (LP), checked by sampling too.
    scene = checker.padded_scene
    for o in scene.obstacles:
        assert _interior_depth(A, b, o.A, o.b) <= 1e-7
    pts = rng.uniform(scene.lower, scene.upper, size=(20000, 2))
    inside = pts[np.all(pts @ A.T <= b, axis=1)]
    assert checker.check_points(inside).all()


# -- singletons / sphere --------------------------------------------------------------
def test_singletons_one_clique_per_sample():
    pts = np.random.default_rng(0).uniform(size=(7, 3))
    cliques = SingletonCliqueCover().cover(None, None, pts)
    assert [c.tolist() for c in cliques] == [[i] for i in range(7)]
    capped = SingletonCliqueCover(SingletonCliqueCoverParams(max_cliques=3)).cover(None, None, pts)
    assert len(capped) == 3


def test_sphere_ball_around_centroid_and_recentred():
    checker = _checker()
    pts = np.array([[1.0, 1.0], [1.0, 9.0], [5.0, 9.0], [0.5, 0.5]])
    ells = SphereEllipsoid(SphereEllipsoidParams(radius=0.2)).fit(
        Ctx(checker), pts, [np.array([3]), np.array([0, 1])]
    )
    assert np.allclose(ells[0].center, [0.5, 0.5])
    assert np.allclose(ells[0].matrix, np.eye(2) / 0.04)
    assert np.allclose(ells[1].center, [1.0, 5.0])  # centroid, free
    # A centroid inside the first box moves to the nearest clique point.
    ells = SphereEllipsoid().fit(Ctx(checker), pts, [np.array([2, 0])])
    assert checker.check_points(ells[0].center[None]).all()
    assert np.allclose(ells[0].center, [1.0, 1.0]) or np.allclose(ells[0].center, [5.0, 9.0])


# -- iris iterations ----------------------------------------------------------------
def test_mvie_inside_square():
    A = np.vstack([np.eye(2), -np.eye(2)])
    b = np.array([2.0, 1.0, 0.0, 1.0])  # [0, 2] x [-1, 1]
    C, d, logdet = mvie(A, b)
    assert np.allclose(d, [1.0, 0.0], atol=1e-5)
    assert np.allclose(C, np.eye(2), atol=1e-4)
    assert np.all(np.linalg.norm(A @ C, axis=1) + A @ d <= b + 1e-12)


@pytest.mark.parametrize("seed", [(1.0, 5.0), (5.0, 5.0), (9.0, 1.0), (5.0, 9.5)])
def test_iterations_grow_and_stay_obstacle_free(seed):
    checker = _checker()
    c = np.array(seed)
    E = np.eye(2) / 0.05**2
    A1, b1 = inflate_region(checker.padded_scene, c, E)
    A5, b5 = iris(checker.padded_scene, c, E, iterations=5)
    assert np.all(A5 @ c <= b5)
    # IRIS grows the inscribed ellipsoid monotonically; here the polytope grows too.
    assert mvie(A5, b5)[2] >= mvie(A1, b1)[2] - 1e-6
    assert _area(A5, b5) >= _area(A1, b1) - 1e-9
    _obstacle_free(checker, A5, b5, np.random.default_rng(1))
    # iterations = 1 is exactly the single IRIS iteration (the default keeps VCC as it was).
    A, b = iris(checker.padded_scene, c, E, iterations=1)
    assert np.array_equal(A, A1) and np.array_equal(b, b1)


def test_regions_as_obstacles_interiors_disjoint():
    checker = _checker()
    inflator = IrisInflator(IrisParams(iterations=3, regions_as_obstacles=True))
    rng = np.random.default_rng(4)
    regions: list[Region] = []
    E = np.eye(2) / 0.05**2
    for it in range(6):
        while True:
            p = rng.uniform(0, 10, size=2)
            if checker.check_points(p[None]).all() and not any(r.contains(p).any() for r in regions):
                break
        ctx = Ctx(checker, it)
        new = inflator.inflate(ctx, [Ellipsoid(p, E, np.array([0]))], p[None], regions)
        assert len(new) == 1 and not ctx.warnings
        for old in regions:
            assert _interior_depth(new[0].A, new[0].b, old.A, old.b) <= 1e-6
        _obstacle_free(checker, new[0].A, new[0].b, rng)
        regions += new
    # Two seeds in one call: the second region avoids the first, a covered seed is skipped.
    p = regions[0].seed
    ctx = Ctx(checker, 9)
    assert inflator.inflate(ctx, [Ellipsoid(p, E, np.array([0]))], p[None], regions) == []
    assert ctx.warnings


def test_defaults_are_two_iterations_without_region_obstacles():
    # two IRIS iterations since issue 17's study (docs/planning.md); the IOS pipelines
    # set their own iterations
    p = IrisParams()
    assert p.iterations == 2 and p.regions_as_obstacles is False


# -- the comparison, tiny -----------------------------------------------------------
IOS_2D = [
    "sampler.num_samples=1",
    "clique_cover.backend=singletons",
    "clique_cover.min_clique_size=1",
    "ellipsoid.backend=sphere",
    "ellipsoid.radius=0.05",
    "inflator.iterations=5",
    "inflator.regions_as_obstacles=true",
    "pipeline.max_iterations=300",
]


def test_vcc_needs_fewer_regions_than_ios_on_rooms2d():
    pipe = ROOT / "pipelines" / "rooms2d.toml"
    checker = load_checker(load_pipeline(pipe, [], seed=0))
    vcc, ios = [], []
    for seed in (0, 1):
        r = Run(load_pipeline(pipe, [], seed=seed), checker=checker).execute()
        assert r.terminated_by == "coverage"
        vcc.append(len(r.regions))
        r = Run(load_pipeline(pipe, IOS_2D, seed=seed), checker=checker).execute()
        assert r.terminated_by == "coverage"
        ios.append(len(r.regions))
        # IOS regions never overlap (regions as obstacles).
        for i, a in enumerate(r.regions):
            for b in r.regions[:i]:
                assert _interior_depth(a.A, a.b, b.A, b.b) <= 1e-6
    assert np.mean(vcc) < np.mean(ios), (vcc, ios)


def test_ios_pipelines_load():
    for env in ("village", "flipper3", "ur3-5dof", "iiwa7", "iiwa7-paper"):
        cfg = load_pipeline(ROOT / "pipelines" / f"ios-{env}.toml", [], seed=0)
        assert cfg.stages["clique_cover"].backend == "singletons"
        assert cfg.stages["ellipsoid"].backend == "sphere"


def test_separate_from_cuts_off_overlapping_regions():
    # The cut used by iris-zo / iris-np2 with regions_as_obstacles (pure numpy/scipy).
    pytest.importorskip("pydrake")
    from vcc_drake.inflators import separate_from

    def box(lo, hi):
        return np.vstack([np.eye(2), -np.eye(2)]), np.concatenate([hi, -np.asarray(lo)])

    A, b = box([0.0, 0.0], [10.0, 10.0])
    old = [box([4.0, 4.0], [6.0, 6.0]), box([8.0, 0.0], [9.0, 1.0])]
    c = np.array([2.0, 5.0])
    A2, b2 = separate_from(A, b, c, np.eye(2), old)
    assert np.all(A2 @ c <= b2)
    for oa, ob in old:
        assert _interior_depth(A2, b2, oa, ob) <= 1e-7
    assert _area(A2, b2) > 0.3 * _area(A, b)
