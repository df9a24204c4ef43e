"""The overlap graph of a region set: which regions a planner can cross between.

Two regions overlap when their intersection has an interior (a ball of positive radius
fits in it, inside the configuration limits): one Chebyshev-centre LP per candidate
pair. Pairs whose bounding boxes (by interval propagation, no LP) are disjoint are
skipped; pairs that share a sample point are known to overlap without
an LP (a uniform sample lands on a lower-dimensional intersection with probability 0).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from .geometry import Region
from .polytope import chebyshev_center, intersection

__all__ = ["bounding_boxes", "membership", "overlap_graph", "components", "Connectivity", "connectivity"]

#: a pair overlaps when a ball of this radius (relative to the boxes' size) fits inside
RADIUS_TOL = 1e-7


def bounding_boxes(
    regions: Sequence[Region], lower: np.ndarray, upper: np.ndarray, sweeps: int = 4
) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) arrays (R, n): boxes that contain each region within ``[lower, upper]``,
    by interval propagation of its constraints (no LP; outer boxes, not the tightest;
    an empty region may get lo > hi)."""
    los, his = [], []
    for reg in regions:
        lo, hi = np.array(lower, dtype=float), np.array(upper, dtype=float)
        A, b = reg.A, reg.b
        pos, neg = np.maximum(A, 0.0), np.minimum(A, 0.0)
        for _ in range(sweeps):
            # the least each term a_k x_k can be over the box, and the row's least sum
            least = pos * lo + neg * hi
            rest = b[:, None] - (least.sum(axis=1)[:, None] - least)
            with np.errstate(divide="ignore", invalid="ignore"):
                bound = rest / A
            up = np.where(A > 1e-12, bound, np.inf).min(axis=0, initial=np.inf)
            down = np.where(A < -1e-12, bound, -np.inf).max(axis=0, initial=-np.inf)
            lo, hi = np.maximum(lo, down), np.minimum(hi, up)
        los.append(lo)
        his.append(hi)
    n = len(lower)
    return (np.array(los).reshape(-1, n), np.array(his).reshape(-1, n))


def membership(regions: Sequence[Region], points: np.ndarray) -> np.ndarray:
    """Boolean (N, R): which of the points (N, n) lie in which region."""
    out = np.zeros((points.shape[0], len(regions)), dtype=bool)
    for k, reg in enumerate(regions):
        out[:, k] = reg.contains(points)
    return out


def _interior_radius(a: Region, b: Region, lower: np.ndarray, upper: np.ndarray) -> float:
    """Radius of the largest ball in ``a``, ``b`` and the box (< 0: empty)."""
    A, rhs = intersection((a.A, a.b), (b.A, b.b))
    ball = chebyshev_center(A, rhs, box=(lower, upper), radius_bounds=(None, None))
    return ball[1] if ball is not None else -1.0


def overlap_graph(
    regions: Sequence[Region], lower: np.ndarray, upper: np.ndarray, member: np.ndarray | None = None
) -> tuple[sp.csr_array, dict[str, int]]:
    """Symmetric boolean R x R adjacency of the regions whose intersection has an
    interior inside the box ``[lower, upper]`` (the configuration limits), and the work
    it took (``candidate_pairs`` after the box filter, ``lp_checks``). ``member``
    (N, R), from :func:`membership`, certifies pairs that share a point."""
    r = len(regions)
    stats = {"candidate_pairs": 0, "lp_checks": 0}
    if r < 2:
        return sp.csr_array((r, r), dtype=bool), stats
    lo, hi = bounding_boxes(regions, lower, upper)
    tol = RADIUS_TOL * max(float(np.max(np.asarray(upper) - np.asarray(lower))), 1.0)
    low, high = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    iu, ju = np.triu_indices(r, 1)
    boxes_meet = np.all((lo[iu] <= hi[ju]) & (lo[ju] <= hi[iu]), axis=1)
    iu, ju = iu[boxes_meet], ju[boxes_meet]
    stats["candidate_pairs"] = int(iu.size)
    shared = np.zeros(iu.size, dtype=bool)
    if member is not None and member.shape[0]:
        m = sp.csr_array(member.astype(np.int32))
        common = (m.T @ m).toarray()
        shared = common[iu, ju] > 0
    keep = shared.copy()
    for t in np.flatnonzero(~shared):
        a, b = regions[iu[t]], regions[ju[t]]
        both = Region(np.vstack([a.A, b.A]), np.concatenate([a.b, b.b]))
        plo, phi = bounding_boxes([both], np.maximum(lo[iu[t]], lo[ju[t]]), np.minimum(hi[iu[t]], hi[ju[t]]))
        if np.any(plo > phi):
            continue  # propagation proves the intersection empty: no LP needed
        stats["lp_checks"] += 1
        keep[t] = _interior_radius(a, b, low, high) > tol
    rows = np.concatenate([iu[keep], ju[keep]])
    cols = np.concatenate([ju[keep], iu[keep]])
    graph = sp.csr_array((np.ones(rows.size, dtype=bool), (rows, cols)), shape=(r, r))
    return graph, stats


def components(graph: sp.csr_array) -> np.ndarray:
    """Component label per region, 0 for the largest, then by size (ties: first region)."""
    r = graph.shape[0]
    if r == 0:
        return np.zeros(0, dtype=int)
    _, labels = connected_components(graph, directed=False)
    sizes = np.bincount(labels)
    first = np.array([np.flatnonzero(labels == c)[0] for c in range(sizes.size)])
    order = sorted(range(sizes.size), key=lambda c: (-sizes[c], first[c]))
    rank = np.empty(sizes.size, dtype=int)
    rank[order] = np.arange(sizes.size)
    return rank[labels]


@dataclass(frozen=True)
class Connectivity:
    """The overlap graph of a region set and its components."""

    graph: sp.csr_array
    labels: np.ndarray
    stats: dict[str, int]

    @property
    def num_components(self) -> int:
        return int(self.labels.max()) + 1 if self.labels.size else 0

    def as_dict(self, member: np.ndarray | None = None) -> dict[str, Any]:
        """Summary keys; with ``member`` (N, R) of free samples, the share of them in the
        largest component's regions (of all samples and of the covered ones)."""
        sizes = np.bincount(self.labels).tolist() if self.labels.size else []
        out: dict[str, Any] = {
            "num_components": self.num_components,
            "component_sizes": sizes,
            "num_overlaps": int(self.graph.nnz // 2),
            "region_component": self.labels.tolist(),
            **self.stats,
        }
        if member is not None and member.shape[0]:
            covered = member.any(axis=1)
            in_largest = member[:, self.labels == 0].any(axis=1) if self.labels.size else covered
            out["largest_component_coverage"] = float(in_largest.mean())
            out["largest_component_share_of_covered"] = (
                float(in_largest.sum() / covered.sum()) if covered.any() else 0.0
            )
            out["samples"] = int(member.shape[0])
        return out


def connectivity(
    regions: Sequence[Region], lower: np.ndarray, upper: np.ndarray, member: np.ndarray | None = None
) -> Connectivity:
    """The overlap graph of ``regions`` in ``[lower, upper]`` and its components (see
    :func:`overlap_graph`)."""
    graph, stats = overlap_graph(regions, lower, upper, member)
    return Connectivity(graph, components(graph), stats)
