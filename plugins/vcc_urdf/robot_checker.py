"""What the ``fcl`` and ``pybullet`` checkers share: a :class:`RobotChecker` on a
:class:`~vcc_urdf.urdf.UrdfModel`.

- Kinematics: :meth:`UrdfModel.link_poses`, vectorised over a batch of configurations.
- Broad phase, in numpy over the whole batch: each geometry's world-aligned bounding box
  (from its box in the geometry frame, rotated), tested against the other geometry of
  every checked pair, grown by the pair's padding. Only the (configuration, pair)
  candidates that overlap go to the narrow phase, which subclasses implement
  (:meth:`RobotChecker._narrow`): FCL or PyBullet queries.
- Segments: points at steps of at most ``edge_step`` (Euclidean in configuration space),
  endpoints included, checked coarse to fine (bit-reversed order) in rounds over the
  whole batch; a segment leaves the batch at its first collision.
- Visibility graph: the upper-triangle pairs in chunks, in ``num_threads`` worker
  processes (spawned once, each with its own copy of the scene: its own FCL objects or
  PyBullet physics client), or in this process when ``num_threads`` is 1.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from vcc_pipeline.checker import CollisionChecker, adjacency_from_pairs
from vcc_pipeline.workers import WorkerPool

from .options import RobotSceneOptions
from .scene import RobotSceneData, as_robot_scene
from .urdf import UrdfModel, urdf_model

__all__ = ["RobotChecker", "resolve_workers", "segment_schedule"]

_BATCH = 4096  # configurations per broad-phase block
_PAIR_CHUNK = 4096  # segments per block
_PARALLEL_MIN_PAIRS = 20000  # fewer pairs than this: no worker processes


def resolve_workers(num: int) -> int:
    """``0`` means every core of this machine."""
    return int(num) if num > 0 else max(1, os.cpu_count() or 1)


def segment_schedule(steps: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For segments split into ``steps[i]`` pieces (``steps[i] + 1`` points), the
    (segment, k) pairs of all points, sorted coarse to fine: by the bit-reversed k
    (0, the middle, the quarters, ...), so early rounds probe each segment evenly.
    Returns ``(segment, k, rank)`` sorted by rank (the position in its segment's order)."""
    counts = steps + 1
    seg = np.repeat(np.arange(steps.shape[0]), counts)
    start = np.cumsum(counts) - counts
    k = np.arange(seg.shape[0]) - start[seg]
    bits = int(np.ceil(np.log2(max(int(counts.max()), 2))))
    rev = np.zeros_like(k)
    x = k.copy()
    for _ in range(bits):
        rev = (rev << 1) | (x & 1)
        x >>= 1
    # Rank of each point within its segment by bit-reversed value.
    order = np.lexsort((rev, seg))
    rank = np.empty_like(k)
    rank[order] = np.arange(k.shape[0]) - start[seg[order]]
    by_rank = np.argsort(rank, kind="stable")
    return seg[by_rank], k[by_rank], rank[by_rank]


