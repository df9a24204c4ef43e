"""Algorithm 1 of the paper, one hook call per stage.

:class:`Run` loads the scene through the visibility backend, instantiates the chosen
backend of every stage, registers them with the run's observers in a fresh
PluginManager and iterates until the coverage backend is satisfied, ``max_iterations``
is reached or ``time_limit_s`` has passed (checked between iterations). However the run
stops, ``vcc_run_end`` is called with everything computed so far.
"""

from __future__ import annotations

import time
import uuid
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
import pluggy
import scipy.sparse as sp

from . import hookspecs
from .backends import STAGES, adapter_for
from .checker import CollisionChecker
from .config import PipelineConfig
from .context import RunContext, Warning_
from .errors import InputError, SceneError, StageError
from .geometry import CoverageEstimate, Ellipsoid, Region
from .observers import StageTimer

__all__ = ["Run", "RunResult", "IterationRecord", "load_checker"]

TERMINATIONS = ("coverage", "iteration_limit", "time_limit", "interrupted", "error")


@dataclass(frozen=True)
class IterationRecord:
    """What one Algorithm-1 iteration did."""

    iteration: int
    num_samples: int
    num_edges: int
    clique_sizes: list[int]
    num_new_regions: int
    num_regions: int
    coverage: CoverageEstimate
    stage_time_s: dict[str, float]
    elapsed_s: float

    def as_dict(self) -> dict:
        return {
            "iteration": self.iteration,
            "num_samples": self.num_samples,
            "num_edges": self.num_edges,
            "clique_sizes": self.clique_sizes,
            "num_new_regions": self.num_new_regions,
            "num_regions": self.num_regions,
            "coverage": self.coverage.fraction,
            "coverage_lower_bound": self.coverage.lower_bound,
            "stage_time_s": self.stage_time_s,
            "elapsed_s": self.elapsed_s,
        }


@dataclass
class RunResult:
    """Everything a run produced, however it stopped."""

    regions: list[Region]
    coverage: CoverageEstimate | None
    iterations: int
    terminated_by: str
    wall_time_s: float
    stage_time_s: dict[str, float]
    records: list[IterationRecord] = field(default_factory=list)
    warnings: list[Warning_] = field(default_factory=list)
    error: str | None = None


def load_checker(config: PipelineConfig) -> CollisionChecker:
    """Load the scene with the pipeline's visibility backend (raises SceneError)."""
    choice = config.stages["visibility"]
    backend = choice.instantiate()
    try:
        checker = backend.load_scene(config.scene_file, config.scene_options)
    except InputError:
        raise
    except Exception as exc:
        raise SceneError(
            f"{config.scene_file}: the {choice.backend!r} backend could not load the "
            f"scene: {type(exc).__name__}: {exc}"
        ) from exc
    if not isinstance(checker, CollisionChecker):
        raise StageError("visibility", choice.backend, "load_scene did not return a CollisionChecker")
    return checker


