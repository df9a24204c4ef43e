"""Point checks with configurations in SIMD lanes: :func:`points_free`.

:func:`vcc_spheres.kernels.gaps` runs one configuration at a time through kinematics and
every check; its branches keep the compiler from using vector instructions. Here
``LANES`` configurations go through the branch-free part together, each loop running
over the lanes (structure of arrays), so the compiler vectorises it:

0. the upper tables (:mod:`vcc_spheres.kernels`, entries 42-43): a lane whose cell of
   some check's table has a gap bound at most 0 collides, and skips the rest;
1. sine and cosine of every joint (a polynomial, as numba's ``math.sin`` is a scalar
   library call: Cody-Waite reduction by pi/2, Taylor series on [-pi/4, pi/4], error
   about 1e-16);
2. forward kinematics, each unit's bounding centre and its obstacle field cell, and
   each unit's ``PROBES`` largest fine spheres against the upper field (entry 44): a
   probe it shows reaching an obstacle makes the lane collide;
3. per unit, the lanes its field does not clear take the unit-level lower bounds of
   :func:`vcc_spheres.kernels._visit` (bounding spheres, the bounding centre's distance
   to the obstacle, the check's table) of the obstacle checks that their field cell's
   near mask (entry 45) names, per unit pair all lanes; a
   check none of them clears joins its lane's list, unless it is a check against a
   box, sphere, cylinder or capsule (whose distance is exact) that one of the unit's
   probe spheres reaches: the lane then collides (this decides 45 % of the collisions
   left on iiwa7 and 25 % on ur3: the largest fine sphere is often the one that hits).

Cell indices are computed in float arithmetic and looked up in separate scalar loops:
LLVM does not vectorise gathers for Zen, and a loop with one stays scalar whole.

Each lane with a listed check then goes, alone, through ``_visit`` on just those checks
(group and fine spheres, of only the units they name), in the scene's order, stopping
at the first collision. The lower bounds only decide what is skipped, and a collision
is either shown by the fine spheres (a probe sphere is one, placed and measured as
``_visit`` does) or implied by an upper bound, so the answer is the one of
``gaps(Q, scene, cap, False) > 0`` for any small cap (up to rounding at the contact).
"""

from __future__ import annotations

import math
from decimal import Decimal, getcontext

import numpy as np
from numba import njit, prange

from .kernels import _cell, _scratch, _sd, _table_point, _visit
from .layout import NEAR_BITS

LANES = 64  # configurations per vector pass and thread block
PROBES = 2  # fine spheres per unit tried against the upper field
_LIM = 1e-9  # a gap at least this large is free (as the checker's point queries; at
# most layout.NEAR_SLACK, which the near masks allow for)


def _pi_halves() -> tuple[float, float]:
    """pi/2 as a 33-bit float (k * hi is exact for |k| < 2**20) and the rest."""
    getcontext().prec = 50
    half_pi = Decimal("3.14159265358979323846264338327950288419716939937510") / 2
    hi = math.ldexp(round(half_pi * 2**32), -32)
    return hi, float(half_pi - Decimal(hi))


_PIO2_HI, _PIO2_LO = _pi_halves()
_TWO_OVER_PI = 2.0 / math.pi
# Taylor coefficients of sin(r) / r - 1 and cos(r) - 1 in z = r * r (next terms below
# 1e-19 on [-pi/4, pi/4])
_S1, _S2, _S3, _S4, _S5, _S6, _S7, _S8 = ((-1.0) ** k / math.factorial(2 * k + 1) for k in range(1, 9))
_C1, _C2, _C3, _C4, _C5, _C6, _C7, _C8, _C9 = ((-1.0) ** k / math.factorial(2 * k) for k in range(1, 10))


@njit(cache=True, inline="always")
def _sincos(x):
    """(sin x, cos x) for moderate |x| (joint values), without branches."""
    k = np.floor(x * _TWO_OVER_PI + 0.5)
    r = (x - k * _PIO2_HI) - k * _PIO2_LO
    z = r * r
    s = r + r * z * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * (_S6 + z * (_S7 + z * _S8)))))))
    c = 1.0 + z * (
        _C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * (_C6 + z * (_C7 + z * (_C8 + z * _C9)))))))
    )
    n = k - 4.0 * np.floor(0.25 * k)  # the quadrant, 0 to 3
    odd = (n == 1.0) | (n == 3.0)
    sx = c if odd else s
    cx = s if odd else c
    sx = -sx if n >= 2.0 else sx
    cx = -cx if (n == 1.0) | (n == 2.0) else cx
    return sx, cx


