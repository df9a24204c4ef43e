"""``spheres`` in every stage: coverage on the exact geometry, the free space it gives up,
Drake's inflators on a ``drake`` view, the run's final check on the real geometry."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from vcc_pipeline import Backend, ConfigError, scenes
from vcc_pipeline.config import load_pipeline
from vcc_pipeline.context import RunContext

pytest.importorskip("numba")
pytest.importorskip("pydrake")

# One xdist worker runs every test that compiles the sphere kernels (pyproject.toml, addopts).
pytestmark = pytest.mark.xdist_group("spheres")

ROOT = Path(__file__).resolve().parents[1]
FLIPPER = ROOT / "pipelines" / "flipper3.toml"


def _spheres(tmp_path, *extra: str) -> list[str]:
    return [
        "visibility.backend=spheres",
        "visibility.protrusion=0.02",
        f"visibility.cache_dir={tmp_path / 'cache'}",
        *extra,
    ]


def _context(config) -> RunContext:
    loaded = scenes.load(config)
    return RunContext(config=config, checker=loaded.checker, scene=loaded.scene)


def test_only_the_conservative_backend_names_an_exact_counterpart(registry):
    exact = {rb.spec.name: rb.spec.exact_view for rb in registry.by_stage("visibility")}
    assert exact["spheres"] == "drake"
    assert {exact[name] for name in ("drake", "pybullet", "fcl", "polytope")} == {None}
    with pytest.raises(ValueError, match="exact_view"):
        Backend(stage="inflator", name="x", factory=object, exact_view="drake")


def test_coverage_samples_are_drawn_and_labelled_with_the_exact_geometry(tmp_path):
    from vcc_sampling.coverage import MonteCarloCoverage, MonteCarloCoverageParams

    config = load_pipeline(FLIPPER, _spheres(tmp_path, "coverage.num_samples=400"))
    ctx = _context(config)
    assert ctx.exact_view_name == "drake" and ctx.exact_checker() is ctx.view("drake")
    exact = MonteCarloCoverage(MonteCarloCoverageParams(num_samples=400))
    q = exact.samples(ctx)
    assert q.shape == (400, 3) and ctx.view("drake").check_points(q).all()
    lost = ~ctx.checker.check_points(q)
    assert lost.any()  # flipper3 loses ~2 % to the spheres: some samples spheres calls colliding
    loss = exact.free_space_loss(ctx)
    assert loss["fraction"] == pytest.approx(lost.mean())
    assert loss["interval"][0] <= loss["fraction"] <= loss["interval"][1]
    assert (loss["exact_checker"], loss["run_checker"], loss["num_samples"]) == ("drake", "spheres", 400)
    own = MonteCarloCoverage(MonteCarloCoverageParams(num_samples=400, checker="run"))
    assert ctx.checker.check_points(own.samples(ctx)).all() and own.free_space_loss(ctx) is None


def test_an_exact_checker_is_its_own_exact_view(tiny2d):
    from vcc_sampling.coverage import MonteCarloCoverage, MonteCarloCoverageParams

    ctx = _context(load_pipeline(tiny2d))
    assert ctx.exact_view_name is None and ctx.exact_checker() is ctx.checker
    backend = MonteCarloCoverage(MonteCarloCoverageParams(num_samples=50))
    assert backend.free_space_loss(ctx) is None


def test_a_missing_exact_library_is_an_input_error_naming_the_key(tmp_path, monkeypatch):
    from vcc_sampling.coverage import MonteCarloCoverage, MonteCarloCoverageParams

    config = load_pipeline(FLIPPER, _spheres(tmp_path))
    ctx = _context(config)
    spec = config.choice("visibility", "drake").registered.spec
    monkeypatch.setattr(type(spec), "missing_modules", lambda self: ["pydrake"])
    with pytest.raises(ConfigError) as err:
        MonteCarloCoverage(MonteCarloCoverageParams()).check_inputs(ctx)
    text = str(err.value)
    assert str(FLIPPER) in text and "coverage.checker = 'exact'" in text
    assert "vcc-pipeline[drake]" in text and "(allowed: exact, run)" in text
    MonteCarloCoverage(MonteCarloCoverageParams(checker="run")).check_inputs(ctx)  # no error


def test_drake_inflators_need_a_robot_scene_not_a_drake_checker(tmp_path, tiny2d):
    for vis in ("spheres", "fcl", "drake"):
        load_pipeline(FLIPPER, [f"visibility.backend={vis}", "inflator.backend=iris-zo"])
    with pytest.raises(ConfigError) as err:
        load_pipeline(tiny2d, ["inflator.backend=iris-np"])
    assert "inflator.backend = 'iris-np'" in str(err.value) and "RobotScene" in str(err.value)


def test_spheres_graph_with_iris_np_regions_on_the_exact_geometry(tmp_path):
    from vcc_pipeline import api

    sets = _spheres(
        tmp_path,
        "sampler.num_samples=80",
        "pipeline.max_iterations=1",
        "coverage.num_samples=300",
        "pipeline.fresh_coverage_samples=300",
        "inflator.num_workers=1",
    )
    result = api.load(FLIPPER, sets).run(out=tmp_path / "run")
    assert result.error is None and result.regions
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["backends"]["inflator"]["name"] == "iris-np"
    loss = summary["free_space_loss"]
    assert loss["run_checker"] == "spheres" and loss["exact_checker"] == "drake"
    assert 0 < loss["fraction"] < 0.1 and loss["num_samples"] == 300
    assert summary["final_check"]["checker"] == "drake"
    assert summary["final_check"]["regions_in_collision"] == 0
    # iris-np grew the regions on Drake's geometry: they reach into free space the
    # spheres give up, and Drake finds (almost) no collision in them
    from vcc_pipeline.verify import uniform_in_polytope

    ctx = _context(load_pipeline(FLIPPER, sets))
    rng = np.random.default_rng(0)
    q = np.vstack([uniform_in_polytope(r, 300, rng) for r in result.regions])
    assert (~ctx.checker.check_points(q)).mean() > 0.01
    assert (~ctx.view("drake").check_points(q)).mean() < 0.002


def test_an_exact_pipeline_reports_no_free_space_loss(tiny2d, tmp_path):
    from vcc_pipeline import api

    api.load(tiny2d, ["pipeline.max_iterations=1"]).run(out=tmp_path / "run")
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert "free_space_loss" in summary and summary["free_space_loss"] is None
    assert summary["final_check"]["checker"] == "polytope"
