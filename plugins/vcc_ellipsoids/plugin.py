"""Registers the ``mvee`` and ``sphere`` ellipsoid backends."""

from __future__ import annotations

import vcc_pipeline

from .minvol import MinVolumeEllipsoid, MinVolumeEllipsoidParams
from .sphere import SphereEllipsoid, SphereEllipsoidParams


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
        vcc_pipeline.Backend(
            stage="ellipsoid",
            name="sphere",
            factory=SphereEllipsoid,
            params=SphereEllipsoidParams,
            description=(
                "a ball of fixed radius around each clique's centroid (recentred on the "
                "nearest clique point if it collides): the uninformed IRIS start of IOS"
            ),
        ),
    ]
