"""Data passed between stages: ellipsoids, regions and coverage estimates."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from . import polytope

__all__ = ["Ellipsoid", "Region", "CoverageEstimate", "in_any_region"]


@dataclass(frozen=True)
class Ellipsoid:
    """``{x : (x - center)^T matrix (x - center) <= 1}`` with ``matrix`` symmetric PD.

    ``clique`` holds the indices (into the iteration's samples) the ellipsoid summarises.
    """

    center: np.ndarray
    matrix: np.ndarray
    clique: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))

    @property
    def dimension(self) -> int:
        return self.center.shape[0]

    def contains(self, points: np.ndarray, tol: float = 1e-9) -> np.ndarray:
        d = np.atleast_2d(points) - self.center
        return np.einsum("ij,jk,ik->i", d, self.matrix, d) <= 1.0 + tol


@dataclass(frozen=True)
class Region:
    """An H-polytope ``{x : A x <= b}``, ``A`` of shape (m, n), ``b`` of shape (m,).

    ``seed`` is the point the region was grown from (``None`` when unknown) and
    ``iteration`` the Algorithm-1 iteration that produced it.
    """

    A: np.ndarray
    b: np.ndarray
    seed: np.ndarray | None = None
    iteration: int = -1

    def __post_init__(self) -> None:
        if self.A.ndim != 2 or self.b.shape != (self.A.shape[0],):
            raise ValueError(f"bad H-polytope shapes A{self.A.shape} b{self.b.shape}")

    @property
    def dimension(self) -> int:
        return self.A.shape[1]

    def contains(self, points: np.ndarray, tol: float = 0.0) -> np.ndarray:
        """Boolean mask of the rows of ``points`` (N, n) that lie in the region."""
        return polytope.contains(self.A, self.b, points, tol)


@dataclass(frozen=True)
class CoverageEstimate:
    """Result of the coverage stage.

    ``fraction`` estimates the share of C-free inside the union of regions,
    ``lower_bound`` is a one-sided lower confidence bound on it, ``num_samples`` the
    number of free samples used, and ``satisfied`` whether the run may stop (the
    coverage backend decides whether the estimate or the bound is compared to alpha).
    """

    fraction: float
    lower_bound: float
    num_samples: int
    satisfied: bool


def in_any_region(regions: Sequence[Region], points: np.ndarray) -> np.ndarray:
    """Mask of the points (N, n) inside at least one region."""
    pts = np.atleast_2d(points)
    inside = np.zeros(pts.shape[0], dtype=bool)
    for region in regions:
        todo = ~inside
        if not todo.any():
            break
        inside[todo] = region.contains(pts[todo])
    return inside
