"""Built-in observers: stage timing, the live progress display and progress lines.

Observers are pluggy plugins registered in the run's PluginManager. They watch stages
by wrapping the stage hooks (``@hookimpl(wrapper=True)``) and use the lifecycle hooks;
no stage knows about them.
"""

from __future__ import annotations

import os
import sys
import time
from typing import Any, TextIO

from .backends import STAGES
from .hookspecs import hookimpl

__all__ = ["PROGRESS_LOGGER", "StageTimer", "ProgressDisplay", "ProgressLines"]

#: The logger for progress on work outside a run's stages, where no run context is at
#: hand (a plugin's first fit of a robot model): INFO messages, shown by the CLI on
#: stderr unless ``--quiet``.
PROGRESS_LOGGER = "vcc_pipeline.progress"


class _AroundStages:
    """Wrappers around the six stage hooks, each delegating to ``self._around(stage)``
    (a generator that yields once, around the stage, and returns its result)."""

    @hookimpl(wrapper=True)
    def vcc_sample(self):
        return (yield from self._around("sampler"))

    @hookimpl(wrapper=True)
    def vcc_visibility_graph(self):
        return (yield from self._around("visibility"))

    @hookimpl(wrapper=True)
    def vcc_clique_cover(self):
        return (yield from self._around("clique_cover"))

    @hookimpl(wrapper=True)
    def vcc_fit_ellipsoids(self):
        return (yield from self._around("ellipsoid"))

    @hookimpl(wrapper=True)
    def vcc_inflate(self):
        return (yield from self._around("inflator"))

    @hookimpl(wrapper=True)
    def vcc_check_coverage(self):
        return (yield from self._around("coverage"))


class StageTimer(_AroundStages):
    """Wall time spent in each stage, per iteration and in total."""

    def __init__(self, start: dict[str, float] | None = None) -> None:
        self._total = {s: float((start or {}).get(s, 0.0)) for s in STAGES}
        self._iteration = {s: 0.0 for s in STAGES}

    def start_iteration(self) -> None:
        self._iteration = {s: 0.0 for s in STAGES}

    def iteration_times(self) -> dict[str, float]:
        return dict(self._iteration)

    def total_times(self) -> dict[str, float]:
        return dict(self._total)

    def _timed(self, stage: str):
        t0 = time.perf_counter()
        try:
            return (yield)
        finally:
            dt = time.perf_counter() - t0
            self._total[stage] += dt
            self._iteration[stage] += dt

    _around = _timed


class ProgressDisplay(_AroundStages):
    """One live status line on a terminal: iteration, stage and its progress inside the
    stage (pairs, cliques, draws: :meth:`RunContext.progress`), regions, coverage vs alpha.

    The line is drawn only when ``stream`` is a terminal (or ``force`` is set). With
    ``show_warnings``, each run warning is printed as it happens, in a short form, on a
    line of its own above the status line (also when ``stream`` is not a terminal).
    Where it is not a terminal, :class:`ProgressLines` shows the progress instead.
    """

    #: longest warning printed as it happens (the full text is in summary.json)
    SHORT_WARNING = 120

    def __init__(self, stream: TextIO | None = None, force: bool = False, show_warnings: bool = True) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = force or bool(getattr(self.stream, "isatty", lambda: False)())
        self.show_warnings = show_warnings
        self._ctx = None
        self._regions = 0
        self._coverage: float | None = None
        self._stage = "start"
        self._running = False
        self._detail = ""

    def _show(self, stage: str, running: bool = True) -> None:
        """``running``: a stage of iteration ``ctx.iteration`` (shown 1-based) is under
        way; otherwise show the number of finished iterations."""
        if self._stage != stage or self._running != running:
            self._detail = ""
        self._stage, self._running = stage, running
        self._draw()

    def _draw(self) -> None:
        if not self.enabled or self._ctx is None:
            return
        ctx = self._ctx
        shown = ctx.iteration + 1 if self._running else ctx.iteration
        alpha = ctx.coverage_threshold
        cov = "   -  " if self._coverage is None else f"{self._coverage:6.3f}"
        stage = f"{self._stage} {self._detail}" if self._detail else self._stage
        line = (
            f"iter {shown:3d}/{ctx.config.pipeline.max_iterations} | "
            f"{stage:<15} | regions {self._regions:4d} | coverage {cov} / {alpha:.3f} | "
            f"{ctx.elapsed():7.1f} s"
        )
        self.stream.write("\r\x1b[2K" + line[: self._width() - 1])
        self.stream.flush()

    def _width(self) -> int:
        """The terminal's width (a longer line would wrap and break the redraw)."""
        try:
            return os.get_terminal_size(self.stream.fileno()).columns
        except (AttributeError, OSError, ValueError):
            return 120

    def on_progress(self, event) -> None:
        """A :class:`~vcc_pipeline.context.StageProgress` of the stage under way."""
        if event.stage == self._stage:
            self._detail = event.text()
            self._draw()

    def on_warning(self, warning) -> None:
        """A :class:`~vcc_pipeline.context.RunWarning`: printed at once, short."""
        if not self.show_warnings:
            return
        text = " ".join(warning.message.split())
        if len(text) > self.SHORT_WARNING:
            text = text[: self.SHORT_WARNING - 3] + "..."
        clear = "\r\x1b[2K" if self.enabled else ""
        self.stream.write(
            f"{clear}vcc: warning: iteration {warning.iteration + 1}, {warning.stage}: {text}\n"
        )
        self.stream.flush()
        self._draw()

    def _around(self, stage: str):
        self._show(stage)
        return (yield)

    @hookimpl
    def vcc_run_start(self, ctx):
        self._ctx = ctx
        ctx.listen(self)
        self._show("start", running=False)

    @hookimpl
    def vcc_iteration_end(self, ctx, record, regions):
        self._regions = record.num_regions
        self._coverage = record.coverage.fraction
        self._show("done", running=False)

    @hookimpl
    def vcc_run_end(self, ctx, result):
        if result.coverage is not None:
            self._coverage = result.coverage.fraction
        self._regions = len(result.regions)
        self._show(result.terminated_by, running=False)
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()


