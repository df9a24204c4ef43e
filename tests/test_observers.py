"""Observers: the live progress line and stage timing."""

from __future__ import annotations

import io
import re

from vcc_pipeline.cli import main
from vcc_pipeline.config import load_pipeline
from vcc_pipeline.observers import ProgressDisplay, ProgressLines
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


_LINE = re.compile(
    r"vcc: (?P<where>iteration (?P<it>\d+)/(?:20|1)|start|after the loop): (?P<what>[^;]*); "
    r"regions (?P<regions>\d+), coverage (?P<cov>-|\d\.\d{3}) / 0\.850, \d+\.\d s"
)
_STAGES = ["sampler", "visibility", "clique_cover", "ellipsoid", "inflator", "coverage"]


def _lines(text: str) -> list[re.Match]:
    lines = text.splitlines()
    matches = [_LINE.fullmatch(line) for line in lines]
    assert all(matches), [line for line, m in zip(lines, matches) if m is None]
    return matches


def test_progress_lines_per_stage_and_iteration(tiny2d):
    """Not a terminal: one line per stage end and per iteration end, naming the
    iteration, the stage with its seconds and last progress, regions and coverage."""
    stream = io.StringIO()
    result = Run(load_pipeline(tiny2d), [ProgressDisplay(stream), ProgressLines(stream)]).execute()
    lines = _lines(stream.getvalue())
    assert lines[0]["where"] == "start" and lines[0]["what"].startswith("coverage ")
    assert "1,500/1,500 free" in lines[0]["what"]  # the coverage samples of the fixture
    per_iteration = [m for m in lines if m["it"]]
    assert len(per_iteration) == 7 * result.iterations  # six stages and "done"
    for i, record in enumerate(result.records):
        mine = per_iteration[7 * i : 7 * i + 7]
        assert {m["it"] for m in mine} == {str(i + 1)}
        assert [m["what"].split()[0] for m in mine] == [*_STAGES, "done"]
        assert re.fullmatch(r"sampler \d+\.\d s \(120/120 free \(\d+ draws\)\)", mine[0]["what"])
        assert mine[1]["what"].endswith(" s (7,140/7,140 pairs)")  # 120 * 119 / 2
        done = mine[-1]
        assert re.fullmatch(rf"done in \d+\.\d s, {record.num_new_regions} new regions", done["what"])
        assert int(done["regions"]) == record.num_regions
        assert done["cov"] == f"{record.coverage.fraction:.3f}"
        assert mine[-2]["cov"] == done["cov"]  # the coverage line comes after the estimate


def test_vcc_run_prints_progress_lines_unless_quiet(tiny2d, tmp_path, capsys):
    """``vcc run`` with stderr not a terminal (a file, a CI log) prints the lines on
    stderr, stdout keeps the closing line only; ``--quiet`` silences them."""
    assert main(["run", str(tiny2d), "--out", str(tmp_path / "a")]) == 0
    out, err = capsys.readouterr()
    assert len(out.strip().splitlines()) == 1 and out.startswith("tiny2d: ")
    lines = _lines(err)
    assert sum(1 for m in lines if m["what"].startswith("visibility ")) >= 1
    assert "\r" not in err and "\x1b" not in err
    assert main(["run", str(tiny2d), "--out", str(tmp_path / "b"), "--quiet"]) == 0
    out, err = capsys.readouterr()
    assert err == "" and out.startswith("tiny2d: ")


def test_a_long_stage_gets_running_lines(tiny2d):
    """A stage longer than ``interval_s`` gets ``running`` lines with its progress
    between its start and its end (here interval_s = 0: at every progress report)."""
    stream = io.StringIO()
    Run(
        load_pipeline(tiny2d, ["pipeline.max_iterations=1"]), [ProgressLines(stream, interval_s=0.0)]
    ).execute()
    lines = _lines(stream.getvalue())
    whats = [m["what"] for m in lines]
    running = [w for w in whats if w.startswith("visibility running ")]
    assert running, whats
    assert all(re.fullmatch(r"visibility running \d+\.\d s \([\d,]+/7,140 pairs\)", w) for w in running)
    end = next(i for i, w in enumerate(whats) if w.startswith("visibility ") and "running" not in w)
    assert all(whats.index(w) < end for w in running)  # before the stage's own line
    # the default minute: no running line in a run of seconds
    quiet = io.StringIO()
    Run(load_pipeline(tiny2d, ["pipeline.max_iterations=1"]), [ProgressLines(quiet)]).execute()
    assert "running" not in quiet.getvalue()
