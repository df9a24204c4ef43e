"""Registers the ``fcl`` visibility backend (entry point ``fcl = vcc_fcl.plugin``).

python-fcl is imported only when a checker is built, so listing the plugins stays cheap.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import vcc_pipeline
from vcc_pipeline import Backend, VisibilityBackend, param
from vcc_pipeline.capabilities import RobotScene

__all__ = ["FclVisibilityParams", "FclVisibility", "vcc_register_backends"]


@dataclass(frozen=True)
class FclVisibilityParams:
    """The ``[visibility]`` table of the ``fcl`` backend (the ``drake`` backend's keys)."""

    edge_step: float = param(
        0.05,
        "segments are checked at steps of at most this length (Euclidean in "
        "configuration space: radians / metres)",
        gt=0,
    )
    num_threads: int = param(
        0,
        "worker processes for the visibility graph, each with its own copy of the "
        "scene (0: every core; 1: in this process)",
        ge=0,
    )
    mesh: Literal["convex", "bvh"] = param(
        "convex",
        "meshes as their convex hull (fcl.Convex, solid, as Drake) or as a "
        "BVH of the hull's triangles (surface only)",
    )


class FclVisibility(VisibilityBackend):
    """Visibility backend ``fcl``: an :class:`~vcc_fcl.checker.FclChecker` on a robot
    scene (the ``robot`` scene backend's)."""

    def __init__(self, params: FclVisibilityParams | None = None) -> None:
        self.params = params if params is not None else FclVisibilityParams()

    def checker(self, scene: RobotScene):
        from .checker import FclChecker

        p = self.params
        return FclChecker(scene, edge_step=p.edge_step, num_threads=p.num_threads, mesh=p.mesh)


@vcc_pipeline.hookimpl
def vcc_register_backends() -> list[Backend]:
    return [
        Backend(
            stage="visibility",
            name="fcl",
            factory=FclVisibility,
            needs=("fcl", "yourdfpy", "trimesh"),
            extra="fcl",
            params=FclVisibilityParams,
            requires=(RobotScene,),
            description="fixed-base URDF scenes on python-fcl: numpy kinematics and broad "
            "phase over the batch, fcl.collide / fcl.distance narrow phase, visibility "
            "graph in worker processes",
        ),
    ]