@njit(cache=True, inline="always")
def _load(Q, i0, X):
    """X[j, l] = Q[i0 + l, j], the last configuration repeated past the end of Q."""
    N = Q.shape[0]
    for lane in range(X.shape[1]):
        i = min(i0 + lane, N - 1)
        for j in range(X.shape[0]):
            X[j, lane] = Q[i, j]


@njit(cache=True, inline="always")
def _trig(X, cs, sn):
    """cs, sn: cos and sin of X, element by element."""
    nl = X.shape[1]
    for j in range(X.shape[0]):
        for lane in range(nl):
            s, c = _sincos(X[j, lane])
            sn[j, lane] = s
            cs[j, lane] = c


@njit(cache=True, inline="always")
def _fk_lanes(X, scene, R, t, cs, sn):
    """R[lk, i, j, l], t[lk, i, l]: world pose of link lk at configuration X[:, l]."""
    parent, origin, jkind, axis, dof, order = scene[0], scene[1], scene[2], scene[3], scene[4], scene[5]
    nl = X.shape[1]
    for idx in range(order.shape[0]):
        lk = order[idx]
        p = parent[lk]
        if p < 0:
            for i in range(3):
                for lane in range(nl):
                    t[lk, i, lane] = 0.0
                for j in range(3):
                    one = 1.0 if i == j else 0.0
                    for lane in range(nl):
                        R[lk, i, j, lane] = one
            continue
        for i in range(3):
            for j in range(3):
                o0, o1, o2 = origin[lk, 0, j], origin[lk, 1, j], origin[lk, 2, j]
                for lane in range(nl):
                    R[lk, i, j, lane] = R[p, i, 0, lane] * o0 + R[p, i, 1, lane] * o1 + R[p, i, 2, lane] * o2
            o0, o1, o2 = origin[lk, 0, 3], origin[lk, 1, 3], origin[lk, 2, 3]
            for lane in range(nl):
                t[lk, i, lane] = (
                    R[p, i, 0, lane] * o0 + R[p, i, 1, lane] * o1 + R[p, i, 2, lane] * o2 + t[p, i, lane]
                )
        k, d = jkind[lk], dof[lk]
        x, y, z = axis[lk, 0], axis[lk, 1], axis[lk, 2]
        if k == 1:
            _rotate(R, lk, x, y, z, cs[d], sn[d])
        elif k == 2:
            for i in range(3):
                for lane in range(nl):
                    step = R[lk, i, 0, lane] * x + R[lk, i, 1, lane] * y + R[lk, i, 2, lane] * z
                    t[lk, i, lane] += X[d, lane] * step


@njit(cache=True, inline="always")
def _rotate(R, lk, x, y, z, cs, sn):
    """R[lk] <- R[lk] @ (rotation by each lane's angle about the unit axis (x, y, z))."""
    for lane in range(cs.shape[0]):
        c, s = cs[lane], sn[lane]
        C = 1.0 - c
        m00, m01, m02 = c + x * x * C, x * y * C - z * s, x * z * C + y * s
        m10, m11, m12 = y * x * C + z * s, c + y * y * C, y * z * C - x * s
        m20, m21, m22 = z * x * C - y * s, z * y * C + x * s, c + z * z * C
        for i in range(3):
            a0, a1, a2 = R[lk, i, 0, lane], R[lk, i, 1, lane], R[lk, i, 2, lane]
            R[lk, i, 0, lane] = a0 * m00 + a1 * m10 + a2 * m20
            R[lk, i, 1, lane] = a0 * m01 + a1 * m11 + a2 * m21
            R[lk, i, 2, lane] = a0 * m02 + a1 * m12 + a2 * m22


