"""Inflators on Drake: ``iris-np``, ``iris-zo``, ``iris-np2``.

Each clique's ellipsoid ``{x : (x-c)^T E (x-c) <= 1}`` is the starting ellipse
(``Hyperellipsoid(A, c)`` with ``A^T A = E``) and its centre the seed; the domain is
the checker's joint-limit box (the ``[scene]`` overrides included). The paper runs one
IRIS iteration per clique, so every inflator defaults to one iteration (IrisZo's and
IrisNp2's own default is 3).

More iterations. Drake stops iterating when an iteration's inscribed ellipsoid has not
grown past the one before; before the second iteration that is the starting ellipse,
here the clique's *enclosing* ellipsoid, which is nearly always the larger. So one call
with ``iteration_limit = 3`` stops after one iteration. ``iris-np`` therefore runs the
first iteration alone and the others in a second call from the first region's
inscribed ellipsoid, with the clique's centre still the seed (:func:`_iris_np`).
``iris-zo`` and ``iris-np2`` keep Drake's single call: their seed is the starting
ellipse's centre, so a second call would move it off the clique.

Parallelism. With ``num_workers > 1`` the cliques are inflated in worker processes
(spawned once per inflator and reused across iterations); each worker rebuilds the
scene from the scene file and the ``[scene]`` options, since Drake objects do not
pickle. With ``num_workers = 1`` everything runs in this process on the run's checker
(IrisZo and IrisNp2 then use ``num_threads`` threads inside one region).

Determinism. The solver seed of clique ``i`` is drawn from ``ctx.rng("inflator", i)``;
results are gathered in clique order; so a pipeline and seed give the same regions
whatever ``num_workers`` is.

Regions as obstacles (``regions_as_obstacles = true``, for the paper's IOS baseline).
``iris-np`` passes the regions found so far (and those grown earlier in the same call)
as ``IrisOptions.configuration_obstacles`` (``HPolyhedron``s), so IrisNp separates them
like any obstacle. IrisZo and IrisNp2 have no such option in pydrake 1.51; for them
each region that the new one overlaps is cut off afterwards by one separating
hyperplane, tangent to the region at its point nearest to the seed in the metric of
the starting ellipsoid (a least-distance program). A seed that lies in an earlier
region gets no region. With this option the cliques of one call are inflated one
after another in this process (each needs the regions before it).

The Drake scene. The inflators need a Drake plant (capability ``DrakePlant``): the run's
checker when it has one (visibility ``drake``), else ``ctx.view("drake")``, a Drake
checker built from the same robot scene (:func:`drake_checker_of`), so the graph can
come from a fast checker (``spheres``) while regions grow on the exact geometry. They
require only that the scene is a robot scene (``RobotScene``).

Containment (``containment = true``). ``iris-zo`` and ``iris-np2``: the clique's points
become ``sampled_iris_options.containment_points``, so Drake keeps them, and their
convex hull, in the region provided the hull is collision-free (Drake relaxes the
configuration-space margin for them where needed, and throws when the seed is outside
their hull; the MVEE's centre is inside it). ``iris-np``: IrisNp's options have no such
field in pydrake 1.51, so the planes are repaired afterwards: each plane of IrisNp's
region that cuts a clique point off is moved out just far enough to contain them all
(``vcc_pipeline.repair.relax_to_contain``), which may let obstacles back in; then the
region is re-certified on the exact geometry by the core's region repair
(``repair_polytope``: ``containment_samples`` samples per check, up to
``containment_rounds`` cuts, with planes that keep the clique points and the seed,
moved ``configuration_space_margin`` towards the seed). A region whose last check still
finds collisions, or whose colliding samples lie in the clique's hull, is kept with a
warning.

Failures. A clique whose inflation throws (seed in collision or within the
configuration-space margin of an obstacle, solver failure) or whose region misses its
seed is reported with ``ctx.warn("inflator", ...)`` and skipped.
"""

