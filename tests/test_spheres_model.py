# ruff: noqa: E501  (URDF text)
"""The sphere model contains every link's collision geometry (vcc_spheres.model)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vcc_pipeline import ConfigError
from vcc_urdf.urdf import Geometry, load_urdf_model

pytest.importorskip("numba")
from vcc_spheres.model import build_link_spheres, enclose, protrusion, write_sphere_urdf  # noqa: E402

# One xdist worker runs every test that compiles the sphere kernels (pyproject.toml, addopts).
pytestmark = pytest.mark.xdist_group("spheres")

ROOT = Path(__file__).resolve().parents[1]

SMALL_URDF = """<?xml version="1.0"?>
<robot name="shapes">
  <link name="base"><collision><geometry><box size="0.3 0.3 0.1"/></geometry></collision></link>
  <link name="a">
    <collision><origin xyz="0 0 0.2" rpy="0.3 0 0"/><geometry><cylinder radius="0.04" length="0.3"/></geometry></collision>
    <collision><origin xyz="0.05 0 0.4"/><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <link name="b"><collision><origin xyz="0.15 0 0" rpy="0 0.2 0.1"/><geometry><box size="0.3 0.05 0.03"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><origin xyz="0 0 0.05"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3"/></joint>
  <joint name="j2" type="revolute"><parent link="a"/><child link="b"/><origin xyz="0 0 0.45"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2"/></joint>
</robot>
"""


def surface_and_volume_samples(g: Geometry, n: int, rng) -> np.ndarray:
    """Points on the surface (and inside) of a shape, in its geometry frame; mesh hulls
    add every vertex."""
    if g.kind == "box":
        h = 0.5 * np.asarray(g.size)
        p = rng.uniform(-h, h, size=(n, 3))
        axis = rng.integers(0, 3, n)
        p[np.arange(n), axis] = np.where(rng.random(n) < 0.5, -1, 1) * h[axis]
        corners = np.stack(np.meshgrid(*[[-v, v] for v in h], indexing="ij"), -1).reshape(-1, 3)
        return np.vstack([p, corners, rng.uniform(-h, h, size=(n, 3))])
    if g.kind in ("cylinder", "capsule"):
        r, length = g.size
        ang = rng.uniform(0, 2 * np.pi, n)
        z = rng.uniform(-0.5 * length, 0.5 * length, n)
        side = np.column_stack([r * np.cos(ang), r * np.sin(ang), z])
        if g.kind == "capsule":
            d = rng.normal(size=(n, 3))
            d = r * d / np.linalg.norm(d, axis=1, keepdims=True)
            d[:, 2] += np.sign(d[:, 2]) * 0.5 * length
            return np.vstack([side, d])
        rho = r * np.sqrt(rng.random(n))
        cap = np.column_stack(
            [rho * np.cos(ang), rho * np.sin(ang), np.where(rng.random(n) < 0.5, -0.5, 0.5) * length]
        )
        rim = np.column_stack([r * np.cos(ang), r * np.sin(ang), np.sign(z) * 0.5 * length])
        return np.vstack([side, cap, rim])
    if g.kind == "sphere":
        d = rng.normal(size=(n, 3))
        return g.size[0] * d / np.linalg.norm(d, axis=1, keepdims=True)
    import trimesh

    mesh = trimesh.Trimesh(g.vertices, g.faces)
    surf, _ = trimesh.sample.sample_surface(mesh, n, seed=int(rng.integers(1 << 30)))
    return np.vstack([g.vertices, surf])


def assert_contained(points: np.ndarray, centres: np.ndarray, radii: np.ndarray, what: str):
    gap = np.min(np.linalg.norm(points[:, None] - centres[None], axis=2) - radii[None], axis=1)
    worst = float(gap.max())
    assert worst <= 1e-9, f"{what}: a point lies {worst:.3g} m outside every sphere"


def link_frame(g: Geometry, pts: np.ndarray) -> np.ndarray:
    return pts @ g.origin[:3, :3].T + g.origin[:3, 3]


def urdf_model(tmp_path: Path, text: str):
    """The model of a URDF ``text`` written under ``tmp_path``, and its moving-link mask."""
    file = tmp_path / "model.urdf"
    file.write_text(text)
    model = load_urdf_model(file)
    return model, model.group != model.group[0]


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    # one folder for the whole session: test files asking for the same sets share them
    return tmp_path_factory.getbasetemp() / "spheres-cache"


@pytest.mark.parametrize(
    "scene, target",
    [
        ("scenes/iiwa7_shelves.urdf", 0.03),
        ("scenes/iiwa7_paper.urdf", 0.02),
        ("scenes/ur3_shelf.urdf", 0.02),
        ("scenes/flipper3.urdf", 0.03),
        ("small", 0.01),
    ],
)
def test_spheres_contain_every_vertex_and_surface_sample(scene, target, cache, tmp_path):
    if scene == "small":
        file = tmp_path / "shapes.urdf"
        file.write_text(SMALL_URDF)
    else:
        file = ROOT / scene
    model = load_urdf_model(file)
    moving = model.group != model.group[0]
    spheres = build_link_spheres(model, moving, protrusion_target=target, max_spheres=256, cache_dir=cache)
    rng = np.random.default_rng(0)
    checked = 0
    for gi, g in enumerate(model.geometries):
        if not moving[g.link]:
            continue
        sel = spheres.link == g.link
        pts = link_frame(g, surface_and_volume_samples(g, 4000, rng))
        assert_contained(
            pts, spheres.centre[sel], spheres.radius[sel], f"{file.name} link {model.link_names[g.link]}"
        )
        assert spheres.protrusion[gi] <= target + 1e-6
        checked += 1
    assert checked >= 2
    # the sets are cached: a second build reads the same spheres back
    again = build_link_spheres(model, moving, protrusion_target=target, max_spheres=256, cache_dir=cache)
    np.testing.assert_array_equal(again.radius, spheres.radius)


@pytest.mark.parametrize(
    "kind, size", [("capsule", (0.05, 0.3)), ("box", (0.4, 0.02, 0.1)), ("cylinder", (0.05, 0.12))]
)
def test_enclose_by_count_and_by_protrusion(kind, size):
    g = Geometry(0, kind, size, np.eye(4))
    pts = surface_and_volume_samples(g, 3000, np.random.default_rng(1))
    c, r = enclose(g, 3)
    assert len(r) <= 3
    assert_contained(pts, c, r, kind)
    c2, r2 = enclose(g, 1000, target=0.02)
    assert_contained(pts, c2, r2, kind)
    assert protrusion(g, c2, r2) <= 0.02 + 1e-6 < protrusion(g, c, r)


def test_a_budget_that_cannot_reach_the_protrusion_names_link_and_key(tmp_path):
    file = tmp_path / "shapes.urdf"
    file.write_text(SMALL_URDF)
    model = load_urdf_model(file)
    with pytest.raises(ConfigError) as err:
        build_link_spheres(
            model, model.group != model.group[0], protrusion_target=0.001, max_spheres=4, use_cache=False
        )
    text = str(err.value)
    assert "visibility.protrusion" in text and "visibility.max_spheres" in text
    assert "link 'a'" in text or "link 'b'" in text


def test_spheres_per_link_and_urdf_export(tmp_path):
    model, moving = urdf_model(tmp_path, SMALL_URDF)
    s = build_link_spheres(model, moving, spheres_per_link=10, use_cache=False)
    assert np.all(np.bincount(s.link)[[model.link_names.index("a"), model.link_names.index("b")]] <= 10)
    out = write_sphere_urdf(model, s, tmp_path / "spheres.urdf")
    exported = load_urdf_model(out)
    assert exported.dof_names == model.dof_names
    kinds = {g.kind for g in exported.geometries if exported.group[g.link] != exported.group[0]}
    assert kinds == {"sphere"}
    assert sum(1 for g in exported.geometries if g.kind == "sphere") == len(s.radius)


TWIN_URDF = """<?xml version="1.0"?>
<robot name="twins">
  <link name="base"><collision><geometry><box size="0.3 0.3 0.1"/></geometry></collision></link>
  <link name="a">
    <collision><origin xyz="0 0 0.1"/><geometry><box size="0.05 0.05 0.1"/></geometry></collision>
    <collision><origin xyz="0 0 0.3"/><geometry><box size="0.05 0.05 0.1"/></geometry></collision>
  </link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><origin xyz="0 0 0.05"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3"/></joint>
