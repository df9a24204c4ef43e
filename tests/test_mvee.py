"""The ``mvee`` ellipsoid backend (vcc_ellipsoids): known ellipsoids, solvers agree,
degenerate cliques, recentring."""

from __future__ import annotations

import itertools
from types import SimpleNamespace

import numpy as np
import pytest

from vcc_ellipsoids import (
    MinVolumeEllipsoid,
    MinVolumeEllipsoidParams,
    cvxpy_mvee,
    khachiyan_mvee,
    mvee,
)
from vcc_pipeline import CollisionChecker, Ellipsoid, RunContext, StageError


class BallChecker(CollisionChecker):
    """A box with an optional ball obstacle."""

    def __init__(self, n=2, center=None, radius=0.0, lo=-10.0, hi=10.0):
        super().__init__()
        self.lower, self.upper = np.full(n, lo), np.full(n, hi)
        self.center = np.zeros(n) if center is None else np.asarray(center, dtype=float)
        self.radius = radius

    def _points_free(self, points):
        return np.linalg.norm(points - self.center, axis=1) > self.radius


def make_ctx(checker):
    config = SimpleNamespace(seed=0, coverage_threshold=0.9, stages={})
    return RunContext(config=config, checker=checker)


def quad(points, center, matrix):
    d = np.atleast_2d(points) - center
    return np.einsum("ij,jk,ik->i", d, matrix, d)


def log_volume(matrix):
    return -0.5 * np.linalg.slogdet(matrix)[1]


def rotation(n, seed):
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(n, n)))
    return q


def assert_spd_containing(center, matrix, points):
    assert np.all(np.isfinite(center)) and np.all(np.isfinite(matrix))
    np.testing.assert_array_equal(matrix, matrix.T)
    assert np.linalg.eigvalsh(matrix).min() > 0
    np.linalg.cholesky(matrix)
    assert np.all(quad(points, center, matrix) <= 1.0 + 1e-9)


