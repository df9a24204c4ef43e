"""Plugin discovery: entry points, origins, duplicates and broken plugins."""

from __future__ import annotations

import types

import pytest

from vcc_pipeline import Backend, hookimpl
from vcc_pipeline.errors import PluginError
from vcc_pipeline.registry import describe, load_registry


class _Dummy:
    def __init__(self, params):
        self.params = params

    def sample(self, ctx, regions):
        raise NotImplementedError


def _plugin(*specs):
    mod = types.SimpleNamespace()

    @hookimpl
    def vcc_register_backends():
        return list(specs)

    mod.vcc_register_backends = vcc_register_backends
    return mod


def test_builtins_come_from_entry_points(registry):
    for stage, name in [
        ("sampler", "uniform"),
        ("visibility", "polytope"),
        ("clique_cover", "greedy"),
        ("ellipsoid", "mvee"),
        ("inflator", "iris"),
        ("coverage", "monte-carlo"),
    ]:
        rb = registry.get(stage, name)
        assert rb.origin.startswith("vcc-pipeline ")
        assert "entry point" in rb.origin
    assert not registry.broken


def test_extra_plugin_is_listed_with_its_origin():
    reg = load_registry([(_plugin(Backend("sampler", "dummy", _Dummy)), "my-dist 1.0")])
    assert reg.get("sampler", "dummy").origin == "my-dist 1.0"
    rows = [r for r in describe(reg) if r["name"] == "dummy"]
    assert rows and rows[0]["stage"] == "sampler" and rows[0]["params"] == []


def test_duplicate_names_one_error_naming_both():
    with pytest.raises(PluginError) as info:
        load_registry([(_plugin(Backend("sampler", "uniform", _Dummy)), "other-dist 2.0")])
    msg = str(info.value)
    assert "other-dist 2.0" in msg and "vcc-pipeline" in msg and "uniform" in msg


def test_backend_without_its_stage_method_is_reported_not_registered():
    class NoSample:
        def __init__(self, params):
            pass

    reg = load_registry([(_plugin(Backend("sampler", "lazy", NoSample)), "lazy-dist 0.3")])
    assert ("sampler", "lazy") not in reg.backends
    bad = reg.invalid[("sampler", "lazy")]
    assert bad.origin == "lazy-dist 0.3" and "sample()" in bad.problem
    with pytest.raises(PluginError) as info:
        reg.get("sampler", "lazy")
    assert "lazy-dist 0.3" in str(info.value) and "sample()" in str(info.value)


def test_unknown_name_suggests_close_names(registry):
    with pytest.raises(PluginError, match="did you mean 'iris-zo'"):
        registry.get("inflator", "iris-zx")


def test_unknown_name_lists_likely_cause(registry):
    with pytest.raises(PluginError, match="may not be installed"):
        registry.get("inflator", "iris-zzz")


def test_failing_registration_is_reported_not_fatal():
    bad = types.SimpleNamespace()

    @hookimpl
    def vcc_register_backends():
        raise RuntimeError("boom")

    bad.vcc_register_backends = vcc_register_backends
    reg = load_registry([(bad, "broken-dist 0.1")])
    assert any("boom" in b.error for b in reg.broken)
    assert reg.get("sampler", "uniform")  # the others still load


def test_unknown_stage_rejected():
    with pytest.raises(ValueError, match="unknown stage"):
        Backend("sample", "x", _Dummy)
