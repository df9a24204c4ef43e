"""``vcc plan``: a trajectory through a region set with Drake's GcsTrajectoryOptimization.

The start and the goal must each lie in a region, and in regions of one component of
the overlap graph (:mod:`vcc_pipeline.connectivity`); GCS then runs on that component
with its overlaps as the edges. The trajectory is checked densely with the pipeline's
collision checker (points every ``check_step`` along it and the straight segments
between them). Drake is imported only when a plan is solved, so the core stays free
of backend libraries at import time.
"""

from __future__ import annotations

import csv
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .checker import CollisionChecker
from .connectivity import connectivity
from .errors import InputError, VccError
from .geometry import Region

__all__ = ["PlanOptions", "PlanResult", "parse_configuration", "plan", "write_csv", "PlanError"]


class PlanError(VccError):
    """No plan: start or goal outside every region, in different components, or GCS
    found no path (exit 1; malformed input is an InputError, exit 2)."""


@dataclass(frozen=True)
class PlanOptions:
    order: int = 1  # Bezier order of each segment
    margin: float = 1e-4  # regions shrunk by this share of the box diagonal, so the
    # path keeps off the obstacle faces the regions touch (a closed obstacle collides there)
    check_step: float = 0.005  # dense check spacing, as a share of the box diagonal
    max_rounded_paths: int = 10
    preprocessing: bool = True  # GCS: drop edges on no start-goal path first


@dataclass
class PlanResult:
    times: np.ndarray  # (T,)
    path: np.ndarray  # (T, n) the trajectory sampled at ``times``
    length: float
    solve_time_s: float
    duration_s: float
    regions_used: int  # regions of the start's and goal's component
    collisions: list[int] = field(default_factory=list)  # indices into path (points or
    # the segment from that point to the next) found in collision


def parse_configuration(text: str, n: int, what: str, named: dict[str, np.ndarray]) -> np.ndarray:
    """``text`` as a configuration: a comma list of ``n`` numbers or a name of ``named``."""
    if text in named:
        q = np.asarray(named[text], dtype=float)
    else:
        try:
            q = np.array([float(v) for v in text.split(",")])
        except ValueError:
            known = f"; named configurations: {', '.join(sorted(named))}" if named else ""
            raise InputError(f"--{what} {text!r}: not a comma list of {n} numbers{known}") from None
    if q.shape != (n,):
        raise InputError(f"--{what} {text!r}: {q.size} values, but the regions have {n} dimensions")
    if not np.all(np.isfinite(q)):
        raise InputError(f"--{what} {text!r}: not finite")
    return q


def _holders(regions: list[Region], q: np.ndarray) -> list[int]:
    return [k for k, r in enumerate(regions) if r.contains(q[None], tol=1e-9)[0]]


def _component(regions, checker, q0, q1) -> tuple[list[int], list[tuple[int, int]]]:
    """The region indices of the component holding both ``q0`` and ``q1`` and its
    overlap edges (indices into that list); PlanError when there is none."""
    start, goal = _holders(regions, q0), _holders(regions, q1)
    for name, q, held in (("start", q0, start), ("goal", q1, goal)):
        if not held:
            raise PlanError(f"the {name} {q.tolist()} is outside every one of the {len(regions)} regions")
    conn = connectivity(regions, checker.lower, checker.upper)
    labels = conn.labels
    common = sorted({int(labels[k]) for k in start} & {int(labels[k]) for k in goal})
    if not common:
        raise PlanError(
            f"the start (in regions {start}, component {sorted({int(labels[k]) for k in start})}) "
            f"and the goal (in regions {goal}, component {sorted({int(labels[k]) for k in goal})}) "
            f"lie in different components of the overlap graph ({conn.num_components} "
            "components): no path through the regions joins them"
        )
    members = [int(k) for k in np.flatnonzero(labels == common[0])]
    sub = conn.graph[members][:, members].tocoo()
    return members, [(int(i), int(j)) for i, j in zip(sub.row, sub.col)]


