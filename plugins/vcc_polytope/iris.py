"""The ``iris`` inflator: one IRIS iteration for convex obstacles (Deits & Tedrake 2015).

For an ellipsoid ``{x : (x - c)^T E (x - c) <= 1}`` with a collision-free centre ``c``,
work in the ellipsoid's metric ``y = L^T (x - c)`` (``E = L L^T``), where the ellipsoid is
the unit ball. Obstacles are processed nearest first. An obstacle that already lies on
the far side of one of the hyperplanes found so far is skipped; for any other, its point
``x*`` nearest to ``c`` in the metric is found exactly (a least-distance program solved
by NNLS, Lawson & Hanson ch. 23), and the tangent hyperplane of the grown ellipsoid
there, normal ``E (x* - c)``, is added, with its offset set to the smallest
``normal . v`` over the obstacle's vertices, so the whole obstacle is on the far side
even where ``x*`` is slightly inexact. The region is these hyperplanes intersected with
the domain box; it contains ``c``.

"Nearest" is a parameter (``order``):

- ``"distance"`` (default): by the exact metric distance to the obstacle, the order in
  which the grown ellipsoid meets the obstacles. Computed lazily: a heap keyed first by
  a lower bound (the largest metric distance from ``c`` to the plane of a facet that
  ``c`` violates), replaced by the exact distance when an obstacle reaches the top, so
  closest points are solved only for obstacles not excluded by then.
- ``"vertex"``: by the obstacle's nearest vertex (iris-distro's order). Cheaper to
  sort, but an obstacle with a near face and far vertices (a tall building next to the
  seed) comes late, and nearer-by-vertex obstacles it would have excluded each add a
  hyperplane. On the Village, ``"distance"`` gives regions about 8% larger on average
  (larger for 40% of seeds, smaller for 3%) at about the same cost.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.optimize import nnls

from vcc_pipeline.errors import StageError
from vcc_pipeline.geometry import Ellipsoid, Region
from vcc_pipeline.params import param

from .checker import PolytopeChecker
from .scene import PolytopeScene

__all__ = ["IrisParams", "IrisInflator", "inflate_region"]


@dataclass(frozen=True)
class IrisParams:
    """Parameters of the ``iris`` inflator (the ``[inflator]`` table). Obstacle padding
    is the ``[visibility]`` checker's ``padding``."""

    order: Literal["distance", "vertex"] = param(
        "distance",
        "order in which obstacles get a hyperplane: 'distance' = by exact distance in "
        "the ellipsoid's metric (larger regions); 'vertex' = by nearest vertex "
        "(iris-distro's order)",
    )


class IrisInflator:
    """Inflator backend ``iris``: one convex region per ellipsoid.

    Requires the run's checker to be a :class:`~vcc_polytope.checker.PolytopeChecker`;
    uses its padded obstacles, so regions keep ``padding`` away from the obstacles.
    """

    def __init__(self, params: IrisParams | None = None) -> None:
        self.params = params if params is not None else IrisParams()

    def inflate(
        self,
        ctx,
        ellipsoids: list[Ellipsoid],
        points: np.ndarray,
        regions: list[Region],
    ) -> list[Region]:
        checker = ctx.checker
        if not isinstance(checker, PolytopeChecker):
            raise StageError(
                "inflator", "iris",
                f"needs the exact polytope checker (visibility backend 'polytope'), "
                f"got {type(checker).__name__}; for other scenes use iris-np or iris-zo",
            )
        out: list[Region] = []
        if not ellipsoids:
            return out
        centers = np.array([np.asarray(e.center, dtype=float) for e in ellipsoids])
        free = checker.check_points(centers)
        for k, (ell, ok) in enumerate(zip(ellipsoids, free)):
            c = centers[k]
            if not ok:
                ctx.warn("inflator", f"ellipsoid {k}: centre {np.round(c, 6).tolist()} "
                         "is in collision (or outside the domain); no region grown")
                continue
            A, b = inflate_region(checker.padded_scene, c, ell.matrix, self.params.order)
            if not np.all(A @ c <= b):
                raise StageError("inflator", "iris",
                                 f"ellipsoid {k}: the region misses its seed {c.tolist()}")
            out.append(Region(A, b, seed=c.copy(), iteration=ctx.iteration))
        return out


