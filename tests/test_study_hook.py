"""``vcc_study_end``: called once after a study's runs, with the runs, on every plugin."""

from __future__ import annotations

import io
import json

from vcc_pipeline import hookimpl
from vcc_pipeline.registry import load_registry
from vcc_pipeline.study import load_study, plan_runs, run_study

from .conftest import PIPELINE_2D, SCENE_2D, write


class Recorder:
    def __init__(self, out_name: str = "recorder.txt") -> None:
        self.calls = []
        self.out_name = out_name

    @hookimpl
    def vcc_study_end(self, study, runs, out_dir):
        self.calls.append((study, list(runs), out_dir, (out_dir / "results.md").is_file()))
        path = out_dir / self.out_name
        path.write_text("\n".join(r.run_id for r in runs))
        return path


class Broken:
    @hookimpl
    def vcc_study_end(self, study, runs, out_dir):
        raise RuntimeError("boom")


def test_the_hook_gets_the_finished_runs(tmp_path):
    write(tmp_path / "scene.toml", SCENE_2D)
    write(tmp_path / "pipeline.toml", PIPELINE_2D)
    recorder = Recorder()
    registry = load_registry(extra_plugins=[(Broken(), "test-broken"), (recorder, "test-recorder")])
    study = load_study(
        write(
            tmp_path / "study.toml",
            """
        base = "pipeline.toml"
        seeds = [0, 1]
        tracer = "none"
        [set]
        "pipeline.max_iterations" = 1
        [grid]
        "sampler.num_samples" = [60, 80]
    """,
        ),
        registry=registry,
    )
    out = tmp_path / "out"
    stream = io.StringIO()
    result = run_study(study, out, workers=2, stream=stream)
    assert not result.failed and len(result.ran) == 4

    assert len(recorder.calls) == 1
    got_study, runs, out_dir, table_written = recorder.calls[0]
    assert got_study is study and out_dir == out and table_written
    assert [r.run_id for r in runs] == [t.run_id for t in plan_runs(study)]
    assert [(r.variant, r.seed) for r in runs] == [
        ("num_samples=60", 0),
        ("num_samples=60", 1),
        ("num_samples=80", 0),
        ("num_samples=80", 1),
    ]
    for r in runs:
        assert r.run_dir == out / "runs" / r.run_id and r.trace is None
        assert r.summary == json.loads((r.run_dir / "summary.json").read_text())
    # the failing plugin is reported and does not stop the others or lose the results
    text = stream.getvalue()
    assert "plugin extra-0-test-broken: vcc_study_end failed: RuntimeError: boom" in text
    assert result.outputs == (out / "recorder.txt",) and result.recording == out / "recorder.txt"
    assert f"combined trace {out / 'recorder.txt'}" in text
    assert (out / "results.csv").is_file()

    # resuming: the hook gets every finished run, also those not repeated
    again = Recorder("again.txt")
    registry2 = load_registry(extra_plugins=[(again, "test-again")])
    rerun = run_study(load_study(study.file, registry=registry2), out, workers=1, stream=io.StringIO())
    assert rerun.ran == [] and len(rerun.skipped) == 4
    assert [r.run_id for r in again.calls[0][1]] == [r.run_id for r in runs]
    assert [r.summary for r in again.calls[0][1]] == [r.summary for r in runs]
