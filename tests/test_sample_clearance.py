"""``pipeline.sample_clearance``: free samples must clear the geometry by a margin,
while the graph, the inflator and the repair see the scene as it is."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pydrake")

from vcc_drake.checker import DrakeChecker  # noqa: E402
from vcc_pipeline.checker import ClearanceFilter  # noqa: E402
from vcc_pipeline.cli import main  # noqa: E402
from vcc_pipeline.config import load_pipeline  # noqa: E402
from vcc_pipeline.context import RunContext  # noqa: E402
from vcc_pipeline.geometry import Region  # noqa: E402
from vcc_pipeline.sampling import draw_free_points  # noqa: E402
from vcc_pipeline.scenes import load  # noqa: E402
from vcc_pipeline.verify import VerifyOptions, coverage_sampler, verify_regions  # noqa: E402
from vcc_sampling import MonteCarloCoverage, MonteCarloCoverageParams  # noqa: E402
from vcc_urdf.options import RobotSceneOptions  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FLIPPER = ROOT / "scenes" / "flipper3.urdf"
PIPELINE = ROOT / "pipelines" / "flipper3.toml"
CLEARANCE = 0.05


def _context(*overrides: str) -> RunContext:
    config = load_pipeline(PIPELINE, ["visibility.num_threads=1", *overrides])
    loaded = load(config)
    return RunContext(config=config, checker=loaded.checker, scene=loaded.scene)


def test_samples_clear_the_scene_padded_by_the_clearance_and_the_run_checker_is_unchanged():
    ctx = _context(f"pipeline.sample_clearance={CLEARANCE}")
    sampler = ctx.sampling_checker(ctx.checker)
    assert isinstance(sampler, ClearanceFilter) and sampler.base is ctx.checker
    padded = DrakeChecker(FLIPPER, RobotSceneOptions(padding=CLEARANCE), num_threads=1)
    pts, _ = draw_free_points(sampler, np.random.default_rng(0), 400, 10**6)
    assert pts.shape == (400, 3) and padded.check_points(pts).all()
    # without the filter the same stream holds free points that are not clear
    plain, _ = draw_free_points(ctx.checker, np.random.default_rng(0), 400, 10**6)
    assert not padded.check_points(plain).all()
    coverage = MonteCarloCoverage(MonteCarloCoverageParams(num_samples=300)).samples(ctx)
    assert padded.check_points(coverage).all()


def test_zero_clearance_samples_with_the_checker_itself():
    ctx = _context()
    assert ctx.sampling_checker(ctx.checker) is ctx.checker
    assert coverage_sampler(ctx.config, ctx.checker, "drake") is ctx.checker


def test_verify_checks_regions_on_the_scene_as_it_is():
    ctx = _context(f"pipeline.sample_clearance={CLEARANCE}")
    padded = DrakeChecker(FLIPPER, RobotSceneOptions(padding=CLEARANCE), num_threads=1)
    plain, _ = draw_free_points(ctx.checker, np.random.default_rng(0), 400, 10**6)
    q = plain[~padded.check_points(plain)][0]  # free, not clear
    box = Region(np.vstack([np.eye(3), -np.eye(3)]), np.concatenate([q + 1e-4, 1e-4 - q]))
    assert ctx.checker.check_points(q + np.random.default_rng(1).uniform(-1e-4, 1e-4, (50, 3))).all()
    sampler = coverage_sampler(ctx.config, ctx.checker, "drake")
    report = verify_regions({"r": box}, sampler, VerifyOptions(300, 50), collision_checker=ctx.checker)
    assert report["coverage_samples"] == 300
    assert report["regions"][0]["collision_fraction"] == 0.0
    strict = verify_regions({"r": box}, sampler, VerifyOptions(300, 50), collision_checker=padded)
    assert strict["regions"][0]["collision_fraction"] > 0


def test_a_scene_without_padding_is_a_clear_error_before_any_work(tiny2d, capsys):
    assert main(["validate", str(tiny2d), "--set", "pipeline.sample_clearance=0.01"]) == 2
    err = capsys.readouterr().err
    assert str(tiny2d) in err and "pipeline.sample_clearance" in err and "padding" in err
