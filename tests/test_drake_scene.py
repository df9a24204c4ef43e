"""Drake robot scenes: loading, [scene] options and their errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pydrake")

from vcc_drake.checker import DrakeChecker, DrakePlant  # noqa: E402
from vcc_pipeline import ConfigError, SceneError  # noqa: E402
from vcc_pipeline.cli import main  # noqa: E402
from vcc_pipeline.config import load_pipeline  # noqa: E402
from vcc_pipeline.scenes import load_checker  # noqa: E402
from vcc_urdf.options import RobotSceneOptions  # noqa: E402

from .conftest import write  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FLIPPER = ROOT / "scenes" / "flipper3.urdf"
PIPELINE = ROOT / "pipelines" / "flipper3.toml"

LINK = """
  <link name="{name}">
    <inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="{x} 0 0"/><geometry>{geom}</geometry></collision>
  </link>"""


def _urdf(
    tmp_path,
    joint_type="revolute",
    limits=True,
    geom='<box size="0.2 0.05 0.05"/>',
    name="robot.urdf",
    root_weld=False,
):
    lim = '<limit lower="-1" upper="1" effort="1" velocity="1"/>' if limits else ""
    text = f"""<?xml version="1.0"?>
<robot name="r">
  {'<link name="world"/><joint name="w" type="fixed"><parent link="world"/><child link="base"/></joint>' if root_weld else ""}
  {LINK.format(name="base", x=0, geom='<box size="0.05 0.05 0.05"/>')}
  {LINK.format(name="l1", x=0.2, geom=geom)}
  <joint name="j1" type="{joint_type}"><parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/>{lim}</joint>
