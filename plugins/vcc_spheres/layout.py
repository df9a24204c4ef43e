"""The arrays the kernels read (:func:`compile_scene`), built once per checker.

- **Units.** Each moving link's spheres are one unit (a kinematic node of the kernels),
  except the spheres of a geometry that is a solid of revolution about the link's own
  revolute joint axis (a cylinder or capsule coaxial with it, a sphere on it): turning
  the joint leaves that solid where it is, so its spheres are a unit of their own fixed
  to the joint's parent frame (the link frame at angle 0), checked against what the link
  is checked against. The union of the units' spheres still contains every geometry at
  every configuration, and those spheres no longer move with that joint.
- **Hierarchy.** Per unit a bounding sphere and about sqrt(m) group spheres (k-means on
  the m fine centres; each group sphere contains its fine spheres), tested first.
- **Checks.** One list of (unit, obstacle) and (unit, unit) checks, each with a row of
  rates: per joint, how fast the check's gap can change per unit of that joint. A unit
  against an obstacle: the chain bounds of the joints above the unit; two units: the
  joints above exactly one of them. A joint whose parent is static and whose axis is the
  symmetry axis of a static cylinder, capsule or sphere turns everything below it
  rigidly about that axis, so it changes no such check's gap: its rate there is 0.
- **Static culling.** A (unit, obstacle) check is dropped when the unit can never come
  within its padding of the obstacle's bounding sphere at any configuration (its spheres
  stay within a chain bound of the point where its topmost revolute joint's axis meets
  a static frame).
- **Order.** Checks are sorted by how often they collide on 1,000 uniform
  configurations (seed 0), so a colliding configuration exits early.
- **Tables.** A check whose gap depends on at most 2 joints (a nonzero rate) gets a
  grid over those joints' limits (4096 cells for one joint, 256 x 256 for two, one for
  none; a 2-joint grid is made finer, up to 1024 x 1024, while more than 2 % of its
  free cells get no positive bound) whose every cell holds a lower bound of the gap
  anywhere in the cell (the capped gap at its centre minus what the rates let it fall
  within the cell, -inf where the centre collides), and a pyramid of minima over 2 x 2
  cells. A point check skips the check's spheres where its cell proves it clear; a
  certified segment drops the check when the cells along the segment prove it positive
  all the way (its rate is then 0 there). Cached on disk beside the sphere sets.
"""

from __future__ import annotations

import hashlib
import os
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import kernels
from .model import LinkSpheres, hull_halfspaces, sphere_cache_dir

__all__ = ["Tree", "compile_scene", "joint_motion_bounds", "single_check"]

_KIND = {"box": 0, "sphere": 1, "cylinder": 2, "capsule": 3, "convex": 4}
_EPS = 1e-9


@dataclass
class Tree:
    """The kinematic tree of the units (the model's links, then the fixed units)."""

    parent: np.ndarray
    origin: np.ndarray
    joint_type: list
    axis: np.ndarray
    dof: np.ndarray
    order: list
    lower: np.ndarray
    upper: np.ndarray
    owner: np.ndarray  # (U,) the model link each unit belongs to

    @property
    def num_links(self) -> int:
        return len(self.parent)

    @property
    def dimension(self) -> int:
        return len(self.lower)


def _symmetric(axis_a, point, kind, R, c) -> bool:
    """Whether a cylinder/capsule (axis R z through c) or sphere (centre c) is a solid
    of revolution about the line through ``point`` along unit ``axis_a``."""
    off = c - point
    if np.linalg.norm(off - (off @ axis_a) * axis_a) > _EPS:
        return False
    if kind == "sphere":
        return True
    return kind in ("cylinder", "capsule") and np.linalg.norm(np.cross(R[:, 2], axis_a)) < _EPS


