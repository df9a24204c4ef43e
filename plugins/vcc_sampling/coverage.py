"""Coverage ``monte-carlo``: the share of M fixed free samples inside the regions.

Alpha means coverage of the real free space: when the run's visibility checker is
conservative (its backend names an exact counterpart, ``Backend.exact_view``, e.g.
``spheres`` -> ``drake``), the samples are drawn and labelled with that exact view by
default (``checker = "exact"``); ``checker = "run"`` uses the run's own checker. With
exact samples the backend also measures the share of the real free space the run's
checker gives up (:meth:`MonteCarloCoverage.free_space_loss`, ``summary.json``'s
``free_space_loss``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from vcc_pipeline import ConfigError, CoverageEstimate, Region, StageError, in_any_region, param
from vcc_pipeline.sampling import clopper_pearson, clopper_pearson_lower, draw_free_points

__all__ = ["MonteCarloCoverage", "MonteCarloCoverageParams", "clopper_pearson_lower"]


@dataclass(frozen=True)
class MonteCarloCoverageParams:
    num_samples: int = param(5000, "M: free samples drawn once per run", ge=1)
    confidence: float = param(
        0.95, "confidence level of the one-sided Clopper-Pearson lower bound", gt=0, lt=1
    )
    stop_on: Literal["estimate", "lower_bound"] = param(
        "estimate", "which value is compared with coverage_threshold (alpha)"
    )
    max_draws_factor: float = param(
        1000.0,
        "cap on uniform draws when collecting the M free samples, as a multiple of M; "
        "hitting it is a stage error (C-free too small to sample uniformly)",
        ge=1,
    )
    checker: Literal["exact", "run"] = param(
        "exact",
        "which checker draws and labels the samples: exact: the exact geometry where the "
        "run's visibility checker is conservative (spheres -> drake; the run's checker "
        "where it is exact itself); run: always the run's own checker",
    )


#: Confidence of the two-sided interval of ``free_space_loss``.
LOSS_CONFIDENCE = 0.95


@dataclass
class _CoveredSoFar:
    """Which of the run's samples the regions seen so far cover (kept per run)."""

    covered: np.ndarray
    seen: list[Region]


class MonteCarloCoverage:
    """Fraction of M free samples (fixed for the run) inside the union of regions.

    The samples come from ``ctx.run_rng("coverage")`` on the first call of a run and are
    reused (``ctx.memo``); which samples are covered is kept per run too and updated
    with the new regions only, as long as the regions list grows by appending
    (otherwise it is recomputed).
    """

    def __init__(self, params: MonteCarloCoverageParams) -> None:
        self.params = params

    def coverage_checker(self, ctx):
        """The checker that draws and labels the samples (``checker`` parameter; with
        ``pipeline.sample_clearance``, only points that clear the geometry by it)."""
        return ctx.sampling_checker(ctx.exact_checker() if self.params.checker == "exact" else ctx.checker)

    def check_inputs(self, ctx) -> None:
        """With ``checker = "exact"`` and a conservative run checker, build the exact
        view now, so a missing library is an input error before any work (and the
        padded scene of ``pipeline.sample_clearance``, so a scene without padding is)."""
        name = ctx.exact_view_name
        if self.params.checker == "exact" and name is not None:
            registered = ctx.config.choice("visibility", name).registered.spec
            if registered.missing_modules():
                raise ConfigError(
                    f"the run's visibility checker ({ctx.config.stages['visibility'].backend!r}) is "
                    f"conservative; coverage is measured with its exact counterpart {name!r}, "
                    f"which needs {', '.join(registered.missing_modules())}: "
                    f"{registered.install_hint()}, or set coverage.checker = 'run'",
                    file=ctx.config.source,
                    key="coverage.checker",
                    value=self.params.checker,
                    allowed=["exact", "run"],
                )
        self.coverage_checker(ctx)

    def samples(self, ctx) -> np.ndarray:
        """The run's M free coverage samples (drawn on first use)."""
        return ctx.memo(("monte-carlo-samples", self.params), lambda: self._draw(ctx))

    def free_space_loss(self, ctx) -> dict | None:
        """Among the samples (free for the exact geometry), the share the run's checker
        calls colliding, with its two-sided interval; None when the samples are not
        exact ones that differ from the run's checker (an exact run checker, or
        ``checker = "run"``)."""
        name = ctx.exact_view_name
        if name is None or self.params.checker != "exact":
            return None
        return ctx.memo(("monte-carlo-loss", self.params), lambda: self._loss(ctx, name))

    def _loss(self, ctx, name: str) -> dict:
        samples = self.samples(ctx)
        m = int(samples.shape[0])
        lost = int((~ctx.checker.check_points(samples)).sum())
        lo, hi = clopper_pearson(lost, m, LOSS_CONFIDENCE)
        return {
            "fraction": lost / m,
            "interval": [lo, hi],
            "confidence": LOSS_CONFIDENCE,
            "num_samples": m,
            "exact_checker": name,
            "run_checker": ctx.config.stages["visibility"].backend,
        }

    def _warn_if_out_of_reach(self, ctx) -> None:
        loss = self.free_space_loss(ctx)
        if loss is None or ctx.coverage_threshold <= 1.0 - loss["fraction"]:
            return
        ctx.warn(
            "coverage",
            f"the {loss['run_checker']!r} checker calls {loss['fraction']:.1%} of the "
            f"exact free space colliding, so regions that stay in its free space cover at "
            f"most about {1 - loss['fraction']:.1%}: alpha {ctx.coverage_threshold} may be "
            "out of reach (inflators on the exact geometry, e.g. iris-np, are not bound by it)",
        )

    def _draw(self, ctx) -> np.ndarray:
        m = self.params.num_samples
        max_draws = max(m, int(np.ceil(self.params.max_draws_factor * m)))
        pts, draws = draw_free_points(
            self.coverage_checker(ctx),
            ctx.run_rng("coverage"),
            m,
            max_draws,
            progress=lambda found, n: ctx.progress("coverage", found, m, f"free ({n:,} draws)"),
        )
        if pts.shape[0] < m:
            raise StageError(
                "coverage",
                "monte-carlo",
                f"found only {pts.shape[0]} of {m} collision-free samples in "
                f"{draws} uniform draws over the configuration box; C-free is too "
                "small a share of the box (raise coverage.max_draws_factor, or "
                "tighten the joint limits / domain)",
            )
        return pts

    def estimate(self, ctx, regions: Sequence[Region]) -> CoverageEstimate:
        p = self.params
        samples = self.samples(ctx)
        state = ctx.memo(("monte-carlo-covered", p), lambda: self._start(ctx, samples.shape[0]))
        regions = list(regions)
        seen = state.seen
        grows = len(regions) >= len(seen) and all(a is b for a, b in zip(seen, regions))
        if not grows:
            state.covered = np.zeros(samples.shape[0], dtype=bool)
            seen = []
        new = regions[len(seen) :]
        covered = state.covered
        if new:
            todo = ~covered
            if todo.any():
                covered[todo] = in_any_region(new, samples[todo])
        state.seen = regions
        m = samples.shape[0]
        hits = int(covered.sum())
        fraction = hits / m
        lower = clopper_pearson_lower(hits, m, p.confidence)
        value = fraction if p.stop_on == "estimate" else lower
        return CoverageEstimate(
            fraction=fraction,
            lower_bound=lower,
            num_samples=m,
            satisfied=bool(value >= ctx.coverage_threshold),
        )

    def _start(self, ctx, m: int) -> _CoveredSoFar:
        self._warn_if_out_of_reach(ctx)
        return _CoveredSoFar(np.zeros(m, dtype=bool), [])
