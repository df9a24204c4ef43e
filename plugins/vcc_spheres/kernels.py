"""Numba kernels of the ``spheres`` checker, batched over configurations (threads over
blocks of configurations or segments, ``parallel=True``, ``cache=True``).

The scene is a tuple of arrays (:func:`vcc_spheres.checker.compile_scene` builds it;
the kernels index it by position, see ``_S_*`` in the checker):

- kinematics: per link its parent, fixed joint origin (4, 4), joint kind (0 none,
  1 revolute, 2 prismatic), axis, DOF index, and the links parents-first;
- robot spheres in their link's frame, as a hierarchy: per link a bounding sphere and a
  few group spheres, each group sphere containing its fine spheres (``gr_start`` groups
  per link, ``gr_sp`` fine spheres per group). The fine spheres decide every answer;
  the coarse ones only give lower bounds, so the hierarchy changes no result;
- obstacles in the world frame: kind (0 box, 1 sphere, 2 cylinder, 3 capsule,
  4 convex polytope), pose, size (box half extents; radius and half length), planes of
  the polytopes (unit normal n and offset b: n.x <= b inside), bounding spheres;
- checks, one list: kind (0 link-obstacle, 1 link-link), the two indices, padding and a
  row of rates (how fast the check's gap can change per unit of each joint);
- per check a table (entries 31-36: its joints, their lower limits, cells per unit,
  cells per joint, the offsets of its pyramid levels, the values; offset -1: none) of
  lower bounds of its gap per cell of the joints it depends on
  (:mod:`vcc_spheres.layout` builds them for checks on at most 2 joints);
- obstacle fields (entries 37-41): per unit the offset of its grid (-1: none), the
  grids' lower corner, cells per unit length and cells per axis, the values: per cell
  a lower bound of the distance from any point of it to the unit's checked obstacles;
- upper bounds (entries 42-44), which only :mod:`vcc_spheres.lanes` reads: per check
  with a table that can show a collision, the offset of its upper bounds of the gap
  per cell and their pyramid level (at most 128 cells per joint; -1: none), the values
  (a cell whose bound is not positive collides everywhere), and per obstacle field cell
  an upper bound of the distance from any point of it to the unit's checked obstacles
  (same offsets as the field);
- near masks (entry 45, int32 words), which only :mod:`vcc_spheres.lanes` reads: per
  obstacle field cell (same offsets), the unit's obstacles (sorted, bit i % 31 of word
  i // 31) that a unit of the grid may come within 1e-6 m of from that cell.

``gap`` is the smallest (sphere surface to obstacle) or (sphere to sphere) distance
minus the padding, negative in collision; against boxes, spheres, cylinders and
capsules it is exact, against a polytope the signed distance is replaced by
``max_i(n_i.x - b_i)``, which is exact inside and a lower bound outside (so the test
may report a collision that is not there, never miss one). A part of the hierarchy is
skipped when its lower bound cannot beat the best gap so far; ``cap`` starts the best
there (a caller that needs no more than ``cap`` prunes more).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

_BLOCK = 64  # configurations (or segments) per thread block


@njit(cache=True, inline="always")
def _sd(kind, T, size, b, planes, p0, p1, x, y, z, enough):
    """Signed distance (a lower bound for polytopes) from a world point to obstacle b (pose
    T[b], size size[b]);
    for a polytope, any value >= ``enough`` may be returned as soon as one plane shows it."""
    if kind == 4:
        m = -np.inf
        for k in range(p0, p1):
            v = planes[k, 0] * x + planes[k, 1] * y + planes[k, 2] * z - planes[k, 3]
            if v > m:
                m = v
                if m >= enough:
                    return m
        return m
    dx, dy, dz = x - T[b, 0, 3], y - T[b, 1, 3], z - T[b, 2, 3]
    lx = T[b, 0, 0] * dx + T[b, 1, 0] * dy + T[b, 2, 0] * dz
    ly = T[b, 0, 1] * dx + T[b, 1, 1] * dy + T[b, 2, 1] * dz
    lz = T[b, 0, 2] * dx + T[b, 1, 2] * dy + T[b, 2, 2] * dz
    if kind == 0:
        qx, qy, qz = abs(lx) - size[b, 0], abs(ly) - size[b, 1], abs(lz) - size[b, 2]
        out = math.sqrt(max(qx, 0.0) ** 2 + max(qy, 0.0) ** 2 + max(qz, 0.0) ** 2)
        return out + min(max(qx, max(qy, qz)), 0.0)
    if kind == 1:
        return math.sqrt(lx * lx + ly * ly + lz * lz) - size[b, 0]
    if kind == 2:
        qr, qz = math.sqrt(lx * lx + ly * ly) - size[b, 0], abs(lz) - size[b, 1]
        out = math.sqrt(max(qr, 0.0) ** 2 + max(qz, 0.0) ** 2)
        return out + min(max(qr, qz), 0.0)
    zc = min(max(lz, -size[b, 1]), size[b, 1])
    return math.sqrt(lx * lx + ly * ly + (lz - zc) ** 2) - size[b, 0]


@njit(cache=True, parallel=True)
def obstacle_distance(X, scene, obs):
    """Per world point X[i], the smallest distance (a lower bound for polytopes) to the
    obstacles ``obs``."""
    ob_kind, ob_T, ob_size, ob_pl, planes = scene[14], scene[15], scene[16], scene[17], scene[18]
    out = np.empty(X.shape[0])
    for i in prange(X.shape[0]):
        m = np.inf
        for b in obs:
            x, y, z = X[i, 0], X[i, 1], X[i, 2]
            m = min(m, _sd(ob_kind[b], ob_T, ob_size, b, planes, ob_pl[b], ob_pl[b + 1], x, y, z, np.inf))
        out[i] = m
    return out


@njit(cache=True, inline="always")
def _fk(q, scene, R, t):
    """World rotation R (L, 3, 3) and position t (L, 3) of every link."""
    parent, origin, jkind, axis, dof, order = scene[0], scene[1], scene[2], scene[3], scene[4], scene[5]
    for idx in range(order.shape[0]):
        lk = order[idx]
        p = parent[lk]
        if p < 0:
            for i in range(3):
                for j in range(3):
                    R[lk, i, j] = 1.0 if i == j else 0.0
                t[lk, i] = 0.0
            continue
        for i in range(3):
            for j in range(3):
                R[lk, i, j] = (
                    R[p, i, 0] * origin[lk, 0, j]
                    + R[p, i, 1] * origin[lk, 1, j]
                    + R[p, i, 2] * origin[lk, 2, j]
                )
            t[lk, i] = (
                R[p, i, 0] * origin[lk, 0, 3]
                + R[p, i, 1] * origin[lk, 1, 3]
                + R[p, i, 2] * origin[lk, 2, 3]
                + t[p, i]
            )
        k = jkind[lk]
        if k == 1:
            th = q[dof[lk]]
            c, s = math.cos(th), math.sin(th)
            C = 1.0 - c
            x, y, z = axis[lk, 0], axis[lk, 1], axis[lk, 2]
            m00, m01, m02 = c + x * x * C, x * y * C - z * s, x * z * C + y * s
            m10, m11, m12 = y * x * C + z * s, c + y * y * C, y * z * C - x * s
            m20, m21, m22 = z * x * C - y * s, z * y * C + x * s, c + z * z * C
            for i in range(3):
                a0, a1, a2 = R[lk, i, 0], R[lk, i, 1], R[lk, i, 2]
                R[lk, i, 0] = a0 * m00 + a1 * m10 + a2 * m20
                R[lk, i, 1] = a0 * m01 + a1 * m11 + a2 * m21
                R[lk, i, 2] = a0 * m02 + a1 * m12 + a2 * m22
        elif k == 2:
            d = q[dof[lk]]
            for i in range(3):
                t[lk, i] += d * (
                    R[lk, i, 0] * axis[lk, 0] + R[lk, i, 1] * axis[lk, 1] + R[lk, i, 2] * axis[lk, 2]
                )


@njit(cache=True, inline="always")
def _to_world(R, t, lk, src, s, dst, d):
    for i in range(3):
        dst[d, i] = R[lk, i, 0] * src[s, 0] + R[lk, i, 1] * src[s, 1] + R[lk, i, 2] * src[s, 2] + t[lk, i]


@njit(cache=True)
def _scratch(scene):
    """Work arrays of one thread: R, t, link centres C, group centres G, fine centres W
    (coordinate-major, (3, S), so the fine loops run over contiguous rows), the
    per-configuration marks of placed links and groups (the last entry: the mark
    counter), a row of temporaries (one per fine sphere of the largest group), the
    units' field bounds and a row of temporaries (one per group)."""
    L, ng, ns = scene[0].shape[0], scene[9].shape[0], scene[6].shape[0]
    mark = np.zeros(L + ng + 1, dtype=np.int64)
    gr_sp = scene[11]
    big = 1
    for g in range(gr_sp.shape[0] - 1):
        big = max(big, gr_sp[g + 1] - gr_sp[g])
    return (
        np.empty((L, 3, 3)),
        np.empty((L, 3)),
        np.empty((L, 3)),
        np.empty((ng, 3)),
        np.empty((3, ns)),
        mark,
        np.empty(big),
        np.empty(L),
        np.empty(ng),
    )


