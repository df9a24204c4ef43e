"""scenes/iiwa7_paper.urdf, the paper's own 7-DOF scene: its link frames are those of
the authors' SDF models (computed here from the SDF's numbers, not from our URDF), its
limits are theirs, Drake classifies known configurations right, and the pipelines load
it with the drake and spheres checkers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pydrake")

from vcc_drake.checker import DrakeChecker  # noqa: E402
from vcc_pipeline.cli import main  # noqa: E402
from vcc_urdf.urdf import load_urdf_model  # noqa: E402

# One xdist worker runs every test that compiles the sphere kernels (pyproject.toml, addopts).
pytestmark = pytest.mark.xdist_group("spheres")

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "scenes" / "iiwa7_paper.urdf"
PIPELINE = ROOT / "pipelines" / "iiwa7-paper.toml"

# iiwa7_with_box_collision.sdf: each link's pose in the model frame at q = 0 (xyz, rpy as
# written there) and each joint's axis in the model frame; the joint sits at its child's origin.
SDF_LINKS = [
    ((0, 0, 0), (0, 0, 0)),
    ((0, 0, 0.1575), (0, 0, 0)),
    ((0, 0, 0.3405), (1.5708, 0, -3.14159)),
    ((0, 0, 0.5245), (0, 0, 0)),
    ((0, 0, 0.74), (1.5708, 0, 0)),
    ((0, 0, 0.924), (0, 0, -3.14159)),
    ((0, 0, 1.1395), (1.5708, 0, -3.14159)),
    ((0, 0, 1.22), (0, 0, 0)),
]
SDF_AXES = [(0, 0, 1), (0, 1, 0), (0, 0, 1), (0, -1, 0), (0, 0, 1), (0, 1, 0), (0, 0, 1)]
SDF_LIMITS = [2.96706, 2.0944, 2.96706, 2.0944, 2.96706, 2.0944, 3.05433]
# The directives: the gripper's body at iiwa_link_7 * (0 0 0.114, rpy 90 0 0 deg); in the
# gripper's SDF the body sits at (0, -0.049133, 0) and the fingers at (-+0.06, 0.028, 0).
WSG_ATTACH = ((0, 0, 0.114), (np.pi / 2, 0, 0))
FINGERS = {
    "wsg_left_finger": ((-0.06, 0.077133, 0), (0, 3.141592, 0)),
    "wsg_right_finger": ((0.06, 0.077133, 0), (0, 0, 0)),
}


def _pose(xyz, rpy) -> np.ndarray:
    r, p, y = rpy
    cx, sx, cy, sy, cz, sz = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    T = np.eye(4)
    T[:3, :3] = (
        np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
        @ np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
        @ np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    )
    T[:3, 3] = xyz
    return T


def _turn(axis, point, angle) -> np.ndarray:
    """The rigid motion turning by ``angle`` about the line through ``point`` along ``axis``."""
    k = np.asarray(axis, float)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    R = np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, point - R @ point
    return T


def sdf_link_poses(q) -> dict[str, np.ndarray]:
    """World poses of the SDF's links at ``q``: the product of exponentials of its joints
    (model-frame axes through the joints' points at q = 0) times the links' poses at 0."""
    home = [_pose(*link) for link in SDF_LINKS]
    out = {"iiwa_link_0": home[0]}
    motion = np.eye(4)
    for i in range(1, 8):
        motion = motion @ _turn(SDF_AXES[i - 1], home[i][:3, 3], q[i - 1])
        out[f"iiwa_link_{i}"] = motion @ home[i]
    out["wsg_body"] = out["iiwa_link_7"] @ _pose(*WSG_ATTACH)
    for name, pose in FINGERS.items():
        out[name] = out["wsg_body"] @ _pose(*pose)
    return out


@pytest.fixture(scope="module")
def drake():
    return DrakeChecker(SCENE, num_threads=1)


def test_link_frames_are_the_sdf_models_at_random_configurations(drake):
    _, plant = drake.drake_plant()
    context = plant.CreateDefaultContext()
    rng = np.random.default_rng(0)
    for q in rng.uniform(drake.lower, drake.upper, size=(20, 7)):
        plant.SetPositions(context, q)
        for name, want in sdf_link_poses(q).items():
            got = plant.EvalBodyPoseInWorld(context, plant.GetBodyByName(name)).GetAsMatrix4()
            np.testing.assert_allclose(got, want, atol=1e-9, err_msg=f"{name} at {q}")


def test_limits_and_dofs_are_the_sdf_models(drake):
    np.testing.assert_array_equal(drake.upper, SDF_LIMITS)
    np.testing.assert_array_equal(drake.lower, -np.array(SDF_LIMITS))
    assert drake.dimension == 7


@pytest.mark.parametrize(
    "q, free",
    [
        ((0, 0, 0, 0, 0, 0, 0), True),  # upright: 5 cm from everything
        ((1.57, -1.0, 0, 0, 0, 0, 0), True),  # leaning back towards the shelves, clear
        ((0.6, -1.2, 0, 0, 0, 0, 0), False),  # links 3 and 4 4 cm deep in shelves2
        ((0, 2.0, 0, 0, 0, 0, 0), False),  # wrist and gripper 6-11 cm into the ground
    ],
)
def test_drake_classifies_known_configurations(drake, q, free):
    assert bool(drake.check_points(np.array([q], float))[0]) is free


def test_collision_filter_is_drakes_for_the_source_model():
    """Welded bodies (the gripper and iiwa_link_7; the world, shelves and ground) and a
    joint's two links are not checked; the gripper against iiwa_link_6 and the arm
    against the shelves are."""
    model = load_urdf_model(SCENE)
    names = model.link_names
    pairs = {frozenset((names[a], names[b])) for a, b in model.pairs}
    for a, b in [("wsg_body", "iiwa_link_6"), ("wsg_body", "iiwa_link_5"), ("iiwa_link_3", "shelves2")]:
        assert frozenset((a, b)) in pairs, (a, b)
    for a, b in [
        ("wsg_body", "iiwa_link_7"),
        ("wsg_left_finger", "wsg_body"),
        ("iiwa_link_6", "iiwa_link_7"),
    ]:
        assert frozenset((a, b)) not in pairs, (a, b)
    assert (
        frozenset(("iiwa_link_0", "ground")) not in pairs and frozenset(("shelves1", "ground")) not in pairs
    )


@pytest.mark.parametrize("backend", ["drake", "spheres"])
def test_pipeline_validates_with_both_checkers(backend, capsys):
    if backend == "spheres":
        pytest.importorskip("numba")
    assert main(["validate", str(PIPELINE), "--set", f"visibility.backend={backend}"]) == 0
    out = capsys.readouterr().out
    assert "valid (iiwa7-paper: 7-D scene" in out and f"visibility={backend}" in out
