"""A user's own fixed-base URDF runs by changing only ``[scene] file``; bad robot input is
one clear error with exit status 2 (issue 3, "Bad input")."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("pydrake")

from vcc_pipeline.cli import main  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FLIPPER = ROOT / "pipelines" / "flipper3.toml"

INERTIA = (
    '<inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" '
    'iyz="0" izz="0.01"/></inertial>'
)


def two_link_arm(j1="revolute", j1_limits=True, link2_geometry=None, extra="", child2="link2"):
    """A 2-link arm (cylinder, box, sphere) beside a box obstacle; never seen by the
    pipelines. Its base link is not attached to a world link: it is welded as root."""
    lim1 = '<limit lower="-2.5" upper="2.5" effort="1" velocity="1"/>' if j1_limits else ""
    geom2 = link2_geometry or '<box size="0.30 0.05 0.05"/>'
    return f"""<?xml version="1.0"?>
<robot name="users_arm">
  <link name="base">{INERTIA}
    <collision><origin xyz="0 0 -0.06"/><geometry><cylinder radius="0.06" length="0.08"/></geometry></collision>
  </link>
  <link name="link1">{INERTIA}
    <collision><origin xyz="0.2 0 0"/><geometry><cylinder radius="0.03" length="0.3"/></geometry>
      </collision>
  </link>
  <link name="link2">{INERTIA}
    <collision><origin xyz="0.18 0 0"/><geometry>{geom2}</geometry></collision>
    <collision><origin xyz="0.34 0 0"/><geometry><sphere radius="0.035"/></geometry></collision>
  </link>
  <link name="obstacle">{INERTIA}
    <collision><origin xyz="0.45 0.35 0"/><geometry><box size="0.2 0.2 0.3"/></geometry></collision>
  </link>
  <joint name="obstacle_weld" type="fixed"><parent link="base"/><child link="obstacle"/></joint>
  <joint name="shoulder" type="{j1}"><parent link="base"/><child link="link1"/>
    <axis xyz="0 0 1"/>{lim1}</joint>
  <joint name="elbow" type="revolute"><parent link="link1"/><child link="{child2}"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.6" upper="2.6" effort="1" velocity="1"/></joint>
  {extra}
