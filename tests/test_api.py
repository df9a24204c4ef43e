"""The Python API (vcc_pipeline.api): load with overrides, run, verify, check paths."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from vcc_pipeline import ConfigError, api
from vcc_pipeline.cli import main
from vcc_pipeline.results import load_regions_yaml
from vcc_pipeline.runner import RunResult


def test_overrides_as_a_dict_or_as_set_strings(tiny2d):
    a = api.load(
        tiny2d,
        {
            "sampler.num_samples": 50,
            "clique_cover.min_clique_size": np.int64(3),
            "pipeline.trim_last_iteration": False,
        },
    )
    b = api.load(
        tiny2d,
        ["sampler.num_samples=50", "clique_cover.min_clique_size=3", "pipeline.trim_last_iteration=false"],
    )
    assert a.config.resolved() == b.config.resolved()
    assert a.config.stages["sampler"].params.num_samples == 50
    assert a.config.stages["clique_cover"].params.min_clique_size == 3
    assert a.config.pipeline.trim_last_iteration is False
    assert api.load(tiny2d, seed=7).config.seed == 7


def test_dict_values_keep_their_types(tiny2d, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "elsewhere" / "s.toml").write_text((tiny2d.parent / "scene.toml").read_text())
    p = api.load(
        tiny2d,
        {
            "scene.file": Path("elsewhere/s.toml"),
            "pipeline.name": 'a "quoted" name',
            "coverage.confidence": 0.9,
            "pipeline.time_limit_s": np.float64(5),
        },
    )
    assert p.config.scene_file == (tmp_path / "elsewhere" / "s.toml").resolve()  # as --set: cwd
    assert p.config.name == 'a "quoted" name'
    assert p.config.stages["coverage"].params.confidence == 0.9
    assert p.config.pipeline.time_limit_s == 5.0


def test_bad_override_is_one_error_naming_file_and_key(tiny2d):
    with pytest.raises(ConfigError) as err:
        api.load(tiny2d, {"sampler.num_sample": 10})
    text = str(err.value)
    assert text.startswith(f"{tiny2d}: sampler.num_sample: unknown key; did you mean 'num_samples'")
    with pytest.raises(ConfigError, match=r"sampler.num_samples = 'many': expected an integer"):
        api.load(tiny2d, {"sampler.num_samples": "many"})
    with pytest.raises(ConfigError, match=r"sampler.num_samples = .*object.*: expected an integer"):
        api.load(tiny2d, {"sampler.num_samples": object()})
    with pytest.raises(ConfigError, match=r"pipeline file not found"):
        api.load(tiny2d.parent / "missing.toml", {"sampler.num_samples": 3})


def test_scene_and_checker_are_loaded_once(tiny2d):
    p = api.load(tiny2d)
    assert p.checker is p.checker and p.scene is p.scene
    assert p.checker.dimension == 2
    assert repr(p).startswith("Pipeline('tiny2d', scene=")


def test_run_matches_vcc_run_and_writes_the_same_folder(tiny2d, tmp_path):
    p = api.load(tiny2d)
    result = p.run(out=tmp_path / "api")
    assert isinstance(result, RunResult) and result.terminated_by == "coverage"
    assert main(["run", str(tiny2d), "--out", str(tmp_path / "cli")]) == 0
    for name in ("regions.yaml", "checkpoint.json", "summary.json"):
        assert (tmp_path / "api" / name).is_file()
    assert (tmp_path / "api" / "regions.yaml").read_text() == (tmp_path / "cli" / "regions.yaml").read_text()
    summary = json.loads((tmp_path / "api" / "summary.json").read_text())
    assert summary["num_regions"] == len(result.regions)
    assert summary["final_check"] == result.final_check
    no_out = api.load(tiny2d).run()
    assert [r.A.tolist() for r in no_out.regions] == [r.A.tolist() for r in result.regions]


def test_load_regions_and_verify(tiny2d, tmp_path):
    p = api.load(tiny2d)
    result = p.run(out=tmp_path / "r")
    regions = api.load_regions(tmp_path / "r" / "regions.yaml")
    assert regions.keys() == load_regions_yaml(tmp_path / "r" / "regions.yaml").keys()
    assert len(regions) == len(result.regions)
    for got, want in zip(regions.values(), result.regions):
        np.testing.assert_allclose(got.A, want.A)
        np.testing.assert_allclose(got.b, want.b)
    small = dict(samples=2000, region_samples=200)
    from_list = p.verify(result.regions, **small)
    from_file = p.verify(tmp_path / "r" / "regions.yaml", **small)
    assert from_list == from_file
    assert from_list["num_regions"] == len(result.regions)
    assert from_list["coverage_samples"] == 2000
    lo, hi = from_list["coverage_ci"]
    assert lo <= from_list["coverage"] <= hi and from_list["coverage"] > 0.7
    assert [r["samples"] for r in from_list["regions"]] == [200] * len(result.regions)


def test_batch_checks_and_paths(tiny2d):
    """tiny2d's obstacle box is [1, 3] x [1, 1.5]."""
    p = api.load(tiny2d)
    q = np.array([[0.5, 0.5], [2.0, 1.2], [3.9, 3.9]])
    np.testing.assert_array_equal(p.check_points(q), [True, False, True])
    starts, ends = np.array([[0.5, 0.5], [0.5, 0.5]]), np.array([[3.5, 0.5], [2.0, 3.0]])
    np.testing.assert_array_equal(p.check_segments(starts, ends), [True, False])
    blocked = p.check_path([[0.5, 0.5], [3.5, 0.5], [2.0, 3.0], [0.5, 3.0]])
    assert not blocked.free and blocked.colliding.tolist() == [1]
    assert blocked.points.shape == (4, 2)
    assert p.check_path(np.array([[0.5, 0.5], [0.5, 3.5], [2.5, 2.5]])).free


class _Line:
    """A trajectory with Drake's interface: from a to b over [1, 3]."""

    def __init__(self, a, b):
        self.a, self.b = np.asarray(a, float), np.asarray(b, float)

    def start_time(self):
        return 1.0

    def end_time(self):
        return 3.0

    def value(self, t):
        return (self.a + (t - 1.0) / 2.0 * (self.b - self.a)).reshape(-1, 1)  # a column, as Drake


def test_trajectory_objects_are_sampled(tiny2d):
    p = api.load(tiny2d)
    through = p.check_path(_Line([2.0, 0.5], [2.0, 2.5]), samples=10)
    assert through.points.shape == (11, 2) and not through.free
    assert through.colliding.tolist() == [2, 3, 4, 5]  # samples at y = 0.5, 0.7, ..., 2.5
    assert p.check_path(_Line([0.5, 0.5], [0.5, 3.5])).free
    with pytest.raises(ValueError, match=r"shape \(N, 2\)"):
        p.check_path(np.zeros((3, 3)))


def test_api_is_public_and_documented():
    assert set(api.__all__) == {"Pipeline", "PathCheck", "load", "load_regions"}
    for name in ("load", "load_regions"):
        assert getattr(api, name).__doc__
    for name in (
        "run",
        "verify",
        "check_points",
        "check_segments",
        "check_path",
        "describe",
        "scene",
        "checker",
    ):
        assert getattr(api.Pipeline, name).__doc__, name
    assert os.path.basename(api.__file__) == "api.py"


def test_package_attribute_loads_the_api_lazily():
    import subprocess
    import sys

    code = (
        "import sys, vcc_pipeline; before = 'vcc_pipeline.api' in sys.modules; "
        "f = vcc_pipeline.api.load; print(before, f.__module__)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "vcc_pipeline.api"]
