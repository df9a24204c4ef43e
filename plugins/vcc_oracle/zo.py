"""``oracle-zo``: a zero-order IRIS that needs only the batched point query.

In the spirit of IRIS-ZO (Werner et al. 2024, "Faster algorithms for growing
collision-free convex polytopes in robot configuration space"). For each clique's
ellipsoid ``{x : (x - c)^T E (x - c) <= 1}`` the region starts as the domain box
``[checker.lower, checker.upper]``; then, round after round:

1. draw ``num_particles`` particles about uniformly in the current polytope (hit-and-run
   chains started at ``c``, ``mixing_steps`` steps each);
2. find the colliding ones with one ``ctx.checker.check_points`` call;
3. one-sided Bernoulli test: stop when the Clopper-Pearson upper bound on the colliding
   fraction, at confidence ``1 - delta_k``, is at most ``epsilon``. ``delta_k = 6 delta /
   (pi^2 k^2)`` in round ``k``, so all rounds together keep the error below ``delta``;
4. bisect each colliding particle towards ``c`` (``bisection_steps`` batched point
   queries for all of them at once) to a point ``x*`` next to the collision boundary;
5. nearest first in the ellipsoid's metric, add the hyperplane through ``x*`` tangent to
   the scaled ellipsoid, ``a = E (x* - c)``, ``a . x <= a . x*`` (moved towards ``c`` by
   ``margin``), and drop the remaining boundary points it already excludes.

With ``containment`` the clique's own points stay inside: a plane that would cut one
off is replaced by the plane through ``x*`` that separates ``x*`` from the clique's
points with the largest margin (one LP); a boundary point that cannot be separated is
skipped. The centre ``c`` is always strictly inside every plane.

Determinism: clique ``i`` draws from ``ctx.rng("inflator", i)`` only, and results are
gathered in clique order, so the regions do not depend on ``num_workers``.
"""

from __future__ import annotations

import math
import os
import pickle
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog

from vcc_pipeline import Ellipsoid, Region, param
from vcc_pipeline.polytope import clopper_pearson_upper, hit_and_run, uniform_samples
from vcc_pipeline.workers import WorkerPool

__all__ = ["OracleZoParams", "OracleZoInflator", "grow_region"]


@dataclass(frozen=True)
class OracleZoParams:
    """The ``[inflator]`` table of ``oracle-zo``."""

    epsilon: float = param(0.01, "admissible fraction of the region's volume in collision", gt=0, lt=1)
    delta: float = param(0.05, "admissible probability that the test is wrong (1 - confidence)", gt=0, lt=1)
    num_particles: int = param(
        1000, "particles per round (raised to what the test needs to pass with no collision)", ge=1
    )
    bisection_steps: int = param(10, "bisection steps from each colliding particle towards the centre", ge=1)
    max_iterations: int = param(30, "rounds of sampling and plane placement per clique", ge=1)
    max_planes_per_iteration: int = param(-1, "planes added per round (-1: as many as needed)", ge=-1)
    mixing_steps: int = param(30, "hit-and-run steps per particle", ge=1)
    margin: float = param(
        0.0, "move each plane this far (configuration-space units) towards the centre", ge=0
    )
    containment: bool = param(True, "keep the clique's own points inside the region")
    remove_all_collisions: bool = param(
        True,
        "after the test passes, cut off every colliding particle seen in any round (as "
        "Drake's remove_all_collisions_possible), then check the region on fresh particles",
    )
    final_check_samples: int | None = param(
        None,
        "fresh particles of that final check (None: 4 rounds' worth, from as many chains "
        "as a round, a point every n moves; 0: no check)",
        ge=0,
    )
    repair_rounds: int = param(
        3, "times the final check may cut off what it found colliding and check again", ge=0
    )
    num_workers: int = param(
        1,
        "worker processes growing cliques in parallel (0: one per core; 1: in this "
        "process); needs a checker that can be pickled (pybullet, fcl, polytope), else "
        "the cliques are grown in this process",
        ge=0,
    )


#: The final check's particles, in rounds' worth (``final_check_samples = None``).
FINAL_CHECK_ROUNDS = 4


# -- one region -------------------------------------------------------------------------
def _separating_plane(x: np.ndarray, pts: np.ndarray, c: np.ndarray):
    """A plane a.y <= b through ``x`` with every point of ``pts`` and ``c`` inside,
    at the largest margin (LP on a in [-1, 1]^n); None when there is none."""
    n = x.shape[0]
    # variables: a (n), s (margin). maximise s: a.(x - p) >= s for p in pts and c.
    D = np.vstack([pts, c[None, :]]) - x[None, :]  # rows p - x: need a.(p - x) <= -s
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
    norm = np.linalg.norm(a)
    return a / norm, float(a @ x) / norm