class Run:
    """One run of a validated pipeline.

    ``observers`` are extra pluggy plugins (progress display, result writer) registered
    beside the stage backends and the tracers the pipeline's ``[trace]`` switches on.
    ``checker`` may be given to reuse a loaded scene; ``run_id`` names the run (a
    random hex id by default).
    """

    def __init__(
        self,
        config: PipelineConfig,
        observers: Iterable[object] = (),
        checker: CollisionChecker | None = None,
        run_id: str | None = None,
    ) -> None:
        self.config = config
        self.observers = list(observers)
        self.checker = checker
        self.run_id = run_id or uuid.uuid4().hex

    def execute(self) -> RunResult:
        config = self.config
        checker = self.checker if self.checker is not None else load_checker(config)
        ctx = RunContext(config=config, checker=checker, run_id=self.run_id)
        timer = StageTimer()
        pm = pluggy.PluginManager(hookspecs.PROJECT)
        pm.add_hookspecs(hookspecs)
        for stage in STAGES:
            choice = config.stages[stage]
            backend = choice.instantiate() if stage != "visibility" else None
            pm.register(adapter_for(stage, backend, choice.backend), name=f"stage:{stage}")
        pm.register(timer, name="stage-timer")
        for name, choice in config.trace.items():
            pm.register(choice.instantiate(), name=f"tracer:{name}")
        for i, obs in enumerate(self.observers):
            pm.register(obs, name=f"observer:{i}:{type(obs).__name__}")
        pm.check_pending()
        hook = pm.hook

        regions: list[Region] = []
        records: list[IterationRecord] = []
        coverage: CoverageEstimate | None = None
        terminated_by = "error"
        error: str | None = None
        n = checker.dimension
        limit = config.pipeline.time_limit_s
        try:
            hook.vcc_run_start(ctx=ctx)
            coverage = self._coverage(hook, ctx, regions)
            while True:
                if coverage.satisfied:
                    terminated_by = "coverage"
                    break
                if ctx.iteration >= config.pipeline.max_iterations:
                    terminated_by = "iteration_limit"
                    break
                if limit is not None and ctx.elapsed() >= limit:
                    terminated_by = "time_limit"
                    break
                timer.start_iteration()
                points = _check_points(hook.vcc_sample(ctx=ctx, regions=regions), n, config)
                graph = _check_graph(hook.vcc_visibility_graph(ctx=ctx, points=points), points, config)
                cliques = _check_cliques(
                    hook.vcc_clique_cover(ctx=ctx, graph=graph, points=points), points, config
                )
                if not cliques:
                    ctx.warn("clique_cover", "no clique of at least min_clique_size vertices")
                ellipsoids = _check_ellipsoids(
                    hook.vcc_fit_ellipsoids(ctx=ctx, points=points, cliques=cliques),
                    cliques, n, config,
                ) if cliques else []
                new = _check_regions(
                    hook.vcc_inflate(ctx=ctx, ellipsoids=ellipsoids, points=points, regions=regions),
                    n, config,
                ) if ellipsoids else []
                regions.extend(new)
                coverage = self._coverage(hook, ctx, regions)
                record = IterationRecord(
                    iteration=ctx.iteration,
                    num_samples=int(points.shape[0]),
                    num_edges=int(graph.nnz // 2),
                    clique_sizes=[int(len(c)) for c in cliques],
                    num_new_regions=len(new),
                    num_regions=len(regions),
                    coverage=coverage,
                    stage_time_s=timer.iteration_times(),
                    elapsed_s=ctx.elapsed(),
                )
                records.append(record)
                ctx.iteration += 1
                hook.vcc_iteration_end(ctx=ctx, record=record, regions=regions)
        except KeyboardInterrupt:
            terminated_by = "interrupted"
        except Exception as exc:
            terminated_by = "error"
            error = f"{type(exc).__name__}: {exc}"
            raise
        finally:
            result = RunResult(
                regions=regions,
                coverage=coverage,
                iterations=len(records),
                terminated_by=terminated_by,
                wall_time_s=ctx.elapsed(),
                stage_time_s=timer.total_times(),
                records=records,
                warnings=ctx.warnings,
                error=error,
            )
            hook.vcc_run_end(ctx=ctx, result=result)
        return result

    @staticmethod
    def _coverage(hook, ctx: RunContext, regions: list[Region]) -> CoverageEstimate:
        cov = hook.vcc_check_coverage(ctx=ctx, regions=regions)
        if not isinstance(cov, CoverageEstimate):
            raise StageError(
                "coverage", ctx.config.stages["coverage"].backend,
                f"returned {type(cov).__name__}, expected CoverageEstimate",
            )
        return cov


# -- contract checks at the hook boundary ----------------------------------------------
def _fail(config: PipelineConfig, stage: str, message: str) -> StageError:
    return StageError(stage, config.stages[stage].backend, message)


def _check_points(points, n: int, config) -> np.ndarray:
    if not isinstance(points, np.ndarray) or points.ndim != 2 or points.shape[1] != n:
        shape = getattr(points, "shape", type(points).__name__)
        raise _fail(config, "sampler", f"returned {shape}, expected an array of shape (K, {n})")
    if not np.all(np.isfinite(points)):
        raise _fail(config, "sampler", "returned non-finite configurations")
    return points.astype(float, copy=False)


def _check_graph(graph, points: np.ndarray, config) -> sp.csr_array:
    k = points.shape[0]
    if not sp.issparse(graph) or graph.shape != (k, k):
        shape = getattr(graph, "shape", type(graph).__name__)
        raise _fail(config, "visibility", f"returned {shape}, expected a sparse {k} x {k} matrix")
    return sp.csr_array(graph, dtype=bool)


def _check_cliques(cliques, points: np.ndarray, config) -> list[np.ndarray]:
    k = points.shape[0]
    out = []
    for c in cliques:
        c = np.asarray(c)
        if c.ndim != 1 or c.dtype.kind not in "iu" or (c.size and (c.min() < 0 or c.max() >= k)):
            raise _fail(config, "clique_cover", f"returned a clique that is not indices into the {k} points")
        out.append(c.astype(int))
    return out


def _check_ellipsoids(ellipsoids, cliques, n: int, config) -> list[Ellipsoid]:
    if len(ellipsoids) != len(cliques):
        raise _fail(config, "ellipsoid", f"returned {len(ellipsoids)} ellipsoids for {len(cliques)} cliques")
    for e in ellipsoids:
        if not isinstance(e, Ellipsoid) or e.center.shape != (n,) or e.matrix.shape != (n, n):
            raise _fail(config, "ellipsoid", f"returned {e!r}, expected Ellipsoid of dimension {n}")
        if not (np.all(np.isfinite(e.center)) and np.all(np.isfinite(e.matrix))):
            raise _fail(config, "ellipsoid", "returned a non-finite ellipsoid")
    return list(ellipsoids)


def _check_regions(regions, n: int, config) -> list[Region]:
    out = []
    for r in regions:
        if not isinstance(r, Region) or r.dimension != n:
            raise _fail(config, "inflator", f"returned {r!r}, expected Region of dimension {n}")
        if not (np.all(np.isfinite(r.A)) and np.all(np.isfinite(r.b))):
            raise _fail(config, "inflator", "returned a region with non-finite A or b")
        out.append(r)
    return out
