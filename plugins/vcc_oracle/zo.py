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

from vcc_pipeline import Ellipsoid, Region, param
from vcc_pipeline.polytope import clopper_pearson_upper, hit_and_run
from vcc_pipeline.repair import cut_off, repair_polytope, strictly_inside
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
        A, b = _cut(check_points, A, b, c, E, seen_all[strictly_inside(A, b, seen_all)], inside, p, -1)
        info["unseparated"] = int(strictly_inside(A, b, seen_all).sum())
        A, b = _final_check(check_points, A, b, c, E, inside, p, rng, count, info)
    return A, b, info


def _final_check(check_points, A, b, c, E, inside, p: OracleZoParams, rng, count: int, info: dict):
    """Check the region on fresh particles; cut off what collides (up to
    ``repair_rounds`` times: :func:`vcc_pipeline.repair.repair_polytope`) and record
    the last check in ``info``."""
    m = FINAL_CHECK_ROUNDS * count if p.final_check_samples is None else p.final_check_samples
    # ``count`` chains from c, each giving a point every n moves after the mixing steps
    A, b, done = repair_polytope(
        check_points,
        A,
        b,
        c,
        E,
        rng,
        samples=m,
        rounds=p.repair_rounds,
        keep=inside,
        chains=count,
        burn=p.mixing_steps,
        bisection_steps=p.bisection_steps,
        margin=p.margin,
    )
    info["final_samples"], info["final_collisions"], info["repairs"] = (
        m,
        done["final_collisions"],
        done["repairs"],
    )
    return A, b


def _cut(check_points, A, b, c, E, bad, inside, p: OracleZoParams, limit: int):
    """:func:`vcc_pipeline.repair.cut_off` with this inflator's bisection and margin."""
    return cut_off(
        check_points, A, b, c, E, bad, inside, bisection_steps=p.bisection_steps, margin=p.margin, limit=limit
    )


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
