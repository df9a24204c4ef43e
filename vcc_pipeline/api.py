"""The Python API: load a pipeline, run it, verify and use its regions.

::

    from vcc_pipeline import api

    pipe = api.load("pipelines/flipper3.toml", {"sampler.num_samples": 200})
    result = pipe.run(out="runs/flipper3")       # a RunResult; the folder as `vcc run`
    report = pipe.verify(result.regions)          # as `vcc verify`, as a dict
    pipe.check_path(waypoints).free               # with the run's own collision checker

The scene and its checker come from :func:`vcc_pipeline.scenes.load`, the path every
command uses, and are loaded once per :class:`Pipeline` (on first use).
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .capabilities import ConvexObstacles, ConvexScene
from .checker import CollisionChecker
from .config import PipelineConfig, _read_toml, apply_overrides, load_pipeline, validate_pipeline
from .geometry import Region
from .results import load_regions_yaml
from .runner import Run, RunResult
from .scenes import LoadedScene
from .scenes import load as load_scene

__all__ = ["Pipeline", "PathCheck", "load", "load_regions"]


def load(
    path: str | Path, overrides: Mapping[str, Any] | Iterable[str] | None = None, *, seed: int | None = None
) -> Pipeline:
    """Read and validate a pipeline file (raises ConfigError naming the file and key).

    ``overrides``: ``{"sampler.num_samples": 200}`` (dotted keys, Python values, as
    :func:`vcc_pipeline.config.apply_overrides` sets them), or ``--set`` strings such as
    ``["sampler.num_samples=200"]``. Relative paths in overrides resolve against the
    current directory, as on the command line."""
    path = Path(path)
    if overrides is None or isinstance(overrides, str) or not isinstance(overrides, Mapping):
        texts = [overrides] if isinstance(overrides, str) else list(overrides or ())
        return Pipeline(load_pipeline(path, texts, seed=seed))
    values = {key: _plain(value) for key, value in overrides.items()}
    data = apply_overrides(_read_toml(path), values, file=path)
    if seed is not None and isinstance(data.setdefault("pipeline", {}), dict):
        data["pipeline"]["seed"] = seed
    return Pipeline(validate_pipeline(data, file=path, cwd_keys=frozenset(values)))


def load_regions(path: str | Path) -> dict[str, Region]:
    """The regions of a ``regions.yaml`` (ours or Drake's), keyed by name, in file order."""
    return load_regions_yaml(Path(path))


@dataclass(frozen=True)
class PathCheck:
    """The result of :meth:`Pipeline.check_path`: ``free`` is true when every segment
    between consecutive ``points`` is collision-free; ``colliding`` lists the indices
    of the segments that are not (segment ``i`` joins ``points[i]`` and ``points[i+1]``)."""

    free: bool
    points: np.ndarray
    colliding: np.ndarray


class Pipeline:
    """A validated pipeline (``config``) with its scene and collision checker."""

    def __init__(self, config: PipelineConfig) -> None:
        self.config = config
        self._loaded: LoadedScene | None = None

    def __repr__(self) -> str:
        return f"Pipeline({self.config.name!r}, scene={str(self.config.scene_file)!r})"

    @property
    def loaded(self) -> LoadedScene:
        """The scene and checker (:func:`vcc_pipeline.scenes.load`, once)."""
        if self._loaded is None:
            self._loaded = load_scene(self.config)
        return self._loaded

    @property
    def scene(self) -> Any:
        """The scene backend's object (e.g. a robot scene: file, options, DOFs)."""
        return self.loaded.scene

    @property
    def checker(self) -> CollisionChecker:
        """The run's collision checker (the visibility backend's)."""
        return self.loaded.checker

    def run(self, out: str | Path | None = None, observers: Iterable[object] = ()) -> RunResult:
        """Run the pipeline; with ``out``, write the folder ``vcc run --out`` writes
        (regions.yaml, checkpoint.json, summary.json)."""
        from .results import ResultsWriter

        extra = list(observers)
        if out is not None:
            extra.append(ResultsWriter(Path(out)))
        run_id = Path(out).name if out is not None else None
        return Run(self.config, extra, checker=self.checker, scene=self.scene, run_id=run_id).execute()

    def verify(
        self,
        regions: Mapping[str, Region] | Sequence[Region] | str | Path,
        *,
        samples: int = 10000,
        region_samples: int = 1000,
        confidence: float = 0.95,
        seed: int = 0,
        checker: str = "exact",
    ) -> dict:
        """``vcc verify`` as a dict: coverage of C-free with an interval, and each
        region's collision fraction (regions: a list, a name -> Region dict or a file).
        ``checker``: ``"exact"`` (the exact counterpart of a conservative visibility
        checker, e.g. drake for spheres) or ``"run"`` (the pipeline's own); the report's
        ``checker`` names the one used."""
        from .verify import VerifyOptions, coverage_sampler, verify_checker, verify_regions

        options = VerifyOptions(samples, region_samples, confidence, seed)
        used, name = verify_checker(self.config, self.scene, checker, own=self.checker)
        sampler = coverage_sampler(self.config, used, name)
        report = verify_regions(_named(regions), sampler, options, collision_checker=used)
        return {**report, "checker": name, "run_checker": self.config.stages["visibility"].backend}

    def check_points(self, configurations: np.ndarray) -> np.ndarray:
        """Boolean mask (N,) of the configurations (N, n) that are collision-free."""
        return self.checker.check_points(configurations)

    def check_segments(self, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
        """Boolean mask (M,) of the straight segments ``starts[i] -> ends[i]`` that are free."""
        return self.checker.check_segments(starts, ends)

    def check_path(self, path: Any, samples: int = 200) -> PathCheck:
        """Check a path with the run's checker: waypoints (N, n), checked segment by
        segment, or a trajectory with ``value(t)``, ``start_time()`` and ``end_time()``
        (e.g. Drake's), sampled at ``samples + 1`` evenly spaced times."""
        points = _path_points(path, samples, self.checker.dimension)
        free = self.checker.check_segments(points[:-1], points[1:])
        return PathCheck(bool(free.all()), points, np.flatnonzero(~free))

    def describe(self, samples: int = 1000, seed: int = 0) -> dict:
        """What ``vcc validate`` prints: the DOFs and limits (or the dimension's bounds),
        links and obstacles, the collision-free share of the box from ``samples`` draws
        (for a conservative checker also its exact view's share on the same draws and
        the ``free_space_loss`` between them), measured check rates and the time they
        give for one iteration's graph."""
        return describe_pipeline(self.config, self.loaded, samples=samples, seed=seed)


def _named(regions) -> dict[str, Region]:
    if isinstance(regions, (str, Path)):
        return load_regions(regions)
    if isinstance(regions, Mapping):
        return dict(regions)
    from .results import region_names

    regions = list(regions)
    return dict(zip(region_names(len(regions)), regions))


def _path_points(path: Any, samples: int, n: int) -> np.ndarray:
    if hasattr(path, "value") and hasattr(path, "start_time") and hasattr(path, "end_time"):
        times = np.linspace(path.start_time(), path.end_time(), samples + 1)
        pts = np.array([np.asarray(path.value(t), dtype=float).reshape(-1) for t in times])
    else:
        pts = np.asarray(path, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != n or pts.shape[0] < 2:
        raise ValueError(f"expected a path of at least 2 configurations of shape (N, {n}), got {pts.shape}")
    return pts


def _plain(value: Any) -> Any:
    """A pipeline value from a Python one: paths as strings, numpy values as Python's."""
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, (np.ndarray, np.generic)):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


# -- what `vcc validate` tells ---------------------------------------------------------
#: seconds spent measuring each of the segment and the visibility-graph rates
RATE_BUDGET_S = 0.3


def describe_pipeline(
    config: PipelineConfig, loaded: LoadedScene, samples: int = 1000, seed: int = 0
) -> dict:
    """The facts :meth:`Pipeline.describe` returns (see there)."""
    checker, scene = loaded.checker, loaded.scene
    out: dict[str, Any] = {
        "name": config.name,
        "scene_file": str(config.scene_file),
        "dimension": checker.dimension,
    }
    out.update(_scene_facts(checker, scene))
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0xDE5C]))
    box = rng.uniform(checker.lower, checker.upper, size=(samples, checker.dimension))
    checker.check_points(box[:8])  # warm-up: first calls may build caches or compile
    t0 = time.perf_counter()
    free = checker.check_points(box)
    dt = time.perf_counter() - t0
    out.update(
        free_fraction=float(free.mean()),
        free_samples=samples,
        free_time_s=dt,
        point_checks_per_s=samples / max(dt, 1e-9),
    )
    out.update(_against_exact_view(config, loaded, box, free))
    out.update(_segment_rate(checker, box[free], rng))
    k = getattr(config.stages["sampler"].params, "num_samples", None)
    out.update(_graph_rate(checker, box[free], k, out["segment_checks_per_s"]))
    out.update(_iteration_estimate(config, out))
    return out


