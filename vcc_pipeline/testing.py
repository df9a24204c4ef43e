"""Pytest fixtures for plugin authors (loaded automatically through ``pytest11``).

``vcc_registry(*plugins)``
    A fresh registry holding vcc-pipeline's built-ins and the given plugin modules, and
    nothing else that happens to be installed (third-party autoloading is off inside
    it), so a test sees exactly the plugins it names.
``vcc_run_context(*plugins, pipeline=None, scene=None)``
    A :class:`~vcc_pipeline.RunContext` on a small scene (or the scene text given), for
    a base pipeline updated with the ``pipeline`` dict (e.g.
    ``{"sampler": {"backend": "qmc"}}``), validated exactly as ``vcc run`` validates a
    file. The scene and base pipeline come from the ``vcc_test_scene`` fixture, which
    the polytope plugin provides (a 2-D polytope scene, ``polytope`` checker, ``iris``).
"""

from __future__ import annotations

import copy

import pytest

from .config import validate_pipeline
from .context import RunContext
from .registry import DISABLE_AUTOLOAD_ENV, PLUGINS_ENV, load_registry
from .scenes import load


@pytest.fixture
def vcc_registry(monkeypatch):
    def make(*plugins):
        monkeypatch.setenv(DISABLE_AUTOLOAD_ENV, "1")
        monkeypatch.delenv(PLUGINS_ENV, raising=False)
        extra = [(p, f"test plugin {getattr(p, '__name__', type(p).__name__)}") for p in plugins]
        return load_registry(extra)

    return make


@pytest.fixture
def vcc_run_context(vcc_registry, vcc_test_scene, tmp_path):
    """The scene and base pipeline come from the ``vcc_test_scene`` fixture (the
    polytope plugin's: a small 2-D scene with the ``polytope`` checker and ``iris``)."""
    name, default_scene, base = vcc_test_scene

    def make(*plugins, pipeline: dict | None = None, scene: str | None = None):
        data = copy.deepcopy(base)
        for section, table in (pipeline or {}).items():
            data.setdefault(section, {}).update(table)
        scene_file = tmp_path / name
        scene_file.write_text(scene or default_scene)
        data["scene"] = {"file": str(scene_file)}
        config = validate_pipeline(data, file=None, registry=vcc_registry(*plugins))
        loaded = load(config)
        return RunContext(config=config, checker=loaded.checker, scene=loaded.scene)

    return make