from __future__ import annotations

from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Literal

import numpy as np

from vcc_pipeline import Ellipsoid, Region, StageError, param
from vcc_pipeline.capabilities import DrakePlant
from vcc_pipeline.polytope import chebyshev_center, intersection, least_distance
from vcc_pipeline.repair import REPAIR_STREAM, relax_to_contain, repair_polytope
from vcc_pipeline.workers import WorkerPool

from .checker import DrakeChecker, resolve_threads

__all__ = [
    "IrisNpParams",
    "IrisZoParams",
    "IrisNp2Params",
    "DrakeInflator",
    "IrisNpInflator",
    "IrisZoInflator",
    "IrisNp2Inflator",
    "inflate_one",
    "contain_by_repair",
    "containment_problems",
]


# -- parameters -------------------------------------------------------------------------
@dataclass(frozen=True)
class _Common:
    num_workers: int = param(
        1, "worker processes inflating cliques in parallel (0: one per core; 1: in this process)", ge=0
    )
    configuration_space_margin: float = param(
        0.01, "keep regions this far (radians / metres) from the collisions found", ge=0
    )
    containment_tolerance: float = param(
        1e-6, "a region must contain its seed within this tolerance, else it is dropped", ge=0
    )
    regions_as_obstacles: bool = param(
        False,
        "treat the regions found so far as obstacles, so new regions' interiors are "
        "disjoint from theirs (the IOS baseline); iris-np: IrisOptions."
        "configuration_obstacles, iris-zo / iris-np2: a separating hyperplane per "
        "overlapping region added to the result",
    )


@dataclass(frozen=True)
class IrisNpParams(_Common):
    """``iris-np``: Drake's IrisNp (nonlinear programs find the collisions)."""

    iteration_limit: int = param(
        1,
        "IRIS iterations per clique (the paper: 1); the thresholds below apply from the "
        "second on, against the first region's inscribed ellipsoid",
        ge=1,
    )
    num_collision_infeasible_samples: int = param(
        5, "random restarts of the collision search per obstacle pair", ge=1
    )
    termination_threshold: float = param(
        0.02, "stop when the inscribed ellipsoid's volume grows less than this (negative: never)"
    )
    relative_termination_threshold: float = param(1e-3, "relative version of the above (negative: never)")
    require_sample_point_is_contained: bool = param(True, "the region must contain the seed")
    mixing_steps: int = param(10, "hit-and-run mixing steps for the random initial guesses", ge=1)
    containment: bool = param(
        False,
        "keep each clique's points in its region: IrisNp's planes that cut one off are "
        "moved out to contain them, then the region is re-certified by sampled plane "
        "repair that keeps them (IrisNp itself has no containment points)",
    )
    containment_samples: int = param(
        2000, "samples per check of that re-certification (exact geometry)", ge=1
    )
    containment_rounds: int = param(
        5, "times the re-certification may cut off what it found colliding and check again", ge=0
    )


@dataclass(frozen=True)
class _Sampled(_Common):
    max_iterations: int = param(
        1,
        "IRIS iterations per clique (the paper: 1; Drake's default 3); Drake goes on after "
        "the first only where the region's inscribed ellipsoid is larger than the clique's",
        ge=1,
    )
    num_particles: int = param(1000, "particles per separating-plane round", ge=1)
    tau: float = param(0.5, "decision threshold of the probabilistic test", gt=0, lt=1)
    delta: float = param(0.05, "admissible uncertainty (1 - confidence)", gt=0, lt=1)
    epsilon: float = param(0.01, "admissible fraction of the region in collision", gt=0, lt=1)
    max_iterations_separating_planes: int = param(20, "rounds of plane placement per iteration", ge=1)
    max_separating_planes_per_iteration: int = param(10, "planes added per round (-1: all)", ge=-1)
    mixing_steps: int = param(50, "hit-and-run mixing steps", ge=1)
    num_threads: int = param(
        0, "threads inside one region when num_workers = 1 (0: every core); workers use 1", ge=0
    )
    require_sample_point_is_contained: bool = param(True, "the region must contain the seed")
    containment: bool = param(
        False,
        "keep each clique's points (and their convex hull, where it is collision-free) in "
        "its region: Drake's sampled_iris_options.containment_points",
    )


