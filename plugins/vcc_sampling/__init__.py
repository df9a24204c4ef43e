"""vcc_sampling: the ``uniform`` sampler and the ``monte-carlo`` coverage check."""

from .coverage import MonteCarloCoverage, MonteCarloCoverageParams, clopper_pearson_lower
from .uniform import UniformSampler, UniformSamplerParams, draw_free_points

__all__ = [
    "UniformSampler",
    "UniformSamplerParams",
    "MonteCarloCoverage",
    "MonteCarloCoverageParams",
    "clopper_pearson_lower",
    "draw_free_points",
]
