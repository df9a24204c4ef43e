"""Studies pass their values to pipelines as Python values, and validate each once."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

import vcc_pipeline.config
import vcc_pipeline.study.plan as plan
from vcc_pipeline import Backend, hookimpl, param
from vcc_pipeline.config import apply_overrides
from vcc_pipeline.errors import ConfigError
from vcc_pipeline.registry import load_registry
from vcc_pipeline.study import load_study, plan_runs

from .conftest import PIPELINE_2D, SCENE_2D, write


@dataclass(frozen=True)
class ProbeParams:
    weights: tuple[float, ...] = param((1.0,), "a list parameter")
    tag: str = param("", "a string parameter")
    num_samples: int = param(100, "K", ge=1)


class Probe:
    def __init__(self, params):
        self.params = params

    def sample(self, ctx, regions):
        return np.zeros((0, 2))


class ProbePlugin:
    @hookimpl
    def vcc_register_backends(self):
        return [Backend("sampler", "probe", Probe, ProbeParams)]


# 0.1 + 0.2 and 1e-300 need all 17 digits; the emoji is what a JSON-escaped string
# (the old route through --set text) turned into the literal text "\ud83d\ude00"
WEIGHTS = [[0.1 + 0.2, 1e-300], [2.5, -0.0, 1 / 3]]
TAG = 'a "quoted" \\ back\tslash, é and 😀'


def test_values_reach_the_resolved_config_exactly(tmp_path, monkeypatch):
    write(tmp_path / "scene.toml", SCENE_2D)
    write(tmp_path / "pipeline.toml", PIPELINE_2D)
    registry = load_registry(extra_plugins=[(ProbePlugin(), "test-probe")])

    def no_text(text):
        raise AssertionError(f"an override went through TOML text: {text!r}")

    calls = []

    def counting(data, **kw):
        calls.append(data)
        return validate(data, **kw)

    validate = plan.validate_pipeline
    monkeypatch.setattr(vcc_pipeline.config, "parse_override", no_text)
    monkeypatch.setattr(plan, "validate_pipeline", counting)
    study_file = write(
        tmp_path / "study.toml",
        """
        base = "pipeline.toml"
        seeds = [0, 5]
        [set]
        "sampler.backend" = "probe"
        "pipeline.coverage_threshold" = 0.30000000000000004
        [grid]
        "sampler.weights" = [[0.30000000000000004, 1e-300], [2.5, -0.0, 0.3333333333333333]]
    """,
    )
    with study_file.open("a", encoding="utf-8") as fh:  # TOML basic-string escapes
        fh.write(r'"sampler.tag" = ["a \"quoted\" \\ back\tslash, é and 😀"]' + "\n")
    study = load_study(study_file, registry=registry, check_scenes=False)

    assert len(study.variants) == 2
    assert len(calls) == 1 + len(study.variants)  # the base once, then each variant once
    for variant, weights in zip(study.variants, WEIGHTS):
        for seed in (0, 5):
            resolved = study.resolved[(variant.name, seed)]
            assert resolved["sampler"]["weights"] == weights
            assert [repr(w) for w in resolved["sampler"]["weights"]] == [repr(w) for w in weights]
            assert resolved["sampler"]["tag"] == TAG
            assert resolved["pipeline"]["coverage_threshold"] == 0.1 + 0.2
            assert resolved["pipeline"]["seed"] == seed
    # what goes to the workers is the data itself, not text
    tasks = plan_runs(study)
    assert [t.data["sampler"]["weights"] for t in tasks] == [WEIGHTS[0], WEIGHTS[0], WEIGHTS[1], WEIGHTS[1]]
    assert all(t.data["sampler"]["tag"] == TAG for t in tasks)


def test_apply_overrides_copies_and_reports_the_key(tmp_path):
    data = {"pipeline": {"name": "x"}, "sampler": {"num_samples": 10}}
    value = [1.5, 2.5]
    out = apply_overrides(data, {"sampler.weights": value, "trace.rerun": "t.rrd"})
    assert out["sampler"] == {"num_samples": 10, "weights": [1.5, 2.5]}
    assert out["trace"] == {"rerun": "t.rrd"}
    assert data == {"pipeline": {"name": "x"}, "sampler": {"num_samples": 10}}  # untouched
    value.append(9.0)
    assert out["sampler"]["weights"] == [1.5, 2.5]  # a copy
    with pytest.raises(ConfigError) as info:
        apply_overrides(data, {"pipeline.name.first": 1}, file=tmp_path / "p.toml")
    assert info.value.key == "pipeline.name" and str(tmp_path / "p.toml") in str(info.value)


def test_relative_paths_in_a_study_resolve_against_its_folder(tmp_path, registry):
    write(tmp_path / "p" / "scene.toml", SCENE_2D)
    write(tmp_path / "p" / "pipeline.toml", PIPELINE_2D)
    write(tmp_path / "s" / "sub" / "other.toml", SCENE_2D)
    study = load_study(
        write(
            tmp_path / "s" / "study.toml",
            """
        base = "../p/pipeline.toml"
        [grid]
        "scene.file" = ["sub/other.toml", "../p/scene.toml"]
    """,
        ),
        registry=registry,
    )
    files = [study.resolved[(v.name, 3)]["scene"]["file"] for v in study.variants]
    assert files == [
        str((tmp_path / "s" / "sub" / "other.toml").resolve()),
        str((tmp_path / "p" / "scene.toml").resolve()),
    ]
    # a string that is not a path parameter is left as it is
    assert [v.overrides["scene.file"] for v in study.variants] == files