@dataclass(frozen=True)
class IrisZoParams(_Sampled):
    """``iris-zo``: Drake's IrisZo (zero-order: only collision checks)."""

    bisection_steps: int = param(10, "bisection steps towards each collision found", ge=1)


@dataclass(frozen=True)
class IrisNp2Params(_Sampled):
    """``iris-np2``: Drake's IrisNp2 (sampled, nonlinear programs place the planes)."""

    sampling_strategy: Literal["greedy", "ray"] = param(
        "greedy", "how particles in collision are turned into planes"
    )


# -- the work of one clique -------------------------------------------------------------
def _starting_ellipse(center: np.ndarray, matrix: np.ndarray):
    from pydrake.geometry.optimization import Hyperellipsoid

    E = 0.5 * (matrix + matrix.T)
    w, U = np.linalg.eigh(E)
    w = np.maximum(w, max(float(w.max()), 1e-12) * 1e-10)
    A = (U * np.sqrt(w)) @ U.T  # symmetric square root: A^T A = E
    return Hyperellipsoid(np.asfortranarray(A), center)


def _sampled_options(opts, p: _Sampled, seed: int, threads: int):
    from pydrake.common import Parallelism

    s = opts.sampled_iris_options
    s.max_iterations = p.max_iterations
    s.num_particles = p.num_particles
    s.tau = p.tau
    s.delta = p.delta
    s.epsilon = p.epsilon
    s.max_iterations_separating_planes = p.max_iterations_separating_planes
    s.max_separating_planes_per_iteration = p.max_separating_planes_per_iteration
    s.mixing_steps = p.mixing_steps
    s.configuration_space_margin = p.configuration_space_margin
    s.require_sample_point_is_contained = p.require_sample_point_is_contained
    s.random_seed = int(seed)
    s.parallelism = Parallelism(threads)
    s.verbose = False
    opts.sampled_iris_options = s
    return opts


def with_containment(opts, points) -> object:
    """``opts`` (IrisZoOptions / IrisNp2Options) with ``points`` (P, n) as the
    containment points (None or empty: unchanged)."""
    if points is None or len(points) == 0:
        return opts
    s = opts.sampled_iris_options
    s.containment_points = np.asfortranarray(np.asarray(points, dtype=float).T)
    opts.sampled_iris_options = s
    return opts


def containment_points(p, ellipsoid: Ellipsoid, points: np.ndarray) -> np.ndarray | None:
    """The clique's points when ``p`` asks for containment (None otherwise)."""
    idx = np.asarray(ellipsoid.clique, dtype=int)
    if not getattr(p, "containment", False) or idx.size == 0 or points is None or len(points) == 0:
        return None
    return np.asarray(points, dtype=float)[idx]


def drake_iris_options(kind: str, p, seed: int, threads: int = 1):
    """Drake's options object for inflator ``kind`` ("iris-np", "iris-zo", "iris-np2")
    with our parameters ``p`` (no starting ellipse, domain or obstacles yet)."""
    if kind == "iris-np":
        from pydrake.geometry.optimization import IrisOptions

        opts = IrisOptions()
        opts.iteration_limit = p.iteration_limit
        opts.configuration_space_margin = p.configuration_space_margin
        opts.num_collision_infeasible_samples = p.num_collision_infeasible_samples
        opts.termination_threshold = p.termination_threshold
        opts.relative_termination_threshold = p.relative_termination_threshold
        opts.require_sample_point_is_contained = p.require_sample_point_is_contained
        opts.mixing_steps = p.mixing_steps
        opts.random_seed = int(seed)
        return opts
    if kind == "iris-zo":
        from pydrake.planning import IrisZoOptions

        opts = _sampled_options(IrisZoOptions(), p, seed, threads)
        opts.bisection_steps = p.bisection_steps
        return opts
    if kind == "iris-np2":
        from pydrake.planning import IrisNp2Options

        opts = _sampled_options(IrisNp2Options(), p, seed, threads)
        opts.sampling_strategy = p.sampling_strategy
        return opts
    raise ValueError(f"unknown Drake inflator {kind!r}")


