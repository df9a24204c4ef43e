"""iris-np, iris-zo, iris-np2 on flipper3: regions contain their seed, their interior is
(nearly) collision-free, results are deterministic, failures are warnings."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pydrake")

from vcc_drake.checker import DrakeChecker  # noqa: E402
from vcc_drake.inflators import (  # noqa: E402
    IrisNp2Inflator,
    IrisNp2Params,
    IrisNpInflator,
    IrisNpParams,
    IrisZoInflator,
    IrisZoParams,
)
from vcc_pipeline import Ellipsoid  # noqa: E402
from vcc_pipeline.config import load_pipeline  # noqa: E402
from vcc_pipeline.context import RunContext  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FLIPPER = ROOT / "scenes" / "flipper3.urdf"
PIPELINE = ROOT / "pipelines" / "flipper3.toml"

INFLATORS = {
    "iris-np": (IrisNpInflator, IrisNpParams(num_workers=1), 0.97),
    "iris-zo": (IrisZoInflator, IrisZoParams(num_workers=1, num_threads=2), 0.9),
    "iris-np2": (IrisNp2Inflator, IrisNp2Params(num_workers=1, num_threads=2), 0.9),
}


@pytest.fixture(scope="module")
def ctx():
    cfg = load_pipeline(PIPELINE, ["visibility.num_threads=2"])
    return RunContext(config=cfg, checker=DrakeChecker(FLIPPER, num_threads=2))


def _ellipsoids(checker, count=2, seed=0):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(checker.lower, checker.upper, size=(200, 3))
    pts = pts[checker.check_points(pts)][:count]
    return [Ellipsoid(center=p, matrix=np.eye(3) * 100.0) for p in pts]


def _interior(region, lower, upper, rng, count=300):
    pts = rng.uniform(lower, upper, size=(count * 100, lower.shape[0]))
    return pts[region.contains(pts)][:count]


@pytest.mark.parametrize("name", sorted(INFLATORS))
def test_regions_contain_seed_and_are_free(ctx, name):
    cls, params, min_free = INFLATORS[name]
    ells = _ellipsoids(ctx.checker)
    regions = cls(params).inflate(ctx, ells, np.zeros((0, 3)), [])
    assert len(regions) == len(ells)
    rng = np.random.default_rng(5)
    for r, e in zip(regions, ells):
        assert r.contains(e.center, tol=1e-6).all()
        np.testing.assert_array_equal(r.seed, e.center)
        pts = _interior(r, ctx.checker.lower, ctx.checker.upper, rng)
        assert len(pts) > 20
        assert ctx.checker.check_points(pts).mean() >= min_free


def test_deterministic_for_a_seed(ctx):
    ells = _ellipsoids(ctx.checker, count=2, seed=3)
    inf = IrisZoInflator(IrisZoParams(num_workers=1, num_threads=2))
    a = inf.inflate(ctx, ells, np.zeros((0, 3)), [])
    b = inf.inflate(ctx, ells, np.zeros((0, 3)), [])
    for r, s in zip(a, b):
        np.testing.assert_array_equal(r.A, s.A)
        np.testing.assert_array_equal(r.b, s.b)


def test_seed_in_collision_is_a_warning(ctx):
    rng = np.random.default_rng(0)
    pts = rng.uniform(ctx.checker.lower, ctx.checker.upper, size=(200, 3))
    bad = pts[~ctx.checker.check_points(pts)][0]
    good = _ellipsoids(ctx.checker, count=1)[0]
    before = len(ctx.warnings)
    out = IrisNpInflator(IrisNpParams()).inflate(
        ctx, [Ellipsoid(center=bad, matrix=np.eye(3)), good], np.zeros((0, 3)), []
    )
    assert len(out) == 1
    assert len(ctx.warnings) == before + 1 and "clique 0" in ctx.warnings[-1].message


def test_worker_processes_match_in_process(ctx):
    ells = _ellipsoids(ctx.checker, count=2, seed=4)
    local = IrisNpInflator(IrisNpParams(num_workers=1)).inflate(ctx, ells, np.zeros((0, 3)), [])
    inf = IrisNpInflator(IrisNpParams(num_workers=2))
    try:
        pooled = inf.inflate(ctx, ells, np.zeros((0, 3)), [])
    finally:
        inf.close()
    assert len(local) == len(pooled) == 2
    for r, s in zip(local, pooled):
        np.testing.assert_allclose(r.A, s.A, atol=1e-9)
        np.testing.assert_allclose(r.b, s.b, atol=1e-9)


def test_iris_np_iterations_after_the_first_grow_a_region_seeded_by_a_large_ellipsoid(ctx):
    # A clique's enclosing ellipsoid is larger than the region's inscribed one, so a
    # single IrisNp call stopped after one iteration whatever iteration_limit said.
    ells = [
        Ellipsoid(center=e.center, matrix=np.eye(3) * 0.25) for e in _ellipsoids(ctx.checker, count=2, seed=1)
    ]
    one = IrisNpInflator(IrisNpParams(num_workers=1)).inflate(ctx, ells, np.zeros((0, 3)), [])
    three = IrisNpInflator(IrisNpParams(num_workers=1, iteration_limit=3)).inflate(
        ctx, ells, np.zeros((0, 3)), []
    )
    assert len(one) == len(three) == 2
    rng = np.random.default_rng(6)
    for r1, r3, e in zip(one, three, ells):
        v1 = _inscribed_volume(r1)
        v3 = _inscribed_volume(r3)
        assert v3 > 1.02 * v1
        assert r3.contains(e.center, tol=1e-6).all()
        pts = _interior(r3, ctx.checker.lower, ctx.checker.upper, rng)
        assert ctx.checker.check_points(pts).mean() >= 0.97


def _inscribed_volume(region) -> float:
    from pydrake.geometry.optimization import HPolyhedron

    return HPolyhedron(region.A, region.b).MaximumVolumeInscribedEllipsoid().CalcVolume()


def test_iris_np_keeps_the_first_region_when_a_later_iteration_cuts_the_seed_off(ctx, monkeypatch):
    import pydrake.geometry.optimization as opt

    ells = _ellipsoids(ctx.checker, count=1, seed=1)
    (first,) = IrisNpInflator(IrisNpParams(num_workers=1)).inflate(ctx, ells, np.zeros((0, 3)), [])
    real, calls = opt.IrisNp, []

    def iris_np(plant, context, options):
        calls.append(options.iteration_limit)
        if len(calls) == 2:
            raise RuntimeError("IrisInConfigurationSpace: ... the seed point exited the initial region ...")
        return real(plant, context, options)

    monkeypatch.setattr(opt, "IrisNp", iris_np)
    (kept,) = IrisNpInflator(IrisNpParams(num_workers=1, iteration_limit=3)).inflate(
        ctx, ells, np.zeros((0, 3)), []
    )
    assert calls == [1, 2]
    np.testing.assert_array_equal(kept.A, first.A)
    np.testing.assert_array_equal(kept.b, first.b)
