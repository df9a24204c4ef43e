"""The compiled scene of the ``spheres`` checker (vcc_spheres.layout): the hierarchy's
coarse spheres contain their fine ones, fixed units still contain their geometry at
every configuration, a symmetric joint does not change the checks it is zeroed for,
and a culled check can never come close."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("numba")
sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_spheres_model import link_frame, surface_and_volume_samples  # noqa: E402

from vcc_spheres import kernels, layout  # noqa: E402
from vcc_spheres.checker import SphereChecker  # noqa: E402
from vcc_spheres.layout import single_check  # noqa: E402
from vcc_urdf.urdf import UrdfSceneOptions, load_urdf_model  # noqa: E402

# One xdist worker runs every test that compiles the sphere kernels (pyproject.toml, addopts).
pytestmark = pytest.mark.xdist_group("spheres")

ROOT = Path(__file__).resolve().parents[1]
SCENES = ["ur3_shelf", "iiwa7_shelves", "iiwa7_paper", "flipper3"]
# test_spheres_soundness's sets
PROTRUSION = {"flipper3": 0.02, "ur3_shelf": 0.005, "iiwa7_shelves": 0.03, "iiwa7_paper": 0.02}


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.getbasetemp() / "spheres-cache"


def _checker(name, cache):
    model = load_urdf_model(ROOT / "scenes" / f"{name}.urdf", UrdfSceneOptions())
    return SphereChecker(model, protrusion=PROTRUSION[name], cache_dir=cache)


@pytest.mark.parametrize("name", SCENES)
def test_group_and_unit_spheres_contain_their_fine_spheres(name, cache):
    sc = _checker(name, cache).scene
    sp_c, sp_r, gr_start, gr_c, gr_r, gr_sp, lb_c, lb_r = sc[6:14]
    assert gr_sp[-1] == len(sp_r) and np.all(np.diff(gr_sp) > 0)
    for u in range(len(gr_start) - 1):
        for g in range(gr_start[u], gr_start[u + 1]):
            fine = slice(gr_sp[g], gr_sp[g + 1])
            reach = np.linalg.norm(sp_c[fine] - gr_c[g], axis=1) + sp_r[fine]
            assert reach.max() <= gr_r[g], f"{name}: group {g} does not contain its spheres"
            reach = np.linalg.norm(sp_c[fine] - lb_c[u], axis=1) + sp_r[fine]
            assert reach.max() <= lb_r[u], f"{name}: unit {u} does not contain its spheres"


def test_ur3_housings_are_fixed_units_that_still_contain_them(cache):
    """The cylinders coaxial with their own joint (ur3's joint housings) become units
    fixed to the parent frame; at random configurations, points of every geometry of the
    robot lie in the spheres of the units of its link."""
    checker = _checker("ur3_shelf", cache)
    model, tree, sc = checker.model, checker.tree, checker.scene
    fixed = [model.link_names[o] for o in tree.owner[model.num_links :]]
    assert {"upper_arm_link", "forearm_link", "wrist_1_link"} <= set(fixed)
    rng = np.random.default_rng(3)
    q = rng.uniform(checker.lower, checker.upper, size=(20, checker.dimension))
    T = kernels.link_poses(q, sc)  # (N, U, 4, 4), units included
    unit_of = np.repeat(np.arange(len(sc[8]) - 1), np.diff(sc[8]))  # unit of each group
    sphere_unit = np.repeat(unit_of, np.diff(sc[11]))
    moving = model.group != model.group[0]
    for g in model.geometries:
        if not moving[g.link]:
            continue
        pts = link_frame(g, surface_and_volume_samples(g, 300, rng))
        units = np.flatnonzero(tree.owner == g.link)
        sel = np.isin(sphere_unit, units)
        for i in range(len(q)):
            world = pts @ T[i, g.link, :3, :3].T + T[i, g.link, :3, 3]
            centres = np.einsum("sij,sj->si", T[i, sphere_unit[sel], :3, :3], sc[6][sel])
            centres += T[i, sphere_unit[sel], :3, 3]
            gap = np.min(np.linalg.norm(world[:, None] - centres[None], axis=2) - sc[7][sel], axis=1)
            assert gap.max() <= 1e-9, f"{model.link_names[g.link]}: a point {gap.max():.3g} m outside"


def _check_gaps(sc, q) -> np.ndarray:
    """(N, C): each check's exact gap (a scene holding that check alone)."""
    out = []
    for k in range(len(sc[21])):
        out.append(kernels.gaps(q, single_check(sc, k), np.inf, True))
    return np.column_stack(out)


def test_a_zeroed_symmetric_joint_changes_none_of_its_checks(cache):
    """ur3's base is a cylinder about the shoulder pan axis: the checks against it have
    no rate for that joint, and turning it changes none of their gaps."""
    checker = _checker("ur3_shelf", cache)
    sc = checker.scene
    pan = checker.dof_names.index("shoulder_pan_joint")
    zeroed = np.flatnonzero((sc[21] == 0) & (sc[25][:, pan] == 0) & (sc[25].sum(axis=1) > 0))
    assert zeroed.size >= 3, "the base cylinder should zero the pan joint of several checks"
    rng = np.random.default_rng(5)
    q = rng.uniform(checker.lower, checker.upper, size=(200, checker.dimension))
    turned = q.copy()
    turned[:, pan] = rng.uniform(checker.lower[pan], checker.upper[pan], size=200)
    V, Vt = _check_gaps(sc, q), _check_gaps(sc, turned)
    np.testing.assert_allclose(Vt[:, zeroed], V[:, zeroed], atol=1e-9)
    others = np.flatnonzero((sc[21] == 0) & (sc[25][:, pan] > 0))
    assert np.abs(Vt[:, others] - V[:, others]).max() > 1e-3, "other checks do depend on it"


@pytest.mark.parametrize("name", SCENES)
def test_culled_checks_never_come_close(name, cache):
    """A (unit, obstacle) pair without a check stays farther than its padding from the
    obstacle at random configurations (measured on the unit's spheres, exactly)."""
    checker = _checker(name, cache)
    model, tree, sc = checker.model, checker.tree, checker.scene
    moving = model.group != model.group[0]
    checked = set(zip(sc[22][sc[21] == 0].tolist(), sc[23][sc[21] == 0].tolist()))
    rng = np.random.default_rng(9)
    q = rng.uniform(checker.lower, checker.upper, size=(300, checker.dimension))
    T = kernels.link_poses(q, sc)
    unit_of = np.repeat(np.arange(len(sc[8]) - 1), np.diff(sc[8]))
    sphere_unit = np.repeat(unit_of, np.diff(sc[11]))
    ob_c, ob_r = sc[19], sc[20]
    static_geo_link = [g.link for g in model.geometries if not moving[g.link]]  # obstacle order
    pairs = {tuple(p) for p in model.pairs.tolist()}
    dropped = 0
    for u in range(tree.num_links):
        if not moving[tree.owner[u]] or not np.any(sphere_unit == u):
            continue
        sel = sphere_unit == u
        centres = np.einsum("nij,sj->nsi", T[:, u, :3, :3], sc[6][sel]) + T[:, u, None, :3, 3]
        for o in range(len(ob_r)):
            pair = tuple(sorted((int(tree.owner[u]), static_geo_link[o])))
            if (u, o) in checked or pair not in pairs:
                continue
            d = np.linalg.norm(centres - ob_c[o], axis=2) - sc[7][sel] - ob_r[o]
            dropped += 1
            assert d.min() > 0, f"{name}: unit {u} reaches obstacle {o}'s bounding sphere unchecked"
    assert name != "iiwa7_shelves" or dropped > 0


@pytest.mark.parametrize("name", ["iiwa7_shelves", "ur3_shelf"])
def test_tables_bound_their_checks_from_below_and_above(name, cache):
    """Every table value is at most its check's exact gap at random configurations of
    its cell, every upper table value at least; each coarser level is the minimum of the
    cells it merges."""
    checker = _checker(name, cache)
    sc = checker.scene
    tab = np.flatnonzero(sc[35][:, 0] >= 0)
    assert tab.size >= 10, "the checks on at most 2 joints should have tables"
    rng = np.random.default_rng(11)
    q = rng.uniform(checker.lower, checker.upper, size=(400, checker.dimension))
    positive, hits = np.zeros(2), 0
    for k in tab:
        exact = kernels.gaps(q, single_check(sc, k), np.inf, True)
        table = np.array([kernels._table_point(x, k, *sc[31:37]) for x in q])
        assert np.all(table <= exact), f"{name}: check {k}'s table exceeds its gap"
        positive += np.count_nonzero(table > 0), np.count_nonzero(exact > 0)
        cell = np.array([kernels._table_cell(x, k, *sc[31:35]) for x in q])
        at, lev = sc[42][k]
        if at >= 0:  # coarse cells of the finest level's (i0, i1)
            n1 = int(sc[34][k, 1]) if sc[31][k, 1] >= 0 else 1
            upper = sc[43][at + ((cell // n1) >> lev) * max(n1 >> lev, 1) + ((cell % n1) >> lev)]
            capped = np.minimum(exact, layout._TABLE_CAP)  # the tables' centre gaps are capped
            assert np.all(cell >= 0) and np.all(upper >= capped), (
                f"{name}: check {k}'s upper table below its gap"
            )
            hits += np.count_nonzero(upper <= 0.0)
        dims = int(np.sum(sc[31][k] >= 0))
        n, off = int(sc[34][k, 0]) if dims else 1, sc[35][k]
        fine = sc[36][off[0] : off[0] + n**dims].reshape((n,) * dims)
        if dims:
            coarse = sc[36][off[1] : off[1] + (n // 2) ** dims].reshape((n // 2,) * dims)
            merged = fine.reshape(n // 2, 2, -1).min(axis=1) if dims == 1 else None
            if dims == 2:
                merged = fine.reshape(n // 2, 2, n // 2, 2).min(axis=(1, 3))
            np.testing.assert_array_equal(coarse, merged.reshape(coarse.shape))
    assert positive[0] >= 0.8 * positive[1], "the tables should prove most free cells free"
    assert hits > 0, "the upper tables should prove some collisions"


def test_a_nearly_touching_pair_gets_a_finer_table_that_still_bounds_it(cache):
    """On the paper's iiwa7 scene iiwa_link_5 nearly touches iiwa_link_7 (1-7 mm, less than a
    256 x 256 cell loses): its table is made finer, still bounds the gap from below, and
    proves nearly every configuration where the check is free (256 x 256: 73 %)."""
    model = load_urdf_model(ROOT / "scenes" / "iiwa7_paper.urdf", UrdfSceneOptions())
    checker = SphereChecker(model, protrusion=0.004, cache_dir=cache)
    sc = checker.scene
    two = np.flatnonzero((sc[35][:, 0] >= 0) & (sc[31][:, 1] >= 0))
    finer = [k for k in two if sc[34][k, 0] > 256]
    assert finer, "the iiwa_link_5 / iiwa_link_7 check should have a finer table"
    rng = np.random.default_rng(14)
    q = rng.uniform(checker.lower, checker.upper, size=(1000, checker.dimension))
    for k in finer:
        assert sc[34][k, 0] <= layout._TABLE_MAX_CELLS
        exact = kernels.gaps(q, single_check(sc, k), np.inf, True)
        table = np.array([kernels._table_point(x, k, *sc[31:37]) for x in q])
        assert np.all(table <= exact), f"check {k}'s table exceeds its gap"
        assert np.mean(table[exact > 0] > 0) >= 0.95


@pytest.mark.parametrize("name", ["iiwa7_shelves", "ur3_shelf"])
def test_a_segment_its_table_certifies_is_positive_all_along(name, cache):
    """Where a table says its check is positive along a segment, the check's exact gap
    is positive at 0.002 rad steps along it; and on ur3 some colliding ones are refused."""
    checker = _checker(name, cache)
    sc = checker.scene
    rng = np.random.default_rng(12)
    a = rng.uniform(checker.lower, checker.upper, size=(60, checker.dimension))
    b = rng.uniform(checker.lower, checker.upper, size=(60, checker.dimension))
    stack = np.empty((40, 2))
    refused = 0
    for k in np.flatnonzero(sc[35][:, 0] >= 0):
        one = single_check(sc, k)
        for x, y in zip(a, b):
            ok = kernels._table_segment(x, y, k, sc[31:37], stack)
            n = int(np.ceil(np.abs(y - x).max() / 0.002)) + 1
            gap = kernels.gaps(x + np.linspace(0, 1, n)[:, None] * (y - x), one, np.inf, True)
            if ok:
                assert gap.min() > 0, f"{name}: check {k} certified through a collision"
            refused += int(not ok and gap.min() <= 0)
    assert name != "ur3_shelf" or refused > 0


def test_tables_change_no_answer(cache):
    """The same points and segments are free with and without the tables (ur3)."""
    checker = _checker("ur3_shelf", cache)
    sc = checker.scene
    bare = sc[:31] + layout._no_tables(len(sc[21])) + sc[37:]
    rng = np.random.default_rng(13)
    q = rng.uniform(checker.lower, checker.upper, size=(3000, checker.dimension))
    np.testing.assert_array_equal(
        kernels.gaps(q, sc, 1e-9, False) > 0, kernels.gaps(q, bare, 1e-9, False) > 0
    )
    _assert_same_segments(checker, q, sc, bare)


def test_coarser_bounds_change_no_segment(cache):
    """``refine`` < 1 keeps bounds near their limit instead of refining them: the same
    segments are free (ur3, where it checks a different number of configurations)."""
    checker = _checker("ur3_shelf", cache)
    sc = checker.scene
    q = np.random.default_rng(14).uniform(checker.lower, checker.upper, size=(3000, checker.dimension))
    P = np.ascontiguousarray(q[kernels.gaps(q, sc, 1e-9, False) > 0][:60])
    ii, jj = np.triu_indices(len(P), 1)
    data = kernels.point_data(P, sc)
    status = [
        kernels.segments(P, ii, jj, *data, checker.weights, sc, True, 0.05, 20000, r) for r in (1.0, 0.5)
    ]
    np.testing.assert_array_equal(status[0] > 0, status[1] > 0)
    assert 0 < np.mean(status[0] > 0) < 1
    assert np.abs(status[0]).sum() != np.abs(status[1]).sum()  # it did take another path


def _assert_same_segments(checker, q, sc, bare):
    """The segments between the first 60 free points of ``q`` are free under scene
    tuple ``sc`` exactly where they are under ``bare`` (and some are, some are not)."""
    P = np.ascontiguousarray(q[kernels.gaps(q, sc, 1e-9, False) > 0][:60])
    ii, jj = np.triu_indices(len(P), 1)
    out = []
    for s in (sc, bare):
        data = kernels.point_data(P, s)
        out.append(kernels.segments(P, ii, jj, *data, checker.weights, s, True, 0.05, 20000, 1.0) > 0)
    np.testing.assert_array_equal(out[0], out[1])
    assert 0 < out[0].mean() < 1


@pytest.mark.parametrize("name", ["ur3_shelf", "iiwa7_shelves"])
def test_obstacle_fields_are_lower_bounds_and_upper_fields_upper_bounds(name, cache):
    """Every unit's field value is at most the distance from any point of its cell to
    the unit's checked obstacles, its upper field value at least (random points in
    random cells, exact distances)."""
    checker = _checker(name, cache)
    sc = checker.scene
    off, lo, inv, n, val = sc[37:42]
    up = sc[44]
    units = np.flatnonzero(off >= 0)
    assert units.size > 0
    rng = np.random.default_rng(14)
    for u in units:
        obs = np.unique(sc[23][(sc[21] == 0) & (sc[22] == u)])
        cells = rng.integers(0, n, size=(4000, 3))
        x = np.ascontiguousarray(lo + (cells + rng.uniform(0, 1, size=cells.shape)) / inv)
        exact = kernels.obstacle_distance(x, sc, obs.astype(np.int64))
        idx = off[u] + (cells[:, 0] * n[1] + cells[:, 1]) * n[2] + cells[:, 2]
        field = val[idx]
        assert np.all(field <= exact), f"{name}: unit {u} field above the distance"
        assert np.all(up[idx] >= exact), f"{name}: unit {u} upper field below the distance"
        assert np.mean(exact - field) < 0.1 and np.mean(up[idx] - exact) < 0.1  # and not vacuous


@pytest.mark.parametrize("name", ["ur3_shelf", "iiwa7_shelves"])
def test_near_masks_name_every_obstacle_a_unit_can_reach_from_its_cell(name, cache):
    """An obstacle left out of a field cell's near mask is farther than every unit of the
    grid can reach from any point of the cell (its bounding radius, its largest padding
    and the slack); and the masks leave out most obstacles where the field does not
    clear the unit (random points in random cells, exact distances)."""
    checker = _checker(name, cache)
    sc = checker.scene
    off, lo, inv, n, val, near = *sc[37:42], sc[45]
    rng = np.random.default_rng(16)
    skipped = []
    for o in np.unique(off[off >= 0]):
        units = np.flatnonzero(off == o)
        obs = np.unique(sc[23][(sc[21] == 0) & (sc[22] == units[0])])
        reach = max(sc[13][u] + sc[24][(sc[21] == 0) & (sc[22] == u)].max() for u in units)
        cells = rng.integers(0, n, size=(4000, 3))
        x = np.ascontiguousarray(lo + (cells + rng.uniform(0, 1, size=cells.shape)) / inv)
        idx = o + (cells[:, 0] * n[1] + cells[:, 1]) * n[2] + cells[:, 2]
        close = val[idx] < reach  # the field does not clear every unit of the grid here
        for i, b in enumerate(obs):
            bit = (near[idx, i // layout.NEAR_BITS] >> (i % layout.NEAR_BITS)) & 1
            d = kernels.obstacle_distance(x, sc, np.array([b], dtype=np.int64))
            assert np.all(d[bit == 0] >= reach + layout.NEAR_SLACK), (
                f"{name}: obstacle {b} left out of a mask"
            )
            skipped.append(bit[close] == 0)
    assert np.mean(np.concatenate(skipped)) > 0.5


def test_upper_tables_start_from_the_deepest_collision_at_the_cell_centre(cache):
    """A table's colliding cell keeps the exact (deepest) gap at its centre, not the first
    collision found, so its upper bound can prove the cell colliding (iiwa7)."""
    checker = _checker("iiwa7_shelves", cache)
    sc = checker.scene
    upper_checks = np.flatnonzero(sc[42][:, 0] >= 0)
    assert upper_checks.size > 0
    for k in upper_checks:
        J, N = sc[31][k][sc[31][k] >= 0], int(sc[34][k, 0])
        v = layout._cell_bounds(sc, k, J, N, checker.lower, checker.upper, cache)
        q = layout.cell_centres(J, N, checker.lower, checker.upper)
        hit = np.flatnonzero(v <= 0.0)
        assert hit.size > 0
        exact = kernels.gaps(q[hit], single_check(sc, k), layout._TABLE_CAP, True)
        np.testing.assert_array_equal(v[hit], exact)


def test_fields_change_no_answer(cache):
    """The same points are free, the same clearances found and the same segments free
    with and without the obstacle fields (iiwa7)."""
    checker = _checker("iiwa7_shelves", cache)
    sc = checker.scene
    bare = sc[:37] + layout._no_fields(len(sc[0])) + layout._no_upper(len(sc[21]))  # the same tuple type
    rng = np.random.default_rng(15)
    q = rng.uniform(checker.lower, checker.upper, size=(3000, checker.dimension))
    np.testing.assert_array_equal(
        kernels.gaps(q, sc, 1e-9, False) > 0, kernels.gaps(q, bare, 1e-9, False) > 0
    )
    np.testing.assert_allclose(
        kernels.gaps(q, sc, np.inf, True), kernels.gaps(q, bare, np.inf, True), rtol=0, atol=1e-12
    )
    _assert_same_segments(checker, q, sc, bare)
