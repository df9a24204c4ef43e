# ruff: noqa: E501  (URDF text)
"""Capsules in a URDF (``<capsule>`` and ``<drake:capsule>``: radius, and the length of
the cylinder between the half-spheres, along z) are read by the URDF model and given to
every checker: fcl (``fcl.Capsule``) and pybullet (``GEOM_CAPSULE``) agree with Drake,
which reads them natively, on random configurations, and ``spheres`` (spheres along the
axis) never calls free a configuration Drake finds colliding."""

from __future__ import annotations

import numpy as np
import pytest

from vcc_pipeline.cli import main
from vcc_urdf.urdf import load_urdf_model

from .test_spheres_bad_input import FLIPPER

# One xdist worker runs every test that compiles the sphere kernels (pyproject.toml, addopts).
pytestmark = pytest.mark.xdist_group("spheres")

# Moving capsules on every link (one coaxial with its joint, one tilted, two on a link,
# the Drake-namespace spelling), a fixed capsule post, a fixed box and a ball.
CAPSULE_URDF = """<?xml version="1.0"?>
<robot name="capsules" xmlns:drake="http://drake.mit.edu">
  <link name="base"><collision><geometry><box size="0.2 0.2 0.1"/></geometry></collision></link>
  <link name="upper"><collision><origin xyz="0 0 0.2"/><geometry><capsule radius="0.04" length="0.3"/></geometry></collision></link>
  <link name="fore">
    <collision><origin xyz="0.15 0 0" rpy="0 1.5707963 0"/><geometry><drake:capsule radius="0.03" length="0.24"/></geometry></collision>
    <collision><origin xyz="0.3 0 0.05" rpy="0.4 0 0"/><geometry><capsule radius="0.025" length="0.1"/></geometry></collision>
  </link>
  <link name="hand"><collision><origin xyz="0.08 0 0" rpy="0.3 1.2 0"/><geometry><capsule radius="0.035" length="0.16"/></geometry></collision></link>
  <link name="post"><collision><origin xyz="0.3 0.25 0.3" rpy="0.2 0 0"/><geometry><capsule radius="0.05" length="0.5"/></geometry></collision></link>
  <link name="ball"><collision><origin xyz="-0.3 0.2 0.45"/><geometry><sphere radius="0.1"/></geometry></collision></link>
  <link name="slab"><collision><origin xyz="0.1 -0.35 0.35" rpy="0.3 0.2 0.1"/><geometry><box size="0.5 0.05 0.4"/></geometry></collision></link>
  <joint name="fix_post" type="fixed"><parent link="base"/><child link="post"/></joint>
  <joint name="fix_ball" type="fixed"><parent link="base"/><child link="ball"/></joint>
  <joint name="fix_slab" type="fixed"><parent link="base"/><child link="slab"/></joint>
  <joint name="j1" type="revolute"><parent link="base"/><child link="upper"/><origin xyz="0 0 0.05"/>
    <axis xyz="0 0 1"/><limit lower="-3.1" upper="3.1"/></joint>
  <joint name="j2" type="revolute"><parent link="upper"/><child link="fore"/><origin xyz="0 0 0.4"/>
    <axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5"/></joint>
  <joint name="j3" type="revolute"><parent link="fore"/><child link="hand"/><origin xyz="0.32 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-2.8" upper="2.8"/></joint>
</robot>
"""


@pytest.fixture
def urdf(tmp_path):
    f = tmp_path / "capsules.urdf"
    f.write_text(CAPSULE_URDF)
    return f


def _without_capsules(text: str) -> str:
    """The same scene with every capsule cut down to its cylinder (no half-spheres)."""
    return text.replace("<drake:capsule", "<cylinder").replace("<capsule", "<cylinder")


def test_the_urdf_model_reads_capsules(urdf):
    m = load_urdf_model(urdf)
    caps = [g for g in m.geometries if g.kind == "capsule"]
    assert [(m.link_names[g.link], g.size) for g in caps] == [
        ("upper", (0.04, 0.3)),
        ("fore", (0.03, 0.24)),
        ("fore", (0.025, 0.1)),
        ("hand", (0.035, 0.16)),
        ("post", (0.05, 0.5)),
    ]
    np.testing.assert_allclose(caps[0].origin[:3, 3], [0, 0, 0.2])
    np.testing.assert_allclose(caps[1].origin[:3, 2], [1, 0, 0], atol=1e-7)  # the axis, turned to x
    c, h = caps[0].local_box()
    np.testing.assert_allclose(h, [0.04, 0.04, 0.19])  # half the cylinder plus a cap


@pytest.fixture
def checkers(urdf, tmp_path):
    pytest.importorskip("pydrake")
    from vcc_drake.checker import DrakeChecker
    from vcc_fcl.checker import FclChecker
    from vcc_pybullet.checker import PyBulletChecker

    bare = tmp_path / "cylinders.urdf"
    bare.write_text(_without_capsules(CAPSULE_URDF))
    out = {
        "drake": DrakeChecker(urdf, num_threads=1),
        "fcl": FclChecker(urdf, num_threads=1),
        "pybullet": PyBulletChecker(urdf, num_threads=1),
        "cylinders": FclChecker(bare, num_threads=1),
    }
    yield out
    for c in out.values():
        getattr(c, "close", lambda: None)()


