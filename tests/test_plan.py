"""``vcc plan``: GCS through the regions of a small 2-D polytope scene."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vcc_pipeline.cli import main
from vcc_pipeline.config import load_pipeline
from vcc_pipeline.connectivity import connectivity
from vcc_pipeline.geometry import in_any_region
from vcc_pipeline.plan import dense_check
from vcc_pipeline.results import load_regions_yaml, write_regions_yaml
from vcc_pipeline.runner import Run
from vcc_pipeline.scenes import load

from .conftest import write

ROOT = Path(__file__).resolve().parents[1]
START, GOAL = "0.3,0.3", "3.5,2.0"  # below and right of tiny2d's box obstacle [1,3]x[1,1.5]


@pytest.fixture
def run_dir(tiny2d, tmp_path):
    out = tmp_path / "run"
    assert main(["run", str(tiny2d), "--out", str(out)]) == 0
    return out


def _plan(run_dir, tiny2d, *args):
    return main(["plan", str(run_dir / "regions.yaml"), "--pipeline", str(tiny2d), *args])


def test_plan_writes_a_collision_free_trajectory(run_dir, tiny2d, capsys):
    pytest.importorskip("pydrake")
    assert _plan(run_dir, tiny2d, "--start", START, "--goal", GOAL) == 0
    out = capsys.readouterr().out
    assert "path length " in out and "solve time " in out and out.rstrip().endswith("collision-free")
    with (run_dir / "plan.csv").open() as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["t", "q0", "q1"]
    data = np.array(rows[1:], dtype=float)
    path = data[:, 1:]
    assert np.allclose(path[0], [0.3, 0.3]) and np.allclose(path[-1], [3.5, 2.0])
    assert np.all(np.diff(data[:, 0]) > 0) and data.shape[0] > 100
    checker = load(load_pipeline(tiny2d)).checker
    assert checker.check_points(path).all()
    assert checker.check_segments(path[:-1], path[1:]).all()
    regions = list(load_regions_yaml(run_dir / "regions.yaml").values())
    assert in_any_region(regions, path).all()
    length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    assert f"path length {length:.4f}" in out
    # the obstacle is in the way: longer than the straight line, but not absurdly
    assert np.linalg.norm(path[-1] - path[0]) < length < 1.5 * np.linalg.norm(path[-1] - path[0]) + 1


def test_dense_check_finds_a_collision(tiny2d):
    checker = load(load_pipeline(tiny2d)).checker
    through = np.array([[0.5, 1.25], [0.9, 1.25], [3.5, 1.25]])  # crosses the box obstacle
    assert dense_check(through, checker) == [1]
    assert dense_check(np.array([[0.5, 0.5], [2.0, 1.25]]), checker) == [0, 1]


@pytest.mark.parametrize(
    "start, goal, what",
    [
        ("0.3,0.3,1", GOAL, "--start '0.3,0.3,1': 3 values, but the regions have 2 dimensions"),
        (START, "3.5", "--goal '3.5': 1 values, but the regions have 2 dimensions"),
        (START, "a,b", "--goal 'a,b': not a comma list of 2 numbers"),
        (START, "nan,1", "--goal 'nan,1': not finite"),
    ],
)
def test_bad_configurations_are_input_errors(run_dir, tiny2d, capsys, start, goal, what):
    assert _plan(run_dir, tiny2d, "--start", start, "--goal", goal) == 2
    assert what in capsys.readouterr().err
    assert not (run_dir / "plan.csv").exists()


def test_regions_of_another_dimension_are_an_input_error(run_dir, tmp_path, capsys):
    assert (
        main(
            [
                "plan",
                str(run_dir / "regions.yaml"),
                "--pipeline",
                str(ROOT / "pipelines" / "village.toml"),
                "--start",
                "1,1,1",
                "--goal",
                "2,2,2",
            ]
        )
        == 2
    )
    assert "regions of dimension [2] for the 3-D scene" in capsys.readouterr().err


def test_start_outside_every_region(run_dir, tiny2d, capsys):
    pytest.importorskip("pydrake")
    assert _plan(run_dir, tiny2d, "--start", "2.0,1.2", "--goal", GOAL) == 1
    err = capsys.readouterr().err
    assert "vcc plan: no plan: the start [2.0, 1.2] is outside every one of the" in err


def test_start_and_goal_in_different_components(tmp_path, capsys):
    config = load_pipeline(ROOT / "pipelines" / "rooms2d.toml")
    result = Run(config).execute()
    checker = load(config).checker
    labels = connectivity(result.regions, checker.lower, checker.upper).labels
    assert labels.max() >= 1
    write_regions_yaml(tmp_path / "regions.yaml", result.regions)

    def only_in(component):
        for k in np.flatnonzero(labels == component):
            seed = result.regions[k].seed
            holders = {int(labels[j]) for j, r in enumerate(result.regions) if r.contains(seed[None])[0]}
            if holders == {component}:
                return ",".join(repr(float(v)) for v in seed)
        raise AssertionError(f"no seed only in component {component}")

    code = main(
        [
            "plan",
            str(tmp_path / "regions.yaml"),
            "--pipeline",
            str(ROOT / "pipelines" / "rooms2d.toml"),
            "--start",
            only_in(0),
            "--goal",
            only_in(1),
        ]
    )
    assert code == 1
    err = capsys.readouterr().err
    assert "lie in different components of the overlap graph" in err
    assert "component [0]" in err and "component [1]" in err


def test_named_start_from_the_seeds_file(run_dir, tiny2d, capsys):
    pytest.importorskip("pydrake")
    write(tiny2d.parent / "poses.yaml", "home: [0.3, 0.3]\nshelf: [3.5, 2.0]\n")
    seeds = f"sampler.seeds_file={json.dumps(str(tiny2d.parent / 'poses.yaml'))}"
    assert (
        _plan(
            run_dir,
            tiny2d,
            "--set",
            seeds,
            "--start",
            "home",
            "--goal",
            "shelf",
            "--out",
            str(run_dir / "named.csv"),
        )
        == 0
    )
    rows = list(csv.reader((run_dir / "named.csv").open()))
    assert [float(v) for v in rows[1][1:]] == [0.3, 0.3]
    assert _plan(run_dir, tiny2d, "--set", seeds, "--start", "hom", "--goal", "shelf") == 2
    assert "named configurations: home, shelf" in capsys.readouterr().err


def test_the_core_does_not_import_drake():
    code = (
        "import sys, vcc_pipeline.cli, vcc_pipeline.plan, vcc_pipeline.runner; "
        "print('pydrake' in sys.modules)"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert proc.stdout.strip() == "False"
