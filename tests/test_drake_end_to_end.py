"""`vcc run pipelines/flipper3.toml` end to end (reduced budgets; the full run is slow)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pydrake")

from vcc_pipeline.cli import main  # noqa: E402
from vcc_pipeline.results import load_regions_yaml  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

SMALL = [
    "--set",
    "sampler.num_samples=80",
    "--set",
    "clique_cover.min_clique_size=6",
    "--set",
    "coverage.num_samples=800",
    "--set",
    "pipeline.coverage_threshold=0.5",
    "--set",
    "pipeline.max_iterations=8",
    "--set",
    "visibility.num_threads=2",
    "--set",
    "inflator.num_workers=1",
]


def _run(pipeline, out, *extra):
    assert main(["run", str(pipeline), "--out", str(out), *extra]) == 0
    return json.loads((out / "summary.json").read_text())


@pytest.mark.parametrize("inflator", ["iris-np", "iris-zo"])
def test_flipper3_small_reaches_alpha(tmp_path, inflator):
    s = _run(
        ROOT / "pipelines" / "flipper3.toml",
        tmp_path / "out",
        *SMALL,
        "--set",
        f"inflator.backend={inflator}",
    )
    assert s["terminated_by"] == "coverage", s
    assert s["coverage"] >= 0.5 and s["num_regions"] >= 1 and s["dimension"] == 3
    regions = load_regions_yaml(tmp_path / "out" / "regions.yaml")
    assert len(regions) == s["num_regions"]


def test_flipper3_same_seed_same_regions(tmp_path):
    a = _run(ROOT / "pipelines" / "flipper3.toml", tmp_path / "a", *SMALL)
    b = _run(ROOT / "pipelines" / "flipper3.toml", tmp_path / "b", *SMALL)
    assert a["num_regions"] == b["num_regions"]
    ra = load_regions_yaml(tmp_path / "a" / "regions.yaml")
    rb = load_regions_yaml(tmp_path / "b" / "regions.yaml")
    for x, y in zip(ra.values(), rb.values()):
        np.testing.assert_array_equal(x.A, y.A)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["flipper3"])
def test_full_pipeline(tmp_path, name):
    s = _run(ROOT / "pipelines" / f"{name}.toml", tmp_path / name)
    assert s["terminated_by"] == "coverage"