def _units(model, spheres: LinkSpheres) -> tuple[Tree, np.ndarray]:
    """The tree with a fixed unit per link whose joint-symmetric geometries moved there,
    and each sphere's unit."""
    unit = spheres.link.copy()
    extra: dict[int, int] = {}
    L = model.num_links
    for s, (lk, gi) in enumerate(zip(spheres.link, spheres.geometry)):
        g = model.geometries[gi]
        if model.joint_type[lk] != "revolute":
            continue
        a = model.axis[lk] / np.linalg.norm(model.axis[lk])
        if _symmetric(a, np.zeros(3), g.kind, g.origin[:3, :3], g.origin[:3, 3]):
            unit[s] = extra.setdefault(int(lk), L + len(extra))
    links = sorted(extra, key=extra.get)
    tree = Tree(
        parent=np.concatenate([model.parent, [model.parent[lk] for lk in links]]).astype(np.int64),
        origin=np.concatenate([model.origin, model.origin[links].reshape(-1, 4, 4)]),
        joint_type=list(model.joint_type) + ["fixed"] * len(links),
        axis=np.concatenate([model.axis, np.zeros((len(links), 3))]),
        dof=np.concatenate([model.dof, np.full(len(links), -1)]).astype(np.int64),
        order=list(model.order) + [L + i for i in range(len(links))],
        lower=model.lower,
        upper=model.upper,
        owner=np.concatenate([np.arange(L), links]).astype(np.int64),
    )
    return tree, unit


def _groups(centre, radius, unit, U):
    """Fine spheres sorted by unit and group; per unit its group range, per group its
    centre, radius and fine range; per unit its bounding sphere and spread."""
    from scipy.cluster.vq import kmeans2

    order, gr_start, gr_c, gr_r, gr_sp = [], [0], [], [], [0]
    lb_c, lb_r, spread = np.zeros((U, 3)), np.zeros(U), np.zeros(U)
    for u in range(U):
        idx = np.flatnonzero(unit == u)
        if idx.size:
            c = centre[idx]
            mid = 0.5 * (c.min(axis=0) + c.max(axis=0))
            lb_c[u] = mid
            lb_r[u] = np.max(np.linalg.norm(c - mid, axis=1) + radius[idx]) + _EPS
            spread[u] = np.max(np.linalg.norm(c - mid, axis=1))
            k = max(1, int(round(2.0 * np.sqrt(idx.size))))  # measured best on iiwa7 (1, 2, 3x sqrt)
            k = min(k, len(np.unique(c, axis=0)))
            if k > 1:
                with warnings.catch_warnings():  # an empty cluster is simply no group
                    warnings.simplefilter("ignore")
                    _, label = kmeans2(c, k, seed=np.random.default_rng(0), minit="++")
            else:
                label = np.zeros(idx.size, dtype=int)
            for g in np.unique(label):
                sel = idx[label == g]
                gc = centre[sel].mean(axis=0)
                gr_c.append(gc)
                gr_r.append(np.max(np.linalg.norm(centre[sel] - gc, axis=1) + radius[sel]) + _EPS)
                order.extend(sel.tolist())
                gr_sp.append(len(order))
        gr_start.append(len(gr_c))
    arr = np.array
    return (
        arr(order, dtype=np.int64),
        arr(gr_start, dtype=np.int64),
        arr(gr_c, dtype=float).reshape(-1, 3),
        arr(gr_r, dtype=float),
        arr(gr_sp, dtype=np.int64),
        lb_c,
        lb_r,
        spread,
    )


def _obstacles(model, static: np.ndarray):
    """Obstacle arrays (world frame) of the geometries on links that never move, and the
    index of each such geometry among them."""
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
        br.append(float(np.linalg.norm(h)) + _EPS)
    planes = np.concatenate(planes) if planes else np.zeros((0, 4))
    arr = lambda x, shape: np.array(x, dtype=float).reshape(shape)  # noqa: E731
    obstacles = (
        np.array(kinds, dtype=np.int64),
        arr(poses, (-1, 4, 4)),
        arr(sizes, (-1, 3)),
        np.array(pl_start, dtype=np.int64),
        np.ascontiguousarray(planes),
        arr(bc, (-1, 3)),
        arr(br, (-1,)),
    )
    return obstacles, index


