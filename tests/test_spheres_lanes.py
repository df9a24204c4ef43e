# ruff: noqa: E501  (URDF text)
"""Point checks with configurations in SIMD lanes (vcc_spheres.lanes): the same answer as
the scalar kernel on every scene, near contacts included; its sine and cosine; its
collision certificates (upper tables, probe spheres against the upper field and against
exact obstacles) fire, and only on collisions."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("numba")
sys.path.insert(0, str(Path(__file__).resolve().parent))
from numba import njit  # noqa: E402
from test_spheres_soundness import _pair  # noqa: E402

from vcc_spheres import kernels, lanes  # noqa: E402

# One xdist worker runs every test that compiles the sphere kernels (pyproject.toml, addopts).
pytestmark = pytest.mark.xdist_group("spheres")

SCENES = ["test", "flipper3", "ur3_shelf", "iiwa7_shelves", "iiwa7_paper"]


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.getbasetemp() / "spheres-cache"  # test_spheres_soundness's


def _checker(name, tmp_path, cache):
    return _pair(name, tmp_path, cache)[0]


@njit
def _sincos_all(x):
    s, c = np.empty_like(x), np.empty_like(x)
    for i in range(x.shape[0]):
        s[i], c[i] = lanes._sincos(x[i])
    return s, c


def test_sincos_matches_numpy():
    x = np.concatenate(
        [
            np.random.default_rng(0).uniform(-4 * np.pi, 4 * np.pi, 200_000),
            np.arange(-16, 17) * np.pi / 4,  # quadrant edges
            [0.0, -0.0, 1e-300, np.nextafter(np.pi / 4, 0), np.nextafter(np.pi / 4, 1)],
        ]
    )
    s, c = _sincos_all(x)
    assert np.max(np.abs(s - np.sin(x))) <= 4e-16
    assert np.max(np.abs(c - np.cos(x))) <= 4e-16


def _near_contact(checker, rng, n: int) -> np.ndarray:
    """Configurations about 1e-6 of a joint step from a contact: bisection between
    random free and colliding configurations."""
    q = rng.uniform(checker.lower, checker.upper, size=(4 * n, checker.dimension))
    free = kernels.gaps(q, checker.scene, 1e-9, False) > 0
    a, b = q[free][:n], q[~free][:n]
    m = min(len(a), len(b))
    a, b = a[:m], b[:m]
    for _ in range(20):
        mid = 0.5 * (a + b)
        ok = kernels.gaps(mid, checker.scene, 1e-9, False) > 0
        a, b = np.where(ok[:, None], mid, a), np.where(ok[:, None], b, mid)
    return np.vstack([a, b])


def _assert_lanes_match_scalar(checker, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """20,000 random configurations and 2,000 near a contact, mixed free and colliding:
    the lanes kernel gives the scalar kernel's answers. Returns them and those answers."""
    rng = np.random.default_rng(seed)
    q = np.vstack(
        [
            rng.uniform(checker.lower, checker.upper, size=(20_000, checker.dimension)),
            _near_contact(checker, rng, 2000),
        ]
    )
    scalar = kernels.gaps(q, checker.scene, 1e-9, False) > 0
    assert 0.05 < scalar.mean() < 0.95
    np.testing.assert_array_equal(lanes.points_free(q, checker.scene, checker._check_groups), scalar)
    return q, scalar


@pytest.mark.parametrize("name", SCENES)
def test_lanes_give_the_scalar_kernels_answer(name, tmp_path, cache):
    """Random configurations, configurations near a contact and every block size."""
    checker = _checker(name, tmp_path, cache)
    q, scalar = _assert_lanes_match_scalar(checker, 21)
    for n in (1, lanes.LANES - 1, lanes.LANES + 1):  # a partly filled last block
        np.testing.assert_array_equal(
            lanes.points_free(np.ascontiguousarray(q[-n:]), checker.scene, checker._check_groups), scalar[-n:]
        )
    np.testing.assert_array_equal(checker.check_points(q[:500]), scalar[:500])


@njit
def _certified(Q, scene, groups):
    """Per configuration: whether the upper tables, the probe spheres against the upper
    field (column 0) or, during the listing, against exact obstacles (column 1) show it
    colliding."""
    N, n, L, nl, nc = Q.shape[0], Q.shape[1], scene[0].shape[0], lanes.LANES, scene[21].shape[0]
    out = np.zeros((N, 2), dtype=np.bool_)
    X, cs, sn = np.empty((n, nl)), np.empty((n, nl)), np.empty((n, nl))
    R, t, C, clr = np.empty((L, 3, 3, nl)), np.empty((L, 3, nl)), np.empty((L, 3, nl)), np.empty((L, nl))
    dead, work, cell = np.empty(nl, dtype=np.bool_), np.empty(nl), np.empty((L, nl))
    todo, count, sel = (
        np.empty((nl, nc), dtype=np.int64),
        np.empty(nl, dtype=np.int64),
        np.empty(nl, dtype=np.int64),
    )
    for i0 in range(0, N, nl):
        lanes._load(Q, i0, X)
        lanes._certain(X, scene, dead)
        lanes._trig(X, cs, sn)
        lanes._fk_lanes(X, scene, R, t, cs, sn)
        lanes._centres(scene, R, t, C, clr, cell)
        lanes._probes(scene, groups, R, t, dead, work)
        for lane in range(min(nl, N - i0)):
            out[i0 + lane, 0] = dead[lane]
        lanes._listed(X, scene, groups, R, t, C, clr, cell, dead, todo, count, sel, work)
        for lane in range(min(nl, N - i0)):
            out[i0 + lane, 1] = dead[lane] and not out[i0 + lane, 0]
    return out


