"""The overlap graph of the regions, its components, in summary.json and the trace."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog

from vcc_pipeline.config import load_pipeline
from vcc_pipeline.connectivity import bounding_boxes, components, connectivity, membership, overlap_graph
from vcc_pipeline.geometry import Region
from vcc_pipeline.results import ResultsWriter
from vcc_pipeline.runner import Run

ROOT = Path(__file__).resolve().parents[1]
LOWER, UPPER = np.zeros(2), np.full(2, 10.0)


def box(lo, hi) -> Region:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    n = lo.size
    return Region(np.vstack([np.eye(n), -np.eye(n)]), np.concatenate([hi, -lo]))


def test_overlap_needs_an_interior_and_components_are_ranked_by_size():
    regions = [
        box([0, 0], [2, 2]),  # 0 overlaps 1
        box([1, 1], [3, 3]),  # 1
        box([3, 0], [4, 3]),  # 2 touches 1 along x = 3 only: no interior
        box([8, 8], [9, 9]),  # 3 far away
        box([3.5, 2.5], [5, 5]),  # 4 overlaps 2
        box([0.5, 0.5], [1.5, 1.5]),  # 5 inside 0 and 1
    ]
    graph, stats = overlap_graph(regions, LOWER, UPPER)
    edges = {tuple(sorted(e)) for e in zip(*graph.nonzero())}
    assert edges == {(0, 1), (0, 5), (1, 5), (2, 4)}
    # the box filter leaves 5 of the 15 pairs
    assert stats["candidate_pairs"] == 5  # 0-1, 0-5, 1-5, 1-2 (touching), 2-4
    labels = components(graph)
    assert labels.tolist() == [0, 0, 1, 2, 1, 0]
    conn = connectivity(regions, LOWER, UPPER).as_dict()
    assert conn["num_components"] == 3 and conn["component_sizes"] == [3, 2, 1]
    assert conn["num_overlaps"] == 4


def test_shared_samples_certify_overlaps_without_lps_and_lps_find_thin_ones():
    a, b = box([0, 0], [2, 2]), box([1.999, 0], [4, 2])  # overlap 0.001 wide
    no_samples, s0 = overlap_graph([a, b], LOWER, UPPER)
    assert no_samples[0, 1] and s0["lp_checks"] == 1
    pts = np.array([[1.9995, 1.0]])
    member = membership([a, b], pts)
    assert member.tolist() == [[True, True]]
    with_samples, s1 = overlap_graph([a, b], LOWER, UPPER, member)
    assert with_samples[0, 1] and s1["lp_checks"] == 0
    # overlapping only outside the configuration limits: not an overlap
    c, d = box([-3, 0], [0.0, 1]), box([-2, 0], [0.0, 1])
    assert not overlap_graph([c, d], LOWER, UPPER)[0][0, 1]


def test_propagated_boxes_contain_the_exact_boxes():
    rng = np.random.default_rng(4)
    for _ in range(20):
        n = 3
        A = rng.normal(size=(8, n))
        center = rng.uniform(3, 7, size=n)
        r = Region(A, A @ center + rng.uniform(0.5, 2.0, size=8))
        lo, hi = bounding_boxes([r], np.zeros(n), np.full(n, 10.0))
        for axis in range(n):
            for sign in (1, -1):
                c = np.zeros(n)
                c[axis] = sign
                bounds = [(0, 10)] * n
                res = linprog(c, A_ub=r.A, b_ub=r.b, bounds=bounds, method="highs")
                value = res.x[axis]
                assert lo[0, axis] - 1e-9 <= value <= hi[0, axis] + 1e-9


def test_summary_reports_connectivity_of_a_run(tiny2d, tmp_path):
    config = load_pipeline(tiny2d)
    result = Run(config, [ResultsWriter(tmp_path)]).execute()
    conn = json.loads((tmp_path / "summary.json").read_text())["connectivity"]
    assert sum(conn["component_sizes"]) == len(result.regions)
    assert len(conn["region_component"]) == len(result.regions)
    assert conn["samples"] == 10000
    fresh = result.analysis["fresh_coverage"]["fraction"]
    assert conn["largest_component_coverage"] <= fresh
    if conn["num_components"] == 1:
        assert conn["largest_component_coverage"] == fresh
        assert "why_not_connected" not in conn


def test_a_disconnected_run_says_why():
    config = load_pipeline(ROOT / "pipelines" / "rooms2d.toml")
    result = Run(config).execute()
    conn = result.analysis["connectivity"]
    assert conn["num_components"] > 1  # rooms2d's regions meet in doorways only partly
    why = conn["why_not_connected"]
    assert len(why) == conn["num_components"] - 1
    assert why[0].startswith("component 1 (regions ")
    assert "overlaps no region of the largest component" in why[0]
    assert conn["largest_component_share_of_covered"] < 1.0


def test_rerun_trace_has_components(tiny2d, tmp_path):
    pytest.importorskip("rerun")
    from vcc_rerun.reading import read_recording

    config = load_pipeline(tiny2d, [f"trace.rerun={json.dumps(str(tmp_path / 't.rrd'))}"])
    result = Run(config).execute()
    rec = read_recording(tmp_path / "t.rrd")
    conn = result.analysis["connectivity"]
    assert rec.scalars("metrics/components")[1] == [conn["num_components"]]
    assert rec.scalars("metrics/fresh_coverage")[1] == [result.analysis["fresh_coverage"]["fraction"]]
    # pruned (the default since issue 17): entities keep the drawn regions' indices
    kept = (result.analysis.get("prune") or {}).get("kept") or range(len(result.regions))
    logged = [
        r["component"][0]
        for k in kept
        for r in rec.rows[f"cspace/regions/r{k:04d}"]
        if r.get("component") is not None
    ]
    assert logged == conn["region_component"]


def test_rerun_trace_of_a_pruned_run_marks_the_kept_regions(tiny2d, tmp_path):
    pytest.importorskip("rerun")
    from vcc_rerun.reading import read_recording

    config = load_pipeline(
        tiny2d,
        [
            f"trace.rerun={json.dumps(str(tmp_path / 't.rrd'))}",
            "pipeline.prune=greedy",
            "pipeline.trim_last_iteration=false",
        ],
    )
    result = Run(config).execute()
    kept = result.analysis["prune"]["kept"]
    assert result.analysis["prune"]["regions_removed"] > 0
    rec = read_recording(tmp_path / "t.rrd")
    marked = sorted(
        int(e[-4:])
        for e in rec.entities
        if e.startswith("cspace/regions/") and any(r.get("component") is not None for r in rec.rows[e])
    )
    assert marked == kept
