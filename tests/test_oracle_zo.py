"""oracle-zo: regions collision-free to its epsilon, checked exactly on a polytope scene."""

from __future__ import annotations

import json

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, HalfspaceIntersection

from vcc_oracle.zo import OracleZoParams, grow_region
from vcc_pipeline.cli import main
from vcc_pipeline.results import load_regions_yaml
from vcc_polytope.checker import PolytopeChecker
from vcc_polytope.scene import load_scene


def _area(A, b):
    """Exact area of the 2-D polytope {A x <= b} (0 when it has no interior)."""
    norms = np.linalg.norm(A, axis=1)
    res = linprog(
        [0, 0, -1],
        A_ub=np.hstack([A, norms[:, None]]),
        b_ub=b,
        bounds=[(None, None)] * 2 + [(0, None)],
        method="highs",
    )
    if res.status != 0 or res.x[2] <= 1e-9:
        return 0.0
    hs = HalfspaceIntersection(np.hstack([A, -b[:, None]]), res.x[:2])
    return float(ConvexHull(hs.intersections).volume)


def _collision_fraction(region, scene):
    A_o, b_o, start = scene.facet_A, scene.facet_b, scene.facet_start
    total = _area(region.A, region.b)
    hit = 0.0
    for o in range(len(start) - 1):
        sl = slice(start[o], start[o + 1])
        hit += _area(np.vstack([region.A, A_o[sl]]), np.r_[region.b, b_o[sl]])
    return hit / total  # an upper bound where obstacles overlap


def test_regions_collision_free_to_epsilon(tiny2d):
    out = tiny2d.parent / "out"
    assert (
        main(
            [
                "run",
                str(tiny2d),
                "--out",
                str(out),
                "--set",
                "inflator.backend=oracle-zo",
                "--set",
                "inflator.epsilon=0.02",
                "--set",
                "inflator.delta=0.05",
            ]
        )
        == 0
    )
    s = json.loads((out / "summary.json").read_text())
    assert s["terminated_by"] == "coverage" and s["num_regions"] >= 2
    scene = load_scene(tiny2d.parent / "scene.toml")
    fractions = [_collision_fraction(r, scene) for r in load_regions_yaml(out / "regions.yaml").values()]
    # Each region passes its test with confidence 0.95: allow a rare miss, never a gross one.
    assert max(fractions) <= 0.04, fractions
    assert np.mean(np.array(fractions) <= 0.02) >= 0.8, fractions


def test_grow_region_containment_and_determinism():
    scene = load_scene_2d()
    checker = PolytopeChecker(scene)
    rng = np.random.default_rng(0)
    clique = np.array([[0.5, 2.0], [0.8, 2.4], [0.6, 1.8], [0.9, 2.1]])
    c = clique.mean(axis=0)
    E = np.eye(2) * 20.0
    p = OracleZoParams(epsilon=0.01, delta=0.05, num_particles=500)
    A, b, info = grow_region(
        checker.check_points, checker.lower, checker.upper, c, E, clique, p, np.random.default_rng(1)
    )
    assert info["passed"] and np.all(clique @ A.T <= b + 1e-9) and np.all(A @ c < b)
    A2, b2, _ = grow_region(
        checker.check_points, checker.lower, checker.upper, c, E, clique, p, np.random.default_rng(1)
    )
    np.testing.assert_array_equal(A, A2)
    np.testing.assert_array_equal(b, b2)
    del rng


def load_scene_2d():
    import tempfile
    from pathlib import Path

    from tests.conftest import SCENE_2D

    d = Path(tempfile.mkdtemp())
    (d / "s.toml").write_text(SCENE_2D)
    return load_scene(d / "s.toml")


def test_workers_give_the_same_regions(tiny2d):
    outs = []
    for w in (1, 2):
        out = tiny2d.parent / f"out{w}"
        assert (
            main(
                [
                    "run",
                    str(tiny2d),
                    "--out",
                    str(out),
                    "--set",
                    "inflator.backend=oracle-zo",
                    "--set",
                    f"inflator.num_workers={w}",
                    "--set",
                    "pipeline.max_iterations=1",
                ]
            )
            == 0
        )
        outs.append(load_regions_yaml(out / "regions.yaml"))
    assert len(outs[0]) == len(outs[1]) >= 1
    for x, y in zip(outs[0].values(), outs[1].values()):
        np.testing.assert_array_equal(x.A, y.A)
        np.testing.assert_array_equal(x.b, y.b)
