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
from .hookspecs import hookimpl

if TYPE_CHECKING:
    from .config import PipelineConfig
    from .runner import RunResult

from .geometry import Region

__all__ = [
    "region_names",
    "regions_yaml",
    "write_regions_yaml",
    "load_regions_yaml",
    "summary_dict",
    "ResultsWriter",
    "atomic_write_text",
]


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


def summary_dict(
    config: PipelineConfig, result: RunResult, dimension: int, run_id: str = ""
) -> dict[str, Any]:
    cov = result.coverage
    out = {
        "name": config.name,
        "run_id": run_id,
        "num_regions": len(result.regions),
        "coverage": None if cov is None else cov.fraction,
        "coverage_lower_bound": None if cov is None else cov.lower_bound,
        "coverage_samples": None if cov is None else cov.num_samples,
        "coverage_threshold": config.coverage_threshold,
        "iterations": result.iterations,
        "terminated_by": result.terminated_by,
        "wall_time_s": result.wall_time_s,
        "stage_time_s": result.stage_time_s,
        "seed": config.seed,
        "dimension": dimension,
        "pipeline": config.resolved(),
        "backends": {s: {"name": c.backend, "origin": c.origin} for s, c in config.stages.items()},
        "iteration_records": [r.as_dict() for r in result.records],
        "warnings": [w.as_dict() for w in result.warnings],
        "vcc_pipeline_version": __version__,
    }
    if result.error is not None:
        out["error"] = result.error
    return out


class ResultsWriter:
    """Observer that writes ``regions.yaml`` after every iteration and
    ``regions.yaml`` + ``summary.json`` when the run ends."""

    def __init__(self, out_dir: Path) -> None:
        self.out_dir = Path(out_dir)

    @hookimpl
    def vcc_run_start(self, ctx):
        self.out_dir.mkdir(parents=True, exist_ok=True)

    @hookimpl
    def vcc_iteration_end(self, ctx, record, regions):
        write_regions_yaml(self.out_dir / "regions.yaml", regions)

    @hookimpl
    def vcc_run_end(self, ctx, result):
        write_regions_yaml(self.out_dir / "regions.yaml", result.regions)
        summary = summary_dict(ctx.config, result, ctx.dimension, ctx.run_id)
        atomic_write_text(self.out_dir / "summary.json", json.dumps(summary, indent=2) + "\n")