def _upstream(tree) -> np.ndarray:
    """(U, n): whether each DOF's joint is at or above each unit."""
    up = np.zeros((tree.num_links, tree.dimension), dtype=bool)
    for lk in range(tree.num_links):
        k = lk
        while k > 0:
            if tree.dof[k] >= 0:
                up[lk, tree.dof[k]] = True
            k = int(tree.parent[k])
    return up


def _downstream(tree, has):
    """Per DOF: its link, and (CSR) the units with spheres at or below it."""
    n = tree.dimension
    dof_link = np.zeros(n, dtype=np.int64)
    up = _upstream(tree)
    rows = [np.flatnonzero(up[:, k] & has) for k in range(n)]
    for lk in range(tree.num_links):
        if tree.dof[lk] >= 0:
            dof_link[tree.dof[lk]] = lk
    ds_start = np.cumsum([0] + [len(r) for r in rows]).astype(np.int64)
    ds_link = np.concatenate(rows).astype(np.int64) if rows else np.zeros(0, np.int64)
    return dof_link, ds_start, ds_link


def joint_motion_bounds(model, spheres: LinkSpheres) -> np.ndarray:
    """Per DOF, an upper bound on how far any of ``spheres``' centres moves per unit of
    the joint (metres per radian or per metre); ``model`` is a URDF model or a
    :class:`Tree` (``spheres.link`` indexes its links)."""
    w = np.zeros(model.dimension)
    step = _steps(model)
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


def _steps(model) -> np.ndarray:
    """Per link, a bound on the distance from its frame's origin to its parent's."""
    travel = np.zeros(model.num_links)
    for lk in range(model.num_links):
        if model.joint_type[lk] == "prismatic":
            d = model.dof[lk]
            travel[lk] = max(abs(model.lower[d]), abs(model.upper[d]))
    return np.linalg.norm(model.origin[:, :3, 3], axis=1) + travel


def _reach(tree, moving, centre, radius, unit, U):
    """Per unit: (world point, radius) of a ball holding its spheres at every
    configuration, about its topmost revolute joint's origin; radius inf when the chain
    has a prismatic joint at its top."""
    step = _steps(tree)
    T0 = np.zeros((U, 3))
    out = np.full(U, np.inf)
    for u in range(U):
        sel = unit == u
        if not sel.any():
            continue
        chain, k = 0.0, u
        while moving[tree.owner[int(tree.parent[k])]]:
            chain += step[k]
            k = int(tree.parent[k])
        if tree.joint_type[k] != "revolute":
            continue
        T0[u] = _frame_origin(tree, k)
        out[u] = np.max(np.linalg.norm(centre[sel], axis=1) + radius[sel]) + chain
    return T0, out


def _frame_origin(tree, k) -> np.ndarray:
    """World origin of unit k's frame at the zero configuration (its parents static)."""
    T = np.eye(4)
    chain = []
    while k >= 0:
        chain.append(k)
        k = int(tree.parent[k])
    for lk in reversed(chain):
        if tree.parent[lk] >= 0:
            T = T @ tree.origin[lk]
    return T[:3, 3]


def _symmetric_joints(model, tree, obstacles, index, up) -> np.ndarray:
    """(O, n): joint d turns nothing relative to obstacle o (see the module's docstring)."""
    T0 = model.link_poses(np.zeros((1, model.dimension)))[0]
    moving = model.group != model.group[0]
    kinds = {v: model.geometries[gi].kind for gi, v in index.items()}
    out = np.zeros((len(kinds), model.dimension), dtype=bool)
    for lk in range(model.num_links):
        d = model.dof[lk]
        if d < 0 or model.joint_type[lk] != "revolute" or moving[model.parent[lk]]:
            continue
        J = T0[model.parent[lk]] @ model.origin[lk]
        a = J[:3, :3] @ model.axis[lk]
        a = a / np.linalg.norm(a)
        for o, kind in kinds.items():
            Tm = obstacles[1][o]
            out[o, d] = _symmetric(a, J[:3, 3], kind, Tm[:3, :3], Tm[:3, 3])
    return out