@njit(cache=True, inline="always")
def _begin(q, scene, ws):
    """Kinematics of ``q``: link poses, the links' bounding centres, each unit's lower
    bound of its distance to its obstacles (its field's cell at its bounding centre,
    minus its bounding radius; -inf without one); no group placed."""
    R, t, C, mark, clr = ws[0], ws[1], ws[2], ws[5], ws[7]
    _fk(q, scene, R, t)
    lb_c, lb_r = scene[12], scene[13]
    gd_off, gd_lo, gd_inv, gd_n, gd_val = scene[37], scene[38], scene[39], scene[40], scene[41]
    for lk in range(lb_c.shape[0]):
        _to_world(R, t, lk, lb_c, lk, C, lk)
        clr[lk] = -np.inf
        if gd_off[lk] >= 0:
            idx = 0
            for m in range(3):
                f = (C[lk, m] - gd_lo[m]) * gd_inv[m]
                if not (f >= 0.0 and f < gd_n[m]):  # also NaN
                    idx = -1
                    break
                idx = idx * gd_n[m] + min(int(f), gd_n[m] - 1)
            if idx >= 0:
                clr[lk] = gd_val[gd_off[lk] + idx] - lb_r[lk]
    mark[-1] += 1


@njit(cache=True, inline="always")
def _groups(lk, R, t, G, mark, gr_start, gr_c):
    """World centres of unit lk's group spheres, once per configuration."""
    if mark[lk] != mark[-1]:
        for g in range(gr_start[lk], gr_start[lk + 1]):
            _to_world(R, t, lk, gr_c, g, G, g)
        mark[lk] = mark[-1]


