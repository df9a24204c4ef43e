"""Region repair: cut off what an inflated region still holds in collision.

Sampled inflators (IrisNp's random restarts, IrisZo's and ``oracle-zo``'s particles)
stop on a statistical test, so their regions may keep small colliding pieces. The
repair, for a region ``{A x <= b}`` with centre ``c`` and the clique's ellipsoid
metric ``E``:

1. draw ``samples`` about-uniform points in the region (hit-and-run chains from ``c``,
   :func:`vcc_pipeline.polytope.uniform_samples`) and check them with ``check_points``;
2. cut off the colliding ones (:func:`cut_off`): bisect each towards ``c`` to a point
   ``x*`` next to the collision boundary, then, nearest first in the metric ``E``, cut
   with the cheaper of two planes, the one that cuts off fewer of the check's free
   samples (a tie: the first): the plane through ``x*`` tangent to the ellipsoid's
   level set there, ``a = E (x* - c)``, moved ``margin`` towards ``c`` (as Drake's
   ``remove_all_collisions_possible``), or the region's own facet nearest to the
   colliding point moved inward through ``x*`` and ``margin`` further (sampled
   collisions left by sampled inflators lie mostly just inside a facet, where the
   obstacle bulges through it, so moving that facet removes a thin slab and with it
   the other places where the same obstacle pokes through); with ``keep`` points (a
   clique the region must contain), a plane that would cut one off is replaced by the
   plane through ``x*`` separating it from them and ``c`` with the largest margin (one
   LP), a facet is not moved past one, and a point no plane separates is left;
3. repeat on fresh samples, at most ``rounds`` times, until a check finds nothing.

The last check decides: ``final_collisions = 0`` means no sampled collision was left.
:func:`repair_polytope` is the whole loop on arrays (``oracle-zo`` uses it inside);
:func:`repair_regions` is the runner's step after the inflator (``[pipeline]
region_repair_samples``, ``region_repair_rounds``, ``region_repair_margin``), with the
exact checker of the run (:meth:`RunContext.exact_checker`).
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from .capabilities import RobotScene
from .errors import InputError
from .geometry import Ellipsoid, Region
from .polytope import chebyshev_center, uniform_samples

if TYPE_CHECKING:
    from .context import RunContext

__all__ = [
    "DEFAULT_REPAIR_SAMPLES",
    "REPAIR_STREAM",
    "REPAIR_CHAINS",
    "separating_plane",
    "tangent_plane",
    "cut_off",
    "moved_facet",
    "repair_polytope",
    "strictly_inside",
    "relax_to_contain",
    "repair_samples",
    "repair_regions",
    "repair_summary",
]

CheckPoints = Callable[[np.ndarray], np.ndarray]

#: ``region_repair_samples`` when the key is not set, on a robot scene (0 elsewhere).
DEFAULT_REPAIR_SAMPLES = 2000
#: ``ctx.rng("inflator", REPAIR_STREAM, ...)``: the repair's streams, apart from the
#: inflator's own ``ctx.rng("inflator", clique)``.
REPAIR_STREAM = 0x5E9A1
#: hit-and-run chains per round of :func:`repair_regions`
REPAIR_CHAINS = 100


# -- planes -----------------------------------------------------------------------------
def separating_plane(x: np.ndarray, keep: np.ndarray, center: np.ndarray) -> tuple[np.ndarray, float] | None:
    """A plane ``a . y <= b`` through ``x`` with every point of ``keep`` and ``center``
    inside, at the largest margin (LP on ``a`` in [-1, 1]^n); None when there is none."""
    from scipy.optimize import linprog

    n = x.shape[0]
    # variables: a (n), s (margin). maximise s: a.(x - p) >= s for p in keep and center.
    D = np.vstack([keep, center[None, :]]) - x[None, :]  # rows p - x: need a.(p - x) <= -s
    A_ub = np.hstack([D, np.ones((D.shape[0], 1))])
    res = linprog(
        np.r_[np.zeros(n), -1.0],
        A_ub=A_ub,
        b_ub=np.zeros(D.shape[0]),
        bounds=[(-1, 1)] * n + [(None, 1)],
        method="highs",
    )
    if res.status != 0 or res.x[-1] <= 1e-9:
        return None
    a = res.x[:n]
    norm = float(np.linalg.norm(a))
    return a / norm, float(a @ x) / norm


def tangent_plane(
    xs: np.ndarray, center: np.ndarray, E: np.ndarray, keep: np.ndarray | None, margin: float
) -> tuple[np.ndarray, float] | None:
    """The plane ``a . x <= bb`` through ``xs`` tangent to the level set of ``E`` about
    ``center`` (or, when that cuts a ``keep`` point off, :func:`separating_plane`),
    moved ``margin`` towards ``center`` as far as ``keep`` and ``center`` stay inside;
    None when there is none."""
    a = E @ (xs - center)
    norm = np.linalg.norm(a)
    if norm <= 0:
        return None
    a = a / norm
    bb = float(a @ xs)
    floor = -np.inf
    if keep is not None:
        kept = keep @ a
        if np.any(kept > bb + 1e-12):
            plane = separating_plane(xs, keep, center)
            if plane is None:
                return None
            a, bb = plane
            kept = keep @ a
        floor = min(float(kept.max(initial=-np.inf)), bb)
    shifted = max(bb - margin, floor)
    return a, (shifted if a @ center < shifted else bb)


def cut_off(
    check_points: CheckPoints,
    A: np.ndarray,
    b: np.ndarray,
    center: np.ndarray,
    E: np.ndarray,
    bad: np.ndarray,
    keep: np.ndarray | None = None,
    *,
    free: np.ndarray | None = None,
    bisection_steps: int = 10,
    margin: float = 0.0,
    limit: int = -1,
) -> tuple[np.ndarray, np.ndarray]:
    """``{A x <= b}`` with planes that cut off the colliding points ``bad``: bisection
    of each towards ``center`` (free) to a point ``x*`` next to the collision boundary,
    then, nearest first in the metric ``E``, :func:`tangent_plane` at ``x*``; with
    ``free`` (free points of the region), instead the cheaper of that plane and
    :func:`moved_facet`, the one that cuts off fewer of ``free`` (a tie: the tangent
    plane). A point already cut off by an earlier plane gets none; at most ``limit``
    planes added or moved (-1: all)."""
    if bad.shape[0] == 0:
        return A, b
    c = center
    # Bisection towards the centre: lo is free (t = 0 is c), hi collides (t = 1).
    lo = np.zeros(bad.shape[0])
    hi = np.ones(bad.shape[0])
    d = bad - c
    for _ in range(bisection_steps):
        mid = 0.5 * (lo + hi)
        ok = check_points(c + mid[:, None] * d)
        lo = np.where(ok, mid, lo)
        hi = np.where(ok, hi, mid)
    boundary = c + hi[:, None] * d
    dist = np.einsum("ij,jk,ik->i", boundary - c, E, boundary - c)
    order = np.argsort(dist, kind="stable")
    alive = np.ones(boundary.shape[0], dtype=bool)
    A, b = np.array(A, dtype=float), np.array(b, dtype=float)
    new_A: list[np.ndarray] = []
    new_b: list[float] = []
    cuts = 0
    for j in order:
        if not alive[j]:
            continue
        if limit >= 0 and cuts >= limit:
            break
        plane = tangent_plane(boundary[j], c, E, keep, margin)
        facet = None
        if free is not None:
            facet = moved_facet(A, b, boundary[j], bad[j], c, keep, margin)
            if facet is not None and plane is not None and _lost(free, *facet[1:]) >= _lost(free, *plane):
                facet = None  # the tangent plane costs no more
        if facet is not None:
            i, a, bb = facet
            b[i] = bb
        elif plane is not None:
            a, bb = plane
            new_A.append(a)
            new_b.append(bb)
        else:
            alive[j] = False
            continue
        cuts += 1
        alive &= boundary @ a < bb
        if free is not None:
            free = free[free @ a <= bb]
    if not new_A:
        return A, b
    return np.vstack([A, np.array(new_A)]), np.r_[b, np.array(new_b)]


def moved_facet(
    A: np.ndarray,
    b: np.ndarray,
    xs: np.ndarray,
    x: np.ndarray,
    center: np.ndarray,
    keep: np.ndarray | None,
    margin: float,
) -> tuple[int, np.ndarray, float] | None:
    """``(i, A[i], b_i)``: the facet of ``{A y <= b}`` nearest to the colliding point
    ``x`` among those it moves towards from ``center``, moved inward to pass through
    ``xs`` (on the segment from ``center`` to ``x``) and ``margin`` (a distance) further
    as far as ``center`` and ``keep`` stay inside; None when no facet can cut ``xs``
    off that way."""
    norms = np.linalg.norm(A, axis=1)
    ahead = (A @ (x - center) > 0) & (norms > 0)
    if not ahead.any():
        return None
    slack = np.where(ahead, (b - A @ x) / np.where(norms > 0, norms, 1.0), np.inf)
    i = int(np.argmin(slack))
    a = A[i]
    through = float(a @ xs)
    shifted = through - margin * float(norms[i])
    if keep is not None and len(keep):
        shifted = max(shifted, float((keep @ a).max()))
    bb = shifted if a @ center < shifted else through
    if not (a @ center < bb <= through):
        return None
    return i, a, bb


def _lost(points: np.ndarray, a: np.ndarray, bb: float) -> int:
    """How many of ``points`` the plane ``a . y <= bb`` cuts off."""
    return int(np.count_nonzero(points @ a > bb))


def strictly_inside(A: np.ndarray, b: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Mask of the points of ``x`` in the interior of ``{A y <= b}``."""
    if x.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    return np.all(x @ A.T < b - 1e-12, axis=1)