def inflate_one(
    checker: DrakeChecker,
    kind: str,
    p,
    center,
    matrix,
    seed: int,
    threads: int,
    obstacles=(),
    keep=None,
    notes: list[str] | None = None,
):
    """One region (A, b) around ``center`` in ``checker``'s scene; raises on failure.
    ``obstacles`` is a sequence of (A, b) H-polytopes the region must not overlap
    (see the module docstring); ``keep`` (P, n) the containment points (``iris-np``:
    by plane repair, :func:`contain_by_repair`); what that repair could not do is
    appended to ``notes``, in words."""
    from pydrake.geometry.optimization import HPolyhedron

    center = np.asarray(center, dtype=float)
    domain = HPolyhedron.MakeBox(checker.lower, checker.upper)
    ellipse = _starting_ellipse(center, np.asarray(matrix, dtype=float))
    if kind == "iris-np":
        opts = drake_iris_options(kind, p, seed, threads)
        opts.bounding_region = domain
        if len(obstacles):
            opts.configuration_obstacles = [HPolyhedron(np.asfortranarray(oa), ob) for oa, ob in obstacles]
        region = _iris_np(checker, opts, center, ellipse)
    elif kind == "iris-zo":
        from pydrake.planning import IrisZo

        opts = with_containment(drake_iris_options(kind, p, seed, threads), keep)
        region = IrisZo(checker.drake_collision_checker(), ellipse, domain, opts)
    elif kind == "iris-np2":
        from pydrake.planning import IrisNp2

        opts = with_containment(drake_iris_options(kind, p, seed, threads), keep)
        region = IrisNp2(checker.drake_collision_checker(), ellipse, domain, opts)
    else:  # pragma: no cover
        raise ValueError(kind)
    A = np.array(region.A(), dtype=float)
    b = np.array(region.b(), dtype=float)
    if len(obstacles) and kind != "iris-np":
        A, b = separate_from(A, b, center, matrix, obstacles)
    if kind == "iris-np" and keep is not None and len(keep):
        A, b, info = contain_by_repair(checker, p, A, b, center, matrix, keep, seed)
        if notes is not None:
            notes.extend(containment_problems(info))
    return A, b


def _iris_np(checker: DrakeChecker, opts, center: np.ndarray, ellipse):
    """IrisNp from ``ellipse`` around the seed ``center``, ``opts.iteration_limit``
    iterations: the first alone, the rest from its region's inscribed ellipsoid (why: the
    module docstring, "More iterations"). When a later one cuts the seed off, the first
    region is kept, as IrisNp keeps the region before."""
    from pydrake.geometry.optimization import IrisNp

    diagram, plant = checker.drake_plant()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, center)
    limit = opts.iteration_limit
    opts.starting_ellipse = ellipse
    opts.iteration_limit = 1
    region = IrisNp(plant, plant_context, opts)
    if limit > 1:
        opts.starting_ellipse = region.MaximumVolumeInscribedEllipsoid()
        opts.iteration_limit = limit - 1
        try:
            region = IrisNp(plant, plant_context, opts)
        except RuntimeError as exc:
            if "seed point exited" not in str(exc):
                raise
    return region


