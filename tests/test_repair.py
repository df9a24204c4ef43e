"""Region repair (vcc_pipeline.repair): sampled collisions cut off, clique points kept,
the runner's step after each inflation, its keys and its report."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.test_oracle_zo import _collision_fraction, load_scene_2d
from vcc_pipeline import repair
from vcc_pipeline.config import load_pipeline
from vcc_pipeline.context import RunContext
from vcc_pipeline.errors import ConfigError
from vcc_pipeline.geometry import Ellipsoid, Region
from vcc_pipeline.polytope import uniform_samples
from vcc_pipeline.repair import relax_to_contain, repair_polytope, repair_regions, tangent_plane
from vcc_polytope.checker import PolytopeChecker

BOX_A = np.vstack([np.eye(2), -np.eye(2)])
BOX_B = np.array([4.0, 4.0, 0.0, 0.0])  # the whole domain of SCENE_2D: both obstacles inside
CENTRE = np.array([0.5, 0.5])


def _scene():
    scene = load_scene_2d()
    return scene, PolytopeChecker(scene)


def test_repair_cuts_off_the_obstacles_of_a_region_that_holds_them():
    scene, checker = _scene()
    assert _collision_fraction(Region(BOX_A, BOX_B), scene) == pytest.approx(1.5 / 16)
    A, b, info = repair_polytope(
        checker.check_points,
        BOX_A,
        BOX_B,
        CENTRE,
        np.eye(2),
        np.random.default_rng(0),
        samples=2000,
        rounds=20,
    )
    assert info["checks"][0] > 100 and info["final_collisions"] == 0
    assert info["repairs"] == len(info["checks"]) - 1 and info["planes"] == A.shape[0] - 4
    assert _collision_fraction(Region(A, b), scene) < 1e-3  # exact areas, not samples
    assert np.all(b > A @ CENTRE)


def test_repair_keeps_the_points_it_is_told_to_keep():
    scene, checker = _scene()
    # a free strip under the lower obstacle, which the plain tangent planes cut into
    keep = np.array([[0.5, 0.5], [3.5, 0.5], [3.5, 0.95], [0.5, 0.95]])
    assert checker.check_points(keep).all()
    kept = {}
    for k in (None, keep):
        A, b, info = repair_polytope(
            checker.check_points,
            BOX_A,
            BOX_B,
            CENTRE,
            np.eye(2),
            np.random.default_rng(1),
            samples=2000,
            rounds=20,
            keep=k,
            margin=0.05,
        )
        assert info["final_collisions"] == 0 and info["unseparated"] == 0
        assert _collision_fraction(Region(A, b), scene) < 1e-3
        kept[k is None] = np.all(keep @ A.T <= b + 1e-9, axis=1)
    assert kept[False].all() and not kept[True].all()


def test_the_tangent_plane_its_margin_and_the_points_kept():
    c, E = np.zeros(2), np.diag([4.0, 1.0])
    xs = np.array([1.0, 1.0])
    a, bb = tangent_plane(xs, c, E, None, 0.1)
    np.testing.assert_allclose(a, [4, 1] / np.sqrt(17))
    assert bb == pytest.approx(a @ xs - 0.1)
    # a point just inside the tangent plane limits the margin
    near = xs - 0.05 * a
    a2, bb2 = tangent_plane(xs, c, E, near[None, :], 0.1)
    np.testing.assert_allclose(a2, a)
    assert bb2 == pytest.approx(a @ near)
    # a point beyond it: the plane through xs that keeps it (and the centre) instead
    beyond = np.array([2.0, -0.5])
    assert beyond @ a > a @ xs
    a3, bb3 = tangent_plane(xs, c, E, beyond[None, :], 0.0)
    assert a3 @ beyond <= bb3 + 1e-9 and a3 @ c < bb3 and bb3 == pytest.approx(a3 @ xs)
    # a margin larger than the distance to the centre leaves the plane through xs
    assert tangent_plane(xs, c, E, None, 10.0)[1] == pytest.approx(a @ xs)


def _sliver(x):
    """Collides in the strip x > 0.97 along the facet x <= 1 of the unit square."""
    return np.atleast_2d(x)[:, 0] <= 0.97


UNIT_A, UNIT_B = np.vstack([np.eye(2), -np.eye(2)]), np.array([1.0, 1.0, 0.0, 0.0])


def test_the_facet_nearest_a_colliding_point_moves_through_the_boundary_point():
    c = np.array([0.5, 0.5])
    i, a, bb = repair.moved_facet(
        UNIT_A, UNIT_B, np.array([0.97, 0.9]), np.array([0.99, 0.91]), c, None, 0.01
    )
    assert i == 0 and bb == pytest.approx(0.96)
    # not past a point to keep: the facet stops at it, and where that leaves x* inside, none
    keep = np.array([[0.965, 0.5]])
    assert (
        repair.moved_facet(UNIT_A, UNIT_B, np.array([0.97, 0.9]), np.array([0.99, 0.91]), c, keep, 0.01)[2]
        == 0.965
    )
    keep = np.array([[0.98, 0.5]])
    assert (
        repair.moved_facet(UNIT_A, UNIT_B, np.array([0.97, 0.9]), np.array([0.99, 0.91]), c, keep, 0.01)
        is None
    )


def test_a_sliver_along_a_facet_is_cut_by_moving_the_facet():
    c = np.array([0.5, 0.5])
    A, b, info = repair_polytope(
        _sliver, UNIT_A, UNIT_B, c, np.eye(2), np.random.default_rng(0), samples=1000, rounds=5, margin=0.005
    )
    assert info["final_collisions"] == 0 and info["moved"] == 1 and info["planes"] == 0
    np.testing.assert_array_equal(A, UNIT_A)
    assert 0.96 <= b[0] <= 0.97 and np.array_equal(b[1:], UNIT_B[1:])
    # tangent planes alone (no free samples to price the cuts) add rows and cut more
    rng = np.random.default_rng(0)
    x = uniform_samples(UNIT_A, UNIT_B, 1000, rng, start=c)
    bad = x[~_sliver(x)]
    A2, b2 = repair.cut_off(_sliver, UNIT_A, UNIT_B, c, np.eye(2), bad, margin=0.005)
    assert A2.shape[0] > 4
    grid = np.stack(np.meshgrid(np.linspace(0, 1, 201), np.linspace(0, 1, 201)), -1).reshape(-1, 2)
    inside = lambda A_, b_: np.all(grid @ A_.T <= b_ + 1e-12, axis=1).mean()  # noqa: E731
    assert inside(A, b) > inside(A2, b2)


def test_relax_moves_only_the_planes_that_cut_a_point_and_just_enough():
    pts = np.array([[1.5, 0.2], [0.2, 0.2]])
    b, moved = relax_to_contain(BOX_A, np.array([1.0, 1.0, 0.0, 0.0]), pts)
    assert moved == 1
    np.testing.assert_array_equal(b, [1.5, 1.0, 0.0, 0.0])
    assert Region(BOX_A, b).contains(pts).all()


def _ctx(tiny2d, *sets):
    config = load_pipeline(tiny2d, list(sets))
    _, checker = _scene()
    return RunContext(config=config, checker=checker)


def test_the_runner_step_is_off_on_polytope_scenes_unless_set(tiny2d):
    ctx = _ctx(tiny2d)
    assert repair.repair_samples(ctx) == 0
    regions = [Region(BOX_A, BOX_B, seed=CENTRE)]
    same, report = repair_regions(ctx, regions, [], None, containment=False)
    assert same is regions and report is None
    assert repair.repair_samples(_ctx(tiny2d, "pipeline.region_repair_samples=300")) == 300


def test_the_runner_step_repairs_and_is_deterministic(tiny2d):
    ell = Ellipsoid(center=CENTRE, matrix=np.eye(2))
    outs = []
    for _ in range(2):
        ctx = _ctx(tiny2d, "pipeline.region_repair_samples=500")
        (region,), report = repair_regions(
            ctx, [Region(BOX_A, BOX_B, seed=CENTRE)], [ell], None, containment=False
        )
        outs.append(region)
    np.testing.assert_array_equal(outs[0].A, outs[1].A)
    np.testing.assert_array_equal(outs[0].b, outs[1].b)
    assert report["checker"] == "polytope" and report["regions"] == 1 and report["regions_repaired"] == 1
    added, moved = outs[0].A.shape[0] - 4, int(np.count_nonzero(outs[0].b[:4] < BOX_B))
    assert report["planes_added"] == added and report["planes_moved"] == moved and added + moved > 0
    assert report["collisions_found"] > 0 and report["regions_left_colliding"] == 0 and not ctx.warnings
    assert report["samples_checked"] % 500 == 0 and report["samples_checked"] >= 1000
    assert _collision_fraction(outs[0], load_scene_2d()) < 2e-3


def test_a_region_left_colliding_is_a_warning_naming_it(tiny2d):
    ctx = _ctx(tiny2d, "pipeline.region_repair_samples=500", "pipeline.region_repair_rounds=0")
    (region,), report = repair_regions(
        ctx, [Region(BOX_A, BOX_B, seed=CENTRE)], [], None, containment=False, first_index=3
    )
    assert report["regions_left_colliding"] == 1 and report["planes_added"] == 0
    (w,) = ctx.warnings
    assert w.stage == "inflator" and "region repair: region 3 (seed [0.5, 0.5])" in w.message
    assert "of 500 fresh samples" in w.message and "still in collision after 0 repairs" in w.message


def test_containment_keeps_the_clique_of_the_ellipsoid_at_the_seed(tiny2d):
    ctx = _ctx(tiny2d, "pipeline.region_repair_samples=1000", "pipeline.region_repair_rounds=10")
    points = np.array([[9.0, 9.0], [0.5, 2.0], [2.0, 0.5], [0.8, 1.2], [0.5, 0.5]])
    ell = Ellipsoid(center=CENTRE, matrix=np.eye(2), clique=np.array([1, 2, 3, 4]))
    other = Ellipsoid(center=np.array([3.9, 0.1]), matrix=np.eye(2), clique=np.array([0]))
    (region,), _ = repair_regions(
        ctx, [Region(BOX_A, BOX_B, seed=CENTRE)], [other, ell], points, containment=True
    )
    assert region.contains(points[1:], tol=1e-9).all()
    (plain,), _ = repair_regions(
        ctx, [Region(BOX_A, BOX_B, seed=CENTRE)], [other, ell], points, containment=False
    )
    assert not plain.contains(points[1:], tol=1e-9).all()


def _sloppy_run(tiny2d, out, *sets):
    from vcc_pipeline.cli import main

    args = ["run", str(tiny2d), "--out", str(out), "--set", "inflator.backend=oracle-zo"]
    for s in (
        "inflator.epsilon=0.3",
        "inflator.remove_all_collisions=false",
        "inflator.max_iterations=1",
        "pipeline.max_iterations=1",
        "pipeline.prune=none",
        *sets,
    ):
        args += ["--set", s]
    assert main(args) == 0
    return json.loads((out / "summary.json").read_text())


def test_a_run_with_the_repair_has_regions_free_of_what_the_inflator_left(tiny2d):
    from vcc_pipeline.results import load_regions_yaml

    scene = load_scene_2d()
    fractions, summaries = {}, {}
    for samples in (0, 2000):
        out = tiny2d.parent / f"out{samples}"
        summaries[samples] = _sloppy_run(tiny2d, out, f"pipeline.region_repair_samples={samples}")
        regions = load_regions_yaml(out / "regions.yaml").values()
        fractions[samples] = [_collision_fraction(r, scene) for r in regions]
    assert max(fractions[0]) > 0.01  # one round of particles at epsilon 0.3 leaves collisions
    assert max(fractions[2000]) < 2e-3, fractions[2000]
    assert summaries[0]["region_repair"] is None
    assert summaries[0]["iteration_records"][0]["region_repair"] is None
    total = summaries[2000]["region_repair"]
    assert total["collisions_found"] > 0 and total["planes_added"] > 0 and total["time_s"] > 0
    assert total == {
        **summaries[2000]["iteration_records"][0]["region_repair"],
        "time_s": total["time_s"],
    }


def test_bad_repair_keys_name_the_file_the_key_and_the_bound(tiny2d):
    with pytest.raises(ConfigError) as err:
        load_pipeline(tiny2d, ["pipeline.region_repair_samples=-1"])
    text = str(err.value)
    assert "pipeline.toml" in text and "pipeline.region_repair_samples" in text and "0 <= value" in text


def test_oracle_zo_uses_the_core_repair():
    from vcc_oracle import zo

    assert zo.cut_off is repair.cut_off and zo.repair_polytope is repair.repair_polytope
    assert not hasattr(zo, "_plane") and not hasattr(zo, "_separating_plane")


def test_robot_scenes_repair_by_default():
    from pathlib import Path
    from types import SimpleNamespace

    from vcc_pipeline.scenes import load_scene_object

    root = Path(__file__).resolve().parents[1]
    config = load_pipeline(root / "pipelines" / "flipper3.toml")
    ctx = SimpleNamespace(config=config, scene=load_scene_object(config))
    assert repair.repair_samples(ctx) == repair.DEFAULT_REPAIR_SAMPLES
    off = load_pipeline(root / "pipelines" / "flipper3.toml", ["pipeline.region_repair_samples=0"])
    assert repair.repair_samples(SimpleNamespace(config=off, scene=ctx.scene)) == 0


def test_the_repair_only_shrinks_a_shipped_robot_pipelines_regions():
    pytest.importorskip("pydrake")
    from tests.test_regions_unchanged import OVERRIDES, ROOT, references
    from vcc_pipeline.results import load_regions_yaml
    from vcc_pipeline.runner import Run

    before = list(load_regions_yaml(references("flipper3")[0]).values())
    sets = [s for s in OVERRIDES["flipper3"] if not s.startswith("pipeline.region_repair")]
    result = Run(load_pipeline(ROOT / "pipelines" / "flipper3.toml", sets)).execute()
    assert len(result.regions) == len(before)
    added = moved = 0
    for a, b in zip(result.regions, before):
        m = b.A.shape[0]
        np.testing.assert_allclose(a.A[:m], b.A, rtol=1e-7, atol=1e-9)
        assert np.all(a.b[:m] <= b.b + 1e-9 * (1 + np.abs(b.b)))  # facets only move inward
        added += a.A.shape[0] - m
        moved += int(np.count_nonzero(a.b[:m] < b.b - 1e-9 * (1 + np.abs(b.b))))
    report = result.analysis["region_repair"]
    assert report["checker"] == "drake" and report["planes_added"] == added
    assert report["planes_moved"] == moved and added + moved > 0


def test_a_failing_repair_is_a_warning_and_keeps_the_regions(tiny2d, monkeypatch):
    from vcc_pipeline.runner import Run

    one = ["pipeline.max_iterations=1"]
    base = Run(load_pipeline(tiny2d, [*one, "pipeline.region_repair_samples=0"])).execute()

    def failing(*args, **kwargs):
        raise RuntimeError("checker down")

    monkeypatch.setattr(repair, "repair_polytope", failing)
    result = Run(load_pipeline(tiny2d, [*one, "pipeline.region_repair_samples=100"])).execute()
    assert result.error is None and result.records[0].region_repair is None
    assert [w.message for w in result.warnings if "region repair" in w.message] == [
        "region repair failed: RuntimeError: checker down; regions kept as grown"
    ]
    assert len(result.regions) == len(base.regions)
    for a, b in zip(result.regions, base.regions):
        np.testing.assert_array_equal(a.A, b.A)
        np.testing.assert_array_equal(a.b, b.b)