class ProgressLines(_AroundStages):
    """One plain line per stage end and per iteration end on ``stream`` (default
    stderr), for a run whose output goes to a file or a CI log, where
    :class:`ProgressDisplay` draws nothing::

        vcc: iteration 2/50: visibility 81.3 s (7,140/7,140 pairs); regions 14, coverage 0.612 / 0.900, 140 s

    The coverage checks of an iteration (several when the last iteration is trimmed)
    are one line, before the iteration's ``done`` line; those before the first
    iteration (drawing the coverage samples) and after the loop (pruning, fresh
    coverage) have lines of their own (``start:``, ``after the loop:``). A stage that
    runs longer than ``interval_s`` (default 60 s) also gets a ``STAGE running T s
    (progress)`` line every ``interval_s`` while it reports progress (the visibility
    graph of a large K), so a log never stays silent for many minutes."""

    def __init__(self, stream: TextIO | None = None, interval_s: float = 60.0) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.interval_s = float(interval_s)
        self._stage_t0: dict[str, float] = {}
        self._last_line = 0.0
        self._ctx: Any = None
        self._phase = "start"  # "start", "iteration" or "after the loop"
        self._regions = 0
        self._coverage: float | None = None
        self._detail: dict[str, str] = {}
        self._iteration_t0 = 0.0
        self._pending = [0.0, 0]  # coverage seconds and calls not yet written

    def _write(self, what: str, iteration: int | None = None) -> None:
        ctx = self._ctx
        if ctx is None:
            return
        if self._phase == "iteration" or iteration is not None:
            shown = (ctx.iteration if iteration is None else iteration) + 1
            where = f"iteration {shown}/{ctx.config.pipeline.max_iterations}"
        else:
            where = self._phase
        cov = "-" if self._coverage is None else f"{self._coverage:.3f}"
        self.stream.write(
            f"vcc: {where}: {what}; regions {self._regions}, coverage {cov} / "
            f"{ctx.coverage_threshold:.3f}, {ctx.elapsed():.1f} s\n"
        )
        self.stream.flush()
        self._last_line = time.perf_counter()

    def _flush_coverage(self, iteration: int | None = None) -> None:
        seconds, calls = self._pending
        if calls:
            times = f", {calls} estimates" if calls > 1 else ""
            detail = self._detail.get("coverage")
            self._write(
                f"coverage {seconds:.1f} s" + (f" ({detail}{times})" if detail else f"{times}"), iteration
            )
        self._pending = [0.0, 0]

    def on_progress(self, event) -> None:
        self._detail[event.stage] = event.text()
        t0 = self._stage_t0.get(event.stage)
        now = time.perf_counter()
        finished = event.total is not None and event.done >= event.total
        if t0 is not None and not finished and now - max(t0, self._last_line) >= self.interval_s:
            self._write(f"{event.stage} running {now - t0:.1f} s ({self._detail[event.stage]})")

    def _around(self, stage: str):
        if stage != "coverage" and self._phase != "iteration":
            self._flush_coverage()
            self._phase, self._iteration_t0 = "iteration", time.perf_counter()
            self._detail.clear()
        t0 = self._stage_t0[stage] = time.perf_counter()
        try:
            out = yield
        finally:
            self._stage_t0.pop(stage, None)
        seconds = time.perf_counter() - t0
        if stage == "coverage":
            self._pending[0] += seconds
            self._pending[1] += 1
            if self._phase == "start":
                self._flush_coverage()
        else:
            detail = self._detail.pop(stage, "")
            self._write(f"{stage} {seconds:.1f} s" + (f" ({detail})" if detail else ""))
        return out

    @hookimpl
    def vcc_run_start(self, ctx):
        self._ctx = ctx
        ctx.listen(self)

    @hookimpl
    def vcc_iteration_end(self, ctx, record, regions):
        self._regions = record.num_regions
        self._coverage = record.coverage.fraction
        self._flush_coverage(record.iteration)
        took = time.perf_counter() - self._iteration_t0
        self._write(f"done in {took:.1f} s, {record.num_new_regions} new regions", record.iteration)
        self._phase = "after the loop"

    @hookimpl
    def vcc_run_end(self, ctx, result):
        if result.coverage is not None:
            self._coverage = result.coverage.fraction
        self._regions = len(result.regions)
        if self._ctx is not None:
            self._phase = "after the loop" if self._phase == "iteration" else self._phase
            self._flush_coverage()