def contain_by_repair(checker, p, A, b, center, matrix, keep, seed: int):
    """``iris-np`` containment: the planes of ``{A x <= b}`` moved out just enough to
    contain ``keep``, then the region re-certified on ``checker`` by the core's
    :func:`~vcc_pipeline.repair.repair_polytope` with planes that keep ``keep`` (and
    ``center``). Draws from ``(seed, REPAIR_STREAM)``. Returns ``(A, b, info)``, ``info``
    with ``relaxed_planes`` added."""
    b, moved = relax_to_contain(A, b, keep)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), REPAIR_STREAM]))
    A, b, info = repair_polytope(
        checker.check_points,
        A,
        b,
        np.asarray(center, dtype=float),
        0.5 * (matrix + matrix.T),
        rng,
        samples=p.containment_samples,
        rounds=p.containment_rounds,
        keep=np.asarray(keep, dtype=float),
        margin=p.configuration_space_margin,
    )
    info["relaxed_planes"] = moved
    return A, b, info


def containment_problems(info: dict) -> list[str]:
    """What :func:`contain_by_repair` left undone, in words (for warnings)."""
    out = []
    if info["final_collisions"]:
        k, m = info["final_collisions"], info["samples"]
        out.append(
            f"containment repair: {k} of {m} fresh samples ({k / m:.2%}) still in collision "
            f"after {info['repairs']} repairs"
        )
    if info["unseparated"]:
        out.append(
            f"containment repair: {info['unseparated']} colliding samples lie where no plane "
            "keeps the clique (its hull is not collision-free)"
        )
    return out


def separate_from(A, b, center, matrix, obstacles):
    """``{A x <= b}`` cut by one hyperplane per polytope of ``obstacles`` whose interior
    it overlaps: the hyperplane through the polytope's point ``x*`` nearest to
    ``center`` in the metric ``matrix``, normal ``matrix (x* - center)`` (it supports
    the polytope at ``x*`` and leaves ``center`` on the near side)."""
    c = np.asarray(center, dtype=float)
    E = 0.5 * (matrix + matrix.T)
    L = np.linalg.cholesky(E + 1e-12 * np.trace(E) * np.eye(E.shape[0]))
    Linv_T = np.linalg.inv(L).T
    rows, offs = [A], [b]
    for oa, ob in obstacles:
        if not _interiors_overlap(np.vstack(rows), np.concatenate(offs), oa, ob):
            continue
        y = least_distance(oa @ Linv_T, ob - oa @ c)  # y = L^T (x - c)
        if y is None or not np.linalg.norm(y) > 0:
            continue  # the seed is inside (the caller rules this out) or it is empty
        x = c + Linv_T @ y
        a = L @ y
        a = a / np.linalg.norm(a)
        rows.append(a[None, :])
        offs.append(np.array([float(a @ x)]))
    return np.vstack(rows), np.concatenate(offs)


def _interiors_overlap(A1, b1, A2, b2, tol: float = 1e-9) -> bool:
    """Whether ``{A1 x <= b1}`` and ``{A2 x <= b2}`` share a ball of radius > ``tol``
    (the radius capped at 1 so that the LP stays bounded)."""
    ball = chebyshev_center(*intersection((A1, b1), (A2, b2)), radius_bounds=(None, 1.0))
    return ball is not None and ball[1] > tol


def drake_checker_of(ctx):
    """The Drake checker the inflators work on: the run's checker when it provides
    ``DrakePlant``, else the ``drake`` view of the run's (robot) scene."""
    checker = ctx.checker if isinstance(ctx.checker, DrakePlant) else ctx.view("drake")
    if not isinstance(checker, DrakePlant):  # a third-party 'drake' backend, say
        what = type(checker).__name__
        raise StageError("inflator", "drake", f"the 'drake' view is a {what}, not a DrakePlant")
    return checker


# -- worker processes -------------------------------------------------------------------
_WORKER_CHECKER: DrakeChecker | None = None


