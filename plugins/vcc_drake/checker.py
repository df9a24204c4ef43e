"""The ``drake`` checker: a :class:`vcc_pipeline.CollisionChecker` on Drake's
``SceneGraphCollisionChecker``.

Point queries go through ``CheckConfigsCollisionFree`` and segment queries through
``CheckEdgesCollisionFree`` (both parallel over ``num_threads``); a segment is checked
at steps of at most ``edge_step`` (Euclidean distance in configuration space, radians /
metres), endpoints included. The visibility graph is Drake's ``VisibilityGraph``
(C++, parallel, stops each edge at its first collision).
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from vcc_pipeline import CollisionChecker

from .scene import DrakeScene, DrakeSceneOptions, build_scene


def quiet_drake_logging() -> None:
    """Drake logs every IRIS iteration at INFO (pydrake sets that level on import); keep
    its warnings only. ``VCC_DRAKE_LOG_LEVEL`` (e.g. ``INFO``) overrides."""
    import pydrake.common  # noqa: F401  (sets up the "drake" logger first)

    logging.getLogger("drake").setLevel(os.environ.get("VCC_DRAKE_LOG_LEVEL", "WARNING").upper())

__all__ = ["DrakeChecker", "resolve_threads"]

_CHUNK = 1 << 16


def resolve_threads(num_threads: int) -> int:
    """``0`` means every core of this machine."""
    return int(num_threads) if num_threads > 0 else max(1, os.cpu_count() or 1)


class DrakeChecker(CollisionChecker):
    """Collision queries on a Drake robot scene.

    ``file`` and ``options`` are kept so worker processes can rebuild the same scene
    (:meth:`rebuild_args`).
    """

    capabilities = frozenset({"drake-scene"})

    def __init__(
        self,
        file: Path,
        options: DrakeSceneOptions | None = None,
        *,
        edge_step: float = 0.05,
        num_threads: int = 0,
        scene: DrakeScene | None = None,
    ) -> None:
        super().__init__()
        quiet_drake_logging()
        self.file = Path(file)
        self.options = options if options is not None else DrakeSceneOptions()
        self.edge_step = float(edge_step)
        self.num_threads = resolve_threads(num_threads)
        self.scene = scene if scene is not None else build_scene(
            self.file, self.options, edge_step=self.edge_step, num_threads=self.num_threads
        )
        self.lower = self.scene.lower.copy()
        self.upper = self.scene.upper.copy()
        from pydrake.common import Parallelism

        self._par = Parallelism(self.num_threads)

    @property
    def drake_checker(self):
        """The underlying ``pydrake.planning.SceneGraphCollisionChecker``."""
        return self.scene.checker

    @property
    def dof_names(self) -> list[str]:
        return list(self.scene.dof_names)

    def rebuild_args(self) -> tuple:
        return (str(self.file), self.options, self.edge_step)

    # -- queries ------------------------------------------------------------------------
    def _points_free(self, points: np.ndarray) -> np.ndarray:
        out = np.empty(points.shape[0], dtype=bool)
        for s in range(0, points.shape[0], _CHUNK):
            block = np.ascontiguousarray(points[s : s + _CHUNK])
            out[s : s + block.shape[0]] = self.scene.checker.CheckConfigsCollisionFree(
                list(block), self._par
            )
        return out

    def _segments_free(self, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
        out = np.empty(starts.shape[0], dtype=bool)
        for s in range(0, starts.shape[0], _CHUNK):
            a = np.ascontiguousarray(starts[s : s + _CHUNK])
            b = np.ascontiguousarray(ends[s : s + _CHUNK])
            out[s : s + a.shape[0]] = self.scene.checker.CheckEdgesCollisionFree(
                list(zip(a, b)), self._par
            )
        return out

    def visibility_graph(self, points: np.ndarray) -> sp.csr_array:
        """Symmetric boolean K x K adjacency through ``pydrake.planning.VisibilityGraph``
        (points outside the joint limits get no edges)."""
        from pydrake.planning import VisibilityGraph

        pts = self._as_points(points)
        k = pts.shape[0]
        self.segment_checks += k * (k - 1) // 2
        if k == 0:
            return sp.csr_array((0, 0), dtype=bool)
        inside = np.all((pts >= self.lower) & (pts <= self.upper), axis=1)
        idx = np.flatnonzero(inside)
        graph = sp.lil_array((k, k), dtype=bool)
        if idx.size >= 2:
            sub = VisibilityGraph(self.scene.checker, np.asfortranarray(pts[idx].T), self._par)
            sub = sp.coo_array(sub)
            mask = (sub.data != 0) & (sub.row != sub.col)
            rows, cols = idx[sub.row[mask]], idx[sub.col[mask]]
            # Symmetrise (Drake fills both triangles; be safe either way).
            r = np.concatenate([rows, cols])
            c = np.concatenate([cols, rows])
            g = sp.csr_array((np.ones(r.size, dtype=bool), (r, c)), shape=(k, k))
            g.sum_duplicates()
            g.data[:] = True
            return g
        return sp.csr_array(graph)
