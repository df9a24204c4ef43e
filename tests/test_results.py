"""regions.yaml in Drake's format, written atomically."""

from __future__ import annotations

import numpy as np
import pytest

from vcc_pipeline import Region
from vcc_pipeline.results import load_regions_yaml, region_names, write_regions_yaml


def test_roundtrip_exact(tmp_path):
    rng = np.random.default_rng(1)
    regions = [Region(rng.normal(size=(5, 3)), rng.normal(size=5)) for _ in range(3)]
    path = tmp_path / "r.yaml"
    write_regions_yaml(path, regions)
    loaded = list(load_regions_yaml(path).values())
    for a, b in zip(regions, loaded):
        np.testing.assert_array_equal(a.A, b.A)
        np.testing.assert_array_equal(a.b, b.b)
    assert not list(tmp_path.glob(".*tmp"))


def test_names_sort_in_order():
    names = region_names(12000)
    assert names == sorted(names) and names[0] == "region_00000"


def test_drake_loads_our_file(tmp_path):
    opt = pytest.importorskip("pydrake.geometry.optimization")
    region = Region(np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, -1.0]]), np.array([1.0, 2.0, 0.5]))
    write_regions_yaml(tmp_path / "r.yaml", [region])
    loaded = opt.LoadIrisRegionsYamlFile(str(tmp_path / "r.yaml"))
    h = loaded["region_0000"]
    assert h.ambient_dimension() == 2
    np.testing.assert_array_equal(h.A(), region.A)
    np.testing.assert_array_equal(h.b(), region.b)
