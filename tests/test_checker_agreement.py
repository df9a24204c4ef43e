"""The drake, pybullet and fcl checkers agree on the same URDF scenes (issue 4).

5,000 uniform configurations of flipper3 (primitives), iiwa7 (meshes) and iiwa7-paper
(boxes, the paper's scene): every pair
of checkers agrees on at least 99.5% of them, and likewise on segments.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vcc_fcl.checker import FclChecker
from vcc_pybullet.checker import PyBulletChecker

ROOT = Path(__file__).resolve().parents[1]
SCENES = {
    "flipper3": ROOT / "scenes" / "flipper3.urdf",
    "iiwa7": ROOT / "scenes" / "iiwa7_shelves.urdf",
    "iiwa7-paper": ROOT / "scenes" / "iiwa7_paper.urdf",
}


@pytest.fixture(scope="module", params=sorted(SCENES))
def checkers(request):
    file = SCENES[request.param]
    out = {"fcl": FclChecker(file, num_threads=1), "pybullet": PyBulletChecker(file, num_threads=1)}
    try:
        from vcc_drake.checker import DrakeChecker

        out["drake"] = DrakeChecker(file, num_threads=1)
    except ImportError:  # pragma: no cover - Drake is a dependency
        pass
    yield request.param, out
    for c in out.values():
        getattr(c, "close", lambda: None)()


def _pairs(out):
    names = sorted(out)
    return [(a, b) for i, a in enumerate(names) for b in names[i + 1 :]]


def test_same_configuration_space(checkers):
    _, out = checkers
    ref = out["fcl"]
    for c in out.values():
        np.testing.assert_allclose(c.lower, ref.lower)
        np.testing.assert_allclose(c.upper, ref.upper)
    if "drake" in out:
        assert out["drake"].dof_names == ref.dof_names == out["pybullet"].dof_names


def test_points_agree(checkers):
    name, out = checkers
    ref = out["fcl"]
    q = np.random.default_rng(11).uniform(ref.lower, ref.upper, size=(5000, ref.dimension))
    free = {k: c.check_points(q) for k, c in out.items()}
    assert 0.2 < free["fcl"].mean() < 0.98, "the test needs both outcomes"
    for a, b in _pairs(out):
        agree = (free[a] == free[b]).mean()
        assert agree >= 0.995, f"{name}: {a} and {b} agree on {agree:.4f} of the points"


def test_segments_agree(checkers):
    name, out = checkers
    ref = out["fcl"]
    rng = np.random.default_rng(12)
    m = 1000 if name == "flipper3" else 400
    span = ref.upper - ref.lower
    a = rng.uniform(ref.lower, ref.upper, size=(m, ref.dimension))
    b = np.clip(a + rng.uniform(-0.25, 0.25, size=a.shape) * span, ref.lower, ref.upper)
    free = {k: c.check_segments(a, b) for k, c in out.items()}
    assert 0.1 < free["fcl"].mean() < 0.95
    for x, y in _pairs(out):
        agree = (free[x] == free[y]).mean()
        assert agree >= 0.995, f"{name}: {x} and {y} agree on {agree:.4f} of the segments"
    # A segment is free only if its sampled points are.
    t = np.linspace(0, 1, 9)
    for i in np.flatnonzero(free["fcl"])[:20]:
        assert ref.check_points(a[i] + t[:, None] * (b[i] - a[i])).all()
