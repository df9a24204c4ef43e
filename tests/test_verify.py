"""vcc verify: independent coverage and per-region collision estimates."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from vcc_pipeline import Region
from vcc_pipeline.cli import main
from vcc_pipeline.config import load_pipeline
from vcc_pipeline.results import write_regions_yaml
from vcc_pipeline.scenes import load_checker
from vcc_pipeline.verify import VerifyOptions, uniform_in_polytope, verify_regions

ROOT = Path(__file__).resolve().parents[1]


def test_hit_and_run_is_uniform():
    rng = np.random.default_rng(0)
    tri = Region(np.array([[-1.0, 0.0], [0.0, -1.0], [1.0, 1.0]]), np.array([0.0, 0.0, 1.0]))
    pts = uniform_in_polytope(tri, 4000, rng)
    assert tri.contains(pts, tol=1e-9).all()
    np.testing.assert_allclose(pts.mean(axis=0), [1 / 3, 1 / 3], atol=0.02)
    # the share below x + y = 1/sqrt(2) is half the triangle's area
    assert abs(np.mean(pts.sum(axis=1) <= 2**-0.5) - 0.5) < 0.03


def test_verify_a_run_and_a_bad_region(tiny2d, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", str(tiny2d), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    capsys.readouterr()
    assert (
        main(
            [
                "verify",
                str(out / "regions.yaml"),
                "--pipeline",
                str(tiny2d),
                "--json",
                "--samples",
                "4000",
                "--region-samples",
                "300",
            ]
        )
        == 0
    )
    report = json.loads(capsys.readouterr().out)
    lo, hi = report["coverage_ci"]
    assert lo <= report["coverage"] <= hi and hi - lo < 0.05
    assert abs(report["coverage"] - summary["coverage"]) < 0.05
    assert len(report["regions"]) == summary["num_regions"]
    assert all(r["collision_fraction"] == 0.0 for r in report["regions"])

    # the whole domain as one region: its colliding share is the obstacles' share of area
    checker = load_checker(load_pipeline(tiny2d))
    whole = Region(np.vstack([np.eye(2), -np.eye(2)]), np.array([4.0, 4.0, 0.0, 0.0]))
    rep = verify_regions({"whole": whole}, checker, VerifyOptions(2000, 4000))
    box_area, triangle_area = 2.0 * 0.5, 0.5 * 1.0 * 1.0
    expected = (box_area + triangle_area) / 16.0
    assert rep["coverage"] == 1.0
    assert abs(rep["regions"][0]["collision_fraction"] - expected) < 0.02
    assert rep["regions"][0]["collision_upper_bound"] > rep["regions"][0]["collision_fraction"]


def test_verify_table_and_bad_input(tiny2d, tmp_path, capsys):
    path = tmp_path / "r.yaml"
    write_regions_yaml(path, [Region(np.vstack([np.eye(2), -np.eye(2)]), np.array([1.0, 1.0, 0.0, 0.0]))])
    assert main(["verify", str(path), "--pipeline", str(tiny2d), "--samples", "500"]) == 0
    out = capsys.readouterr().out
    assert "coverage of C-free" in out and "region_0000" in out
    assert main(["verify", str(tmp_path / "none.yaml"), "--pipeline", str(tiny2d)]) == 2
    assert capsys.readouterr().err.strip() == f"vcc: error: {tmp_path / 'none.yaml'}: regions file not found"
    (tmp_path / "junk.yaml").write_text("a: [1, 2\n")
    assert main(["verify", str(tmp_path / "junk.yaml"), "--pipeline", str(tiny2d)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"vcc: error: {tmp_path / 'junk.yaml'}: not a regions file"), err
    assert "line 1" in err


@pytest.mark.parametrize("name", sorted(p.stem for p in (ROOT / "pipelines").glob("*.toml")))
def test_verify_works_on_every_pipeline(name, tmp_path, capsys):
    """A small box around a free configuration, verified against each shipped pipeline."""
    pipeline = ROOT / "pipelines" / f"{name}.toml"
    checker = load_checker(load_pipeline(pipeline))
    rng = np.random.default_rng(1)
    q = rng.uniform(checker.lower, checker.upper, size=(500, checker.dimension))
    q = q[checker.check_points(q)][0]
    half = 0.02 * (checker.upper - checker.lower)
    n = checker.dimension
    box = Region(np.vstack([np.eye(n), -np.eye(n)]), np.concatenate([q + half, -(q - half)]))
    path = tmp_path / "r.yaml"
    write_regions_yaml(path, [box])
    assert (
        main(
            [
                "verify",
                str(path),
                "--pipeline",
                str(pipeline),
                "--json",
                "--samples",
                "300",
                "--region-samples",
                "100",
            ]
        )
        == 0
    )
    report = json.loads(capsys.readouterr().out)
    assert {"coverage", "coverage_ci", "regions"} <= report.keys()
    assert 0 <= report["regions"][0]["collision_fraction"] <= 1


def test_regions_checked_against_their_own_obstacles(tiny2d):
    """``collision_checker``: a region that reaches into the padding collides for the
    padded checker, not for the scene's own obstacles; coverage is the checker's."""
    from vcc_polytope.checker import PolytopeChecker

    padded = load_checker(load_pipeline(tiny2d, ["visibility.padding=0.2"]))
    bare = PolytopeChecker(padded.scene, padding=0.0)
    # the scene's obstacle is [1, 3] x [1, 1.5]: this box touches it from below
    box = Region(np.vstack([np.eye(2), -np.eye(2)]), np.array([3.0, 1.0, -1.0, 0.0]))
    opts = VerifyOptions(samples=500, region_samples=400)
    assert verify_regions({"r": box}, padded, opts)["regions_in_collision"] == 1
    mixed = verify_regions({"r": box}, padded, opts, collision_checker=bare)
    assert mixed["regions_in_collision"] == 0
    assert mixed["coverage"] == verify_regions({"r": box}, padded, opts)["coverage"]


def _box(lower, upper, lo_share, hi_share) -> Region:
    n = lower.shape[0]
    lo, hi = lower + lo_share * (upper - lower), lower + hi_share * (upper - lower)
    return Region(np.vstack([np.eye(n), -np.eye(n)]), np.concatenate([hi, -lo]))


@pytest.mark.xdist_group("spheres")
def test_verify_of_a_spheres_pipeline_checks_with_drake(tmp_path, capsys):
    """A conservative visibility checker (spheres) is verified with its exact
    counterpart (drake) by default: the report names it, and its numbers are those of
    the same verify with ``--set visibility.backend=drake``; ``--checker run`` checks
    with the spheres, which call more of the same regions colliding."""
    pytest.importorskip("pydrake")
    pytest.importorskip("numba")
    pipeline = ROOT / "pipelines" / "flipper3.toml"
    checker = load_checker(load_pipeline(pipeline))
    path = tmp_path / "r.yaml"
    # the whole box (a fifth of it collides) and a smaller box in a corner
    write_regions_yaml(
        path, [_box(checker.lower, checker.upper, 0.0, 1.0), _box(checker.lower, checker.upper, 0.1, 0.4)]
    )
    spheres = ["--set", "visibility.backend=spheres", "--set", f"visibility.cache_dir={tmp_path / 'cache'}"]
    small = ["--samples", "2000", "--region-samples", "3000", "--json"]

    def verify(*args: str) -> dict:
        assert main(["verify", str(path), "--pipeline", str(pipeline), *small, *args]) == 0
        return json.loads(capsys.readouterr().out)

    exact = verify(*spheres)
    drake = verify("--set", "visibility.backend=drake")
    run = verify(*spheres, "--checker", "run")
    assert (exact["checker"], exact["run_checker"]) == ("drake", "spheres")
    assert (drake["checker"], drake["run_checker"]) == ("drake", "drake")
    assert (run["checker"], run["run_checker"]) == ("spheres", "spheres")
    numbers = ("coverage", "coverage_ci", "coverage_samples", "regions", "regions_in_collision")
    assert {k: exact[k] for k in numbers} == {k: drake[k] for k in numbers}
    whole_exact, whole_run = exact["regions"][0], run["regions"][0]
    assert 0.1 < whole_exact["collision_fraction"] < 0.3
    # the spheres give up free space (under 1 % of the box on flipper3 at the default protrusion)
    assert whole_run["collision_fraction"] > whole_exact["collision_fraction"]

    # the table says which checker it used and how to choose the other
    assert main(["verify", str(path), "--pipeline", str(pipeline), "--samples", "300", *spheres]) == 0
    text = capsys.readouterr().out
    assert (
        "checker: drake (the exact counterpart of the pipeline's spheres; --checker run uses spheres)" in text
    )


def test_api_verify_checks_with_the_exact_view(tmp_path):
    pytest.importorskip("pydrake")
    pytest.importorskip("numba")
    from vcc_pipeline import api

    sets = ["visibility.backend=spheres", f"visibility.cache_dir={tmp_path / 'cache'}"]
    pipe = api.load(ROOT / "pipelines" / "flipper3.toml", sets)
    box = _box(pipe.checker.lower, pipe.checker.upper, 0.0, 1.0)
    small = {"samples": 500, "region_samples": 500}
    exact = pipe.verify([box], **small)
    drake = api.load(ROOT / "pipelines" / "flipper3.toml", ["visibility.backend=drake"]).verify(
        [box], **small
    )
    assert exact["checker"] == "drake" and exact["regions"] == drake["regions"]
    assert pipe.verify([box], checker="run", **small)["checker"] == "spheres"


def test_verify_of_an_exact_pipeline_names_its_checker(tiny2d, tmp_path, capsys):
    path = tmp_path / "r.yaml"
    write_regions_yaml(path, [Region(np.vstack([np.eye(2), -np.eye(2)]), np.array([1.0, 1.0, 0.0, 0.0]))])
    reports = []
    for which in ("exact", "run"):
        args = ["verify", str(path), "--pipeline", str(tiny2d), "--samples", "300", "--json"]
        assert main([*args, "--checker", which]) == 0
        reports.append(json.loads(capsys.readouterr().out))
    assert reports[0] == reports[1] and reports[0]["checker"] == "polytope"
    with pytest.raises(SystemExit) as stop:  # argparse's usage error
        main(["verify", str(path), "--pipeline", str(tiny2d), "--checker", "fast"])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "--checker" in err and "'exact', 'run'" in err
