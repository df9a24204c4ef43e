# ruff: noqa: E501  (URDF text)
"""The ``spheres`` visibility backend: registration, the checker it builds, bad input."""

from __future__ import annotations

import pickle
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from vcc_pipeline import ConfigError, SceneError

pytest.importorskip("numba")
from vcc_spheres.plugin import SpheresParams, SpheresVisibility, vcc_register_backends  # noqa: E402
from vcc_urdf.urdf import UrdfSceneOptions  # noqa: E402

# One xdist worker runs every test that compiles the sphere kernels (pyproject.toml, addopts).
pytestmark = pytest.mark.xdist_group("spheres")

ROOT = Path(__file__).resolve().parents[1]

ARM = """<?xml version="1.0"?>
<robot name="arm">
  <link name="base"><collision><geometry><box size="0.2 0.2 0.1"/></geometry></collision></link>
  <link name="l1"><collision><origin xyz="0 0 0.2"/><geometry><cylinder radius="0.04" length="0.3"/></geometry></collision></link>
  <link name="l2"><collision><origin xyz="0.15 0 0"/><geometry><box size="0.3 0.05 0.05"/></geometry></collision></link>
  <joint name="j1" type="{j1}"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.05"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.4"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2"/></joint>
</robot>
"""


@dataclass(frozen=True)
class Scene:
    """Stands in for the ``robot`` scene backend's object (RobotScene: file, options)."""

    file: Path
    options: object


def _scene(tmp_path, j1="revolute", **options) -> Scene:
    f = tmp_path / "arm.urdf"
    f.write_text(ARM.format(j1=j1))
    return Scene(f, UrdfSceneOptions(**options))


def test_registered_with_its_parameters_and_requirement():
    from vcc_pipeline.capabilities import RobotScene

    (backend,) = vcc_register_backends()
    assert (backend.stage, backend.name) == ("visibility", "spheres")
    assert backend.requires == (RobotScene,)
    assert backend.extra == "spheres" and backend.needs == ("numba",)
    assert SpheresParams().edge_mode == "certified"


def test_checker_from_a_robot_scene(tmp_path):
    box = (0.3, 0.0, 0.45, 0.1, 0.4, 0.3)
    scene = _scene(tmp_path, boxes=(box,))
    params = SpheresParams(
        protrusion=0.02, cache_dir=tmp_path / "cache", export_urdf=tmp_path / "spheres.urdf"
    )
    checker = SpheresVisibility(params).checker(scene)
    assert isinstance(scene, __import__("vcc_pipeline.capabilities", fromlist=["RobotScene"]).RobotScene)
    assert checker.dimension == 2 and (tmp_path / "spheres.urdf").is_file()
    # l2 points along +x at j1 = 0 into the box at x = 0.25..0.35; at j1 = pi it points away
    free = checker.check_points(np.array([[0.0, 0.0], [3.0, 0.0]]))
    assert free.tolist() == [False, True]
    c = checker.clearance(np.array([[0.0, 0.0], [3.0, 0.0]]))
    assert c[0] < 0 < c[1]
    assert checker.check_segments(np.array([[3.0, 0.0]]), np.array([[-3.0, 0.0]])).tolist() == [False]
    assert checker.check_segments(np.array([[3.0, 0.0]]), np.array([[2.0, 0.5]])).tolist() == [True]
    g = checker.visibility_graph(np.array([[3.0, 0.0], [2.0, 0.5], [0.0, 0.0], [-3.0, 0.0]]))
    assert g[0, 1] and not g[0, 2] and not g[0, 3] and not g[2, 3]
    again = pickle.loads(pickle.dumps(checker))
    assert again.check_points(np.array([[3.0, 0.0]])).tolist() == [True]


def test_sampled_and_certified_agree_on_a_clear_case(tmp_path):
    scene = _scene(tmp_path, boxes=((0.3, 0.0, 0.45, 0.1, 0.4, 0.3),))
    for mode in ("certified", "sampled"):
        checker = SpheresVisibility(
            SpheresParams(protrusion=0.02, edge_mode=mode, cache_dir=tmp_path / "c")
        ).checker(scene)
        assert checker.check_segments(
            np.array([[3.0, 0.0], [3.0, 0.0]]), np.array([[-3.0, 0.0], [2.0, 0.5]])
        ).tolist() == [False, True]


def test_an_unbounded_joint_names_the_joint_and_the_keys(tmp_path):
    scene = _scene(tmp_path, j1="continuous")
    with pytest.raises(SceneError) as err:
        SpheresVisibility(SpheresParams(cache_dir=tmp_path / "c")).checker(scene)
    assert "j1" in str(err.value) and "lower" in str(err.value) and "upper" in str(err.value)


def test_a_budget_too_small_for_the_protrusion_names_link_and_key(tmp_path):
    with pytest.raises(ConfigError) as err:
        SpheresVisibility(SpheresParams(protrusion=0.001, max_spheres=3, cache_dir=tmp_path / "c")).checker(
            _scene(tmp_path)
        )
    text = str(err.value)
    assert "visibility.protrusion" in text and "visibility.max_spheres = 3" in text
    assert "link 'l1'" in text or "link 'l2'" in text


def test_a_shipped_pipeline_loads_with_spheres_through_the_robot_scene(tmp_path):
    from vcc_pipeline import scenes
    from vcc_pipeline.config import load_pipeline
    from vcc_spheres.checker import SphereChecker

    config = load_pipeline(
        ROOT / "pipelines" / "flipper3.toml",
        [
            "visibility.backend=spheres",
            "inflator.backend=oracle-zo",
            f"visibility.cache_dir={tmp_path / 'cache'}",
            "visibility.protrusion=0.02",
        ],
    )
    loaded = scenes.load(config)
    assert isinstance(loaded.checker, SphereChecker)
    assert loaded.checker.dimension == 3
    q = np.random.default_rng(0).uniform(loaded.checker.lower, loaded.checker.upper, (500, 3))
    assert 0 < loaded.checker.check_points(q).mean() < 1
