"""The ``robot`` scene backend and what every robot checker shares through it: one
``[scene]`` schema, package resolution, welds and mimic joints, the user's file in every
message (issues 14 and 15)."""

from __future__ import annotations

import logging
import pickle
from pathlib import Path

import numpy as np
import pytest

from vcc_fcl.checker import FclChecker
from vcc_pipeline import ConfigError, SceneError
from vcc_pipeline.capabilities import RobotScene
from vcc_pipeline.cli import main
from vcc_pipeline.config import load_pipeline
from vcc_pybullet.checker import PyBulletChecker
from vcc_urdf.options import RobotSceneOptions
from vcc_urdf.packages import find_package
from vcc_urdf.scene import RobotSceneData, load_robot_scene

from .conftest import write

ROOT = Path(__file__).resolve().parents[1]
FLIPPER = ROOT / "pipelines" / "flipper3.toml"

INERTIA = (
    '<inertial><mass value="0.1"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" '
    'iyz="0" izz="0.001"/></inertial>'
)


def gripper(mesh: str = '<box size="0.04 0.04 0.3"/>', extra: str = "") -> str:
    """A Panda-like arm: one revolute joint, a hand, two prismatic fingers of which the
    second mimics the first (``<mimic joint="finger_joint1"/>``)."""
    return f"""<?xml version="1.0"?>
<robot name="gripper_arm">
  <link name="base">{INERTIA}<collision><geometry><box size="0.1 0.1 0.05"/></geometry></collision></link>
  <link name="arm">{INERTIA}<collision><origin xyz="0 0 0.2"/><geometry>{mesh}</geometry></collision></link>
  <link name="hand">{INERTIA}<collision><geometry><box size="0.05 0.2 0.04"/></geometry></collision></link>
  <link name="left_finger">{INERTIA}<collision><origin xyz="0 0.01 0.03"/>
    <geometry><box size="0.02 0.01 0.05"/></geometry></collision></link>
  <link name="right_finger">{INERTIA}<collision><origin xyz="0 -0.01 0.03"/>
    <geometry><box size="0.02 0.01 0.05"/></geometry></collision></link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="arm"/>
    <origin xyz="0 0 0.05"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="1"/>
    <safety_controller k_velocity="1" soft_lower_limit="-2" soft_upper_limit="2"/></joint>
  <joint name="wrist" type="fixed"><parent link="arm"/><child link="hand"/><origin xyz="0 0 0.4"/></joint>
  <joint name="finger_joint1" type="prismatic"><parent link="hand"/><child link="left_finger"/>
    <origin xyz="0 0 0.03"/><axis xyz="0 1 0"/><limit lower="0" upper="0.04" effort="1" velocity="1"/>
    <safety_controller k_velocity="1"/></joint>
  <joint name="finger_joint2" type="prismatic"><parent link="hand"/><child link="right_finger"/>
    <origin xyz="0 0 0.03"/><axis xyz="0 -1 0"/><limit lower="0" upper="0.04" effort="1" velocity="1"/>
    <mimic joint="finger_joint1"/></joint>
  {extra}
</robot>
"""


def small_pipeline(tmp_path: Path, urdf: Path, backend: str, scene: str = "") -> Path:
    text = FLIPPER.read_text().replace('file = "../scenes/flipper3.urdf"', f'file = "{urdf}"\n{scene}')
    text = text.replace('backend = "drake"', f'backend = "{backend}"')
    if backend != "drake":
        text = text.replace('backend = "iris-np"       # or "iris-zo" / "iris-np2"', 'backend = "oracle-zo"')
    return write(tmp_path / f"{backend}.toml", text)


def _checkers(scene):
    drake = pytest.importorskip("vcc_drake.checker")
    return {
        "drake": drake.DrakeChecker(scene, num_threads=1),
        "fcl": FclChecker(scene, num_threads=1),
        "pybullet": PyBulletChecker(scene, num_threads=1),
    }


# -- the one schema ---------------------------------------------------------------------
@pytest.mark.parametrize("backend", ["drake", "fcl", "pybullet"])
def test_scene_keys_are_the_robot_backends_for_every_checker(tmp_path, backend, capsys):
    urdf = write(tmp_path / "g.urdf", gripper())
    pipe = small_pipeline(tmp_path, urdf, backend, 'weld_joints = ["finger_joint1"]')
    cfg = load_pipeline(pipe)
    assert cfg.scene.backend == "robot" and isinstance(cfg.scene_options, RobotSceneOptions)
    assert main(["validate", str(pipe), "--set", "scene.bogus=1"]) == 2
    err = capsys.readouterr().err
    assert "scene.bogus" in err and "package_paths" in err and "weld_joints" in err


