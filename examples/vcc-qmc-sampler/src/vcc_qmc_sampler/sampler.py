"""The ``qmc`` sampler: free, uncovered configurations from a scrambled QMC sequence."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.stats import qmc

from vcc_pipeline import in_any_region, param


@dataclass(frozen=True)
class QmcSamplerParams:
    num_samples: int = param(500, "K: samples per iteration", ge=1)
    sequence: Literal["sobol", "halton"] = param("sobol", "low-discrepancy sequence")
    max_draws_factor: float = param(
        1000.0, "give up after this many sequence points per requested sample", ge=1
    )


class QmcSampler:
    """K free configurations outside every region, taken in sequence order from a
    scrambled Sobol or Halton sequence scaled to the configuration box."""

    def __init__(self, params: QmcSamplerParams) -> None:
        self.params = params

    def sample(self, ctx, regions) -> np.ndarray:
        p = self.params
        checker = ctx.checker
        seed = ctx.rng("sampler")  # scrambling depends on (seed, iteration): deterministic
        engine = (
            qmc.Sobol(d=checker.dimension, scramble=True, seed=seed)
            if p.sequence == "sobol"
            else qmc.Halton(d=checker.dimension, scramble=True, seed=seed)
        )
        budget = int(p.max_draws_factor * p.num_samples)
        found, drawn, batch = [], 0, 1024
        while sum(len(f) for f in found) < p.num_samples and drawn < budget:
            unit = engine.random(batch)  # Sobol: batch sizes stay powers of two
            drawn += batch
            pts = qmc.scale(unit, checker.lower, checker.upper)
            pts = pts[~in_any_region(regions, pts)] if regions else pts
            found.append(pts[checker.check_points(pts)])
            batch = min(batch * 2, 1 << 16)
        points = np.concatenate(found)[: p.num_samples]
        if len(points) < p.num_samples:
            ctx.warn("sampler", f"qmc found {len(points)} of {p.num_samples} free samples in {drawn} draws")
        return points
