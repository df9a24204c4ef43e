"""Run outputs: ``regions.yaml`` (Drake's IRIS regions format) and ``summary.json``.

``regions.yaml`` is what ``pydrake.geometry.optimization.SaveIrisRegionsYamlFile``
writes and ``LoadIrisRegionsYamlFile`` reads: a map from region names to
``ambient_dimension``, ``A`` (a list of rows) and ``b``. It is emitted as plain text so
the core needs no Drake. Files are written atomically (temporary file + rename), so an
interrupted run never leaves a half-written file.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from . import __version__
from .geometry import Region
from .hookspecs import hookimpl

if TYPE_CHECKING:
    from .config import PipelineConfig
    from .runner import RunResult

__all__ = [
    "region_names",
    "regions_yaml",
    "write_regions_yaml",
    "load_regions_yaml",
    "summary_dict",
    "build_summary",
    "ResultsWriter",
    "atomic_write_text",
    "checkpoint_dict",
    "load_checkpoint",
    "write_interrupted_summary",
    "RUN_START",
    "start_run_dir",
    "load_run_state",
    "host_cpu",
]


def host_cpu() -> str:
    """This host's CPU as LLVM names it (``znver1``, ``znver5``, ``skylake-avx512``...;
    ``"unknown"`` without llvmlite). Times, and the regions' last digits, depend on it."""
    try:
        import llvmlite.binding as llvm
    except ImportError:
        return "unknown"
    return str(llvm.get_host_cpu_name())


def region_names(count: int) -> list[str]:
    width = max(4, len(str(max(count - 1, 0))))
    return [f"region_{i:0{width}d}" for i in range(count)]


def _row(values: np.ndarray) -> str:
    return "[" + ", ".join(repr(float(v)) for v in values) + "]"


def regions_yaml(regions: list[Region]) -> str:
    lines = []
    for name, r in zip(region_names(len(regions)), regions):
        lines.append(f"{name}:")
        lines.append(f"  ambient_dimension: {r.dimension}")
        if r.A.shape[0] == 0:
            lines.append("  A: []")
        else:
            lines.append("  A:")
            lines.extend(f"    - {_row(row)}" for row in r.A)
        lines.append(f"  b: {_row(r.b)}")
    return "\n".join(lines) + "\n" if lines else "{}\n"


