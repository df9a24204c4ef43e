"""Pipeline validation: every bad input is one ConfigError naming file, key and choices."""

from __future__ import annotations

from pathlib import Path

import pytest

from vcc_pipeline.config import load_pipeline, parse_override
from vcc_pipeline.errors import ConfigError

from .conftest import PIPELINE_2D, write


def _pipeline(tmp_path, tiny2d, old: str, new: str) -> Path:
    text = PIPELINE_2D.replace(old, new)
    assert text != PIPELINE_2D, f"{old!r} not in the template"
    return write(tmp_path / "bad.toml", text)


def _error(path, registry, overrides=()) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        load_pipeline(path, overrides, registry=registry)
    return info.value


def test_valid_pipeline_fills_defaults(tiny2d, registry):
    cfg = load_pipeline(tiny2d, registry=registry)
    assert cfg.name == "tiny2d"
    assert cfg.seed == 3
    assert cfg.stages["clique_cover"].params.min_clique_size == 4
    assert cfg.scene_file == (tiny2d.parent / "scene.toml").resolve()
    resolved = cfg.resolved()
    assert resolved["coverage"]["backend"] == "monte-carlo"
    assert "confidence" in resolved["coverage"]  # defaults appear in the resolved config
    assert resolved["pipeline"]["time_limit_s"] is None


def test_unknown_backend_lists_choices_with_origin(tmp_path, tiny2d, registry):
    path = _pipeline(tmp_path, tiny2d, 'backend = "greedy"', 'backend = "grdy"')
    msg = str(_error(path, registry))
    assert str(path) in msg
    assert "clique_cover.backend = 'grdy'" in msg
    assert "greedy (vcc-pipeline" in msg


def test_unknown_key(tmp_path, tiny2d, registry):
    path = _pipeline(tmp_path, tiny2d, "min_clique_size = 4", "min_clique_size = 4\nmin_size = 3")
    err = _error(path, registry)
    assert err.key == "clique_cover.min_size"
    assert "min_clique_size" in str(err)


def test_unknown_section(tmp_path, tiny2d, registry):
    path = write(tmp_path / "bad.toml", PIPELINE_2D + "\n[samplr]\nbackend = 'x'\n")
    err = _error(path, registry)
    assert err.key == "samplr"
    assert "sampler" in str(err)


def test_wrong_type(tmp_path, tiny2d, registry):
    path = _pipeline(tmp_path, tiny2d, "num_samples = 120", 'num_samples = "many"')
    err = _error(path, registry)
    assert err.key == "sampler.num_samples"
    assert "integer" in str(err)


@pytest.mark.parametrize("alpha", ["0.0", "1.5", "-0.2"])
def test_alpha_out_of_range(tmp_path, tiny2d, registry, alpha):
    path = _pipeline(tmp_path, tiny2d, "coverage_threshold = 0.85", f"coverage_threshold = {alpha}")
    err = _error(path, registry)
    assert err.key == "pipeline.coverage_threshold"
    assert "0 < value <= 1" in str(err)


def test_alpha_one_is_allowed(tmp_path, tiny2d, registry):
    path = _pipeline(tmp_path, tiny2d, "coverage_threshold = 0.85", "coverage_threshold = 1.0")
    assert load_pipeline(path, registry=registry).coverage_threshold == 1.0


def test_k_smaller_than_s_min(tmp_path, tiny2d, registry):
    path = _pipeline(tmp_path, tiny2d, "num_samples = 120", "num_samples = 3")
    err = _error(path, registry)
    assert err.key == "sampler.num_samples"
    assert "s_min" in str(err)


def test_missing_scene_file(tmp_path, tiny2d, registry):
    path = _pipeline(tmp_path, tiny2d, 'file = "scene.toml"', 'file = "nowhere.toml"')
    err = _error(path, registry)
    assert err.key == "scene.file"
    assert "not found" in str(err)
    assert "nowhere.toml" in str(err)


def test_missing_pipeline_file(tmp_path, registry):
    err = _error(tmp_path / "absent.toml", registry)
    assert "not found" in str(err)


def test_malformed_toml(tmp_path, registry):
    path = write(tmp_path / "broken.toml", "[pipeline\nname = 1\n")
    err = _error(path, registry)
    assert "not valid TOML" in str(err)
    assert str(path) in str(err)


def test_missing_required_backend(tmp_path, tiny2d, registry):
    path = _pipeline(tmp_path, tiny2d, '[inflator]\nbackend = "iris"', "")
    err = _error(path, registry)
    assert err.key == "inflator.backend"
    assert "iris" in str(err)


def test_overrides(tiny2d, registry):
    cfg = load_pipeline(
        tiny2d,
        ["clique_cover.min_clique_size=6", "pipeline.time_limit_s=30", "pipeline.name=renamed"],
        registry=registry,
    )
    assert cfg.stages["clique_cover"].params.min_clique_size == 6
    assert cfg.pipeline.time_limit_s == 30.0
    assert cfg.name == "renamed"


def test_override_path_resolves_against_cwd(tmp_path, tiny2d, registry, monkeypatch):
    other = tmp_path / "elsewhere"
    write(other / "s.toml", (tiny2d.parent / "scene.toml").read_text())
    monkeypatch.chdir(other)
    cfg = load_pipeline(tiny2d, ["scene.file=s.toml"], registry=registry)
    assert cfg.scene_file == (other / "s.toml").resolve()


def test_override_bad_value_is_named(tiny2d, registry):
    err = _error(tiny2d, registry, ["sampler.num_samples=lots"])
    assert err.key == "sampler.num_samples"
    assert "'lots'" in str(err)


def test_seed_argument(tiny2d, registry):
    assert load_pipeline(tiny2d, seed=11, registry=registry).seed == 11


@pytest.mark.parametrize(
    "text, expected",
    [
        ("a.b=3", (["a", "b"], 3)),
        ("a=0.5", (["a"], 0.5)),
        ("a=true", (["a"], True)),
        ('a="x y"', (["a"], "x y")),
        ("a=[1, 2]", (["a"], [1, 2])),
        ("scene.file=/data/my.urdf", (["scene", "file"], "/data/my.urdf")),
        ("a=greedy", (["a"], "greedy")),
        ("a=x=y", (["a"], "x=y")),
    ],
)
def test_parse_override(text, expected):
    assert parse_override(text) == expected


@pytest.mark.parametrize("text, shown", [("novalue", "'novalue'"), ("=3", "''"), ("a..b=1", "'a..b'")])
def test_parse_override_rejects(text, shown):
    """The message names the option (--set), the bad text and the accepted form."""
    with pytest.raises(ConfigError) as info:
        parse_override(text)
    assert info.value.key == "--set" and info.value.allowed == "KEY.PATH=VALUE"
    assert str(info.value).startswith("--set: ") and shown in str(info.value)
