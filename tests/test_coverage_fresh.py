"""Honest coverage: the final regions measured on fresh, independent samples."""

from __future__ import annotations

import json

import numpy as np

from vcc_pipeline.analysis import FRESH_STREAM, fresh_coverage, fresh_samples, stopped_short_text
from vcc_pipeline.cli import main
from vcc_pipeline.config import load_pipeline
from vcc_pipeline.context import RunContext
from vcc_pipeline.geometry import Region
from vcc_pipeline.runner import Run
from vcc_pipeline.scenes import load
from vcc_pipeline.verify import VerifyOptions, verify_regions


def _run(pipeline, *overrides):
    config = load_pipeline(pipeline, list(overrides))
    return config, Run(config).execute()


def test_summary_reports_fresh_coverage_beside_the_stopping_estimate(tiny2d, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", str(tiny2d), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    fresh = summary["fresh_coverage"]
    assert fresh["num_samples"] == fresh["requested_samples"] == 10000
    lo, hi = fresh["interval"]
    assert 0 < lo <= fresh["fraction"] <= hi < 1
    assert fresh["confidence"] == 0.95
    assert (
        "'monte-carlo' coverage backend's estimate (coverage.stop_on = 'estimate')"
        in (summary["stopping_rule"])
    )
    assert summary["stopped_short"] == (fresh["fraction"] < summary["coverage_threshold"])
    # a different sample set from the stopping estimate's
    assert fresh["fraction"] != summary["coverage"]


def test_fresh_samples_are_independent_of_the_run_samples_and_deterministic(tiny2d):
    config = load_pipeline(tiny2d)
    loaded = load(config)
    ctx = RunContext(config=config, checker=loaded.checker, scene=loaded.scene)
    from vcc_sampling import MonteCarloCoverage, MonteCarloCoverageParams

    run_samples = MonteCarloCoverage(MonteCarloCoverageParams(num_samples=500)).samples(ctx)
    fresh = fresh_samples(ctx, 500)
    assert fresh.shape == (500, 2)
    assert not np.isin(fresh[:, 0], run_samples[:, 0]).any()
    assert np.array_equal(fresh, fresh_samples(ctx, 500, FRESH_STREAM))
    assert np.all(loaded.checker.check_points(fresh))


def test_fresh_estimate_agrees_with_vcc_verify(tiny2d):
    config, result = _run(tiny2d)
    fresh = result.analysis["fresh_coverage"]
    checker = load(config).checker
    regions = {f"r{i}": r for i, r in enumerate(result.regions)}
    report = verify_regions(regions, checker, VerifyOptions(samples=10000, region_samples=10, seed=5))
    assert abs(report["coverage"] - fresh["fraction"]) < 0.02
    lo, hi = fresh["interval"]
    assert hi - lo < 0.03


def test_run_that_stops_short_says_so_in_summary_and_closing_line(tiny2d, tmp_path, capsys):
    out = tmp_path / "short"
    code = main(
        [
            "run",
            str(tiny2d),
            "--out",
            str(out),
            "--set",
            "pipeline.max_iterations=1",
            "--set",
            "pipeline.coverage_threshold=0.999",
        ]
    )
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["terminated_by"] == "iteration_limit"
    assert summary["stopped_short"] is True
    line = capsys.readouterr().out
    assert "stopped short by the independent measure: fresh coverage" in line
    assert f"{summary['fresh_coverage']['fraction']:.3f}" in line and "< alpha 0.999" in line


def test_closing_line_is_unchanged_when_fresh_coverage_reaches_alpha():
    analysis = {
        "fresh_coverage": {
            "fraction": 0.93,
            "interval": [0.92, 0.94],
            "confidence": 0.95,
            "num_samples": 10000,
        },
        "stopped_short": False,
    }
    assert stopped_short_text(analysis, 0.9) == ""
    assert stopped_short_text({}, 0.9) == ""


def test_closing_line_shows_a_fresh_coverage_just_below_alpha_as_below_it():
    fresh = {"fraction": 0.6997, "interval": [0.691, 0.709], "confidence": 0.95, "num_samples": 10000}
    text = stopped_short_text({"fresh_coverage": fresh, "stopped_short": True}, 0.7)
    assert "fresh coverage 0.6997 (95% interval 0.691 - 0.709" in text and "< alpha 0.7" in text
    fresh["fraction"] = 0.6856
    assert "fresh coverage 0.686 (" in stopped_short_text(
        {"fresh_coverage": fresh, "stopped_short": True}, 0.7
    )


def test_fresh_coverage_counts_and_interval():
    box = Region(np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]), np.array([0.5, 0.0, 1.0, 0.0]))
    pts = np.column_stack([np.linspace(0.0, 0.99, 100), np.full(100, 0.5)])
    fc = fresh_coverage(pts, [box], 100)
    assert fc.fraction == 0.51  # x in [0, 0.5]: 51 of the 100 points
    assert fc.interval[0] < 0.51 < fc.interval[1]
    assert fresh_coverage(pts, [], 100).fraction == 0.0


def test_stopping_rule_names_the_lower_bound(tiny2d):
    _, result = _run(tiny2d, "coverage.stop_on=lower_bound", "pipeline.fresh_coverage_samples=0")
    assert result.analysis["stopping_rule"].startswith(
        "the 'monte-carlo' coverage backend's one-sided lower bound (coverage.stop_on = 'lower_bound')"
    )


def test_fresh_coverage_can_be_switched_off(tiny2d):
    _, result = _run(tiny2d, "pipeline.fresh_coverage_samples=0")
    assert "fresh_coverage" not in result.analysis
    assert "stopping_rule" in result.analysis
