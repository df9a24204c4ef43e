"""Algorithm 1 of the paper, one hook call per stage.

:class:`Run` loads the scene (:func:`vcc_pipeline.scenes.load`), instantiates the chosen
backend of every stage, registers them with the run's observers in a fresh
PluginManager and iterates until the coverage backend is satisfied, ``max_iterations``
is reached or ``time_limit_s`` has passed (checked between iterations). However the run
stops, ``vcc_run_end`` is called with everything computed so far.
"""

from __future__ import annotations

import contextlib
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
from .context import RunContext, RunWarning
from .errors import InputError, StageError
from .geometry import CoverageEstimate, Ellipsoid, Region
from .observers import StageTimer
from .polytope import is_bounded
from .repair import repair_regions, repair_summary
from .scenes import instantiate, load, load_checker
from .workers import executor_scope

__all__ = [
    "Run",
    "RunState",
    "RunResult",
    "IterationRecord",
    "load_checker",
    "final_collision_check",
    "FINAL_CHECK_SAMPLES",
]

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
    num_trimmed_regions: int = 0  # regions inflated but not kept (trim_last_iteration)
    #: what the region repair did (vcc_pipeline.repair.repair_regions); None when off
    region_repair: dict | None = None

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
            "coverage_samples": self.coverage.num_samples,
            "stage_time_s": self.stage_time_s,
            "elapsed_s": self.elapsed_s,
            "num_trimmed_regions": self.num_trimmed_regions,
            "region_repair": self.region_repair,
        }

    @classmethod
    def from_dict(cls, d: dict) -> IterationRecord:
        cov = CoverageEstimate(d["coverage"], d["coverage_lower_bound"], d["coverage_samples"], False)
        return cls(
            iteration=d["iteration"],
            num_samples=d["num_samples"],
            num_edges=d["num_edges"],
            clique_sizes=list(d["clique_sizes"]),
            num_new_regions=d["num_new_regions"],
            num_regions=d["num_regions"],
            coverage=cov,
            stage_time_s=dict(d["stage_time_s"]),
            elapsed_s=d["elapsed_s"],
            num_trimmed_regions=d.get("num_trimmed_regions", 0),
            region_repair=d.get("region_repair"),
        )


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
    warnings: list[RunWarning] = field(default_factory=list)
    error: str | None = None
    analysis: dict = field(default_factory=dict)  # after the run (vcc_pipeline.analysis)
    #: the run's own final collision check of its regions (:func:`final_collision_check`);
    #: None when the run was interrupted or failed
    final_check: dict | None = None


#: ``ctx.rng("inflator", REPAIR_STREAM, BRIDGE_STREAM, k)``: the repair of the k-th bridge
BRIDGE_STREAM = 1
#: Samples per region in the final collision check of a run (``vcc verify`` does more).
FINAL_CHECK_SAMPLES = 200


def final_collision_check(
    regions: list[Region], checker: CollisionChecker, seed: int, samples: int = FINAL_CHECK_SAMPLES
) -> dict:
    """A cheap look for collisions inside each region: ``samples`` points per region,
    about uniform (hit-and-run, :func:`vcc_pipeline.verify.uniform_in_polytope`),
    checked with ``checker``. Returns ``regions_in_collision``, ``samples_per_region``
    and each region's ``collision_fractions`` (None where the region has no interior)."""
    from .verify import uniform_in_polytope

    rng = np.random.default_rng(np.random.SeedSequence([seed, 0xF17A1]))
    fractions: list[float | None] = []
    for region in regions:
        try:
            pts = uniform_in_polytope(region, samples, rng)
        except ValueError:
            fractions.append(None)
            continue
        fractions.append(float((~checker.check_points(pts)).mean()))
    return {
        "regions_in_collision": sum(1 for f in fractions if f),
        "num_regions": len(regions),
        "samples_per_region": samples,
        "collision_fractions": fractions,
    }


