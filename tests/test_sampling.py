"""The ``uniform`` sampler and the ``monte-carlo`` coverage backend (vcc_sampling)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from scipy.stats import binom

import vcc_pipeline
from vcc_pipeline import CollisionChecker, Region, RunContext, StageError
from vcc_pipeline.params import parse_params
from vcc_sampling import (
    MonteCarloCoverage,
    MonteCarloCoverageParams,
    UniformSampler,
    UniformSamplerParams,
    clopper_pearson_lower,
)


class DiscChecker(CollisionChecker):
    """[0, 1]^2 with a disc obstacle (radius 0 means an empty scene)."""

    def __init__(self, center=(0.5, 0.5), radius=0.2, lower=(0.0, 0.0), upper=(1.0, 1.0)):
        super().__init__()
        self.lower = np.array(lower, dtype=float)
        self.upper = np.array(upper, dtype=float)
        self.center = np.array(center, dtype=float)
        self.radius = radius

    def _points_free(self, points):
        return np.linalg.norm(points - self.center, axis=1) > self.radius

    def _segments_free(self, starts, ends):
        d = ends - starts
        dd = np.maximum(np.einsum("ij,ij->i", d, d), 1e-300)
        t = np.clip(np.einsum("ij,ij->i", self.center - starts, d) / dd, 0.0, 1.0)
        closest = starts + t[:, None] * d
        return np.linalg.norm(closest - self.center, axis=1) > self.radius


class BlockedChecker(DiscChecker):
    """Everything in collision."""

    def _points_free(self, points):
        return np.zeros(points.shape[0], dtype=bool)


def make_ctx(checker, seed=0, alpha=0.5, iteration=0):
    config = SimpleNamespace(seed=seed, coverage_threshold=alpha, stages={})
    return RunContext(config=config, checker=checker, iteration=iteration)


def half_plane(x_max: float) -> Region:
    """The region x <= x_max (within the unit box)."""
    return Region(A=np.array([[1.0, 0.0]]), b=np.array([x_max]))


# -- sampler --------------------------------------------------------------------------
def test_sampler_points_free_bounded_outside_regions():
    checker = DiscChecker()
    ctx = make_ctx(checker)
    regions = [half_plane(0.3)]
    pts = UniformSampler(UniformSamplerParams(num_samples=400)).sample(ctx, regions)
    assert pts.shape == (400, 2) and pts.dtype == np.float64
    assert np.all(pts >= checker.lower) and np.all(pts <= checker.upper)
    assert np.all(np.linalg.norm(pts - checker.center, axis=1) > checker.radius)
    assert not vcc_pipeline.in_any_region(regions, pts).any()
    assert np.all(pts[:, 0] > 0.3)
    assert ctx.warnings == []
    # Uniform: the free uncovered area right of the disc centre is larger than left.
    assert 0.3 < np.mean(pts[:, 0] > 0.5) < 0.9


def test_sampler_deterministic_per_seed_and_iteration():
    sampler = UniformSampler(UniformSamplerParams(num_samples=200))
    a = sampler.sample(make_ctx(DiscChecker(), seed=4), [])
    b = sampler.sample(make_ctx(DiscChecker(), seed=4), [])
    c = sampler.sample(make_ctx(DiscChecker(), seed=5), [])
    d = sampler.sample(make_ctx(DiscChecker(), seed=4, iteration=1), [])
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert not np.array_equal(a, d)


def test_sampler_small_batches_same_distribution_contract():
    # Tiny batches exercise the adaptive loop; the result is still K valid points.
    checker = DiscChecker()
    ctx = make_ctx(checker)
    params = UniformSamplerParams(num_samples=50, max_batch=7)
    pts = UniformSampler(params).sample(ctx, [half_plane(0.5)])
    assert pts.shape == (50, 2)
    assert np.all(pts[:, 0] > 0.5)
    assert np.all(checker.check_points(pts))


def test_sampler_cap_warns_and_returns_what_it_found():
    # Only x > 0.999 is uncovered: about 0.1 % of the box.
    ctx = make_ctx(DiscChecker())
    params = UniformSamplerParams(num_samples=100, max_draws_factor=10)
    pts = UniformSampler(params).sample(ctx, [half_plane(0.999)])
    assert 0 <= pts.shape[0] < 100 and pts.shape[1] == 2
    assert np.all(pts[:, 0] > 0.999)
    assert len(ctx.warnings) == 1
    w = ctx.warnings[0]
    assert w.stage == "sampler" and "1000 draws" in w.message

    # Fully covered: no points at all, still a (0, n) float array.
    ctx = make_ctx(DiscChecker())
    pts = UniformSampler(params).sample(ctx, [half_plane(2.0)])
    assert pts.shape == (0, 2) and pts.dtype == np.float64
    assert len(ctx.warnings) == 1


def test_sampler_uses_batched_point_queries():
    checker = DiscChecker()
    calls = []
    original = checker._points_free
    checker._points_free = lambda p: (calls.append(p.shape[0]), original(p))[1]
    UniformSampler(UniformSamplerParams(num_samples=500)).sample(make_ctx(checker), [])
    assert len(calls) <= 3 and max(calls) >= 400


# -- coverage -------------------------------------------------------------------------
def test_coverage_half_plane_on_empty_scene():
    ctx = make_ctx(DiscChecker(radius=0.0), alpha=0.4)
    cov = MonteCarloCoverage(MonteCarloCoverageParams())
    est = cov.estimate(ctx, [half_plane(0.5)])
    assert est.num_samples == 5000
    assert abs(est.fraction - 0.5) < 0.03  # > 4 standard deviations
    assert est.fraction - 0.03 < est.lower_bound < est.fraction
    assert est.satisfied
    # Clopper-Pearson: P(X >= hits | p = lower bound) = 1 - confidence.
    hits = round(est.fraction * 5000)
    assert binom.sf(hits - 1, 5000, est.lower_bound) == pytest.approx(0.05, rel=1e-6)


def test_coverage_no_regions_and_full_cover():
    ctx = make_ctx(DiscChecker(), alpha=1.0)
    cov = MonteCarloCoverage(MonteCarloCoverageParams(num_samples=1000))
    est = cov.estimate(ctx, [])
    assert est.fraction == 0.0 and est.lower_bound == 0.0 and not est.satisfied
    est = cov.estimate(ctx, [half_plane(2.0)])
    assert est.fraction == 1.0 and est.satisfied
    # All 1000 hits: the bound is (1 - confidence)^(1/M).
    assert est.lower_bound == pytest.approx(0.05 ** (1 / 1000))


def test_coverage_stop_on_estimate_or_lower_bound():
    regions = [half_plane(0.5)]
    est = MonteCarloCoverage(MonteCarloCoverageParams()).estimate(make_ctx(DiscChecker(radius=0.0)), regions)
    alpha = (est.fraction + est.lower_bound) / 2  # between the bound and the estimate
    on_estimate = MonteCarloCoverage(MonteCarloCoverageParams(stop_on="estimate"))
    on_bound = MonteCarloCoverage(MonteCarloCoverageParams(stop_on="lower_bound"))
    ctx = make_ctx(DiscChecker(radius=0.0), alpha=alpha)
    assert on_estimate.estimate(ctx, regions).satisfied
    assert not on_bound.estimate(ctx, regions).satisfied
    ctx = make_ctx(DiscChecker(radius=0.0), alpha=est.lower_bound)
    assert on_bound.estimate(ctx, regions).satisfied  # value >= alpha


def test_coverage_samples_fixed_for_the_run_and_free():
    checker = DiscChecker()
    cov = MonteCarloCoverage(MonteCarloCoverageParams(num_samples=2000))
    ctx = make_ctx(checker, seed=1)
    cov.estimate(ctx, [])
    first = cov.samples(ctx).copy()
    ctx.iteration = 3  # later iterations reuse the same samples
    cov.estimate(ctx, [half_plane(0.5)])
    np.testing.assert_array_equal(cov.samples(ctx), first)
    assert np.all(checker.check_points(first))
    other = MonteCarloCoverage(MonteCarloCoverageParams(num_samples=2000))
    other.estimate(make_ctx(checker, seed=1, iteration=7), [])
    np.testing.assert_array_equal(other.samples(ctx), first)


def test_coverage_incremental_cache_matches_fresh_computation():
    ctx = make_ctx(DiscChecker())
    r1, r2 = half_plane(0.3), Region(A=np.array([[0.0, -1.0]]), b=np.array([-0.8]))
    params = MonteCarloCoverageParams(num_samples=3000)

    def fresh(regions):
        return MonteCarloCoverage(params).estimate(ctx, regions).fraction

    cov = MonteCarloCoverage(params)
    f1 = cov.estimate(ctx, [r1]).fraction
    f12 = cov.estimate(ctx, [r1, r2]).fraction
    assert f1 == fresh([r1]) and f12 == fresh([r1, r2]) and f12 > f1
    assert cov.estimate(ctx, [r1, r2]).fraction == f12  # nothing new
    # Not a growth of the previous list: recomputed.
    assert cov.estimate(ctx, [r2]).fraction == fresh([r2])
    assert cov.estimate(ctx, []).fraction == 0.0
    assert cov.estimate(ctx, [r2, r1]).fraction == f12


def test_coverage_raises_when_free_space_cannot_be_sampled():
    ctx = make_ctx(BlockedChecker())
    cov = MonteCarloCoverage(MonteCarloCoverageParams(num_samples=100, max_draws_factor=5))
    with pytest.raises(StageError, match="monte-carlo.*collision-free samples"):
        cov.estimate(ctx, [])


def test_clopper_pearson_edges():
    assert clopper_pearson_lower(0, 10, 0.95) == 0.0
    assert clopper_pearson_lower(5, 0, 0.95) == 0.0
    assert clopper_pearson_lower(10, 10, 0.95) == pytest.approx(0.05**0.1)
    assert clopper_pearson_lower(50, 100, 0.99) < clopper_pearson_lower(50, 100, 0.9) < 0.5


# -- registration ---------------------------------------------------------------------
def test_plugin_declares_backends_with_valid_defaults(tmp_path):
    from vcc_sampling import plugin

    specs = {(b.stage, b.name): b for b in plugin.vcc_register_backends()}
    assert set(specs) == {("sampler", "uniform"), ("coverage", "monte-carlo")}
    for spec in specs.values():
        params = parse_params(spec.params, {}, file=None, section=spec.stage, base_dir=tmp_path)
        assert spec.factory(params).params == params
    params = parse_params(
        specs[("coverage", "monte-carlo")].params,
        {"stop_on": "lower_bound", "num_samples": 10},
        file=None,
        section="coverage",
        base_dir=tmp_path,
    )
    assert params.stop_on == "lower_bound" and params.num_samples == 10
    with pytest.raises(vcc_pipeline.ConfigError):
        parse_params(
            specs[("coverage", "monte-carlo")].params,
            {"stop_on": "bound"},
            file=None,
            section="coverage",
            base_dir=tmp_path,
        )
    with pytest.raises(vcc_pipeline.ConfigError):
        parse_params(
            specs[("sampler", "uniform")].params,
            {"num_samples": 0},
            file=None,
            section="sampler",
            base_dir=tmp_path,
        )
