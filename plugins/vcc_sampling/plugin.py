"""Registers the ``uniform`` sampler and the ``monte-carlo`` coverage backend."""

from __future__ import annotations

import vcc_pipeline

from .coverage import MonteCarloCoverage, MonteCarloCoverageParams
from .uniform import UniformSampler, UniformSamplerParams


@vcc_pipeline.hookimpl
def vcc_register_backends():
    return [
        vcc_pipeline.Backend(
            stage="sampler",
            name="uniform",
            factory=UniformSampler,
            params=UniformSamplerParams,
            description=(
                "rejection sampling of K collision-free configurations uniform in the "
                "box and outside every region, in batches"
            ),
        ),
        vcc_pipeline.Backend(
            stage="coverage",
            name="monte-carlo",
            factory=MonteCarloCoverage,
            params=MonteCarloCoverageParams,
            description=(
                "share of M free samples (drawn once per run) inside the regions, with "
                "a one-sided Clopper-Pearson lower confidence bound"
            ),
        ),
    ]
