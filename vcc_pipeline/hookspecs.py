"""Hook specifications, grouped by phase.

Registration hooks are called once per process on every discovered plugin module.
Stage hooks are called by the runner once per Algorithm-1 iteration on a fresh
PluginManager holding the run's chosen backend for each stage (exactly one answers each
stage hook) and the run's observers. Lifecycle hooks are for observers.

Observers watch a stage by wrapping its hook with ``@hookimpl(wrapper=True)``: a
generator that runs code before the stage, receives the result from ``yield`` and must
return it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import pluggy

if TYPE_CHECKING:
    import numpy as np
    import scipy.sparse as sp

    from .backends import Backend
    from .context import RunContext
    from .geometry import CoverageEstimate, Ellipsoid, Region
    from .runner import IterationRecord, RunResult

PROJECT = "vcc_pipeline"

hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)


# -- registration --------------------------------------------------------------------
@hookspec
def vcc_register_backends() -> list[Backend]:
    """Declare the backends this plugin module provides.

    Called once when plugins are discovered, on every module loaded from the
    ``vcc_pipeline`` entry-point group (built-ins included). Returns a list of
    :class:`~vcc_pipeline.backends.Backend` declarations (stage, name, factory,
    parameter schema, requirements) and :class:`~vcc_pipeline.backends.Tracer`
    declarations (observers switched on from ``[trace]``). A (stage, name) pair, or a
    tracer name, declared twice is an error.
    """


# -- stages, in Algorithm-1 order ------------------------------------------------------
@hookspec(firstresult=True)
def vcc_sample(ctx: RunContext, regions: list[Region]) -> np.ndarray:
    """Sample configurations for this iteration's visibility graph.

    Receives the run context and the regions found so far. Returns free configurations
    not inside any region, a float64 array of shape (K, n); fewer than K rows when the
    uncovered free space is too hard to hit. Called first in every iteration.
    """


@hookspec(firstresult=True)
def vcc_visibility_graph(ctx: RunContext, points: np.ndarray) -> sp.csr_array:
    """Build the visibility graph of the sampled configurations.

    Receives the (K, n) samples. Returns a symmetric boolean ``scipy.sparse`` K x K
    matrix with an empty diagonal: entry (i, j) is true when the straight segment
    between points i and j is collision-free. Called after ``vcc_sample``.
    """


@hookspec(firstresult=True)
def vcc_clique_cover(ctx: RunContext, graph: sp.csr_array, points: np.ndarray) -> list[np.ndarray]:
    """Cover the visibility graph with cliques.

    Receives the graph and the points it was built on. Returns a list of integer index
    arrays, each a clique of at least ``min_clique_size`` vertices (a truncated cover:
    vertices may stay uncovered). Called after ``vcc_visibility_graph``.
    """


@hookspec(firstresult=True)
def vcc_fit_ellipsoids(ctx: RunContext, points: np.ndarray, cliques: list[np.ndarray]) -> list[Ellipsoid]:
    """Summarise each clique with an ellipsoid whose centre is collision-free.

    Receives the iteration's points and cliques. Returns one
    :class:`~vcc_pipeline.geometry.Ellipsoid` per clique, in the same order, with
    ``clique`` set. Called after ``vcc_clique_cover``.
    """


@hookspec(firstresult=True)
def vcc_inflate(
    ctx: RunContext, ellipsoids: list[Ellipsoid], points: np.ndarray, regions: list[Region]
) -> list[Region]:
    """Grow one convex region around each ellipsoid.

    Receives the ellipsoids, the iteration's points (the cliques index into them) and
    the regions found in earlier iterations. Returns the new regions; a clique that
    cannot be inflated is reported with ``ctx.warn`` and left out. Called after
    ``vcc_fit_ellipsoids``.
    """


@hookspec(firstresult=True)
def vcc_check_coverage(ctx: RunContext, regions: list[Region]) -> CoverageEstimate:
    """Estimate how much of C-free the regions cover.

    Receives all regions so far. Returns a
    :class:`~vcc_pipeline.geometry.CoverageEstimate`; the run stops when its
    ``satisfied`` is true. Called before the first iteration and after every
    ``vcc_inflate``.
    """


# -- run lifecycle ---------------------------------------------------------------------
@hookspec
def vcc_run_start(ctx: RunContext) -> None:
    """Called once after the scene is loaded and before the first coverage check."""


@hookspec
def vcc_iteration_end(ctx: RunContext, record: IterationRecord, regions: list[Region]) -> None:
    """Called after every iteration with its record (sizes, coverage, stage times)
    and all regions so far."""


@hookspec
def vcc_run_end(ctx: RunContext, result: RunResult) -> None:
    """Called once when the run stops, however it stops, with the final result."""


# -- studies ---------------------------------------------------------------------------
if TYPE_CHECKING:
    from pathlib import Path

    from .study import Study, StudyRun


@hookspec
def vcc_study_end(study: Study, runs: list[StudyRun], out_dir: Path) -> Path | None:
    """Called once by ``vcc ablate`` after a study's runs are done and its
    ``results.csv`` and ``results.md`` are written, on every registered plugin module.

    Receives the validated :class:`~vcc_pipeline.study.Study` (``study.tracer`` is the
    name of the tracer its runs were traced with, or None), its finished runs in plan
    order (:class:`~vcc_pipeline.study.StudyRun`: ``variant``, ``seed``, ``run_id``,
    ``run_dir``, ``summary``, ``trace``) and the study's output folder. Returns the path
    of a file it wrote for the whole study (a combined recording, for one), or None.
    Each plugin is called on its own: one that raises is reported, the others still run.
    """
