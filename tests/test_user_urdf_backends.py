"""A user's own fixed-base URDF runs with every URDF checker by changing only
``[scene] file`` (and the backend), with the inflator that needs only the oracle."""

from __future__ import annotations

import json

import pytest

from vcc_pipeline.cli import main

from .test_drake_user_urdf import FLIPPER, SMALL, two_link_arm


@pytest.mark.parametrize("backend", ["pybullet", "fcl"])
def test_users_urdf_with_oracle_checkers(tmp_path, backend, capsys):
    urdf = tmp_path / "users_arm.urdf"
    urdf.write_text(two_link_arm())
    out = tmp_path / "out"
    rc = main(
        [
            "run",
            str(FLIPPER),
            "--set",
            f"scene.file={urdf}",
            *SMALL,
            "--set",
            f"visibility.backend={backend}",
            "--set",
            "inflator.backend=oracle-zo",
            "--out",
            str(out),
        ]
    )
    assert rc == 0, capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["dimension"] == 2 and summary["num_regions"] >= 1
    assert summary["backends"]["visibility"]["name"] == backend
    assert summary["terminated_by"] == "coverage"
