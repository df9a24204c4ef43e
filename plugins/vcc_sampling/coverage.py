"""Coverage ``monte-carlo``: the share of M fixed free samples inside the regions."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from vcc_pipeline import CoverageEstimate, Region, StageError, in_any_region, param
from vcc_pipeline.sampling import clopper_pearson_lower, draw_free_points

__all__ = ["MonteCarloCoverage", "MonteCarloCoverageParams", "clopper_pearson_lower"]


@dataclass(frozen=True)
class MonteCarloCoverageParams:
    num_samples: int = param(5000, "M: free samples drawn once per run", ge=1)
    confidence: float = param(
        0.95, "confidence level of the one-sided Clopper-Pearson lower bound", gt=0, lt=1
    )
    stop_on: Literal["estimate", "lower_bound"] = param(
        "estimate", "which value is compared with coverage_threshold (alpha)"
    )
    max_draws_factor: float = param(
        1000.0,
        "cap on uniform draws when collecting the M free samples, as a multiple of M; "
        "hitting it is a stage error (C-free too small to sample uniformly)",
        ge=1,
    )


@dataclass
class _CoveredSoFar:
    """Which of the run's samples the regions seen so far cover (kept per run)."""

    covered: np.ndarray
    seen: list[Region]


class MonteCarloCoverage:
    """Fraction of M free samples (fixed for the run) inside the union of regions.

    The samples come from ``ctx.run_rng("coverage")`` on the first call of a run and are
    reused (``ctx.memo``); which samples are covered is kept per run too and updated
    with the new regions only, as long as the regions list grows by appending
    (otherwise it is recomputed).
    """

    def __init__(self, params: MonteCarloCoverageParams) -> None:
        self.params = params

    def samples(self, ctx) -> np.ndarray:
        """The run's M free coverage samples (drawn on first use)."""
        return ctx.memo(("monte-carlo-samples", self.params), lambda: self._draw(ctx))

    def _draw(self, ctx) -> np.ndarray:
        m = self.params.num_samples
        max_draws = max(m, int(np.ceil(self.params.max_draws_factor * m)))
        pts, draws = draw_free_points(
            ctx.checker,
            ctx.run_rng("coverage"),
            m,
            max_draws,
            progress=lambda found, n: ctx.progress("coverage", found, m, f"free ({n:,} draws)"),
        )
        if pts.shape[0] < m:
            raise StageError(
                "coverage",
                "monte-carlo",
                f"found only {pts.shape[0]} of {m} collision-free samples in "
                f"{draws} uniform draws over the configuration box; C-free is too "
                "small a share of the box (raise coverage.max_draws_factor, or "
                "tighten the joint limits / domain)",
            )
        return pts

    def estimate(self, ctx, regions: Sequence[Region]) -> CoverageEstimate:
        p = self.params
        samples = self.samples(ctx)
        state = ctx.memo(
            ("monte-carlo-covered", p), lambda: _CoveredSoFar(np.zeros(samples.shape[0], dtype=bool), [])
        )
        regions = list(regions)
        seen = state.seen
        grows = len(regions) >= len(seen) and all(a is b for a, b in zip(seen, regions))
        if not grows:
            state.covered = np.zeros(samples.shape[0], dtype=bool)
            seen = []
        new = regions[len(seen) :]
        covered = state.covered
        if new:
            todo = ~covered
            if todo.any():
                covered[todo] = in_any_region(new, samples[todo])
        state.seen = regions
        m = samples.shape[0]
        hits = int(covered.sum())
        fraction = hits / m
        lower = clopper_pearson_lower(hits, m, p.confidence)
        value = fraction if p.stop_on == "estimate" else lower
        return CoverageEstimate(
            fraction=fraction,
            lower_bound=lower,
            num_samples=m,
            satisfied=bool(value >= ctx.coverage_threshold),
        )