# -- known ellipsoids --------------------------------------------------------------------
@pytest.mark.parametrize("solver", ["khachiyan", "cvxpy"])
def test_points_on_an_ellipse_recover_it(solver):
    rot = rotation(2, 0)
    axes = np.array([3.0, 0.5])
    c0 = np.array([1.0, -2.0])
    theta = np.linspace(0, 2 * np.pi, 13)[:-1]
    pts = c0 + (np.c_[np.cos(theta), np.sin(theta)] * axes) @ rot.T
    e0 = rot @ np.diag(1 / axes**2) @ rot.T
    center, matrix, info = mvee(pts, solver=solver)
    assert info["rank"] == 2 and info["converged"]
    np.testing.assert_allclose(center, c0, atol=1e-5)
    np.testing.assert_allclose(matrix, e0, rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize("n", [2, 3, 4])
def test_box_vertices_give_sqrt_n_half_widths(n):
    half = np.array([0.5, 2.0, 1.0, 3.0])[:n]
    c0 = np.arange(n, dtype=float)
    pts = c0 + np.array(list(itertools.product([-1.0, 1.0], repeat=n))) * half
    center, matrix, _ = mvee(pts)
    np.testing.assert_allclose(center, c0, atol=1e-6)
    np.testing.assert_allclose(matrix, np.diag(1.0 / (n * half**2)), rtol=1e-5, atol=1e-6)
    # Interior points change nothing.
    inner = c0 + np.random.default_rng(n).uniform(-0.5, 0.5, size=(30, n)) * half
    center2, matrix2, _ = mvee(np.vstack([inner, pts]))
    np.testing.assert_allclose(matrix2, matrix, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("dim,m,seed", [(2, 15, 0), (3, 40, 1), (5, 60, 2), (7, 80, 3)])
def test_khachiyan_and_cvxpy_agree(dim, m, seed):
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(m, dim)) * rng.uniform(0.3, 3.0, size=dim) @ rotation(dim, seed)
    pts += rng.normal(size=dim)
    ck, ek, info_k = mvee(pts, solver="khachiyan")
    cc, ec, info_c = mvee(pts, solver="cvxpy")
    assert info_k["converged"] and info_c["status"] == "optimal"
    assert abs(np.exp(log_volume(ek) - log_volume(ec)) - 1.0) < 1e-4
    scale = np.abs(pts - pts.mean(0)).max()
    np.testing.assert_allclose(ck, cc, atol=1e-4 * scale)
    for c, e in ((ck, ek), (cc, ec)):
        assert_spd_containing(c, e, pts)
        assert quad(pts, c, e).max() == pytest.approx(1.0, abs=1e-9)  # tight


def test_khachiyan_is_near_optimal_and_reports_weights():
    pts = np.random.default_rng(5).normal(size=(50, 3))
    res = khachiyan_mvee(pts, tolerance=1e-9)
    assert res.converged and res.iterations > 0
    assert res.weights.sum() == pytest.approx(1.0) and np.all(res.weights >= 0)
    # The optimal ellipsoid touches its support points.
    support = res.weights > 1e-6
    np.testing.assert_allclose(quad(pts[support], res.center, res.matrix), 1.0, atol=1e-6)
    c2, e2, status = cvxpy_mvee(pts)
    assert status == "optimal"
    assert log_volume(res.matrix) - log_volume(e2) == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("dim", [3, 7])
def test_many_points_near_the_boundary_converge_fast(dim):
    # Khachiyan alone needs thousands of iterations here; the Newton polish a few.
    rng = np.random.default_rng(dim)
    pts = rng.normal(size=(150, dim))
    pts *= rng.uniform(0.97, 1.0, size=(150, 1)) / np.linalg.norm(pts, axis=1, keepdims=True)
    pts *= rng.uniform(0.5, 2.0, size=dim)
    res = khachiyan_mvee(pts)
    assert res.converged and res.iterations < 1000, res.iterations
    _, e2, status = cvxpy_mvee(pts)
    assert status == "optimal"
    assert abs(log_volume(res.matrix) - log_volume(e2)) < 1e-5


def test_iteration_cap_still_contains():
    pts = np.random.default_rng(6).normal(size=(200, 4))
    res = khachiyan_mvee(pts, tolerance=1e-12, max_iterations=5)
    assert not res.converged
    assert np.all(quad(pts, res.center, res.matrix) <= 1 + 1e-9)


# -- degenerate cliques -------------------------------------------------------------------
DEGENERATE = {
    "single point": np.array([[0.3, -1.0, 2.0]]),
    "duplicates": np.tile([[0.3, -1.0, 2.0]], (6, 1)),
    "two points": np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 2.0]]),
    "collinear 2-D": np.outer(np.linspace(-1, 2, 9), [1.0, 1.0]) + [0.5, 0.0],
    "collinear 3-D": np.outer(np.linspace(0, 1, 7), [1.0, 2.0, 3.0]) + 1.0,
    "collinear with duplicates": np.repeat(np.outer(np.linspace(0, 1, 4), [0, 0, 1.0]), 3, 0),
    "triangle in 3-D": np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]),
    "coplanar 3-D": np.c_[np.random.default_rng(0).random((25, 2)), np.zeros(25)] @ rotation(3, 1).T,
    "coplanar 3-D with 1e-13 noise": np.c_[
        np.random.default_rng(0).random((25, 2)), 1e-13 * np.random.default_rng(1).random(25)
    ],
    "planar in 4-D, 3 dims": np.c_[np.random.default_rng(2).random((12, 3)), np.ones(12)],
    "fewer points than n+1 in 5-D": np.random.default_rng(3).random((4, 5)),
}


@pytest.mark.parametrize("name", list(DEGENERATE))
@pytest.mark.parametrize("solver", ["khachiyan", "cvxpy"])
def test_degenerate_cliques_give_finite_spd_containing_ellipsoids(name, solver):
    pts = DEGENERATE[name]
    center, matrix, info = mvee(pts, solver=solver)
    assert_spd_containing(center, matrix, pts)
    assert info["rank"] < pts.shape[1]
    # The centre stays in the points' affine hull (it is the hull's MVEE centre).
    hull_dirs = (pts - pts[0]).T
    offset = center - pts[0]
    coef = np.linalg.lstsq(hull_dirs, offset, rcond=None)[0]
    assert np.linalg.norm(offset - hull_dirs @ coef) < 1e-8


