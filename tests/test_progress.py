"""Progress inside stages: RunContext.progress, the reporting graph, the status line,
warnings as they happen."""

from __future__ import annotations

import io
import time

import numpy as np
import pytest

from vcc_pipeline import CollisionChecker, RunContext, hookimpl
from vcc_pipeline import context as context_module
from vcc_pipeline.checker import visibility_graph_reporting
from vcc_pipeline.config import load_pipeline
from vcc_pipeline.context import StageProgress
from vcc_pipeline.observers import ProgressDisplay
from vcc_pipeline.runner import Run


class _Tty(io.StringIO):
    def isatty(self):
        return True


class _Events:
    def __init__(self):
        self.progress: list[tuple[float, StageProgress]] = []
        self.warnings = []

    def on_progress(self, event):
        self.progress.append((time.monotonic(), event))

    def on_warning(self, warning):
        self.warnings.append(warning)


class _Disc(CollisionChecker):
    """A unit disc obstacle at the origin of [-2, 2]^2; segments checked at 64 points.
    ``delay`` seconds per segment make the graph slow enough to watch."""

    def __init__(self, delay: float = 0.0):
        super().__init__()
        self.lower = np.array([-2.0, -2.0])
        self.upper = np.array([2.0, 2.0])
        self.delay = delay

    def _points_free(self, points):
        return np.linalg.norm(points, axis=1) > 1.0

    def _segments_free(self, starts, ends):
        if self.delay:
            time.sleep(self.delay * starts.shape[0])
        t = np.linspace(0.0, 1.0, 64)[None, :, None]
        pts = starts[:, None, :] + t * (ends - starts)[:, None, :]
        return np.all(np.linalg.norm(pts, axis=2) > 1.0, axis=1)


class _FixedGraph(_Disc):
    def visibility_graph(self, points):  # an override that cannot report
        return super().visibility_graph(points)


def _context(tiny2d, clock=None) -> RunContext:
    config = load_pipeline(tiny2d)
    return RunContext(config=config, checker=_Disc())


def test_progress_is_throttled_but_the_end_always_arrives(tiny2d, monkeypatch):
    now = [100.0]
    monkeypatch.setattr(context_module.time, "monotonic", lambda: now[0])
    ctx = _context(tiny2d)
    events = _Events()
    ctx.listen(events)
    ctx.progress("visibility", 10, 100, "pairs")
    now[0] += 0.05
    ctx.progress("visibility", 20, 100, "pairs")  # within 0.2 s: dropped
    ctx.progress("sampler", 5, 50, "free")  # another stage: its own clock
    now[0] += 0.2
    ctx.progress("visibility", 30, 100, "pairs")
    ctx.progress("visibility", 100, 100, "pairs")  # the end: never dropped
    got = [(e.stage, e.done, e.total, e.unit) for _, e in events.progress]
    assert got == [
        ("visibility", 10, 100, "pairs"),
        ("sampler", 5, 50, "free"),
        ("visibility", 30, 100, "pairs"),
        ("visibility", 100, 100, "pairs"),
    ]
    assert events.progress[-1][1].text() == "100/100 pairs"
    assert StageProgress("sampler", 1234, None, "draws", 0).text() == "1,234 draws"


def test_default_graph_reports_pairs_and_is_unchanged(tiny2d):
    pts = np.random.default_rng(0).uniform(-2, 2, size=(400, 2))
    seen = []
    plain = _Disc().visibility_graph(pts)
    reported = _Disc().visibility_graph(pts, progress=lambda d, t: seen.append((d, t)))
    assert (plain != reported).nnz == 0
    total = 400 * 399 // 2
    assert seen[-1] == (total, total)
    assert len(seen) >= 2 and all(t == total for _, t in seen)
    assert [d for d, _ in seen] == sorted(d for d, _ in seen)


def test_a_graph_that_cannot_report_gets_start_and_end(tiny2d):
    pts = np.random.default_rng(1).uniform(-2, 2, size=(30, 2))
    seen = []
    graph = visibility_graph_reporting(_FixedGraph(), pts, lambda d, t: seen.append((d, t)))
    assert seen == [(0, 435), (435, 435)]
    assert graph.shape == (30, 30)


def test_status_line_moves_inside_a_slow_graph_stage(tiny2d):
    """A 1-2 s visibility graph: the listener hears pairs done at least once a second,
    and the status line shows a partial count."""
    ctx = _context(tiny2d)
    ctx.checker = _Disc(delay=2e-4)
    events = _Events()
    ctx.listen(events)
    stream = _Tty()
    display = ProgressDisplay(stream)
    display.vcc_run_start(ctx)
    display._show("visibility")
    pts = np.random.default_rng(2).uniform(-2, 2, size=(100, 2))
    t0 = time.monotonic()
    visibility_graph_reporting(ctx.checker, pts, ctx.progress_callback("visibility", "pairs"))
    t1 = time.monotonic()
    times = [t0] + [t for t, e in events.progress if e.stage == "visibility"] + [t1]
    assert t1 - t0 > 0.8
    assert max(np.diff(times)) < 1.0, np.diff(times)
    partial = [e.done for _, e in events.progress if e.done < 4950]
    assert partial, "no report before the end"
    assert f"visibility {partial[0]:,}/4,950 pairs" in stream.getvalue()
    assert "visibility 4,950/4,950 pairs" in stream.getvalue().split("\r")[-1]