@njit(cache=True, inline="always")
def _fine(lk, g, R, t, W, mark, L, gr_sp, sp_c):
    """World centres W[:, s] of group g's fine spheres (g belongs to unit lk), once per
    configuration."""
    if mark[L + g] != mark[-1]:
        r00, r01, r02, t0 = R[lk, 0, 0], R[lk, 0, 1], R[lk, 0, 2], t[lk, 0]
        r10, r11, r12, t1 = R[lk, 1, 0], R[lk, 1, 1], R[lk, 1, 2], t[lk, 1]
        r20, r21, r22, t2 = R[lk, 2, 0], R[lk, 2, 1], R[lk, 2, 2], t[lk, 2]
        for s in range(gr_sp[g], gr_sp[g + 1]):
            x, y, z = sp_c[s, 0], sp_c[s, 1], sp_c[s, 2]
            W[0, s] = r00 * x + r01 * y + r02 * z + t0
            W[1, s] = r10 * x + r11 * y + r12 * z + t1
            W[2, s] = r20 * x + r21 * y + r22 * z + t2
        mark[L + g] = mark[-1]


@njit(cache=True, inline="always")
def _dist(A, i, B, j):
    return math.sqrt((A[i, 0] - B[j, 0]) ** 2 + (A[i, 1] - B[j, 1]) ** 2 + (A[i, 2] - B[j, 2]) ** 2)


@njit(cache=True, inline="always")
def _fine_pair(W, G, sp_r, gr_sp, gr_r, ga, gb, pad, lim, exact, tmp):
    """(lower bound, smallest gap found below ``lim`` or ``lim``) over the fine spheres
    of groups ga and gb (placed); stops at the first collision unless ``exact``. Without
    ``exact``, a pair is measured only when its squared distance shows it may be below
    the smallest gap so far; the others count as that gap (a lower bound of theirs)."""
    e, m = np.inf, lim
    u0, u1 = gr_sp[gb], gr_sp[gb + 1]
    gx, gy, gz, rg = G[gb, 0], G[gb, 1], G[gb, 2], gr_r[gb]
    for s in range(gr_sp[ga], gr_sp[ga + 1]):
        sx, sy, sz, rs = W[0, s], W[1, s], W[2, s], sp_r[s] + pad
        e0 = math.sqrt((sx - gx) ** 2 + (sy - gy) ** 2 + (sz - gz) ** 2) - rs - rg
        if e0 >= m:
            e = min(e, e0)  # this sphere is far from all of group gb
            continue
        if exact:
            for u in range(u0, u1):  # no branch: vectorised
                d2 = (sx - W[0, u]) ** 2 + (sy - W[1, u]) ** 2 + (sz - W[2, u]) ** 2
                tmp[u - u0] = math.sqrt(d2) - sp_r[u]
            e1 = _row_min(tmp, u1 - u0) - rs
        else:
            e1, far, reach = np.inf, False, m + rs + 1e-12
            for u in range(u0, u1):
                d2 = (sx - W[0, u]) ** 2 + (sy - W[1, u]) ** 2 + (sz - W[2, u]) ** 2
                r = reach + sp_r[u]
                if r > 0.0 and d2 < r * r:
                    e1 = min(e1, math.sqrt(d2) - sp_r[u])
                else:
                    far = True  # its gap exceeds m
            e1 -= rs
            if far:
                e = min(e, m)
        if e1 < m:
            m = e1
            if m <= 0.0 and not exact:
                return e1, m
        e = min(e, e1)
    return e, m


@njit(cache=True, inline="always")
def _fine_obstacle(kind, T, size, b, planes, p0, p1, W, s0, s1, sp_r, pad, lim, exact, tmp):
    """(lower bound, smallest gap found below ``lim`` or ``lim``) of fine spheres
    [s0, s1) (placed) against one obstacle; stops at the first collision unless
    ``exact``."""
    if kind == 0:
        e = _box_row(T, size, b, W, s0, s1, sp_r, pad, tmp)
        return e, min(e, lim)
    lb, m = np.inf, lim
    for s in range(s0, s1):
        rs = sp_r[s] + pad
        e = _sd(kind, T, size, b, planes, p0, p1, W[0, s], W[1, s], W[2, s], m + rs) - rs
        if e < m:
            m = e
            if e <= 0.0 and not exact:
                return e, m
        lb = min(lb, e)
    return lb, m


@njit(cache=True, inline="always")
def _row_min(tmp, n):
    m = np.inf
    for i in range(n):
        m = min(m, tmp[i])
    return m