def test_degenerate_radius_and_floor():
    # A segment of half-length 2 along x in 3-D: semi-axes 2, and 0.01 * 2 across.
    pts = np.array([[-2.0, 1.0, 1.0], [0.0, 1.0, 1.0], [2.0, 1.0, 1.0]])
    center, matrix, _ = mvee(pts)
    np.testing.assert_allclose(center, [0.0, 1.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(matrix, np.diag([1 / 4, 1 / 0.02**2, 1 / 0.02**2]), rtol=1e-9)
    _, matrix, _ = mvee(pts, degenerate_radius=0.1)
    np.testing.assert_allclose(np.sort(1 / np.sqrt(np.linalg.eigvalsh(matrix))), [0.2, 0.2, 2.0])
    # A single point: the ball of radius min_radius.
    center, matrix, _ = mvee(np.array([[1.0, 2.0]]), min_radius=1e-3)
    np.testing.assert_allclose(center, [1.0, 2.0])
    np.testing.assert_allclose(matrix, np.eye(2) * 1e6)


def test_thin_but_full_dimensional_clique_is_well_conditioned():
    rng = np.random.default_rng(4)
    pts = np.c_[rng.random((40, 2)), 1e-7 * rng.random(40)] @ rotation(3, 5).T
    center, matrix, _ = mvee(pts)
    assert_spd_containing(center, matrix, pts)
    assert np.linalg.cond(matrix) <= 1.0001 / 0.01**2


# -- the backend -----------------------------------------------------------------------
def test_fit_one_ellipsoid_per_clique_in_order():
    rng = np.random.default_rng(7)
    points = rng.uniform(-5, 5, size=(60, 3))
    cliques = [np.arange(0, 20), np.arange(20, 45), np.array([50]), np.array([45, 46])]
    ctx = make_ctx(BallChecker(n=3))
    ells = MinVolumeEllipsoid(MinVolumeEllipsoidParams()).fit(ctx, points, cliques)
    assert len(ells) == len(cliques)
    for ell, clique in zip(ells, cliques):
        assert isinstance(ell, Ellipsoid)
        np.testing.assert_array_equal(ell.clique, clique)
        assert_spd_containing(ell.center, ell.matrix, points[clique])
        assert ell.contains(points[clique]).all()
    assert ctx.warnings == []


def test_fit_with_cvxpy_matches_khachiyan():
    rng = np.random.default_rng(8)
    points = rng.normal(size=(40, 3))
    cliques = [np.arange(0, 20), np.arange(20, 40)]
    ctx = make_ctx(BallChecker(n=3))
    a = MinVolumeEllipsoid(MinVolumeEllipsoidParams()).fit(ctx, points, cliques)
    b = MinVolumeEllipsoid(MinVolumeEllipsoidParams(solver="cvxpy")).fit(ctx, points, cliques)
    for x, y in zip(a, b):
        assert abs(np.exp(log_volume(x.matrix) - log_volume(y.matrix)) - 1) < 1e-4


def test_colliding_centre_moves_to_nearest_clique_point_in_metric():
    # Points on a stretched ring (semi-axes 4 and 1) around a ball obstacle at the
    # origin, and two inner points: (0, 0.8) is nearer in Euclidean distance, (2.5, 0)
    # in the ellipse's metric ((2.5/4)^2 < 0.8^2).
    theta = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    ring = np.c_[4.0 * np.cos(theta), 1.0 * np.sin(theta)]
    points = np.vstack([ring, [[0.0, 0.8], [2.5, 0.0]]])
    clique = np.arange(points.shape[0])
    checker = BallChecker(n=2, radius=0.5)
    keep = MinVolumeEllipsoid(MinVolumeEllipsoidParams(recenter=False)).fit(
        make_ctx(checker), points, [clique]
    )[0]
    assert not checker.check_points(keep.center)[0]
    moved = MinVolumeEllipsoid(MinVolumeEllipsoidParams()).fit(make_ctx(checker), points, [clique])[0]
    np.testing.assert_array_equal(moved.matrix, keep.matrix)  # E kept
    assert checker.check_points(moved.center)[0]
    dist = quad(points, keep.center, keep.matrix)
    np.testing.assert_array_equal(moved.center, points[np.argmin(dist)])
    assert np.argmin(dist) == 17


def test_free_centre_is_kept():
    pts = np.array([[1.0, 1.0], [2.0, 1.0], [1.0, 2.0], [2.0, 2.0]])
    checker = BallChecker(n=2, center=(-5.0, -5.0), radius=1.0)
    (ell,) = MinVolumeEllipsoid(MinVolumeEllipsoidParams()).fit(make_ctx(checker), pts, [np.arange(4)])
    np.testing.assert_allclose(ell.center, [1.5, 1.5], atol=1e-7)


def test_bad_input_raises_stage_error():
    ctx = make_ctx(BallChecker(n=2))
    backend = MinVolumeEllipsoid(MinVolumeEllipsoidParams())
    with pytest.raises(StageError, match="empty"):
        backend.fit(ctx, np.zeros((3, 2)), [np.zeros(0, dtype=int)])
    with pytest.raises(StageError, match="NaN"):
        backend.fit(ctx, np.array([[np.nan, 0.0], [1.0, 1.0]]), [np.arange(2)])
    assert backend.fit(ctx, np.zeros((3, 2)), []) == []


def test_plugin_declares_mvee():
    from vcc_ellipsoids import plugin

    specs = {s.name: s for s in plugin.vcc_register_backends()}
    assert set(specs) == {"mvee", "sphere"}
    spec = specs["mvee"]
    assert (spec.stage, spec.name) == ("ellipsoid", "mvee")
    params = spec.params()
    assert params.solver == "khachiyan" and spec.factory(params).params is params
