# ruff: noqa: E501  (URDF text)
"""Input the sphere model cannot take is one error naming the file, the link and the key
(exit status 2, before any work): a shape the URDF model does not read, a mesh it cannot
read, an unbounded joint, a sphere budget short of the protrusion. A shape the model
does not read (an ellipsoid; capsules it reads: tests/test_capsules.py) is an error for
pybullet and fcl too: left out, it would let them call colliding configurations free."""

from __future__ import annotations

from pathlib import Path

import pytest

from vcc_pipeline.cli import main

pytest.importorskip("numba")

# One xdist worker runs every test that compiles the sphere kernels (pyproject.toml, addopts).
pytestmark = pytest.mark.xdist_group("spheres")

ROOT = Path(__file__).resolve().parents[1]
FLIPPER = ROOT / "pipelines" / "flipper3.toml"

ARM = """<?xml version="1.0"?>
<robot name="arm" xmlns:drake="http://drake.mit.edu">
  <link name="base"><collision><geometry><box size="0.2 0.2 0.1"/></geometry></collision></link>
  <link name="l1"><collision><origin xyz="0 0 0.2"/><geometry>{l1}</geometry></collision></link>
  <link name="l2"><collision><origin xyz="0.15 0 0"/><geometry><box size="0.3 0.05 0.05"/></geometry></collision></link>
  <joint name="j1" type="{j1}"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.05"/>
    <axis xyz="0 0 1"/>{limit}</joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.4"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2"/></joint>
  <joint name="j3" type="revolute"><parent link="base"/><child link="l3"/><origin xyz="0.5 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2"/></joint>
  <link name="l3"><collision><geometry><sphere radius="0.05"/></geometry></collision></link>
</robot>
"""
CYLINDER = '<cylinder radius="0.04" length="0.3"/>'
LIMIT = '<limit lower="-3" upper="3"/>'


def _urdf(tmp_path, l1=CYLINDER, j1="revolute", limit=LIMIT, name="arm.urdf") -> Path:
    f = tmp_path / name
    f.write_text(ARM.format(l1=l1, j1=j1, limit=limit))
    return f


def _validate(tmp_path, capsys, urdf: Path, backend="spheres", *sets: str) -> tuple[int, str]:
    args = ["--set", f"scene.file={urdf}", "--set", f"visibility.backend={backend}"]
    args += ["--set", f"visibility.cache_dir={tmp_path / 'cache'}"] if backend == "spheres" else []
    for s in sets:
        args += ["--set", s]
    code = main(["validate", str(FLIPPER), *args])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return code, err


def _one_error(code: int, err: str, *needles: str) -> None:
    assert code == 2, err
    assert len(err.strip().splitlines()) <= 3, err  # one message, not a dump
    for needle in needles:
        assert needle in err, (needle, err)


ELLIPSOID = '<drake:ellipsoid a="0.04" b="0.05" c="0.15"/>'


@pytest.mark.parametrize("backend", ["spheres", "fcl", "pybullet"])
def test_a_drake_ellipsoid_is_an_error_pointing_to_drake(tmp_path, capsys, backend):
    urdf = _urdf(tmp_path, l1=ELLIPSOID)
    code, err = _validate(tmp_path, capsys, urdf, backend)
    _one_error(code, err, f"{urdf}: visibility.backend: link 'l1' has a <drake:ellipsoid> collision geometry")
    assert "call colliding configurations free" in err and "(allowed: drake)" in err
    assert "they read box, cylinder, sphere, capsule, mesh" in err


def test_drake_reads_the_ellipsoid_the_others_refuse(tmp_path, capsys):
    pytest.importorskip("pydrake")
    urdf = _urdf(tmp_path, l1=ELLIPSOID)
    code, err = _validate(tmp_path, capsys, urdf, "spheres")
    _one_error(code, err, str(urdf), "link 'l1'", "<drake:ellipsoid>", "(allowed: drake)")
    assert _validate(tmp_path, capsys, urdf, "drake")[0] == 0


@pytest.mark.parametrize(
    "shape, words",
    [
        ('<ellipsoid a="0.1" b="0.1" c="0.2"/>', "has a <ellipsoid> collision geometry"),
        ("", "has a collision element with no geometry"),
    ],
)
def test_a_shape_nobody_reads_names_the_link_and_the_shapes(tmp_path, capsys, shape, words):
    urdf = _urdf(tmp_path, l1=shape)
    code, err = _validate(tmp_path, capsys, urdf, "spheres")
    _one_error(
        code, err, f"{urdf}: visibility.backend: link 'l1' {words}", "box, cylinder, sphere, capsule, mesh"
    )
    assert "allowed" not in err


def test_an_unreadable_mesh_names_the_model_the_link_the_mesh_and_the_key(tmp_path, capsys):
    (tmp_path / "garbage.obj").write_text("this is not a mesh\n")
    urdf = _urdf(tmp_path, l1='<mesh filename="garbage.obj"/>')
    code, err = _validate(tmp_path, capsys, urdf, "spheres")
    _one_error(code, err, f"{urdf}: scene.file: link 'l1': ", str(tmp_path / "garbage.obj"))


def test_an_unbounded_joint_names_the_joint_the_link_and_the_keys(tmp_path, capsys):
    urdf = _urdf(tmp_path, j1="continuous", limit="")
    code, err = _validate(tmp_path, capsys, urdf, "spheres")
    _one_error(
        code,
        err,
        f"{urdf}: joint limits are unbounded for j1 (link 'l1')",
        "keys scene.lower, scene.upper: one value per DOF, j1, j2, j3",
    )
    ok = ["scene.lower=[-3.0, -2.0, -2.0]", "scene.upper=[3.0, 2.0, 2.0]"]
    assert _validate(tmp_path, capsys, urdf, "spheres", *ok)[0] == 0  # the keys it names fix it


def test_a_sphere_budget_short_of_the_protrusion_names_the_model_link_and_keys(tmp_path, capsys):
    urdf = _urdf(tmp_path)
    code, err = _validate(
        tmp_path, capsys, urdf, "spheres", "visibility.protrusion=0.001", "visibility.max_spheres=3"
    )
    _one_error(code, err, f"{urdf}: visibility.protrusion = 0.001: link 'l", "visibility.max_spheres = 3")


def test_bad_input_stops_vcc_run_before_any_work(tmp_path, capsys):
    urdf = _urdf(tmp_path, l1=ELLIPSOID)
    out = tmp_path / "out"
    args = ["--set", f"scene.file={urdf}", "--set", "visibility.backend=spheres"]
    assert main(["run", str(FLIPPER), *args, "--out", str(out)]) == 2
    assert not (out / "summary.json").exists() and not (out / "regions.yaml").exists()
    assert "link 'l1'" in capsys.readouterr().err


def test_a_flat_mesh_names_the_link_and_the_mesh(tmp_path, capsys):
    flat = tmp_path / "flat.obj"
    flat.write_text("v 0 0 0\nv 0.1 0 0\nv 0.1 0.1 0\nv 0 0.1 0\nf 1 2 3\nf 1 3 4\n")
    urdf = _urdf(tmp_path, l1='<mesh filename="flat.obj"/>')
    code, err = _validate(tmp_path, capsys, urdf, "spheres")
    _one_error(
        code, err, f"{urdf}: scene.file: link 'l1': the convex hull of the collision mesh {flat} is flat"
    )
