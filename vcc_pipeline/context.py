"""The run context handed to every stage and observer."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from .backends import STAGES

if TYPE_CHECKING:
    from .checker import CollisionChecker
    from .config import PipelineConfig

log = logging.getLogger("vcc_pipeline")
T = TypeVar("T")

__all__ = ["RunContext", "RunWarning", "StageProgress", "ProgressCallback"]

#: ``callback(done, total)``: what a loop without a run context reports (e.g. a checker's
#: visibility graph); :meth:`RunContext.progress_callback` makes one.
ProgressCallback = Callable[[int, "int | None"], None]

#: Shortest interval between two progress notifications of one stage (seconds).
PROGRESS_INTERVAL_S = 0.2


@dataclass(frozen=True)
class StageProgress:
    """How far the stage under way has got: ``done`` of ``total`` (None: unknown) ``unit``."""

    stage: str
    done: int
    total: int | None
    unit: str
    iteration: int

    def text(self) -> str:
        """``12,345/124,750 pairs`` (or ``12,345 draws`` without a total)."""
        of = f"/{self.total:,}" if self.total is not None else ""
        return f"{self.done:,}{of} {self.unit}".rstrip()


@dataclass(frozen=True)
class RunWarning:
    """A recorded, non-fatal problem (e.g. a clique that could not be inflated)."""

    iteration: int
    stage: str
    backend: str
    message: str

    def as_dict(self) -> dict:
        return {
            "iteration": self.iteration,
            "stage": self.stage,
            "backend": self.backend,
            "message": self.message,
        }


@dataclass
class RunContext:
    """What stages may use: configuration, scene, checker, random streams, warnings.

    ``scene`` is the scene backend's object and ``checker`` the visibility backend's
    checker built on it; :meth:`view` gives other backends' checkers on the same scene.
    ``iteration`` counts from 0 and is advanced by the runner. Random streams are
    derived from (seed, iteration, stage), so a stage's draws do not depend on how
    much randomness other stages used: same pipeline and seed give the same regions.
    """

    config: PipelineConfig
    checker: CollisionChecker
    run_id: str = ""
    iteration: int = 0
    started_at: float = field(default_factory=time.monotonic)
    warnings: list[RunWarning] = field(default_factory=list)
    scene: Any = None
    _memo: dict[Hashable, Any] = field(default_factory=dict, repr=False)
    _listeners: list[Any] = field(default_factory=list, repr=False)
    _last_progress: dict[str, float] = field(default_factory=dict, repr=False)

    def listen(self, listener: Any) -> None:
        """Register an observer for live events: its optional ``on_progress(StageProgress)``
        and ``on_warning(RunWarning)`` methods are called as they happen."""
        self._listeners.append(listener)

    def progress(self, stage: str, done: int, total: int | None = None, unit: str = "") -> None:
        """Report that ``stage`` has done ``done`` of ``total`` ``unit`` (e.g. pairs).

        Cheap to call in a loop: listeners hear at most one report per stage every
        0.2 s, plus every report with ``done >= total`` (the end of the loop)."""
        if not self._listeners:
            return
        now = time.monotonic()
        finished = total is not None and done >= total
        if not finished and now - self._last_progress.get(stage, -1e9) < PROGRESS_INTERVAL_S:
            return
        self._last_progress[stage] = now
        event = StageProgress(stage, int(done), None if total is None else int(total), unit, self.iteration)
        for listener in self._listeners:
            notify = getattr(listener, "on_progress", None)
            if notify is not None:
                notify(event)

    def progress_callback(self, stage: str, unit: str) -> ProgressCallback:
        """``callback(done, total)`` reporting ``stage``'s progress in ``unit``, for code
        that has no run context (a checker's visibility graph, a sampling helper)."""

        def report(done: int, total: int | None = None) -> None:
            self.progress(stage, done, total, unit)

        return report

    def memo(self, key: Hashable, make: Callable[[], T]) -> T:
        """``make()``, computed once per run for ``key`` (the per-run cache for stages:
        derived data of the scene or checker that stays valid for the whole run)."""
        if key not in self._memo:
            self._memo[key] = make()
        return self._memo[key]

    def view(self, visibility_backend: str, params: Any = None) -> CollisionChecker:
        """The checker of another visibility backend on this run's scene (built once
        per run; the run's own checker for its own backend and parameters). Lets, e.g.,
        an inflator use Drake's exact plant while the graph uses a faster checker."""
        from .scenes import build_checker

        choice = self.config.choice("visibility", visibility_backend, params)
        if choice is self.config.stages["visibility"]:
            return self.checker
        return self.memo(
            ("view", visibility_backend, choice.params),
            lambda: build_checker(self.config, self.scene, choice),
        )

    @property
    def exact_view_name(self) -> str | None:
        """The visibility backend that answers exactly where the run's checker is
        conservative (its backend's ``Backend.exact_view``, e.g. ``spheres`` ->
        ``drake``); None when the run's checker is exact itself (or the context has no
        visibility choice: a hand-made context around a checker)."""
        choice = self.config.stages.get("visibility")
        return None if choice is None else choice.registered.spec.exact_view

    def exact_checker(self) -> CollisionChecker:
        """The checker of the real geometry: the exact view when the run's checker is
        conservative, else the run's checker (so exact pipelines are unchanged)."""
        name = self.exact_view_name
        return self.checker if name is None else self.view(name)

    def sampling_checker(self, base: CollisionChecker) -> CollisionChecker:
        """``base`` for drawing free samples: itself, or with ``pipeline.sample_clearance``
        its free points must also clear the exact geometry by that much (built once;
        a hand-made context whose config has no ``pipeline`` keys samples with ``base``)."""
        pipeline = getattr(self.config, "pipeline", None)
        if pipeline is None or pipeline.sample_clearance == 0:
            return base
        from .checker import ClearanceFilter
        from .scenes import clearance_checker

        name = self.exact_view_name
        exact = self.config.stages["visibility"] if name is None else self.config.choice("visibility", name)
        clear = self.memo(("clearance",), lambda: clearance_checker(self.config, exact))
        return self.memo(("clearance", id(base)), lambda: ClearanceFilter(base, clear))

    @property
    def seed(self) -> int:
        return self.config.seed

    @property
    def dimension(self) -> int:
        return self.checker.dimension

    @property
    def coverage_threshold(self) -> float:
        return self.config.coverage_threshold

    def rng(self, stage: str, *stream: int) -> np.random.Generator:
        """A generator for ``stage`` in the current iteration; ``stream`` adds keys
        for independent sub-streams (e.g. one per clique)."""
        key = [self.config.seed, self.iteration, STAGES.index(stage), *stream]
        return np.random.default_rng(np.random.SeedSequence(key))

    def run_rng(self, stage: str, *stream: int) -> np.random.Generator:
        """A generator for ``stage`` that does not depend on the iteration (for draws
        made once per run, such as a fixed set of coverage samples)."""
        key = [self.config.seed, 2**31 - 1, STAGES.index(stage), *stream]
        return np.random.default_rng(np.random.SeedSequence(key))

    def elapsed(self) -> float:
        return time.monotonic() - self.started_at

    def warn(self, stage: str, message: str) -> None:
        """Record a non-fatal problem; it goes to the log and to ``summary.json``."""
        backend = self.config.stages[stage].backend if stage in self.config.stages else ""
        w = RunWarning(self.iteration, stage, backend, message)
        self.warnings.append(w)
        log.warning("iteration %d, %s (%s): %s", self.iteration, stage, backend, message)
        for listener in self._listeners:
            notify = getattr(listener, "on_warning", None)
            if notify is not None:
                notify(w)