def grow_region(
    check_points, lower, upper, center, matrix, clique_points, p: OracleZoParams, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, dict]:
    """Grow one region around ``center``; ``check_points`` is the batched point query.
    Returns ``(A, b, info)`` with ``info`` = rounds, passed, colliding fraction of the
    last round, and (after the test passed) ``unseparated``: colliding particles seen
    that no plane could cut off, ``final_collisions`` / ``final_samples``: the last
    fresh check of the final region (see the module docstring)."""
    c = np.asarray(center, dtype=float)
    E = 0.5 * (np.asarray(matrix, dtype=float) + np.asarray(matrix, dtype=float).T)
    n = c.shape[0]
    A = np.vstack([np.eye(n), -np.eye(n)])
    b = np.r_[upper, -np.asarray(lower, dtype=float)]
    inside = clique_points if (p.containment and clique_points is not None and len(clique_points)) else None
    # Fewest particles with which the test can pass at the last round's confidence.
    need = math.ceil(math.log(6 * p.delta / (math.pi**2 * p.max_iterations**2)) / math.log(1 - p.epsilon))
    count = max(p.num_particles, need)
    info: dict = {"rounds": 0, "passed": False, "fraction": 1.0}
    seen = []
    for k in range(1, p.max_iterations + 1):
        info["rounds"] = k
        x = hit_and_run(A, b, c, p.mixing_steps, rng, chains=count)
        bad = x[~check_points(x)]
        seen.append(bad)
        info["fraction"] = bad.shape[0] / count
        confidence = 1.0 - 6 * p.delta / (math.pi**2 * k * k)
        if clopper_pearson_upper(bad.shape[0], count, confidence) <= p.epsilon:
            info["passed"] = True
            break
        A, b = _cut(check_points, A, b, c, E, bad, inside, p, p.max_planes_per_iteration)
    if info["passed"] and p.remove_all_collisions:
        seen_all = np.vstack(seen)
        A, b = _cut(check_points, A, b, c, E, seen_all[_strictly_inside(A, b, seen_all)], inside, p, -1)
        info["unseparated"] = int(_strictly_inside(A, b, seen_all).sum())
        A, b = _final_check(check_points, A, b, c, E, inside, p, rng, count, info)
    return A, b, info


