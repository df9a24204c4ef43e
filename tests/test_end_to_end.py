"""Algorithm 1 end to end on small polytope scenes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from vcc_pipeline.cli import main
from vcc_pipeline.config import load_pipeline
from vcc_pipeline.results import load_regions_yaml
from vcc_pipeline.runner import Run
from vcc_pipeline.scenes import load_checker

from .conftest import write


def _run(path, tmp_path, *extra, name="out"):
    out = tmp_path / name
    assert main(["run", str(path), "--out", str(out), *extra]) == 0
    return out, json.loads((out / "summary.json").read_text())


def test_tiny2d_reaches_alpha_with_free_regions(tiny2d, tmp_path):
    out, summary = _run(tiny2d, tmp_path)
    assert summary["terminated_by"] == "coverage"
    assert summary["coverage"] >= summary["coverage_threshold"] == 0.85
    assert summary["num_regions"] >= 2
    for key in [
        "num_regions",
        "coverage",
        "coverage_lower_bound",
        "coverage_threshold",
        "iterations",
        "terminated_by",
        "wall_time_s",
        "stage_time_s",
        "seed",
        "dimension",
        "pipeline",
    ]:
        assert key in summary
    assert set(summary["stage_time_s"]) == {
        "sampler",
        "visibility",
        "clique_cover",
        "ellipsoid",
        "inflator",
        "coverage",
    }
    assert summary["dimension"] == 2
    assert summary["pipeline"]["clique_cover"]["min_clique_size"] == 4

    regions = list(load_regions_yaml(out / "regions.yaml").values())
    assert len(regions) == summary["num_regions"]
    checker = load_checker(load_pipeline(tiny2d))
    rng = np.random.default_rng(0)
    for r in regions:
        pts = _points_in(r, rng, 400)
        assert len(pts) > 0
        assert checker.check_points(pts).all(), "a region contains colliding configurations"


def _points_in(region, rng, count):
    """Uniform points in a region by rejection from its bounding box (2-D tests)."""
    from scipy.optimize import linprog

    n = region.dimension
    lo, hi = np.empty(n), np.empty(n)
    for i in range(n):
        c = np.zeros(n)
        c[i] = 1
        lo[i] = linprog(c, A_ub=region.A, b_ub=region.b, bounds=(None, None)).fun
        hi[i] = -linprog(-c, A_ub=region.A, b_ub=region.b, bounds=(None, None)).fun
    pts = rng.uniform(lo, hi, size=(count * 20, n))
    return pts[region.contains(pts)][:count]


def test_same_seed_same_regions(tiny2d, tmp_path):
    a, _ = _run(tiny2d, tmp_path, name="a")
    b, _ = _run(tiny2d, tmp_path, name="b")
    assert (a / "regions.yaml").read_text() == (b / "regions.yaml").read_text()
    c, _ = _run(tiny2d, tmp_path, "--seed", "4", name="c")
    assert (a / "regions.yaml").read_text() != (c / "regions.yaml").read_text()


def test_regions_load_in_drake(tiny2d, tmp_path):
    opt = pytest.importorskip("pydrake.geometry.optimization")
    out, summary = _run(tiny2d, tmp_path)
    loaded = opt.LoadIrisRegionsYamlFile(str(out / "regions.yaml"))
    ours = load_regions_yaml(out / "regions.yaml")
    assert len(loaded) == summary["num_regions"] == len(ours)
    for name, region in ours.items():
        np.testing.assert_array_equal(loaded[name].A(), region.A)
        np.testing.assert_array_equal(loaded[name].b(), region.b)


def test_iteration_limit(tiny2d, tmp_path):
    _, summary = _run(
        tiny2d, tmp_path, "--set", "pipeline.max_iterations=1", "--set", "pipeline.coverage_threshold=1.0"
    )
    assert summary["terminated_by"] == "iteration_limit"
    assert summary["iterations"] == 1


def test_time_limit(tiny2d, tmp_path):
    _, summary = _run(
        tiny2d, tmp_path, "--set", "pipeline.time_limit_s=0.001", "--set", "pipeline.coverage_threshold=1.0"
    )
    assert summary["terminated_by"] == "time_limit"
    assert summary["iterations"] <= 1


def test_user_scene_in_3d_and_4d(tmp_path):
    """A user's own scene runs by changing only [scene] file."""
    scene3 = write(
        tmp_path / "s3.toml",
        """
        [domain]
        lower = [0.0, 0.0, 0.0]
        upper = [2.0, 2.0, 2.0]
        [[obstacles]]
        lower = [0.5, 0.5, 0.0]
        upper = [1.5, 1.5, 1.0]
        """,
    )
    scene4 = write(
        tmp_path / "s4.toml",
        """
        [domain]
        lower = [0.0, 0.0, 0.0, 0.0]
        upper = [1.0, 1.0, 1.0, 1.0]
        [[obstacles]]
        lower = [0.4, 0.4, 0.4, 0.4]
        upper = [0.6, 0.6, 0.6, 0.6]
        """,
    )
    from pathlib import Path

    village = Path(__file__).resolve().parents[1] / "pipelines" / "village.toml"
    for scene, n in [(scene3, 3), (scene4, 4)]:
        cfg = load_pipeline(
            village,
            [
                f"scene.file={scene}",
                "pipeline.coverage_threshold=0.6",
                "sampler.num_samples=200",
                "coverage.num_samples=1000",
            ],
        )
        result = Run(cfg).execute()
        assert result.terminated_by == "coverage", result
        assert result.coverage.fraction >= 0.6
        assert all(r.dimension == n for r in result.regions)


