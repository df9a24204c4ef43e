"""The example-robot-data Panda, its URDF as shipped (package paths, STL meshes and the
mimic finger joint untouched), runs with drake, fcl and pybullet by writing only a
pipeline file (pipelines/panda.toml; issue 15, "Done when"). Needs the `robots` extra."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from vcc_pipeline.cli import main
from vcc_pipeline.config import load_pipeline
from vcc_pipeline.scenes import load
from vcc_urdf.packages import find_package

ROOT = Path(__file__).resolve().parents[1]
PIPELINE = ROOT / "pipelines" / "panda.toml"
_SHARE, _ = find_package("example-robot-data", ROOT / "x.urdf")
if _SHARE is None:
    pytest.skip("example-robot-data is not installed (pip install -e '.[robots]')", allow_module_level=True)
PANDA = _SHARE / "robots" / "panda_description" / "urdf" / "panda.urdf"
ARM = [f"panda_joint{i}" for i in range(1, 8)]


def _set_file() -> list[str]:
    return ["--set", f"scene.file={PANDA}"]


def test_urdf_is_as_shipped():
    text = PANDA.read_text()
    assert "package://example-robot-data/" in text and '<mimic joint="panda_finger_joint1"/>' in text
    assert ".stl" in text


@pytest.mark.parametrize(
    "backend,inflator", [("drake", "iris-zo"), ("fcl", "oracle-zo"), ("pybullet", "oracle-zo")]
)
def test_panda_runs(tmp_path, backend, inflator, capsys):
    out = tmp_path / "out"
    rc = main(
        [
            "run",
            str(PIPELINE),
            *_set_file(),
            "--set",
            f"visibility.backend={backend}",
            "--set",
            f"inflator.backend={inflator}",
            "--set",
            "visibility.num_threads=2",
            "--out",
            str(out),
        ]
    )
    assert rc == 0, capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["dimension"] == 7 and summary["num_regions"] >= 1
    assert summary["backends"]["visibility"]["name"] == backend


def test_checkers_agree_on_the_panda():
    cfgs = {
        b: load_pipeline(
            PIPELINE,
            [
                f"scene.file={PANDA}",
                f"visibility.backend={b}",
                "visibility.num_threads=1",
                "inflator.backend=oracle-zo",
            ],
        )
        for b in ("drake", "fcl", "pybullet")
    }
    checkers = {b: load(c).checker for b, c in cfgs.items()}
    assert all(c.dof_names == ARM for c in checkers.values())
    c = checkers["drake"]
    q = np.random.default_rng(0).uniform(c.lower, c.upper, size=(1000, 7))
    free = {b: ch.check_points(q) for b, ch in checkers.items()}
    assert 0.2 < free["drake"].mean() < 0.95  # the table and the shelf are in the way
    assert (free["drake"] != free["fcl"]).sum() <= 5
    assert (free["drake"] != free["pybullet"]).sum() <= 5