class RobotChecker(CollisionChecker):
    """A checker on a URDF scene; subclasses implement :meth:`_setup` and :meth:`_narrow`."""

    def __init__(
        self,
        scene: RobotSceneData | Path | str,
        options: RobotSceneOptions | None = None,
        *,
        edge_step: float = 0.05,
        num_threads: int = 0,
        model: UrdfModel | None = None,
    ) -> None:
        super().__init__()
        self.scene = as_robot_scene(scene, options)
        self.file = Path(self.scene.file)
        self.options = self.scene.options
        self.edge_step = float(edge_step)
        self.num_threads = resolve_workers(num_threads)
        self.model = model if model is not None else urdf_model(self.scene)
        self.lower = self.model.lower.copy()
        self.upper = self.model.upper.copy()
        m = self.model
        geo_link = np.array([g.link for g in m.geometries], dtype=int)
        pairs, pads = [], []
        for (a, b), pad in zip(m.pairs, m.pair_padding):
            for ga in np.flatnonzero(geo_link == a):
                for gb in np.flatnonzero(geo_link == b):
                    pairs.append((ga, gb))
                    pads.append(pad)
        self._gpairs = np.array(pairs, dtype=int).reshape(-1, 2)
        self._gpad = np.array(pads, dtype=float)
        boxes = [g.local_box() for g in m.geometries]
        self._box_c = np.array([c for c, _ in boxes]).reshape(-1, 3)
        self._box_h = np.array([h for _, h in boxes]).reshape(-1, 3)
        # Geometries that never move (on links welded to the world).
        self._static = np.array([m.group[g.link] == m.group[0] for g in m.geometries], dtype=bool)
        self._pool = WorkerPool()
        self._setup()

    @property
    def dof_names(self) -> list[str]:
        return list(self.model.dof_names)

    def rebuild_args(self) -> tuple:
        return (type(self), self.scene, self.edge_step)

    def __reduce__(self):
        return (_rebuild, self.rebuild_args())

    # -- to implement -------------------------------------------------------------------
    def _setup(self) -> None:
        raise NotImplementedError

    def _narrow(self, poses: np.ndarray, cfg: np.ndarray, pair: np.ndarray) -> np.ndarray:
        """Whether each candidate (configuration ``cfg[c]``, geometry pair
        ``self._gpairs[pair[c]]``) collides, given the geometry poses (N, G, 4, 4).
        Candidates come sorted by configuration; an implementation may skip the rest of
        a configuration's candidates once one collides (leave them False)."""
        raise NotImplementedError

    # -- points -------------------------------------------------------------------------
    def _points_free(self, points: np.ndarray) -> np.ndarray:
        free = np.ones(points.shape[0], dtype=bool)
        if self._gpairs.shape[0] == 0:
            return free
        for s in range(0, points.shape[0], _BATCH):
            q = points[s : s + _BATCH]
            poses = self.model.geometry_poses(q)
            cfg, pair = self._candidates(poses)
            if cfg.size:
                hit = self._narrow(poses, cfg, pair)
                free[s + np.unique(cfg[hit])] = False
        return free

    def _candidates(self, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        R = poses[:, :, :3, :3]
        c = np.einsum("ngij,gj->ngi", R, self._box_c) + poses[:, :, :3, 3]
        h = np.einsum("ngij,gj->ngi", np.abs(R), self._box_h)
        a, b = self._gpairs[:, 0], self._gpairs[:, 1]
        gap = np.abs(c[:, a] - c[:, b]) - h[:, a] - h[:, b]  # (N, P, 3)
        near = np.all(gap <= self._gpad[None, :, None] + 1e-9, axis=2)
        cfg, pair = np.nonzero(near)  # sorted by configuration
        return cfg, pair

    # -- segments -----------------------------------------------------------------------
    def _segments_free(self, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
        free = np.ones(starts.shape[0], dtype=bool)
        for s in range(0, starts.shape[0], _PAIR_CHUNK):
            a, b = starts[s : s + _PAIR_CHUNK], ends[s : s + _PAIR_CHUNK]
            free[s : s + a.shape[0]] = self._segment_block(a, b)
        return free

    def _segment_block(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        length = np.linalg.norm(b - a, axis=1)
        steps = np.maximum(1, np.ceil(length / self.edge_step - 1e-12)).astype(int)
        seg, k, rank = segment_schedule(steps)
        free = np.ones(a.shape[0], dtype=bool)
        lo = 0
        width = 2
        top = int(rank.max()) + 1 if rank.size else 0
        bounds = np.searchsorted(rank, np.arange(top + 1))
        while lo < top:
            hi = min(top, lo + width)
            sl = slice(bounds[lo], bounds[hi])
            s_, k_ = seg[sl], k[sl]
            alive = free[s_]
            s_, k_ = s_[alive], k_[alive]
            if s_.size:
                t = (k_ / steps[s_])[:, None]
                pts = a[s_] + t * (b[s_] - a[s_])
                ok = self._points_free(pts)
                free[s_[~ok]] = False
            lo = hi
            width *= 2
        return free

    # -- visibility graph ---------------------------------------------------------------
    def visibility_graph(self, points: np.ndarray, progress=None) -> sp.csr_array:
        pts = self._as_points(points)
        k = pts.shape[0]
        iu, ju = np.triu_indices(k, 1)
        workers = min(self.num_threads, os.cpu_count() or 1)
        if workers <= 1 or iu.shape[0] < _PARALLEL_MIN_PAIRS:
            return super().visibility_graph(pts, progress=progress)
        self.segment_checks += iu.shape[0]
        inside = self.within_limits(pts)
        keep = inside[iu] & inside[ju]
        iu, ju = iu[keep], ju[keep]
        pool = self._pool.get(workers, _worker_init, self.rebuild_args())
        chunks = np.array_split(np.arange(iu.shape[0]), 8 * workers)
        futures = [pool.submit(_worker_segments, pts[iu[c]], pts[ju[c]]) for c in chunks if c.size]
        visible = _collect(futures, progress, iu.shape[0])
        return adjacency_from_pairs(k, iu[visible], ju[visible])

    def close(self) -> None:
        """Stop the worker processes (also done at interpreter exit)."""
        self._pool.close()


def _rebuild(cls, scene, edge_step):
    return cls(scene, edge_step=edge_step, num_threads=1)


_WORKER: RobotChecker | None = None


def _worker_init(cls, scene, edge_step) -> None:
    global _WORKER
    _WORKER = _rebuild(cls, scene, edge_step)


def _worker_segments(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return _WORKER.check_segments(a, b)


def _collect(futures, progress, total: int) -> np.ndarray:
    """The futures' masks in order, telling ``progress`` the pairs done as each arrives."""
    out, done = [], 0
    for f in futures:
        out.append(f.result())
        done += out[-1].shape[0]
        if progress is not None:
            progress(done, total)
    return np.concatenate(out) if out else np.zeros(0, bool)