def test_last_iteration_trimmed_to_the_regions_alpha_needs(tiny2d, tmp_path):
    """With ``trim_last_iteration`` (the default) the run keeps the shortest prefix of
    its last iteration's regions that reaches alpha: one region fewer falls short. Off,
    the last iteration keeps every region, and everything before it is the same."""
    from vcc_pipeline.context import RunContext

    def run(trim):
        cfg = load_pipeline(
            tiny2d,
            [
                f"pipeline.trim_last_iteration={str(trim).lower()}",
                "pipeline.prune=none",  # trimming alone (pruning, the default, would cut further)
                "sampler.num_samples=200",
                "clique_cover.min_clique_size=3",
            ],
        )
        return Run(cfg).execute()

    full, trimmed = run(False), run(True)
    assert full.terminated_by == trimmed.terminated_by == "coverage"
    last_full, last = full.records[-1], trimmed.records[-1]
    assert last_full.num_trimmed_regions == 0
    assert last.num_trimmed_regions == last_full.num_new_regions - last.num_new_regions > 0
    kept = len(trimmed.regions)
    assert kept == len(full.regions) - last.num_trimmed_regions == last.num_regions
    # the same regions up to the cut (same seed, same stages)
    for a, b in zip(trimmed.regions, full.regions):
        np.testing.assert_array_equal(a.A, b.A)
    assert trimmed.coverage.satisfied
    assert trimmed.coverage.fraction <= full.coverage.fraction
    # minimal: the prefix one region shorter misses alpha on the run's own samples
    cfg = load_pipeline(tiny2d, ["sampler.num_samples=200", "clique_cover.min_clique_size=3"])
    ctx = RunContext(config=cfg, checker=load_checker(cfg), run_id="check")
    coverage = cfg.stages["coverage"].instantiate()
    assert coverage.estimate(ctx, trimmed.regions).satisfied
    assert not coverage.estimate(ctx, trimmed.regions[:-1]).satisfied


def test_padding_only_in_the_checks_when_obstacles_are_not_padded(tiny2d, tmp_path):
    """``visibility.padding`` with ``inflator.padded_obstacles = false`` (the VCC authors'
    Village setting): regions are free for the scene's own obstacles but reach into the
    padding; with the default they keep clear of it."""
    from vcc_polytope.checker import PolytopeChecker

    def regions(padded):
        cfg = load_pipeline(
            tiny2d, ["visibility.padding=0.1", f"inflator.padded_obstacles={str(padded).lower()}"]
        )
        return cfg, Run(cfg).execute().regions

    cfg, safe = regions(True)
    _, loose = regions(False)
    padded_checker = load_checker(cfg)
    bare = PolytopeChecker(padded_checker.scene, padding=0.0)
    rng = np.random.default_rng(1)
    safe_pts = np.vstack([_points_in(r, rng, 300) for r in safe])
    loose_pts = np.vstack([_points_in(r, rng, 300) for r in loose])
    assert padded_checker.check_points(safe_pts).all()
    assert bare.check_points(loose_pts).all()
    assert not padded_checker.check_points(loose_pts).all()  # some points in the padding
