"""The fcl checker and the URDF scene model it shares with pybullet."""

from __future__ import annotations

import json
import pickle
from pathlib import Path

import numpy as np
import pytest

from vcc_fcl.checker import FclChecker
from vcc_pipeline import ConfigError, SceneError
from vcc_pipeline.cli import main
from vcc_urdf.options import RobotSceneOptions
from vcc_urdf.urdf import load_urdf_model

ROOT = Path(__file__).resolve().parents[1]
FLIPPER = ROOT / "scenes" / "flipper3.urdf"

TREE = """<robot name="t"><link name="world"/>
<link name="a0"/><link name="a1"><collision><geometry><sphere radius="0.05"/></geometry></collision></link>
<link name="a2"/><link name="b1"/><link name="b2"/>
<joint name="jb2" type="revolute"><parent link="b1"/><child link="b2"/><axis xyz="0 0 1"/><limit lower="-1" upper="1"/></joint>
<joint name="ja1" type="revolute"><parent link="a0"/><child link="a1"/><origin xyz="0.3 0 0"/><axis xyz="0 0 1"/><limit lower="-1" upper="1"/></joint>
<joint name="jb1" type="prismatic"><parent link="a0"/><child link="b1"/><axis xyz="0 0 1"/><limit lower="-1" upper="1"/></joint>
<joint name="ja2" type="continuous"><parent link="a1"/><child link="a2"/><axis xyz="0 0 1"/></joint>
<joint name="w" type="fixed"><parent link="world"/><child link="a0"/></joint></robot>"""


def test_dof_order_is_drakes_depth_first(tmp_path):
    f = tmp_path / "tree.urdf"
    f.write_text(TREE)
    with pytest.raises(SceneError, match="unbounded"):
        load_urdf_model(f)
    m = load_urdf_model(f, RobotSceneOptions(lower=(-1, -3, -1, -1), upper=(1, 3, 1, 1)))
    assert m.dof_names == ["ja1", "ja2", "jb1", "jb2"]
    T = m.link_poses(np.array([[0.5, 0, 0.2, 0]]))
    np.testing.assert_allclose(T[0, m.link_names.index("a1"), :3, 3], [0.3, 0, 0])
    np.testing.assert_allclose(T[0, m.link_names.index("b1"), :3, 3], [0, 0, 0.2])


def test_adjacency_rule_matches_drake():
    m = load_urdf_model(FLIPPER)
    pairs = {frozenset((m.link_names[a], m.link_names[b])) for a, b in m.pairs}
    assert frozenset(("arm_link1", "arm_link2")) not in pairs  # parent / child
    assert frozenset(("arm_base", "arm_link1")) not in pairs
    assert frozenset(("table_box", "arm_base")) not in pairs  # welded together
    assert frozenset(("arm_base", "arm_link2")) in pairs
    assert len(pairs) == 9  # the unfiltered pairs of Drake's GetFilteredCollisionMatrix


def test_scene_options():
    base = FclChecker(FLIPPER, num_threads=1)
    welded = FclChecker(
        FLIPPER, RobotSceneOptions(weld_joints=("arm_elbow",), weld_positions=(0.3,)), num_threads=1
    )
    assert welded.dof_names == ["arm_shoulder", "flipper_hinge"]
    q = np.array([[0.1, 0.3, -0.2]])
    assert welded.check_points(q[:, [0, 2]])[0] == base.check_points(q)[0]
    # A small box at the centre of the arm's second link makes a free configuration collide.
    rng = np.random.default_rng(5)
    cand = rng.uniform(base.lower, base.upper, size=(50, 3))
    z = cand[base.check_points(cand)][:1]
    g = next(i for i, x in enumerate(base.model.geometries) if base.model.link_names[x.link] == "arm_link2")
    centre = base.model.geometry_poses(z)[0, g, :3, 3]
    boxed = FclChecker(FLIPPER, RobotSceneOptions(boxes=((*centre, 0.02, 0.02, 0.02),)), num_threads=1)
    assert base.check_points(z)[0] and not boxed.check_points(z)[0]
    # Padding only removes free configurations.
    q = np.random.default_rng(0).uniform(base.lower, base.upper, size=(2000, 3))
    padded = FclChecker(FLIPPER, RobotSceneOptions(padding=0.05), num_threads=1).check_points(q)
    free = base.check_points(q)
    assert not (padded & ~free).any() and (free & ~padded).sum() > 20
    with pytest.raises(ConfigError, match="scene.lower"):
        FclChecker(FLIPPER, RobotSceneOptions(lower=(0, 0)), num_threads=1)
    with pytest.raises(ConfigError, match="scene.weld_joints"):
        FclChecker(FLIPPER, RobotSceneOptions(weld_joints=("nope",)), num_threads=1)


def test_bvh_mode_and_pickle():
    iiwa = ROOT / "scenes" / "iiwa7_shelves.urdf"
    a, b = FclChecker(iiwa, num_threads=1), FclChecker(iiwa, num_threads=1, mesh="bvh")
    q = np.random.default_rng(1).uniform(a.lower, a.upper, size=(500, 7))
    # A surface-only BVH misses only shapes inside others: it never adds collisions.
    fa, fb = a.check_points(q), b.check_points(q)
    assert not (fa & ~fb).any() and (fa == fb).mean() > 0.97
    c = pickle.loads(pickle.dumps(b))
    assert c.mesh == "bvh" and (c.check_points(q) == fb).all()


def test_parallel_visibility_graph_equals_serial(monkeypatch):
    import vcc_urdf.robot_checker as rc

    monkeypatch.setattr(rc, "_PARALLEL_MIN_PAIRS", 10)
    serial = FclChecker(FLIPPER, num_threads=1)
    par = FclChecker(FLIPPER, num_threads=2)
    q = np.random.default_rng(2).uniform(serial.lower, serial.upper, size=(60, 3))
    q = q[serial.check_points(q)]
    g1, g2 = serial.visibility_graph(q), par.visibility_graph(q)
    par.close()
    assert (g1 != g2).nnz == 0 and g1.nnz > 0


def test_flipper3_end_to_end_fcl_oracle_zo(tmp_path):
    out = tmp_path / "out"
    rc = main(
        [
            "run",
            str(ROOT / "pipelines" / "flipper3.toml"),
            "--out",
            str(out),
            "--set",
            "visibility.backend=fcl",
            "--set",
            "inflator.backend=oracle-zo",
            "--set",
            "sampler.num_samples=100",
            "--set",
            "clique_cover.min_clique_size=6",
            "--set",
            "coverage.num_samples=800",
            "--set",
            "pipeline.coverage_threshold=0.5",
            "--set",
            "pipeline.max_iterations=8",
            "--set",
            "visibility.num_threads=1",
            "--set",
            "inflator.num_workers=1",
        ]
    )
    s = json.loads((out / "summary.json").read_text())
    assert rc == 0 and s["terminated_by"] == "coverage", s
    assert s["pipeline"]["visibility"]["backend"] == "fcl"
