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

Options (the paper's VCC runs one iteration; its IOS baseline several, with the
regions as obstacles):

- ``iterations`` (default 2, issue 17: fewer regions on the Village, docs/planning.md):
  full IRIS. After the hyperplanes, the maximum-volume
  ellipsoid inscribed in the polytope (MVIE: ``max log det C`` s.t.
  ``||C a_i|| + a_i . d <= b_i``, CVXPY with Clarabel) becomes the next metric and
  centre, and the hyperplanes are found again, until ``iterations`` rounds are done or
  the inscribed ellipsoid's volume grows by less than ``termination_threshold``. The
  previous inscribed ellipsoid always lies in the next polytope, so its volume never
  shrinks; an iterate that would lose the seed is not taken.
- ``regions_as_obstacles`` (default false): the regions found so far (and those found
  earlier in the same call) are added as convex obstacles (their vertices by scipy's
  ``HalfspaceIntersection``), so new regions' interiors are disjoint from theirs. A seed
  inside one of them gets no region (warned).

Containment (``containment = true``, issue 17): the region keeps the clique's points,
and so their convex hull. An obstacle whose closest-point hyperplane would cut a clique
point gets instead the hyperplane farthest from ``c`` (in the ellipsoid's metric) that
has the obstacle on its far side and the clique's points on the near side: in y-space
``min |w|`` s.t. ``w . v >= 1`` for the obstacle's vertices and ``w . p <= 1`` for the
clique's points, a least-distance program (the plane ``w . y = 1`` is at distance
``1 / |w|``; without the clique's rows its optimum is the closest-point plane, so this
generalises it). With convex obstacles it is exact: such a plane exists whenever the
clique's hull misses the obstacle. When it does not (a clique's pairwise-free segments
can enclose a small obstacle), the closest-point plane is kept and the inflator warns
how many clique points the region lost. Every IRIS iteration keeps the points, so the
hull stays in every iterate: the hull is the starting set.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.spatial import HalfspaceIntersection

from vcc_pipeline.capabilities import ConvexObstacles
from vcc_pipeline.errors import StageError
from vcc_pipeline.geometry import Ellipsoid, Region
from vcc_pipeline.params import param
from vcc_pipeline.polytope import chebyshev_center, least_distance

from .scene import Obstacle, PolytopeScene

__all__ = ["IrisParams", "IrisInflator", "inflate_region", "iris", "mvie", "region_obstacle"]


@dataclass(frozen=True)
class IrisParams:
    """Parameters of the ``iris`` inflator (the ``[inflator]`` table). Obstacle padding
    is the ``[visibility]`` checker's ``padding``; ``padded_obstacles`` says whether
    regions keep clear of it."""

    order: Literal["distance", "vertex"] = param(
        "distance",
        "order in which obstacles get a hyperplane: 'distance' = by exact distance in "
        "the ellipsoid's metric (larger regions); 'vertex' = by nearest vertex "
        "(iris-distro's order)",
    )
    iterations: int = param(
        2,
        "IRIS iterations (hyperplanes, then the polytope's maximum-volume inscribed "
        "ellipsoid as the next metric); 2 gives fewer regions on the Village "
        "(docs/planning.md); the paper's VCC: 1, its IOS baseline: about 5",
        ge=1,
    )
    termination_threshold: float = param(
        0.02,
        "iterations > 1: stop when the inscribed ellipsoid's volume grows by less than this fraction",
        ge=0,
    )
    regions_as_obstacles: bool = param(
        False,
        "treat the regions found so far as obstacles (new regions' interiors are "
        "disjoint from theirs; the IOS baseline)",
    )
    containment: bool = param(
        False,
        "keep each clique's points (and so their convex hull) inside its region: a "
        "hyperplane that would cut one is replaced by the separating hyperplane farthest "
        "from the centre that keeps them (exact for convex obstacles)",
    )
    padded_obstacles: bool = param(
        True,
        "grow regions around the obstacles padded by visibility.padding (safe for a "
        "robot of that radius); false: around the scene's own obstacles, the padding "
        "then only shapes sampling, visibility and coverage (the VCC authors' Village "
        "setting; the regions are then safe only for a point)",
    )


