"""Drawable geometry for the C-space view, in numpy and scipy only (no Rerun here).

Everything is drawn in three coordinates: a 2-D scene is lifted to the plane z = 0, a
3-D scene is drawn as it is, and a scene with n > 3 is projected onto three chosen
coordinates (``axes``). A polytope ``{x : A x <= b}`` becomes a triangle mesh: its
vertices by :class:`scipy.spatial.HalfspaceIntersection` (with an interior point from
the region's seed or, failing that, the Chebyshev centre from
:mod:`vcc_pipeline.polytope`), projected, then the convex hull's triangles.
"""

from __future__ import annotations

import colorsys

import numpy as np
from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError

from vcc_pipeline.polytope import chebyshev_center  # re-exported: part of this module's API

__all__ = [
    "Mesh",
    "view_axes",
    "lift",
    "chebyshev_center",
    "polytope_vertices",
    "hull_mesh",
    "polytope_mesh",
    "ellipsoid_frame",
    "palette",
]

#: (vertices (V, 3) float32, triangles (T, 3) uint32, outline (L, 3) closed loop or None)
Mesh = tuple[np.ndarray, np.ndarray, "np.ndarray | None"]


def view_axes(n: int, axes: tuple[int, ...]) -> tuple[int, ...]:
    """The coordinates drawn: all of them for n <= 3, else ``axes``."""
    return tuple(range(n)) if n <= 3 else tuple(axes)


def lift(points: np.ndarray, axes: tuple[int, ...]) -> np.ndarray:
    """(N, n) configurations -> (N, 3) drawing coordinates (z = 0 for 2-D)."""
    pts = np.asarray(points, dtype=float)
    out = np.zeros((pts.shape[0], 3), dtype=np.float32)
    out[:, : len(axes)] = pts[:, list(axes)]
    return out


def polytope_vertices(A: np.ndarray, b: np.ndarray, interior: np.ndarray | None = None) -> np.ndarray | None:
    """The vertices (V, n) of the bounded polytope ``{A x <= b}``, or None when it is
    empty, flat or unbounded. ``interior`` (e.g. the region's seed) is used when it is
    strictly inside; otherwise the Chebyshev centre is computed."""
    A = np.asarray(A, dtype=float)
    b = np.asarray(b, dtype=float)
    point = None
    if interior is not None:
        x = np.asarray(interior, dtype=float)
        slack = b - A @ x
        scale = max(1.0, float(np.max(np.abs(x))))
        if np.all(slack > 1e-9 * scale * np.maximum(np.linalg.norm(A, axis=1), 1e-300)):
            point = x
    if point is None:
        found = chebyshev_center(A, b)
        if found is None or found[1] <= 0:
            return None
        point = found[0]
    try:
        hs = HalfspaceIntersection(np.hstack([A, -b[:, None]]), point)
    except (QhullError, ValueError):
        return None
    v = hs.intersections
    v = v[np.all(np.isfinite(v), axis=1)]
    return v if len(v) > A.shape[1] else None


def hull_mesh(points3: np.ndarray, planar: bool) -> Mesh | None:
    """Triangles of the convex hull of (V, 3) points; ``planar``: the points lie in
    z = 0 (a 2-D scene) and the mesh is the filled polygon with its outline."""
    pts = np.asarray(points3, dtype=float)
    try:
        if planar:
            hull = ConvexHull(pts[:, :2])
            ring = pts[hull.vertices]  # counter-clockwise
            k = len(ring)
            tris = np.stack([np.zeros(k - 2), np.arange(1, k - 1), np.arange(2, k)], axis=1)
            outline = np.vstack([ring, ring[:1]]).astype(np.float32)
            return ring.astype(np.float32), tris.astype(np.uint32), outline
        hull = ConvexHull(pts)
    except (QhullError, ValueError):
        return None
    used = np.unique(hull.simplices)
    remap = np.full(len(pts), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return pts[used].astype(np.float32), remap[hull.simplices].astype(np.uint32), None


def polytope_mesh(
    A: np.ndarray, b: np.ndarray, axes: tuple[int, ...], interior: np.ndarray | None = None
) -> Mesh | None:
    """The drawable mesh of ``{A x <= b}`` (projected onto ``axes`` when n > 3)."""
    v = polytope_vertices(A, b, interior)
    if v is None:
        return None
    return hull_mesh(lift(v, axes), planar=len(axes) == 2)


def vertices_mesh(vertices: np.ndarray, axes: tuple[int, ...]) -> Mesh | None:
    """The drawable mesh of the convex hull of known vertices (V, n)."""
    return hull_mesh(lift(vertices, axes), planar=len(axes) == 2)


def _quaternion(R: np.ndarray) -> np.ndarray:
    """A proper rotation matrix (3, 3) as a unit quaternion (x, y, z, w)."""
    t = np.trace(R)
    if t > 0:
        s = 2.0 * np.sqrt(1.0 + t)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, s / 4]
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = [s / 4, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s, (R[2, 1] - R[1, 2]) / s]
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = [(R[0, 1] + R[1, 0]) / s, s / 4, (R[1, 2] + R[2, 1]) / s, (R[0, 2] - R[2, 0]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = [(R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, s / 4, (R[1, 0] - R[0, 1]) / s]
    q = np.asarray(q)
    return q / np.linalg.norm(q)


def ellipsoid_frame(
    center: np.ndarray, matrix: np.ndarray, axes: tuple[int, ...]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centre (3,), half sizes (3,) and rotation quaternion (x, y, z, w) of the
    ellipsoid ``{(x - c)^T E (x - c) <= 1}`` drawn in ``axes``: the shadow (projection)
    of the ellipsoid when n > 3; a flat ellipse in z = 0 for n = 2."""
    c = np.asarray(center, dtype=float)
    E = np.asarray(matrix, dtype=float)
    idx = list(axes)
    if E.shape[0] > len(idx):
        # the projection of an ellipsoid with shape P = E^-1 has shape P[S, S]
        P = np.linalg.inv(E)
        E = np.linalg.inv(P[np.ix_(idx, idx)])
    else:
        E = E[np.ix_(idx, idx)]
    E = (E + E.T) / 2
    lam, V = np.linalg.eigh(E)
    half = 1.0 / np.sqrt(np.maximum(lam, 1e-300))
    R = np.eye(3)
    R[: len(idx), : len(idx)] = V
    if np.linalg.det(R) < 0:
        R[:, 0] = -R[:, 0]
    h3 = np.zeros(3)
    h3[: len(idx)] = half
    if len(idx) == 2:
        h3[2] = 1e-3 * float(half.max())
    c3 = np.zeros(3)
    c3[: len(idx)] = c[idx]
    return c3, h3, _quaternion(R)


def palette(k: int, alpha: int = 255) -> np.ndarray:
    """``k`` well-separated RGBA colours (uint8), the same for the same index."""
    out = np.empty((k, 4), dtype=np.uint8)
    for i in range(k):
        hue = (i * 0.618033988749895) % 1.0
        r, g, b = colorsys.hsv_to_rgb(hue, 0.75, 0.95)
        out[i] = (int(255 * r), int(255 * g), int(255 * b), alpha)
    return out
