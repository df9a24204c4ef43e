"""benchmarks/drake_reference.py runs (tiny budgets): ours and Drake's
IrisInConfigurationSpaceFromCliqueCover side by side, measured on the same samples."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

pytest.importorskip("pydrake")

ROOT = Path(__file__).resolve().parents[1]


def _module():
    spec = importlib.util.spec_from_file_location(
        "drake_reference", ROOT / "benchmarks" / "drake_reference.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_reference_benchmark_runs(tmp_path, capsys):
    out = tmp_path / "ref.json"
    rc = _module().main(
        [
            "--pipeline",
            str(ROOT / "pipelines" / "flipper3.toml"),
            "--seeds",
            "0",
            "--set",
            "sampler.num_samples=50",
            "--set",
            "clique_cover.min_clique_size=5",
            "--set",
            "coverage.num_samples=300",
            "--set",
            "pipeline.coverage_threshold=0.3",
            "--set",
            "pipeline.max_iterations=2",
            "--set",
            "visibility.num_threads=2",
            "--set",
            "inflator.num_workers=1",
            "--verify-samples",
            "300",
            "--region-samples",
            "50",
            "--json",
            str(out),
        ]
    )
    assert rc == 0
    rows = json.loads(out.read_text())["rows"]
    assert [r["method"] for r in rows] == ["ours", "drake"]
    for r in rows:
        assert r["regions"] >= 1 and 0.0 < r["coverage"] <= 1.0 and r["wall_s"] > 0
    # ours runs on the loaded scene, as `vcc run` does: a robot scene's regions are repaired
    repair = rows[0]["region_repair"]
    assert repair is not None and repair["regions"] >= rows[0]["regions"]  # pruning drops some
    table = capsys.readouterr().out
    assert "ours" in table and "drake" in table and "coverage" in table