class IrisInflator:
    """Inflator backend ``iris``: one convex region per ellipsoid.

    Requires a checker with the ``ConvexObstacles`` capability
    (:mod:`vcc_pipeline.capabilities`); by default uses its padded obstacles, so regions
    keep the checker's padding away from the obstacles.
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
        out: list[Region] = []
        if not ellipsoids:
            return out
        p = self.params
        scene = ctx.memo(
            ("iris-obstacles", p.padded_obstacles), lambda: obstacle_scene(checker, p.padded_obstacles)
        )
        extra: list[Obstacle] = []
        if p.regions_as_obstacles:
            for r in regions:
                ob = self._region_obstacle(ctx, r, scene)
                if ob is not None:
                    extra.append(ob)
        lost: list[int] = []  # containment: clique points each region could not keep
        centers = np.array([np.asarray(e.center, dtype=float) for e in ellipsoids])
        free = checker.check_points(centers)
        for k, (ell, ok) in enumerate(zip(ellipsoids, free)):
            c = centers[k]
            if not ok:
                ctx.warn(
                    "inflator",
                    f"ellipsoid {k}: centre {np.round(c, 6).tolist()} "
                    "is in collision (or outside the domain); no region grown",
                )
                continue
            work = scene
            if extra:
                inside = [o for o in extra if np.all(o.A @ c <= o.b + 1e-9 * scene.scale)]
                if inside:
                    ctx.warn(
                        "inflator",
                        f"ellipsoid {k}: centre {np.round(c, 6).tolist()} "
                        "lies in a region found before (regions_as_obstacles); no "
                        "region grown",
                    )
                    continue
                work = _with_obstacles(scene, extra)
            keep = _clique_points(ell, points) if p.containment else None
            A, b = iris(
                work,
                c,
                ell.matrix,
                order=p.order,
                iterations=p.iterations,
                termination_threshold=p.termination_threshold,
                inside=keep,
            )
            if keep is not None:
                lost.append(_lost_points(A, b, keep, scene.scale))
            if not np.all(A @ c <= b):
                raise StageError(
                    "inflator", "iris", f"ellipsoid {k}: the region misses its seed {c.tolist()}"
                )
            region = Region(A, b, seed=c.copy(), iteration=ctx.iteration)
            out.append(region)
            if p.regions_as_obstacles:
                ob = self._region_obstacle(ctx, region, scene)
                if ob is not None:
                    extra.append(ob)
        if any(lost):
            ctx.warn(
                "inflator",
                f"containment: {sum(x > 0 for x in lost)} of {len(lost)} regions lost "
                f"{sum(lost)} clique points in all: those cliques' convex hulls meet an obstacle",
            )
        return out

    @staticmethod
    def _region_obstacle(ctx, region: Region, scene: PolytopeScene) -> Obstacle | None:
        """The region as an obstacle, once per run (regions never change)."""
        key = ("iris-region-obstacle", region.A.tobytes(), region.b.tobytes())
        return ctx.memo(key, lambda: region_obstacle(region.A, region.b, scene.lower, scene.upper))


def _clique_points(ell: Ellipsoid, points: np.ndarray) -> np.ndarray | None:
    """The points of the ellipsoid's clique (None when it names none)."""
    idx = np.asarray(ell.clique, dtype=int)
    if idx.size == 0 or points is None or len(points) == 0:
        return None
    return np.asarray(points, dtype=float)[idx]


def _lost_points(A, b, inside: np.ndarray, scale: float) -> int:
    """How many of the points ``inside`` lie outside ``{A x <= b}``."""
    return int(np.count_nonzero(np.any(inside @ A.T > b[None, :] + 1e-9 * scale, axis=1)))


def obstacle_scene(checker, padded: bool) -> PolytopeScene:
    """The obstacles of a ``ConvexObstacles`` checker as a :class:`PolytopeScene`
    (the stacked arrays IRIS works on)."""
    if not isinstance(checker, ConvexObstacles):
        raise StageError(
            "inflator",
            "iris",
            f"needs a checker with convex obstacles (the ConvexObstacles capability), got "
            f"{type(checker).__name__}; for other scenes use iris-np, iris-zo or oracle-zo",
        )
    obstacles = [
        o
        if isinstance(o, Obstacle)
        else Obstacle(
            np.asarray(o.A, dtype=float),
            np.asarray(o.b, dtype=float),
            np.asarray(o.vertices, dtype=float),
            getattr(o, "name", f"obstacle {i}"),
            "polytope",
            i,
        )
        for i, o in enumerate(checker.convex_obstacles(padded))
    ]
    return PolytopeScene(
        lower=np.asarray(checker.lower, dtype=float),
        upper=np.asarray(checker.upper, dtype=float),
        obstacles=obstacles,
    )


