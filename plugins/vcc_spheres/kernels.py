"""Numba kernels of the ``spheres`` checker, batched over configurations (threads over
blocks of configurations or segments, ``parallel=True``, ``cache=True``).

The scene is a tuple of arrays (:func:`vcc_spheres.checker.compile_scene` builds it):

- kinematics: per link its parent, fixed joint origin (4, 4), joint kind (0 none,
  1 revolute, 2 prismatic), axis, DOF index, and the links parents-first;
- robot spheres in their link's frame (``sp_start`` offsets per link) and each link's
  bounding sphere (centre in the link frame, radius covering all its spheres);
- obstacles in the world frame: kind (0 box, 1 sphere, 2 cylinder, 3 capsule,
  4 convex polytope), pose, size (box half extents; radius and half length), planes of
  the polytopes (unit normal n and offset b: n.x <= b inside), bounding spheres;
- checks: (robot link, obstacle, padding) and (robot link, robot link, padding).

``gap`` is the smallest (sphere surface to obstacle) or (sphere to sphere) distance
minus the padding, negative in collision; against boxes, spheres, cylinders and
capsules it is exact, against a polytope the signed distance is replaced by
``max_i(n_i.x - b_i)``, which is exact inside and a lower bound outside (so the test
may report a collision that is not there, never miss one). A link pair is skipped when
its bounding spheres' lower bound cannot beat the best gap so far; ``cap`` starts the
best there (a caller that needs no more than ``cap`` prunes more).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

_BLOCK = 64  # configurations (or segments) per thread block


@njit(cache=True, inline="always")
def _sd(kind, T, size, planes, p0, p1, x, y, z, enough):
    """Signed distance (a lower bound for polytopes) from a world point to an obstacle;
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
    dx, dy, dz = x - T[0, 3], y - T[1, 3], z - T[2, 3]
    lx = T[0, 0] * dx + T[1, 0] * dy + T[2, 0] * dz
    ly = T[0, 1] * dx + T[1, 1] * dy + T[2, 1] * dz
    lz = T[0, 2] * dx + T[1, 2] * dy + T[2, 2] * dz
    if kind == 0:
        qx, qy, qz = abs(lx) - size[0], abs(ly) - size[1], abs(lz) - size[2]
        out = math.sqrt(max(qx, 0.0) ** 2 + max(qy, 0.0) ** 2 + max(qz, 0.0) ** 2)
        return out + min(max(qx, max(qy, qz)), 0.0)
    if kind == 1:
        return math.sqrt(lx * lx + ly * ly + lz * lz) - size[0]
    if kind == 2:
        qr, qz = math.sqrt(lx * lx + ly * ly) - size[0], abs(lz) - size[1]
        out = math.sqrt(max(qr, 0.0) ** 2 + max(qz, 0.0) ** 2)
        return out + min(max(qr, qz), 0.0)
    zc = min(max(lz, -size[1]), size[1])
    return math.sqrt(lx * lx + ly * ly + (lz - zc) ** 2) - size[0]


@njit(cache=True)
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


@njit(cache=True)
def _place(scene, R, t, C):
    """World centres of the links' bounding spheres C[:, :3]; C[:, 3] = 0 marks every
    link's spheres as not placed yet (:func:`_place_link` places them when needed)."""
    lb_c = scene[9]
    for lk in range(lb_c.shape[0]):
        for i in range(3):
            C[lk, i] = (
                R[lk, i, 0] * lb_c[lk, 0] + R[lk, i, 1] * lb_c[lk, 1] + R[lk, i, 2] * lb_c[lk, 2] + t[lk, i]
            )
        C[lk, 3] = 0.0


