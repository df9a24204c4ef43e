"""A run stops what its stage backends started: ``Run`` calls their ``close()`` at the end."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vcc_pipeline import Backend, hookimpl, param
from vcc_pipeline.config import load_pipeline
from vcc_pipeline.registry import load_registry
from vcc_pipeline.runner import Run

CLOSED: list[str] = []


@dataclass(frozen=True)
class SamplerParams:
    num_samples: int = param(120, "K", ge=1)


class ClosingSampler:
    """Uniform samples on the tiny 2-D scene's box; records its ``close()`` calls."""

    fail = False

    def __init__(self, params):
        self.params = params

    def sample(self, ctx, regions):
        return np.random.default_rng(ctx.iteration).uniform(0.0, 4.0, size=(self.params.num_samples, 2))

    def close(self):
        CLOSED.append("sampler")
        if self.fail:
            raise RuntimeError("pool already gone")


class FailingSampler(ClosingSampler):
    fail = True


class ClosingPlugin:
    @hookimpl
    def vcc_register_backends(self):
        return [
            Backend("sampler", "closing", ClosingSampler, SamplerParams),
            Backend("sampler", "failing", FailingSampler, SamplerParams),
        ]


def _run(tiny2d, name):
    registry = load_registry(extra_plugins=[(ClosingPlugin(), "test-closing")])
    config = load_pipeline(
        tiny2d, [f"sampler.backend={name}", "pipeline.max_iterations=1"], registry=registry
    )
    return Run(config).execute()


def test_the_run_closes_its_backends_once_it_ends(tiny2d):
    CLOSED.clear()
    result = _run(tiny2d, "closing")
    assert result.error is None and result.iterations == 1
    assert CLOSED == ["sampler"]


def test_a_backend_that_fails_to_close_is_a_warning_not_an_error(tiny2d):
    CLOSED.clear()
    result = _run(tiny2d, "failing")
    assert CLOSED == ["sampler"] and result.error is None and result.regions
    messages = [w.message for w in result.warnings if w.stage == "sampler"]
    assert any("closing the backend failed: RuntimeError: pool already gone" in m for m in messages)