def _against_exact_view(
    config: PipelineConfig, loaded: LoadedScene, box: np.ndarray, free: np.ndarray
) -> dict:
    """For a conservative checker (its backend declares an exact view: ``spheres`` ->
    ``drake``), the view's answers on the same samples: its free share, the share of
    its free samples the run's checker gives up, and the samples the run's checker
    calls free that collide (0 for a sound checker). None values without a view or
    when the view's library is missing."""
    from .scenes import build_checker

    name = config.stages["visibility"].registered.spec.exact_view
    out: dict[str, Any] = {"exact_view": name, "exact_free_fraction": None, "free_space_loss": None}
    out["unsound_samples"] = None
    if name is None:
        return out
    choice = config.choice("visibility", name)
    if choice.registered.spec.missing_modules():
        return out
    exact = np.asarray(build_checker(config, loaded.scene, choice).check_points(box), dtype=bool)
    out.update(
        exact_free_fraction=float(exact.mean()),
        free_space_loss=float((exact & ~free).sum() / max(int(exact.sum()), 1)),
        unsound_samples=int((free & ~exact).sum()),
    )
    return out


def _scene_facts(checker: CollisionChecker, scene: Any) -> dict:
    """DOF names and limits, links and obstacles, from what the scene and checker offer."""
    dofs = getattr(checker, "dof_names", None) or getattr(scene, "dof_names", None)
    facts: dict[str, Any] = {
        "dof_names": list(dofs) if dofs else None,
        "lower": np.asarray(checker.lower, dtype=float).tolist(),
        "upper": np.asarray(checker.upper, dtype=float).tolist(),
        "links": None,
        "boxes": None,
        "obstacles": None,
    }
    links = getattr(scene, "links", None)
    if links:
        facts["links"] = [str(link) for link in links]
    boxes = getattr(getattr(scene, "options", None), "boxes", None)
    if boxes is not None:
        facts["boxes"] = len(boxes)
    if isinstance(scene, ConvexScene):
        facts["obstacles"] = len(scene.obstacles)
    elif isinstance(checker, ConvexObstacles):
        facts["obstacles"] = len(checker.convex_obstacles(padded=False))
    return facts


