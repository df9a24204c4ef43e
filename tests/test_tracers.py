"""Tracers: observers switched on from [trace], declared by plugins."""

from __future__ import annotations

import types
from dataclasses import dataclass
from pathlib import Path

import pytest

from vcc_pipeline import Tracer, hookimpl, param
from vcc_pipeline.config import load_pipeline
from vcc_pipeline.errors import ConfigError
from vcc_pipeline.registry import load_registry
from vcc_pipeline.runner import Run

from .conftest import PIPELINE_2D, SCENE_2D, write


@dataclass(frozen=True)
class ToyParams:
    toy: Path | None = param(None, "output file")
    toy_every: int = param(1, "log every N iterations", ge=1)


class ToyTracer:
    def __init__(self, params):
        self.params = params
        self.events = []

    @hookimpl(wrapper=True)
    def vcc_clique_cover(self, ctx, graph, points):
        cliques = yield
        self.events.append(("cliques", len(cliques)))
        return cliques

    @hookimpl
    def vcc_run_end(self, ctx, result):
        self.events.append(("end", result.terminated_by))
        self.params.toy.write_text(repr(self.events))


def _registry():
    mod = types.SimpleNamespace()

    @hookimpl
    def vcc_register_backends():
        return [Tracer("toy", ToyTracer, ToyParams, "writes events")]

    mod.vcc_register_backends = vcc_register_backends
    return load_registry([(mod, "toy-tracer 1.0")])


def test_tracer_switched_on_from_trace(tmp_path):
    path = write(tmp_path / "p.toml", PIPELINE_2D + '\n[trace]\ntoy = "events.txt"\ntoy_every = 2\n')
    write(tmp_path / "scene.toml", SCENE_2D)
    cfg = load_pipeline(path, registry=_registry())
    assert cfg.trace["toy"].params.toy == tmp_path / "events.txt"
    assert cfg.resolved()["trace"] == {"toy": str(tmp_path / "events.txt"), "toy_every": 2}
    result = Run(cfg).execute()
    text = (tmp_path / "events.txt").read_text()
    assert f"('end', '{result.terminated_by}')" in text and "('cliques'," in text


def test_trace_errors(tiny2d, tmp_path):
    reg = _registry()
    with pytest.raises(ConfigError) as info:
        load_pipeline(tiny2d, ["trace.tooy=x"], registry=reg)
    assert info.value.key == "trace.tooy" and "toy_every" in str(info.value)
    with pytest.raises(ConfigError, match="unless trace.toy is set"):
        load_pipeline(tiny2d, ["trace.toy_every=3"], registry=reg)
    with pytest.raises(ConfigError, match="no tracer plugin"):
        load_pipeline(tiny2d, ["trace.rerun=x.rrd"], registry=_no_tracers())


def _no_tracers():
    reg = load_registry()
    reg.tracers.clear()
    return reg
