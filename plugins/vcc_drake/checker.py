"""The ``drake`` checker: a :class:`vcc_pipeline.CollisionChecker` on Drake's
``SceneGraphCollisionChecker``.

Point queries go through ``CheckConfigsCollisionFree`` and segment queries through
``CheckEdgesCollisionFree`` (both parallel over ``num_threads``); a segment is checked
at steps of at most ``edge_step`` (Euclidean distance in configuration space, radians /
metres), endpoints included.

The visibility graph (``graph_method``):

- ``coarse-to-fine`` (default): every pair's segment is checked at exactly the points
  Drake's edge check uses (``q1 + k/n (q2 - q1)``, ``n = ceil(|q2 - q1| / edge_step)``),
  but in coarse-to-fine order (the midpoint first, then the quarter points, ...:
  ``k`` by decreasing number of trailing zero bits) and batched over all pairs still
  alive, so a colliding segment is usually dropped after a few checks instead of after
  walking up to its first collision. Same graph as Drake's, fewer checks (flipper3:
  about 2.5x faster at K = 300);
- ``drake``: ``pydrake.planning.VisibilityGraph`` (C++, parallel, walks each edge from
  its start and stops at its first collision).
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from vcc_pipeline import CollisionChecker
from vcc_pipeline.capabilities import DrakePlant
from vcc_urdf.options import RobotSceneOptions
from vcc_urdf.scene import RobotSceneData, as_robot_scene

from .scene import build_scene


def quiet_drake_logging() -> None:
    """Drake logs every IRIS iteration at INFO (pydrake sets that level on import); keep
    its warnings only. ``VCC_DRAKE_LOG_LEVEL`` (e.g. ``INFO``) overrides."""
    import pydrake.common  # noqa: F401  (sets up the "drake" logger first)

    logging.getLogger("drake").setLevel(os.environ.get("VCC_DRAKE_LOG_LEVEL", "WARNING").upper())


__all__ = ["DrakeChecker", "DrakePlant", "resolve_threads"]


_CHUNK = 1 << 16
# Largest number of interpolated configurations built at once by the coarse-to-fine
# visibility graph (memory: this times the dimension times 8 bytes, twice).
_GRAPH_BATCH = 1 << 21


def resolve_threads(num_threads: int) -> int:
    """``0`` means every core of this machine."""
    return int(num_threads) if num_threads > 0 else max(1, os.cpu_count() or 1)


class DrakeChecker(CollisionChecker):
    """Collision queries on a Drake robot scene.

    Built from a checked robot scene (:class:`vcc_urdf.scene.RobotSceneData`, the
    ``robot`` scene backend's) or from a file and its options. ``robot_scene`` is kept
    so worker processes can rebuild the same checker (:meth:`rebuild_args`); ``scene`` is
    the Drake scene (diagram, plant, SceneGraphCollisionChecker).
    """

    def __init__(
        self,
        scene: RobotSceneData | Path | str,
        options: RobotSceneOptions | None = None,
        *,
        edge_step: float = 0.05,
        num_threads: int = 0,
        graph_method: str = "coarse-to-fine",
    ) -> None:
        super().__init__()
        quiet_drake_logging()
        self.robot_scene = as_robot_scene(scene, options)
        self.file = Path(self.robot_scene.file)
        self.options = self.robot_scene.options
        self.edge_step = float(edge_step)
        self.num_threads = resolve_threads(num_threads)
        if graph_method not in ("coarse-to-fine", "drake"):
            raise ValueError(f"graph_method must be 'coarse-to-fine' or 'drake', not {graph_method!r}")
        self.graph_method = graph_method
        self.scene = build_scene(self.robot_scene, edge_step=self.edge_step, num_threads=self.num_threads)
        self.lower = self.scene.lower.copy()
        self.upper = self.scene.upper.copy()
        from pydrake.common import Parallelism

        self._par = Parallelism(self.num_threads)

    @property
    def drake_checker(self):
        """The underlying ``pydrake.planning.SceneGraphCollisionChecker``."""
        return self.scene.checker

    def drake_collision_checker(self):
        """The underlying ``pydrake.planning.SceneGraphCollisionChecker``."""
        return self.scene.checker

    @property
    def dof_names(self) -> list[str]:
        return list(self.scene.dof_names)

    def rebuild_args(self) -> tuple:
        """``(scene, options, edge_step)``: ``DrakeChecker(scene, options,
        edge_step=edge_step)`` in a worker process builds the same checker."""
        return (self.robot_scene, None, self.edge_step)

    def drake_plant(self):
        """The ``(diagram, plant)`` of the scene (pydrake RobotDiagram, MultibodyPlant)."""
        return self.scene.diagram, self.scene.plant

    # -- queries ------------------------------------------------------------------------
    def _points_free(self, points: np.ndarray) -> np.ndarray:
        out = np.empty(points.shape[0], dtype=bool)
        for s in range(0, points.shape[0], _CHUNK):
            block = np.ascontiguousarray(points[s : s + _CHUNK])
            out[s : s + block.shape[0]] = self.scene.checker.CheckConfigsCollisionFree(list(block), self._par)
        return out

    def _segments_free(self, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
        out = np.empty(starts.shape[0], dtype=bool)
        for s in range(0, starts.shape[0], _CHUNK):
            a = np.ascontiguousarray(starts[s : s + _CHUNK])
            b = np.ascontiguousarray(ends[s : s + _CHUNK])
            out[s : s + a.shape[0]] = self.scene.checker.CheckEdgesCollisionFree(list(zip(a, b)), self._par)
        return out

    def visibility_graph(self, points: np.ndarray, progress=None) -> sp.csr_array:
        """Symmetric boolean K x K adjacency (points outside the joint limits or in
        collision get no edges); ``progress(done, total)`` hears the pairs done."""
        pts = self._as_points(points)
        k = pts.shape[0]
        self.segment_checks += k * (k - 1) // 2
        if k == 0:
            return sp.csr_array((0, 0), dtype=bool)
        idx = np.flatnonzero(self._free_within_limits(pts))
        if idx.size < 2:
            return sp.csr_array((k, k), dtype=bool)
        sub = pts[idx]
        if self.graph_method == "drake":
            rows, cols = self._drake_graph(sub)
        else:
            rows, cols = self._coarse_to_fine_graph(sub, progress)
        rows, cols = idx[rows], idx[cols]
        r = np.concatenate([rows, cols])
        c = np.concatenate([cols, rows])
        g = sp.csr_array((np.ones(r.size, dtype=bool), (r, c)), shape=(k, k))
        g.sum_duplicates()
        g.data[:] = True
        return g

    def _drake_graph(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        from pydrake.planning import VisibilityGraph

        sub = sp.coo_array(VisibilityGraph(self.scene.checker, np.asfortranarray(pts.T), self._par))
        mask = (sub.data != 0) & (sub.row < sub.col)
        return sub.row[mask].astype(np.int64), sub.col[mask].astype(np.int64)

    def _coarse_to_fine_graph(self, pts: np.ndarray, progress=None) -> tuple[np.ndarray, np.ndarray]:
        """Upper-triangle edges (i < j) of the free points ``pts`` (all known free)."""
        iu, ju = np.triu_indices(pts.shape[0], 1)
        steps = np.maximum(1, np.ceil(np.linalg.norm(pts[ju] - pts[iu], axis=1) / self.edge_step)).astype(
            np.int64
        )
        alive = np.ones(iu.size, dtype=bool)
        # Edges in chunks, so that one level of one chunk stays under _GRAPH_BATCH points.
        order = np.arange(iu.size)
        ends = np.cumsum(steps // 2 + 1)
        bounds = np.searchsorted(ends, np.arange(_GRAPH_BATCH, int(ends[-1]), _GRAPH_BATCH))
        extra = np.linspace(0, iu.size, 41).astype(np.int64) if progress is not None else order[:0]
        bounds = np.unique(np.concatenate([[0], bounds, extra, [iu.size]]))  # extra: progress
        for lo, hi in zip(bounds[:-1], bounds[1:]):
            if hi > lo:
                self._refine(pts, iu, ju, steps, alive, order[lo:hi])
            if progress is not None:
                progress(int(hi), iu.size)
        return iu[alive], ju[alive]

    def _refine(self, pts, iu, ju, steps, alive, chunk) -> None:
        n_max = int(steps[chunk].max())
        if n_max <= 1:
            return
        for v in range(int(np.floor(np.log2(n_max - 1))), -1, -1):
            s = 1 << v
            e = chunk[alive[chunk] & (steps[chunk] > s)]
            if e.size == 0:
                continue
            # the odd multiples k = (2m + 1) s of s below n
            count = (steps[e] - 1 - s) // (2 * s) + 1
            edge = np.repeat(e, count)
            m = np.arange(edge.size) - np.repeat(np.cumsum(count) - count, count)
            t = ((2 * m + 1) * s / steps[edge])[:, None]
            a = pts[iu[edge]]
            q = a + t * (pts[ju[edge]] - a)
            free = self._points_free(q)
            alive[np.unique(edge[~free])] = False
