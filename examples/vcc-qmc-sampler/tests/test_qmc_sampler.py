"""Tests of the qmc sampler, with the fixture vcc-pipeline gives plugin authors."""

import numpy as np
from vcc_qmc_sampler import plugin


def test_registers(vcc_registry):
    registry = vcc_registry(plugin)
    assert registry.get("sampler", "qmc").spec.params.__name__ == "QmcSamplerParams"


def test_samples_are_free_and_deterministic(vcc_run_context):
    from vcc_qmc_sampler.sampler import QmcSampler, QmcSamplerParams

    ctx = vcc_run_context(plugin, pipeline={"sampler": {"backend": "qmc", "num_samples": 64}})
    sampler = QmcSampler(QmcSamplerParams(num_samples=64))
    a = sampler.sample(ctx, [])
    assert a.shape == (64, ctx.dimension)
    assert ctx.checker.check_points(a).all()
    np.testing.assert_array_equal(a, sampler.sample(ctx, []))