def _strictly_inside(A: np.ndarray, b: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Mask of the points of ``x`` in the interior of ``{A y <= b}``."""
    if x.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    return np.all(x @ A.T < b - 1e-12, axis=1)


def _final_check(check_points, A, b, c, E, inside, p: OracleZoParams, rng, count: int, info: dict):
    """Check the region on fresh particles; cut off what collides (up to
    ``repair_rounds`` times) and record the last check in ``info``."""
    m = FINAL_CHECK_ROUNDS * count if p.final_check_samples is None else p.final_check_samples
    info["final_samples"], info["final_collisions"], info["repairs"] = m, 0, 0
    if m == 0:
        return A, b
    for r in range(p.repair_rounds + 1):
        # ``count`` chains from c, each giving a point every n moves after the mixing steps
        x = uniform_samples(A, b, m, rng, start=c, chains=count, burn=p.mixing_steps)
        bad = x[~check_points(x)]
        info["final_collisions"] = int(bad.shape[0])
        if bad.shape[0] == 0 or r == p.repair_rounds:
            break
        info["repairs"] = r + 1
        A, b = _cut(check_points, A, b, c, E, bad, inside, p, -1)
    return A, b


def _cut(check_points, A, b, c, E, bad, inside, p: OracleZoParams, limit: int):
    """``{A x <= b}`` with planes that cut off the colliding points ``bad``: bisection
    of each towards ``c`` to a point ``x*`` next to the collision boundary, then, nearest
    first in the metric ``E``, the plane through ``x*`` tangent to the scaled ellipsoid
    (or, with ``inside``, the LP's separating plane); at most ``limit`` planes (-1: all)."""
    if bad.shape[0] == 0:
        return A, b
    # Bisection towards the centre: lo is free (t = 0 is c), hi collides (t = 1).
    lo = np.zeros(bad.shape[0])
    hi = np.ones(bad.shape[0])
    d = bad - c
    for _ in range(p.bisection_steps):
        mid = 0.5 * (lo + hi)
        ok = check_points(c + mid[:, None] * d)
        lo = np.where(ok, mid, lo)
        hi = np.where(ok, hi, mid)
    boundary = c + hi[:, None] * d
    dist = np.einsum("ij,jk,ik->i", boundary - c, E, boundary - c)
    order = np.argsort(dist, kind="stable")
    alive = np.ones(boundary.shape[0], dtype=bool)
    new_A, new_b = [], []
    for j in order:
        if not alive[j]:
            continue
        if limit >= 0 and len(new_A) >= limit:
            break
        plane = _plane(boundary[j], c, E, inside, p.margin)
        if plane is None:
            alive[j] = False
            continue
        a, bb = plane
        new_A.append(a)
        new_b.append(bb)
        alive &= boundary @ a < bb
    if not new_A:
        return A, b
    return np.vstack([A, np.array(new_A)]), np.r_[b, np.array(new_b)]


def _plane(xs, c, E, inside, margin: float):
    """The plane ``a . x <= bb`` through the boundary point ``xs`` (see :func:`_cut`),
    moved ``margin`` towards ``c`` unless that cuts ``c`` off; None when there is none."""
    a = E @ (xs - c)
    norm = np.linalg.norm(a)
    if norm <= 0:
        return None
    a = a / norm
    bb = float(a @ xs)
    if inside is not None and np.any(inside @ a > bb + 1e-12):
        plane = _separating_plane(xs, inside, c)
        if plane is None:
            return None
        a, bb = plane
    shifted = bb - margin
    return a, (shifted if a @ c < shifted else bb)


def _problems(info: dict, p: OracleZoParams) -> list[str]:
    """What a region's ``info`` says is wrong with it, in words (for warnings)."""
    if not info["passed"]:
        return [
            f"stopped after {info['rounds']} rounds with {info['fraction']:.3%} of the "
            f"particles in collision (epsilon {p.epsilon})"
        ]
    out = []
    if info.get("unseparated"):
        out.append(
            f"could not cut off {info['unseparated']} colliding particles "
            "(containment of the clique's points)"
        )
    if info.get("final_collisions"):
        out.append(
            f"final check: {info['final_collisions']} of {info['final_samples']} fresh particles "
            f"({info['final_collisions'] / info['final_samples']:.2%}) in collision after "
            f"{info['repairs']} repairs"
        )
    return out


# -- the backend ------------------------------------------------------------------------
_WORKER_CHECKER = None


def _worker_init(blob: bytes) -> None:
    global _WORKER_CHECKER
    _WORKER_CHECKER = pickle.loads(blob)


def _worker_task(args):
    i, center, matrix, pts, p, seed = args
    ck = _WORKER_CHECKER
    try:
        A, b, info = grow_region(
            ck.check_points, ck.lower, ck.upper, center, matrix, pts, p, np.random.default_rng(seed)
        )
        return i, (A, b, info), None
    except Exception as exc:
        return i, None, f"{type(exc).__name__}: {exc}"


class OracleZoInflator:
    """Inflator ``oracle-zo``: works with every checker (only ``check_points``)."""

    def __init__(self, params: OracleZoParams | None = None) -> None:
        self.params = params if params is not None else OracleZoParams()
        self._pool = WorkerPool()

    def inflate(
        self, ctx, ellipsoids: list[Ellipsoid], points: np.ndarray, regions: list[Region]
    ) -> list[Region]:
        if not ellipsoids:
            return []
        p = self.params
        checker = ctx.checker
        centers = np.array([np.asarray(e.center, dtype=float) for e in ellipsoids])
        free = checker.check_points(centers)
        seeds = [
            np.random.SeedSequence(ctx.rng("inflator", i).integers(0, 2**63 - 1, size=4))
            for i in range(len(ellipsoids))
        ]
        tasks = []
        for i, e in enumerate(ellipsoids):
            if not free[i]:
                ctx.warn(
                    "inflator",
                    f"clique {i}: centre {np.round(centers[i], 4).tolist()} is in "
                    "collision or outside the domain; no region grown",
                )
                continue
            clique = np.asarray(e.clique, dtype=int)
            pts = points[clique] if clique.size and points is not None else None
            tasks.append((i, centers[i], np.asarray(e.matrix, dtype=float), pts, p, seeds[i]))
        workers = 1 if p.num_workers == 1 else (p.num_workers or os.cpu_count() or 1)
        workers = min(workers, len(tasks))
        results = None
        if workers > 1:
            results = self._in_pool(checker, workers, tasks, ctx)
        if results is None:
            results = {}
            for i, c, m, pts, pp, s in tasks:
                ctx.progress("inflator", len(results), len(tasks), "cliques")
                try:
                    results[i] = (
                        grow_region(
                            checker.check_points,
                            checker.lower,
                            checker.upper,
                            c,
                            m,
                            pts,
                            pp,
                            np.random.default_rng(s),
                        ),
                        None,
                    )
                except Exception as exc:
                    results[i] = (None, f"{type(exc).__name__}: {exc}")
        out = []
        for i in sorted(results):
            res, err = results[i]
            if err is not None:
                ctx.warn("inflator", f"clique {i}: oracle-zo failed: {err}")
                continue
            A, b, info = res
            for problem in _problems(info, p):
                ctx.warn("inflator", f"clique {i}: oracle-zo {problem}; region kept")
            out.append(Region(A, b, seed=centers[i].copy(), iteration=ctx.iteration))
        return out

    def _in_pool(self, checker, workers, tasks, ctx):
        try:
            blob = pickle.dumps(checker)
        except Exception:
            return None  # e.g. the Drake checker: grown in this process (Drake uses threads)
        pool = self._pool.get(workers, _worker_init, (blob,))
        results = {}
        for i, res, err in pool.map(_worker_task, tasks):
            results[i] = (res, err)
            ctx.progress("inflator", len(results), len(tasks), "cliques")
        return results

    def close(self) -> None:
        self._pool.close()