def _solve_gcs(regions: list[Region], edges, q0, q1, checker, options: PlanOptions):
    """Drake's GCS on ``regions`` with ``edges``: (trajectory, solve seconds)."""
    try:
        from pydrake.geometry.optimization import GraphOfConvexSetsOptions, HPolyhedron, Point
        from pydrake.planning import GcsTrajectoryOptimization
    except ImportError:
        raise InputError("vcc plan needs Drake: install it with: pip install 'vcc-pipeline[drake]'") from None
    import logging

    drake_log = logging.getLogger("drake")
    if drake_log.getEffectiveLevel() < logging.WARNING and not logging.getLogger().isEnabledFor(
        logging.WARNING
    ):
        drake_log.setLevel(logging.WARNING)  # Drake's INFO lines only with vcc -v
    n = q0.shape[0]
    gcs = GcsTrajectoryOptimization(n)
    sets: list = [HPolyhedron(r.A, r.b) for r in regions]  # type: ignore[arg-type]
    main = gcs.AddRegions(sets, edges, order=options.order, h_min=0.0, h_max=20.0, name="regions")
    source = gcs.AddRegions([Point(q0)], order=0, name="start")
    target = gcs.AddRegions([Point(q1)], order=0, name="goal")
    gcs.AddEdges(source, main)
    gcs.AddEdges(main, target)
    speed = np.asarray(checker.upper, float) - np.asarray(checker.lower, float)
    gcs.AddVelocityBounds(-speed, speed)  # the whole box in one second per coordinate
    gcs.AddPathLengthCost()
    gcs.AddTimeCost(1e-3)
    opts = GraphOfConvexSetsOptions()
    opts.convex_relaxation = True
    opts.max_rounded_paths = options.max_rounded_paths
    opts.preprocessing = options.preprocessing
    t0 = time.perf_counter()
    traj, result = gcs.SolvePath(source, target, opts)
    elapsed = time.perf_counter() - t0
    if not result.is_success():
        raise PlanError(
            f"GCS found no path through the {len(regions)} regions ({result.get_solution_result()})"
        )
    return traj, elapsed


def _shrink(region: Region, margin: float) -> Region:
    """The points of ``region`` at least ``margin`` inside each of its faces."""
    return Region(region.A, region.b - margin * np.linalg.norm(region.A, axis=1))


def dense_check(path: np.ndarray, checker: CollisionChecker) -> list[int]:
    """Indices ``i`` where ``path[i]`` or the segment ``path[i] -> path[i+1]`` collides."""
    bad = ~checker.check_points(path)
    if path.shape[0] > 1:
        seg = ~checker.check_segments(path[:-1], path[1:])
        bad[:-1] |= seg
    return [int(i) for i in np.flatnonzero(bad)]


def plan(
    regions: list[Region],
    q0: np.ndarray,
    q1: np.ndarray,
    checker: CollisionChecker,
    options: PlanOptions = PlanOptions(),
) -> PlanResult:
    """A trajectory from ``q0`` to ``q1`` through ``regions``, checked with ``checker``."""
    n = checker.dimension
    dims = {r.dimension for r in regions}
    if dims != {n}:
        raise InputError(f"regions of dimension {sorted(dims)} for a {n}-D scene")
    members, edges = _component(regions, checker, q0, q1)
    diag = float(np.linalg.norm(checker.upper - checker.lower))
    shrunk = [_shrink(regions[k], options.margin * diag) for k in members]
    traj, solve_s = _solve_gcs(shrunk, edges, q0, q1, checker, options)
    t_start, t_end = traj.start_time(), traj.end_time()
    coarse = np.array([traj.value(t).ravel() for t in np.linspace(t_start, t_end, 200)])
    rough = float(np.linalg.norm(np.diff(coarse, axis=0), axis=1).sum())
    step = options.check_step * diag
    count = max(2, int(np.ceil(rough / step)) * 2 + 1)
    breaks = [traj.segment(i).start_time() for i in range(traj.get_number_of_segments())]
    # the breakpoints too: between them an order-1 trajectory is exactly a straight segment
    times = np.unique(np.concatenate([np.linspace(t_start, t_end, count), breaks, [t_end]]))
    path = np.array([traj.value(t).ravel() for t in times])
    path[0], path[-1] = q0, q1
    length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    return PlanResult(
        times - t_start, path, length, solve_s, t_end - t_start, len(members), dense_check(path, checker)
    )


