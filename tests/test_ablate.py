"""``vcc ablate``: study files, parallel runs, the table, the combined trace, resuming."""

from __future__ import annotations

import csv
import importlib.util
import io
import json
import os
from pathlib import Path

import pytest

from vcc_pipeline.cli import main as vcc
from vcc_pipeline.errors import ConfigError, InputError
from vcc_pipeline.study import load_study, plan_runs, run_study

from .conftest import PIPELINE_2D, SCENE_2D, write

ROOT = Path(__file__).resolve().parents[1]
ROOMS2D = ROOT / "pipelines" / "rooms2d.toml"


def _study(tmp_path: Path, text: str, name: str = "study.toml") -> Path:
    return write(tmp_path / name, text)


def test_two_variants_two_seeds_and_resume(tmp_path, capsys):
    pytest.importorskip("rerun")
    import rerun as rr

    from vcc_rerun.reading import read_recording, recording_ids

    base = os.path.relpath(ROOMS2D, tmp_path / "studies")
    study = _study(
        tmp_path / "studies",
        f"""
        base = "{base}"
        seeds = [0, 1]
        [set]
        "pipeline.max_iterations" = 3
        [grid]
        "sampler.num_samples" = [100, 200]
    """,
    )
    out = tmp_path / "out"
    assert vcc(["ablate", str(study), "--out", str(out), "--workers", "2"]) == 0
    err = capsys.readouterr().err
    assert "2 variants x 2 seeds = 4 runs; 0 finished earlier, 4 to run" in err
    assert err.count("regions, coverage") == 4

    rows = list(csv.DictReader((out / "results.csv").open()))
    assert [r["variant"] for r in rows] == ["num_samples=100", "num_samples=200"]
    assert [r["K"] for r in rows] == ["100", "200"] and {r["alpha"] for r in rows} == {"0.9"}
    assert {r["s_min"] for r in rows} == {"5"} and {r["runs"] for r in rows} == {"2"}
    md = (out / "results.md").read_text()
    assert len([line for line in md.splitlines() if line.startswith("| num_samples=")]) == 2
    assert (
        "| variant | sampler.num_samples | alpha | K | s_min | regions | runtime (s) | coverage | runs |"
        in md
    )

    runs = sorted(p.name for p in (out / "runs").iterdir())
    assert runs == [
        "num_samples=100-seed0",
        "num_samples=100-seed1",
        "num_samples=200-seed0",
        "num_samples=200-seed1",
    ]
    regions = {}
    for name in runs:
        summary = json.loads((out / "runs" / name / "summary.json").read_text())
        assert recording_ids(out / "runs" / name / "trace.rrd") == [("rooms2d", name)]
        assert summary["seed"] == int(name[-1])
        regions.setdefault(name.split("-")[0], []).append(summary["num_regions"])
        rec = read_recording(out / "runs" / name / "trace.rrd")
        assert rec.scalars("metrics/coverage")[1][-1] == summary["coverage"]
    mean = sum(regions["num_samples=100"]) / 2
    assert float(rows[0]["regions_mean"]) == pytest.approx(mean)

    combined = read_recording(out / "ablation.rrd")
    assert combined.application_id == "ablation:study"
    for name in runs:
        variant, seed = name.rsplit("-", 1)
        part = rr.escape_entity_path_part(variant)
        for metric in ("coverage", "regions"):
            assert f"{metric}/{part}/{seed}" in combined.rows
        summary = json.loads((out / "runs" / name / "summary.json").read_text())
        its, reg = combined.scalars(f"regions/{part}/{seed}")
        assert its[0] == 0 and its[-1] == summary["iterations"] and reg[-1] == summary["num_regions"]
        t, cov = combined.scalars(f"coverage/{part}/{seed}", timeline="wall_time")
        assert cov[-1] == summary["coverage"]
    assert "results" in combined.rows

    # running again resumes: nothing is repeated ...
    stamps = {n: (out / "runs" / n / "summary.json").stat().st_mtime_ns for n in runs}
    stream = io.StringIO()
    again = run_study(load_study(study), out, workers=2, stream=stream)
    assert again.ran == [] and sorted(again.skipped) == runs
    assert "4 finished earlier, 0 to run" in stream.getvalue()
    assert stamps == {n: (out / "runs" / n / "summary.json").stat().st_mtime_ns for n in runs}
    assert list(csv.DictReader((out / "results.csv").open())) == rows
    # ... except a run that did not finish, or whose pipeline changed
    (out / "runs" / runs[1] / "summary.json").unlink()
    third = run_study(load_study(study), out, workers=1, stream=io.StringIO())
    assert third.ran == [runs[1]] and len(third.skipped) == 3