@njit(cache=True, inline="always")
def _field_cell(x, y, z, lo, inv, n):
    """The index of the world point's cell in the obstacle field grid, as a float (-1
    outside), in float arithmetic only: a loop of these vectorises."""
    f0, f1, f2 = (x - lo[0]) * inv[0], (y - lo[1]) * inv[1], (z - lo[2]) * inv[2]
    inside = (f0 >= 0.0) & (f0 < n[0]) & (f1 >= 0.0) & (f1 < n[1]) & (f2 >= 0.0) & (f2 < n[2])  # also NaN
    idx = (np.floor(f0) * n[1] + np.floor(f1)) * n[2] + np.floor(f2)
    return idx if inside else -1.0


@njit(cache=True, inline="always")
def _centres(scene, R, t, C, clr, cell):
    """C[u, :, l]: unit u's bounding centre; cell[u, l]: its field cell (-1: none or
    outside); clr[u, l]: its field's lower bound of the distance to its obstacles (as
    :func:`vcc_spheres.kernels._begin`)."""
    lb_c, lb_r = scene[12], scene[13]
    gd_off, gd_lo, gd_inv, gd_n, gd_val = scene[37], scene[38], scene[39], scene[40], scene[41]
    nl = C.shape[2]
    for u in range(lb_c.shape[0]):
        x, y, z = lb_c[u, 0], lb_c[u, 1], lb_c[u, 2]
        for i in range(3):
            for lane in range(nl):
                C[u, i, lane] = (
                    R[u, i, 0, lane] * x + R[u, i, 1, lane] * y + R[u, i, 2, lane] * z + t[u, i, lane]
                )
        off = gd_off[u]
        if off < 0:
            for lane in range(nl):
                clr[u, lane], cell[u, lane] = -np.inf, -1.0
            continue
        for lane in range(nl):  # vectorised; the lookups below are not
            cell[u, lane] = _field_cell(C[u, 0, lane], C[u, 1, lane], C[u, 2, lane], gd_lo, gd_inv, gd_n)
        for lane in range(nl):
            i = cell[u, lane]
            clr[u, lane] = gd_val[off + int(i)] - lb_r[u] if i >= 0.0 else -np.inf


@njit(cache=True, inline="always")
def _certain(X, scene, dead):
    """dead[l]: whether the upper table of some check shows configuration X[:, l] in
    collision (its gap is at most 0 anywhere in the cell)."""
    tb_dim, tb_lo, tb_inv, tb_n = scene[31], scene[32], scene[33], scene[34]
    up_off, up_val = scene[42], scene[43]
    for lane in range(X.shape[1]):
        dead[lane] = False
    for k in range(up_off.shape[0]):
        off, lev = up_off[k, 0], up_off[k, 1]
        if off < 0:
            continue
        n1 = max(tb_n[k, 1] >> lev, 1)
        j0, j1 = tb_dim[k, 0], tb_dim[k, 1]
        for lane in range(X.shape[1]):
            if dead[lane]:
                continue
            i0 = _cell(X[j0, lane], tb_lo[k, 0], tb_inv[k, 0], tb_n[k, 0]) if j0 >= 0 else 0
            i1 = _cell(X[j1, lane], tb_lo[k, 1], tb_inv[k, 1], tb_n[k, 1]) if j1 >= 0 else 0
            if i0 >= 0 and i1 >= 0:  # the finest level's cell, coarsened
                dead[lane] = up_val[off + (i0 >> lev) * n1 + (i1 >> lev)] <= 0.0


