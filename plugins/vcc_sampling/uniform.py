"""Sampler ``uniform``: rejection sampling of free configurations outside the regions."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vcc_pipeline import Region, in_any_region, param
from vcc_pipeline.sampling import draw_free_points

from .seeds import check_seeds, read_seeds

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
    max_batch: int = param(65536, "largest number of configurations drawn and checked in one batch", ge=1)
    seeds_file: Path | None = param(
        None,
        "configurations that must be covered (CSV, .npy or YAML, one per row): the "
        "free ones enter the first iteration's samples, and summary.json says which "
        "region holds each, or why none does",
    )


class UniformSampler:
    """K free configurations, uniform in the box, outside every existing region.

    With ``seeds_file``, the first iteration's K samples start with the file's free
    configurations (then K minus their number uniform ones)."""

    def __init__(self, params: UniformSamplerParams) -> None:
        self.params = params

    def check_inputs(self, ctx) -> None:
        """Read and check the seeds file before the run (an InputError names the row)."""
        self.required_points(ctx)

    def required_points(self, ctx) -> tuple[list[str], np.ndarray]:
        """(names, configurations) of the seeds file (none without one)."""
        path = self.params.seeds_file
        if path is None:
            return [], np.zeros((0, ctx.dimension))

        def read():
            names, rows = read_seeds(path)
            return names, check_seeds(
                path, names, rows, np.asarray(ctx.checker.lower), np.asarray(ctx.checker.upper)
            )

        return ctx.memo(("uniform-seeds", str(path)), read)

    def sample(self, ctx, regions: Sequence[Region]) -> np.ndarray:
        p = self.params
        k = p.num_samples
        seeds = self._first_iteration_seeds(ctx, regions)
        if seeds.shape[0]:
            k = max(k - seeds.shape[0], 0)
            return np.concatenate([seeds, self._uniform(ctx, regions, k)])
        return self._uniform(ctx, regions, k)

    def _first_iteration_seeds(self, ctx, regions: Sequence[Region]) -> np.ndarray:
        """The free seeds outside every region, in the first iteration only."""
        _, seeds = self.required_points(ctx)
        if ctx.iteration != 0 or not seeds.shape[0]:
            return seeds[:0]
        seeds = seeds[ctx.checker.check_points(seeds)]
        if regions:
            seeds = seeds[~in_any_region(list(regions), seeds)]
        return seeds

    def _uniform(self, ctx, regions: Sequence[Region], k: int) -> np.ndarray:
        p = self.params
        max_draws = max(k, int(np.ceil(p.max_draws_factor * k)))
        points, draws = draw_free_points(
            ctx.sampling_checker(ctx.checker),
            ctx.rng("sampler"),
            k,
            max_draws,
            regions=list(regions),
            max_batch=p.max_batch,
            progress=lambda found, draws: ctx.progress("sampler", found, k, f"free ({draws:,} draws)"),
        )
        if points.shape[0] < k:
            ctx.warn(
                "sampler",
                f"found only {points.shape[0]} of {k} free uncovered samples in "
                f"{draws} draws (max_draws_factor = {p.max_draws_factor:g}); the "
                "uncovered free space is too small to hit by uniform sampling",
            )
        return points
