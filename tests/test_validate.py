"""`vcc validate` that tells, the run's final collision check, and "did you mean"."""

from __future__ import annotations

import json
import re
import time
from pathlib import Path

import numpy as np
import pytest

from vcc_pipeline import CollisionChecker, ConfigError, Region
from vcc_pipeline.api import Pipeline
from vcc_pipeline.cli import main
from vcc_pipeline.config import load_pipeline
from vcc_pipeline.runner import final_collision_check

from .conftest import PIPELINE_2D, write

ROOT = Path(__file__).resolve().parents[1]
#: tiny2d: a 4 x 4 box less a 2 x 0.5 box and a triangle of area 0.5
TINY2D_FREE = 1 - 1.5 / 16


def test_validate_prints_bounds_obstacles_free_share_and_estimate(tiny2d, capsys):
    assert main(["validate", str(tiny2d)]) == 0
    out = capsys.readouterr().out
    assert f"{tiny2d}: valid (tiny2d: 2-D scene" in out
    assert "dimensions (2), with limits:\n  x0  [0, 4]\n  x1  [0, 4]\n" in out
    assert "obstacles: 2\n" in out
    share = float(re.search(r"collision-free: ([\d.]+)% of the box \(1000 samples, [\d.]+ s\)", out)[1])
    assert abs(share / 100 - TINY2D_FREE) < 0.04
    assert re.search(
        r"check rates: [\d,]+ points/s, [\d,]+ segments/s, visibility graph "
        r"[\d,]+ pairs/s \(on \d+ points\)",
        out,
    )
    assert re.search(
        r"one iteration at K = 120 \(7,140 pairs\): about [\d.e+-]+ s sampling \+ "
        r"[\d.e+-]+ s visibility graph",
        out,
    )


def test_describe_values(tiny2d):
    facts = Pipeline(load_pipeline(tiny2d)).describe(samples=2000)
    assert facts["dimension"] == 2 and facts["dof_names"] is None
    assert facts["lower"] == [0.0, 0.0] and facts["upper"] == [4.0, 4.0]
    assert facts["obstacles"] == 2 and facts["links"] is None
    assert facts["free_samples"] == 2000
    assert abs(facts["free_fraction"] - TINY2D_FREE) < 0.03
    assert facts["point_checks_per_s"] > 0 and facts["segment_checks_per_s"] > 0
    assert facts["num_samples"] == 120 and facts["pairs"] == 7140
    assert facts["graph_points_timed"] == 120  # the tiny graph is timed at K itself
    assert facts["visibility_s"] == pytest.approx(7140 / facts["graph_pairs_per_s"])
    assert facts["sampling_s"] == pytest.approx(120 / facts["free_fraction"] / facts["point_checks_per_s"])


def test_validate_is_fast_on_the_village(capsys):
    t0 = time.perf_counter()
    assert main(["validate", str(ROOT / "pipelines" / "village.toml")]) == 0
    assert time.perf_counter() - t0 < 15  # ~3 s alone; the machine is shared in CI
    assert "obstacles: 443" in capsys.readouterr().out


def test_validate_robot_scene_names_dofs_links_and_boxes(capsys):
    pytest.importorskip("pydrake")
    path = ROOT / "pipelines" / "flipper3.toml"
    t0 = time.perf_counter()
    assert main(["validate", str(path), "--set", "scene.boxes=[[0.0, 2.0, 0.0, 0.1, 0.1, 0.1]]"]) == 0
    elapsed = time.perf_counter() - t0
    out = capsys.readouterr().out
    facts = Pipeline(load_pipeline(path)).describe()
    assert facts["dof_names"] and len(facts["dof_names"]) == 3
    assert "DOFs (3), with limits:" in out
    for name, lo, hi in zip(facts["dof_names"], facts["lower"], facts["upper"]):
        assert re.search(rf"  {re.escape(name)} +\[{lo:.4g}, {hi:.4g}\]", out)
    assert facts["links"] and f"links ({len(facts['links'])}): " in out
    assert "1 [scene] boxes" in out
    assert 0 < facts["free_fraction"] < 1
    assert elapsed < 20


@pytest.mark.xdist_group("spheres")
def test_validate_a_conservative_checker_against_its_exact_view(capsys):
    # spheres gives up some free space; validate measures how much on its own samples,
    # so a user choosing visibility.protrusion sees the price before a run.
    pytest.importorskip("pydrake")
    pytest.importorskip("numba")
    path = ROOT / "pipelines" / "flipper3.toml"
    shown = {}
    for p in (0.004, 0.05):
        sets = ["--set", "visibility.backend=spheres", "--set", f"visibility.protrusion={p}"]
        assert main(["validate", str(path), *sets]) == 0
        out = capsys.readouterr().out
        line = re.search(
            r"against drake \(the exact geometry\) on the same samples: ([\d.]+)% free; this "
            r"checker gives up ([\d.]+)% of that free space, and (\d+) samples it calls free collide",
            out,
        )
        assert line, out
        shown[p] = (float(line[1]), float(line[2]), int(line[3]))
    assert shown[0.004][0] == shown[0.05][0]  # the same samples for Drake
    assert shown[0.004][2] == shown[0.05][2] == 0
    assert shown[0.004][1] < 3 < shown[0.05][1]
    drake = Pipeline(load_pipeline(path)).describe()
    assert drake["exact_view"] is None and drake["free_space_loss"] is None
    assert abs(drake["free_fraction"] - shown[0.004][0] / 100) < 1e-3  # printed to 0.1 %