def atomic_write_text(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_regions_yaml(path: Path, regions: list[Region]) -> None:
    atomic_write_text(Path(path), regions_yaml(regions))


def load_regions_yaml(path: Path) -> dict[str, Region]:
    """Read a regions file (ours or Drake's) into Regions, keyed by name."""
    with Path(path).open(encoding="utf-8") as fh:
        data = yaml.safe_load(fh) or {}
    out = {}
    for name, entry in data.items():
        n = int(entry["ambient_dimension"])
        A = np.asarray(entry["A"], dtype=float).reshape(-1, n)
        b = np.asarray(entry["b"], dtype=float).reshape(-1)
        out[name] = Region(A, b)
    return out


#: What the runner measures after the run (vcc_pipeline.analysis), in summary.json order.
ANALYSIS_KEYS = (
    "stopping_rule",
    "bridge",
    "prune",
    "required_points",
    "fresh_coverage",
    "stopped_short",
    "connectivity",
    "free_space_loss",
    "region_repair",
)


def build_summary(
    *,
    pipeline: dict[str, Any],
    run_id: str,
    num_regions: int,
    coverage: tuple[float | None, float | None, int | None],
    iterations: int,
    terminated_by: str,
    wall_time_s: float,
    stage_time_s: dict[str, float],
    dimension: int | None,
    backends: dict[str, dict[str, Any]],
    iteration_records: list[dict],
    warnings: list[dict],
    error: str | None = None,
    note: str | None = None,
    final_check: dict | None = None,
    analysis: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The ``summary.json`` schema, from plain values: the one builder behind
    :func:`summary_dict` (a finished run) and :func:`write_interrupted_summary` (a run
    stopped hard, from its checkpoint). ``pipeline`` is the resolved configuration;
    ``coverage`` is (fraction, lower bound, samples); ``final_check`` the run's own
    sampled collision check of its regions (None when it did not get that far);
    ``analysis`` what was measured after the run (:data:`ANALYSIS_KEYS`, each None
    when not measured: a run stopped hard, or a measure switched off)."""
    out = {
        "name": pipeline["pipeline"]["name"],
        "run_id": run_id,
        "num_regions": num_regions,
        "coverage": coverage[0],
        "coverage_lower_bound": coverage[1],
        "coverage_samples": coverage[2],
        "coverage_threshold": pipeline["pipeline"]["coverage_threshold"],
        "iterations": iterations,
        "terminated_by": terminated_by,
        "wall_time_s": wall_time_s,
        "stage_time_s": stage_time_s,
        "seed": pipeline["pipeline"]["seed"],
        "dimension": dimension,
        "pipeline": pipeline,
        "backends": backends,
        "iteration_records": iteration_records,
        "warnings": warnings,
        "final_check": final_check,
        "vcc_pipeline_version": __version__,
    }
    out.update({key: (analysis or {}).get(key) for key in ANALYSIS_KEYS})
    if error is not None:
        out["error"] = error
    if note is not None:
        out["note"] = note
    return out


def _backends(config: PipelineConfig) -> dict[str, dict[str, Any]]:
    choices = {"scene": config.scene, **config.stages}
    return {s: {"name": c.backend, "origin": c.origin} for s, c in choices.items()}


def summary_dict(
    config: PipelineConfig, result: RunResult, dimension: int, run_id: str = ""
) -> dict[str, Any]:
    """The ``summary.json`` of a run that ended (however it ended)."""
    cov = result.coverage
    out = build_summary(
        pipeline=config.resolved(),
        run_id=run_id,
        num_regions=len(result.regions),
        coverage=(None, None, None) if cov is None else (cov.fraction, cov.lower_bound, cov.num_samples),
        iterations=result.iterations,
        terminated_by=result.terminated_by,
        wall_time_s=result.wall_time_s,
        stage_time_s=result.stage_time_s,
        dimension=dimension,
        backends=_backends(config),
        iteration_records=[r.as_dict() for r in result.records],
        warnings=[w.as_dict() for w in result.warnings],
        error=result.error,
        final_check=result.final_check,
        analysis=result.analysis,
    )
    return out


CHECKPOINT = "checkpoint.json"
CHECKPOINT_VERSION = 1


def checkpoint_dict(ctx, records, regions: list[Region]) -> dict[str, Any]:
    """The state after a finished iteration: enough to resume the run exactly."""
    return {
        "version": CHECKPOINT_VERSION,
        "vcc_pipeline_version": __version__,
        "run_id": ctx.run_id,
        "source": None if ctx.config.source is None else str(ctx.config.source),
        "pipeline": ctx.config.resolved(),
        "backends": _backends(ctx.config),
        "elapsed_s": ctx.elapsed(),
        "regions": [
            {
                "A": r.A.tolist(),
                "b": r.b.tolist(),
                "seed": None if r.seed is None else np.asarray(r.seed).tolist(),
                "iteration": r.iteration,
            }
            for r in regions
        ],
        "records": [rec.as_dict() for rec in records],
        "warnings": [w.as_dict() for w in ctx.warnings],
    }


def load_checkpoint(run_dir: Path) -> tuple[dict[str, Any], Any]:
    """(checkpoint dict, RunState) from a run directory; raises InputError."""
    from .context import RunWarning
    from .errors import InputError
    from .runner import IterationRecord, RunState

    path = Path(run_dir) / CHECKPOINT
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        if data.get("version") != CHECKPOINT_VERSION:
            raise InputError(
                f"{path}: checkpoint version {data.get('version')!r} is not {CHECKPOINT_VERSION}"
            )
        regions = [
            Region(
                np.asarray(r["A"], dtype=float).reshape(len(r["b"]), -1),
                np.asarray(r["b"], dtype=float),
                seed=None if r["seed"] is None else np.asarray(r["seed"], dtype=float),
                iteration=int(r["iteration"]),
            )
            for r in data["regions"]
        ]
        records = [IterationRecord.from_dict(d) for d in data["records"]]
        warnings = [RunWarning(**w) for w in data["warnings"]]
    except FileNotFoundError:
        raise InputError(f"{path}: no checkpoint here; is {run_dir} the --out folder of a vcc run?") from None
    except (ValueError, KeyError, TypeError) as exc:
        raise InputError(f"{path}: not a readable checkpoint ({type(exc).__name__}: {exc})") from None
    stage_time: dict[str, float] = {}
    for rec in records:
        for k, v in rec.stage_time_s.items():
            stage_time[k] = stage_time.get(k, 0.0) + v
    state = RunState(
        regions=regions,
        records=records,
        warnings=warnings,
        elapsed_s=float(data["elapsed_s"]),
        stage_time_s=stage_time,
    )
    return data, state


#: the resolved pipeline, written into the output folder before any work
RUN_START = "pipeline.json"
#: what a run writes into its folder (removed when a new run starts there)
RUN_FILES = (RUN_START, CHECKPOINT, "summary.json", "regions.yaml")


def _remove_partial(run_dir: Path) -> None:
    """Temporary files an atomic write left behind when its process was killed."""
    for name in RUN_FILES:
        for tmp in run_dir.glob(f".{name}.*.tmp"):
            tmp.unlink(missing_ok=True)


def start_run_dir(run_dir: Path, config: PipelineConfig, run_id: str) -> None:
    """Before any work: clear an earlier run's files from ``run_dir`` and write the
    resolved pipeline, so that a run killed before its first checkpoint resumes from
    the beginning. ``pipeline.json`` goes first and is written last: a folder without
    it holds no part of this run."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    _remove_partial(run_dir)
    for name in RUN_FILES:
        (run_dir / name).unlink(missing_ok=True)
    start = {
        "version": CHECKPOINT_VERSION,
        "vcc_pipeline_version": __version__,
        "run_id": run_id,
        "source": None if config.source is None else str(config.source),
        "pipeline": config.resolved(),
    }
    atomic_write_text(run_dir / RUN_START, json.dumps(start, indent=2) + "\n")


def _holds(run_dir: Path) -> str:
    if not run_dir.is_dir():
        return f"{run_dir} does not exist" if not run_dir.exists() else f"{run_dir} is not a folder"
    names = sorted(p.name for p in run_dir.iterdir())
    return f"{run_dir} is empty" if not names else f"{run_dir} holds only {', '.join(names)}"


def load_run_state(run_dir: Path) -> tuple[dict[str, Any], Any]:
    """What ``vcc run --resume`` continues: (checkpoint dict, RunState) after a finished
    iteration, or (``pipeline.json`` dict, None) for a run killed before its first
    checkpoint (it starts again from the beginning). Raises InputError naming the
    folder and what it lacks."""
    from .errors import InputError

    run_dir = Path(run_dir)
    if run_dir.is_dir():
        _remove_partial(run_dir)
    if (run_dir / CHECKPOINT).exists():
        return load_checkpoint(run_dir)
    path = run_dir / RUN_START
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        if data.get("version") != CHECKPOINT_VERSION:
            raise InputError(f"{path}: version {data.get('version')!r} is not {CHECKPOINT_VERSION}")
        if not isinstance(data.get("pipeline"), dict) or not isinstance(data.get("run_id"), str):
            raise KeyError("run_id" if isinstance(data.get("pipeline"), dict) else "pipeline")
    except (FileNotFoundError, NotADirectoryError):
        raise InputError(
            f"{run_dir / CHECKPOINT}: no checkpoint here, nor the {RUN_START} a run writes before "
            f"any work ({_holds(run_dir)}); is {run_dir} the --out folder of a vcc run? "
            "Start the run again with: vcc run PIPELINE --out " + str(run_dir)
        ) from None
    except (ValueError, KeyError, TypeError, AttributeError) as exc:
        raise InputError(f"{path}: not a readable run start ({type(exc).__name__}: {exc})") from None
    return data, None


def write_interrupted_summary(run_dir: Path) -> bool:
    """Mark a run that is being stopped hard as interrupted, from its last checkpoint.

    Used when a stage does not return in time after SIGINT/SIGTERM. Returns False when
    there is no checkpoint yet (nothing finished)."""
    path = Path(run_dir) / CHECKPOINT
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    records = data["records"]
    last = records[-1] if records else {}
    pipeline = data["pipeline"]
    # checkpoints written before they held the backends: names only
    backends = data.get("backends") or {
        stage: {"name": table["backend"], "origin": None}
        for stage, table in pipeline.items()
        if isinstance(table, dict) and "backend" in table
    }
    summary = build_summary(
        pipeline=pipeline,
        run_id=data["run_id"],
        num_regions=len(data["regions"]),
        coverage=(last.get("coverage"), last.get("coverage_lower_bound"), last.get("coverage_samples")),
        iterations=len(records),
        terminated_by="interrupted",
        wall_time_s=data["elapsed_s"],
        stage_time_s={
            k: sum(r["stage_time_s"].get(k, 0.0) for r in records)
            for k in (records[0]["stage_time_s"] if records else {})
        },
        dimension=len(data["regions"][0]["A"][0]) if data["regions"] else None,
        backends=backends,
        iteration_records=records,
        warnings=data["warnings"],
        note="stopped while a stage was running; results are those of the last finished iteration",
    )
    atomic_write_text(Path(run_dir) / "summary.json", json.dumps(summary, indent=2) + "\n")
    return True


class ResultsWriter:
    """Observer that writes ``regions.yaml`` and ``checkpoint.json`` after every
    iteration and ``regions.yaml`` + ``summary.json`` when the run ends."""

    def __init__(self, out_dir: Path, records: list | None = None) -> None:
        self.out_dir = Path(out_dir)
        self._records = list(records or [])

    @hookimpl
    def vcc_run_start(self, ctx):
        self.out_dir.mkdir(parents=True, exist_ok=True)

    @hookimpl
    def vcc_iteration_end(self, ctx, record, regions):
        write_regions_yaml(self.out_dir / "regions.yaml", regions)
        self._records.append(record)
        state = checkpoint_dict(ctx, self._records, regions)
        atomic_write_text(self.out_dir / CHECKPOINT, json.dumps(state) + "\n")

    @hookimpl
    def vcc_run_end(self, ctx, result):
        write_regions_yaml(self.out_dir / "regions.yaml", result.regions)
        summary = summary_dict(ctx.config, result, ctx.dimension, ctx.run_id)
        atomic_write_text(self.out_dir / "summary.json", json.dumps(summary, indent=2) + "\n")
