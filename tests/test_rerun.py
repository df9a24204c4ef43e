"""The Rerun tracer (vcc_rerun): runs are traced to .rrd files that are read back."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vcc_pipeline.config import load_pipeline
from vcc_pipeline.errors import ConfigError
from vcc_pipeline.results import ResultsWriter
from vcc_pipeline.runner import Run

from .conftest import PIPELINE_2D, write

pytest.importorskip("rerun")

from vcc_rerun import geometry  # noqa: E402
from vcc_rerun.reading import read_recording  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _texts(rec) -> list[tuple[str, str]]:
    return [(r["TextLog:level"][0], r["TextLog:text"][0]) for r in rec.rows.get("log", [])]


def _traced_run(path: Path, out: Path, overrides=(), run_id="run-a"):
    # without pruning (the default since issue 17): its coverage evaluations after the
    # last iteration are logged at the last step too, and these tests count the steps
    overrides = ["pipeline.prune=none", *overrides]
    cfg = load_pipeline(path, [f"trace.rerun={json.dumps(str(out / 'trace.rrd'))}", *overrides])
    result = Run(cfg, [ResultsWriter(out)], run_id=run_id).execute()
    summary = json.loads((out / "summary.json").read_text())
    return cfg, result, summary, read_recording(out / "trace.rrd")


def test_trace_of_a_2d_run(tiny2d, tmp_path):
    # one IRIS iteration (the default is 2 since issue 17): then this run's last
    # iteration is trimmed, which the trace must show
    cfg, result, summary, rec = _traced_run(
        tiny2d, tmp_path / "out", ["trace.rerun_max_edges=40", "inflator.iterations=1"]
    )
    assert (rec.application_id, rec.recording_id) == ("tiny2d", "run-a")
    assert rec.num_blueprints == 1  # the default blueprint travels with the recording
    its = result.iterations
    assert its >= 1

    # metrics: coverage's last value is summary.json's; regions count up from 0
    steps, cov = rec.scalars("metrics/coverage")
    assert steps == list(range(its + 1)) and cov[0] == 0.0
    assert cov[-1] == summary["coverage"]
    assert rec.scalars("metrics/coverage_lower_bound")[1][-1] == summary["coverage_lower_bound"]
    assert rec.scalars("metrics/regions")[1] == [0] + [r["num_regions"] for r in summary["iteration_records"]]
    assert set(rec.scalars("metrics/coverage_threshold")[1]) == {0.85}
    trimmed = [
        (i + 1, r["num_trimmed_regions"])
        for i, r in enumerate(summary["iteration_records"])
        if r["num_trimmed_regions"]
    ]
    assert trimmed  # this run's last iteration is trimmed (pipeline.trim_last_iteration)
    assert list(zip(*rec.scalars("metrics/trimmed_regions"))) == trimmed
    for stage, seconds in summary["iteration_records"][-1]["stage_time_s"].items():
        assert rec.scalars(f"metrics/stage_time_s/{stage}")[1][-1] == pytest.approx(seconds)
    sizes = [r["clique_sizes"] for r in summary["iteration_records"]]
    assert rec.scalars("metrics/cliques/count")[1] == [len(s) for s in sizes]
    assert rec.scalars("metrics/cliques/size_max")[1] == [max(s) for s in sizes if s]
    points = rec.scalars("metrics/collision_checks/points")[1]
    segments = rec.scalars("metrics/collision_checks/segments")[1]
    assert len(points) == its and all(p > 0 for p in points) and all(s > 0 for s in segments)
    assert rec.scalars("metrics/samples")[1] == [r["num_samples"] for r in summary["iteration_records"]]

    # C-space: samples, capped edges, cliques, ellipsoids, one mesh per region, obstacles
    samples = rec.rows["cspace/samples"]
    assert [r["iteration"] for r in samples] == list(range(1, its + 1))
    first = summary["iteration_records"][0]
    assert len(samples[0]["Points3D:positions"]) == first["num_samples"]
    assert all(p[2] == 0.0 for p in samples[0]["Points3D:positions"])  # 2-D lifted to z = 0
    edges = [r for r in rec.rows["cspace/edges"] if r.get("LineStrips3D:strips")]
    assert edges and len(edges[0]["LineStrips3D:strips"]) == min(40, first["num_edges"])
    cliques = rec.rows["cspace/cliques"][0]
    assert len(cliques["Points3D:positions"]) == sum(first["clique_sizes"])
    assert len(set(cliques["Points3D:colors"])) == len(first["clique_sizes"])
    ellipsoids = rec.rows["cspace/ellipsoids"][0]
    assert len(ellipsoids["Ellipsoids3D:centers"]) == len(first["clique_sizes"])
    regions = [e for e in rec.entities if e.startswith("cspace/regions/")]
    assert len(regions) == summary["num_regions"]
    mesh = next(r for r in rec.rows[regions[0]] if r.get("Mesh3D:vertex_positions"))
    assert mesh["iteration"] == 1 and len(mesh["Mesh3D:triangle_indices"]) >= 1
    obstacles = [r for r in rec.rows["cspace/obstacles"] if r.get("Mesh3D:vertex_positions")]
    assert len(obstacles) == 1 and "iteration" not in obstacles[0]  # static, logged once
    assert "cspace/domain" in rec.rows and "pipeline" in rec.rows

    texts = _texts(rec)
    assert texts[0][0] == "INFO" and "run run-a of tiny2d" in texts[0][1]
    assert texts[-1][1].startswith(f"stopped by {result.terminated_by}")
    wall = [r["wall_time"].total_seconds() for r in rec.rows["metrics/coverage"] if "wall_time" in r]
    assert wall == sorted(wall) and wall[-1] <= result.wall_time_s


def test_warnings_go_to_the_text_log(tiny2d, tmp_path):
    overrides = ["sampler.num_samples=12", "clique_cover.min_clique_size=12", "pipeline.max_iterations=2"]
    _, result, summary, rec = _traced_run(tiny2d, tmp_path / "out", overrides)
    assert summary["warnings"]
    warned = [t for level, t in _texts(rec) if level == "WARN"]
    assert len(warned) == len(summary["warnings"])
    assert any(w["message"] in t for w in summary["warnings"] for t in warned)


def test_path_template_and_edges_off(tiny2d, tmp_path):
    cfg = load_pipeline(
        tiny2d,
        [
            f"trace.rerun={json.dumps(str(tmp_path / '{name}-{run_id}.rrd'))}",
            "trace.rerun_max_edges=0",
            "trace.rerun_regions=false",
            "pipeline.max_iterations=1",
        ],
    )
    Run(cfg, run_id="abc").execute()
    rec = read_recording(tmp_path / "tiny2d-abc.rrd")
    assert rec.recording_id == "abc"
    assert not any(r.get("LineStrips3D:strips") for r in rec.rows.get("cspace/edges", []))
    assert not [e for e in rec.entities if e.startswith("cspace/regions/")]


def test_projection_of_a_4d_scene(tmp_path):
    scene = tmp_path / "scene.toml"
    scene.write_text((ROOT / "scenes" / "boxes4d.toml").read_text())
    pipeline = write(tmp_path / "p.toml", PIPELINE_2D.replace('name = "tiny2d"', 'name = "four"'))
    out = tmp_path / "out"
    _, result, summary, rec = _traced_run(
        pipeline, out, ["trace.rerun_axes=[0, 2, 3]", "pipeline.max_iterations=1"]
    )
    assert summary["dimension"] == 4
    pts = np.asarray(rec.rows["cspace/samples"][0]["Points3D:positions"])
    assert pts.shape[1] == 3 and pts.min() >= 0 and pts.max() <= 1
    assert len([e for e in rec.entities if e.startswith("cspace/regions/")]) == summary["num_regions"]
    with pytest.raises(ConfigError, match="rerun_axes"):
        load_pipeline(pipeline, ["trace.rerun=x.rrd", "trace.rerun_axes=[0, 0, 1]"])
    cfg = load_pipeline(
        pipeline, [f"trace.rerun={json.dumps(str(out / 'bad.rrd'))}", "trace.rerun_axes=[0, 1, 7]"]
    )
    with pytest.raises(ConfigError, match="out of range for this 4-D scene"):
        Run(cfg).execute()


def test_geometry_helpers():
    # a 4-D box projected onto three coordinates is a 3-D box: 8 vertices, 12 triangles
    A = np.vstack([np.eye(4), -np.eye(4)])
    b = np.array([1.0, 2.0, 3.0, 4.0, 0.0, 0.0, 0.0, 0.0])
    v, t, outline = geometry.polytope_mesh(A, b, (0, 2, 3))
    assert outline is None and len(t) == 12
    assert sorted(map(tuple, np.round(v, 9))) == sorted(
        (x, y, z) for x in (0.0, 1.0) for y in (0.0, 3.0) for z in (0.0, 4.0)
    )
    # the seed is used when strictly inside; otherwise the Chebyshev centre
    center, radius = geometry.chebyshev_center(A, b)
    assert radius == pytest.approx(0.5)
    assert geometry.polytope_vertices(A, b, interior=np.zeros(4)) is not None
    assert geometry.polytope_vertices(np.vstack([np.eye(2), -np.eye(2)]), np.array([1, 1, -2, 0.0])) is None
    # 2-D: a filled polygon with its closed outline in z = 0
    v2, t2, out2 = geometry.polytope_mesh(np.vstack([np.eye(2), -np.eye(2)]), np.ones(4), (0, 1))
    assert len(v2) == 4 and len(t2) == 2 and np.all(v2[:, 2] == 0) and np.all(out2[0] == out2[-1])
    # ellipsoids: the half sizes are the semi-axes; n > 3 draws the shadow
    c, h, q = geometry.ellipsoid_frame(np.zeros(4), np.diag([1.0, 1 / 4, 1 / 9, 1 / 16]), (1, 2, 3))
    assert sorted(h) == pytest.approx([2, 3, 4]) and np.linalg.norm(q) == pytest.approx(1)
    rot = np.array([[np.cos(0.3), -np.sin(0.3)], [np.sin(0.3), np.cos(0.3)]])
    E = rot @ np.diag([1.0, 0.25]) @ rot.T
    c, h, q = geometry.ellipsoid_frame(np.array([1.0, 2.0]), E, (0, 1))
    assert c.tolist() == [1, 2, 0] and sorted(h[:2]) == pytest.approx([1, 2]) and h[2] < 0.01


def test_listing_plugins_does_not_import_rerun():
    code = (
        "import sys; from vcc_pipeline.registry import load_registry; import vcc_pipeline.study; "
        "reg = load_registry(); assert 'rerun' in reg.tracers, reg.tracers; "
        "bad = sorted(m for m in sys.modules if m == 'rerun' or m.startswith('rerun.') or m == 'ray'); "
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_tracer_is_listed(registry):
    from vcc_pipeline.registry import describe

    row = next(r for r in describe(registry) if r["stage"] == "trace" and r["name"] == "rerun")
    names = {p["name"]: p["default"] for p in row["params"]}
    assert names == {
        "rerun": None,
        "rerun_max_edges": 2000,
        "rerun_axes": [0, 1, 2],
        "rerun_regions": True,
        "rerun_obstacles": True,
    }
    assert "vcc_rerun.plugin" in row["origin"]


def test_trace_of_a_resumed_run(tiny2d, tmp_path):
    from vcc_pipeline.results import load_checkpoint

    out = tmp_path / "out"
    _, first, _, _ = _traced_run(
        tiny2d, out, ["pipeline.max_iterations=1", "pipeline.coverage_threshold=0.99"]
    )
    assert first.iterations == 1
    _, state = load_checkpoint(out)
    cfg = load_pipeline(
        tiny2d,
        [
            f"trace.rerun={json.dumps(str(out / 'trace.rrd'))}",
            "pipeline.max_iterations=2",
            "pipeline.coverage_threshold=0.99",
            "pipeline.prune=none",  # as _traced_run
        ],
    )
    result = Run(cfg, [ResultsWriter(out)], run_id="run-a", resume=state).execute()
    rec = read_recording(out / "trace.rrd")
    steps, _ = rec.scalars("metrics/coverage")
    assert steps == [1, 2]  # the resumed trace starts where the run resumed
    assert rec.scalars("metrics/regions")[1] == [len(state.regions), len(result.regions)]
    # the regions found before the resume are drawn again, numbered as in regions.yaml
    assert len([e for e in rec.entities if e.startswith("cspace/regions/")]) == len(result.regions)
