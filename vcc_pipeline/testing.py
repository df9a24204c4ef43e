"""Pytest fixtures for plugin authors (loaded automatically through ``pytest11``).

``vcc_registry(*plugins)``
    A fresh registry holding vcc-pipeline's built-ins and the given plugin modules, and
    nothing else that happens to be installed (third-party autoloading is off inside
    it), so a test sees exactly the plugins it names.
``vcc_run_context(*plugins, pipeline=None, scene=None)``
    A :class:`~vcc_pipeline.RunContext` on a small 2-D polytope scene (or the scene
    TOML text given), for a pipeline made of the built-in defaults updated with the
    ``pipeline`` dict (e.g. ``{"sampler": {"backend": "qmc"}}``), validated exactly as
    ``vcc run`` validates a file.
"""

from __future__ import annotations

import copy

import pytest

from .config import validate_pipeline
from .context import RunContext
from .registry import DISABLE_AUTOLOAD_ENV, PLUGINS_ENV, load_registry
from .runner import load_checker

SMALL_SCENE = """\
[domain]
lower = [0.0, 0.0]
upper = [4.0, 4.0]

[[obstacles]]
lower = [1.0, 1.0]
upper = [3.0, 1.5]
"""

BASE_PIPELINE = {
    "pipeline": {"name": "plugin-test", "seed": 0, "coverage_threshold": 0.8},
    "sampler": {"backend": "uniform", "num_samples": 100},
    "visibility": {"backend": "polytope"},
    "clique_cover": {"backend": "greedy", "min_clique_size": 4},
    "ellipsoid": {"backend": "mvee"},
    "inflator": {"backend": "iris"},
    "coverage": {"backend": "monte-carlo", "num_samples": 1000},
}


@pytest.fixture
def vcc_registry(monkeypatch):
    def make(*plugins):
        monkeypatch.setenv(DISABLE_AUTOLOAD_ENV, "1")
        monkeypatch.delenv(PLUGINS_ENV, raising=False)
        extra = [(p, f"test plugin {getattr(p, '__name__', type(p).__name__)}") for p in plugins]
        return load_registry(extra)

    return make


@pytest.fixture
def vcc_run_context(vcc_registry, tmp_path):
    def make(*plugins, pipeline: dict | None = None, scene: str | None = None):
        data = copy.deepcopy(BASE_PIPELINE)
        for section, table in (pipeline or {}).items():
            data.setdefault(section, {}).update(table)
        scene_file = tmp_path / "scene.toml"
        scene_file.write_text(scene or SMALL_SCENE)
        data["scene"] = {"file": str(scene_file)}
        config = validate_pipeline(data, file=None, registry=vcc_registry(*plugins))
        return RunContext(config=config, checker=load_checker(config))

    return make