def _segment_rate(checker: CollisionChecker, free: np.ndarray, rng: np.random.Generator) -> dict:
    """Segment checks per second on random pairs of free points (as the graph checks),
    on batches that double until :data:`RATE_BUDGET_S` is spent."""
    if free.shape[0] < 2:
        return {"segment_checks_per_s": None, "segments_timed": 0}
    checker.check_segments(free[:1], free[1:2])  # warm-up: compiling is not the rate
    done, spent, batch = 0, 0.0, 16
    while spent < RATE_BUDGET_S and batch <= 1 << 14:
        i = rng.integers(0, free.shape[0], size=batch)
        j = rng.integers(0, free.shape[0], size=batch)
        t0 = time.perf_counter()
        checker.check_segments(free[i], free[j])
        spent += time.perf_counter() - t0
        done += batch
        batch *= 2
    return {"segment_checks_per_s": done / max(spent, 1e-9), "segments_timed": done}


def _graph_rate(
    checker: CollisionChecker, free: np.ndarray, k: int | None, segment_rate: float | None
) -> dict:
    """Pairs per second of the checker's own visibility graph (what the visibility
    stage runs; some checkers cull far better than pair by pair), on 8 to 32 free points
    (as many as the segment rate says fit :data:`RATE_BUDGET_S`), then twice as many
    while under it and up to K: the rate of the largest."""
    count = 32
    while count > 8 and segment_rate and count * (count - 1) / 2 / segment_rate > RATE_BUDGET_S:
        count //= 2
    spent, rate, timed = 0.0, None, 0
    if free.shape[0] >= 2:
        checker.visibility_graph(free[:2])  # warm-up, as for the segments
    while count <= free.shape[0] and spent < RATE_BUDGET_S:
        pts = free[:count]
        t0 = time.perf_counter()
        checker.visibility_graph(pts)
        dt = time.perf_counter() - t0
        spent += dt
        rate, timed = count * (count - 1) / 2 / max(dt, 1e-9), count
        if k is not None and count >= k:
            break
        count = min(2 * count, k) if k is not None else 2 * count
    return {"graph_pairs_per_s": rate, "graph_points_timed": timed}


def _iteration_estimate(config: PipelineConfig, facts: dict) -> dict:
    """Seconds one iteration spends sampling K free points and checking K(K-1)/2 pairs,
    at the measured rates (the graph's own where measured; the clique cover and the
    inflation are not included)."""
    k = getattr(config.stages["sampler"].params, "num_samples", None)
    out: dict[str, Any] = {"num_samples": k, "pairs": None, "sampling_s": None, "visibility_s": None}
    if k is None:
        return out
    out["pairs"] = k * (k - 1) // 2
    if facts["free_fraction"] > 0:
        out["sampling_s"] = k / facts["free_fraction"] / facts["point_checks_per_s"]
    rate = facts["graph_pairs_per_s"] or facts["segment_checks_per_s"]
    if rate:
        out["visibility_s"] = out["pairs"] / rate
    return out