@njit(cache=True, inline="always")
def _probes(scene, groups, R, t, dead, cell):
    """dead[l] |= some unit's probe sphere (:func:`check_groups`) reaches its obstacles
    at configuration l by the upper field: the sphere then meets one of them (``cell``:
    a work array of one entry per lane)."""
    sp_c, sp_r = scene[6], scene[7]
    gd_off, gd_lo, gd_inv, gd_n, gd_up = scene[37], scene[38], scene[39], scene[40], scene[44]
    probes, least = groups[4], groups[5]
    for u in range(probes.shape[0]):
        off = gd_off[u]
        if off < 0:
            continue
        for p in range(probes.shape[1]):
            s = probes[u, p]
            if s < 0:
                continue
            x, y, z, reach = sp_c[s, 0], sp_c[s, 1], sp_c[s, 2], sp_r[s] + least[u]
            for lane in range(dead.shape[0]):  # vectorised; the lookups below are not
                c0 = R[u, 0, 0, lane] * x + R[u, 0, 1, lane] * y + R[u, 0, 2, lane] * z + t[u, 0, lane]
                c1 = R[u, 1, 0, lane] * x + R[u, 1, 1, lane] * y + R[u, 1, 2, lane] * z + t[u, 1, lane]
                c2 = R[u, 2, 0, lane] * x + R[u, 2, 1, lane] * y + R[u, 2, 2, lane] * z + t[u, 2, lane]
                cell[lane] = _field_cell(c0, c1, c2, gd_lo, gd_inv, gd_n)
            for lane in range(dead.shape[0]):
                if cell[lane] >= 0.0 and gd_up[off + int(cell[lane])] <= reach:
                    dead[lane] = True


@njit(cache=True, inline="always")
def _probe_meets(scene, probes, R, t, u, lane, b, pad):
    """Whether one of unit u's probe spheres ``probes`` (-1: none), padded by ``pad``,
    meets obstacle b (a box, sphere, cylinder or capsule) at configuration ``lane``:
    its centre placed as :func:`vcc_spheres.kernels._fine` does, its gap as
    :func:`vcc_spheres.kernels._visit` measures it."""
    sp_c, sp_r, ob_kind, ob_T, ob_size = scene[6], scene[7], scene[14], scene[15], scene[16]
    for p in range(probes.shape[0]):
        s = probes[p]
        if s < 0:
            continue
        x, y, z = sp_c[s, 0], sp_c[s, 1], sp_c[s, 2]
        c0 = R[u, 0, 0, lane] * x + R[u, 0, 1, lane] * y + R[u, 0, 2, lane] * z + t[u, 0, lane]
        c1 = R[u, 1, 0, lane] * x + R[u, 1, 1, lane] * y + R[u, 1, 2, lane] * z + t[u, 1, lane]
        c2 = R[u, 2, 0, lane] * x + R[u, 2, 1, lane] * y + R[u, 2, 2, lane] * z + t[u, 2, lane]
        if _sd(ob_kind[b], ob_T, ob_size, b, scene[18], 0, 0, c0, c1, c2, np.inf) - (sp_r[s] + pad) <= 0.0:
            return True
    return False


@njit(cache=True, inline="always")
def _insert(todo, count, lane, k):
    """Add check k to lane's list, kept in the scene's order (lists are short)."""
    c = count[lane]
    while c > 0 and todo[lane, c - 1] > k:
        todo[lane, c] = todo[lane, c - 1]
        c -= 1
    todo[lane, c] = k
    count[lane] += 1


