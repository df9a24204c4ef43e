"""Sampler ``uniform``: rejection sampling of free configurations outside the regions."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from vcc_pipeline import Region, param
from vcc_pipeline.sampling import draw_free_points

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
            progress=lambda found, draws: ctx.progress(
                "sampler", found, k, f"free ({draws:,} draws)"),
        )
        if points.shape[0] < k:
            ctx.warn(
                "sampler",
                f"found only {points.shape[0]} of {k} free uncovered samples in "
                f"{draws} draws (max_draws_factor = {p.max_draws_factor:g}); the "
                "uncovered free space is too small to hit by uniform sampling",
            )
        return points
