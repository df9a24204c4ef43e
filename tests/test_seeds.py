"""Seeds from the user (``sampler.seeds_file``): in the first graph, reported after the run."""

from __future__ import annotations

import json

import numpy as np
import pytest

from vcc_pipeline.cli import main
from vcc_pipeline.config import load_pipeline
from vcc_pipeline.context import RunContext
from vcc_pipeline.errors import InputError
from vcc_pipeline.results import load_regions_yaml
from vcc_pipeline.scenes import instantiate, load

from .conftest import PIPELINE_2D, write

# tiny2d's box obstacle, and a closed pocket around [3.5, 3.7]^2 no sample can see out of
SCENE = """
[domain]
lower = [0.0, 0.0]
upper = [4.0, 4.0]

[[obstacles]]
lower = [1.0, 1.0]
upper = [3.0, 1.5]

[[obstacles]]
lower = [3.4, 3.4]
upper = [3.8, 3.5]
[[obstacles]]
lower = [3.4, 3.7]
upper = [3.8, 3.8]
[[obstacles]]
lower = [3.4, 3.5]
upper = [3.5, 3.7]
[[obstacles]]
lower = [3.7, 3.5]
upper = [3.8, 3.7]
"""
SEEDS_CSV = "x,y\n0.5,0.5\n2.0,3.0\n# a comment\n2.0,1.2\n3.6,3.6\n"


@pytest.fixture
def pocket(tmp_path):
    write(tmp_path / "scene.toml", SCENE)
    write(tmp_path / "seeds.csv", SEEDS_CSV)
    return write(tmp_path / "pipeline.toml", PIPELINE_2D)


def _seeds(pipeline, name):
    return f"sampler.seeds_file={json.dumps(str(pipeline.parent / name))}"


def test_each_seed_is_in_a_region_or_the_summary_says_why_not(pocket, tmp_path):
    out = tmp_path / "out"
    assert main(["run", str(pocket), "--out", str(out), "--set", _seeds(pocket, "seeds.csv")]) == 0
    report = json.loads((out / "summary.json").read_text())["required_points"]
    assert report["count"] == 4 and report["covered"] == 2
    p = {r["name"]: r for r in report["points"]}
    assert set(p) == {"row 1 (line 2)", "row 2 (line 3)", "row 3 (line 5)", "row 4 (line 6)"}
    regions = list(load_regions_yaml(out / "regions.yaml").values())
    for name in ("row 1 (line 2)", "row 2 (line 3)"):
        k = p[name]["region"]
        assert regions[k].contains(np.array([p[name]["configuration"]]))[0]
    assert p["row 3 (line 5)"]["region"] is None and p["row 3 (line 5)"]["why_not"] == "in collision"
    assert p["row 4 (line 6)"]["why_not"].startswith("not visible from any clique")


def test_free_seeds_enter_the_first_iteration_only(pocket):
    config = load_pipeline(pocket, [_seeds(pocket, "seeds.csv")])
    loaded = load(config)
    ctx = RunContext(config=config, checker=loaded.checker, scene=loaded.scene)
    sampler = instantiate(config.stages["sampler"])
    first = sampler.sample(ctx, [])
    assert first.shape == (120, 2)  # K in all: 3 free seeds, then 117 uniform ones
    assert np.array_equal(first[:3], [[0.5, 0.5], [2.0, 3.0], [3.6, 3.6]])
    ctx.iteration = 1
    later = sampler.sample(ctx, [])
    assert later.shape == (120, 2) and not np.isin(later[:, 0], [0.5, 2.0, 3.6]).any()


def test_yaml_names_and_npy_rows(pocket, tmp_path):
    write(tmp_path / "seeds.yaml", "home: [0.5, 0.5]\nshelf: [2.0, 3.0]\n")
    np.save(tmp_path / "seeds.npy", np.array([[0.5, 0.5], [2.0, 3.0]]))
    for name, expected in (("seeds.yaml", ["home", "shelf"]), ("seeds.npy", ["row 1", "row 2"])):
        config = load_pipeline(pocket, [_seeds(pocket, name)])
        loaded = load(config)
        ctx = RunContext(config=config, checker=loaded.checker, scene=loaded.scene)
        names, pts = instantiate(config.stages["sampler"]).required_points(ctx)
        assert names == expected and np.array_equal(pts, [[0.5, 0.5], [2.0, 3.0]])


@pytest.mark.parametrize(
    "text, row, what",
    [
        ("0.5,0.5\n1.0\n", "row 2 (line 2)", "1 values, but the scene has 2 dimensions"),
        ("0.5,0.5\n1.0,nan\n", "row 2 (line 2)", "is not finite"),
        (
            "0.5,0.5\n0.7,0.7\n4.5,1.0\n",
            "row 3 (line 3)",
            "coordinate 0 = 4.5 is outside the configuration limits [0.0, 4.0]",
        ),
        ("0.5,0.5\n0.5,abc\n", "row 2 (line 2)", "is not a list of 2 numbers"),
    ],
)
def test_bad_seeds_are_one_input_error_naming_file_and_row(pocket, tmp_path, capsys, text, row, what):
    write(tmp_path / "bad.csv", text)
    out = tmp_path / "out"
    code = main(["run", str(pocket), "--out", str(out), "--set", _seeds(pocket, "bad.csv")])
    err = capsys.readouterr().err
    assert code == 2
    assert f"{tmp_path / 'bad.csv'}: {row}: " in err and what in err and "sampler.seeds_file" in err
    assert err.count("error") == 1
    assert not (out / "summary.json").exists()  # nothing ran
    assert main(["validate", str(pocket), "--set", _seeds(pocket, "bad.csv")]) == 2
    assert what in capsys.readouterr().err


def test_missing_or_unknown_seeds_files(pocket, tmp_path):
    config = load_pipeline(pocket, [_seeds(pocket, "nope.csv")])
    loaded = load(config)
    ctx = RunContext(config=config, checker=loaded.checker, scene=loaded.scene)
    with pytest.raises(InputError, match="nope.csv: seeds file not found"):
        instantiate(config.stages["sampler"]).check_inputs(ctx)
    write(tmp_path / "seeds.txt", "0.5,0.5\n")
    config = load_pipeline(pocket, [_seeds(pocket, "seeds.txt")])
    with pytest.raises(InputError, match=r"must end in \.csv, \.npy, \.yaml, \.yml"):
        instantiate(config.stages["sampler"]).check_inputs(ctx)
