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
and of two links only through the joints above exactly one of them (per-link bounds
``Wl``), which certifies more. A segment is free when
such certified pieces cover it: bisection from both ends, breadth first (coarse to
fine), one configuration gap per interval; it collides when a checked configuration
collides. A segment that needs more than ``max_evals`` configurations is counted as
not free (reported in ``undecided_segments``), so no answer is ever optimistic.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import scipy.sparse as sp

from vcc_pipeline.checker import CollisionChecker, adjacency_from_pairs

from . import kernels
from .model import LinkSpheres, build_link_spheres, hull_halfspaces, write_sphere_urdf

__all__ = ["SphereChecker", "compile_scene", "joint_motion_bounds"]

_KIND = {"box": 0, "sphere": 1, "cylinder": 2, "capsule": 3, "convex": 4}
_PAIR_BLOCK = 1 << 20  # segments per kernel call in the visibility graph


def _link_bounds(spheres: LinkSpheres, L: int) -> tuple[np.ndarray, np.ndarray]:
    lb_c, lb_r = np.zeros((L, 3)), np.zeros(L)
    for lk in range(L):
        sel = spheres.link == lk
        if sel.any():
            c = spheres.centre[sel]
            centre = 0.5 * (c.min(axis=0) + c.max(axis=0))
            lb_c[lk] = centre
            lb_r[lk] = np.max(np.linalg.norm(c - centre, axis=1) + spheres.radius[sel]) + 1e-9
    return lb_c, lb_r


def _obstacles(model, static: np.ndarray):
    """Obstacle arrays (world frame) of the geometries on links that never move."""
    T0 = model.link_poses(np.zeros((1, model.dimension)))[0]
    kinds, poses, sizes, pl_start, planes, bc, br, index = [], [], [], [0], [], [], [], {}
    for gi, g in enumerate(model.geometries):
        if not static[g.link]:
            continue
        T = T0[g.link] @ g.origin
        index[gi] = len(kinds)
        kinds.append(_KIND[g.kind])
        poses.append(T)
        if g.kind == "box":
            sizes.append(0.5 * np.asarray(g.size, dtype=float))
        elif g.kind in ("cylinder", "capsule"):
            sizes.append(np.array([g.size[0], 0.5 * g.size[1], 0.0]))
        elif g.kind == "sphere":
            sizes.append(np.array([g.size[0], 0.0, 0.0]))
        else:
            sizes.append(np.zeros(3))
            A, b = hull_halfspaces(g.vertices)
            Aw = A @ T[:3, :3].T
            planes.append(np.column_stack([Aw, b + Aw @ T[:3, 3]]))
        pl_start.append(pl_start[-1] + (len(planes[-1]) if g.kind == "convex" else 0))
        c, h = g.local_box()
        if g.kind == "capsule":
            h = h + np.array([0, 0, g.size[0]])
        bc.append(T[:3, :3] @ c + T[:3, 3])
        br.append(float(np.linalg.norm(h)) + 1e-9)
    planes = np.concatenate(planes) if planes else np.zeros((0, 4))
    arr = lambda x, shape: np.array(x, dtype=float).reshape(shape)  # noqa: E731
    return (
        np.array(kinds, dtype=np.int64),
        arr(poses, (-1, 4, 4)),
        arr(sizes, (-1, 3)),
        np.array(pl_start, dtype=np.int64),
        np.ascontiguousarray(planes),
        arr(bc, (-1, 3)),
        arr(br, (-1,)),
    ), index