def test_study_validation(tmp_path, registry, capsys):
    write(tmp_path / "scene.toml", SCENE_2D)
    write(tmp_path / "pipeline.toml", PIPELINE_2D)

    def error(text: str) -> ConfigError:
        with pytest.raises(ConfigError) as info:
            load_study(_study(tmp_path, text), registry=registry)
        assert str(tmp_path / "study.toml") in str(info.value)
        return info.value

    e = error('base = "pipeline.toml"\nseed = [1]\n')
    assert e.key == "seed" and "allowed: name, base, seeds, set, grid" in str(e)
    assert "required key is missing" in str(error("seeds = [1]\n"))
    assert "pipeline file not found" in str(error('base = "nope.toml"\n'))
    e = error('base = "pipeline.toml"\nseeds = [0, -1]\n')
    assert e.key == "seeds" and "integers >= 0" in str(e)
    e = error('base = "pipeline.toml"\n[grid]\n"sampler.num_samples" = 100\n')
    assert e.key == 'grid."sampler.num_samples"' and "non-empty array" in str(e)
    e = error('base = "pipeline.toml"\n[grid]\n"sampler.num_sample" = [100, 200]\n')
    assert e.key == 'grid."sampler.num_sample"' and "num_samples" in str(e)  # allowed keys listed
    e = error('base = "pipeline.toml"\n[grid]\n"clique_cover.backend" = ["greedy", "nope"]\n')
    assert "variant backend=nope" in str(e) and "greedy" in str(e)
    e = error('base = "pipeline.toml"\n[set]\n"pipeline.seed" = 3\n')
    assert "seeds = [...]" in str(e)
    e = error(
        'base = "pipeline.toml"\n[set]\n"sampler.num_samples" = 1\n"clique_cover.min_clique_size" = 4\n'
    )
    assert "smaller than s_min" in str(e)
    # through the CLI: exit status 2 and the message on stderr
    bad = _study(tmp_path, 'base = "pipeline.toml"\nbogus = 1\n', name="bad.toml")
    assert vcc(["ablate", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert capsys.readouterr().err.strip() == (
        f"vcc: error: {bad}: bogus: unknown key (allowed: name, base, seeds, set, grid, tracer)"
    )


def test_study_keys_and_paths(tmp_path, registry):
    write(tmp_path / "p" / "scene.toml", SCENE_2D)
    write(tmp_path / "p" / "pipeline.toml", PIPELINE_2D)
    write(tmp_path / "s" / "other-scene.toml", SCENE_2D)
    study = load_study(
        _study(
            tmp_path / "s",
            """
        name = "paths"
        base = "../p/pipeline.toml"
        [set.scene]
        file = "other-scene.toml"
        [grid]
        "clique_cover.min_clique_size" = [4, 6]
        "sampler.num_samples" = [50, 60, 70]
    """,
        ),
        registry=registry,
    )
    assert study.name == "paths" and study.seeds == (3,)  # the base pipeline's seed
    assert len(study.variants) == 6
    assert study.variants[0].name == "min_clique_size=4,num_samples=50"
    # a path set in a study resolves against the study file's folder
    scene = str((tmp_path / "s" / "other-scene.toml").resolve())
    assert all(v.overrides["scene.file"] == scene for v in study.variants)
    tasks = plan_runs(study)
    assert [t.run_id for t in tasks][:2] == [
        "min_clique_size=4,num_samples=50-seed3",
        "min_clique_size=4,num_samples=60-seed3",
    ]


@pytest.mark.skipif(importlib.util.find_spec("ray") is not None, reason="ray is installed")
def test_ray_executor_without_ray(tmp_path, registry):
    write(tmp_path / "scene.toml", SCENE_2D)
    write(tmp_path / "pipeline.toml", PIPELINE_2D)
    study = load_study(_study(tmp_path, 'base = "pipeline.toml"\n'), registry=registry)
    with pytest.raises(InputError, match=r"pip install 'vcc-pipeline\[ray\]'"):
        run_study(study, tmp_path / "out", executor="ray", stream=io.StringIO())


@pytest.mark.slow
def test_ray_executor(tmp_path):
    ray = pytest.importorskip("ray")
    pytest.importorskip("rerun")
    base = os.path.relpath(ROOMS2D, tmp_path)
    study = load_study(_study(tmp_path, f'base = "{base}"\nseeds = [0, 1]\n'))
    try:
        result = run_study(study, tmp_path / "out", executor="ray", workers=2, stream=io.StringIO())
    finally:
        ray.shutdown()
    assert sorted(result.ran) == ["base-seed0", "base-seed1"] and not result.failed
    for name in result.ran:  # the files came back from the workers' temporary folders
        assert (tmp_path / "out" / "runs" / name / "trace.rrd").is_file()
    assert len(list(csv.DictReader((tmp_path / "out" / "results.csv").open()))) == 1


@pytest.mark.parametrize("name", sorted(p.stem for p in (ROOT / "studies").glob("*.toml")))
def test_every_shipped_study_loads(name):
    study = load_study(ROOT / "studies" / f"{name}.toml")
    assert plan_runs(study)
