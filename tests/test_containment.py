"""Regions that contain their clique (issue 17): ``iris`` exactly for convex obstacles,
``iris-zo`` / ``iris-np2`` through Drake's containment points."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest

from tests.test_iris import FakeContext, assert_region_free
from vcc_pipeline.geometry import Ellipsoid
from vcc_pipeline.params import param
from vcc_polytope.checker import PolytopeChecker
from vcc_polytope.iris import IrisInflator, IrisParams, inflate_region, iris
from vcc_polytope.scene import scene_from_dict

# One box to the right of the seed (0, 0); a clique point above its far end.
SCENE = {
    "domain": {"lower": [-5, -5], "upper": [5, 5]},
    "obstacles": [{"lower": [1, -0.2], "upper": [2, 0.2]}],
}
CLIQUE = np.array([[0.0, 0.0], [1.5, 1.0], [-0.5, 0.5], [0.0, -0.5]])


def test_the_closest_point_plane_cuts_a_clique_point_and_containment_keeps_it():
    scene = scene_from_dict(SCENE)
    A, b = inflate_region(scene, np.zeros(2), np.eye(2))
    assert not np.all(b + 1e-9 >= CLIQUE @ A.T, axis=1).all()  # x <= 1 cuts (1.5, 1)
    A, b = inflate_region(scene, np.zeros(2), np.eye(2), inside=CLIQUE)
    assert np.all(b + 1e-9 >= CLIQUE @ A.T)
    # the obstacle is still on the far side of one plane (all four of its corners)
    corners = np.array([[1, -0.2], [2, -0.2], [1, 0.2], [2, 0.2]])
    assert np.any(np.all(corners @ A.T >= b - 1e-9, axis=0))
    # the plane touches the obstacle and is the separating plane farthest from the
    # centre (the metric is Euclidean here): brute force over the normal's angle
    assert min(corners @ A[0]) == pytest.approx(b[0])
    t = np.linspace(0, 2 * np.pi, 200001)
    normals = np.stack([np.cos(t), np.sin(t)], axis=1)
    offsets = (normals @ corners.T).min(axis=1)
    feasible = (normals @ CLIQUE.T).max(axis=1) <= offsets
    best = offsets[feasible].max()  # on a grid of 3e-5 rad: within 1e-4 of the optimum
    assert best - 1e-9 <= b[0] <= best + 1e-4
    assert b[0] < 1.0  # closer than the closest-point plane x <= 1


def test_every_iris_iterate_keeps_the_clique():
    scene = scene_from_dict(SCENE)
    A, b = iris(scene, np.zeros(2), np.eye(2), iterations=3, inside=CLIQUE)
    assert np.all(b + 1e-9 >= CLIQUE @ A.T)


def test_inflator_option_keeps_the_clique_and_stays_free():
    checker = PolytopeChecker(scene_from_dict(SCENE))
    ell = Ellipsoid(center=np.zeros(2), matrix=np.eye(2), clique=np.arange(4))
    regions = {}
    for on in (False, True):
        ctx = FakeContext(checker)
        (regions[on],) = IrisInflator(IrisParams(containment=on)).inflate(ctx, [ell], CLIQUE, [])
        assert not ctx.warnings
        assert_region_free(regions[on], checker.padded_scene)
    assert regions[True].contains(CLIQUE, tol=1e-9).all()
    assert not regions[False].contains(CLIQUE, tol=1e-9).all()


def test_a_hull_around_an_obstacle_is_a_warning_naming_the_lost_points():
    # four mutually visible points around a small box: no plane keeps all of them
    scene = {
        "domain": {"lower": [-5, -5], "upper": [5, 5]},
        "obstacles": [{"lower": [-0.1, -0.1], "upper": [0.1, 0.1]}],
    }
    checker = PolytopeChecker(scene_from_dict(scene))
    pts = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0], [0.5, -0.8]])
    assert checker.check_points(pts).all()
    ell = Ellipsoid(center=np.array([0.5, -0.8]), matrix=np.eye(2), clique=np.arange(5))
    ctx = FakeContext(checker)
    (region,) = IrisInflator(IrisParams(containment=True)).inflate(ctx, [ell], pts, [])
    assert_region_free(region, checker.padded_scene)
    assert len(ctx.warnings) == 1
    stage, text = ctx.warnings[0]
    lost = int((~region.contains(pts, tol=1e-9)).sum())
    assert stage == "inflator" and lost > 0
    assert f"1 of 1 regions lost {lost} clique points" in text and "convex hulls meet an obstacle" in text


@pytest.mark.parametrize("name", ["iris-zo", "iris-np2"])
def test_drake_sampled_inflators_keep_the_clique(name):
    pytest.importorskip("pydrake")
    from tests.test_drake_inflators import FLIPPER, PIPELINE
    from vcc_drake.checker import DrakeChecker
    from vcc_drake.inflators import IrisNp2Inflator, IrisNp2Params, IrisZoInflator, IrisZoParams
    from vcc_pipeline.config import load_pipeline
    from vcc_pipeline.context import RunContext

    cls, params = {"iris-zo": (IrisZoInflator, IrisZoParams), "iris-np2": (IrisNp2Inflator, IrisNp2Params)}[
        name
    ]
    checker = DrakeChecker(FLIPPER, num_threads=2)
    ctx = RunContext(config=load_pipeline(PIPELINE, ["visibility.num_threads=2"]), checker=checker)
    rng = np.random.default_rng(3)
    for _ in range(40):  # a free cloud of mutually visible points that the plain region cuts
        pts, c = _visible_cloud(checker, rng)
        ell = Ellipsoid(center=c, matrix=np.eye(3) * 100.0, clique=np.arange(len(pts)))
        plain = cls(params(num_workers=1, num_threads=2)).inflate(ctx, [ell], pts, [])
        if plain and not plain[0].contains(pts, tol=1e-6).all():
            break
    else:
        pytest.fail("no clique found that the region without containment cuts")
    (region,) = cls(params(num_workers=1, num_threads=2, containment=True)).inflate(ctx, [ell], pts, [])
    assert region.contains(pts, tol=1e-6).all()
    assert region.contains(c, tol=1e-6).all()


def _visible_cloud(checker, rng, count=12, scale=0.5):
    """``count`` free, pairwise visible configurations and their mean (inside their hull)."""
    while True:
        q = rng.uniform(checker.lower, checker.upper)
        pts = np.clip(q + rng.normal(scale=scale, size=(count, 3)), checker.lower, checker.upper)
        if not checker.check_points(pts).all():
            continue
        i, j = np.triu_indices(count, 1)
        if checker.check_segments(pts[i], pts[j]).all():
            return pts, pts.mean(axis=0)


def test_iris_np_keeps_the_clique_by_plane_repair():
    pytest.importorskip("pydrake")
    from tests.test_drake_inflators import FLIPPER, PIPELINE
    from vcc_drake.checker import DrakeChecker
    from vcc_drake.inflators import IrisNpInflator, IrisNpParams
    from vcc_pipeline.config import load_pipeline
    from vcc_pipeline.context import RunContext
    from vcc_pipeline.polytope import uniform_samples

    checker = DrakeChecker(FLIPPER, num_threads=2)
    ctx = RunContext(config=load_pipeline(PIPELINE, ["visibility.num_threads=2"]), checker=checker)
    rng = np.random.default_rng(3)
    for _ in range(40):  # a free cloud of mutually visible points that the plain region cuts
        pts, c = _visible_cloud(checker, rng)
        ell = Ellipsoid(center=c, matrix=np.eye(3) * 100.0, clique=np.arange(len(pts)))
        plain = IrisNpInflator(IrisNpParams(num_workers=1)).inflate(ctx, [ell], pts, [])
        if plain and not plain[0].contains(pts, tol=1e-6).all():
            break
    else:
        pytest.fail("no clique found that the region without containment cuts")
    (region,) = IrisNpInflator(IrisNpParams(num_workers=1, containment=True)).inflate(ctx, [ell], pts, [])
    assert region.contains(pts).all() and region.contains(c).all()
    assert not [w for w in ctx.warnings if "containment" in w.message]
    # re-certified: fresh samples of the region are free for Drake (a rare miss allowed)
    fresh = uniform_samples(region.A, region.b, 2000, np.random.default_rng(9))
    assert (~checker.check_points(fresh)).mean() <= 0.002


@dataclass(frozen=True)
class _Unoffering:
    UNOFFERED: ClassVar[dict[str, str]] = {"containment": "not offered here; use X"}
    steps: int = param(1, "steps", ge=1)


def test_iris_np_containment_validates_and_the_unoffered_mechanism_still_names_the_reason(tmp_path):
    import subprocess
    import sys

    from vcc_pipeline.errors import ConfigError
    from vcc_pipeline.params import parse_params

    out = subprocess.run(
        [sys.executable, "-m", "vcc_pipeline.cli", "validate", "pipelines/flipper3.toml"]
        + ["--set", "inflator.containment=true"],
        capture_output=True,
        text=True,
        cwd=Path(__file__).resolve().parents[1],
    )
    assert out.returncode == 0, out.stderr

    with pytest.raises(ConfigError) as err:
        parse_params(_Unoffering, {"containment": True}, file="p.toml", section="inflator", base_dir=tmp_path)
    text = str(err.value)
    assert "p.toml" in text and "inflator.containment" in text and "not offered here; use X" in text
    assert "steps" in text