def compile_scene(model, spheres: LinkSpheres) -> tuple:
    """The tuple of arrays the kernels read (see :mod:`vcc_spheres.kernels`)."""
    L = model.num_links
    moving = model.group != model.group[0]
    jkind = np.array([{"revolute": 1, "prismatic": 2}.get(k, 0) for k in model.joint_type], dtype=np.int64)
    order = np.argsort(spheres.link, kind="stable")
    link, centre, radius = spheres.link[order], spheres.centre[order], spheres.radius[order]
    sp_start = np.searchsorted(link, np.arange(L + 1)).astype(np.int64)
    lb_c, lb_r = _link_bounds(spheres, L)
    obstacles, index = _obstacles(model, ~moving)
    geo_link = np.array([g.link for g in model.geometries], dtype=int)
    ck, sf = [], []
    for (a, b), pad in zip(model.pairs, model.pair_padding):
        if moving[a] and moving[b]:
            sf.append((a, b, pad))
        elif moving[a] != moving[b]:
            m, s = (a, b) if moving[a] else (b, a)
            ck.extend((m, index[gi], pad) for gi in np.flatnonzero(geo_link == s))
    ck = np.array(ck, dtype=float).reshape(-1, 3)
    sf = np.array(sf, dtype=float).reshape(-1, 3)
    i64 = lambda x: np.ascontiguousarray(x, dtype=np.int64)  # noqa: E731
    f64 = lambda x: np.ascontiguousarray(x, dtype=float)  # noqa: E731
    dof_link, ds_start, ds_link = _downstream(model, sp_start)
    spread = np.zeros(L)
    for lk in range(L):
        if sp_start[lk + 1] > sp_start[lk]:
            spread[lk] = np.max(np.linalg.norm(centre[sp_start[lk] : sp_start[lk + 1]] - lb_c[lk], axis=1))
    Wl = link_motion_bounds(model, spheres)
    up = _upstream(model)
    Wp = np.array([(Wl[a] + Wl[b]) * (up[a] != up[b]) for a, b in sf[:, :2].astype(int)]).reshape(
        -1, model.dimension
    )
    return (
        i64(model.parent),
        f64(model.origin),
        jkind,
        f64(model.axis),
        i64(model.dof),
        i64(model.order),
        sp_start,
        f64(centre),
        f64(radius),
        f64(lb_c),
        f64(lb_r),
        *obstacles,
        i64(ck[:, 0]),
        i64(ck[:, 1]),
        f64(ck[:, 2]),
        i64(sf[:, 0]),
        i64(sf[:, 1]),
        f64(sf[:, 2]),
        dof_link,
        ds_start,
        ds_link,
        f64(spread),
        f64(Wl),
        f64(Wp),
    )


def _downstream(model, sp_start):
    """Per DOF: its link, and (CSR) the links with spheres at or below it."""
    n = model.dimension
    dof_link = np.zeros(n, dtype=np.int64)
    rows: list[list[int]] = [[] for _ in range(n)]
    for lk in range(model.num_links):
        if sp_start[lk + 1] == sp_start[lk]:
            continue
        k = lk
        while k > 0:
            if model.dof[k] >= 0:
                rows[model.dof[k]].append(lk)
            k = int(model.parent[k])
    for lk in range(model.num_links):
        if model.dof[lk] >= 0:
            dof_link[model.dof[lk]] = lk
    ds_start = np.cumsum([0] + [len(r) for r in rows]).astype(np.int64)
    ds_link = np.array([lk for r in rows for lk in r], dtype=np.int64)
    return dof_link, ds_start, ds_link


def _upstream(model) -> np.ndarray:
    """(L, n): whether each DOF's joint is at or above each link."""
    up = np.zeros((model.num_links, model.dimension), dtype=bool)
    for lk in range(model.num_links):
        k = lk
        while k > 0:
            if model.dof[k] >= 0:
                up[lk, model.dof[k]] = True
            k = int(model.parent[k])
    return up


def link_motion_bounds(model, spheres: LinkSpheres) -> np.ndarray:
    """(L, n): per link and DOF, a bound on how far the link's sphere centres move per
    unit of the joint (0 for joints not above the link)."""
    out = np.zeros((model.num_links, model.dimension))
    for lk in np.unique(spheres.link):
        sel = spheres.link == lk
        out[lk] = joint_motion_bounds(
            model, LinkSpheres(spheres.link[sel], spheres.centre[sel], spheres.radius[sel], {})
        )
    return out