@njit(cache=True, inline="always")
def _place_link(scene, R, t, W, C, lk):
    """World centres W of link lk's spheres, once per configuration."""
    if C[lk, 3] != 0.0:
        return
    sp_start, sp_c = scene[6], scene[7]
    for s in range(sp_start[lk], sp_start[lk + 1]):
        for i in range(3):
            W[s, i] = (
                R[lk, i, 0] * sp_c[s, 0] + R[lk, i, 1] * sp_c[s, 1] + R[lk, i, 2] * sp_c[s, 2] + t[lk, i]
            )
    C[lk, 3] = 1.0


@njit(cache=True)
def _gap(q, scene, cap, exact, R, t, W, C, rl, rp, tau):
    """Smallest gap (min with ``cap``) of configuration ``q``; without ``exact``, returns
    as soon as a collision (gap <= 0) is found. With rates (``rl`` per link, ``rp`` per
    checked link pair: how fast each check's gap can change per unit of the segment
    parameter), ``tau[0]`` gets the smallest (lower bound of the check's gap) / (its
    rate): the parameter distance certified free by the checks one by one."""
    sp_start, sp_r, lb_r = scene[6], scene[8], scene[10]
    ob_kind, ob_T, ob_size, ob_pl, planes, ob_bc, ob_br = scene[11:18]
    ck_link, ck_obs, ck_pad, sf_a, sf_b, sf_pad = scene[18:24]
    _fk(q, scene, R, t)
    _place(scene, R, t, C)
    best = cap
    want = rl.shape[0] > 0
    tmin = np.inf
    for k in range(ck_link.shape[0]):
        lk, o, pad = ck_link[k], ck_obs[k], ck_pad[k]
        rate = rl[lk] if want else 0.0
        cx, cy, cz = C[lk, 0], C[lk, 1], C[lk, 2]
        far = math.sqrt((cx - ob_bc[o, 0]) ** 2 + (cy - ob_bc[o, 1]) ** 2 + (cz - ob_bc[o, 2]) ** 2)
        v = far - ob_br[o] - lb_r[lk] - pad
        kind, p0, p1 = ob_kind[o], ob_pl[o], ob_pl[o + 1]
        if v < best:
            v = (
                _sd(kind, ob_T[o], ob_size[o], planes, p0, p1, cx, cy, cz, best + lb_r[lk] + pad)
                - lb_r[lk]
                - pad
            )
        if v < best:
            _place_link(scene, R, t, W, C, lk)
            v = np.inf  # now the smallest lower bound over the link's spheres
            for s in range(sp_start[lk], sp_start[lk + 1]):
                wx, wy, wz = W[s, 0], W[s, 1], W[s, 2]
                far = math.sqrt((wx - ob_bc[o, 0]) ** 2 + (wy - ob_bc[o, 1]) ** 2 + (wz - ob_bc[o, 2]) ** 2)
                g = far - ob_br[o] - sp_r[s] - pad
                if g < best:  # inside the obstacle's bounding sphere's reach: the shape
                    g = _sd(kind, ob_T[o], ob_size[o], planes, p0, p1, wx, wy, wz, best + sp_r[s] + pad)
                    g = g - sp_r[s] - pad
                    if g < best:
                        best = g
                        if best <= 0.0 and not exact:
                            return best
                v = min(v, g)
        if rate > 0.0:
            tmin = min(tmin, v / rate)
    for k in range(sf_a.shape[0]):
        a, b, pad = sf_a[k], sf_b[k], sf_pad[k]
        rate = rp[k] if want else 0.0
        d = math.sqrt((C[a, 0] - C[b, 0]) ** 2 + (C[a, 1] - C[b, 1]) ** 2 + (C[a, 2] - C[b, 2]) ** 2)
        v = d - lb_r[a] - lb_r[b] - pad
        if v < best:
            _place_link(scene, R, t, W, C, a)
            _place_link(scene, R, t, W, C, b)
            v = np.inf
            for s in range(sp_start[a], sp_start[a + 1]):
                ds = math.sqrt((W[s, 0] - C[b, 0]) ** 2 + (W[s, 1] - C[b, 1]) ** 2 + (W[s, 2] - C[b, 2]) ** 2)
                g0 = ds - sp_r[s] - lb_r[b] - pad
                if g0 >= best:
                    v = min(v, g0)  # this sphere is far from all of link b
                    continue
                for u in range(sp_start[b], sp_start[b + 1]):
                    g = (
                        math.sqrt(
                            (W[s, 0] - W[u, 0]) ** 2 + (W[s, 1] - W[u, 1]) ** 2 + (W[s, 2] - W[u, 2]) ** 2
                        )
                        - sp_r[s]
                        - sp_r[u]
                        - pad
                    )
                    if g < best:
                        best = g
                        if best <= 0.0 and not exact:
                            return best
                    v = min(v, g)
        if rate > 0.0:
            tmin = min(tmin, v / rate)
    if want:
        tau[0] = tmin
    return best


