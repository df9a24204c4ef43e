"""Shared fixtures: small pipelines and scenes written into a temporary folder."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from vcc_pipeline.registry import load_registry

SCENE_2D = """
[domain]
lower = [0.0, 0.0]
upper = [4.0, 4.0]

[[obstacles]]
lower = [1.0, 1.0]
upper = [3.0, 1.5]

[[obstacles]]
A = [[1.0, 0.0], [0.0, 1.0], [-1.0, -1.0]]
b = [3.5, 3.5, -6.0]
"""

PIPELINE_2D = """
[pipeline]
name = "tiny2d"
seed = 3
coverage_threshold = 0.85
max_iterations = 20

[scene]
file = "scene.toml"

[sampler]
backend = "uniform"
num_samples = 120

[visibility]
backend = "polytope"

[clique_cover]
backend = "greedy"
min_clique_size = 4

[ellipsoid]
backend = "mvee"

[inflator]
backend = "iris"

[coverage]
backend = "monte-carlo"
num_samples = 1500
"""


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text))
    return path


@pytest.fixture(scope="session")
def registry():
    return load_registry()


@pytest.fixture
def tiny2d(tmp_path) -> Path:
    """A small, valid 2-D pipeline (and its scene) in a temporary folder."""
    write(tmp_path / "scene.toml", SCENE_2D)
    return write(tmp_path / "pipeline.toml", PIPELINE_2D)