@njit(cache=True, inline="always")
def _box_row(T, size, b, W, s0, s1, sp_r, pad, tmp):
    """tmp[s - s0]: the gap of fine sphere s (radius + pad) to box b (T[b], size[b]), for s in
    [s0, s1); the smallest of them."""
    r00, r01, r02, r10, r11, r12 = T[b, 0, 0], T[b, 0, 1], T[b, 0, 2], T[b, 1, 0], T[b, 1, 1], T[b, 1, 2]
    r20, r21, r22, t0, t1, t2 = T[b, 2, 0], T[b, 2, 1], T[b, 2, 2], T[b, 0, 3], T[b, 1, 3], T[b, 2, 3]
    hx, hy, hz = size[b, 0], size[b, 1], size[b, 2]
    for s in range(s0, s1):  # no branch: vectorised
        dx, dy, dz = W[0, s] - t0, W[1, s] - t1, W[2, s] - t2
        qx = abs(r00 * dx + r10 * dy + r20 * dz) - hx
        qy = abs(r01 * dx + r11 * dy + r21 * dz) - hy
        qz = abs(r02 * dx + r12 * dy + r22 * dz) - hz
        out = math.sqrt(max(qx, 0.0) ** 2 + max(qy, 0.0) ** 2 + max(qz, 0.0) ** 2)
        tmp[s - s0] = out + min(max(qx, max(qy, qz)), 0.0) - (sp_r[s] + pad)
    return _row_min(tmp, s1 - s0)


@njit(cache=True, inline="always")
def _group_bounds(kind, T, size, b, planes, G, gr_r, pad, gr_start, a, bx, by, bz, br, out):
    """out[g]: for each group g (radius + pad) of unit a, its exact gap to box b, or
    against another kind of obstacle its bounding-sphere bound (what :func:`_visit`
    starts from)."""
    g0, g1 = gr_start[a], gr_start[a + 1]
    if kind == 0:
        for g in range(g0, g1):  # _sd of a box has no branch: vectorised
            rg = gr_r[g] + pad
            out[g] = _sd(0, T, size, b, planes, 0, 0, G[g, 0], G[g, 1], G[g, 2], np.inf) - rg
        return
    for g in range(g0, g1):  # no branch: vectorised
        gx, gy, gz, rg = G[g, 0], G[g, 1], G[g, 2], gr_r[g] + pad
        out[g] = math.sqrt((gx - bx) ** 2 + (gy - by) ** 2 + (gz - bz) ** 2) - br - rg


@njit(cache=True, inline="always")
def _cell(x, lo, inv, n):
    """Index of joint value x among n cells of width 1 / inv from lo; -1 outside."""
    f = (x - lo) * inv
    if not (f >= -1e-9 and f <= n + 1e-9):  # also NaN
        return -1
    return min(max(int(f), 0), n - 1)


@njit(cache=True, inline="always")
def _table_cell(q, k, tb_dim, tb_lo, tb_inv, tb_n):
    """Index of q's cell in the finest level of check k's table (-1 outside it)."""
    idx = 0
    for m in range(2):
        j = tb_dim[k, m]
        if j >= 0:
            i = _cell(q[j], tb_lo[k, m], tb_inv[k, m], tb_n[k, m])
            if i < 0:
                return -1
            idx = idx * tb_n[k, m] + i
    return idx


@njit(cache=True, inline="always")
def _table_point(q, k, tb_dim, tb_lo, tb_inv, tb_n, tb_off, tb_val):
    """Lower bound of check k's gap at q from its table (-inf without one, or outside it)."""
    off = tb_off[k, 0]
    if off < 0:
        return -np.inf
    idx = _table_cell(q, k, tb_dim, tb_lo, tb_inv, tb_n)
    return -np.inf if idx < 0 else tb_val[off + idx]


@njit(cache=True, _nrt=False)
def _table_segment(Pi, Pj, k, tables, stack):
    """Whether check k's table shows its gap positive all along Pi -> Pj: pieces of the
    segment are bounded by the cells of their joint boxes at the coarsest pyramid level
    that needs no more than 2 x 2 of them, and split while that bound is not positive."""
    tb_dim, tb_lo, tb_inv, tb_n, tb_off, tb_val = tables
    if tb_off[k, 0] < 0:
        return False
    stack[0, 0], stack[0, 1] = 0.0, 1.0
    size, pieces = 1, 0
    while size > 0:
        size -= 1
        pieces += 1
        if pieces > stack.shape[0] - 2:
            return False
        t0, t1 = stack[size, 0], stack[size, 1]
        lev, lo0, hi0, lo1, hi1 = 0, 0, 0, 0, 0
        for m in range(2):
            j = tb_dim[k, m]
            if j >= 0:
                x0, x1 = Pi[j] + t0 * (Pj[j] - Pi[j]), Pi[j] + t1 * (Pj[j] - Pi[j])
                a = _cell(min(x0, x1) - 1e-12, tb_lo[k, m], tb_inv[k, m], tb_n[k, m])
                b = _cell(max(x0, x1) + 1e-12, tb_lo[k, m], tb_inv[k, m], tb_n[k, m])
                if a < 0 or b < 0:
                    return False
                if m == 0:
                    lo0, hi0 = a, b
                else:
                    lo1, hi1 = a, b
                while (b >> lev) - (a >> lev) > 1:
                    lev += 1
        n1 = max(tb_n[k, 1] >> lev, 1) if tb_dim[k, 1] >= 0 else 1
        off = tb_off[k, lev]
        m = np.inf
        for i0 in range(lo0 >> lev, (hi0 >> lev) + 1):
            for i1 in range(lo1 >> lev, (hi1 >> lev) + 1):
                m = min(m, tb_val[off + i0 * n1 + i1])
        if m > 0.0:
            continue
        if lev == 0:
            return False
        tm = 0.5 * (t0 + t1)
        stack[size, 0], stack[size, 1] = t0, tm
        stack[size + 1, 0], stack[size + 1, 1] = tm, t1
        size += 2
    return True


