"""Sampling helpers shared by stages and by ``vcc verify``.

The Clopper-Pearson bounds live in :mod:`vcc_pipeline.polytope`; they are re-exported
here for the code that imports them from this module."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from .checker import CollisionChecker
from .geometry import Region, in_any_region
from .polytope import clopper_pearson, clopper_pearson_lower, clopper_pearson_upper

__all__ = ["draw_free_points", "clopper_pearson", "clopper_pearson_lower", "clopper_pearson_upper"]


def draw_free_points(
    checker: CollisionChecker,
    rng: np.random.Generator,
    count: int,
    max_draws: int,
    *,
    regions: Sequence[Region] = (),
    max_batch: int = 65536,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[np.ndarray, int]:
    """Up to ``count`` collision-free points uniform in the checker's box, outside
    every region, by batched rejection sampling.

    Draws at most ``max_draws`` candidates. Batch sizes adapt to the acceptance rate
    seen so far; they depend only on earlier draws, so the result is a deterministic
    function of the generator's state. Returns ``(points, draws)`` where ``points`` has
    at most ``count`` rows. ``progress(found, draws)`` hears the counts after each batch.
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
        if progress is not None:
            progress(num_found, draws)
    points = np.concatenate(found, axis=0) if found else np.zeros((0, n))
    return np.ascontiguousarray(points, dtype=np.float64), draws
