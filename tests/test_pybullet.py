"""The pybullet checker."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from vcc_pipeline.cli import main
from vcc_pybullet.checker import PyBulletChecker, quaternions
from vcc_urdf.options import RobotSceneOptions

ROOT = Path(__file__).resolve().parents[1]
FLIPPER = ROOT / "scenes" / "flipper3.urdf"


def test_plugins_json_stays_json_and_pybullet_is_lazy():
    code = (
        "import sys, vcc_pybullet.plugin, vcc_fcl.plugin, vcc_oracle.plugin; "
        "print('pybullet' in sys.modules, 'fcl' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False False"
    vcc = Path(sys.executable).with_name("vcc")
    out = subprocess.run([str(vcc), "plugins", "--json"], capture_output=True, text=True, check=True)
    json.loads(out.stdout)


def test_quaternions_roundtrip():
    from scipy.spatial.transform import Rotation

    R = Rotation.random(50, random_state=3)
    q = quaternions(R.as_matrix())
    np.testing.assert_allclose(np.abs(np.sum(q * R.as_quat(), axis=1)), 1.0, atol=1e-9)


def test_contact_counts_only_within_padding():
    base = PyBulletChecker(FLIPPER, num_threads=1)
    padded = PyBulletChecker(FLIPPER, RobotSceneOptions(padding=0.03), num_threads=1)
    q = np.random.default_rng(0).uniform(base.lower, base.upper, size=(3000, 3))
    free, pfree = base.check_points(q), padded.check_points(q)
    # PyBullet reports points at positive distances; they must not count at padding 0...
    assert free.mean() > 0.7
    # ...and padding only removes free configurations.
    assert not (pfree & ~free).any() and (free & ~pfree).sum() > 20
    base.close()
    padded.close()


def test_segments_and_graph():
    c = PyBulletChecker(FLIPPER, num_threads=1, edge_step=0.05)
    q = np.random.default_rng(4).uniform(c.lower, c.upper, size=(40, 3))
    q = q[c.check_points(q)]
    g = c.visibility_graph(q)
    assert (g != g.T).nnz == 0 and g.diagonal().sum() == 0
    i, j = np.triu_indices(q.shape[0], 1)
    t = np.linspace(0, 1, 200)
    # Dense sampling of the visible pairs finds (almost) no collision.
    vis = np.flatnonzero(np.asarray(g[i, j]).ravel())[:30]
    dense = [c.check_points(q[i[k]] + t[:, None] * (q[j[k]] - q[i[k]])).all() for k in vis]
    assert np.mean(dense) >= 0.9
    c.close()


def test_flipper3_end_to_end_pybullet_oracle_zo(tmp_path):
    out = tmp_path / "out"
    rc = main(
        [
            "run",
            str(ROOT / "pipelines" / "flipper3.toml"),
            "--out",
            str(out),
            "--set",
            "visibility.backend=pybullet",
            "--set",
            "inflator.backend=oracle-zo",
            "--set",
            "sampler.num_samples=100",
            "--set",
            "clique_cover.min_clique_size=6",
            "--set",
            "coverage.num_samples=800",
            "--set",
            "pipeline.coverage_threshold=0.5",
            "--set",
            "pipeline.max_iterations=8",
            "--set",
            "visibility.num_threads=1",
            "--set",
            "inflator.num_workers=1",
        ]
    )
    s = json.loads((out / "summary.json").read_text())
    assert rc == 0 and s["terminated_by"] == "coverage", s