@njit(cache=True, inline="always")
def _gap(q, scene, cap, exact, ws, rates, scale, refine, vout, perm):
    """Smallest gap (min with ``cap``) of configuration ``q``: its kinematics, then
    :func:`_visit`."""
    _begin(q, scene, ws)
    return _visit(q, scene, cap, exact, ws, rates, scale, refine, vout, perm)


@njit(cache=True, inline="always")
def _visit(q, scene, cap, exact, ws, rates, scale, refine, vout, perm):
    """Smallest gap (min with ``cap``) of configuration ``q``, placed in ``ws`` by
    :func:`_begin`; without ``exact``, returns at the first collision (gap <= 0). A
    level of the hierarchy is skipped when its lower bound cannot beat the best gap so
    far. With ``rates`` (per check, how fast its gap can change per unit of the segment
    parameter), check k is refined only below ``tb * rates[k]``, tb the smallest of
    ``scale`` (what would certify the rest of the interval) and (lower bound) / rate of
    the checks before it (past that, refining cannot lower the certified radius), and
    skipped when its rate is 0 (its gap is then the same along the whole segment): the
    result is then a lower bound only together with ``min(vout)``. With rates, a level
    whose bound is at least ``refine`` (in (0, 1]) times that limit keeps it (a
    collision is always refined down to fine spheres). Without ``exact``, a check whose
    table bounds it at or above the limit is not refined. ``vout`` (one entry per
    check) gets each check's lower bound (inf: skipped). ``perm`` (empty: all checks, in
    order) is the order the checks are visited in; those it leaves out are not."""
    sp_c, sp_r, gr_start, gr_c, gr_r, gr_sp, _, lb_r = scene[6:14]
    ob_kind, ob_T, ob_size, ob_pl, planes, ob_bc, ob_br = scene[14:21]
    ck_kind, ck_a, ck_b, ck_pad = scene[21], scene[22], scene[23], scene[24]
    tb_dim, tb_lo, tb_inv, tb_n, tb_off, tb_val = scene[31:37]
    R, t, C, G, W, mark, tmp, clr, gtmp = ws
    L, best = R.shape[0], cap
    want, keep, ordered = rates.shape[0] > 0, vout.shape[0] > 0, perm.shape[0] > 0
    refine = refine if want else 1.0
    tb = scale  # the smallest (lower bound) / rate so far: refining past it certifies no more
    for kk in range(perm.shape[0] if ordered else ck_kind.shape[0]):
        k = perm[kk] if ordered else kk
        a, b, pad, lim = ck_a[k], ck_b[k], ck_pad[k], best
        if want:
            if rates[k] <= 0.0:
                if keep:
                    vout[k] = np.inf
                continue
            lim = min(best, tb * rates[k] + 1e-12)
        tab = tb_off[k, 0] >= 0 and not exact
        if ck_kind[k] == 0 and clr[a] - pad >= lim:  # the unit's field clears it
            v = clr[a] - pad
        elif ck_kind[k] == 0:  # unit a against obstacle b
            kind, p0, p1 = ob_kind[b], ob_pl[b], ob_pl[b + 1]
            bx, by, bz, br = ob_bc[b, 0], ob_bc[b, 1], ob_bc[b, 2], ob_br[b]
            cx, cy, cz, ra = C[a, 0], C[a, 1], C[a, 2], lb_r[a] + pad
            v = math.sqrt((cx - bx) ** 2 + (cy - by) ** 2 + (cz - bz) ** 2) - br - ra
            if v < lim:
                v = _sd(kind, ob_T, ob_size, b, planes, p0, p1, cx, cy, cz, lim + ra) - ra
            if v < lim and tab:
                v = max(v, _table_point(q, k, tb_dim, tb_lo, tb_inv, tb_n, tb_off, tb_val))
            if v < lim * refine:
                _groups(a, R, t, G, mark, gr_start, gr_c)
                _group_bounds(kind, ob_T, ob_size, b, planes, G, gr_r, pad, gr_start, a, bx, by, bz, br, gtmp)
                v = np.inf
                for g in range(gr_start[a], gr_start[a + 1]):
                    lb = gtmp[g]
                    if lb < lim and kind != 0:
                        gx, gy, gz, rg = G[g, 0], G[g, 1], G[g, 2], gr_r[g] + pad
                        lb = _sd(kind, ob_T, ob_size, b, planes, p0, p1, gx, gy, gz, lim + rg) - rg
                    if lb < lim * refine:
                        _fine(a, g, R, t, W, mark, L, gr_sp, sp_c)
                        s0, s1 = gr_sp[g], gr_sp[g + 1]
                        lb, m = _fine_obstacle(
                            kind, ob_T, ob_size, b, planes, p0, p1, W, s0, s1, sp_r, pad, lim, exact, tmp
                        )
                        if m < lim:
                            best, lim = min(best, m), m
                            if m <= 0.0 and not exact:
                                return m
                    v = min(v, lb)
        else:  # units a and b
            v = _dist(C, a, C, b) - lb_r[a] - lb_r[b] - pad
            if v < lim and tab:
                v = max(v, _table_point(q, k, tb_dim, tb_lo, tb_inv, tb_n, tb_off, tb_val))
            if v < lim * refine:
                _groups(a, R, t, G, mark, gr_start, gr_c)
                _groups(b, R, t, G, mark, gr_start, gr_c)
                v = np.inf
                for ga in range(gr_start[a], gr_start[a + 1]):
                    lb = _dist(G, ga, C, b) - gr_r[ga] - lb_r[b] - pad
                    if lb < lim * refine:
                        lb = np.inf
                        for gb in range(gr_start[b], gr_start[b + 1]):
                            e = _dist(G, ga, G, gb) - gr_r[ga] - gr_r[gb] - pad
                            if e < lim * refine:
                                _fine(a, ga, R, t, W, mark, L, gr_sp, sp_c)
                                _fine(b, gb, R, t, W, mark, L, gr_sp, sp_c)
                                e, m = _fine_pair(W, G, sp_r, gr_sp, gr_r, ga, gb, pad, lim, exact, tmp)
                                if m < lim:
                                    best, lim = min(best, m), m
                                    if m <= 0.0 and not exact:
                                        return m
                            lb = min(lb, e)
                    v = min(v, lb)
        if keep:
            vout[k] = v
        if want and v > 0.0:
            tb = min(tb, v / rates[k])
    return best


