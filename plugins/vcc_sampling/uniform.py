"""Sampler ``uniform``: rejection sampling of free configurations outside the regions."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

import vcc_pipeline
from vcc_pipeline import Region, in_any_region, param

__all__ = ["UniformSampler", "UniformSamplerParams", "draw_free_points"]


@dataclass(frozen=True)
class UniformSamplerParams:
    num_samples: int = param(500, "K: samples drawn per iteration", ge=1)
    max_draws_factor: float = param(
        1000.0,
        "cap on the number of uniform draws, as a multiple of num_samples; when it is "
        "hit the sampler warns and returns the points it found",
        ge=1,
    )
    max_batch: int = param(
        65536, "largest number of configurations drawn and checked in one batch", ge=1
    )


def draw_free_points(
    checker: vcc_pipeline.CollisionChecker,
    rng: np.random.Generator,
    count: int,
    max_draws: int,
    *,
    regions: Sequence[Region] = (),
    max_batch: int = 65536,
) -> tuple[np.ndarray, int]:
    """Up to ``count`` collision-free points uniform in the checker's box, outside
    every region, by batched rejection sampling.

    Draws at most ``max_draws`` candidates. Batch sizes adapt to the acceptance rate
    seen so far; they depend only on earlier draws, so the result is a deterministic
    function of the generator's state. Returns ``(points, draws)`` where ``points`` has
    at most ``count`` rows.
    """
    lower = np.asarray(checker.lower, dtype=float)
    upper = np.asarray(checker.upper, dtype=float)
    n = lower.shape[0]
    found: list[np.ndarray] = []
    num_found = 0
    draws = 0
    while num_found < count and draws < max_draws:
        missing = count - num_found
        if draws == 0:
            batch = missing
        else:
            # Expected draws for the missing points at the rate seen so far, with slack.
            rate = max(num_found, 1) / draws
            batch = int(np.ceil(1.2 * missing / rate)) + 16
        batch = max(1, min(batch, max_batch, max_draws - draws))
        cand = rng.uniform(lower, upper, size=(batch, n))
        draws += batch
        if regions:
            cand = cand[~in_any_region(regions, cand)]
        if cand.shape[0]:
            cand = cand[checker.check_points(cand)]
        if cand.shape[0]:
            cand = cand[:missing]
            found.append(cand)
            num_found += cand.shape[0]
    points = np.concatenate(found, axis=0) if found else np.zeros((0, n))
    return np.ascontiguousarray(points, dtype=np.float64), draws


class UniformSampler:
    """K free configurations, uniform in the box, outside every existing region."""

    def __init__(self, params: UniformSamplerParams) -> None:
        self.params = params

    def sample(self, ctx, regions: Sequence[Region]) -> np.ndarray:
        p = self.params
        k = p.num_samples
        max_draws = max(k, int(np.ceil(p.max_draws_factor * k)))
        points, draws = draw_free_points(
            ctx.checker,
            ctx.rng("sampler"),
            k,
            max_draws,
            regions=list(regions),
            max_batch=p.max_batch,
        )
        if points.shape[0] < k:
            ctx.warn(
                "sampler",
                f"found only {points.shape[0]} of {k} free uncovered samples in "
                f"{draws} draws (max_draws_factor = {p.max_draws_factor:g}); the "
                "uncovered free space is too small to hit by uniform sampling",
            )
        return points