def inflate_region(
    scene: PolytopeScene,
    center: np.ndarray,
    matrix: np.ndarray,
    order: str = "distance",
) -> tuple[np.ndarray, np.ndarray]:
    """One IRIS iteration: the H-polytope (A, b) around ``center`` (which must be
    outside every obstacle of ``scene``), grown in the metric of ``matrix``; ``order``
    is ``"distance"`` or ``"vertex"`` (see the module docstring).

    Rows of ``A`` have unit length; the last 2n rows are the domain box.
    """
    if order not in ("distance", "vertex"):
        raise ValueError(f"order must be 'distance' or 'vertex', got {order!r}")
    c = np.asarray(center, dtype=float)
    n = c.shape[0]
    L = _factor(np.asarray(matrix, dtype=float))
    dom_A = np.vstack([np.eye(n), -np.eye(n)])
    dom_b = np.concatenate([scene.upper, -scene.lower])
    nobs = scene.num_obstacles
    if nobs == 0:
        return dom_A, dom_b
    VT = scene.vertices_t
    vstart = scene.vertex_start[:-1]
    fstart = scene.facet_start
    FA, Fb = scene.facet_A, scene.facet_b
    # Facets in y-space: A x <= b  <=>  (A L^-T) y <= b - A c.
    # (Products are written out over the n coordinates: with a multi-threaded BLAS,
    # thousands of tiny matrix-vector calls cost several times more than the work.)
    Linv = np.linalg.inv(L)  # (scipy solve_triangular: ms per call with threaded BLAS)
    G = _rows_times(FA.T, Linv.T).T  # A L^{-T} = (L^{-1} A^T)^T, (F, n)
    h = Fb - _project(FA.T, c)
    margin = 1e-12 * scene.scale
    excluded = np.zeros(nobs, dtype=bool)
    rows: list[np.ndarray] = []
    offsets: list[float] = []

    def add_hyperplane(o: int, y: np.ndarray | None) -> None:
        sl = slice(fstart[o], fstart[o + 1])
        a = L @ y if y is not None else None
        ok = a is not None and np.all(np.isfinite(a)) and np.linalg.norm(a) > 0
        if ok:
            a = a / np.linalg.norm(a)
            off = float(_project(VT[:, vstart[o] : scene.vertex_start[o + 1]], a).min())
            ok = off - float(a @ c) > margin
        if not ok:
            # Fallback (never needed in exact arithmetic): the obstacle facet that
            # separates the centre most; the obstacle lies on its far side.
            f = int(np.argmax(_project(FA[sl].T, c) - Fb[sl]))
            a = -FA[sl][f]
            off = -float(Fb[sl][f])
        rows.append(a)
        offsets.append(off)
        proj = np.minimum.reduceat(_project(VT, a), vstart)
        np.logical_or(excluded, proj >= off, out=excluded)
        excluded[o] = True

    if order == "vertex":
        # Nearest vertex of each obstacle in the ellipsoid's metric: |L^T (v - c)|^2.
        Y = _rows_times(VT - c[:, None], L)  # (n, V): L^T (v - c)
        near = np.minimum.reduceat(np.einsum("ij,ij->j", Y, Y), vstart)
        for o in np.argsort(near, kind="stable"):
            if not excluded[o]:
                sl = slice(fstart[o], fstart[o + 1])
                add_hyperplane(int(o), _least_distance(G[sl], h[sl]))
    else:
        gnorm = np.sqrt(np.einsum("ij,ij->i", G, G))
        lb = np.maximum.reduceat(np.maximum(-h, 0.0) / gnorm, fstart[:-1])
        heap = [(float(lb[o]), 0, o) for o in range(nobs)]
        heapq.heapify(heap)
        ys: dict[int, np.ndarray | None] = {}
        while heap:
            d, exact, o = heapq.heappop(heap)
            if excluded[o]:
                continue
            if not exact:
                sl = slice(fstart[o], fstart[o + 1])
                y = _least_distance(G[sl], h[sl])
                ys[o] = y
                heapq.heappush(heap, (float(np.linalg.norm(y)) if y is not None else d, 1, o))
                continue
            add_hyperplane(o, ys[o])
    A = np.vstack([np.array(rows), dom_A])
    b = np.concatenate([np.array(offsets), dom_b])
    return A, b


def _project(XT: np.ndarray, a: np.ndarray) -> np.ndarray:
    """``XT.T @ a`` for XT of shape (n, N), without BLAS."""
    out = XT[0] * a[0]
    for k in range(1, XT.shape[0]):
        out += XT[k] * a[k]
    return out


def _rows_times(XT: np.ndarray, M: np.ndarray) -> np.ndarray:
    """``M.T @ XT`` (n, N) for XT of shape (n, N) and a small (n, n) M, without BLAS."""
    return np.stack([_project(XT, M[:, j]) for j in range(M.shape[1])])


def _factor(E: np.ndarray) -> np.ndarray:
    """Lower-triangular L with L L^T = E (E symmetric positive definite); an
    ill-conditioned or slightly indefinite E is regularised."""
    E = 0.5 * (E + E.T)
    try:
        return np.linalg.cholesky(E)
    except np.linalg.LinAlgError:
        w, U = np.linalg.eigh(E)
        top = max(float(w.max()), 1e-300)
        w = np.maximum(w, top * 1e-12)
        return np.linalg.cholesky((U * w) @ U.T)


def _least_distance(G: np.ndarray, h: np.ndarray) -> np.ndarray | None:
    """argmin ||y|| subject to G y <= h, by NNLS (Lawson & Hanson's LDP).

    LDP: min ||y|| s.t. P y >= q with P = -G, q = -h. Solve the NNLS
    min_{u >= 0} ||[P^T; q^T] u - e_{n+1}||; with residual r, y = -r[:n] / r[n].
    A zero residual means the set is empty (returns None).
    """
    n = G.shape[1]
    M = np.vstack([-G.T, -h[None, :]])
    f = np.zeros(n + 1)
    f[n] = 1.0
    try:
        u, _ = nnls(M, f)
    except RuntimeError:
        return None
    r = M @ u - f
    if not abs(r[n]) > 1e-14:
        return None
    return -r[:n] / r[n]