def _checks(model, tree, spheres_unit, Wl, obstacles, index, reach):
    """(kind, a, b, padding, rate row) of every check, before ordering."""
    moving = model.group != model.group[0]
    has = np.bincount(spheres_unit, minlength=tree.num_links) > 0
    units = {
        lk: [u for u in range(tree.num_links) if tree.owner[u] == lk and has[u]]
        for lk in range(model.num_links)
    }
    geo_link = np.array([g.link for g in model.geometries], dtype=int)
    up = _upstream(tree)
    sym = _symmetric_joints(model, tree, obstacles, index, up)
    p0, rad = reach
    rows = []
    for (a, b), pad in zip(model.pairs, model.pair_padding):
        if moving[a] and moving[b]:
            for ua in units[a]:
                for ub in units[b]:
                    sel = np.where(up[ua] & ~up[ub], ua, np.where(up[ub] & ~up[ua], ub, -1))
                    rows.append((1, ua, ub, pad, (Wl[ua] + Wl[ub]) * (up[ua] != up[ub]), sel))
        elif moving[a] != moving[b]:
            m, s = (a, b) if moving[a] else (b, a)
            for gi in np.flatnonzero(geo_link == s):
                o = index[gi]
                for u in units[m]:
                    if np.linalg.norm(p0[u] - obstacles[5][o]) - obstacles[6][o] - rad[u] > pad:
                        continue  # can never come close
                    rate = Wl[u] * ~sym[o]
                    rows.append((0, u, o, pad, rate, np.where(rate > 0, u, -1)))
    return rows


def compile_scene(model, spheres: LinkSpheres, cache_dir: Path | None = None) -> tuple:
    """The tuple of arrays the kernels read (see :mod:`vcc_spheres.kernels`), and the
    unit tree; the checks' tables are cached in ``cache_dir`` (see
    :func:`vcc_spheres.model.sphere_cache_dir`)."""
    moving = model.group != model.group[0]
    tree, unit = _units(model, spheres)
    U = tree.num_links
    order, gr_start, gr_c, gr_r, gr_sp, lb_c, lb_r, spread = _groups(spheres.centre, spheres.radius, unit, U)
    centre, radius, unit = spheres.centre[order], spheres.radius[order], unit[order]
    obstacles, index = _obstacles(model, ~moving)
    Wl = np.zeros((U, model.dimension))
    for u in range(U):
        sel = unit == u
        Wl[u] = joint_motion_bounds(tree, LinkSpheres(unit[sel], centre[sel], radius[sel], {}))
    reach = _reach(tree, moving, centre, radius, unit, U)
    rows = _checks(model, tree, unit, Wl, obstacles, index, reach)
    has = np.bincount(unit, minlength=U) > 0
    i64 = lambda x: np.ascontiguousarray(x, dtype=np.int64)  # noqa: E731
    f64 = lambda x: np.ascontiguousarray(x, dtype=float)  # noqa: E731
    jkind = np.array([{"revolute": 1, "prismatic": 2}.get(k, 0) for k in tree.joint_type], dtype=np.int64)
    head = (i64(tree.parent), f64(tree.origin), jkind, f64(tree.axis), i64(tree.dof), i64(tree.order))
    body = (f64(centre), f64(radius), gr_start, f64(gr_c), f64(gr_r), gr_sp, f64(lb_c), f64(lb_r))
    tail = (*_downstream(tree, has), f64(spread))
    checks = _check_arrays(rows, model.dimension)
    scene = head + body + obstacles + checks[:5] + tail + checks[5:] + _no_tables(len(rows))
    scene = _ordered(scene + _no_fields(U) + _no_upper(len(rows)), model, rows)
    tables = _tables(scene, model.lower, model.upper, sphere_cache_dir(cache_dir))
    fields = _fields(scene, reach)
    return scene[:31] + tables[:6] + fields[:5] + tables[6:] + fields[5:], tree


