"""Observers: the live progress line and stage timing."""

from __future__ import annotations

import io

from vcc_pipeline.config import load_pipeline
from vcc_pipeline.observers import ProgressDisplay
from vcc_pipeline.runner import Run


class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_progress_on_a_terminal(tiny2d):
    stream = _Tty()
    result = Run(load_pipeline(tiny2d), [ProgressDisplay(stream)]).execute()
    text = stream.getvalue()
    last = text.split("\r")[-1]
    assert f"regions {len(result.regions):4d}" in last
    assert f"coverage {result.coverage.fraction:6.3f} / 0.850" in last
    assert "coverage" in last and last.endswith("\n")
    for stage in ("sampler", "visibility", "clique_cover", "ellipsoid", "inflator"):
        assert f"| {stage}" in text


def test_quiet_when_not_a_terminal(tiny2d):
    stream = io.StringIO()
    Run(load_pipeline(tiny2d), [ProgressDisplay(stream)]).execute()
    assert stream.getvalue() == ""


def test_stage_times_add_up(tiny2d):
    result = Run(load_pipeline(tiny2d)).execute()
    per_iteration = sum(sum(r.stage_time_s.values()) for r in result.records)
    total = sum(result.stage_time_s.values())
    assert 0 < per_iteration <= total <= result.wall_time_s
