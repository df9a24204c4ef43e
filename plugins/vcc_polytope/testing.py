"""The scene and pipeline behind ``vcc_pipeline.testing``'s ``vcc_run_context`` fixture.

Registered as a pytest11 plugin, so plugin authors get a small 2-D polytope scene with
the exact checker and ``iris`` without the core naming any backend.
"""

from __future__ import annotations

import pytest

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
def vcc_test_scene():
    """``(scene file name, scene text, base pipeline dict)`` for ``vcc_run_context``."""
    return "scene.toml", SMALL_SCENE, BASE_PIPELINE