def inflate_region(
    scene: PolytopeScene,
    center: np.ndarray,
    matrix: np.ndarray,
    order: str = "distance",
    inside: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """One IRIS iteration: the H-polytope (A, b) around ``center`` (which must be
    outside every obstacle of ``scene``), grown in the metric of ``matrix``; ``order``
    is ``"distance"`` or ``"vertex"`` (see the module docstring). ``inside`` (P, n):
    points the region must keep where a separating plane allows (containment).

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
    keep = None if inside is None or len(inside) == 0 else np.asarray(inside, dtype=float)

    def add_hyperplane(o: int, y: np.ndarray | None) -> None:
        sl = slice(fstart[o], fstart[o + 1])
        verts = VT[:, vstart[o] : scene.vertex_start[o + 1]]
        a = L @ y if y is not None else None
        ok = a is not None and np.all(np.isfinite(a)) and np.linalg.norm(a) > 0
        if ok:
            a = a / np.linalg.norm(a)
            off = float(_project(verts, a).min())
            if keep is not None and np.any(keep @ a > off + 1e-9 * scene.scale):
                a, off = _containing_plane(L, c, verts, keep, a, off, 1e-9 * scene.scale)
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
                add_hyperplane(int(o), least_distance(G[sl], h[sl]))
    else:
        _nearest_first(G, h, fstart, excluded, add_hyperplane)
    A = np.vstack([np.array(rows), dom_A])
    b = np.concatenate([np.array(offsets), dom_b])
    return A, b


def _containing_plane(L, c, verts, keep, a0, off0, tol) -> tuple[np.ndarray, float]:
    """The plane farthest from ``c`` in the metric ``L L^T`` with the obstacle's vertices
    ``verts`` (n, V) on its far side and the points ``keep`` (P, n) on its near side
    (least distance: ``min |w|`` s.t. ``w . v_y >= 1``, ``w . p_y <= 1`` with
    ``y = L^T (x - c)``), as a unit normal and the offset touching the obstacle; the
    closest-point plane ``(a0, off0)`` when no plane separates them."""
    vy = _rows_times(verts - c[:, None], L)  # (n, V)
    py = (keep - c) @ L  # (P, n): rows L^T (p - c)
    G = np.vstack([-vy.T, py])
    h = np.concatenate([-np.ones(vy.shape[1]), np.ones(py.shape[0])])
    w = least_distance(G, h)
    if w is None or not np.all(np.isfinite(w)) or not np.linalg.norm(w) > 0:
        return a0, off0
    a = L @ w
    a = a / np.linalg.norm(a)
    off = float(_project(verts, a).min())
    if np.any(keep @ a > off + tol) or off - float(a @ c) <= tol:
        return a0, off0  # no separating plane (the hull meets the obstacle) or inexact
    return a, off


def _nearest_first(G, h, fstart, excluded, add_hyperplane) -> None:
    """Call ``add_hyperplane(o, y)`` for the obstacles not yet ``excluded``, by exact
    metric distance ``|y|`` (``y`` the obstacle's least-distance point in y-space).

    A heap keyed first by a lower bound on the distance (the largest distance to the
    plane of a facet the centre violates), replaced by the exact distance when an
    obstacle reaches the top; ``add_hyperplane`` updates ``excluded`` in place."""
    gnorm = np.sqrt(np.einsum("ij,ij->i", G, G))
    lb = np.maximum.reduceat(np.maximum(-h, 0.0) / gnorm, fstart[:-1])
    heap = [(float(lb[o]), 0, o) for o in range(excluded.shape[0])]
    heapq.heapify(heap)
    ys: dict[int, np.ndarray | None] = {}
    while heap:
        d, exact, o = heapq.heappop(heap)
        if excluded[o]:
            continue
        if not exact:
            sl = slice(fstart[o], fstart[o + 1])
            y = least_distance(G[sl], h[sl])
            ys[o] = y
            heapq.heappush(heap, (float(np.linalg.norm(y)) if y is not None else d, 1, o))
            continue
        add_hyperplane(o, ys[o])


def iris(
    scene: PolytopeScene,
    center: np.ndarray,
    matrix: np.ndarray,
    *,
    order: str = "distance",
    iterations: int = 1,
    termination_threshold: float = 0.02,
    inside: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """IRIS for ``iterations`` rounds from the ellipsoid (``center``, ``matrix``):
    :func:`inflate_region`, then the polytope's maximum-volume inscribed ellipsoid
    (:func:`mvie`) as the next metric and centre, and so on. Stops early when the
    inscribed ellipsoid's volume grows by less than ``termination_threshold`` (a
    fraction), when the MVIE cannot be computed, or when the next polytope would not
    contain ``center`` (the previous one is kept). ``iterations = 1`` is exactly
    :func:`inflate_region`. ``inside``: points every iterate keeps (containment)."""
    c0 = np.asarray(center, dtype=float)
    A, b = inflate_region(scene, c0, matrix, order, inside)
    prev = -np.inf
    for _ in range(iterations - 1):
        res = mvie(A, b)
        if res is None:
            break
        C, d, logdet = res
        if logdet <= prev + np.log1p(termination_threshold):
            break
        prev = logdet
        if not np.all(A @ d < b):  # the MVIE centre must be inside (and so free)
            break
        E = np.linalg.inv(C @ C.T)
        A2, b2 = inflate_region(scene, d, 0.5 * (E + E.T), order, inside)
        if not np.all(A2 @ c0 <= b2):
            break
        A, b = A2, b2
    return A, b


def mvie(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, float] | None:
    """Maximum-volume ellipsoid ``{C u + d : |u| <= 1}`` inside ``{x : A x <= b}``
    (bounded, with interior): ``max log det C`` s.t. ``||C a_i|| + a_i . d <= b_i``,
    solved by CVXPY with Clarabel. Returns ``(C, d, log det C)`` or ``None`` when the
    solver fails."""
    import cvxpy as cp

    A = np.asarray(A, dtype=float)
    b = np.asarray(b, dtype=float)
    norms = np.linalg.norm(A, axis=1)
    keep = norms > 0
    A, b = A[keep] / norms[keep, None], b[keep] / norms[keep]
    n = A.shape[1]
    # Centre and scale the problem for the solver: x = s * z + x0.
    ball = chebyshev_center(A, b, unit_rows=True)
    if ball is None or ball[1] <= 0:
        return None
    x0 = ball[0]
    bz = b - A @ x0
    s = float(max(np.max(np.abs(bz)), 1e-12))
    bz = bz / s
    C = cp.Variable((n, n), PSD=True)
    d = cp.Variable(n)
    cons = [cp.norm(A @ C, 2, axis=1) + A @ d <= bz]
    prob = cp.Problem(cp.Maximize(cp.log_det(C)), cons)
    try:
        prob.solve(solver=cp.CLARABEL)
    except Exception:  # solver failure: the caller keeps its polytope
        return None
    if C.value is None or prob.status not in ("optimal", "optimal_inaccurate"):
        return None
    Cv = 0.5 * (C.value + C.value.T) * s
    dv = d.value * s + x0
    sign, logdet = np.linalg.slogdet(Cv)
    if sign <= 0 or not np.all(np.isfinite(Cv)):
        return None
    # Shrink slightly so the ellipsoid is inside despite solver tolerances.
    slack = np.linalg.norm(A @ Cv, axis=1) + A @ dv - b
    if slack.max() > 0:
        room = b - A @ dv
        if np.any(room <= 0):
            return None
        Cv = Cv * float(np.min(room / np.maximum(np.linalg.norm(A @ Cv, axis=1), 1e-300)))
        logdet = float(np.linalg.slogdet(Cv)[1])
    return Cv, dv, float(logdet)


def region_obstacle(A, b, lower, upper) -> Obstacle | None:
    """The H-polytope ``{A x <= b}`` clipped to the box ``[lower, upper]`` as an
    :class:`Obstacle` (unit rows, vertices by ``HalfspaceIntersection``); ``None`` when
    it has no interior."""
    A = np.asarray(A, dtype=float)
    b = np.asarray(b, dtype=float)
    n = A.shape[1]
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    norms = np.linalg.norm(A, axis=1)
    keep = norms > 0
    A = np.vstack([A[keep] / norms[keep, None], np.eye(n), -np.eye(n)])
    b = np.concatenate([b[keep] / norms[keep], upper, -lower])
    ball = chebyshev_center(A, b, unit_rows=True)
    if ball is None or ball[1] <= 0:
        return None
    try:
        hs = HalfspaceIntersection(np.hstack([A, -b[:, None]]), ball[0])
    except Exception:
        return None
    verts = np.unique(np.round(hs.intersections, 12), axis=0)
    return Obstacle(A, b, verts, "region", "polytope", -1)


def _with_obstacles(scene: PolytopeScene, extra: list[Obstacle]) -> PolytopeScene:
    return PolytopeScene(
        lower=scene.lower,
        upper=scene.upper,
        obstacles=list(scene.obstacles) + list(extra),
        file=scene.file,
        padding=scene.padding,
    )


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