@dataclass
class RunState:
    """Everything needed to continue a run after its last finished iteration.

    Every random stream is derived from (seed, iteration, stage), so no generator state
    needs saving: a run resumed from a state continues exactly as the uninterrupted run.
    """

    regions: list[Region] = field(default_factory=list)
    records: list[IterationRecord] = field(default_factory=list)
    warnings: list[RunWarning] = field(default_factory=list)
    elapsed_s: float = 0.0
    stage_time_s: dict[str, float] = field(default_factory=dict)

    @property
    def iteration(self) -> int:
        return len(self.records)


class Run:
    """One run of a validated pipeline.

    ``observers`` are extra pluggy plugins (progress display, result writer) registered
    beside the stage backends and the tracers the pipeline's ``[trace]`` switches on.
    ``checker`` (and ``scene``, the scene object it was built on) may be given to reuse
    a loaded scene; ``run_id`` names the run (a
    random hex id by default); ``resume`` continues from a checkpointed state.

    Faults: a stage that raises is retried once; the ellipsoid and inflator stages are
    then retried clique by clique, skipping the cliques that fail. A result that breaks
    the stage's contract is rejected at the hook boundary, naming the backend: a bad
    region or ellipsoid is dropped with a warning, a malformed batch stops the run.
    Every problem is recorded in the run's warnings.
    """

    def __init__(
        self,
        config: PipelineConfig,
        observers: Iterable[object] = (),
        checker: CollisionChecker | None = None,
        run_id: str | None = None,
        resume: RunState | None = None,
        scene: object | None = None,
    ) -> None:
        self.config = config
        self.observers = list(observers)
        self.checker = checker
        self.scene = scene
        self.run_id = run_id or uuid.uuid4().hex
        self.resume = resume
        self._backends: dict[str, object] = {}

    def _plugin_manager(self, timer: StageTimer) -> pluggy.PluginManager:
        config = self.config
        pm = pluggy.PluginManager(hookspecs.PROJECT)
        pm.add_hookspecs(hookspecs)
        for stage in STAGES:
            choice = config.stages[stage]
            backend = instantiate(choice)
            self._backends[stage] = backend
            pm.register(adapter_for(stage, backend, choice.backend), name=f"stage:{stage}")
        pm.register(timer, name="stage-timer")
        for name, trace in config.trace.items():
            pm.register(trace.instantiate(), name=f"tracer:{name}")
        for i, obs in enumerate(self.observers):
            pm.register(obs, name=f"observer:{i}:{type(obs).__name__}")
        pm.check_pending()
        return pm

    def execute(self) -> RunResult:
        # the backends' worker pools run where [pipeline] executor says (local or Ray)
        pipeline = self.config.pipeline
        with executor_scope(pipeline.executor, pipeline.address, config=self.config, scene=self.scene):
            return self._execute()

    def _execute(self) -> RunResult:
        config = self.config
        if self.checker is None:
            loaded = load(config)
            checker, scene = loaded.checker, loaded.scene
        else:
            checker, scene = self.checker, self.scene
        state = self.resume or RunState()
        timer = StageTimer(state.stage_time_s)
        hook = self._plugin_manager(timer).hook  # before the clock starts: tracers import here
        ctx = RunContext(
            config=config,
            checker=checker,
            run_id=self.run_id,
            iteration=state.iteration,
            warnings=list(state.warnings),
            scene=scene,
        )
        ctx.started_at -= state.elapsed_s
        self._check_inputs(ctx)
        regions = list(state.regions)
        records = list(state.records)
        coverage: CoverageEstimate | None = None
        terminated_by = "error"
        error: str | None = None
        analysis: dict = {}
        try:
            hook.vcc_run_start(ctx=ctx)
            coverage = self._coverage(hook, ctx, regions)
            while (reason := self._stop_reason(ctx, coverage)) is None:
                coverage = self._next_iteration(hook, ctx, timer, regions, records)
            terminated_by = reason
            regions, coverage, analysis = self._after_run(hook, ctx, regions, coverage)
            analysis["region_repair"] = repair_summary(records, analysis.get("bridge"))
        except KeyboardInterrupt:
            terminated_by = "interrupted"
        except Exception as exc:
            terminated_by = "error"
            error = f"{type(exc).__name__}: {exc}"
            raise
        finally:
            final = None
            if terminated_by in ("coverage", "iteration_limit", "time_limit"):
                final = self._final_check(ctx, regions)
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
                analysis=analysis,
                final_check=final,
            )
            hook.vcc_run_end(ctx=ctx, result=result)
            self._close_backends(ctx)
        return result

    def _close_backends(self, ctx: RunContext) -> None:
        """Stop what the stage backends started (worker processes): a process that runs
        many pipelines (``vcc ablate``, benchmarks) would otherwise keep every run's
        workers until it exits. A backend that fails to close is a warning."""
        for stage, backend in self._backends.items():
            close = getattr(backend, "close", None)
            if callable(close):
                try:
                    close()
                except Exception as exc:  # the run is over: report, do not fail it
                    ctx.warn(stage, f"closing the backend failed: {type(exc).__name__}: {exc}")

    @staticmethod
    def _stop_reason(ctx: RunContext, coverage: CoverageEstimate) -> str | None:
        """Why the run stops before another iteration (a ``terminated_by``), or None."""
        p = ctx.config.pipeline
        if reached(ctx, coverage):
            return "coverage"
        if ctx.iteration >= p.max_iterations:
            return "iteration_limit"
        if p.time_limit_s is not None and ctx.elapsed() >= p.time_limit_s:
            return "time_limit"
        return None

    def _next_iteration(
        self, hook, ctx: RunContext, timer: StageTimer, regions: list[Region], records: list[IterationRecord]
    ) -> CoverageEstimate:
        """One Algorithm-1 iteration: its regions appended to ``regions`` (the last one
        trimmed to what alpha needs), its record to ``records``; returns the coverage."""
        timer.start_iteration()
        record, new = self._iteration(hook, ctx, regions)
        before = len(regions)
        regions.extend(new)
        coverage = self._coverage(hook, ctx, regions)
        trimmed = 0
        if reached(ctx, coverage) and ctx.config.pipeline.trim_last_iteration and len(new) > 1:
            coverage, trimmed = self._trim(hook, ctx, regions, before)
        done = IterationRecord(
            **{
                **record,
                "num_new_regions": len(new) - trimmed,
                "num_regions": len(regions),
                "coverage": coverage,
                "stage_time_s": timer.iteration_times(),
                "elapsed_s": ctx.elapsed(),
                "num_trimmed_regions": trimmed,
            }
        )
        records.append(done)
        ctx.iteration += 1
        hook.vcc_iteration_end(ctx=ctx, record=done, regions=regions)
        return coverage

    @staticmethod
    def _final_check(ctx: RunContext, regions: list[Region]) -> dict | None:
        """The final check, on the real geometry: the exact view where the run's checker
        is conservative (a conservative checker would report collisions that are not
        there), the run's checker where that view cannot be built."""
        name, checker = ctx.config.stages["visibility"].backend, ctx.checker
        if ctx.exact_view_name is not None:
            with contextlib.suppress(InputError):  # e.g. its library missing: the run's
                name, checker = ctx.exact_view_name, ctx.exact_checker()
        try:
            return {**final_collision_check(regions, checker, ctx.seed), "checker": name}
        except Exception as exc:  # a report, not part of the result: never fail the run
            ctx.warn("coverage", f"final collision check failed: {type(exc).__name__}: {exc}")
            return None

    def _iteration(self, hook, ctx: RunContext, regions: list[Region]) -> tuple[dict, list[Region]]:
        """One Algorithm-1 iteration: the new regions and the record's first fields."""
        config, n = self.config, ctx.dimension
        points = _check_points(
            self._retrying(ctx, "sampler", lambda: hook.vcc_sample(ctx=ctx, regions=regions)), n, config
        )
        graph = _check_graph(
            self._retrying(ctx, "visibility", lambda: hook.vcc_visibility_graph(ctx=ctx, points=points)),
            points,
            config,
        )
        cliques = _check_cliques(
            self._retrying(
                ctx, "clique_cover", lambda: hook.vcc_clique_cover(ctx=ctx, graph=graph, points=points)
            ),
            points,
            config,
        )
        record = {
            "iteration": ctx.iteration,
            "num_samples": int(points.shape[0]),
            "num_edges": int(graph.nnz // 2),
            "clique_sizes": [int(len(c)) for c in cliques],
        }
        if not cliques:
            ctx.warn("clique_cover", "no clique of at least min_clique_size vertices")
            return record, []
        fitted = self._per_clique(
            ctx,
            "ellipsoid",
            cliques,
            lambda batch: _check_ellipsoids(
                ctx, hook.vcc_fit_ellipsoids(ctx=ctx, points=points, cliques=batch), batch
            ),
        )
        ellipsoids = [e for e in fitted if e is not None]
        if not ellipsoids:
            return record, []
        grown = self._per_clique(
            ctx,
            "inflator",
            ellipsoids,
            lambda batch: [hook.vcc_inflate(ctx=ctx, ellipsoids=batch, points=points, regions=regions)],
            batched_result=True,
        )
        new = _check_regions(ctx, [r for group in grown for r in group])
        new, record["region_repair"] = self._repair(ctx, new, ellipsoids, points, len(regions))
        return record, new

    def _repair(self, ctx: RunContext, new: list[Region], ellipsoids, points, first: int, stream=()):
        """``pipeline.region_repair_samples``: the new regions cut free of the collisions
        the exact checker finds in them (:func:`vcc_pipeline.repair.repair_regions`),
        keeping the clique points when the inflator's ``containment`` is on. A failure
        of the repair (its checker raising) is a warning; the regions stay as grown."""
        containment = bool(getattr(ctx.config.stages["inflator"].params, "containment", False))
        try:
            return repair_regions(
                ctx, new, ellipsoids, points, containment=containment, first_index=first, stream=stream
            )
        except (KeyboardInterrupt, InputError):
            raise
        except Exception as exc:
            ctx.warn("inflator", f"region repair failed: {type(exc).__name__}: {exc}; regions kept as grown")
            return new, None

    def _check_inputs(self, ctx: RunContext) -> None:
        check_backend_inputs(self._backends.values(), ctx)

    def _after_run(self, hook, ctx: RunContext, regions: list[Region], coverage):
        """Bridging (``pipeline.bridge``), pruning (``pipeline.prune``) and the
        fresh-sample measures of the final regions."""
        from .analysis import after_run

        report = None
        if ctx.config.pipeline.bridge != "none" and len(regions) > 1:
            regions, report = self._bridge(hook, ctx, regions)
            coverage = self._coverage(hook, ctx, regions) if report["bridges"] else coverage
        regions, coverage, out = after_run(
            ctx,
            regions,
            coverage,
            lambda rs: self._coverage(hook, ctx, rs),
            sampler=self._backends.get("sampler"),
            coverage_backend=self._backends.get("coverage"),
        )
        if report is not None:
            out["bridge"] = report
        return regions, coverage, out

    def _bridge(self, hook, ctx: RunContext, regions: list[Region]):
        """``pipeline.bridge``: regions grown by the run's inflator around free segments
        between components (:mod:`vcc_pipeline.bridge`)."""
        from .analysis import analysis_samples
        from .bridge import bridge

        samples, _ = analysis_samples(ctx, self._backends.get("coverage"))

        def inflate(ellipsoids, points, known):
            try:
                grown = hook.vcc_inflate(ctx=ctx, ellipsoids=ellipsoids, points=points, regions=known)
            except (KeyboardInterrupt, InputError):
                raise
            except Exception as exc:  # a bridge is an extra: its failure is a warning
                ctx.warn(
                    "inflator", f"bridge: {_who(self.config, 'inflator')} raised {type(exc).__name__}: {exc}"
                )
                return []
            new = _check_regions(ctx, list(grown or []))
            done = len(repairs)
            new, report = self._repair(ctx, new, ellipsoids, points, len(known), (BRIDGE_STREAM, done))
            repairs.append(report)
            return new

        repairs: list[dict | None] = []
        regions, report = bridge(ctx, regions, samples, inflate)
        if any(r is not None for r in repairs):
            report["region_repair"] = [r for r in repairs if r is not None]
        return regions, report

    def _retrying(self, ctx: RunContext, stage: str, call):
        """``call()``, retried once when it raises; a second failure stops the run."""
        try:
            return call()
        except (KeyboardInterrupt, InputError, StageError):
            raise
        except Exception as exc:
            ctx.warn(stage, f"{_who(self.config, stage)} raised {type(exc).__name__}: {exc}; retrying once")
        try:
            return call()
        except (KeyboardInterrupt, InputError, StageError):
            raise
        except Exception as exc:
            raise _fail(self.config, stage, f"raised twice: {type(exc).__name__}: {exc}") from exc

    def _per_clique(self, ctx: RunContext, stage: str, items: list, call, batched_result=False) -> list:
        """``call(items)`` for the whole batch; if it raises, ``call([item])`` for each
        item, skipping those that raise. Returns one entry per item (``None`` for a
        skipped one), or with ``batched_result`` one list per successful call."""
        try:
            return call(items)
        except (KeyboardInterrupt, InputError):
            raise
        except Exception as exc:
            ctx.warn(
                stage,
                f"{_who(self.config, stage)} raised {type(exc).__name__}: {exc} on "
                f"{len(items)} cliques; retrying clique by clique",
            )
        out: list = []
        for i, item in enumerate(items):
            try:
                out.extend(call([item]))
            except (KeyboardInterrupt, InputError):
                raise
            except Exception as exc:
                ctx.warn(
                    stage,
                    f"clique {i} skipped: {_who(self.config, stage)} raised {type(exc).__name__}: {exc}",
                )
                if not batched_result:
                    out.append(None)
        return out

    def _trim(
        self, hook, ctx: RunContext, regions: list[Region], before: int
    ) -> tuple[CoverageEstimate, int]:
        """Cut ``regions`` (in place) to the shortest prefix that still satisfies the
        coverage backend, keeping at least the ``before`` regions of earlier iterations
        and one new region: the last iteration's regions are in clique order (largest
        clique first), so the trailing ones are those the threshold did not need.
        Bisection, as the covered share grows with the prefix. Returns the coverage of
        the kept regions and how many were dropped."""
        lo, hi = before + 1, len(regions)  # hi satisfies
        while lo < hi:
            mid = (lo + hi) // 2
            if reached(ctx, self._coverage(hook, ctx, regions[:mid])):
                hi = mid
            else:
                lo = mid + 1
        dropped = len(regions) - hi
        del regions[hi:]
        return self._coverage(hook, ctx, regions), dropped

    @staticmethod
    def _coverage(hook, ctx: RunContext, regions: list[Region]) -> CoverageEstimate:
        cov = hook.vcc_check_coverage(ctx=ctx, regions=regions)
        if not isinstance(cov, CoverageEstimate):
            raise _fail(ctx.config, "coverage", f"returned {type(cov).__name__}, expected CoverageEstimate")
        return cov


def reached(ctx: RunContext, coverage: CoverageEstimate) -> bool:
    """Whether the loop may stop: the coverage backend is satisfied and, with
    ``pipeline.overshoot``, the estimate reaches alpha + overshoot."""
    extra = ctx.config.pipeline.overshoot
    return coverage.satisfied and (extra <= 0 or coverage.fraction >= ctx.coverage_threshold + extra)


def check_backend_inputs(backends: Iterable[object], ctx: RunContext) -> None:
    """Backends that read inputs of their own (a seeds file) check them with
    ``check_inputs(ctx)`` before the run (and ``vcc validate``): an InputError there
    means nothing runs."""
    for backend in backends:
        check = getattr(backend, "check_inputs", None)
        if callable(check):
            check(ctx)


# -- contract checks at the hook boundary ----------------------------------------------
def _who(config: PipelineConfig, stage: str) -> str:
    choice = config.stages[stage]
    return f"backend {choice.backend!r} ({choice.origin})"


def _fail(config: PipelineConfig, stage: str, message: str) -> StageError:
    return StageError(
        stage, config.stages[stage].backend, f"{message} [plugin: {config.stages[stage].origin}]"
    )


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
    if not isinstance(cliques, (list, tuple)):
        raise _fail(
            config, "clique_cover", f"returned {type(cliques).__name__}, expected a list of index arrays"
        )
    out = []
    for c in cliques:
        c = np.asarray(c)
        if c.ndim != 1 or c.dtype.kind not in "iu" or (c.size and (c.min() < 0 or c.max() >= k)):
            raise _fail(config, "clique_cover", f"returned a clique that is not indices into the {k} points")
        out.append(c.astype(int))
    return out


def _check_ellipsoids(ctx: RunContext, ellipsoids, cliques) -> list[Ellipsoid | None]:
    """One entry per clique; an ellipsoid that breaks the contract becomes ``None``."""
    config, n = ctx.config, ctx.dimension
    if not isinstance(ellipsoids, (list, tuple)) or len(ellipsoids) != len(cliques):
        count = len(ellipsoids) if isinstance(ellipsoids, (list, tuple)) else type(ellipsoids).__name__
        raise _fail(config, "ellipsoid", f"returned {count} ellipsoids for {len(cliques)} cliques")
    out: list[Ellipsoid | None] = []
    for i, e in enumerate(ellipsoids):
        problem = None
        if not isinstance(e, Ellipsoid) or np.shape(e.center) != (n,) or np.shape(e.matrix) != (n, n):
            problem = f"is {type(e).__name__}, not an Ellipsoid of dimension {n}"
        elif not (np.all(np.isfinite(e.center)) and np.all(np.isfinite(e.matrix))):
            problem = "is not finite"
        if problem:
            ctx.warn(
                "ellipsoid", f"clique {i} skipped: the ellipsoid from {_who(config, 'ellipsoid')} {problem}"
            )
            out.append(None)
        else:
            out.append(e)
    return out


def _check_regions(ctx: RunContext, regions) -> list[Region]:
    """The regions that keep the contract; the others are dropped with a warning."""
    config, n = ctx.config, ctx.dimension
    out = []
    for i, r in enumerate(regions):
        problem = None
        if not isinstance(r, Region) or r.dimension != n:
            problem = f"is {type(r).__name__}, not a Region of dimension {n}"
        elif not (np.all(np.isfinite(r.A)) and np.all(np.isfinite(r.b))):
            problem = "has non-finite A or b"
        elif r.seed is not None and not _contains_seed(r):
            problem = "does not contain its seed"
        elif not is_bounded(r.A):
            problem = "is unbounded"
        if problem:
            ctx.warn("inflator", f"region {i} dropped: the region from {_who(config, 'inflator')} {problem}")
        else:
            out.append(r)
    return out


def _contains_seed(r: Region) -> bool:
    seed = np.asarray(r.seed, dtype=float)
    scale = max(1.0, float(np.abs(r.b).max(initial=0.0)))
    return bool(np.all(r.A @ seed <= r.b + 1e-7 * scale))