</robot>
"""


def test_a_link_with_two_shapes_of_the_same_kind_and_size(tmp_path):
    # example-robot-data's SO-101 has such links; the geometries (which hold arrays) were
    # once looked up with ==, which numpy cannot answer for two equal-sized boxes.
    model, moving = urdf_model(tmp_path, TWIN_URDF)
    s = build_link_spheres(model, moving, protrusion_target=0.01, use_cache=False)
    a = [i for i, g in enumerate(model.geometries) if moving[g.link]]
    assert len(a) == 2 and set(s.protrusion) == set(a) and set(np.unique(s.geometry)) == set(a)
    for gi in a:
        g = model.geometries[gi]
        sel = s.geometry == gi
        pts = link_frame(g, surface_and_volume_samples(g, 2000, np.random.default_rng(gi)))
        assert_contained(pts, s.centre[sel], s.radius[sel], f"twin box {gi}")


def test_a_first_fit_says_so_once(tmp_path, caplog):
    # The first fit of a robot's meshes can take minutes before a run starts: each fit
    # not in the cache is announced (PROGRESS_LOGGER, which the CLI shows on stderr),
    # a cached one is not.
    import logging

    from vcc_pipeline import PROGRESS_LOGGER

    model, moving = urdf_model(tmp_path, SMALL_URDF)
    cache = tmp_path / "cache"
    with caplog.at_level(logging.INFO, logger=PROGRESS_LOGGER):
        build_link_spheres(model, moving, protrusion_target=0.01, cache_dir=cache)
        first = [r.getMessage() for r in caplog.records if r.name == PROGRESS_LOGGER]
        caplog.clear()
        build_link_spheres(model, moving, protrusion_target=0.01, cache_dir=cache)
        again = [r.getMessage() for r in caplog.records if r.name == PROGRESS_LOGGER]
    fitted = sum(1 for g in model.geometries if moving[g.link])
    assert len(first) == fitted >= 2
    assert all("spheres: fitting link" in m and str(cache) in m for m in first)
    assert {m.split("'")[1] for m in first} == {"a", "b"}
    assert again == []