def test_scene_object_is_picklable_and_a_robot_scene(tmp_path):
    urdf = write(tmp_path / "g.urdf", gripper())
    scene = load_robot_scene(urdf, RobotSceneOptions(weld_joints=("finger_joint1",), weld_positions=(0.03,)))
    assert isinstance(scene, RobotScene)
    assert scene.dof_names == ("shoulder",) and scene.lower == (-2.0,) and scene.upper == (2.0,)
    assert scene.welds == {"finger_joint1": 0.03, "finger_joint2": 0.03}
    assert pickle.loads(pickle.dumps(scene)) == scene


def test_model_free_checks_name_the_key():
    with pytest.raises(ConfigError, match=r"scene.boxes\[1\].*positive sizes"):
        RobotSceneOptions(boxes=((0, 0, 0, 1, 1, 1), (0, 0, 0, 1, 0, 1)))
    with pytest.raises(ConfigError, match="scene.weld_positions.*2 entries for 1 weld_joints"):
        RobotSceneOptions(weld_joints=("a",), weld_positions=(0.0, 1.0))


# -- welds and mimic joints -------------------------------------------------------------
def test_welding_both_fingers_ten_times_in_a_row_with_drake(tmp_path):
    """Regression: the Drake loader called .name() on a removed joint (freed memory:
    random UnicodeDecodeError)."""
    drake = pytest.importorskip("vcc_drake.checker")
    urdf = write(tmp_path / "g.urdf", gripper())
    opts = RobotSceneOptions(weld_joints=("finger_joint1", "finger_joint2"))
    for _ in range(10):
        c = drake.DrakeChecker(load_robot_scene(urdf, opts), num_threads=1)
        assert c.dof_names == ["shoulder"]
        _, plant = c.drake_plant()
        joints = [plant.get_joint(j) for j in plant.GetJointIndices()]
        to_fingers = {
            j.child_body().name(): j.type_name() for j in joints if j.parent_body().name() == "hand"
        }
        assert to_fingers == {"left_finger": "weld", "right_finger": "weld"}


def test_welding_the_leader_welds_its_mimic_follower_for_every_checker(tmp_path):
    urdf = write(tmp_path / "g.urdf", gripper())
    scene = load_robot_scene(urdf, RobotSceneOptions(weld_joints=("finger_joint1",), weld_positions=(0.04,)))
    checkers = _checkers(scene)
    q = np.linspace(-2, 2, 401)[:, None]
    answers = {name: c.check_points(q) for name, c in checkers.items()}
    assert all(c.dof_names == ["shoulder"] for c in checkers.values())
    assert (answers["drake"] == answers["fcl"]).all() and (answers["drake"] == answers["pybullet"]).all()
    m = checkers["fcl"].model
    T = m.link_poses(np.zeros((1, 1)))[0]
    y = {n: T[m.link_names.index(n), 1, 3] for n in ("left_finger", "right_finger")}
    assert y == pytest.approx({"left_finger": 0.04, "right_finger": -0.04})  # axis 0 -1 0


def test_mimic_errors_name_both_joints(tmp_path):
    urdf = write(tmp_path / "g.urdf", gripper())
    with pytest.raises(ConfigError, match="finger_joint2.*mimics joint 'finger_joint1'.*is movable"):
        load_robot_scene(urdf)
    with pytest.raises(ConfigError, match="finger_joint2.*mimics joint 'finger_joint1'.*without its leader"):
        load_robot_scene(urdf, RobotSceneOptions(weld_joints=("finger_joint2",)))
    with pytest.raises(ConfigError, match="scene.weld_positions.*finger_joint2.*must be at 0.01"):
        load_robot_scene(
            urdf,
            RobotSceneOptions(weld_joints=("finger_joint1", "finger_joint2"), weld_positions=(0.01, 0.03)),
        )


def test_mimic_error_is_one_message_from_the_cli(tmp_path, capsys):
    urdf = write(tmp_path / "g.urdf", gripper())
    for backend in ("drake", "fcl"):
        assert main(["validate", str(small_pipeline(tmp_path, urdf, backend))]) == 2
        err = capsys.readouterr().err
        assert "finger_joint2" in err and "finger_joint1" in err and "Traceback" not in err
        assert "RemoveJoint" not in err