@pytest.mark.parametrize("name", ["ur3_shelf", "iiwa7_shelves"])
def test_collision_certificates_fire_only_on_collisions(name, tmp_path, cache):
    """A configuration certified colliding collides for the scalar kernel, and the
    certificates decide a real share of the collisions (else they would only cost)."""
    checker = _checker(name, tmp_path, cache)
    q = np.random.default_rng(22).uniform(checker.lower, checker.upper, size=(20_000, checker.dimension))
    scalar = kernels.gaps(q, checker.scene, 1e-9, False) > 0
    early, listing = _certified(q, checker.scene, checker._check_groups).T
    assert not np.any((early | listing) & scalar)
    assert early.sum() >= 0.2 * (~scalar).sum()
    assert listing.sum() >= 0.1 * (~scalar & ~early).sum()


# A slider (prismatic, along x) carrying a 2-joint arm among a post and a wall: none of
# the shipped scenes has a prismatic joint.
SLIDER_URDF = """<?xml version="1.0"?>
<robot name="slider_arm">
  <link name="base"><collision><geometry><box size="0.8 0.2 0.05"/></geometry></collision></link>
  <link name="carriage"><collision><origin xyz="0 0 0.06"/><geometry><box size="0.1 0.1 0.07"/></geometry></collision></link>
  <link name="upper"><collision><origin xyz="0 0 0.2"/><geometry><cylinder radius="0.03" length="0.3"/></geometry></collision></link>
  <link name="fore"><collision><origin xyz="0.12 0 0"/><geometry><box size="0.24 0.04 0.04"/></geometry></collision></link>
  <link name="post"><collision><origin xyz="0.15 0.1 0.35"/><geometry><box size="0.1 0.1 0.7"/></geometry></collision></link>
  <link name="wall"><collision><origin xyz="-0.1 -0.15 0.35"/><geometry><box size="0.6 0.04 0.6"/></geometry></collision></link>
  <joint name="fix_post" type="fixed"><parent link="base"/><child link="post"/></joint>
  <joint name="fix_wall" type="fixed"><parent link="base"/><child link="wall"/></joint>
  <joint name="slide" type="prismatic"><parent link="base"/><child link="carriage"/><origin xyz="0 0 0.03"/>
    <axis xyz="1 0 0"/><limit lower="-0.3" upper="0.3"/></joint>
  <joint name="j1" type="revolute"><parent link="carriage"/><child link="upper"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/><limit lower="-3.1" upper="3.1"/></joint>
  <joint name="j2" type="revolute"><parent link="upper"/><child link="fore"/><origin xyz="0 0 0.35"/>
    <axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5"/></joint>
</robot>
"""


def test_lanes_give_the_scalar_kernels_answer_with_a_prismatic_joint(tmp_path, cache):
    from vcc_spheres.checker import SphereChecker
    from vcc_urdf.urdf import UrdfSceneOptions, load_urdf_model

    file = tmp_path / "slider.urdf"
    file.write_text(SLIDER_URDF)
    checker = SphereChecker(load_urdf_model(file, UrdfSceneOptions()), protrusion=0.01, cache_dir=cache)
    assert 2 in checker.scene[2]  # the slider is a prismatic unit
    _assert_lanes_match_scalar(checker, 23)


def test_lanes_give_the_scalar_kernels_answer_with_more_obstacles_than_a_mask_word(tmp_path, cache):
    """44 obstacles (the base, three fixed links, a ring of 40 small boxes in reach): the near
    masks take two int32 words per cell, and the answers stay the scalar kernel's."""
    from test_spheres_soundness import TEST_URDF

    from vcc_spheres.checker import SphereChecker
    from vcc_urdf.urdf import UrdfSceneOptions, load_urdf_model

    file = tmp_path / "arm.urdf"
    file.write_text(TEST_URDF)
    a = np.arange(40) * 2 * np.pi / 40
    ring = tuple(
        (0.38 * np.cos(t), 0.38 * np.sin(t), 0.45 + 0.08 * np.sin(3 * t), 0.05, 0.05, 0.05, 0.0, 0.0, t)
        for t in a
    )
    model = load_urdf_model(file, UrdfSceneOptions(boxes=ring))
    checker = SphereChecker(model, protrusion=0.02, cache_dir=cache)
    assert checker.scene[45].shape[1] >= 2, "the test needs masks of more than one word"
    _assert_lanes_match_scalar(checker, 29)