def test_fcl_and_pybullet_agree_with_drake_on_capsules(checkers):
    drake = checkers["drake"]
    q = np.random.default_rng(3).uniform(drake.lower, drake.upper, size=(5000, drake.dimension))
    free = {k: c.check_points(q) for k, c in checkers.items()}
    assert 0.3 < free["drake"].mean() < 0.95, "the test needs both outcomes"
    # where the half-spheres decide (the cylinders alone would be free)
    caps = free["cylinders"] & ~free["drake"]
    assert caps.sum() >= 40, caps.sum()
    for name in ("fcl", "pybullet"):
        agree = (free[name] == free["drake"]).mean()
        assert agree >= 0.998, f"{name} agrees with Drake on {agree:.4f} of the configurations"
        assert (~free[name][caps]).mean() >= 0.99, f"{name} misses the capsules' caps"
    # segments, with the same collision rule
    a, b = q[:300], q[300:600]
    seg = {k: checkers[k].check_segments(a, b) for k in ("drake", "fcl", "pybullet")}
    assert 0.05 < seg["drake"].mean() < 0.95
    for name in ("fcl", "pybullet"):
        assert (seg[name] == seg["drake"]).mean() >= 0.99


def test_spheres_never_call_a_drake_collision_free_on_capsules(urdf, checkers, tmp_path):
    pytest.importorskip("numba")
    from vcc_spheres.checker import SphereChecker

    spheres = SphereChecker(load_urdf_model(urdf), protrusion=0.004, cache_dir=tmp_path / "cache")
    drake = checkers["drake"]
    q = np.random.default_rng(4).uniform(drake.lower, drake.upper, size=(20000, drake.dimension))
    s_free, d_free = spheres.check_points(q), drake.check_points(q)
    bad = np.flatnonzero(s_free & ~d_free)
    assert bad.size == 0, f"spheres call {bad.size} Drake collisions free, e.g. {q[bad[0]]}"
    loss = (d_free & ~s_free).sum() / d_free.sum()
    assert loss < 0.05, f"the spheres give up {loss:.3f} of the free space"
    # every capsule lies in its link's spheres (surface points: on the caps and the side)
    m = spheres.model
    moving = [g for g in m.geometries if g.kind == "capsule" and g.link in spheres.spheres.link]
    assert len(moving) == 4  # all but the fixed post
    for g in moving:
        sel = spheres.spheres.geometry == m.geometries.index(g)
        c, r = spheres.spheres.centre[sel], spheres.spheres.radius[sel]
        pts = _capsule_surface(*g.size, 4000, np.random.default_rng(5))
        pts = pts @ g.origin[:3, :3].T + g.origin[:3, 3]
        d = np.linalg.norm(pts[:, None, :] - c[None], axis=2) - r[None]
        assert d.min(axis=1).max() <= 1e-9


def _capsule_surface(radius, length, n, rng) -> np.ndarray:
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    side = rng.uniform(-0.5, 0.5, size=n) * length
    on_side = rng.random(n) < 0.5
    p = radius * u
    p[on_side, 2] = side[on_side]
    p[on_side, :2] = radius * u[on_side, :2] / np.linalg.norm(u[on_side, :2], axis=1, keepdims=True)
    p[~on_side, 2] += np.sign(u[~on_side, 2]) * 0.5 * length
    return p


@pytest.mark.parametrize("backend", ["fcl", "pybullet", "spheres", "drake"])
def test_a_capsule_scene_validates_with_every_checker(urdf, tmp_path, capsys, backend):
    if backend in ("spheres", "drake"):
        pytest.importorskip("pydrake" if backend == "drake" else "numba")
    args = ["validate", str(FLIPPER), "--set", f"scene.file={urdf}", "--set", f"visibility.backend={backend}"]
    if backend == "spheres":
        args += ["--set", f"visibility.cache_dir={tmp_path / 'cache'}"]
    assert main(args) == 0, capsys.readouterr().err
    assert "DOFs (3), with limits:" in capsys.readouterr().out


@pytest.mark.parametrize(
    "size, words",
    [
        ('radius="0" length="0.3"', "whose radius is '0'; it must be a number > 0"),
        ('radius="0.04"', "whose length is None; it must be a number >= 0"),
        ('radius="0.04" length="long"', "whose length is 'long'"),
    ],
)
def test_a_bad_capsule_size_names_the_file_the_link_and_the_attribute(tmp_path, capsys, size, words):
    f = tmp_path / "bad.urdf"
    f.write_text(CAPSULE_URDF.replace('<capsule radius="0.035" length="0.16"/>', f"<capsule {size}/>"))
    code = main(["validate", str(FLIPPER), "--set", f"scene.file={f}", "--set", "visibility.backend=fcl"])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    assert f"{f}: scene.file: link 'hand' has a <capsule> {words}" in err
