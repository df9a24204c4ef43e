"""The vcc command: exit status 0 / 1 / 2 and messages on stderr, never a traceback."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from vcc_pipeline import StageError
from vcc_pipeline.cli import main

from .conftest import PIPELINE_2D, write


def test_plugins_json_lists_every_stage(capsys):
    assert main(["plugins", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    keys = {(r["stage"], r["name"]) for r in rows}
    for want in [
        ("sampler", "uniform"),
        ("visibility", "polytope"),
        ("clique_cover", "greedy"),
        ("ellipsoid", "mvee"),
        ("inflator", "iris"),
        ("coverage", "monte-carlo"),
    ]:
        assert want in keys
    for r in rows:
        assert {"stage", "name", "origin", "params"} <= r.keys()


def test_plugins_text(capsys):
    assert main(["plugins"]) == 0
    out = capsys.readouterr().out
    assert "[clique_cover]" in out and "greedy" in out and "min_clique_size" in out


def test_validate_ok(tiny2d, capsys):
    assert main(["validate", str(tiny2d)]) == 0
    assert "valid" in capsys.readouterr().out


@pytest.mark.parametrize(
    "old, new, needle, allowed",
    [
        (
            'backend = "greedy"',
            'backend = "nope"',
            "clique_cover.backend = 'nope'",
            ["cpsat", "greedy", "singletons"],
        ),
        (
            "coverage_threshold = 0.85",
            "coverage_threshold = 2",
            "pipeline.coverage_threshold = 2.0",
            ["0 < value <= 1"],
        ),
        ("num_samples = 120", "num_samples = 2", "sampler.num_samples = 2", [">= 4"]),
        (
            'file = "scene.toml"',
            'file = "missing.toml"',
            "scene.file = '{dir}/missing.toml': scene file not found",
            [],
        ),
        (
            "max_iterations = 20",
            "max_iterationz = 20",
            "pipeline.max_iterationz: unknown key",
            ["coverage_threshold", "max_iterations", "seed", "time_limit_s"],
        ),
    ],
)
def test_bad_input_exits_2(tmp_path, tiny2d, capsys, old, new, needle, allowed):
    """One message: the file, the key (and value), and the allowed values where there is a set."""
    path = write(tmp_path / "bad.toml", PIPELINE_2D.replace(old, new))
    for cmd in (["validate", str(path)], ["run", str(path), "--out", str(tmp_path / "o")]):
        assert main(cmd) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"vcc: error: {path}: {needle.format(dir=tmp_path)}"), err
        if allowed:
            listed = err.split("(allowed: ", 1)[1]
            assert all(a in listed for a in allowed), err
        assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()  # nothing started


@pytest.mark.parametrize(
    "scene, needle",
    [
        (
            "[domain]\nlower = [1.0, 0.0]\nupper = [0.0, 1.0]\n",
            "domain.upper[0] = 0.0: domain upper bound must exceed the lower bound 1.0 on axis 0 "
            "(allowed: a number > 1.0)",
        ),
        (
            "[domain]\nlower = [0.0, 0.0]\nupper = [1.0, 1.0]\n"
            "[[obstacles]]\nlower = [0.1, 0.1, 0.1]\nupper = [0.2, 0.2, 0.2]\n",
            "obstacles[0].lower = [0.1, 0.1, 0.1]: expected 2 numbers (the domain's dimension), got 3 "
            "(allowed: an array of 2 numbers)",
        ),
        ("[domain\n", "not valid TOML: Expected ']' at the end of a table declaration (at line 1, column 8)"),
    ],
)
def test_bad_scene_exits_2(tmp_path, tiny2d, capsys, scene, needle):
    (tiny2d.parent / "scene.toml").write_text(scene)
    assert main(["validate", str(tiny2d)]) == 2
    err = capsys.readouterr().err
    assert err.strip() == f"vcc: error: {tiny2d.parent / 'scene.toml'}: {needle}"


def test_usage_error_exits_2(capsys):
    assert main(["run"]) == 2
    assert "vcc run needs a PIPELINE file (or --resume DIR)" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        main(["run", "p.toml", "--bogus"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "unrecognized arguments: --bogus" in err and "{run,validate,ablate,verify,plan,plugins}" in err


def test_stage_failure_exits_1_and_keeps_results(tmp_path, tiny2d, capsys, monkeypatch):
    """A stage raising mid-run: exit 1, and regions/summary computed so far are written."""
    import vcc_cliques.greedy as greedy_mod

    calls = {"n": 0}
    original = greedy_mod.GreedyCliqueCover.cover

    def flaky(self, ctx, graph, points):
        calls["n"] += 1
        if calls["n"] == 2:
            raise StageError("clique_cover", "greedy", "injected failure")
        return original(self, ctx, graph, points)

    monkeypatch.setattr(greedy_mod.GreedyCliqueCover, "cover", flaky)
    out = tmp_path / "out"
    code = main(["run", str(tiny2d), "--out", str(out), "--set", "pipeline.coverage_threshold=1.0"])
    assert code == 1
    assert "injected failure" in capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["terminated_by"] == "error"
    assert summary["iterations"] == 1
    assert summary["num_regions"] > 0
    assert (out / "regions.yaml").exists()


def test_console_script(tiny2d):
    """The installed `vcc` script (next to this Python) works as the in-process main."""
    vcc = Path(sys.executable).parent / "vcc"
    assert vcc.exists(), "the vcc console script is not installed"
    proc = subprocess.run([vcc, "validate", str(tiny2d)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    proc = subprocess.run([vcc, "run", str(tiny2d) + ".nope"], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip() == f"vcc: error: {tiny2d}.nope: pipeline file not found"