@njit(cache=True)
def _scratch(scene):
    L = scene[0].shape[0]
    return (np.empty((L, 3, 3)), np.empty((L, 3)), np.empty((scene[7].shape[0], 3)), np.empty((L, 4)))


@njit(cache=True, parallel=True)
def gaps(Q, scene, cap, exact):
    """Gap of every configuration Q (N, n), capped at ``cap``."""
    N = Q.shape[0]
    out = np.empty(N)
    none = np.empty(0)
    for blk in prange((N + _BLOCK - 1) // _BLOCK):
        R, t, W, C = _scratch(scene)
        for i in range(blk * _BLOCK, min(N, (blk + 1) * _BLOCK)):
            out[i] = _gap(Q[i], scene, cap, exact, R, t, W, C, none, none, none)
    return out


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


@njit(cache=True)
def _rate(scene, R, t, C, P, i, j, d, w):
    """``sum_k w'_k |P[j, k] - P[i, k]|`` at the configuration whose kinematics R, t, C
    were just computed, with ``w'_k = min(w_k, rho_k + d)``: rho_k is the largest
    distance from joint k's axis to a sphere centre downstream now (bounded through the
    links' bounding spheres). Within displacement d of here no centre is farther than
    rho_k + d from that axis (the distance changes only by the motion relative to joint
    k's link, itself at most d), so these weights bound the motion there."""
    jkind, axis, dof_link, ds_start, ds_link, spread = (
        scene[2],
        scene[3],
        scene[24],
        scene[25],
        scene[26],
        scene[27],
    )
    total = 0.0
    for k in range(dof_link.shape[0]):
        dk = abs(P[j, k] - P[i, k])
        if dk == 0.0:
            continue
        lk = dof_link[k]
        if jkind[lk] != 1:
            total += w[k] * dk
            continue
        ax = R[lk, 0, 0] * axis[lk, 0] + R[lk, 0, 1] * axis[lk, 1] + R[lk, 0, 2] * axis[lk, 2]
        ay = R[lk, 1, 0] * axis[lk, 0] + R[lk, 1, 1] * axis[lk, 1] + R[lk, 1, 2] * axis[lk, 2]
        az = R[lk, 2, 0] * axis[lk, 0] + R[lk, 2, 1] * axis[lk, 1] + R[lk, 2, 2] * axis[lk, 2]
        rho = 0.0
        for m in range(ds_start[k], ds_start[k + 1]):
            u = ds_link[m]
            vx, vy, vz = C[u, 0] - t[lk, 0], C[u, 1] - t[lk, 1], C[u, 2] - t[lk, 2]
            a = vx * ax + vy * ay + vz * az
            r = math.sqrt(max(vx * vx + vy * vy + vz * vz - a * a, 0.0)) + spread[u]
            if r > rho:
                rho = r
        total += min(w[k], rho + d) * dk
    return total


@njit(cache=True)
def _end_rate(q, scene, R, t, W, C, P, i, j, d, w):
    _fk(q, scene, R, t)
    _place(scene, R, t, C)
    return _rate(scene, R, t, C, P, i, j, d, w)


_QMAX = 4096  # open intervals a certified segment keeps at once


@njit(cache=True)
def _certify(P, i, j, d0, d1, w, scene, max_evals, R, t, W, C, q, Qs, rl, rp, tau):
    """Certified check of the segment P[i] -> P[j] whose end gaps are d0, d1: returns
    1 + the number of configurations checked when free, minus that number when a checked
    configuration collides (0 for a colliding end), -2**40 when undecided (more than
    ``max_evals`` configurations or intervals; the caller counts it as not free)."""
    if d0 <= 0.0 or d1 <= 0.0:
        return 0
    n = P.shape[1]
    Lr = 0.0
    for k in range(n):
        Lr += w[k] * abs(P[j, k] - P[i, k])
    if Lr <= 0.0:
        return 1
    Wl, Wp = scene[28], scene[29]
    for u in range(Wl.shape[0]):
        rl[u] = 0.0
        for k in range(n):
            rl[u] += Wl[u, k] * abs(P[j, k] - P[i, k])
    for u in range(Wp.shape[0]):
        rp[u] = 0.0
        for k in range(n):
            rp[u] += Wp[u, k] * abs(P[j, k] - P[i, k])
    r0 = _end_rate(P[i], scene, R, t, W, C, P, i, j, d0, w)
    r1 = _end_rate(P[j], scene, R, t, W, C, P, i, j, d1, w)
    # ring buffer of intervals (t0, t1, certified radius at t0, at t1), in units of t
    head, size = 0, 1
    Qs[0, 0], Qs[0, 1], Qs[0, 2], Qs[0, 3] = 0.0, 1.0, d0 / r0, d1 / r1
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
        d = _gap(q, scene, 0.51 * (hi - lo) * Lr + 1e-12, False, R, t, W, C, rl, rp, tau)
        evals += 1
        if d <= 0.0:
            return -evals
        if evals > max_evals or size + 2 > _QMAX:
            return -(1 << 40)
        em = max(d / _rate(scene, R, t, C, P, i, j, d, w), tau[0])
        tail = (head + size) % _QMAX
        Qs[tail, 0], Qs[tail, 1], Qs[tail, 2], Qs[tail, 3] = t0, tm, e0, em
        tail = (tail + 1) % _QMAX
        Qs[tail, 0], Qs[tail, 1], Qs[tail, 2], Qs[tail, 3] = tm, t1, em, e1
        size += 2
    return evals + 1


@njit(cache=True)
def _sampled(P, i, j, d0, d1, step, scene, R, t, W, C, q):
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
    none = np.empty(0)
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
            if _gap(q, scene, 1e-9, False, R, t, W, C, none, none, none) <= 0.0:
                return -checked
            kk += 2 * s
        s //= 2
    return checked + 1


@njit(cache=True, parallel=True)
def segments(P, ii, jj, D, w, scene, certified, step, max_evals):
    """Status of the segments P[ii[k]] -> P[jj[k]] (end gaps D): > 0 free, <= 0 colliding,
    -2**40 undecided (certified mode only); the size is the number of configurations
    checked (+ 1 when free)."""
    M = ii.shape[0]
    out = np.empty(M, dtype=np.int64)
    for blk in prange((M + _BLOCK - 1) // _BLOCK):
        R, t, W, C = _scratch(scene)
        q = np.empty(P.shape[1])
        Qs = np.empty((_QMAX, 4))
        rl, rp, tau = np.empty(scene[28].shape[0]), np.empty(scene[29].shape[0]), np.empty(1)
        for k in range(blk * _BLOCK, min(M, (blk + 1) * _BLOCK)):
            i, j = ii[k], jj[k]
            if certified:
                out[k] = _certify(P, i, j, D[i], D[j], w, scene, max_evals, R, t, W, C, q, Qs, rl, rp, tau)
            else:
                out[k] = _sampled(P, i, j, D[i], D[j], step, scene, R, t, W, C, q)
    return out
