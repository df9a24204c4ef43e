"""After the last iteration: the final regions measured on fresh samples.

The run stops on its coverage backend's estimate (for ``monte-carlo``: the share of its
M samples, drawn once per run, inside the regions). Those samples also decided when to
stop, so the estimate is biased upward at the stopping point. :func:`fresh_coverage`
measures the final regions on free samples from a stream of their own
(``ctx.run_rng("coverage", FRESH_STREAM)``), independent of every sample the run used,
with a two-sided Clopper-Pearson interval.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np
import scipy.sparse as sp

from .connectivity import Connectivity, components, connectivity, membership
from .geometry import CoverageEstimate, Region, in_any_region
from .polytope import chebyshev_center
from .prune import CoverageSamples, prune_indices
from .sampling import clopper_pearson, draw_free_points

if TYPE_CHECKING:
    from .context import RunContext

__all__ = [
    "FRESH_STREAM",
    "PRUNE_STREAM",
    "FRESH_CONFIDENCE",
    "FreshCoverage",
    "fresh_samples",
    "fresh_coverage",
    "after_run",
]

#: ``run_rng("coverage", stream)`` keys: the coverage backend uses no stream key, so
#: these streams are independent of its samples and of each other.
FRESH_STREAM = 1
PRUNE_STREAM = 2
HOLDOUT_STREAM = 3
FRESH_CONFIDENCE = 0.95


@dataclass(frozen=True)
class FreshCoverage:
    """Coverage of the final regions on ``num_samples`` fresh free samples."""

    fraction: float
    interval: tuple[float, float]
    num_samples: int
    confidence: float
    requested: int

    def as_dict(self) -> dict[str, Any]:
        return {
            "fraction": self.fraction,
            "interval": list(self.interval),
            "confidence": self.confidence,
            "num_samples": self.num_samples,
            "requested_samples": self.requested,
            "stream": f"run_rng('coverage', {FRESH_STREAM})",
        }


def fresh_samples(ctx: RunContext, count: int, stream: int = FRESH_STREAM, checker=None) -> np.ndarray:
    """Up to ``count`` free uniform samples from ``ctx.run_rng("coverage", stream)``,
    free for ``checker`` (default: the run's checker)."""
    checker = ctx.checker if checker is None else checker
    pts, _ = draw_free_points(checker, ctx.run_rng("coverage", stream), count, 1000 * count)
    return pts


@runtime_checkable
class CoverageOracle(Protocol):
    """A coverage backend that samples with a checker of its choice (``monte-carlo``: the
    exact view where the run's checker is conservative) and measures the free space
    the run's checker gives up (None when it does not apply)."""

    def coverage_checker(self, ctx) -> Any: ...

    def free_space_loss(self, ctx) -> dict | None: ...


def fresh_coverage(
    samples: np.ndarray, regions: Sequence[Region], requested: int, confidence: float = FRESH_CONFIDENCE
) -> FreshCoverage:
    """The share of ``samples`` inside the union of ``regions``, with its interval."""
    m = int(samples.shape[0])
    hits = int(in_any_region(list(regions), samples).sum()) if m and regions else 0
    lo, hi = clopper_pearson(hits, m, confidence) if m else (0.0, 1.0)
    return FreshCoverage(hits / m if m else 0.0, (lo, hi), m, confidence, requested)


def stopping_rule(ctx: RunContext) -> str:
    """What the run stops on, in words (for summary.json)."""
    choice = ctx.config.stages["coverage"]
    stop_on = getattr(choice.params, "stop_on", "estimate")
    what = "one-sided lower bound" if stop_on == "lower_bound" else "estimate"
    return (
        f"the {choice.backend!r} coverage backend's {what} (coverage.stop_on = {stop_on!r}) "
        ">= alpha; fresh_coverage is measured afterwards on independent samples"
    )


def after_run(
    ctx: RunContext,
    regions: list[Region],
    coverage: CoverageEstimate | None,
    coverage_of: Callable[[list[Region]], CoverageEstimate],
    sampler: object = None,
    coverage_backend: object = None,
) -> tuple[list[Region], CoverageEstimate | None, dict]:
    """The final regions, their coverage estimate and the summary's analysis keys.

    ``coverage_of(regions)`` runs the coverage backend on a region list (used to prune);
    ``sampler`` and ``coverage_backend`` are the run's backends of those stages.
    """
    out: dict[str, Any] = {"stopping_rule": stopping_rule(ctx)}
    oracle = coverage_backend if isinstance(coverage_backend, CoverageOracle) else None
    out["free_space_loss"] = oracle.free_space_loss(ctx) if oracle is not None else None
    checker = coverage_checker(ctx, coverage_backend)
    conn = None
    names, required = (
        sampler.required_points(ctx)
        if isinstance(sampler, RequiredPoints)
        else ([], np.zeros((0, ctx.dimension)))
    )
    if ctx.config.pipeline.prune != "none":
        regions, coverage, out["prune"], conn = prune_regions(
            ctx, regions, coverage, coverage_of, coverage_backend, required
        )
    if len(names):
        out["required_points"] = required_points_report(ctx, regions, names, required)
    count = ctx.config.pipeline.fresh_coverage_samples
    if count == 0:
        return regions, coverage, out
    samples = fresh_samples(ctx, count, checker=checker)
    member = membership(regions, samples)
    fresh = fresh_coverage(samples, regions, count)
    out["fresh_coverage"] = fresh.as_dict()
    out["stopped_short"] = bool(fresh.fraction < ctx.coverage_threshold)
    if fresh.num_samples < count:
        out["fresh_coverage"]["note"] = (
            f"only {fresh.num_samples} of {count} free samples found in {1000 * count} draws"
        )
    if conn is None:
        conn = connectivity(regions, ctx.checker.lower, ctx.checker.upper, member)
    out["connectivity"] = conn.as_dict(member)
    if conn.num_components > 1:
        out["connectivity"]["why_not_connected"] = why_not_connected(ctx, regions, conn)
    return regions, coverage, out


@runtime_checkable
class RequiredPoints(Protocol):
    """A sampler with configurations the user needs covered (``uniform``'s seeds_file)."""

    def required_points(self, ctx) -> tuple[list[str], np.ndarray]: ...


def required_points_report(
    ctx: RunContext, regions: Sequence[Region], names: list[str], points: np.ndarray
) -> dict[str, Any]:
    """For each required configuration, the first region that holds it, or why none does:
    in collision, or no straight free segment joins it to any region's seed (not visible
    from any clique), or visible from a region's seed but outside every region."""
    free = ctx.checker.check_points(points) if len(points) else np.zeros(0, dtype=bool)
    anchors = np.array([_anchor(r) for r in regions]).reshape(-1, points.shape[1])
    rows = []
    for name, q, ok in zip(names, points, free):
        holders = [k for k, r in enumerate(regions) if r.contains(q[None])[0]]
        row: dict[str, Any] = {
            "name": name,
            "configuration": q.tolist(),
            "region": holders[0] if holders else None,
        }
        if not holders:
            row["why_not"] = _why_not_covered(ctx, q, bool(ok), anchors)
        rows.append(row)
    covered = sum(r["region"] is not None for r in rows)
    return {"count": len(rows), "covered": covered, "points": rows}


def _why_not_covered(ctx: RunContext, q: np.ndarray, free: bool, anchors: np.ndarray) -> str:
    if not free:
        return "in collision"
    if not anchors.shape[0]:
        return "free, but the run made no region"
    visible = ctx.checker.check_segments(np.repeat(q[None], anchors.shape[0], axis=0), anchors)
    if not visible.any():
        return "not visible from any clique: no straight free segment joins it to a region's seed"
    return (
        f"free and visible from the seed of region {int(np.flatnonzero(visible)[0])}, "
        "but outside every region"
    )


#: free samples that order the regions for pruning (``run_rng("coverage", PRUNE_STREAM)``)
PRUNE_SAMPLES = 10000


def prune_regions(
    ctx: RunContext,
    regions: list[Region],
    coverage: CoverageEstimate | None,
    coverage_of: Callable[[list[Region]], CoverageEstimate],
    coverage_backend: object = None,
    required: np.ndarray | None = None,
):
    """``pipeline.prune``: the kept regions, their coverage, the summary's ``prune``
    entry and the connectivity of the kept regions (None when nothing was pruned).

    The greedy order is taken over the coverage backend's own samples when it offers
    them (:class:`~vcc_pipeline.prune.CoverageSamples`), else over samples of a stream
    of their own; either way the kept set must satisfy the coverage backend."""
    method = ctx.config.pipeline.prune
    before = len(regions)
    if coverage is None or not coverage.satisfied or before < 2:
        return (
            regions,
            coverage,
            {
                "method": method,
                "regions_before": before,
                "regions_removed": 0,
                "skipped": "the run did not reach alpha (or has fewer than 2 regions): every region is kept",
            },
            None,
        )
    samples, source = analysis_samples(ctx, coverage_backend)
    member = membership(regions, samples)
    full = connectivity(regions, ctx.checker.lower, ctx.checker.upper, member)
    needed = membership(regions, required) if required is not None and len(required) else None
    holdout = _holdout(ctx, regions, coverage_backend)
    alpha = ctx.coverage_threshold

    def satisfied(idx: list[int]) -> bool:
        if holdout is not None and holdout[:, idx].any(axis=1).mean() < alpha:
            return False
        return coverage_of([regions[i] for i in idx]).satisfied

    kept, added = prune_indices(
        member,
        full.graph,
        full.labels,
        satisfied,
        needed,
        method=method,
        alpha=ctx.coverage_threshold,
    )
    graph = full.graph[kept][:, kept]
    conn = Connectivity(sp.csr_array(graph), components(graph), full.stats)
    new_regions = [regions[i] for i in kept]
    entry: dict[str, Any] = {
        "method": method,
        "regions_before": before,
        "regions_removed": before - len(kept),
        "added_for_connectivity": added,
        "components_before": full.num_components,
        "coverage_before": coverage.fraction,
        "ordered_on": source,
        "kept": kept,
    }
    if holdout is not None:
        entry["holdout"] = {
            "samples": int(holdout.shape[0]),
            "stream": f"run_rng('coverage', {HOLDOUT_STREAM})",
            "coverage_before": float(holdout.any(axis=1).mean()),
            "coverage_after": float(holdout[:, kept].any(axis=1).mean()),
        }
    return new_regions, coverage_of(new_regions), entry, conn


def coverage_checker(ctx: RunContext, backend: object):
    """The checker the coverage backend samples with (the run's when it does not say)."""
    return backend.coverage_checker(ctx) if isinstance(backend, CoverageOracle) else ctx.checker


def analysis_samples(ctx: RunContext, coverage_backend: object) -> tuple[np.ndarray, str]:
    """The free samples pruning and bridging measure on, and where they come from: the
    coverage backend's own, else ``PRUNE_SAMPLES`` of their own stream."""
    samples = coverage_samples(ctx, coverage_backend)
    if samples is not None:
        return samples, "the coverage backend's samples"
    checker = coverage_checker(ctx, coverage_backend)
    fresh = fresh_samples(ctx, PRUNE_SAMPLES, PRUNE_STREAM, checker)
    return fresh, f"{PRUNE_SAMPLES} samples of run_rng('coverage', {PRUNE_STREAM})"


def _holdout(ctx: RunContext, regions: list[Region], coverage_backend: object = None) -> np.ndarray | None:
    """Membership (N, R) of ``pipeline.prune_holdout`` free samples of their own stream
    (None when 0, or when the regions hold less than alpha of them: then the coverage
    backend alone decides, as a holdout no subset can satisfy would keep everything)."""
    count = ctx.config.pipeline.prune_holdout
    if count <= 0:
        return None
    member = membership(
        regions, fresh_samples(ctx, count, HOLDOUT_STREAM, coverage_checker(ctx, coverage_backend))
    )
    if not member.shape[0] or member.any(axis=1).mean() < ctx.coverage_threshold:
        return None
    return member


def coverage_samples(ctx: RunContext, backend: object) -> np.ndarray | None:
    """The coverage backend's own free samples, when it offers them."""
    if not isinstance(backend, CoverageSamples):
        return None
    pts = np.asarray(backend.samples(ctx), dtype=float)
    return pts if pts.ndim == 2 and pts.shape[1] == ctx.dimension and pts.shape[0] else None


def why_not_connected(ctx: RunContext, regions: Sequence[Region], conn: Connectivity) -> list[str]:
    """One line per smaller component: whether a straight free segment joins one of its
    regions' seeds to a seed of the largest component (a bridge region could connect
    them) or none does (it may lie in another part of C-free)."""
    points = np.array([_anchor(r) for r in regions])
    main = np.flatnonzero(conn.labels == 0)
    lines = []
    for c in range(1, conn.num_components):
        members = np.flatnonzero(conn.labels == c)
        a = np.repeat(points[members], main.size, axis=0)
        b = np.tile(points[main], (members.size, 1))
        visible = ctx.checker.check_segments(a, b)
        what = (
            f"component {c} (regions {members.tolist()[:10]}{'...' if members.size > 10 else ''}) "
            "overlaps no region of the largest component; "
        )
        if visible.any():
            k = int(np.flatnonzero(visible)[0])
            lines.append(
                what + f"a straight free segment joins region {members[k // main.size]}'s "
                f"seed to region {main[k % main.size]}'s (a region grown around it would "
                "bridge them)"
            )
        else:
            lines.append(
                what + "no straight free segment joins their seeds (it may lie in a "
                "part of C-free the largest component cannot reach directly)"
            )
    return lines


def _anchor(region: Region) -> np.ndarray:
    """The region's seed, or its Chebyshev centre when it has none."""
    if region.seed is not None:
        return np.asarray(region.seed, dtype=float)
    ball = chebyshev_center(region.A, region.b)
    return ball[0] if ball is not None else np.full(region.dimension, np.nan)


def stopped_short_text(analysis: dict, alpha: float) -> str:
    """The closing-line addition when the fresh estimate is below alpha ('' if not)."""
    fresh = analysis.get("fresh_coverage")
    if not fresh or not analysis.get("stopped_short"):
        return ""
    lo, hi = fresh["interval"]
    pct = round(100 * fresh["confidence"])
    digits = 3  # more where 3 would print 0.6997 as alpha's 0.700
    while round(fresh["fraction"], digits) >= alpha and digits < 6:
        digits += 1
    return (
        f"; stopped short by the independent measure: fresh coverage "
        f"{fresh['fraction']:.{digits}f} ({pct}% interval {lo:.3f} - {hi:.3f}, "
        f"{fresh['num_samples']} samples) < alpha {alpha}"
    )
