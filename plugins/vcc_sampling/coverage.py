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


class MonteCarloCoverage:
    """Fraction of M free samples (fixed for the run) inside the union of regions.

    The samples come from ``ctx.run_rng("coverage")`` on the first call and are reused;
    which samples are covered is cached and updated with the new regions only, as long
    as the regions list grows by appending (otherwise it is recomputed).
    """

    def __init__(self, params: MonteCarloCoverageParams) -> None:
        self.params = params
        self._key: tuple | None = None
        self._samples: np.ndarray | None = None
        self._covered: np.ndarray | None = None
        self._seen: list[Region] = []

    def samples(self, ctx) -> np.ndarray:
        """The run's M free coverage samples (drawn on first use)."""
        key = (id(ctx.checker), ctx.seed)
        if self._samples is None or self._key != key:
            m = self.params.num_samples
            max_draws = max(m, int(np.ceil(self.params.max_draws_factor * m)))
            pts, draws = draw_free_points(ctx.checker, ctx.run_rng("coverage"), m, max_draws)
            if pts.shape[0] < m:
                raise StageError(
                    "coverage",
                    "monte-carlo",
                    f"found only {pts.shape[0]} of {m} collision-free samples in "
                    f"{draws} uniform draws over the configuration box; C-free is too "
                    "small a share of the box (raise coverage.max_draws_factor, or "
                    "tighten the joint limits / domain)",
                )
            self._key = key
            self._samples = pts
            self._covered = np.zeros(m, dtype=bool)
            self._seen = []
        return self._samples

    def estimate(self, ctx, regions: Sequence[Region]) -> CoverageEstimate:
        p = self.params
        samples = self.samples(ctx)
        regions = list(regions)
        seen = self._seen
        grows = len(regions) >= len(seen) and all(a is b for a, b in zip(seen, regions))
        if not grows:
            self._covered = np.zeros(samples.shape[0], dtype=bool)
            seen = []
        new = regions[len(seen):]
        covered = self._covered
        if new:
            todo = ~covered
            if todo.any():
                covered[todo] = in_any_region(new, samples[todo])
        self._seen = regions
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