# -- packages ---------------------------------------------------------------------------
def _package(root: Path, name: str = "my_robot") -> Path:
    trimesh = pytest.importorskip("trimesh")
    pkg = root / name
    (pkg / "meshes").mkdir(parents=True)
    (pkg / "package.xml").write_text(f"<package format='3'><name>{name}</name></package>")
    trimesh.creation.box(extents=(0.04, 0.04, 0.3)).export(pkg / "meshes" / "arm.stl")
    return pkg


def _mesh_urdf(folder: Path, name: str = "my_robot") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    return write(folder / "g.urdf", gripper(f'<mesh filename="package://{name}/meshes/arm.stl"/>'))


WELD = RobotSceneOptions(weld_joints=("finger_joint1",))


def test_package_xml_above_the_file_for_every_checker(tmp_path):
    """Regression: drake called PackageMap.PopulateUpstreamToDrive (absent from the
    installed Drake) inside a try/except, so the documented rule never ran."""
    pkg = _package(tmp_path / "src")
    box = ((0.3, 0.0, 0.25, 0.1, 0.1, 0.1),)  # in the way of the arm's mesh
    scene = load_robot_scene(
        _mesh_urdf(pkg / "urdf"), RobotSceneOptions(weld_joints=("finger_joint1",), boxes=box)
    )
    assert scene.packages == {"my_robot": pkg.resolve()}
    q = np.linspace(-2, 2, 101)[:, None]
    answers = [c.check_points(q) for c in _checkers(scene).values()]
    assert all((a == answers[0]).all() for a in answers) and not answers[0].all()


def test_package_paths_key_and_ros_package_path(tmp_path, monkeypatch):
    pkg = _package(tmp_path / "elsewhere" / "ws")
    urdf = _mesh_urdf(tmp_path / "user")
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    scene = load_robot_scene(
        urdf,
        RobotSceneOptions(weld_joints=("finger_joint1",), package_paths=(tmp_path / "elsewhere" / "ws",)),
    )
    assert scene.packages["my_robot"] == pkg.resolve()
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "elsewhere"))
    assert load_robot_scene(urdf, WELD).packages["my_robot"] == pkg.resolve()


def test_unknown_package_is_one_error_naming_file_link_and_places(tmp_path, monkeypatch):
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "ros"))
    urdf = _mesh_urdf(tmp_path / "user", name="no_such_pkg")
    with pytest.raises(SceneError) as err:
        load_robot_scene(urdf, WELD)
    text = str(err.value)
    for part in (
        str(urdf),
        "link 'arm'",
        "'no_such_pkg'",
        "package_paths",
        "package.xml",
        "ROS_PACKAGE_PATH",
        str(tmp_path / "ros"),
        "installed Python packages",
    ):
        assert part in text


def test_installed_python_share_folder_is_found(tmp_path):
    """``example-robot-data`` installs ``site-packages/cmeel.prefix/share/example-robot-data``."""
    folder, _ = find_package("example-robot-data", tmp_path / "x.urdf")
    if folder is None:
        pytest.skip("example-robot-data is not installed (the `robots` extra)")
    assert folder.name == "example-robot-data" and (folder / "robots").is_dir()
    assert folder.parent.name == "share"