# -- the loop on one polytope -----------------------------------------------------------
def repair_polytope(
    check_points: CheckPoints,
    A: np.ndarray,
    b: np.ndarray,
    center: np.ndarray,
    E: np.ndarray,
    rng: np.random.Generator,
    *,
    samples: int,
    rounds: int,
    keep: np.ndarray | None = None,
    chains: int = REPAIR_CHAINS,
    burn: int | None = None,
    bisection_steps: int = 10,
    margin: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """Check ``{A x <= b}`` on ``samples`` fresh points and cut off what collides
    (:func:`cut_off`), up to ``rounds`` times, until a check finds no collision.

    ``center`` must be free and strictly inside; the chains (``chains`` of them, burn-in
    ``burn``, default ``20 n``) start there. Returns ``(A, b, info)``: ``info`` has
    ``samples`` (per check), ``checks`` (the collisions each check found), ``repairs``
    (cuts made), ``planes`` (rows added), ``moved`` (rows of ``A`` whose facet moved
    inward), ``final_collisions`` (the last check's) and ``unseparated`` (colliding
    points no plane could cut off: ``keep``)."""
    info: dict[str, Any] = {"samples": samples, "checks": [], "repairs": 0, "planes": 0, "moved": 0}
    info["final_collisions"], info["unseparated"] = 0, 0
    if samples == 0:
        return A, b, info
    rows, b0 = A.shape[0], np.array(b, dtype=float)
    for r in range(rounds + 1):
        x = uniform_samples(A, b, samples, rng, start=center, chains=chains, burn=burn)
        ok = np.asarray(check_points(x), dtype=bool)
        bad = x[~ok]
        info["checks"].append(int(bad.shape[0]))
        info["final_collisions"] = int(bad.shape[0])
        if bad.shape[0] == 0 or r == rounds:
            break
        info["repairs"] = r + 1
        A, b = cut_off(
            check_points,
            A,
            b,
            center,
            E,
            bad,
            keep,
            free=x[ok],
            bisection_steps=bisection_steps,
            margin=margin,
        )
        info["unseparated"] = int(strictly_inside(A, b, bad).sum())
    info["planes"] = int(A.shape[0] - rows)
    info["moved"] = int(np.count_nonzero(b[:rows] < b0))
    return A, b, info


def relax_to_contain(A: np.ndarray, b: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, int]:
    """``b`` raised, plane by plane, just enough that ``{A x <= b}`` contains every row of
    ``points``; and how many planes moved. (The region grows: repair it afterwards.)"""
    if points is None or len(points) == 0:
        return b, 0
    reach = (np.atleast_2d(points) @ A.T).max(axis=0)  # the product Region.contains forms
    moved = reach > b
    return np.where(moved, reach, b), int(moved.sum())


# -- the runner's step ------------------------------------------------------------------
def repair_samples(ctx: RunContext) -> int:
    """``pipeline.region_repair_samples`` as the run uses it: the value set, else
    :data:`DEFAULT_REPAIR_SAMPLES` on a robot scene and 0 (off) elsewhere."""
    value = ctx.config.pipeline.region_repair_samples
    if value is not None:
        return int(value)
    return DEFAULT_REPAIR_SAMPLES if isinstance(ctx.scene, RobotScene) else 0


def _exact(ctx: RunContext):
    """``(name, checker)``: the exact view where the run's checker is conservative, the
    run's checker where there is none or it cannot be built."""
    name, checker = ctx.config.stages["visibility"].backend, ctx.checker
    if ctx.exact_view_name is not None:
        with contextlib.suppress(InputError):
            name, checker = ctx.exact_view_name, ctx.exact_checker()
    return name, checker


def _ellipsoid_of(region: Region, ellipsoids: Sequence[Ellipsoid]) -> Ellipsoid | None:
    """The ellipsoid the region was grown from: the one centred at its seed."""
    if region.seed is None:
        return None
    for e in ellipsoids:
        if np.array_equal(np.asarray(e.center, dtype=float), np.asarray(region.seed, dtype=float)):
            return e
    return None


def _centre(region: Region, check_points: CheckPoints) -> np.ndarray | None:
    """A free point strictly inside the region: its seed, else its Chebyshev centre."""
    for c in (region.seed, None):
        if c is None:
            ball = chebyshev_center(region.A, region.b)
            if ball is None or ball[1] <= 0:
                return None
            c = ball[0]
        c = np.asarray(c, dtype=float)
        if strictly_inside(region.A, region.b, c[None, :])[0] and check_points(c[None, :])[0]:
            return c
    return None


def repair_regions(
    ctx: RunContext,
    regions: list[Region],
    ellipsoids: Sequence[Ellipsoid],
    points: np.ndarray | None,
    *,
    containment: bool,
    first_index: int = 0,
    stream: tuple[int, ...] = (),
) -> tuple[list[Region], dict[str, Any] | None]:
    """The runner's repair of freshly inflated ``regions`` (see the module docstring):
    :func:`repair_polytope` on each with the exact checker, the metric of the ellipsoid
    centred at its seed (identity when none is) and, with ``containment``, that
    ellipsoid's clique points (rows of ``points``) kept. Region ``j`` draws from
    ``ctx.rng("inflator", REPAIR_STREAM, *stream, j)``. A region still colliding after
    the last round is kept with a warning naming it (``first_index + j``, its seed).
    Returns the regions and a report (None when the repair is off)."""
    samples = repair_samples(ctx)
    if samples == 0 or not regions:
        return regions, None
    p = ctx.config.pipeline
    t0 = time.perf_counter()
    name, checker = _exact(ctx)
    out, rows = [], []
    for j, region in enumerate(regions):
        ctx.progress("inflator", j, len(regions), "regions repaired")
        c = _centre(region, checker.check_points)
        if c is None:
            _warn(ctx, first_index + j, region, "no free interior point to sample from; not repaired")
            out.append(region)
            rows.append({"region": first_index + j, "skipped": True})
            continue
        e = _ellipsoid_of(region, ellipsoids)
        E = np.eye(region.dimension) if e is None else 0.5 * (e.matrix + e.matrix.T)
        keep = None
        if containment and e is not None and points is not None and len(e.clique):
            keep = np.asarray(points, dtype=float)[np.asarray(e.clique, dtype=int)]
        A, b, info = repair_polytope(
            checker.check_points,
            region.A,
            region.b,
            c,
            E,
            ctx.rng("inflator", REPAIR_STREAM, *stream, j),
            samples=samples,
            rounds=p.region_repair_rounds,
            keep=keep,
            margin=p.region_repair_margin,
        )
        if info["final_collisions"]:
            _warn(ctx, first_index + j, region, _left(info))
        out.append(Region(A, b, seed=region.seed, iteration=region.iteration))
        rows.append({"region": first_index + j, **info})
    return out, _report(rows, samples, p.region_repair_rounds, name, time.perf_counter() - t0)


def _left(info: dict) -> str:
    m, k = info["samples"], info["final_collisions"]
    text = f"{k} of {m} fresh samples ({k / m:.2%}) still in collision after {info['repairs']} repairs"
    return text + (f" ({info['unseparated']} not separable from the clique)" if info["unseparated"] else "")


def _warn(ctx: RunContext, index: int, region: Region, text: str) -> None:
    seed = "" if region.seed is None else f" (seed {np.round(region.seed, 4).tolist()})"
    ctx.warn("inflator", f"region repair: region {index}{seed}: {text}; region kept")


def _report(rows: list[dict], samples: int, rounds: int, checker: str, seconds: float) -> dict[str, Any]:
    """The iteration record's ``region_repair`` entry."""
    done = [r for r in rows if not r.get("skipped")]
    return {
        "checker": checker,
        "samples_per_check": samples,
        "max_rounds": rounds,
        "regions": len(rows),
        "regions_repaired": sum(1 for r in done if r["repairs"]),
        "regions_left_colliding": sum(1 for r in done if r["final_collisions"]),
        "regions_skipped": len(rows) - len(done),
        "collisions_found": sum(sum(r["checks"]) for r in done),
        "planes_added": sum(r["planes"] for r in done),
        "planes_moved": sum(r["moved"] for r in done),
        "samples_checked": sum(samples * len(r["checks"]) for r in done),
        "time_s": seconds,
    }


#: the counts :func:`repair_summary` adds up over the iterations
_TOTALS = (
    "regions",
    "regions_repaired",
    "regions_left_colliding",
    "regions_skipped",
    "collisions_found",
    "planes_added",
    "planes_moved",
    "samples_checked",
    "time_s",
)


def repair_summary(records: Sequence[Any], bridge: dict | None = None) -> dict[str, Any] | None:
    """The run's ``region_repair`` summary entry: the iterations' (and bridges')
    ``region_repair`` reports added up; None when the repair was off."""
    reports = [r.region_repair for r in records if getattr(r, "region_repair", None)]
    reports += list((bridge or {}).get("region_repair") or [])
    if not reports:
        return None
    out: dict[str, Any] = {k: sum(r.get(k, 0) for r in reports) for k in _TOTALS}
    out["checker"] = reports[-1]["checker"]
    out["samples_per_check"] = reports[-1]["samples_per_check"]
    out["max_rounds"] = reports[-1]["max_rounds"]
    return out