@njit(cache=True, inline="always")
def _listed(X, scene, groups, R, t, C, clr, cell, dead, todo, count, sel, v):
    """todo[l, :count[l]]: the checks whose unit-level lower bounds of
    :func:`vcc_spheres.kernels._visit` (field, bounding spheres, the bounding centre's
    distance to the obstacle, the check's table) leave configuration X[:, l] below the
    limit; lanes already ``dead`` list nothing, and a lane becomes dead when a probe
    sphere meets an exact obstacle that it would list. A unit's field clears all its
    obstacle checks in the lanes where it exceeds the largest of their paddings; in the
    other lanes (in ``sel``) only the obstacles its cell's mask names as near are taken
    one by one (``sel``, ``v``: work arrays of one entry per lane)."""
    lb_r = scene[13]
    ob_kind, ob_T, ob_size, ob_pl, planes, ob_bc, ob_br = scene[14:21]
    ck_a, ck_b, ck_pad = scene[22], scene[23], scene[24]
    tb_dim, tb_lo, tb_inv, tb_n, tb_off, tb_val = scene[31:37]
    gd_off = scene[37]
    start, _, unit_pad, pairs, probes = groups[:5]
    bit_check, near = groups[6], groups[7]
    nl, words = X.shape[1], near.shape[1]
    for lane in range(nl):
        count[lane] = 0
    for u in range(start.shape[0] - 1):
        if start[u] == start[u + 1]:
            continue  # no obstacle checks
        m = 0  # the lanes the field does not clear, in sel[:m]
        for lane in range(nl):
            if clr[u, lane] - unit_pad[u] < _LIM and not dead[lane]:
                sel[m] = lane
                m += 1
        for j in range(m):
            lane = sel[j]
            row = gd_off[u] + int(cell[u, lane]) if cell[u, lane] >= 0.0 else near.shape[0] - 1
            for wd in range(words):
                w, i = near[row, wd], wd * NEAR_BITS
                while w != 0 and not dead[lane]:
                    k = bit_check[u, i] if w & 1 else -1
                    w, i = w >> 1, i + 1
                    if k < 0:
                        continue
                    b, pad = ck_b[k], ck_pad[k]
                    x, y, z, ra = C[u, 0, lane], C[u, 1, lane], C[u, 2, lane], lb_r[u] + pad
                    d2 = (x - ob_bc[b, 0]) ** 2 + (y - ob_bc[b, 1]) ** 2 + (z - ob_bc[b, 2]) ** 2
                    if max(clr[u, lane] - pad, math.sqrt(d2) - ob_br[b] - ra) >= _LIM:
                        continue
                    kind, p0, p1 = ob_kind[b], ob_pl[b], ob_pl[b + 1]
                    e = _sd(kind, ob_T, ob_size, b, planes, p0, p1, x, y, z, _LIM + ra) - ra
                    if e < _LIM and tb_off[k, 0] >= 0:
                        e = max(e, _table_point(X[:, lane], k, tb_dim, tb_lo, tb_inv, tb_n, tb_off, tb_val))
                    if e < _LIM and kind != 4:  # exact distance: a probe sphere can show a collision
                        dead[lane] = _probe_meets(scene, probes[u], R, t, u, lane, b, pad)
                    if e < _LIM and not dead[lane]:
                        _insert(todo, count, lane, k)
    for k in pairs:
        a, b, pad = ck_a[k], ck_b[k], ck_pad[k]
        low = False
        for lane in range(nl):  # vectorised
            d2 = (C[a, 0, lane] - C[b, 0, lane]) ** 2 + (C[a, 1, lane] - C[b, 1, lane]) ** 2
            v[lane] = math.sqrt(d2 + (C[a, 2, lane] - C[b, 2, lane]) ** 2) - lb_r[a] - lb_r[b] - pad
            low |= v[lane] < _LIM
        if not low:
            continue
        for lane in range(nl):
            w = v[lane]
            if w >= _LIM or dead[lane]:
                continue
            if tb_off[k, 0] >= 0:
                w = max(w, _table_point(X[:, lane], k, tb_dim, tb_lo, tb_inv, tb_n, tb_off, tb_val))
            if w < _LIM:
                _insert(todo, count, lane, k)


def check_groups(scene) -> tuple:
    """What :func:`points_free` needs beside the scene: per unit its obstacle checks
    (start offsets, check indices) and their largest padding, the unit pair checks, and
    per unit its ``PROBES`` largest fine spheres (-1: none) and the smallest padding of
    its obstacle checks, then :func:`_near_masks`."""
    kind, unit, pad = scene[21], scene[22], scene[24]
    gr_start, gr_sp, radius = scene[8], scene[11], scene[7]
    U = scene[0].shape[0]
    obstacle = np.flatnonzero(kind == 0)
    by_unit = obstacle[np.argsort(unit[obstacle], kind="stable")]
    start = np.searchsorted(unit[by_unit], np.arange(U + 1)).astype(np.int64)
    most, least = np.full(U, -np.inf), np.full(U, np.inf)
    np.maximum.at(most, unit[by_unit], pad[by_unit])
    np.minimum.at(least, unit[by_unit], pad[by_unit])
    probes = np.full((U, PROBES), -1, dtype=np.int64)
    for u in range(U):
        s0, s1 = gr_sp[gr_start[u]], gr_sp[gr_start[u + 1]]
        big = s0 + np.argsort(-radius[s0:s1], kind="stable")[:PROBES]
        probes[u, : big.size] = big
    pairs = np.flatnonzero(kind == 1).astype(np.int64)
    bit_check, near = _near_masks(scene, by_unit, start)
    return start, np.ascontiguousarray(by_unit, dtype=np.int64), most, pairs, probes, least, bit_check, near


