"""The collision checker every stage uses.

A visibility backend builds a :class:`CollisionChecker` on the run's scene; the runner
hands it to every stage through the run context. Checkers subclass :class:`CollisionChecker`
and implement :meth:`_points_free` and :meth:`_segments_free`; the public methods count
queries and validate shapes, and :meth:`visibility_graph` has a default that checks all
pairs in chunks (backends override it when they can do better).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

__all__ = ["CollisionChecker"]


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
        if pts.shape[0] == 0:
            return np.zeros(0, dtype=bool)
        inside = np.all((pts >= self.lower) & (pts <= self.upper), axis=1)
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

    def visibility_graph(self, points: np.ndarray) -> sp.csr_array:
        """Symmetric boolean K x K adjacency of mutually visible points, empty diagonal."""
        pts = self._as_points(points)
        k = pts.shape[0]
        iu, ju = np.triu_indices(k, 1)
        visible = np.zeros(iu.shape[0], dtype=bool)
        chunk = 1 << 16
        for s in range(0, iu.shape[0], chunk):
            sl = slice(s, s + chunk)
            visible[sl] = self.check_segments(pts[iu[sl]], pts[ju[sl]])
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
            raise ValueError(
                f"expected configurations of shape (N, {self.dimension}), got {pts.shape}"
            )
        return pts


def adjacency_from_pairs(k: int, i: np.ndarray, j: np.ndarray) -> sp.csr_array:
    """Symmetric boolean K x K CSR adjacency from upper-triangle pairs (i < j)."""
    rows = np.concatenate([i, j])
    cols = np.concatenate([j, i])
    data = np.ones(rows.shape[0], dtype=bool)
    return sp.csr_array((data, (rows, cols)), shape=(k, k))