def _worker_init(file: str, options, edge_step: float) -> None:
    global _WORKER_CHECKER
    _WORKER_CHECKER = DrakeChecker(file, options, edge_step=edge_step, num_threads=1)


def _worker_task(args):
    kind, p, index, center, matrix, seed, keep = args
    try:
        notes: list[str] = []
        A, b = inflate_one(_WORKER_CHECKER, kind, p, center, matrix, seed, 1, (), keep, notes)
        return index, (A, b, notes), None
    except Exception as exc:  # reported by the parent, never fatal
        return index, None, f"{type(exc).__name__}: {_first_line(exc)}"


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


class DrakeInflator:
    """Common driver of the three Drake inflators (``kind`` names the algorithm)."""

    kind = ""
    params_type: type = _Common

    def __init__(self, params=None) -> None:
        self.params = params if params is not None else self.params_type()
        self._pool = WorkerPool()

    # ---------------------------------------------------------------------------------
    def check_inputs(self, ctx) -> None:
        """Build the Drake scene now (a view when the run's checker is not Drake's), so a
        scene Drake cannot load is an input error before any work."""
        drake_checker_of(ctx)

    def inflate(
        self, ctx, ellipsoids: list[Ellipsoid], points: np.ndarray, regions: list[Region]
    ) -> list[Region]:
        checker = drake_checker_of(ctx)
        if not ellipsoids:
            return []
        p = self.params
        centers = [np.asarray(e.center, dtype=float) for e in ellipsoids]
        seeds = [int(ctx.rng("inflator", i).integers(0, 2**31 - 1)) for i in range(len(ellipsoids))]
        free = checker.check_points(np.array(centers))
        tasks = []
        for i, (e, ok) in enumerate(zip(ellipsoids, free)):
            if not ok:
                ctx.warn(
                    "inflator",
                    f"clique {i}: seed {np.round(centers[i], 4).tolist()} is in "
                    "collision or outside the joint limits; no region grown",
                )
                continue
            keep = containment_points(p, e, points)
            tasks.append((self.kind, p, i, centers[i], np.asarray(e.matrix, dtype=float), seeds[i], keep))
        if p.regions_as_obstacles:
            return self._inflate_sequential(ctx, checker, tasks, regions)
        workers = resolve_threads(p.num_workers) if p.num_workers != 1 else 1
        workers = min(workers, len(tasks))
        results: dict[int, tuple] = {}
        if workers <= 1:
            threads = resolve_threads(getattr(p, "num_threads", 1))
            for kind, pp, i, c, m, s, keep in tasks:
                ctx.progress("inflator", len(results), len(tasks), "cliques")
                try:
                    notes: list[str] = []
                    A, b = inflate_one(checker, kind, pp, c, m, s, threads, (), keep, notes)
                    results[i] = ((A, b, notes), None)
                except Exception as exc:
                    results[i] = (None, f"{type(exc).__name__}: {_first_line(exc)}")
        else:
            results = self._run_in_pool(ctx, checker, workers, tasks)
        out: list[Region] = []
        for i in sorted(results):
            ab, err = results[i]
            c = centers[i]
            if err is not None:
                ctx.warn(
                    "inflator", f"clique {i}: {self.kind} failed at seed {np.round(c, 4).tolist()}: {err}"
                )
                continue
            A, b, notes = ab
            for note in notes:
                ctx.warn("inflator", f"clique {i}: {self.kind} {note}; region kept")
            if A.shape[0] == 0 or not (np.all(np.isfinite(A)) and np.all(np.isfinite(b))):
                ctx.warn("inflator", f"clique {i}: {self.kind} returned an empty or non-finite region")
                continue
            if not np.all(A @ c <= b + p.containment_tolerance):
                ctx.warn("inflator", f"clique {i}: the {self.kind} region misses its seed; dropped")
                continue
            out.append(Region(A, b, seed=c.copy(), iteration=ctx.iteration))
        return out

    def _inflate_sequential(self, ctx, checker: DrakeChecker, tasks: list, regions) -> list[Region]:
        """``regions_as_obstacles``: one clique after another in this process, each with
        the regions before it (earlier runs' and this call's) as obstacles."""
        p = self.params
        threads = resolve_threads(getattr(p, "num_threads", 1))
        obstacles = [(np.asarray(r.A, dtype=float), np.asarray(r.b, dtype=float)) for r in regions]
        out: list[Region] = []
        for done, (kind, pp, i, c, m, s, keep) in enumerate(tasks):
            ctx.progress("inflator", done, len(tasks), "cliques")
            if any(np.all(oa @ c <= ob) for oa, ob in obstacles):
                ctx.warn(
                    "inflator",
                    f"clique {i}: seed {np.round(c, 4).tolist()} lies in a "
                    "region found before (regions_as_obstacles); no region grown",
                )
                continue
            try:
                notes = []
                A, b = inflate_one(checker, kind, pp, c, m, s, threads, obstacles, keep, notes)
            except Exception as exc:
                ctx.warn(
                    "inflator",
                    f"clique {i}: {self.kind} failed at seed "
                    f"{np.round(c, 4).tolist()}: {type(exc).__name__}: {_first_line(exc)}",
                )
                continue
            for note in notes:
                ctx.warn("inflator", f"clique {i}: {self.kind} {note}; region kept")
            if A.shape[0] == 0 or not (np.all(np.isfinite(A)) and np.all(np.isfinite(b))):
                ctx.warn("inflator", f"clique {i}: {self.kind} returned an empty or non-finite region")
                continue
            if not np.all(A @ c <= b + p.containment_tolerance):
                ctx.warn("inflator", f"clique {i}: the {self.kind} region misses its seed; dropped")
                continue
            out.append(Region(A, b, seed=c.copy(), iteration=ctx.iteration))
            obstacles.append((A, b))
        return out

    def _run_in_pool(self, ctx, checker: DrakeChecker, workers: int, tasks: list) -> dict[int, tuple]:
        """Run the tasks in the worker pool. If a worker dies, the pool is rebuilt and
        the unfinished tasks are run once more; those that fail again are reported as
        failed (the run goes on)."""
        results: dict[int, tuple] = {}
        for attempt in (1, 2):
            todo = [t for t in tasks if t[2] not in results]
            if not todo:
                break
            pool = self._pool.get(workers, _worker_init, checker.rebuild_args())
            try:
                futures = [pool.submit(_worker_task, t) for t in todo]
                for fut in futures:
                    i, ab, err = fut.result()
                    results[i] = (ab, err)
                    ctx.progress("inflator", len(results), len(tasks), "cliques")
            except BrokenProcessPool:
                self.close()
                missing = len([t for t in tasks if t[2] not in results])
                if attempt == 1:
                    ctx.warn(
                        "inflator",
                        f"a {self.kind} worker process died; restarting the "
                        f"workers and retrying {missing} cliques",
                    )
                else:
                    for t in tasks:
                        results.setdefault(t[2], (None, "worker process died twice"))
        return results

    # ---------------------------------------------------------------------------------
    def close(self) -> None:
        """Stop the worker processes (they are also stopped at interpreter exit)."""
        self._pool.close()


class IrisNpInflator(DrakeInflator):
    """``iris-np``: IrisNp seeded with each clique's ellipsoid, one iteration."""

    kind = "iris-np"
    params_type = IrisNpParams


class IrisZoInflator(DrakeInflator):
    """``iris-zo``: IrisZo seeded with each clique's ellipsoid, one iteration."""

    kind = "iris-zo"
    params_type = IrisZoParams


class IrisNp2Inflator(DrakeInflator):
    """``iris-np2``: IrisNp2 seeded with each clique's ellipsoid, one iteration."""

    kind = "iris-np2"
    params_type = IrisNp2Params
