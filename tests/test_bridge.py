"""Bridging components (``pipeline.bridge = "segment"``, issue 17)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.test_iris import FakeContext, assert_region_free
from vcc_pipeline.bridge import bridge, bridge_segments, segment_ellipsoid
from vcc_pipeline.config import load_pipeline
from vcc_pipeline.connectivity import connectivity
from vcc_pipeline.geometry import Region
from vcc_pipeline.runner import Run
from vcc_polytope.checker import PolytopeChecker
from vcc_polytope.iris import IrisInflator, IrisParams
from vcc_polytope.scene import scene_from_dict

# Two rooms, x < 4.5 and x > 5.5, joined by a corridor 0.8 < y < 1.2 through a wall.
WALL = {
    "domain": {"lower": [0, 0], "upper": [10, 2]},
    "obstacles": [{"lower": [4.5, 0], "upper": [5.5, 0.8]}, {"lower": [4.5, 1.2], "upper": [5.5, 2]}],
}


def _box(lo, hi) -> Region:
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    return Region(np.vstack([np.eye(2), -np.eye(2)]), np.r_[hi, -lo], seed=(lo + hi) / 2)


def test_segment_ellipsoid_has_the_segment_as_its_axis():
    p, q = np.array([1.0, 1.0]), np.array([4.0, 5.0])
    e = segment_ellipsoid(p, q)
    np.testing.assert_allclose(e.center, [2.5, 3.0])
    assert e.contains(np.array([p, q]), tol=1e-9).all()
    assert not e.contains(np.array([p, q]) * 1.01 - 0.01 * e.center, tol=0).any()  # ends on the boundary
    side = e.center + 0.1 * 2.5 * np.array([-0.8, 0.6])  # thickness 0.1 of the half-length 2.5
    assert e.contains(side[None], tol=1e-9)[0] and not e.contains((side + [-0.01, 0.0075])[None])[0]
    np.testing.assert_array_equal(e.clique, [0, 1])


def test_a_bridge_through_the_corridor_joins_the_rooms():
    checker = PolytopeChecker(scene_from_dict(WALL))
    ctx = FakeContext(checker)
    regions = [_box([0, 0], [4.5, 2]), _box([5.5, 0], [10, 2])]
    rng = np.random.default_rng(0)
    samples = rng.uniform([0, 0], [10, 2], (4000, 2))
    samples = samples[checker.check_points(samples)]
    assert connectivity(regions, checker.lower, checker.upper).num_components == 2
    inflator = IrisInflator(IrisParams(containment=True))
    out, report = bridge(ctx, regions, samples, lambda e, p, r: inflator.inflate(ctx, e, p, r))
    assert report["components_before"] == 2 and report["components_after"] == 1
    assert len(out) == 3 and out[:2] == regions
    (entry,) = report["bridges"]
    assert entry["region"] == 2
    p, q = (np.array(x) for x in entry["segment"])
    assert p[0] < 4.5 < 5.5 < q[0] or q[0] < 4.5 < 5.5 < p[0]  # it crosses the wall
    assert out[2].contains(np.array([p, q]), tol=1e-9).all()  # containment: the whole segment
    assert_region_free(out[2], checker.padded_scene)
    assert connectivity(out, checker.lower, checker.upper).num_components == 1


def test_no_free_segment_is_reported():
    closed = {"domain": WALL["domain"], "obstacles": [{"lower": [4.5, 0], "upper": [5.5, 2]}]}
    checker = PolytopeChecker(scene_from_dict(closed))
    ctx = FakeContext(checker)
    regions = [_box([0, 0], [4.5, 2]), _box([5.5, 0], [10, 2])]
    assert bridge_segments(checker, np.array([[4, 1.0]]), np.array([[6, 1.0]])) == []
    inflator = IrisInflator(IrisParams(containment=True))
    out, report = bridge(ctx, regions, np.zeros((0, 2)), lambda e, p, r: inflator.inflate(ctx, e, p, r))
    assert out == regions and report["bridges"] == [] and report["components_after"] == 2
    assert report["failed"] == [{"component": 1, "why": "no free segment found or no bridge joined it"}]


def test_bridging_a_connected_run_changes_nothing(tiny2d):
    base = Run(load_pipeline(tiny2d)).execute()
    bridged = Run(load_pipeline(tiny2d, ["pipeline.bridge=segment"])).execute()
    assert base.analysis["connectivity"]["num_components"] == 1
    assert bridged.analysis["bridge"] == {
        "components_before": 1,
        "bridges": [],
        "failed": [],
        "components_after": 1,
    }
    assert len(bridged.regions) == len(base.regions)
    for a, b in zip(base.regions, bridged.regions):
        assert np.array_equal(a.A, b.A) and np.array_equal(a.b, b.b)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [2, 7])
def test_flipper3_seeds_with_two_components_become_one(seed, tmp_path):
    pytest.importorskip("pydrake")
    from tests.test_drake_inflators import PIPELINE

    config = load_pipeline(PIPELINE, [f"pipeline.seed={seed}", "pipeline.bridge=segment"])
    result = Run(config).execute()
    entry = result.analysis["bridge"]
    assert entry["components_before"] == 2 and entry["components_after"] == 1
    assert result.analysis["connectivity"]["num_components"] == 1
