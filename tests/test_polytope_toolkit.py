"""The core H-polytope toolkit (``vcc_pipeline.polytope``)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import beta, binomtest

from vcc_pipeline import polytope as P


def box(lower, upper):
    n = len(lower)
    return np.vstack([np.eye(n), -np.eye(n)]), np.r_[np.asarray(upper, float), -np.asarray(lower, float)]


def simplex(n):
    """{x >= 0, sum x <= 1}."""
    return np.vstack([-np.eye(n), np.ones((1, n))]), np.r_[np.zeros(n), 1.0]


# -- Chebyshev centre -------------------------------------------------------------------
def test_chebyshev_center_of_a_box():
    A, b = box([0, 0, 0], [4, 2, 6])
    center, radius = P.chebyshev_center(A, b)
    assert radius == pytest.approx(1.0)
    # the ball of radius 1 touches both faces of the short axis only
    assert center[1] == pytest.approx(1.0)
    assert np.all(P.contains(A, b - radius, center[None, :], tol=1e-9))


def test_chebyshev_center_of_a_simplex():
    # 2-D unit simplex: the incircle of the right triangle with legs 1 has r = 1 / (2 + sqrt 2)
    A, b = simplex(2)
    center, radius = P.chebyshev_center(A, b)
    r = 1.0 / (2.0 + np.sqrt(2.0))
    assert radius == pytest.approx(r)
    np.testing.assert_allclose(center, [r, r])
    # the norm of each row counts: the same simplex with a scaled row has the same ball
    A2 = A.copy()
    A2[-1] *= 3.0
    c2, r2 = P.chebyshev_center(A2, np.r_[b[:-1], 3.0])
    assert r2 == pytest.approx(r) and np.allclose(c2, center)


def test_chebyshev_center_within_a_box():
    # a half-plane alone is unbounded (no optimum); inside a box the ball is the box's
    A = np.array([[1.0, 0.0]])
    b = np.array([1.0])
    assert P.chebyshev_center(A, b) is None
    center, radius = P.chebyshev_center(A, b, box=(np.array([-3.0, -1.0]), np.array([3.0, 1.0])))
    assert radius == pytest.approx(1.0)
    assert center[0] <= 0.0 + 1e-9 and center[1] == pytest.approx(0.0)
    # the half-plane cuts a thinner box than the ball of the box: x <= -2 leaves [-3, -2]
    center, radius = P.chebyshev_center(
        np.array([[1.0, 0.0]]), np.array([-2.0]), box=(np.array([-3.0, -1.0]), np.array([3.0, 1.0]))
    )
    assert radius == pytest.approx(0.5) and center[0] == pytest.approx(-2.5)


def test_chebyshev_center_of_empty_flat_and_capped():
    A, b = box([0, 0], [1, 1])
    empty_b = np.r_[-1.0, 1.0, 0.0, 0.0]  # x <= -1 and x >= 0
    assert P.chebyshev_center(A, empty_b) is None
    # without the sign constraint the LP finds the least violating point: radius -1/2
    center, radius = P.chebyshev_center(A, empty_b, radius_bounds=(None, None))
    assert radius == pytest.approx(-0.5) and center[0] == pytest.approx(-0.5)
    flat = P.chebyshev_center(A, np.r_[0.0, 1.0, 0.0, 0.0])  # 0 <= x <= 0
    assert flat is not None and flat[1] == pytest.approx(0.0, abs=1e-12)
    # a cap on the radius keeps the LP bounded for an unbounded set
    center, radius = P.chebyshev_center(np.array([[1.0, 0.0]]), np.array([0.0]), radius_bounds=(None, 1.0))
    assert radius == pytest.approx(1.0) and center[0] <= -1.0 + 1e-9


def test_unit_rows_is_the_same_lp_for_unit_rows():
    A, b = simplex(3)
    A = A / np.linalg.norm(A, axis=1, keepdims=True)
    b = b / np.linalg.norm(simplex(3)[0], axis=1)
    c1, r1 = P.chebyshev_center(A, b)
    c2, r2 = P.chebyshev_center(A, b, unit_rows=True)
    assert r1 == pytest.approx(r2) and np.allclose(c1, c2)


# -- containment, intersection, boundedness ---------------------------------------------
def test_contains_and_intersection():
    A1, b1 = box([0, 0], [2, 2])
    A2, b2 = box([1, 1], [3, 3])
    A, b = P.intersection((A1, b1), (A2, b2))
    assert A.shape == (8, 2) and b.shape == (8,)
    pts = np.array([[1.5, 1.5], [0.5, 0.5], [2.5, 2.5], [2.0, 2.0], [2.0 + 1e-12, 1.5]])
    np.testing.assert_array_equal(P.contains(A, b, pts), [True, False, False, True, False])
    assert P.contains(A, b, pts, tol=1e-9)[-1]
    center, radius = P.chebyshev_center(A, b)
    assert radius == pytest.approx(0.5) and np.allclose(center, [1.5, 1.5])
    # disjoint boxes: an empty intersection
    assert P.chebyshev_center(*P.intersection((A1, b1), box([5, 5], [6, 6]))) is None
    with pytest.raises(ValueError, match="different dimensions"):
        P.intersection((A1, b1), box([0, 0, 0], [1, 1, 1]))


def test_region_contains_uses_the_toolkit():
    from vcc_pipeline import Region

    A, b = simplex(2)
    pts = np.random.default_rng(0).uniform(-0.5, 1.5, size=(200, 2))
    np.testing.assert_array_equal(Region(A, b).contains(pts), P.contains(A, b, pts))
    np.testing.assert_array_equal(P.contains(A, b, pts), (pts >= 0).all(axis=1) & (pts.sum(axis=1) <= 1))


def test_is_bounded():
    assert P.is_bounded(box([0, 0], [1, 1])[0])
    assert P.is_bounded(simplex(4)[0])
    assert not P.is_bounded(np.array([[1.0, 0.0], [-1.0, 0.0]]))  # a strip
    assert not P.is_bounded(np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]))  # a cone
    assert not P.is_bounded(-simplex(3)[0][:3])  # the positive orthant


# -- least distance ---------------------------------------------------------------------
def test_least_distance():
    # the point of {x >= 1, y >= 2} nearest to the origin is (1, 2)
    G = -np.eye(2)
    h = np.array([-1.0, -2.0])
    np.testing.assert_allclose(P.least_distance(G, h), [1.0, 2.0], atol=1e-12)
    # the origin inside: y = 0
    np.testing.assert_allclose(P.least_distance(*box([-1, -1], [1, 1])), [0.0, 0.0], atol=1e-12)
    # the half-plane x + y >= 2: (1, 1)
    np.testing.assert_allclose(P.least_distance(np.array([[-1.0, -1.0]]), np.array([-2.0])), [1.0, 1.0])
    # an empty set: None
    assert P.least_distance(np.array([[1.0, 0.0], [-1.0, 0.0]]), np.array([-1.0, -1.0])) is None


def test_least_distance_in_an_ellipsoid_metric():
    # nearest point of the half-plane x >= 2 to c = 0 in the metric diag(1, 4): (2, 0);
    # of the half-plane x + y >= 3: minimise x^2 + 4 y^2 on x + y = 3 -> (2.4, 0.6)
    E = np.diag([1.0, 4.0])
    L = np.linalg.cholesky(E)
    Linv_T = np.linalg.inv(L).T
    c = np.zeros(2)
    A = np.array([[-1.0, -1.0]])
    b = np.array([-3.0])
    y = P.least_distance(A @ Linv_T, b - A @ c)
    np.testing.assert_allclose(c + Linv_T @ y, [2.4, 0.6], atol=1e-12)


# -- hit-and-run ------------------------------------------------------------------------
def test_uniform_samples_in_a_box_are_inside_and_spread():
    A, b = box([0, -1, 2], [4, 1, 3])
    pts = P.uniform_samples(A, b, 6000, np.random.default_rng(1))
    assert pts.shape == (6000, 3)
    assert P.contains(A, b, pts, tol=1e-12).all()
    # the mean is the centroid within 6 standard errors of an independent sample's mean
    # (the chains' samples are correlated; thinning by n keeps that small)
    half = np.array([2.0, 1.0, 0.5])
    se = (2 * half / np.sqrt(12)) / np.sqrt(pts.shape[0])
    assert np.all(np.abs(pts.mean(axis=0) - [2.0, 0.0, 2.5]) < 6 * se)
    # uniform marginals: the variance of U(lo, hi) is (hi - lo)^2 / 12
    np.testing.assert_allclose(pts.var(axis=0), (2 * half) ** 2 / 12, rtol=0.08)
    # every eighth of the box gets about its share
    octant = ((pts > [2.0, 0.0, 2.5]) * [1, 2, 4]).sum(axis=1)
    assert np.bincount(octant, minlength=8).min() > 0.8 * 6000 / 8


def test_uniform_samples_in_a_simplex():
    A, b = simplex(2)
    pts = P.uniform_samples(A, b, 4000, np.random.default_rng(2))
    assert P.contains(A, b, pts, tol=1e-12).all()
    np.testing.assert_allclose(pts.mean(axis=0), [1 / 3, 1 / 3], atol=0.02)
    # the share below x + y = 1/2 is the area ratio 1/4
    assert np.mean(pts.sum(axis=1) <= 0.5) == pytest.approx(0.25, abs=0.03)


def test_hit_and_run_chains():
    A, b = box([0, 0], [1, 1])
    start = np.array([0.5, 0.5])
    x = P.hit_and_run(A, b, start, 30, np.random.default_rng(3), chains=500)
    assert x.shape == (500, 2) and P.contains(A, b, x, tol=1e-12).all()
    assert np.all(np.abs(x.mean(axis=0) - 0.5) < 0.05)
    assert P.hit_and_run(A, b, start, 0, np.random.default_rng(3), chains=4).tolist() == [[0.5, 0.5]] * 4


def test_hit_and_run_is_deterministic_with_a_seed():
    A, b = simplex(3)
    one = P.uniform_samples(A, b, 300, np.random.default_rng(7))
    two = P.uniform_samples(A, b, 300, np.random.default_rng(7))
    other = P.uniform_samples(A, b, 300, np.random.default_rng(8))
    assert np.array_equal(one, two) and not np.array_equal(one, other)
    start = np.full(3, 0.1)
    assert np.array_equal(
        P.hit_and_run(A, b, start, 5, np.random.default_rng(7), chains=9),
        P.hit_and_run(A, b, start, 5, np.random.default_rng(7), chains=9),
    )


def test_hit_and_run_refuses_bad_polytopes():
    # a half-plane: every chord is a ray
    with pytest.raises(ValueError, match="the region is unbounded"):
        P.hit_and_run(np.array([[1.0, 0.0]]), np.ones(1), np.zeros(2), 3, np.random.default_rng(0), chains=2)
    Ab, bb = box([0, 0], [1, 1])
    with pytest.raises(ValueError, match="empty or has no interior"):
        P.uniform_samples(Ab, np.r_[0.0, 1.0, 0.0, 0.0], 10, np.random.default_rng(0))  # flat
    with pytest.raises(ValueError, match="empty or has no interior"):
        P.uniform_samples(Ab, np.r_[-1.0, 1.0, 0.0, 0.0], 10, np.random.default_rng(0))  # empty


# -- Clopper-Pearson --------------------------------------------------------------------
@pytest.mark.parametrize("k, n", [(0, 20), (3, 20), (17, 20), (20, 20), (412, 1000)])
def test_two_sided_clopper_pearson_matches_scipy(k, n):
    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="exact")
    lo, hi = P.clopper_pearson(k, n, 0.95)
    assert lo == pytest.approx(ci.low, abs=1e-12) and hi == pytest.approx(ci.high, abs=1e-12)


def test_one_sided_clopper_pearson():
    # by definition: P(X >= k | p = lower) = alpha and P(X <= k | p = upper) = alpha
    from scipy.stats import binom

    k, n, conf = 7, 50, 0.9
    lower = P.clopper_pearson_lower(k, n, conf)
    upper = P.clopper_pearson_upper(k, n, conf)
    assert binom.sf(k - 1, n, lower) == pytest.approx(0.1, rel=1e-9)
    assert binom.cdf(k, n, upper) == pytest.approx(0.1, rel=1e-9)
    assert lower == pytest.approx(beta.ppf(0.1, 7, 44)) and upper == pytest.approx(beta.ppf(0.9, 8, 43))
    # hand-computed edges: no failure in n trials -> lower = alpha^(1/n); none seen -> 1 - alpha^(1/n)
    assert P.clopper_pearson_lower(n, n, conf) == pytest.approx(0.1 ** (1 / n))
    assert P.clopper_pearson_upper(0, n, conf) == pytest.approx(1 - 0.1 ** (1 / n))
    assert P.clopper_pearson_lower(0, n, conf) == 0.0 and P.clopper_pearson_upper(n, n, conf) == 1.0
    assert P.clopper_pearson_lower(3, 0, conf) == 0.0 and P.clopper_pearson_upper(0, 0, conf) == 1.0


def test_sampling_re_exports_the_same_bounds():
    from vcc_pipeline import sampling

    assert sampling.clopper_pearson is P.clopper_pearson
    assert sampling.clopper_pearson_lower is P.clopper_pearson_lower
    assert sampling.clopper_pearson_upper is P.clopper_pearson_upper
