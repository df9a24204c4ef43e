"""Declares the ``rerun`` tracer to vcc-pipeline (entry point ``rerun = vcc_rerun.plugin``)
and writes a study's combined recording (``vcc_study_end``).

Importing this module does not import the Rerun SDK: the tracer class is loaded when a
run switches it on, the recording writer when a study traced with it ends.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import vcc_pipeline
from vcc_pipeline import ConfigError, Tracer, param

__all__ = ["RerunParams", "make_tracer", "vcc_register_backends", "vcc_study_end"]

NAME = "rerun"
#: the combined recording of a study, in its output folder
STUDY_RECORDING = "ablation.rrd"


@dataclass(frozen=True)
class RerunParams:
    """The ``[trace]`` keys of the Rerun tracer."""

    rerun: Path | None = param(
        None,
        "write a Rerun recording of the run to this .rrd file ('{run_id}' and '{name}' "
        "in the path are replaced by the run id and the pipeline name); no trace when unset",
    )
    rerun_max_edges: int = param(
        2000, "visibility edges drawn per iteration (an even subsample of the graph; 0: none)", ge=0
    )
    rerun_axes: tuple[int, ...] = param(
        (0, 1, 2),
        "the configuration coordinates drawn in the C-space view when n > 3 (three "
        "distinct indices); scenes with n <= 3 are drawn whole",
        ge=0,
    )
    rerun_regions: bool = param(True, "draw the new regions as meshes (vertex enumeration per region)")
    rerun_obstacles: bool = param(True, "draw the obstacles of polytope scenes (once, at the start)")

    def __post_init__(self) -> None:
        axes = self.rerun_axes
        if len(axes) != 3 or len(set(axes)) != 3:
            raise ConfigError(
                "expected three distinct coordinate indices",
                key="trace.rerun_axes",
                value=list(axes),
                allowed="an array of 3 distinct integers >= 0, e.g. [0, 1, 2]",
            )


def make_tracer(params: RerunParams):
    """The tracer object for one run (imports the Rerun SDK)."""
    try:
        from .tracer import RerunTracer
    except ImportError as exc:  # rerun-sdk missing or broken
        raise vcc_pipeline.PluginError(
            f"the rerun tracer needs the Rerun SDK: {exc}; install it with: pip install rerun-sdk"
        ) from exc
    return RerunTracer(params)


@vcc_pipeline.hookimpl
def vcc_register_backends():
    return [
        Tracer(
            name=NAME,
            factory=make_tracer,
            params=RerunParams,
            needs=("rerun",),
            extra="rerun",
            description="a Rerun recording (.rrd) of each run: samples, visibility edges, "
            "cliques, ellipsoids, regions and obstacles in C-space, metrics/ time series "
            "and the warnings, on the 'iteration' and 'wall_time' timelines",
            suffix=".rrd",
        )
    ]


@vcc_pipeline.hookimpl
def vcc_study_end(study, runs, out_dir):
    """Write ``OUT/ablation.rrd`` (every run's coverage and region count side by side)
    for a study traced with the ``rerun`` tracer; other studies: nothing (None)."""
    if study.tracer != NAME:
        return None
    try:
        from .ablation import write_study_recording
    except ImportError as exc:
        raise vcc_pipeline.PluginError(
            f"no combined {STUDY_RECORDING}: it needs the Rerun SDK ({exc}); "
            "install it with: pip install rerun-sdk"
        ) from exc
    return write_study_recording(Path(out_dir) / STUDY_RECORDING, study, runs, Path(out_dir) / "results.md")