# -- the user's file in every message ---------------------------------------------------
@pytest.mark.parametrize("backend", ["drake", "fcl", "pybullet"])
def test_missing_mesh_message_is_the_same_for_every_checker(tmp_path, backend, capsys):
    urdf = write(tmp_path / "g.urdf", gripper('<mesh filename="meshes/nothere.stl"/>'))
    pipe = small_pipeline(tmp_path, urdf, backend, 'weld_joints = ["finger_joint1"]')
    assert main(["run", str(pipe), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert (
        f"{urdf}: link 'arm': mesh file not found: meshes/nothere.stl (looked at "
        f"{tmp_path.resolve() / 'meshes' / 'nothere.stl'})"
    ) in err


def test_drake_parser_warnings_name_the_users_file_and_lines(tmp_path, caplog):
    drake = pytest.importorskip("vcc_drake.checker")
    urdf = write(tmp_path / "g.urdf", gripper())
    lines = [i + 1 for i, t in enumerate(urdf.read_text().splitlines()) if "safety_controller" in t]
    with caplog.at_level(logging.WARNING):
        drake.DrakeChecker(load_robot_scene(urdf, WELD), num_threads=1)
    text = caplog.text
    assert "<literal-string>" not in text
    ours = [r.getMessage() for r in caplog.records if "safety_controller" in r.getMessage()]
    assert len(ours) == 1 and ours[0].startswith(f"{urdf}: Drake's parser: 2 warnings")
    assert f"lines {lines[0]}, {lines[1]}" in ours[0]


def test_checkers_build_from_a_third_party_robot_scene(tmp_path):
    """Any object with ``file`` and ``options`` (the RobotScene capability) will do."""

    class Mine:
        def __init__(self, file, options):
            self.file, self.options = file, options

    urdf = write(tmp_path / "g.urdf", gripper())
    c = FclChecker(Mine(urdf, WELD), num_threads=1)
    assert isinstance(c.scene, RobotSceneData) and c.dof_names == ["shoulder"]


SDF = """<?xml version="1.0"?>
<sdf version="1.7"><model name="sdf_arm">
  <link name="base"><collision name="c"><geometry><box><size>0.1 0.1 0.05</size></box></geometry>
    </collision></link>
  <link name="arm"><pose>0 0 0.25 0 0 0</pose>
    <collision name="c"><geometry><box><size>0.04 0.04 0.3</size></box></geometry></collision></link>
  <link name="tip"><pose>0 0 0.45 0 0 0</pose>
    <collision name="c"><geometry><box><size>0.04 0.04 0.1</size></box></geometry></collision></link>
  <joint name="shoulder" type="revolute"><parent>base</parent><child>arm</child>
    <axis><xyz>0 1 0</xyz><limit><lower>-2</lower><upper>2</upper></limit></axis></joint>
  <joint name="elbow" type="revolute"><parent>arm</parent><child>tip</child>
    <axis><xyz>0 1 0</xyz><limit><lower>-1</lower><upper>1</upper></limit></axis></joint>
</model></sdf>
"""


def test_sdf_welds_follow_the_same_rules_with_drake(tmp_path):
    drake = pytest.importorskip("vcc_drake.checker")
    sdf = write(tmp_path / "arm.sdf", SDF)
    scene = load_robot_scene(sdf, RobotSceneOptions(weld_joints=("elbow",), weld_positions=(5.0,)))
    assert scene.kind == "sdf" and scene.dof_names == ()
    c = drake.DrakeChecker(scene, num_threads=1)
    assert c.dof_names == ["shoulder"]
    with pytest.raises(ConfigError, match="scene.weld_joints = 'nope'.*shoulder"):
        drake.DrakeChecker(load_robot_scene(sdf, RobotSceneOptions(weld_joints=("nope",))), num_threads=1)
    with pytest.raises(SceneError, match="pybullet and fcl backends read URDF"):
        FclChecker(scene, num_threads=1)


def test_scene_file_as_a_package_uri(tmp_path):
    """``[scene] file = "package://NAME/..."`` is resolved by the robot scene backend's
    package rules; an unknown package or file is one error naming the key."""
    from vcc_pipeline.config import load_pipeline

    pkg = tmp_path / "pkgs" / "my_robot"
    (pkg / "urdf").mkdir(parents=True)
    (pkg / "package.xml").write_text("<package><name>my_robot</name></package>")
    (pkg / "urdf" / "arm.urdf").write_text((ROOT / "scenes" / "arm3_shelf.urdf").read_text())
    pipe = tmp_path / "p.toml"
    pipe.write_text(
        (ROOT / "pipelines" / "arm3.toml")
        .read_text()
        .replace(
            'file = "../scenes/arm3_shelf.urdf"',
            f'file = "package://my_robot/urdf/arm.urdf"\npackage_paths = ["{tmp_path / "pkgs"}"]',
        )
    )
    config = load_pipeline(pipe)
    assert config.scene_file == pkg / "urdf" / "arm.urdf" and config.scene.backend == "robot"
    with pytest.raises(ConfigError) as err:
        load_pipeline(pipe, ["scene.file=package://not_there/urdf/arm.urdf"])
    text = str(err.value)
    assert "scene.file" in text and "'not_there' not found" in text and "package_paths" in text
    with pytest.raises(ConfigError) as err:
        load_pipeline(pipe, ["scene.file=package://my_robot/urdf/missing.urdf"])
    assert "scene.file" in str(err.value) and "not a file" in str(err.value)