# -- the run's own final collision check -----------------------------------------------
class _HalfPlane(CollisionChecker):
    """Free where x0 < 0 in [-1, 1]^2."""

    lower = np.array([-1.0, -1.0])
    upper = np.array([1.0, 1.0])

    def _points_free(self, points):
        return points[:, 0] < 0


def _box(lo, hi) -> Region:
    A = np.vstack([np.eye(2), -np.eye(2)])
    return Region(A, np.concatenate([np.asarray(hi, float), -np.asarray(lo, float)]))


def test_final_check_counts_regions_with_sampled_collisions():
    regions = [_box([-1, -1], [-0.1, 1]), _box([-0.5, -1], [0.5, 1]), _box([0.2, 0], [0.9, 1])]
    check = final_collision_check(regions, _HalfPlane(), seed=0, samples=300)
    assert check["regions_in_collision"] == 2 and check["num_regions"] == 3
    assert check["samples_per_region"] == 300
    f = check["collision_fractions"]
    assert f[0] == 0.0 and abs(f[1] - 0.5) < 0.12 and f[2] == 1.0
    assert final_collision_check(regions, _HalfPlane(), seed=0, samples=300) == check


def test_summary_and_closing_line_report_the_final_check(tiny2d, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", str(tiny2d), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    check = summary["final_check"]
    assert check["num_regions"] == summary["num_regions"] > 0
    assert check["samples_per_region"] == 200
    assert len(check["collision_fractions"]) == summary["num_regions"]
    assert check["regions_in_collision"] == sum(1 for f in check["collision_fractions"] if f)
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert (
        f"{check['regions_in_collision']} of {summary['num_regions']} regions had sampled "
        f"collisions in the final check (200 samples each; vcc verify {out / 'regions.yaml'} "
        f"--pipeline {tiny2d.resolve()} checks more)"
    ) in line
    assert line.endswith(f"results in {out}")


# -- "did you mean" ----------------------------------------------------------------------
@pytest.mark.parametrize(
    "old, new, key, suggestion",
    [
        ("num_samples = 120", "num_sample = 120", "sampler.num_sample", "'num_samples'"),
        ("max_iterations = 20", "max_iteration = 20", "pipeline.max_iteration", "'max_iterations'"),
        ("[clique_cover]", "[clique_covers]", "clique_covers", "'clique_cover'"),
        ('backend = "greedy"', 'backend = "gredy"', "clique_cover.backend = 'gredy'", "'greedy'"),
    ],
)
def test_did_you_mean(tmp_path, tiny2d, old, new, key, suggestion):
    path = write(tmp_path / "typo.toml", PIPELINE_2D.replace(old, new, 1))
    with pytest.raises(ConfigError) as err:
        load_pipeline(path)
    text = str(err.value)
    assert text.startswith(f"{path}: {key}")
    assert f"did you mean {suggestion}" in text  # the closest first
    assert "(allowed: " in text


def test_did_you_mean_for_overrides_and_trace_keys(tiny2d):
    with pytest.raises(ConfigError, match=r"inflator.backend = 'irs'.*did you mean 'iris'"):
        load_pipeline(tiny2d, ["inflator.backend=irs"])
    with pytest.raises(ConfigError, match=r"samplr: unknown section; did you mean 'sampler'\?"):
        load_pipeline(tiny2d, ["samplr.num_samples=3"])
    trace = r"trace.rerum = 'x.rrd': unknown trace key; did you mean 'rerun'\?"
    with pytest.raises(ConfigError, match=trace):
        load_pipeline(tiny2d, ["trace.rerum=x.rrd"])


def test_no_suggestion_when_nothing_is_close(tiny2d):
    with pytest.raises(ConfigError) as err:
        load_pipeline(tiny2d, ["sampler.zzzz=1"])
    assert "did you mean" not in str(err.value)
    assert "(allowed: max_batch, max_draws_factor, num_samples, seeds_file)" in str(err.value)
    from vcc_pipeline.params import did_you_mean

    assert did_you_mean("bogus", ["boxes", "padding"]) == ""  # 0.6 alike: not offered
    assert did_you_mean("batch", ["max_batch"]) == "; did you mean 'max_batch'?"


def test_did_you_mean_for_a_plugin_authors_stage():
    from vcc_pipeline import Backend

    with pytest.raises(ValueError) as err:
        Backend(stage="inflater", name="x", factory=object)
    assert str(err.value) == (
        "unknown stage 'inflater' (stages: scene, sampler, visibility, "
        "clique_cover, ellipsoid, inflator, coverage); did you mean 'inflator'?"
    )