</robot>
"""


SMALL = [
    "--set",
    "sampler.num_samples=60",
    "--set",
    "clique_cover.min_clique_size=5",
    "--set",
    "coverage.num_samples=400",
    "--set",
    "pipeline.coverage_threshold=0.4",
    "--set",
    "pipeline.max_iterations=3",
    "--set",
    "visibility.num_threads=2",
    "--set",
    "inflator.num_workers=1",
]


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


@pytest.mark.parametrize("continuous", [False, True])
def test_users_urdf_runs_by_changing_scene_file(tmp_path, continuous, capsys):
    urdf = _write(
        tmp_path / "users_arm.urdf", two_link_arm("continuous" if continuous else "revolute", not continuous)
    )
    limits = ["--set", "scene.lower=[-2.5, -2.6]", "--set", "scene.upper=[2.5, 2.6]"] if continuous else []
    out = tmp_path / "out"
    rc = main(["run", str(FLIPPER), "--set", f"scene.file={urdf}", *limits, *SMALL, "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    s = json.loads((out / "summary.json").read_text())
    assert s["dimension"] == 2 and s["num_regions"] >= 1
    assert s["terminated_by"] in ("coverage", "iteration_limit")


def _bad_inputs(tmp_path: Path) -> dict[str, tuple[list[str], str]]:
    """name -> (extra --set arguments, a phrase the error message must contain)."""
    cases: dict[str, tuple[list[str], str]] = {}
    cases["missing model file"] = ([f"scene.file={tmp_path / 'nowhere.urdf'}"], "not found")
    garbage = _write(tmp_path / "garbage.obj", "this is not a mesh\x00\x01\n")
    bad_mesh = _write(
        tmp_path / "bad_mesh.urdf", two_link_arm(link2_geometry=f'<mesh filename="{garbage.name}"/>')
    )
    cases["unreadable mesh"] = ([f"scene.file={bad_mesh}"], "bad_mesh.urdf")
    stl = _write(tmp_path / "broken.stl", "solid nothing\nendsolid\n")
    bad_stl = _write(tmp_path / "bad_stl.urdf", two_link_arm(link2_geometry=f'<mesh filename="{stl.name}"/>'))
    cases["unconvertible stl"] = (
        [f"scene.file={bad_stl}", f"scene.mesh_cache={tmp_path / 'cache'}"],
        "broken.stl",
    )
    missing_mesh = _write(
        tmp_path / "missing_mesh.urdf", two_link_arm(link2_geometry='<mesh filename="gone.obj"/>')
    )
    cases["missing mesh"] = ([f"scene.file={missing_mesh}"], "gone.obj")
    fixed = two_link_arm().replace('type="revolute"', 'type="fixed"')
    cases["no movable joint"] = ([f"scene.file={_write(tmp_path / 'fixed.urdf', fixed)}"], "no movable joint")
    cont = _write(tmp_path / "cont.urdf", two_link_arm("continuous", j1_limits=False))
    cases["unbounded joint limits"] = ([f"scene.file={cont}"], "unbounded")
    nolink = _write(tmp_path / "nolink.urdf", two_link_arm(child2="link_that_is_not_there"))
    cases["joint to a link that does not exist"] = ([f"scene.file={nolink}"], "link_that_is_not_there")
    ok = _write(tmp_path / "ok.urdf", two_link_arm())
    cases["base_link that does not exist"] = ([f"scene.file={ok}", "scene.base_link=nope"], "nope")
    cases["weld a joint that does not exist"] = ([f"scene.file={ok}", 'scene.weld_joints=["nope"]'], "nope")
    cases["robot model that does not exist"] = ([f"scene.file={ok}", 'scene.robot_models=["nope"]'], "nope")
    cases["wrong number of limits"] = ([f"scene.file={ok}", "scene.lower=[0.0]"], "scene.lower")
    return cases


# case -> what the message must contain besides its phrase: the file at fault ({tmp}: the
# test's folder), the key, the allowed values where there is a closed set.
NEEDLES = {
    "missing model file": [f"{FLIPPER}: scene.file = '{{tmp}}/nowhere.urdf': scene file not found"],
    "unreadable mesh": ["{tmp}/bad_mesh.urdf: ", "{tmp}/garbage.obj"],
    "unconvertible stl": ["{tmp}/broken.stl: "],
    "missing mesh": [
        "{tmp}/missing_mesh.urdf: link 'link2': mesh file not found: gone.obj (looked at {tmp}/gone.obj)"
    ],
    "no movable joint": ["{tmp}/fixed.urdf: the model has no movable joint"],
    "unbounded joint limits": [
        "{tmp}/cont.urdf: joint limits are unbounded for shoulder",
        "[scene] lower / upper",
    ],
    "joint to a link that does not exist": ["{tmp}/nolink.urdf: ", "'link_that_is_not_there'", "'elbow'"],
    "base_link that does not exist": ["scene.base_link = 'nope'", "(allowed: base, link1, link2, obstacle)"],
    "weld a joint that does not exist": ["scene.weld_joints = 'nope'", "(allowed: shoulder, elbow)"],
    "robot model that does not exist": ["scene.robot_models = 'nope'", "(allowed: users_arm)"],
    "wrong number of limits": ["scene.lower = [0.0]: has 1 entries; the model has 2 DOFs (shoulder, elbow)"],
}


def _bad_robot_error(tmp_path, case, capsys) -> str:
    sets, phrase = _bad_inputs(tmp_path)[case]
    args = [a for s in sets for a in ("--set", s)]
    assert main(["validate", str(FLIPPER), *args]) == 2
    err = capsys.readouterr().err
    assert phrase in err, err
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) <= 3, err  # one message, not a dump
    return err


@pytest.mark.parametrize("case", list(NEEDLES))
def test_bad_robot_input_is_one_clear_error_exit_2(tmp_path, case, capsys):
    err = _bad_robot_error(tmp_path, case, capsys)
    for needle in NEEDLES[case]:
        assert needle.format(tmp=tmp_path) in err, err


@pytest.mark.parametrize("case", list(NEEDLES))
def test_bad_robot_input_names_the_file(tmp_path, case, capsys):
    err = _bad_robot_error(tmp_path, case, capsys)
    assert str(FLIPPER) in err or str(tmp_path) in err, err


def test_bad_input_stops_vcc_run_before_any_work(tmp_path, capsys):
    cont = _write(tmp_path / "cont.urdf", two_link_arm("continuous", j1_limits=False))
    out = tmp_path / "out"
    assert main(["run", str(FLIPPER), "--set", f"scene.file={cont}", *SMALL, "--out", str(out)]) == 2
    assert f"{cont}: joint limits are unbounded for shoulder" in capsys.readouterr().err
    assert not (out / "summary.json").exists()
