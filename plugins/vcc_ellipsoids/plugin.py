"""Registers the ``mvee`` ellipsoid backend."""

from __future__ import annotations

import vcc_pipeline

from .minvol import MinVolumeEllipsoid, MinVolumeEllipsoidParams


@vcc_pipeline.hookimpl
def vcc_register_backends():
    return [
        vcc_pipeline.Backend(
            stage="ellipsoid",
            name="mvee",
            factory=MinVolumeEllipsoid,
            params=MinVolumeEllipsoidParams,
            description=(
                "minimum-volume enclosing ellipsoid of each clique (Khachiyan with away "
                "steps, or CVXPY/Clarabel), in the clique's affine hull when degenerate; "
                "a colliding centre moves to the nearest clique point"
            ),
        ),
    ]