def _near_masks(scene, by_unit, start) -> tuple[np.ndarray, np.ndarray]:
    """Per unit, bit i of the near masks -> its check against the i-th of its obstacles
    (sorted, as :mod:`vcc_spheres.layout` numbers them; -1: none), and the scene's near
    masks with one more row naming every obstacle (for units without a field cell)."""
    U, obstacle, grid = scene[0].shape[0], scene[23], scene[45]
    counts = np.diff(start)
    words = max(grid.shape[1], -(-int(counts.max(initial=0)) // NEAR_BITS))
    bit_check = np.full((U, words * NEAR_BITS), -1, dtype=np.int64)
    for u in range(U):
        checks = by_unit[start[u] : start[u + 1]]
        bit_check[u, : len(checks)] = checks[np.argsort(obstacle[checks], kind="stable")]
    near = np.zeros((grid.shape[0] + 1, words), dtype=np.int32)
    near[:-1, : grid.shape[1]] = grid
    near[-1] = 2**NEAR_BITS - 1
    return bit_check, near


@njit(cache=True, inline="always")
def _lane_to_ws(lane, perm, scene, R, t, C, clr, ws):
    """Place lane ``lane``'s configuration in the scalar work arrays ``ws``, for the
    units that the checks ``perm`` name (all that ``_visit`` reads of it)."""
    ck_kind, ck_a, ck_b = scene[21], scene[22], scene[23]
    Rs, ts, Cs, mark, clrs = ws[0], ws[1], ws[2], ws[5], ws[7]
    for k in perm:  # one loop body, not a helper inlined twice (numba got that wrong in prange)
        for side in range(2 if ck_kind[k] == 1 else 1):  # a pair names two units
            u = ck_b[k] if side == 1 else ck_a[k]
            for i in range(3):
                ts[u, i], Cs[u, i] = t[u, i, lane], C[u, i, lane]
                for j in range(3):
                    Rs[u, i, j] = R[u, i, j, lane]
            clrs[u] = clr[u, lane]
    mark[-1] += 1  # no group or fine sphere placed yet


@njit(cache=True, parallel=True)
def points_free(Q, scene, groups):
    """Whether each configuration Q (N, n) is free on the sphere model (see the module);
    ``groups``: :func:`check_groups` of the scene."""
    N, n, L, nc = Q.shape[0], Q.shape[1], scene[0].shape[0], scene[21].shape[0]
    out = np.empty(N, dtype=np.bool_)
    none = np.empty(0)
    for blk in prange((N + LANES - 1) // LANES):
        i0 = blk * LANES
        ws = _scratch(scene)
        X, cs, sn = np.empty((n, LANES)), np.empty((n, LANES)), np.empty((n, LANES))
        R, t = np.empty((L, 3, 3, LANES)), np.empty((L, 3, LANES))
        C, clr, cell = np.empty((L, 3, LANES)), np.empty((L, LANES)), np.empty((L, LANES))
        todo, count = np.empty((LANES, nc), dtype=np.int64), np.zeros(LANES, dtype=np.int64)
        sel, v, dead = np.empty(LANES, dtype=np.int64), np.empty(LANES), np.empty(LANES, dtype=np.bool_)
        _load(Q, i0, X)
        _certain(X, scene, dead)
        _trig(X, cs, sn)
        _fk_lanes(X, scene, R, t, cs, sn)
        _centres(scene, R, t, C, clr, cell)
        _probes(scene, groups, R, t, dead, v)
        _listed(X, scene, groups, R, t, C, clr, cell, dead, todo, count, sel, v)
        for lane in range(min(LANES, N - i0)):
            free = not dead[lane]
            if free and count[lane] > 0:
                perm = todo[lane, : count[lane]]
                _lane_to_ws(lane, perm, scene, R, t, C, clr, ws)
                free = _visit(Q[i0 + lane], scene, _LIM, False, ws, none, 0.0, 1.0, none, perm) > 0.0
            out[i0 + lane] = free
    return out
