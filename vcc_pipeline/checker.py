"""The collision checker every stage uses.

A visibility backend builds a :class:`CollisionChecker` on the run's scene; the runner
hands it to every stage through the run context. Checkers subclass :class:`CollisionChecker`
and implement :meth:`_points_free` and :meth:`_segments_free`; the public methods count
queries and validate shapes, and :meth:`visibility_graph` has a default that checks all
pairs in chunks (backends override it when they can do better).
"""

from __future__ import annotations

import inspect
import time
from collections.abc import Callable

import numpy as np
import scipy.sparse as sp

__all__ = ["ClearanceFilter", "CollisionChecker", "visibility_graph_reporting"]

#: Pairs per batch of the default graph: the most, and what a reporting graph aims at
#: (batches of about this many seconds, so progress reaches the status line often).
_MAX_CHUNK = 1 << 16
_MIN_CHUNK = 1 << 10
_TARGET_CHUNK_S = 0.25


class CollisionChecker:
    """Point and segment collision queries over a box-bounded configuration space.

    Subclasses set ``lower`` and ``upper`` (the configuration bounds, shape (n,)).
    What other backends may rely on beyond these queries is a capability
    (:mod:`vcc_pipeline.capabilities`) that the visibility backend declares.
    """

    lower: np.ndarray
    upper: np.ndarray

    def __init__(self) -> None:
        self.point_checks = 0
        self.segment_checks = 0

    @property
    def dimension(self) -> int:
        return int(self.lower.shape[0])

    def check_points(self, points: np.ndarray) -> np.ndarray:
        """Boolean mask (N,) of the configurations (N, n) that are collision-free.

        Configurations outside ``[lower, upper]`` are not free.
        """
        pts = self._as_points(points)
        self.point_checks += pts.shape[0]
        return self._free_within_limits(pts)

    def within_limits(self, points: np.ndarray) -> np.ndarray:
        """Boolean mask (N,) of the configurations (N, n) inside ``[lower, upper]`` (NaN
        is not)."""
        inside = np.ones(points.shape[0], dtype=bool)
        for j in range(points.shape[1]):  # by column: 4x faster than np.all(axis=1) on short rows
            column = points[:, j]
            inside &= (column >= self.lower[j]) & (column <= self.upper[j])
        return inside

    def _free_within_limits(self, pts: np.ndarray) -> np.ndarray:
        """``_points_free`` on the configurations inside the limits, False elsewhere."""
        inside = self.within_limits(pts)
        if pts.shape[0] == 0:
            return inside
        if inside.all():  # no copy, but contiguous as the copy pts[inside] below is
            return np.asarray(self._points_free(np.ascontiguousarray(pts)), dtype=bool)
        free = np.zeros(pts.shape[0], dtype=bool)
        if inside.any():
            free[inside] = self._points_free(pts[inside])
        return free

    def check_segments(self, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
        """Boolean mask (M,) of the straight segments ``starts[i] -> ends[i]`` that are
        collision-free along their whole length (endpoints included)."""
        a = self._as_points(starts)
        b = self._as_points(ends)
        if a.shape != b.shape:
            raise ValueError(f"starts {a.shape} and ends {b.shape} differ in shape")
        self.segment_checks += a.shape[0]
        if a.shape[0] == 0:
            return np.zeros(0, dtype=bool)
        lo, hi = self.lower, self.upper
        inside = np.all((a >= lo) & (a <= hi) & (b >= lo) & (b <= hi), axis=1)
        free = np.zeros(a.shape[0], dtype=bool)
        if inside.any():
            free[inside] = self._segments_free(a[inside], b[inside])
        return free

    def visibility_graph(
        self, points: np.ndarray, progress: Callable[[int, int], None] | None = None
    ) -> sp.csr_array:
        """Symmetric boolean K x K adjacency of mutually visible points, empty diagonal.

        ``progress(done, total)``, if given, hears the pairs checked so far after each
        batch (batches are then sized to take about a quarter of a second)."""
        pts = self._as_points(points)
        k = pts.shape[0]
        iu, ju = np.triu_indices(k, 1)
        total = iu.shape[0]
        visible = np.zeros(total, dtype=bool)
        chunk = _MAX_CHUNK if progress is None else _MIN_CHUNK
        s = 0
        while s < total:
            t0 = time.perf_counter()
            sl = slice(s, s + chunk)
            visible[sl] = self.check_segments(pts[iu[sl]], pts[ju[sl]])
            s = min(total, s + chunk)
            if progress is not None:
                progress(s, total)
                rate = chunk / max(time.perf_counter() - t0, 1e-6)
                chunk = int(np.clip(rate * _TARGET_CHUNK_S, _MIN_CHUNK, _MAX_CHUNK))
        return adjacency_from_pairs(k, iu[visible], ju[visible])

    # -- to implement -------------------------------------------------------------
    def _points_free(self, points: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _segments_free(self, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _as_points(self, points: np.ndarray) -> np.ndarray:
        pts = np.asarray(points, dtype=float)
        if pts.ndim == 1:
            pts = pts[None, :]
        if pts.ndim != 2 or pts.shape[1] != self.dimension:
            raise ValueError(f"expected configurations of shape (N, {self.dimension}), got {pts.shape}")
        return pts


class ClearanceFilter(CollisionChecker):
    """``base``'s answers, except that a point is free only when ``clear`` (a checker
    of the same space with grown padding) also calls it free; segments are ``base``'s.
    What ``pipeline.sample_clearance`` samples with."""

    def __init__(self, base: CollisionChecker, clear: CollisionChecker) -> None:
        super().__init__()
        self.base, self.clear = base, clear
        self.lower, self.upper = base.lower, base.upper

    def _points_free(self, points: np.ndarray) -> np.ndarray:
        free = self.base.check_points(points)
        if free.any():
            free[free] = self.clear.check_points(points[free])
        return free

    def _segments_free(self, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
        return self.base.check_segments(starts, ends)


def visibility_graph_reporting(
    checker: CollisionChecker, points: np.ndarray, progress: Callable[[int, int], None]
) -> sp.csr_array:
    """``checker.visibility_graph(points)``, reporting pairs done to ``progress``.

    A checker whose ``visibility_graph`` takes a ``progress`` argument reports as it
    goes; for one that does not, progress is reported before and after."""
    k = int(np.shape(points)[0]) if np.ndim(points) == 2 else 1
    total = k * (k - 1) // 2
    if _takes_progress(type(checker).visibility_graph):
        return checker.visibility_graph(points, progress=progress)
    progress(0, total)
    graph = checker.visibility_graph(points)
    progress(total, total)
    return graph


def _takes_progress(method) -> bool:
    try:
        params = inspect.signature(method).parameters
    except (TypeError, ValueError):
        return False
    return "progress" in params or any(p.kind is p.VAR_KEYWORD for p in params.values())


def adjacency_from_pairs(k: int, i: np.ndarray, j: np.ndarray) -> sp.csr_array:
    """Symmetric boolean K x K CSR adjacency from upper-triangle pairs (i < j)."""
    rows = np.concatenate([i, j])
    cols = np.concatenate([j, i])
    data = np.ones(rows.shape[0], dtype=bool)
    return sp.csr_array((data, (rows, cols)), shape=(k, k))
