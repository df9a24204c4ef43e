"""Clique cover ``singletons``: every sample is its own "clique".

This is not a clique cover of the visibility graph at all: it turns each of the
iteration's samples into a seed of its own, which is how the baseline of the paper,
Iterative Obstacle Seeding (IOS, after Petersen & Tedrake 2023), seeds its regions.
With ``[sampler] num_samples = 1`` and an ellipsoid backend that does not look at the
clique's extent (``sphere``) the pipeline grows one region around one uniformly sampled
uncovered point per iteration, as IOS does. The graph is ignored.

``min_clique_size`` is accepted for uniformity with the other backends (and for the
core's rule K >= s_min) and must be 1; ``max_cliques`` keeps only the first samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vcc_pipeline import StageError, param

__all__ = ["SingletonCliqueCover", "SingletonCliqueCoverParams", "singleton_cover"]


@dataclass(frozen=True)
class SingletonCliqueCoverParams:
    min_clique_size: int = param(
        1, "s_min; every 'clique' is a single sample, so only 1 is allowed", ge=1, le=1
    )
    max_cliques: int | None = param(
        None, "largest number of samples made seeds per iteration (none: every sample)", ge=1
    )


def singleton_cover(num_points: int, max_cliques: int | None = None) -> list[np.ndarray]:
    """``[[0], [1], ..., [m - 1]]`` with ``m = min(num_points, max_cliques)``."""
    m = num_points if max_cliques is None else min(num_points, max_cliques)
    return [np.array([i], dtype=np.intp) for i in range(m)]


class SingletonCliqueCover:
    """One single-vertex clique per sample (the IOS seeding)."""

    def __init__(self, params: SingletonCliqueCoverParams | None = None) -> None:
        self.params = params if params is not None else SingletonCliqueCoverParams()

    def cover(self, ctx, graph, points) -> list[np.ndarray]:
        pts = np.asarray(points)
        if pts.ndim != 2:
            raise StageError(
                "clique_cover", "singletons", f"expected points of shape (K, n), got {pts.shape}"
            )
        return singleton_cover(pts.shape[0], self.params.max_cliques)