</robot>"""
    return write(tmp_path / name, text)


def test_flipper3_loads_with_limits_from_file():
    c = DrakeChecker(FLIPPER, num_threads=1)
    assert c.dimension == 3
    assert c.dof_names == ["arm_shoulder", "arm_elbow", "flipper_hinge"]
    np.testing.assert_allclose(c.lower, [-1.6, -2.6, -1.6])
    np.testing.assert_allclose(c.upper, [1.6, 2.6, 1.6])
    assert isinstance(c, DrakePlant)
    diagram, plant = c.drake_plant()
    assert plant.num_positions() == 3 and c.drake_collision_checker() is c.drake_checker


def test_limit_override_and_errors():
    c = DrakeChecker(FLIPPER, RobotSceneOptions(lower=(-1, -1, -1), upper=(1, 1, 1)), num_threads=1)
    np.testing.assert_allclose(c.upper, [1, 1, 1])
    with pytest.raises(ConfigError, match="scene.lower"):
        DrakeChecker(FLIPPER, RobotSceneOptions(lower=(-1, -1)), num_threads=1)
    with pytest.raises(ConfigError, match="scene.upper"):
        DrakeChecker(FLIPPER, RobotSceneOptions(upper=(-2, -3, -2)), num_threads=1)


def test_unknown_names_are_config_errors():
    with pytest.raises(ConfigError, match="scene.base_link.*nope"):
        DrakeChecker(FLIPPER, RobotSceneOptions(base_link="nope"), num_threads=1)
    with pytest.raises(ConfigError, match="scene.robot_models.*nope"):
        DrakeChecker(FLIPPER, RobotSceneOptions(robot_models=("nope",)), num_threads=1)
    with pytest.raises(ConfigError, match="scene.weld_joints.*nope"):
        DrakeChecker(FLIPPER, RobotSceneOptions(weld_joints=("nope",)), num_threads=1)
    with pytest.raises(ConfigError, match=r"scene.boxes\[0\]"):
        DrakeChecker(FLIPPER, RobotSceneOptions(boxes=((0.0, 0.0, 0.0, 1.0),)), num_threads=1)
    DrakeChecker(FLIPPER, RobotSceneOptions(base_link="arm_base"), num_threads=1)


def test_weld_joint_removes_a_dof():
    c = DrakeChecker(
        FLIPPER, RobotSceneOptions(weld_joints=("flipper_hinge",), weld_positions=(1.5,)), num_threads=1
    )
    assert c.dof_names == ["arm_shoulder", "arm_elbow"]


def test_extra_box_is_an_obstacle():
    q = np.zeros((1, 3))
    q[0, 2] = 1.5  # flipper out of the arm's way
    base = DrakeChecker(FLIPPER, num_threads=1)
    assert base.check_points(q).all()
    boxed = DrakeChecker(FLIPPER, RobotSceneOptions(boxes=((-0.3, 0.0, 0.0, 0.1, 0.1, 0.1),)), num_threads=1)
    assert not boxed.check_points(q).any()


def test_padding_shrinks_free_space():
    rng = np.random.default_rng(1)
    base = DrakeChecker(FLIPPER, num_threads=1)
    pts = rng.uniform(base.lower, base.upper, size=(3000, 3))
    padded = DrakeChecker(FLIPPER, RobotSceneOptions(padding=0.05), num_threads=1)
    a, b = base.check_points(pts), padded.check_points(pts)
    assert not np.any(b & ~a) and b.sum() < a.sum()


def test_bad_models(tmp_path):
    with pytest.raises(SceneError, match="not found"):
        DrakeChecker(tmp_path / "missing.urdf", num_threads=1)
    with pytest.raises(SceneError, match="unbounded"):
        DrakeChecker(_urdf(tmp_path, "continuous", limits=False), num_threads=1)
    with pytest.raises(SceneError, match="no movable joint"):
        DrakeChecker(_urdf(tmp_path, "fixed", limits=False), num_threads=1)
    bad = write(tmp_path / "broken.urdf", "<robot name='x'><link name='a'></robot")
    with pytest.raises(SceneError, match="parse"):
        DrakeChecker(bad, num_threads=1)
    mesh = _urdf(tmp_path, geom='<mesh filename="nothere.stl"/>', name="mesh.urdf")
    with pytest.raises(SceneError, match="nothere.stl"):
        DrakeChecker(mesh, num_threads=1)
    # A continuous joint is fine once its limits are overridden.
    c = DrakeChecker(
        _urdf(tmp_path, "continuous", limits=False),
        RobotSceneOptions(lower=(-3.0,), upper=(3.0,)),
        num_threads=1,
    )
    assert c.dimension == 1


def test_root_link_is_welded_and_stl_is_converted(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    trimesh.creation.box(extents=(0.2, 0.05, 0.05)).export(tmp_path / "bar.stl")
    f = _urdf(tmp_path, geom='<mesh filename="bar.stl"/>', name="stl.urdf")
    cache = tmp_path / "cache"
    c = DrakeChecker(f, RobotSceneOptions(mesh_cache=cache), num_threads=1)
    assert c.dimension == 1  # base welded, no floating joint
    assert list(cache.glob("bar-*.obj"))
    assert (tmp_path / "stl.urdf").read_text().count("bar.stl") == 1  # file untouched


def _flipper_pipeline(tmp_path):
    pipe = tmp_path / "p.toml"
    pipe.write_text(PIPELINE.read_text().replace("../scenes/flipper3.urdf", str(FLIPPER)))
    return pipe


def test_cli_scene_errors_exit_2(tmp_path, capsys):
    pipe = _flipper_pipeline(tmp_path)
    assert main(["validate", str(pipe), "--set", "scene.bogus=1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"vcc: error: {pipe}: scene.bogus: unknown key (allowed: "), err
    assert all(k in err for k in ("base_link", "lower", "upper", "weld_joints", "padding")), err
    _urdf(tmp_path, "continuous", limits=False, name="cont.urdf")
    assert main(["validate", str(pipe), "--set", f"scene.file={tmp_path / 'cont.urdf'}"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"vcc: error: {tmp_path / 'cont.urdf'}: joint limits are unbounded for j1"), err
    assert "[scene] lower / upper" in err


def test_cli_wrong_number_of_limits_names_key_and_dofs(tmp_path, capsys):
    pipe = _flipper_pipeline(tmp_path)
    assert main(["validate", str(pipe), "--set", "scene.lower=[0.0]"]) == 2
    err = capsys.readouterr().err
    assert "scene.lower = [0.0]: has 1 entries; the model has 3 DOFs" in err, err
    assert "(arm_shoulder, arm_elbow, flipper_hinge)" in err


def test_cli_wrong_number_of_limits_names_the_file(tmp_path, capsys):
    pipe = _flipper_pipeline(tmp_path)
    assert main(["validate", str(pipe), "--set", "scene.lower=[0.0]"]) == 2
    err = capsys.readouterr().err
    assert f"{FLIPPER}: scene.lower = [0.0]: has 1 entries" in err, err


def test_pipeline_loads_checker():
    cfg = load_pipeline(PIPELINE, ["visibility.num_threads=1"])
    c = load_checker(cfg)
    assert isinstance(c, DrakeChecker) and c.edge_step == 0.05


@pytest.mark.parametrize(
    "scene,dof",
    [("iiwa7_shelves.urdf", 7), ("iiwa7_paper.urdf", 7), ("ur3_shelf.urdf", 5), ("arm3_shelf.urdf", 3)],
)
def test_robot_scenes_load(scene, dof):
    pytest.importorskip("pybullet_data") if scene == "iiwa7_shelves.urdf" else None
    c = DrakeChecker(ROOT / "scenes" / scene, num_threads=1)
    assert c.dimension == dof
    rng = np.random.default_rng(0)
    free = c.check_points(rng.uniform(c.lower, c.upper, size=(200, dof)))
    assert 0.1 < free.mean() < 0.95


@pytest.mark.parametrize(
    "name, checker",
    [
        ("flipper3", "drake"),
        ("ur3-5dof", "spheres"),
        ("iiwa7", "spheres"),
        ("iiwa7-paper", "spheres"),
        ("arm3", "drake"),
    ],
)
def test_robot_pipelines_validate(name, checker):
    """The paper-scale arms build their graph with `spheres`, the small ones with Drake."""
    cfg = load_pipeline(ROOT / "pipelines" / f"{name}.toml")
    assert cfg.stages["visibility"].backend == checker
    assert cfg.stages["inflator"].backend == "iris-np"