def test_a_run_shows_sampler_graph_and_inflator_progress(tiny2d):
    stream = _Tty()
    Run(load_pipeline(tiny2d), [ProgressDisplay(stream)]).execute()
    text = stream.getvalue()
    assert "| sampler 120/120 free (" in text  # K = 120 of the fixture
    assert "| visibility 7,140/7,140 pairs" in text  # 120 * 119 / 2
    assert "| coverage 1,500/1,500 free (" in text


def test_oracle_zo_reports_cliques(tiny2d):
    config = load_pipeline(
        tiny2d, ["inflator.backend=oracle-zo", "inflator.num_workers=1", "pipeline.max_iterations=1"]
    )
    stream, events = _Tty(), _Events()

    class Listen:
        @hookimpl
        def vcc_run_start(self, ctx):
            ctx.listen(events)

    result = Run(config, [ProgressDisplay(stream), Listen()]).execute()
    cliques = [e for _, e in events.progress if e.stage == "inflator"]
    assert cliques and cliques[0].done == 0 and cliques[0].unit == "cliques"
    assert cliques[0].total == len(result.records[0].clique_sizes)
    assert f"| inflator 0/{cliques[0].total} cliques" in stream.getvalue()


def test_warnings_are_printed_short_as_they_happen(tiny2d):
    ctx = _context(tiny2d)
    stream = _Tty()
    display = ProgressDisplay(stream)
    display.vcc_run_start(ctx)
    ctx.iteration = 2
    ctx.warn("inflator", "clique 4: the region misses its seed; dropped " + "x" * 300)
    text = stream.getvalue()
    line = [part for part in text.split("\r") if "warning" in part][0]
    assert line.startswith("\x1b[2Kvcc: warning: iteration 3, inflator: clique 4: the region misses")
    assert line.endswith("...\n") and len(line) < 200
    assert text.endswith("s")  # the status line is drawn again below it
    assert ctx.warnings[0].message.endswith("x" * 300)  # the record keeps the full text


def test_warnings_print_without_a_terminal_and_can_be_silenced(tiny2d):
    ctx = _context(tiny2d)
    plain, quiet = io.StringIO(), io.StringIO()
    for stream, show in ((plain, True), (quiet, False)):
        ProgressDisplay(stream, show_warnings=show).vcc_run_start(ctx)
    ctx.warn("sampler", "found only 3 of 120 free uncovered samples")
    expected = "vcc: warning: iteration 1, sampler: found only 3 of 120 free uncovered samples\n"
    assert plain.getvalue() == expected
    assert quiet.getvalue() == ""


def test_vcc_run_prints_warnings_short_then_in_full(tiny2d, tmp_path, capsys):
    from vcc_pipeline.cli import main

    # one draw per sample: ~10 % of them hit an obstacle, so the sampler warns
    args = [
        "run",
        str(tiny2d),
        "--out",
        str(tmp_path / "o"),
        "--set",
        "sampler.max_draws_factor=1",
        "--set",
        "pipeline.max_iterations=1",
    ]
    assert main(args) == 0
    captured = capsys.readouterr()
    err = captured.err
    prefix = "vcc: warning: iteration 1, sampler: found only"
    short = [line for line in err.splitlines() if line.startswith(prefix)]
    assert short, err
    import json

    warnings = json.loads((tmp_path / "o" / "summary.json").read_text())["warnings"]
    assert len(short) == len(warnings) >= 1
    head = f"vcc: {len(warnings)} warnings in this run:\n"
    assert head in err and err.index("vcc: warning:") < err.index(head)
    full = err.split(head, 1)[1].splitlines()
    assert full == [
        f"  iteration {w['iteration'] + 1}, {w['stage']} ({w['backend']}): {w['message']}" for w in warnings
    ]
    assert "the uncovered free space is too small to hit by uniform sampling" in full[0]
    assert f"; {len(warnings)} warnings; " in captured.out


def _robot_backends() -> str | None:
    """Why the robot-checker progress tests cannot run here, or None."""
    from vcc_pipeline.registry import load_registry

    registry = load_registry()
    missing = [n for n in ("drake", "fcl") if n not in registry.names("visibility")]
    if "robot" not in registry.names("scene"):
        missing.append("the 'robot' scene backend")
    return f"not registered: {', '.join(missing)}" if missing else None


@pytest.mark.skipif(_robot_backends() is not None, reason=str(_robot_backends()))
@pytest.mark.parametrize("backend, k", [("drake", 80), ("fcl", 210)])  # fcl: > 20000 pairs, workers
def test_robot_graphs_report_pairs(backend, k):
    from pathlib import Path

    from vcc_pipeline import api

    pipe = api.load(
        Path(__file__).resolve().parents[1] / "pipelines" / "flipper3.toml",
        {"visibility.backend": backend, "visibility.num_threads": 2, "inflator.backend": "oracle-zo"},
    )
    rng = np.random.default_rng(5)
    box = rng.uniform(pipe.checker.lower, pipe.checker.upper, size=(4 * k, pipe.checker.dimension))
    pts = box[pipe.check_points(box)][:k]
    seen = []
    graph = visibility_graph_reporting(pipe.checker, pts, lambda d, t: seen.append((d, t)))
    assert len(seen) >= 3, seen  # reports inside the graph, not only at the end
    assert seen[-1][0] == seen[-1][1] and all(t == seen[-1][1] for _, t in seen)
    assert [d for d, _ in seen] == sorted(d for d, _ in seen)
    assert (graph != pipe.checker.visibility_graph(pts)).nnz == 0