def joint_motion_bounds(model, spheres: LinkSpheres) -> np.ndarray:
    """Per DOF, an upper bound on how far any robot sphere centre moves per unit of the
    joint (metres per radian or per metre)."""
    w = np.zeros(model.dimension)
    travel = np.zeros(model.num_links)
    for lk in range(model.num_links):
        if model.joint_type[lk] == "prismatic":
            d = model.dof[lk]
            travel[lk] = max(abs(model.lower[d]), abs(model.upper[d]))
    step = np.linalg.norm(model.origin[:, :3, 3], axis=1) + travel
    for s in range(len(spheres.radius)):
        lk, c = int(spheres.link[s]), spheres.centre[s]
        reach, k = float(np.linalg.norm(c)), lk  # |centre - frame k's origin| bound
        while k > 0:
            d = model.dof[k]
            if d >= 0:
                if model.joint_type[k] == "prismatic":
                    w[d] = max(w[d], 1.0)
                else:
                    a = model.axis[k]
                    own = np.linalg.norm(c - (c @ a) * a) if k == lk else reach
                    w[d] = max(w[d], own)
            reach += step[k]
            k = int(model.parent[k])
    return w


class SphereChecker(CollisionChecker):
    """Collision queries on the sphere model of a URDF scene (``model``: a
    :class:`vcc_urdf.urdf.UrdfModel`; ``file`` and ``options`` rebuild it in another
    process). Sphere parameters: ``protrusion`` (metres, per geometry) unless
    ``spheres_per_link`` is given; ``max_spheres`` per geometry."""

    def __init__(
        self,
        model,
        *,
        protrusion: float = 0.01,
        spheres_per_link: int | None = None,
        max_spheres: int = 256,
        edge_mode: str = "certified",
        edge_step: float = 0.05,
        max_evals: int = 20000,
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
        self._kw = dict(
            protrusion=protrusion,
            spheres_per_link=spheres_per_link,
            max_spheres=max_spheres,
            edge_mode=edge_mode,
            edge_step=edge_step,
            max_evals=max_evals,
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
        self.scene = compile_scene(model, self.spheres)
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
    def _gaps(self, points: np.ndarray, exact: bool = False, cap: float = np.inf) -> np.ndarray:
        return kernels.gaps(np.ascontiguousarray(points, dtype=float), self.scene, cap, exact)

    def _points_free(self, points: np.ndarray) -> np.ndarray:
        return self._gaps(points, cap=1e-9) > 0.0

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """Per configuration, the smallest gap (metres) between robot spheres and the
        obstacles or the other checked links, minus the pair's padding; negative in
        collision (a lower bound against mesh obstacles). Joint limits are not applied."""
        return self._gaps(self._as_points(points), exact=True)

    def _segments_free(self, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
        M = starts.shape[0]
        P = np.ascontiguousarray(np.vstack([starts, ends]))
        idx = np.arange(M, dtype=np.int64)
        return self._segment_status(P, idx, idx + M, self._gaps(P)) == 1

    def _segment_status(self, P, ii, jj, D) -> np.ndarray:
        status = kernels.segments(
            P,
            ii,
            jj,
            D,
            self.weights,
            self.scene,
            self.edge_mode == "certified",
            self.edge_step,
            self.max_evals,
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
        inside = np.all((pts >= self.lower) & (pts <= self.upper), axis=1)
        D = np.full(k, -1.0)
        if inside.any():
            D[inside] = self._gaps(pts[inside])
        idx = np.flatnonzero(D > 0)
        if idx.size < 2:
            return sp.csr_array((k, k), dtype=bool)
        sub, Dsub = np.ascontiguousarray(pts[idx]), D[idx]
        iu, ju = np.triu_indices(idx.size, 1)
        keep = np.zeros(iu.size, dtype=bool)
        for s in range(0, iu.size, _PAIR_BLOCK):
            sl = slice(s, s + _PAIR_BLOCK)
            keep[sl] = self._segment_status(sub, iu[sl], ju[sl], Dsub) == 1
        return adjacency_from_pairs(k, idx[iu[keep]], idx[ju[keep]])


def _rebuild(file, options, kw):
    from vcc_urdf.urdf import load_urdf_model

    return SphereChecker(load_urdf_model(Path(file), options), options=options, **kw)
