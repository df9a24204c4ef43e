# ruff: noqa: E501  (URDF text)
"""The ``spheres`` checker is never optimistic: what it calls free is free for Drake on
the exact geometry (points, and segments checked by Drake at 0.005 rad steps)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("numba")
pytest.importorskip("pydrake")

from vcc_drake.checker import DrakeChecker  # noqa: E402
from vcc_drake.scene import DrakeSceneOptions  # noqa: E402
from vcc_spheres.checker import SphereChecker  # noqa: E402
from vcc_urdf.urdf import UrdfSceneOptions, load_urdf_model  # noqa: E402

# One xdist worker runs every test that compiles the sphere kernels (pyproject.toml, addopts).
pytestmark = pytest.mark.xdist_group("spheres")

ROOT = Path(__file__).resolve().parents[1]

# A 3-joint arm among a fixed box, cylinder and sphere (fixed links) and an extra box.
TEST_URDF = """<?xml version="1.0"?>
<robot name="written_by_the_test">
  <link name="base"><collision><geometry><box size="0.2 0.2 0.1"/></geometry></collision></link>
  <link name="upper"><collision><origin xyz="0 0 0.2"/><geometry><cylinder radius="0.04" length="0.35"/></geometry></collision></link>
  <link name="fore"><collision><origin xyz="0.15 0 0" rpy="0 0.1 0"/><geometry><box size="0.3 0.06 0.05"/></geometry></collision></link>
  <link name="hand"><collision><origin xyz="0.05 0 0"/><geometry><sphere radius="0.05"/></geometry></collision></link>
  <link name="post"><collision><origin xyz="0.35 0.25 0.3"/><geometry><cylinder radius="0.05" length="0.6"/></geometry></collision></link>
  <link name="ball"><collision><origin xyz="-0.3 0.2 0.45"/><geometry><sphere radius="0.1"/></geometry></collision></link>
  <link name="slab"><collision><origin xyz="0.1 -0.35 0.35" rpy="0.3 0.2 0.1"/><geometry><box size="0.5 0.05 0.4"/></geometry></collision></link>
  <joint name="fix_post" type="fixed"><parent link="base"/><child link="post"/></joint>
  <joint name="fix_ball" type="fixed"><parent link="base"/><child link="ball"/></joint>
  <joint name="fix_slab" type="fixed"><parent link="base"/><child link="slab"/></joint>
  <joint name="j1" type="revolute"><parent link="base"/><child link="upper"/><origin xyz="0 0 0.05"/>
    <axis xyz="0 0 1"/><limit lower="-3.1" upper="3.1"/></joint>
  <joint name="j2" type="revolute"><parent link="upper"/><child link="fore"/><origin xyz="0 0 0.4"/>
    <axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5"/></joint>
  <joint name="j3" type="revolute"><parent link="fore"/><child link="hand"/><origin xyz="0.3 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5"/></joint>
</robot>
"""
EXTRA_BOX = ((0.0, 0.45, 0.2, 0.3, 0.1, 0.4, 0.0, 0.0, 0.5),)

SCENES = ["flipper3", "ur3_shelf", "iiwa7_shelves", "iiwa7_paper", "test"]
# ur3's links pass within 5-8 mm of its base: coarser spheres leave almost no free space;
# iiwa7_paper's links 5 and 7 are 5.5 cm apart upright (0.03 leaves no free space)
PROTRUSION = {"flipper3": 0.02, "ur3_shelf": 0.005, "iiwa7_shelves": 0.03, "iiwa7_paper": 0.02, "test": 0.02}


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    # one folder for the whole session: test files asking for the same sets share them
    return tmp_path_factory.getbasetemp() / "spheres-cache"


def _pair(name, tmp_path, cache):
    if name == "test":
        file = tmp_path / "arm.urdf"
        file.write_text(TEST_URDF)
        uopt, dopt = UrdfSceneOptions(boxes=EXTRA_BOX), DrakeSceneOptions(boxes=EXTRA_BOX)
    else:
        file = ROOT / "scenes" / f"{name}.urdf"
        uopt, dopt = UrdfSceneOptions(), DrakeSceneOptions()
    spheres = SphereChecker(load_urdf_model(file, uopt), protrusion=PROTRUSION[name], cache_dir=cache)
    return spheres, DrakeChecker(file, dopt, num_threads=2)


@pytest.mark.parametrize("name", SCENES)
def test_no_configuration_spheres_calls_free_collides_for_drake(name, tmp_path, cache):
    spheres, drake = _pair(name, tmp_path, cache)
    rng = np.random.default_rng(7)
    q = rng.uniform(spheres.lower, spheres.upper, size=(3000, spheres.dimension))
    s_free, d_free = spheres.check_points(q), drake.check_points(q)
    assert s_free.sum() > 100, "too few free configurations for the test to mean anything"
    bad = np.flatnonzero(s_free & ~d_free)
    assert bad.size == 0, f"{name}: spheres calls {bad.size} Drake collisions free, e.g. {q[bad[0]]}"
    gap = spheres.clearance(q)
    np.testing.assert_array_equal(gap > 0, s_free)


@pytest.mark.parametrize("name", SCENES)
@pytest.mark.parametrize("mode", ["certified", "sampled"])
def test_no_segment_spheres_calls_free_collides_for_drake(name, mode, tmp_path, cache):
    spheres, drake = _pair(name, tmp_path, cache)
    spheres.edge_mode = mode
    rng = np.random.default_rng(11)
    q = rng.uniform(spheres.lower, spheres.upper, size=(4000, spheres.dimension))
    a = q[spheres.check_points(q)][:150]
    step = rng.normal(size=a.shape)
    b = np.clip(a + 0.6 * step / np.linalg.norm(step, axis=1, keepdims=True), spheres.lower, spheres.upper)
    free = spheres.check_segments(a, b)
    assert 5 <= free.sum() < len(free), "the segments should be mixed for the test to mean anything"
    pts, owner = [], []
    for k in np.flatnonzero(free):
        n = int(np.ceil(np.linalg.norm(b[k] - a[k]) / 0.005))
        pts.append(a[k] + np.linspace(0, 1, n + 1)[:, None] * (b[k] - a[k]))
        owner.append(np.full(n + 1, k))
    ok = drake.check_points(np.vstack(pts))
    bad = np.unique(np.concatenate(owner)[~ok])
    assert bad.size == 0, f"{name} ({mode}): {bad.size} segments free for spheres collide for Drake"
