"""``pipeline.overshoot`` (iterate past alpha, then prune back) and ``pipeline.prune_holdout``."""

from __future__ import annotations

from vcc_pipeline.config import load_pipeline
from vcc_pipeline.runner import Run


def _run(tiny2d, *overrides):
    return Run(load_pipeline(tiny2d, list(overrides))).execute()


def test_overshoot_iterates_to_alpha_plus_overshoot_and_prune_cuts_back(tiny2d):
    plain = _run(tiny2d, "pipeline.prune=greedy")
    over = _run(tiny2d, "pipeline.prune=greedy", "pipeline.overshoot=0.1")
    assert over.terminated_by == "coverage"
    # the loop ran until its estimate reached 0.85 + 0.1 (the last record), more than plain
    assert over.records[-1].coverage.fraction >= 0.95
    assert plain.records[-1].coverage.fraction < 0.95
    assert over.analysis["prune"]["regions_before"] > plain.analysis["prune"]["regions_before"]
    # then pruning brings it back to the fewest regions that satisfy alpha = 0.85
    assert over.coverage.satisfied and over.coverage.fraction < 0.95
    assert len(over.regions) < over.analysis["prune"]["regions_before"]


def test_overshoot_zero_is_the_plain_run(tiny2d):
    a = _run(tiny2d)
    b = _run(tiny2d, "pipeline.overshoot=0")
    assert [r.b.tolist() for r in a.regions] == [r.b.tolist() for r in b.regions]


def test_holdout_keeps_alpha_on_independent_samples(tiny2d):
    over = _run(tiny2d, "pipeline.prune=greedy", "pipeline.overshoot=0.1", "pipeline.prune_holdout=4000")
    entry = over.analysis["prune"]
    hold = entry["holdout"]
    assert hold["samples"] == 4000 and hold["stream"] == "run_rng('coverage', 3)"
    assert hold["coverage_after"] >= 0.85 and hold["coverage_before"] >= hold["coverage_after"]
    # without the holdout the same pool is cut at least as far
    free = _run(tiny2d, "pipeline.prune=greedy", "pipeline.overshoot=0.1", "pipeline.prune_holdout=0")
    assert free.analysis["prune"]["regions_before"] == entry["regions_before"]
    assert len(free.regions) <= len(over.regions)
    assert "holdout" not in free.analysis["prune"]


def test_an_unreachable_overshoot_is_an_input_error(tiny2d, capsys):
    from vcc_pipeline.cli import main

    assert main(["validate", str(tiny2d), "--set", "pipeline.overshoot=0.15"]) == 2
    err = capsys.readouterr().err
    assert str(tiny2d) in err and "pipeline.overshoot" in err and "0.15" in err
    assert "cannot be reached" in err and "overshoot < 0.15" in err
