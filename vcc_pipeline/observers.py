"""Built-in observers: stage timing and the live progress display.

Observers are pluggy plugins registered in the run's PluginManager. They watch stages
by wrapping the stage hooks (``@hookimpl(wrapper=True)``) and use the lifecycle hooks;
no stage knows about them.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

from .backends import STAGES
from .hookspecs import hookimpl

__all__ = ["StageTimer", "ProgressDisplay"]


class StageTimer:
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

    @hookimpl(wrapper=True)
    def vcc_sample(self):
        return (yield from self._timed("sampler"))

    @hookimpl(wrapper=True)
    def vcc_visibility_graph(self):
        return (yield from self._timed("visibility"))

    @hookimpl(wrapper=True)
    def vcc_clique_cover(self):
        return (yield from self._timed("clique_cover"))

    @hookimpl(wrapper=True)
    def vcc_fit_ellipsoids(self):
        return (yield from self._timed("ellipsoid"))

    @hookimpl(wrapper=True)
    def vcc_inflate(self):
        return (yield from self._timed("inflator"))

    @hookimpl(wrapper=True)
    def vcc_check_coverage(self):
        return (yield from self._timed("coverage"))


class ProgressDisplay:
    """One live status line on a terminal: iteration, stage, regions, coverage vs alpha.

    Writes nothing unless ``stream`` is a terminal (or ``force`` is set).
    """

    def __init__(self, stream: TextIO | None = None, force: bool = False) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = force or bool(getattr(self.stream, "isatty", lambda: False)())
        self._ctx = None
        self._regions = 0
        self._coverage: float | None = None

    def _show(self, stage: str, running: bool = True) -> None:
        """``running``: a stage of iteration ``ctx.iteration`` (shown 1-based) is under
        way; otherwise show the number of finished iterations."""
        if not self.enabled or self._ctx is None:
            return
        ctx = self._ctx
        shown = ctx.iteration + 1 if running else ctx.iteration
        alpha = ctx.coverage_threshold
        cov = "   -  " if self._coverage is None else f"{self._coverage:6.3f}"
        line = (
            f"iter {shown:3d}/{ctx.config.pipeline.max_iterations} | "
            f"{stage:<15} | regions {self._regions:4d} | coverage {cov} / {alpha:.3f} | "
            f"{ctx.elapsed():7.1f} s"
        )
        self.stream.write("\r\x1b[2K" + line)
        self.stream.flush()

    def _around(self, stage: str):
        self._show(stage)
        return (yield)

    @hookimpl
    def vcc_run_start(self, ctx):
        self._ctx = ctx
        self._show("start", running=False)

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
