"""The ``rerun`` tracer: one Rerun recording (.rrd) per run, written without a viewer.

An observer: it wraps the stage hooks (``@hookimpl(wrapper=True)``) and uses the
lifecycle hooks; no stage knows about it. What it logs (entity paths):

============================  ==========================================================
``cspace/domain``             the configuration box (static)
``cspace/obstacles``          the obstacles of a polytope scene, one mesh (static)
``cspace/samples``            the iteration's sampled configurations
``cspace/edges``              visibility edges, at most ``rerun_max_edges`` (a subsample)
``cspace/cliques``            the clique members, one colour per clique
``cspace/ellipsoids``         one ellipsoid per clique, in the clique's colour
``cspace/regions/rNNNN``      each region as a mesh, logged at the end of its iteration
``metrics/...``               scalars: coverage, coverage_lower_bound, coverage_threshold,
                              regions, samples, edges, cliques/*, stage_time_s/<stage>,
                              collision_checks/{points,segments}; at the end
                              fresh_coverage, components, largest_component_coverage
                              (and ``component`` on each region's entity)
``log``                       text log: run start and end, every ``ctx.warn`` warning
``pipeline``                  the resolved pipeline as a text document (static)
============================  ==========================================================

Timelines: ``iteration`` (a sequence: 0 is the state before the first iteration, k the
k-th iteration, 1-based, and the coverage after it) and ``wall_time`` (the run's elapsed
time). Scenes with n > 3 are drawn projected onto ``rerun_axes``.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
import scipy.sparse as sp

from vcc_pipeline import ConfigError, hookimpl

from .geometry import ellipsoid_frame, lift, palette, polytope_mesh, vertices_mesh, view_axes

log = logging.getLogger("vcc_pipeline.rerun")

__all__ = ["RerunTracer", "recording_path", "blueprint"]

_STAGES = ("sampler", "visibility", "clique_cover", "ellipsoid", "inflator", "coverage")
_SAMPLE_COLOR = (150, 150, 150, 255)
_EDGE_COLOR = (90, 140, 220, 70)
_OBSTACLE_COLOR = (110, 90, 80, 255)


def recording_path(template: Path, run_id: str, name: str) -> Path:
    """The .rrd path of a run: ``{run_id}`` and ``{name}`` in ``template`` replaced."""
    text = str(template)
    if "{" in text:
        text = text.replace("{run_id}", run_id).replace("{name}", name)
    return Path(text)


def blueprint(
    dimension: int, lower: np.ndarray | None = None, upper: np.ndarray | None = None
) -> rrb.Blueprint:
    """The default layout: the C-space view on the left; on the right the metrics (tabs
    of time series) above the text log."""
    eye = None
    if dimension == 2 and lower is not None and upper is not None:
        mid = (np.asarray(lower[:2]) + np.asarray(upper[:2])) / 2
        size = float(np.max(np.asarray(upper[:2]) - np.asarray(lower[:2])))
        eye = rrb.EyeControls3D(
            position=[float(mid[0]), float(mid[1]), 1.6 * size],
            look_target=[float(mid[0]), float(mid[1]), 0.0],
            eye_up=[0.0, 1.0, 0.0],
        )
    title = "C-space" if dimension <= 3 else "C-space (projected)"
    space = rrb.Spatial3DView(origin="cspace", name=f"{title} ({dimension}-D)", eye_controls=eye)
    series = rrb.Tabs(
        rrb.TimeSeriesView(
            origin="metrics",
            name="coverage",
            contents=["metrics/coverage", "metrics/coverage_lower_bound", "metrics/coverage_threshold"],
        ),
        rrb.TimeSeriesView(origin="metrics", name="regions", contents=["metrics/regions"]),
        rrb.TimeSeriesView(origin="metrics/stage_time_s", name="stage time (s)"),
        rrb.TimeSeriesView(origin="metrics/cliques", name="cliques"),
        rrb.TimeSeriesView(
            origin="metrics",
            name="samples, edges",
            contents=["metrics/samples", "metrics/edges"],
        ),
        rrb.TimeSeriesView(origin="metrics/collision_checks", name="collision checks"),
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            space,
            rrb.Vertical(series, rrb.TextLogView(origin="log", name="log"), row_shares=[2, 1]),
            column_shares=[3, 2],
        ),
        collapse_panels=False,
    )


class RerunTracer:
    """Writes one recording per run: application id = pipeline name, recording id =
    run id, saved to the ``rerun`` path of :class:`~vcc_rerun.plugin.RerunParams`."""

    def __init__(self, params) -> None:
        self.params = params
        self.rec: rr.RecordingStream | None = None
        self.path: Path | None = None
        self.axes: tuple[int, ...] = ()
        self._in_iteration = False
        self._warned = 0
        self._points: np.ndarray | None = None
        self._colors: np.ndarray | None = None
        self._checks = (0, 0)
        self._region_count = 0
        self._ellipsoids: list = []
        self._radius = 0.01

    # -- helpers ---------------------------------------------------------------------
    def _step(self, ctx) -> int:
        return ctx.iteration + 1 if self._in_iteration else ctx.iteration

    def _at(self, ctx, step: int | None = None) -> None:
        self.rec.set_time("iteration", sequence=self._step(ctx) if step is None else step)
        self.rec.set_time("wall_time", duration=ctx.elapsed())

    def _scalar(self, path: str, value: float) -> None:
        self.rec.log(path, rr.Scalars(float(value)))

    def _guard(self, what: str, fn, *args) -> None:
        if self.rec is None:
            return
        try:
            fn(*args)
        except Exception as exc:  # a tracing problem never stops the run
            log.warning("rerun tracer: could not log %s: %s: %s", what, type(exc).__name__, exc)

    def _flush_warnings(self, ctx) -> None:
        new = ctx.warnings[self._warned :]
        self._warned = len(ctx.warnings)
        for w in new:
            backend = f" ({w.backend})" if w.backend else ""
            self.rec.log(
                "log",
                rr.TextLog(
                    f"iteration {w.iteration + 1}, {w.stage}{backend}: {w.message}",
                    level=rr.TextLogLevel.WARN,
                ),
            )

    # -- lifecycle -------------------------------------------------------------------
    @hookimpl
    def vcc_run_start(self, ctx):
        n = ctx.dimension
        axes = view_axes(n, self.params.rerun_axes)
        if any(a >= n for a in axes):
            raise ConfigError(
                f"coordinate index out of range for this {n}-D scene",
                key="trace.rerun_axes",
                value=list(self.params.rerun_axes),
                allowed=f"3 distinct integers in 0..{n - 1}",
            )
        self.axes = axes
        self.path = recording_path(self.params.rerun, ctx.run_id, ctx.config.name)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        checker = ctx.checker
        self.rec = rr.RecordingStream(ctx.config.name, recording_id=ctx.run_id or None)
        self.rec.save(self.path, default_blueprint=blueprint(n, checker.lower, checker.upper))
        extent = float(np.max(lift((checker.upper - checker.lower)[None], axes)))
        self._radius = 0.004 * extent
        self._checks = (checker.point_checks, checker.segment_checks)
        self._guard("the scene", self._log_scene, ctx)

    def _log_scene(self, ctx) -> None:
        rec = self.rec
        checker = ctx.checker
        rec.log(
            "pipeline",
            rr.TextDocument(
                "```json\n" + json.dumps(ctx.config.resolved(), indent=2) + "\n```",
                media_type=rr.MediaType.MARKDOWN,
            ),
            static=True,
        )
        lo = lift(checker.lower[None], self.axes)[0]
        hi = lift(checker.upper[None], self.axes)[0]
        rec.log(
            "cspace/domain",
            rr.Boxes3D(centers=[(lo + hi) / 2], half_sizes=[(hi - lo) / 2], colors=[(200, 200, 200, 255)]),
            static=True,
        )
        for stage, color in zip(_STAGES, palette(len(_STAGES))):
            rec.log(f"metrics/stage_time_s/{stage}", rr.SeriesLines(names=stage, colors=color), static=True)
        rec.log(
            "metrics/coverage", rr.SeriesLines(names="coverage", colors=(30, 120, 220), widths=2), static=True
        )
        rec.log(
            "metrics/coverage_lower_bound",
            rr.SeriesLines(names="lower bound", colors=(120, 170, 230)),
            static=True,
        )
        rec.log(
            "metrics/coverage_threshold", rr.SeriesLines(names="alpha", colors=(220, 60, 60)), static=True
        )
        scene = getattr(checker, "scene", None)
        if self.params.rerun_obstacles and scene is not None and getattr(scene, "obstacles", None):
            self._log_obstacles(scene)
        self._at(ctx, 0)
        backends = ", ".join(f"{s}={c.backend}" for s, c in ctx.config.stages.items())
        rec.log(
            "log",
            rr.TextLog(
                f"run {ctx.run_id} of {ctx.config.name}: {ctx.dimension}-D scene "
                f"{ctx.config.scene_file}, seed {ctx.seed}, alpha {ctx.coverage_threshold}; {backends}",
                level=rr.TextLogLevel.INFO,
            ),
        )

    def _log_obstacles(self, scene) -> None:
        verts, tris, outlines, offset = [], [], [], 0
        for obstacle in scene.obstacles:
            mesh = vertices_mesh(obstacle.vertices, self.axes)
            if mesh is None:
                continue
            v, t, outline = mesh
            verts.append(v)
            tris.append(t + offset)
            offset += len(v)
            if outline is not None:
                outlines.append(outline)
        if not verts:
            return
        self.rec.log(
            "cspace/obstacles",
            rr.Mesh3D(
                vertex_positions=np.concatenate(verts),
                triangle_indices=np.concatenate(tris),
                albedo_factor=_OBSTACLE_COLOR,
                face_rendering="DoubleSided",
            ),
            static=True,
        )
        if outlines:
            self.rec.log(
                "cspace/obstacles",
                rr.LineStrips3D(outlines, colors=(60, 45, 40, 255), radii=rr.Radius.ui_points(1.0)),
                static=True,
            )

    @hookimpl
    def vcc_iteration_end(self, ctx, record, regions):
        self._in_iteration = False
        self._guard("the iteration metrics", self._log_iteration, ctx, record)
        self._guard("the regions", self._log_regions, ctx, regions)

    def _log_iteration(self, ctx, record) -> None:
        self._at(ctx, record.iteration + 1)
        self._log_coverage_metrics(ctx, record.coverage, record.num_regions)
        if record.num_trimmed_regions:
            self._scalar("metrics/trimmed_regions", record.num_trimmed_regions)
        for stage, seconds in record.stage_time_s.items():
            self._scalar(f"metrics/stage_time_s/{stage}", seconds)
        self._scalar("metrics/samples", record.num_samples)
        self._scalar("metrics/edges", record.num_edges)
        sizes = record.clique_sizes
        self._scalar("metrics/cliques/count", len(sizes))
        if sizes:
            self._scalar("metrics/cliques/size_max", max(sizes))
            self._scalar("metrics/cliques/size_mean", float(np.mean(sizes)))
            self._scalar("metrics/cliques/size_min", min(sizes))
        checker = ctx.checker
        p0, s0 = self._checks
        self._checks = (checker.point_checks, checker.segment_checks)
        self._scalar("metrics/collision_checks/points", checker.point_checks - p0)
        self._scalar("metrics/collision_checks/segments", checker.segment_checks - s0)
        self._flush_warnings(ctx)

    @hookimpl
    def vcc_run_end(self, ctx, result):
        if self.rec is None:
            return
        try:
            self._guard("the end of the run", self._log_end, ctx, result)
        finally:
            self.rec.flush()
            self.rec.disconnect()
            self.rec = None

    def _log_end(self, ctx, result) -> None:
        self._in_iteration = False
        self._at(ctx, result.iterations)
        self._flush_warnings(ctx)
        cov = result.coverage
        cov_text = "n/a" if cov is None else f"{cov.fraction:.4f} (lower bound {cov.lower_bound:.4f})"
        level = rr.TextLogLevel.ERROR if result.terminated_by == "error" else rr.TextLogLevel.INFO
        text = (
            f"stopped by {result.terminated_by} after {result.iterations} iterations, "
            f"{result.wall_time_s:.2f} s: {len(result.regions)} regions, coverage {cov_text}"
        )
        if result.error:
            text += f"; error: {result.error}"
        self.rec.log("log", rr.TextLog(text, level=level))
        self._log_connectivity(getattr(result, "analysis", {}))

    def _log_connectivity(self, analysis: dict) -> None:
        """The fresh-sample coverage, the number of overlap components and, on each
        region's entity, its component (0: the largest); see vcc_pipeline.connectivity."""
        fresh, conn = analysis.get("fresh_coverage"), analysis.get("connectivity")
        if fresh:
            self._scalar("metrics/fresh_coverage", fresh["fraction"])
        if not conn:
            return
        self._scalar("metrics/components", conn["num_components"])
        if "largest_component_coverage" in conn:
            self._scalar("metrics/largest_component_coverage", conn["largest_component_coverage"])
        if not self.params.rerun_regions:
            return
        kept = analysis.get("prune", {}).get("kept")  # drawn indices of the kept regions
        for i, component in enumerate(conn["region_component"]):
            k = kept[i] if kept else i
            self.rec.log(f"cspace/regions/r{k:04d}", rr.AnyValues(component=int(component)))

    # -- stages ----------------------------------------------------------------------
    @hookimpl(wrapper=True)
    def vcc_sample(self, ctx, regions):
        self._in_iteration = True
        self._ellipsoids = []
        points = yield
        self._guard("the samples", self._log_samples, ctx, points)
        return points

    def _log_samples(self, ctx, points) -> None:
        self._points = lift(points, self.axes)
        self._at(ctx)
        self.rec.log(
            "cspace/samples", rr.Points3D(self._points, radii=self._radius * 0.6, colors=_SAMPLE_COLOR)
        )
        self._flush_warnings(ctx)

    @hookimpl(wrapper=True)
    def vcc_visibility_graph(self, ctx, points):
        graph = yield
        self._guard("the visibility edges", self._log_edges, ctx, graph)
        return graph

    def _log_edges(self, ctx, graph) -> None:
        self._at(ctx)
        cap = self.params.rerun_max_edges
        if cap == 0 or self._points is None:
            self.rec.log("cspace/edges", rr.Clear(recursive=False))
            return
        upper = sp.triu(sp.csr_array(graph), k=1).tocoo()
        i, j = upper.row, upper.col
        if len(i) > cap:
            keep = np.linspace(0, len(i) - 1, cap).astype(np.int64)
            i, j = i[keep], j[keep]
        strips = np.stack([self._points[i], self._points[j]], axis=1)
        self.rec.log(
            "cspace/edges", rr.LineStrips3D(strips, colors=_EDGE_COLOR, radii=rr.Radius.ui_points(0.5))
        )

    @hookimpl(wrapper=True)
    def vcc_clique_cover(self, ctx, graph, points):
        cliques = yield
        self._guard("the cliques", self._log_cliques, ctx, cliques)
        return cliques

    def _log_cliques(self, ctx, cliques) -> None:
        self._at(ctx)
        self._colors = palette(max(len(cliques), 1))
        if not cliques or self._points is None:
            self.rec.log("cspace/cliques", rr.Clear(recursive=False))
            self.rec.log("cspace/ellipsoids", rr.Clear(recursive=False))
        else:
            members = np.concatenate([np.asarray(c, dtype=np.int64) for c in cliques])
            colors = np.repeat(self._colors[: len(cliques)], [len(c) for c in cliques], axis=0)
            self.rec.log(
                "cspace/cliques", rr.Points3D(self._points[members], colors=colors, radii=self._radius)
            )
        self._flush_warnings(ctx)

    @hookimpl(wrapper=True)
    def vcc_fit_ellipsoids(self, ctx, points, cliques):
        ellipsoids = yield
        self._guard("the ellipsoids", self._log_ellipsoids, ctx, ellipsoids)
        return ellipsoids

    def _log_ellipsoids(self, ctx, ellipsoids) -> None:
        self._at(ctx)
        self._ellipsoids.extend(ellipsoid_frame(e.center, e.matrix, self.axes) for e in ellipsoids)
        frames = self._ellipsoids
        if not frames:
            self.rec.log("cspace/ellipsoids", rr.Clear(recursive=False))
            return
        c, h, q = (np.array(x) for x in zip(*frames))
        colors = palette(len(frames))
        self.rec.log(
            "cspace/ellipsoids",
            rr.Ellipsoids3D(
                centers=c,
                half_sizes=h,
                quaternions=q,
                colors=colors,
                fill_mode="MajorWireframe",
                line_radii=rr.Radius.ui_points(1.0),
            ),
        )
        self._flush_warnings(ctx)

    def _log_regions(self, ctx, regions) -> None:
        """Log ``regions[k:]`` for the regions not drawn yet (the runner's own list, so
        a region it rejected is never drawn and numbers match regions.yaml)."""
        new = regions[self._region_count :]
        if not new:
            return
        colors = palette(len(regions), alpha=110)
        for r in new:
            k = self._region_count
            self._region_count += 1
            if not self.params.rerun_regions:
                continue
            mesh = polytope_mesh(r.A, r.b, self.axes, r.seed)
            if mesh is None:
                self.rec.log(
                    "log",
                    rr.TextLog(
                        f"region {k} could not be drawn (empty, flat or unbounded)",
                        level=rr.TextLogLevel.DEBUG,
                    ),
                )
                continue
            v, t, outline = mesh
            path = f"cspace/regions/r{k:04d}"
            self.rec.log(
                path,
                rr.Mesh3D(
                    vertex_positions=v,
                    triangle_indices=t,
                    albedo_factor=colors[k],
                    face_rendering="DoubleSided",
                ),
            )
            if outline is not None:
                self.rec.log(
                    path, rr.LineStrips3D([outline], colors=colors[k][:3], radii=rr.Radius.ui_points(1.0))
                )

    @hookimpl(wrapper=True)
    def vcc_check_coverage(self, ctx, regions):
        coverage = yield
        self._guard("the coverage", self._log_coverage, ctx, coverage, regions)
        return coverage

    def _log_coverage(self, ctx, coverage, regions) -> None:
        if self._in_iteration:
            return  # logged from the iteration's record: the runner may check several prefixes
        self._at(ctx)  # the run's first check (regions of a resumed run, or none)
        self._log_regions(ctx, regions)
        self._log_coverage_metrics(ctx, coverage, len(regions))
        self._flush_warnings(ctx)

    def _log_coverage_metrics(self, ctx, coverage, num_regions: int) -> None:
        self._scalar("metrics/coverage", coverage.fraction)
        self._scalar("metrics/coverage_lower_bound", coverage.lower_bound)
        self._scalar("metrics/coverage_threshold", ctx.coverage_threshold)
        self._scalar("metrics/regions", num_regions)