@njit(cache=True, parallel=True)
def _gap_rows(Q, scene, cap, exact, D, V, RHO):
    """D[i]: :func:`_gap` of Q[i] with ``cap`` and ``exact``; with V and RHO not empty
    also each check's gap V[i] and :func:`_rho` RHO[i]. One kernel serves :func:`gaps`
    and :func:`point_data`: each parallel kernel costs about a minute to compile."""
    N = Q.shape[0]
    none, same = np.empty(0), np.empty(0, dtype=np.int64)
    for blk in prange((N + _BLOCK - 1) // _BLOCK):
        ws = _scratch(scene)
        for i in range(blk * _BLOCK, min(N, (blk + 1) * _BLOCK)):
            vout = V[i] if V.shape[0] > 0 else none
            D[i] = _gap(Q[i], scene, cap, exact, ws, none, 0.0, 1.0, vout, same)
            if RHO.shape[0] > 0:
                _rho(scene, ws, RHO[i])


def gaps(Q, scene, cap: float, exact: bool) -> np.ndarray:
    """Gap of every configuration Q (N, n; made contiguous float64 here), capped at ``cap``."""
    Q = np.ascontiguousarray(Q, dtype=np.float64)
    out = np.empty(Q.shape[0])
    _gap_rows(Q, scene, float(cap), bool(exact), out, np.empty((0, 0)), np.empty((0, 0, 0)))
    return out


@njit(cache=True, _nrt=False)
def _rho(scene, ws, P):
    """P[k, u]: the largest distance from DOF k's axis to a sphere centre of unit u now
    (through the unit's bounding sphere; inf for prismatic joints, 0 for units that
    joint does not move)."""
    R, t, C = ws[0], ws[1], ws[2]
    jkind, axis, dof_link, ds_start, ds_link, spread = (
        scene[2],
        scene[3],
        scene[26],
        scene[27],
        scene[28],
        scene[29],
    )
    for k in range(P.shape[0]):
        for u in range(P.shape[1]):
            P[k, u] = 0.0
    for k in range(dof_link.shape[0]):
        lk = dof_link[k]
        ax = R[lk, 0, 0] * axis[lk, 0] + R[lk, 0, 1] * axis[lk, 1] + R[lk, 0, 2] * axis[lk, 2]
        ay = R[lk, 1, 0] * axis[lk, 0] + R[lk, 1, 1] * axis[lk, 1] + R[lk, 1, 2] * axis[lk, 2]
        az = R[lk, 2, 0] * axis[lk, 0] + R[lk, 2, 1] * axis[lk, 1] + R[lk, 2, 2] * axis[lk, 2]
        for m in range(ds_start[k], ds_start[k + 1]):
            u = ds_link[m]
            if jkind[lk] != 1:
                P[k, u] = np.inf
                continue
            vx, vy, vz = C[u, 0] - t[lk, 0], C[u, 1] - t[lk, 1], C[u, 2] - t[lk, 2]
            h = vx * ax + vy * ay + vz * az
            P[k, u] = math.sqrt(max(vx * vx + vy * vy + vz * vz - h * h, 0.0)) + spread[u]


def point_data(Q, scene) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per configuration: its exact gap (N,), each check's gap (N, C) and the axis
    distances of :func:`_rho` (N, n, U); what the certified segments reuse at their ends."""
    Q = np.ascontiguousarray(Q, dtype=np.float64)
    N, nc, n, U = Q.shape[0], scene[21].shape[0], Q.shape[1], scene[0].shape[0]
    D, V, RHO = np.empty(N), np.empty((N, nc)), np.empty((N, n, U))
    _gap_rows(Q, scene, np.inf, True, D, V, RHO)
    return D, V, RHO


@njit(cache=True, parallel=True)
def link_poses(Q, scene):
    """World transforms (N, L, 4, 4) of every link (forward kinematics)."""
    N, L = Q.shape[0], scene[0].shape[0]
    out = np.zeros((N, L, 4, 4))
    for blk in prange((N + _BLOCK - 1) // _BLOCK):
        R, t = np.empty((L, 3, 3)), np.empty((L, 3))
        for i in range(blk * _BLOCK, min(N, (blk + 1) * _BLOCK)):
            _fk(Q[i], scene, R, t)
            out[i, :, :3, :3] = R
            out[i, :, :3, 3] = t
            out[i, :, 3, 3] = 1.0
    return out


@njit(cache=True, _nrt=False)
def _radius(d, V, P, w, dq, Lr, rates, scene):
    """Parameter distance certified free around a configuration of gap d, check gaps V
    and axis distances P (:func:`_rho`), on the segment of joint steps dq (w-length Lr):
    the largest of

    - d / sum_k min(w_k, rho_k + d) dq_k, rho_k = max_u P[k, u] (within w-displacement
      d of here no centre is farther than rho_k + d from joint k's axis);
    - per check c, the smallest over checks of V_c / rates_c (global rates) and of the
      root of A_c s + B_c s^2 / 2 = V_c, with A_c = sum_k min(W_ck, P[k, u_ck]) dq_k
      (u_ck the unit joint k moves in check c) and B_c = Lr sum_k dq_k over the revolute
      joints of the check: within s of here those distances grow by at most Lr s, so the
      check's gap falls by at most A_c s + B_c s^2 / 2."""
    jkind, dof_link, ck_W, ck_sel = scene[2], scene[26], scene[25], scene[30]
    n, nc = dq.shape[0], ck_W.shape[0]
    total = 0.0
    for k in range(n):
        rk = 0.0
        for u in range(P.shape[1]):
            rk = max(rk, P[k, u])
        total += min(w[k], rk + d) * dq[k]
    e = d / total if total > 0.0 else np.inf
    # max(t1, t2) >= t1: a check whose t1 is not below the smallest so far cannot lower
    # it, so the check of smallest t1 goes first and the others only where t1 < tmin
    first, t1min = -1, np.inf
    for c in range(nc):
        if rates[c] > 0.0 and V[c] / rates[c] < t1min:
            first, t1min = c, V[c] / rates[c]
    if first < 0:
        return max(e, np.inf)
    tmin = _check_radius(first, V[first], rates[first], dq, Lr, P, jkind, dof_link, ck_W, ck_sel)
    for c in range(nc):
        if tmin <= e:
            return e
        if c == first or rates[c] <= 0.0 or V[c] / rates[c] >= tmin:
            continue
        tmin = min(tmin, _check_radius(c, V[c], rates[c], dq, Lr, P, jkind, dof_link, ck_W, ck_sel))
    return max(e, tmin)


@njit(cache=True, inline="always")
def _check_radius(c, v, rate, dq, Lr, P, jkind, dof_link, ck_W, ck_sel):
    """max(t1, t2) of check c (see :func:`_radius`)."""
    A, B = 0.0, 0.0
    for k in range(dq.shape[0]):
        u = ck_sel[c, k]
        if u < 0 or dq[k] == 0.0:
            continue
        A += min(ck_W[c, k], P[k, u]) * dq[k]
        if jkind[dof_link[k]] == 1:
            B += dq[k]
    B *= Lr
    t2 = 2.0 * v / (A + math.sqrt(A * A + 2.0 * B * v)) if A + B > 0.0 else np.inf
    return max(v / rate, t2)


@njit(cache=True, _nrt=False)
def _stable_order(keys, perm):
    """perm: the indices of ``keys`` in increasing order, equal keys by index (a stable
    sort: the finite keys by insertion, then the infinite ones, then any NaN)."""
    m = 0
    for c in range(keys.shape[0]):
        x = keys[c]
        if x < np.inf:
            p = m
            while p > 0 and keys[perm[p - 1]] > x:
                perm[p] = perm[p - 1]
                p -= 1
            perm[p] = c
            m += 1
    for c in range(keys.shape[0]):
        if keys[c] == np.inf:
            perm[m] = c
            m += 1
    for c in range(keys.shape[0]):
        if not (keys[c] <= np.inf):
            perm[m] = c
            m += 1


_QMAX = 4096  # open intervals a certified segment keeps at once
_PIECES = 8  # segment pieces a table query may bound before it gives up


@njit(cache=True, _nrt=False)
def _certify(
    P, i, j, D, V, RHO, w, scene, max_evals, refine, ws, q, dq, Vm, Pm, Qs, rates, stack, keys, perm
):
    """Certified check of the segment P[i] -> P[j] (end data D, V, RHO from
    :func:`point_data`): returns 1 + the number of configurations checked when free,
    minus that number when a checked configuration collides (0 for a colliding end),
    -2**40 when undecided (more than ``max_evals`` configurations or intervals; the
    caller counts it as not free). Compiled without reference counting (it allocates
    nothing; ``keys`` and ``perm`` are work rows of one entry per check): counting the
    references of the scene's arrays cost about 15 % of the time."""
    if D[i] <= 0.0 or D[j] <= 0.0:
        return 0
    n = P.shape[1]
    Lr = 0.0
    for k in range(n):
        dq[k] = abs(P[j, k] - P[i, k])
        Lr += w[k] * dq[k]
    if Lr <= 0.0:
        return 1
    ck_W, tables = scene[25], scene[31:37]
    for c in range(ck_W.shape[0]):
        rates[c] = 0.0
        for k in range(n):
            rates[c] += ck_W[c, k] * dq[k]
        if rates[c] > 0.0 and _table_segment(P[i], P[j], c, tables, stack):
            rates[c] = 0.0  # positive all along the segment
    # checks visited closest first (the smaller end's V / rate): the radius bound falls
    # early, so the others are refined less; the ones that collide come first too
    for c in range(ck_W.shape[0]):
        keys[c] = min(V[i, c], V[j, c]) / rates[c] if rates[c] > 0.0 else np.inf
    _stable_order(keys, perm)
    # ring buffer of intervals (t0, t1, certified radius at t0, at t1), in units of t
    head, size = 0, 1
    Qs[0, 0], Qs[0, 1] = 0.0, 1.0
    Qs[0, 2] = _radius(D[i], V[i], RHO[i], w, dq, Lr, rates, scene)
    Qs[0, 3] = _radius(D[j], V[j], RHO[j], w, dq, Lr, rates, scene)
    evals = 0
    while size > 0:
        t0, t1, e0, e1 = Qs[head, 0], Qs[head, 1], Qs[head, 2], Qs[head, 3]
        head = (head + 1) % _QMAX
        size -= 1
        lo, hi = t0 + e0, t1 - e1
        if lo > hi:  # the two open certified intervals overlap
            continue
        tm = 0.5 * (lo + hi)
        for k in range(n):
            q[k] = P[i, k] + tm * (P[j, k] - P[i, k])
        d = _gap(q, scene, np.inf, False, ws, rates, 0.51 * (hi - lo), refine, Vm, perm)
        evals += 1
        if d <= 0.0:
            return -evals
        for c in range(Vm.shape[0]):
            d = min(d, Vm[c])  # pruned checks: their lower bounds
        if evals > max_evals or size + 2 > _QMAX:
            return -(1 << 40)
        _rho(scene, ws, Pm)
        em = _radius(d, Vm, Pm, w, dq, Lr, rates, scene)
        tail = (head + size) % _QMAX
        Qs[tail, 0], Qs[tail, 1], Qs[tail, 2], Qs[tail, 3] = t0, tm, e0, em
        tail = (tail + 1) % _QMAX
        Qs[tail, 0], Qs[tail, 1], Qs[tail, 2], Qs[tail, 3] = tm, t1, em, e1
        size += 2
    return evals + 1


@njit(cache=True)
def _sampled(P, i, j, d0, d1, step, scene, ws, q):
    """The segment at points k/m (m = ceil(|P[j] - P[i]| / step)), coarse to fine:
    1 + the number of points checked when every point is free, else minus that number."""
    if d0 <= 0.0 or d1 <= 0.0:
        return 0
    n = P.shape[1]
    length = 0.0
    for k in range(n):
        length += (P[j, k] - P[i, k]) ** 2
    m = max(1, int(math.ceil(math.sqrt(length) / step - 1e-12)))
    checked = 0
    none, same = np.empty(0), np.empty(0, dtype=np.int64)
    s = 1
    while s * 2 < m:
        s *= 2
    while s >= 1 and m > 1:  # the odd multiples of s, s = the largest power of 2 below m, ..., 1
        kk = s
        while kk < m:
            tm = kk / m
            for k in range(n):
                q[k] = P[i, k] + tm * (P[j, k] - P[i, k])
            checked += 1
            if _gap(q, scene, 1e-9, False, ws, none, 0.0, 1.0, none, same) <= 0.0:
                return -checked
            kk += 2 * s
        s //= 2
    return checked + 1


# Each edge mode has its own parallel kernel, so a run compiles only the one it uses.
@njit(cache=True, parallel=True)
def _certified_rows(P, ii, jj, D, V, RHO, w, scene, max_evals, refine, out):
    """out[k] = :func:`_certify` of segment k, in parallel."""
    n, nc, U = P.shape[1], scene[21].shape[0], scene[0].shape[0]
    for blk in prange((ii.shape[0] + _BLOCK - 1) // _BLOCK):
        ws = _scratch(scene)
        q, dq = np.empty(n), np.empty(n)
        Vm, Pm = np.empty(nc), np.empty((n, U))
        Qs = np.empty((_QMAX, 4))
        rates = np.empty(nc)
        stk = np.empty((_PIECES + 2, 2))
        keys, perm = np.empty(nc), np.empty(nc, dtype=np.int64)
        for k in range(blk * _BLOCK, min(ii.shape[0], (blk + 1) * _BLOCK)):
            i, j = ii[k], jj[k]
            out[k] = _certify(
                P, i, j, D, V, RHO, w, scene, max_evals, refine, ws, q, dq, Vm, Pm, Qs, rates, stk, keys, perm
            )


@njit(cache=True, parallel=True)
def _sampled_rows(P, ii, jj, D, scene, step, out):
    """out[k] = :func:`_sampled` of segment k, in parallel."""
    for blk in prange((ii.shape[0] + _BLOCK - 1) // _BLOCK):
        ws, q = _scratch(scene), np.empty(P.shape[1])
        for k in range(blk * _BLOCK, min(ii.shape[0], (blk + 1) * _BLOCK)):
            i, j = ii[k], jj[k]
            out[k] = _sampled(P, i, j, D[i], D[j], step, scene, ws, q)


def segments(P, ii, jj, D, V, RHO, w, scene, certified, step, max_evals, refine) -> np.ndarray:
    """Status of the segments P[ii[k]] -> P[jj[k]] (end data D, V, RHO from
    :func:`point_data`): > 0 free, <= 0 colliding, -2**40 undecided (certified mode
    only); the size is the number of configurations checked (+ 1 when free).
    ``refine``: see :func:`_gap` (1: refine every bound below its limit)."""
    out = np.empty(len(ii), dtype=np.int64)
    if certified:
        _certified_rows(P, ii, jj, D, V, RHO, w, scene, int(max_evals), float(refine), out)
    else:
        _sampled_rows(P, ii, jj, D, scene, float(step), out)
    return out