def write_csv(path: Path, result: PlanResult) -> None:
    """The trajectory as CSV: ``t, q0, ..., q{n-1}``, one row per dense sample."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["t", *(f"q{i}" for i in range(result.path.shape[1]))])
        for t, q in zip(result.times, result.path):
            w.writerow([repr(float(t)), *(repr(float(v)) for v in q)])


def named_configurations(config, loaded) -> dict[str, np.ndarray]:
    """The pipeline's named configurations: its sampler's seeds file, if any."""
    from .analysis import RequiredPoints
    from .context import RunContext
    from .scenes import instantiate

    sampler = instantiate(config.stages["sampler"])
    if not isinstance(sampler, RequiredPoints):
        return {}
    ctx = RunContext(config=config, checker=loaded.checker, scene=loaded.scene)
    names, points = sampler.required_points(ctx)
    return dict(zip(names, points))


def cli_main(args) -> int:
    """``vcc plan REGIONS --pipeline P --start Q0 --goal Q1 [--out CSV]``."""
    import sys

    from .config import load_pipeline
    from .results import load_regions_yaml
    from .scenes import load

    if (
        args.order < 1
        or args.max_rounded_paths < 1
        or not 0 < args.check_step < 1
        or not 0 <= args.margin < 0.1
    ):
        raise InputError(
            "--order and --max-rounded-paths must be >= 1, 0 < --check-step < 1 and 0 <= --margin < 0.1"
        )
    config = load_pipeline(args.pipeline, args.overrides)
    loaded = load(config)
    checker = loaded.checker
    try:
        regions = list(load_regions_yaml(args.regions).values())
    except FileNotFoundError:
        raise InputError(f"{args.regions}: regions file not found") from None
    except Exception as exc:
        raise InputError(f"{args.regions}: not a regions file ({type(exc).__name__}: {exc})") from None
    if not regions:
        raise InputError(f"{args.regions}: no regions")
    if {r.dimension for r in regions} != {checker.dimension}:
        raise InputError(
            f"{args.regions}: regions of dimension {sorted({r.dimension for r in regions})} "
            f"for the {checker.dimension}-D scene of {args.pipeline}"
        )
    named = named_configurations(config, loaded)
    q0 = parse_configuration(args.start, checker.dimension, "start", named)
    q1 = parse_configuration(args.goal, checker.dimension, "goal", named)
    options = PlanOptions(
        order=args.order,
        check_step=args.check_step,
        margin=args.margin,
        max_rounded_paths=args.max_rounded_paths,
    )
    try:
        result = plan(regions, q0, q1, checker, options)
    except PlanError as exc:
        print(f"vcc plan: no plan: {exc}", file=sys.stderr)
        return 1
    out = args.out or Path(args.regions).with_name("plan.csv")
    write_csv(out, result)
    print(
        f"{args.regions}: path length {result.length:.4f}, solve time {result.solve_time_s:.3f} s "
        f"(GCS over the {result.regions_used} regions of the start's component), "
        f"duration {result.duration_s:.3f} s; {result.path.shape[0]} configurations "
        f"checked with the {config.stages['visibility'].backend!r} checker; written to {out}"
    )
    if result.collisions:
        first = result.collisions[0]
        print(
            f"vcc plan: the trajectory collides at {len(result.collisions)} of its "
            f"{result.path.shape[0]} checked configurations or the segments after them, first at "
            f"t = {result.times[first]:.4f} ({result.path[first].tolist()})",
            file=sys.stderr,
        )
        return 1
    print("collision-free")
    return 0
