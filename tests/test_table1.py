"""The Table I script (benchmarks/table1.py): a tiny VCC-against-IOS comparison on Village."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def table1():
    spec = importlib.util.spec_from_file_location("table1", ROOT / "benchmarks" / "table1.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_later_override_of_a_key_replaces_the_earlier(table1):
    merged = table1.merge_overrides(["a.b=1", "c=2"], ["a.b=3"])
    assert merged == ["c=2", "a.b=3"]


def test_tiny_comparison_on_village(table1, tmp_path):
    out, rows_file = tmp_path / "results.md", tmp_path / "rows.json"
    table1.main(["--envs", "village", "--seeds", "0", "--tiny",
                 "--out", str(out), "--json", str(rows_file)])
    rows = json.loads(rows_file.read_text())
    by_method = {r["method"]: r for r in rows}
    assert set(by_method) == {"vcc", "ios"}
    for r in rows:
        assert r["terminated_by"] == "coverage"
        assert r["coverage_estimate"] >= 0.5
        assert r["coverage_measured"] > 0.4
        assert r["regions_in_collision"] == 0
    # The paper's claim, on the smallest budget: VCC needs fewer regions than IOS.
    assert by_method["vcc"]["regions"] < by_method["ios"]["regions"]
    text = out.read_text()
    assert "| village | VCC | 1 |" in text and "| village | IOS | 1 |" in text
    assert "(--tiny)" in text
    assert "- **village**: VCC seeds [0], IOS seeds [0]; every run reached its coverage target" in text
    assert "VCC needs fewer regions than IOS" in text and "- **iiwa7**: not run." in text
    assert "pipeline.coverage_threshold=0.5" in text and text.count("`pipeline.time_limit_s=") == 2

    assert "The runs were measured by:" in text and "--tiny --out" in text

    # --load: rows saved before are reused, not rerun; the table is rebuilt from them.
    again, only = tmp_path / "again.md", tmp_path / "only.md"
    table1.main(["--envs", "village", "--seeds", "0", "--tiny", "--load", str(rows_file),
                 "--out", str(again)])
    table1.main(["--no-run", "--load", str(rows_file), "--out", str(only)])
    for other in (again, only):
        assert other.read_text().split("## Table", 1)[1] == text.split("## Table", 1)[1]


def test_ios_stopped_early_with_more_regions_is_a_lower_bound(table1):
    def row(method, seed, regions, stop, cov):
        return dict(env="e", method=method, seed=seed, regions=regions,
                    terminated_by=stop, coverage_estimate=cov)

    rows = [row("vcc", 0, 25, "coverage", 0.33), row("ios", 0, 60, "time_limit", 0.25),
            row("vcc", 1, 20, "coverage", 0.31), row("ios", 1, 30, "coverage", 0.30)]
    text = table1.seed_comparison(rows)[1]
    assert text.startswith("VCC needs fewer regions than IOS on every seed compared")
    assert "IOS more than 60" in text
    rows[1]["regions"] = 10  # stopped with fewer regions: nothing is known
    assert table1.seed_comparison(rows)[1].startswith("Not decided")
    rows[3]["regions"] = 12  # both done and IOS fewer on seed 1
    rows[1]["regions"] = 60
    assert table1.seed_comparison(rows)[1].startswith("VCC does NOT need fewer")
