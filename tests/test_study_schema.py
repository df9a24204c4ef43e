"""Study-file errors: one ConfigError naming the study file, the key and what is allowed."""

from __future__ import annotations

import dataclasses

import pytest

from vcc_pipeline.errors import ConfigError
from vcc_pipeline.study import STUDY_KEYS, load_study

from .conftest import PIPELINE_2D, SCENE_2D, write


@pytest.fixture
def folder(tmp_path):
    write(tmp_path / "scene.toml", SCENE_2D)
    write(tmp_path / "pipeline.toml", PIPELINE_2D)
    return tmp_path


def _error(folder, text: str, registry) -> ConfigError:
    study = write(folder / "study.toml", 'base = "pipeline.toml"\n' + text)
    with pytest.raises(ConfigError) as info:
        load_study(study, registry=registry)
    assert info.value.file == study and str(study) in str(info.value)
    return info.value


def test_unknown_key_lists_the_study_keys(folder, registry):
    e = _error(folder, "seed = [1]\n", registry)
    assert e.key == "seed" and tuple(e.allowed) == STUDY_KEYS
    assert "unknown key" in str(e) and "(allowed: name, base, seeds, set, grid, tracer)" in str(e)


def test_unknown_tracer(folder, registry):
    e = _error(folder, 'tracer = "nope"\n', registry)
    assert e.key == "tracer" and e.value == "nope"
    assert e.allowed == [*sorted(registry.tracers), "none"]
    assert "tracer = 'nope': unknown tracer" in str(e)
    assert "(allowed: " + ", ".join([*sorted(registry.tracers), "none"]) + ")" in str(e)
    e = _error(folder, "tracer = 3\n", registry)
    assert e.key == "tracer" and "expected a tracer name" in str(e)


def test_a_tracer_that_is_not_installed(folder, registry):
    bare = dataclasses.replace(registry, tracers={})
    e = _error(folder, 'tracer = "rerun"\n', bare)
    assert e.key == "tracer" and e.allowed == ["none"] and "may not be installed" in str(e)
    # left out: no tracer installed means no traces
    study = load_study(write(folder / "ok.toml", 'base = "pipeline.toml"\n'), registry=bare)
    assert study.tracer is None and study.trace_file is None


def test_the_tracer_is_chosen_by_the_study(folder, registry):
    if not registry.tracers:
        pytest.skip("no tracer installed")
    name = sorted(registry.tracers)[0]
    chosen = load_study(
        write(folder / "a.toml", f'base = "pipeline.toml"\ntracer = "{name}"\n'), registry=registry
    )
    assert chosen.tracer == name
    assert chosen.trace_file == "trace" + registry.tracers[name].spec.suffix
    off = load_study(write(folder / "b.toml", 'base = "pipeline.toml"\ntracer = "none"\n'), registry=registry)
    assert off.tracer is None and not off.traced


def test_reserved_trace_keys(folder, registry):
    for name in registry.tracers:
        e = _error(folder, f'[set]\n"trace.{name}" = "x.rrd"\n', registry)
        assert e.key == f'set."trace.{name}"' and "tracer = ..." in str(e)
    e = _error(folder, '[grid]\n"pipeline.seed" = [1, 2]\n', registry)
    assert e.key == 'grid."pipeline.seed"' and "seeds = [...]" in str(e)


def test_grid_value_errors(folder, registry):
    e = _error(folder, '[grid]\n"sampler.num_samples" = [100, 100]\n', registry)
    assert e.key == 'grid."sampler.num_samples"' and e.value == [100, 100]
    assert "listed twice" in str(e)
    e = _error(folder, "[set]\nsampler = 3\n", registry)
    assert e.key == "set.sampler" and "SECTION.KEY" in str(e) and "clique_cover.backend" in str(e)


def test_a_variant_error_names_the_study_key_and_the_allowed_backends(folder, registry):
    e = _error(folder, '[grid]\n"clique_cover.backend" = ["greedy", "nope"]\n', registry)
    assert e.key == 'grid."clique_cover.backend"' and e.value == "nope"
    text = str(e)
    assert "variant backend=nope is invalid" in text
    assert str(folder / "pipeline.toml") in text  # the pipeline it was applied to
    for name in registry.names("clique_cover"):
        assert name in text
    e = _error(folder, '[grid]\n"sampler.num_samples" = [100, 0]\n', registry)
    assert (
        e.key == 'grid."sampler.num_samples"'
        and e.value == 0
        and str(e).endswith("out of range (allowed: 1 <= value)")
    )


def test_a_bad_base_pipeline(folder, registry):
    write(folder / "broken.toml", "[pipeline\n")
    study = write(folder / "study.toml", 'base = "broken.toml"\n')
    with pytest.raises(ConfigError) as info:
        load_study(study, registry=registry)
    text = str(info.value)
    assert text.startswith(f"{study}: the base pipeline is invalid: {folder / 'broken.toml'}: not valid TOML")
