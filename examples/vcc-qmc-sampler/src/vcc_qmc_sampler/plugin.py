"""Declares the ``qmc`` sampler to vcc-pipeline."""

from vcc_pipeline import Backend, hookimpl

from .sampler import QmcSampler, QmcSamplerParams


@hookimpl
def vcc_register_backends():
    return [
        Backend(
            stage="sampler",
            name="qmc",
            factory=QmcSampler,
            params=QmcSamplerParams,
            description="free configurations from a scrambled Sobol or Halton sequence",
        )
    ]
