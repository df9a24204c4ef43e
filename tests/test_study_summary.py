"""One ``summary.json`` schema: a finished run's summary and the one written from a
checkpoint when a run is stopped hard come from the same builder."""

from __future__ import annotations

import json

from vcc_pipeline.config import load_pipeline
from vcc_pipeline.results import ResultsWriter, write_interrupted_summary
from vcc_pipeline.runner import Run


def test_interrupted_summary_has_the_keys_of_a_finished_one(tiny2d, tmp_path):
    out = tmp_path / "run"
    # without pruning (the default since issue 17): the checkpoint holds the unpruned
    # regions, so a pruned run's values would differ from the checkpoint's
    cfg = load_pipeline(
        tiny2d, ["pipeline.max_iterations=2", "pipeline.coverage_threshold=0.99", "pipeline.prune=none"]
    )
    Run(cfg, [ResultsWriter(out)], run_id="run-a").execute()
    finished = json.loads((out / "summary.json").read_text())
    assert finished["iterations"] == 2 and "error" not in finished

    assert write_interrupted_summary(out)
    stopped = json.loads((out / "summary.json").read_text())
    assert list(stopped) == [*finished, "note"]  # the same keys, in the same order
    assert stopped["terminated_by"] == "interrupted"
    for key in (
        "name",
        "run_id",
        "num_regions",
        "coverage",
        "coverage_lower_bound",
        "coverage_samples",
        "coverage_threshold",
        "iterations",
        "seed",
        "dimension",
        "pipeline",
        "backends",
        "iteration_records",
        "warnings",
        "vcc_pipeline_version",
    ):
        assert stopped[key] == finished[key], key
    assert stopped["stage_time_s"].keys() == finished["stage_time_s"].keys()
    assert stopped["backends"]["inflator"]["origin"] == finished["backends"]["inflator"]["origin"]


def test_interrupted_summary_from_an_older_checkpoint(tiny2d, tmp_path):
    out = tmp_path / "run"
    cfg = load_pipeline(tiny2d, ["pipeline.max_iterations=1", "pipeline.coverage_threshold=0.99"])
    Run(cfg, [ResultsWriter(out)], run_id="run-b").execute()
    finished = json.loads((out / "summary.json").read_text())
    checkpoint = json.loads((out / "checkpoint.json").read_text())
    del checkpoint["backends"]  # written before checkpoints held them
    (out / "checkpoint.json").write_text(json.dumps(checkpoint))
    assert write_interrupted_summary(out)
    stopped = json.loads((out / "summary.json").read_text())
    assert list(stopped) == [*finished, "note"]
    assert {s: b["name"] for s, b in stopped["backends"].items()} == {
        s: b["name"] for s, b in finished["backends"].items()
    }
    assert write_interrupted_summary(tmp_path / "nothing-here") is False
