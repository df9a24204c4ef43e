"""Bridging components (``[pipeline] bridge = "segment"``, issue 17).

When the overlap graph of the final regions has more than one component, a region is
grown around a straight free segment between a smaller component and the largest, in
the manner of edge inflation (Werner et al. 2025, EI-ZO): the run's own inflator gets
one ellipsoid centred at the segment's midpoint, elongated along it (half-axis the
half-length, the others :data:`THICKNESS` of it), whose "clique" is the segment's two
ends. An inflator with containment on (``iris``, ``iris-zo``, ``iris-np2``:
``containment = true``) keeps both ends, so the region contains the segment; without it
the region is grown from the midpoint in that metric and may or may not reach both ends.

The segment: the ends are points inside each component's regions (the coverage
backend's samples there, and the regions' seeds), and the :data:`CANDIDATES` closest
pairs across the two components are checked with the run's checker; the shortest
free ones are tried, up to :data:`TRIES` per component. Ends inside regions lie in
their interiors (almost surely), so a region containing the segment overlaps a region
of each component. A bridge is kept only when it lowers the number of components.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from .connectivity import Connectivity, connectivity, membership
from .geometry import Ellipsoid, Region

__all__ = ["CANDIDATES", "THICKNESS", "TRIES", "segment_ellipsoid", "bridge_segments", "bridge"]

#: ratio of the bridge ellipsoid's other half-axes to its half-length along the segment
THICKNESS = 0.1
#: closest cross-component pairs checked for a free segment, per component
CANDIDATES = 2000
#: segments tried per component
TRIES = 3
#: points per component taken as segment ends (the first, in sample order)
ENDS = 400


def segment_ellipsoid(p: np.ndarray, q: np.ndarray, thickness: float = THICKNESS) -> Ellipsoid:
    """The ellipsoid centred at the midpoint of ``p``-``q`` with half-axis ``|q - p| / 2``
    along it and ``thickness`` times that across; its clique is ``[0, 1]`` (``p``, ``q``)."""
    p, q = np.asarray(p, dtype=float), np.asarray(q, dtype=float)
    d = q - p
    h = float(np.linalg.norm(d)) / 2
    u = d / (2 * h)
    across = np.eye(p.shape[0]) - np.outer(u, u)
    matrix = np.outer(u, u) / h**2 + across / (thickness * h) ** 2
    return Ellipsoid(center=(p + q) / 2, matrix=matrix, clique=np.array([0, 1]))


def bridge_segments(
    checker, ends_small: np.ndarray, ends_large: np.ndarray, tries: int = TRIES
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Up to ``tries`` free segments (shortest first) from a point of ``ends_small`` to a
    point of ``ends_large``, among the :data:`CANDIDATES` closest pairs."""
    if not len(ends_small) or not len(ends_large):
        return []
    a, b = ends_small[:ENDS], ends_large[:ENDS]
    dist = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2).ravel()
    count = min(CANDIDATES, dist.size)
    pick = np.argpartition(dist, count - 1)[:count]
    pick = pick[np.argsort(dist[pick], kind="stable")]
    i, j = np.divmod(pick, b.shape[0])
    free = checker.check_segments(a[i], b[j])
    return [(a[i[k]], b[j[k]]) for k in np.flatnonzero(free)[:tries]]


def _ends(
    regions: Sequence[Region], member: np.ndarray, samples: np.ndarray, labels, comp: int
) -> np.ndarray:
    """Points inside the regions of component ``comp``: their seeds, then the samples."""
    idx = np.flatnonzero(labels == comp)
    seeds = [np.asarray(regions[int(k)].seed, dtype=float) for k in idx if regions[int(k)].seed is not None]
    inside = samples[member[:, idx].any(axis=1)] if samples.shape[0] else samples
    return np.vstack([np.array(seeds).reshape(-1, samples.shape[1]), inside])


def bridge(
    ctx,
    regions: list[Region],
    samples: np.ndarray,
    inflate: Callable[[list[Ellipsoid], np.ndarray, list[Region]], list[Region]],
) -> tuple[list[Region], dict[str, Any]]:
    """The regions with bridges appended, and the summary's ``bridge`` entry.

    ``inflate(ellipsoids, points, regions)`` is the run's inflator stage; ``samples``
    free points (N, n) that locate the segment ends inside the regions."""
    regions = list(regions)
    lower, upper = ctx.checker.lower, ctx.checker.upper
    member = membership(regions, samples)
    conn = connectivity(regions, lower, upper, member)
    report: dict[str, Any] = {"components_before": conn.num_components, "bridges": [], "failed": []}
    comp = 1
    while comp < conn.num_components:
        small = _ends(regions, member, samples, conn.labels, comp)
        large = _ends(regions, member, samples, conn.labels, 0)
        joined = False
        for p, q in bridge_segments(ctx.checker, small, large):
            new = inflate([segment_ellipsoid(p, q)], np.array([p, q]), regions)
            if not new:
                continue
            trial = [*regions, new[0]]
            trial_member = np.hstack([member, membership(new[:1], samples)])
            after: Connectivity = connectivity(trial, lower, upper, trial_member)
            entry = {"segment": [p.tolist(), q.tolist()], "length": float(np.linalg.norm(q - p))}
            if after.num_components < conn.num_components:
                regions, member, conn, joined = trial, trial_member, after, True
                report["bridges"].append({**entry, "region": len(regions) - 1})
                break
            report["failed"].append({**entry, "why": "the region grown around it joined no components"})
        if not joined:
            report["failed"].append(
                {"component": comp, "why": "no free segment found or no bridge joined it"}
            )
            comp += 1
    report["components_after"] = conn.num_components
    return regions, report
