"""Registers the ``oracle-zo`` inflator (entry point ``oracle_zo = vcc_oracle.plugin``).

It needs only the checker's batched point query, so it requires no capability and
works with every visibility backend (polytope, drake, pybullet, fcl, third-party).
"""

from __future__ import annotations

import vcc_pipeline
from vcc_pipeline import Backend

from .zo import OracleZoInflator, OracleZoParams

__all__ = ["vcc_register_backends"]


@vcc_pipeline.hookimpl
def vcc_register_backends():
    return [
        Backend(
            stage="inflator",
            name="oracle-zo",
            factory=OracleZoInflator,
            params=OracleZoParams,
            description="zero-order IRIS on the collision oracle alone (after IRIS-ZO): "
            "particles in the polytope, bisection to the collision boundary, planes "
            "tangent to the ellipsoid's metric, until a one-sided test says at most "
            "epsilon of the region collides",
        ),
    ]