def _check_arrays(rows, n) -> tuple:
    return (
        np.array([r[0] for r in rows], dtype=np.int64),
        np.array([r[1] for r in rows], dtype=np.int64),
        np.array([r[2] for r in rows], dtype=np.int64),
        np.array([r[3] for r in rows], dtype=float),
        np.ascontiguousarray(np.array([r[4] for r in rows], dtype=float).reshape(-1, n)),
        np.ascontiguousarray(np.array([r[5] for r in rows], dtype=np.int64).reshape(-1, n)),
    )


def _ordered(scene, model, rows) -> tuple:
    """The scene with its checks sorted by collision frequency on a fixed sample."""
    if not rows:
        return scene
    q = np.random.default_rng(0).uniform(model.lower, model.upper, size=(1000, model.dimension))
    _, V, _ = kernels.point_data(q, scene)
    perm = np.argsort(-np.mean(V <= 0.0, axis=0), kind="stable")
    sort = lambda a: np.ascontiguousarray(a[perm])  # noqa: E731
    return scene[:21] + tuple(sort(a) for a in scene[21:26]) + scene[26:30] + (sort(scene[30]),) + scene[31:]


def single_check(scene, k: int) -> tuple:
    """The scene with check k alone and no tables or obstacle fields."""
    one = tuple(np.ascontiguousarray(a[k : k + 1]) for a in scene[21:26])
    sel = (np.ascontiguousarray(scene[30][k : k + 1]),)
    return scene[:21] + one + scene[26:30] + sel + _no_tables(1) + _no_fields(len(scene[0])) + _no_upper(1)


# -- obstacle fields ------------------------------------------------------------------
# Per unit with obstacle checks, a grid over the region its bounding centre can reach
# holding in each cell a lower bound of the distance from any point of the cell to the
# nearest of the unit's checked obstacles (the kernels' distance at the cell's centre
# minus half the cell's diagonal: it is 1-Lipschitz). Units checked against the same
# obstacles share a grid. One lookup per unit and configuration then clears all of the
# unit's obstacle checks whose padding it exceeds by the limit. Per cell also a mask of
# the grid's obstacles (sorted, bit i % NEAR_BITS of word i // NEAR_BITS) that a unit of
# the grid may come within NEAR_SLACK of from that cell (its bounding radius plus its
# largest padding): the checks against the others are clear there.
_FIELD_CELLS = 64  # per axis
NEAR_BITS = 31  # obstacles per int32 word of a near mask (kept non-negative)
NEAR_SLACK = 1e-6  # metres; at least the limit of any query that skips by the masks


def _no_fields(U: int) -> tuple:
    """Field arrays (see :mod:`vcc_spheres.kernels`) for U units without fields."""
    return (np.full(U, -1, dtype=np.int64), np.zeros(3), np.zeros(3), np.ones(3, dtype=np.int64), np.zeros(0))


