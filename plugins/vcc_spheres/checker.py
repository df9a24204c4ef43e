"""``SphereChecker``: a :class:`~vcc_pipeline.checker.CollisionChecker` on a URDF scene
whose moving links are replaced by enclosing spheres (:mod:`vcc_spheres.model`) and
whose fixed links and extra boxes stay exact obstacles (convex meshes as H-polytopes,
tested conservatively), with the numba kernels of :mod:`vcc_spheres.kernels`.

Certified segments (``edge_mode = "certified"``): per DOF i a bound ``w[i]`` on how far
any robot sphere centre moves per unit of joint i (prismatic: 1; revolute: the largest
distance from the joint's axis to a sphere centre downstream, bounded by the chain of
joint offsets, as the links may turn). The gap of a configuration (balls against
obstacles, balls against balls) is 1-Lipschitz in the centres, and the relative motion
of two links depends only on the joints on the path between them, so ``gap(q) > 0``
certifies every ``q'`` with ``sum_i w[i] |q'_i - q_i| < gap(q)``; check by check, the
gap of one link against an obstacle changes only through the joints above that link,
and of two links only through the joints above exactly one of them (rate rows per
check, :mod:`vcc_spheres.layout`), with the joints' current axis distances, which
certifies more (:func:`vcc_spheres.kernels._radius`). A segment is free when such
certified pieces cover it: bisection from both ends, breadth first (coarse to fine),
one configuration per interval; it collides when a checked configuration
collides. A segment that needs more than ``max_evals`` configurations is counted as
not free (reported in ``undecided_segments``), so no answer is ever optimistic.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import scipy.sparse as sp

from vcc_pipeline.checker import CollisionChecker, adjacency_from_pairs

from . import kernels, lanes
from .layout import compile_scene, joint_motion_bounds
from .model import build_link_spheres, write_sphere_urdf

__all__ = ["SphereChecker", "compile_scene", "joint_motion_bounds"]  # re-exported from layout

_PAIR_BLOCK = 1 << 20  # segments per kernel call in the visibility graph


class SphereChecker(CollisionChecker):
    """Collision queries on the sphere model of a URDF scene (``model``: a
    :class:`vcc_urdf.urdf.UrdfModel`; ``file`` and ``options`` rebuild it in another
    process). Sphere parameters: ``protrusion`` (metres, per geometry) unless
    ``spheres_per_link`` is given; ``max_spheres`` per geometry. ``refine``: in a
    certified segment, bounds at least this share of what they must reach are kept
    instead of refined (1: refine all; fewer configurations checked, each costs more)."""

    def __init__(
        self,
        model,
        *,
        protrusion: float = 0.004,
        spheres_per_link: int | None = None,
        max_spheres: int = 1024,
        edge_mode: str = "certified",
        edge_step: float = 0.05,
        max_evals: int = 20000,
        refine: float = 0.75,
        num_threads: int = 0,
        cache_dir: Path | None = None,
        export_urdf: Path | None = None,
        options=None,
    ) -> None:
        super().__init__()
        if edge_mode not in ("certified", "sampled"):
            raise ValueError(f"edge_mode must be 'certified' or 'sampled', not {edge_mode!r}")
        self.model = model
        self.file, self.options = Path(model.file), options
        self.edge_mode, self.edge_step, self.max_evals = edge_mode, float(edge_step), int(max_evals)
        if not 0.0 < refine <= 1.0:
            raise ValueError(f"refine must be in (0, 1], not {refine!r}")
        self.refine = float(refine)
        self._kw = dict(
            protrusion=protrusion,
            spheres_per_link=spheres_per_link,
            max_spheres=max_spheres,
            edge_mode=edge_mode,
            edge_step=edge_step,
            max_evals=max_evals,
            refine=refine,
            num_threads=num_threads,
            cache_dir=cache_dir,
        )
        self.lower, self.upper = model.lower.copy(), model.upper.copy()
        moving = model.group != model.group[0]
        self.spheres = build_link_spheres(
            model,
            moving,
            protrusion_target=protrusion,
            spheres_per_link=spheres_per_link,
            max_spheres=max_spheres,
            cache_dir=cache_dir,
        )
        self.scene, self.tree = compile_scene(model, self.spheres, cache_dir)
        self._check_groups = lanes.check_groups(self.scene)
        self.weights = joint_motion_bounds(model, self.spheres)
        self.undecided_segments = 0
        self.segment_configs = 0  # configurations checked inside segments (about)
        if num_threads > 0:
            import numba

            numba.set_num_threads(min(int(num_threads), numba.config.NUMBA_NUM_THREADS))
        if export_urdf is not None:
            write_sphere_urdf(model, self.spheres, export_urdf)

    @property
    def dof_names(self) -> list[str]:
        return list(self.model.dof_names)

    @property
    def num_spheres(self) -> int:
        return int(self.spheres.radius.shape[0])

    def __reduce__(self):
        return (_rebuild, (str(self.file), self.options, self._kw))

    # -- queries ------------------------------------------------------------------------
    def _points_free(self, points: np.ndarray) -> np.ndarray:
        return lanes.points_free(np.ascontiguousarray(points, dtype=float), self.scene, self._check_groups)

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """Per configuration, the smallest gap (metres) between robot spheres and the
        obstacles or the other checked links, minus the pair's padding; negative in
        collision (a lower bound against mesh obstacles). Joint limits are not applied."""
        return kernels.gaps(self._as_points(points), self.scene, np.inf, True)

    def _segments_free(self, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
        M = starts.shape[0]
        P = np.ascontiguousarray(np.vstack([starts, ends]), dtype=float)
        idx = np.arange(M, dtype=np.int64)
        return self._segment_status(P, idx, idx + M, kernels.point_data(P, self.scene)) == 1

    def _segment_status(self, P, ii, jj, data) -> np.ndarray:
        status = kernels.segments(
            P,
            ii,
            jj,
            *data,
            self.weights,
            self.scene,
            self.edge_mode == "certified",
            self.edge_step,
            self.max_evals,
            self.refine,
        )
        self.undecided_segments += int(np.count_nonzero(status == -(1 << 40)))
        self.segment_configs += int(np.sum(np.abs(status[status != -(1 << 40)])))
        return np.where(status > 0, 1, 0)

    def visibility_graph(self, points: np.ndarray) -> sp.csr_array:
        """Symmetric boolean K x K adjacency; points outside the limits or in collision
        get no edges. All pairs of free points in a few batched kernel calls."""
        pts = self._as_points(points)
        k = pts.shape[0]
        self.segment_checks += k * (k - 1) // 2
        idx = np.flatnonzero(self._free_within_limits(pts))
        if idx.size < 2:
            return sp.csr_array((k, k), dtype=bool)
        sub = np.ascontiguousarray(pts[idx], dtype=float)
        data = kernels.point_data(sub, self.scene)  # reused at every segment's ends
        iu, ju = np.triu_indices(idx.size, 1)
        keep = np.zeros(iu.size, dtype=bool)
        for s in range(0, iu.size, _PAIR_BLOCK):
            sl = slice(s, s + _PAIR_BLOCK)
            keep[sl] = self._segment_status(sub, iu[sl], ju[sl], data) == 1
        return adjacency_from_pairs(k, idx[iu[keep]], idx[ju[keep]])


def _rebuild(file, options, kw):
    from vcc_urdf.urdf import load_urdf_model

    return SphereChecker(load_urdf_model(Path(file), options), options=options, **kw)
