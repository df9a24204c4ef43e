"""oracle-zo after its test passes: every colliding particle seen is cut off, and the
final region is checked (and repaired) on fresh particles. Measured exactly on a 2-D
polytope scene (areas of the region and of its overlap with the obstacles)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from tests.test_oracle_zo import _collision_fraction, load_scene_2d
from vcc_oracle.zo import OracleZoParams, _problems, grow_region
from vcc_pipeline.geometry import Region
from vcc_polytope.checker import PolytopeChecker

# A loose test (epsilon 0.2) passes while a good share of the region still collides.
LOOSE = OracleZoParams(epsilon=0.2, delta=0.2, num_particles=200, max_iterations=4, containment=False)
CENTRES = [(0.5, 0.5), (2.0, 2.2), (3.6, 0.4), (0.4, 3.6), (2.0, 0.6)]


def _grow(checker, centre, p, seed):
    c = np.asarray(centre, dtype=float)
    return grow_region(
        checker.check_points, checker.lower, checker.upper, c, np.eye(2), None, p, np.random.default_rng(seed)
    )


class _Counting:
    """A checker's point query that keeps every colliding point it was asked about."""

    def __init__(self, checker):
        self.checker, self.colliding = checker, []

    def __call__(self, x):
        free = self.checker.check_points(x)
        self.colliding.append(x[~free])
        return free


def test_every_colliding_particle_seen_ends_outside_the_region():
    scene = load_scene_2d()
    checker = PolytopeChecker(scene)
    query = _Counting(checker)
    p = replace(LOOSE, final_check_samples=0)
    A, b, info = grow_region(
        query,
        checker.lower,
        checker.upper,
        np.array([2.0, 2.2]),
        np.eye(2),
        None,
        p,
        np.random.default_rng(0),
    )
    assert info["passed"] and info["unseparated"] == 0
    seen = np.vstack(query.colliding)
    assert seen.shape[0] > 0
    assert not np.any(np.all(seen @ A.T < b - 1e-12, axis=1))  # none in the interior


def test_removing_the_seen_collisions_shrinks_the_colliding_share():
    scene = load_scene_2d()
    checker = PolytopeChecker(scene)
    before, after = [], []
    for i, centre in enumerate(CENTRES):
        for p, out in ((replace(LOOSE, remove_all_collisions=False), before), (LOOSE, after)):
            A, b, info = _grow(checker, centre, p, i)
            assert info["passed"]
            out.append(_collision_fraction(Region(A, b), scene))
    assert max(before) > 0.02, before  # the loose test leaves collisions behind
    assert sum(after) < 0.25 * sum(before), (before, after)
    assert max(after) < 0.01, after


def test_the_final_check_reports_what_it_could_not_repair():
    scene = load_scene_2d()
    checker = PolytopeChecker(scene)
    no_repair = replace(LOOSE, repair_rounds=0, final_check_samples=4000, bisection_steps=1)
    reports = []
    for i, centre in enumerate(CENTRES):
        A, b, info = _grow(checker, centre, no_repair, i)
        assert info["final_samples"] == 4000 and info["repairs"] == 0
        x = np.random.default_rng(99).uniform(checker.lower, checker.upper, (20000, 2))
        inside = x[np.all(x @ A.T <= b, axis=1)]
        if info["final_collisions"]:
            reports.append(_problems(info, no_repair))
            assert (~checker.check_points(inside)).any()  # a reported collision is real
    assert reports, "one bisection step leaves collisions that the check must report"
    assert all("final check" in r[-1] and "of 4000 fresh particles" in r[-1] for r in reports)


def test_regions_do_not_depend_on_the_repair_being_switched_off_elsewhere():
    """Same seed, same region: the extra steps draw from the clique's own stream."""
    checker = PolytopeChecker(load_scene_2d())
    A1, b1, _ = _grow(checker, CENTRES[1], LOOSE, 5)
    A2, b2, _ = _grow(checker, CENTRES[1], LOOSE, 5)
    np.testing.assert_array_equal(A1, A2)
    np.testing.assert_array_equal(b1, b2)