def _fields(scene, reach) -> tuple:
    """The obstacle field arrays of ``scene`` (``reach``: per unit a ball holding it),
    then the upper field (per cell an upper bound of the distance from any point of it
    to the unit's checked obstacles) and the near masks."""
    U = len(scene[0])
    p0, rad = reach
    sets: dict[tuple, list[int]] = {}
    for u in range(U):
        obs = sorted(set(scene[23][(scene[21] == 0) & (scene[22] == u)].tolist()))
        if obs and np.isfinite(rad[u]):
            sets.setdefault(tuple(obs), []).append(u)
    if not sets:
        return _no_fields(U) + _no_upper(0)[2:]
    units = [u for us in sets.values() for u in us]
    lo = np.min(p0[units] - rad[units, None], axis=0)
    hi = np.max(p0[units] + rad[units, None], axis=0)
    n = np.full(3, _FIELD_CELLS, dtype=np.int64)
    h = (hi - lo) / n
    axes = [lo[i] + (np.arange(n[i]) + 0.5) * h[i] for i in range(3)]
    pts = np.ascontiguousarray(np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3))
    half = 0.5 * float(np.linalg.norm(h)) * (1 + 1e-9) + 1e-9
    off, values = np.full(U, -1, dtype=np.int64), []
    words = max(-(-len(obs) // NEAR_BITS) for obs in sets)
    near = np.zeros((len(sets) * len(pts), words), dtype=np.int32)
    for k, (obs, us) in enumerate(sets.items()):
        off[us] = k * len(pts)
        pad = np.array([np.max(scene[24][(scene[21] == 0) & (scene[22] == u)]) for u in us])
        far = half + float(np.max(scene[13][us] + pad)) + NEAR_SLACK
        centre = np.full(len(pts), np.inf)
        for i, b in enumerate(obs):
            d = kernels.obstacle_distance(pts, scene, np.array([b], dtype=np.int64))
            centre = np.minimum(centre, d)
            bit = np.where(d >= far, 0, 1 << (i % NEAR_BITS)).astype(np.int32)  # NaN: near
            near[k * len(pts) : (k + 1) * len(pts), i // NEAR_BITS] |= bit
        values.append(centre)
    centre = np.concatenate(values)
    return off, lo, 1.0 / h, n, np.ascontiguousarray(centre - half), np.ascontiguousarray(centre + half), near


# -- tables ---------------------------------------------------------------------------
# A check whose gap depends on at most 2 joints (rate > 0) gets a table over their
# limits: per cell, the gap at its centre (capped at _TABLE_CAP, a smaller value is a
# lower bound too) minus the most the rates let it fall within the cell (-inf where the
# centre collides), so every value is a lower bound of the check's gap anywhere in its
# cell; coarser levels (a pyramid,
# 2 x 2 cells into one, each the minimum) bound boxes of cells.
_TABLE_CELLS = {0: 1, 1: 4096, 2: 256}  # cells per joint, by the number of joints
# A 2-joint table doubles its cells per joint (up to _TABLE_MAX_CELLS) while more than
# _TABLE_LOST of its free cells have no positive bound: a link pair that nearly touches
# (the paper's iiwa7 scene, iiwa_link_5 against iiwa_link_7: a gap of 1-7 mm against 2.2 mm
# lost per 256 x 256 cell) otherwise goes to its spheres at most configurations.
_TABLE_MAX_CELLS = 1024
_TABLE_LOST = 0.02
_TABLE_CAP = 0.1
_LEVELS = 13  # log2(4096) + 1
_TABLE_VERSION = "2"
_UPPER_CELLS = 128  # upper tables: at most this many cells per joint


def _no_tables(nc: int) -> tuple:
    """Table arrays (see :mod:`vcc_spheres.kernels`) for nc checks without tables."""
    return (
        np.full((nc, 2), -1, dtype=np.int64),
        np.zeros((nc, 2)),
        np.zeros((nc, 2)),
        np.ones((nc, 2), dtype=np.int64),
        np.full((nc, _LEVELS), -1, dtype=np.int64),
        np.zeros(0),
    )


def _no_upper(nc: int) -> tuple:
    """Upper table, upper field and near mask arrays (see :mod:`vcc_spheres.kernels`) for
    nc checks and no fields."""
    return np.full((nc, 2), -1, dtype=np.int64), np.zeros(0), np.zeros(0), np.zeros((0, 1), dtype=np.int32)


def _tables(scene, lower, upper, cache: Path) -> tuple:
    """The table arrays of every check of ``scene`` with at most 2 joints, then its upper
    table arrays (the finest level's cell centre gaps, the deepest one at a colliding
    centre, plus what the rates let them rise within the cell: upper bounds of the gap
    anywhere in the cell)."""
    nc = len(scene[21])
    dim, lo, inv, cells, off = (np.array(a) for a in _no_tables(nc)[:5])
    up_off, values, up_values = np.array(_no_upper(nc)[0]), [], []
    at = up_at = 0
    for k in range(nc):
        J = np.flatnonzero(scene[25][k] > 0)
        if len(J) > 2:
            continue
        N = _TABLE_CELLS[len(J)]
        while True:
            width = (upper[J] - lower[J]) / N
            base = _cell_bounds(scene, k, J, N, lower, upper, cache)
            fall = 0.5 * float(np.sum(scene[25][k, J] * width)) * (1 + 1e-6) + 1e-9
            if len(J) < 2 or N >= _TABLE_MAX_CELLS or _lost(base, fall) <= _TABLE_LOST:
                break
            N *= 2
        # a found collision's gap is at least the smallest; the bound is kept at a
        # coarser level (the maximum over the cells it merges) that stays in the cache
        up, lev = (base + fall).reshape((N,) * len(J)), 0
        while up.shape and up.shape[0] > _UPPER_CELLS:
            up = up.reshape(tuple(x for n in up.shape for x in (n // 2, 2))).max(
                axis=tuple(range(1, up.ndim * 2, 2))
            )
            lev += 1
        if np.any(up <= 0.0):
            up_off[k] = up_at, lev
            up_values.append(up.ravel())
            up_at += up.size
        base = np.where(base > 0.0, base - fall, -np.inf)  # a collision stops the kernel early
        dim[k, : len(J)], lo[k, : len(J)], inv[k, : len(J)], cells[k, : len(J)] = J, lower[J], 1 / width, N
        for lev, level in enumerate(_pyramid(base.reshape((N,) * len(J)))):
            off[k, lev] = at
            values.append(level.ravel())
            at += level.size
    flat = np.concatenate(values) if values else np.zeros(0)
    up = np.concatenate(up_values) if up_values else np.zeros(0)
    return dim, lo, inv, cells, off, np.ascontiguousarray(flat), up_off, np.ascontiguousarray(up)


def _lost(centre: np.ndarray, fall: float) -> float:
    """The share of the cells with a free centre whose lower bound is not positive."""
    free = centre > 0.0
    return float(np.count_nonzero(free & (centre <= fall)) / max(1, np.count_nonzero(free)))


def _pyramid(base: np.ndarray) -> list[np.ndarray]:
    """Levels of minima over 2 x 2 (or 2) cells, finest first, down to one cell."""
    levels = [base]
    while levels[-1].size > 1:
        a = levels[-1]
        a = a.reshape(tuple(x for n in a.shape for x in (max(n // 2, 1), min(n, 2))))
        levels.append(a.min(axis=tuple(range(1, a.ndim, 2))))
    return levels


def cell_centres(J, N, lower, upper) -> np.ndarray:
    """The configurations at the centres of a table's N^len(J) cells over joints J (the
    other joints at the middle of their limits), in the table's order."""
    axes = [lower[j] + (np.arange(N) + 0.5) * (upper[j] - lower[j]) / N for j in J]
    Q = np.tile(0.5 * (lower + upper), (N ** len(J), 1))
    for j, g in zip(J, np.meshgrid(*axes, indexing="ij")):
        Q[:, j] = g.ravel()
    return Q


def _cell_bounds(scene, k, J, N, lower, upper, cache: Path) -> np.ndarray:
    """Check k's gap (capped; where the centre collides, the deepest) at the centres of
    the N^len(J) cells, cached on disk."""
    one = single_check(scene, k)
    h = hashlib.sha256(f"{_TABLE_VERSION}|{N}|{_TABLE_CAP}|{J.tolist()}".encode())
    for a in one[:31]:
        h.update(np.ascontiguousarray(a).tobytes())
    h.update(np.concatenate([lower, upper]).tobytes())
    path = cache / f"table-{h.hexdigest()[:32]}.npy"
    if path.is_file():
        try:
            v = np.load(path)
            if v.shape == (N ** len(J),):
                return v
        except (OSError, ValueError):
            pass  # a damaged entry: recompute it
    Q = cell_centres(J, N, lower, upper)
    v = kernels.gaps(Q, one, _TABLE_CAP, False)
    # the first collision found is as shallow as any: the upper table needs the deepest
    hit = np.flatnonzero(v <= 0.0)
    v[hit] = kernels.gaps(Q[hit], one, _TABLE_CAP, True)
    cache.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp.npy")
    np.save(tmp, v)
    os.replace(tmp, path)
    return v
