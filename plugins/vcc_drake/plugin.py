"""Registers the Drake backends (entry point ``drake = vcc_drake.plugin``).

- visibility ``drake``: robot scenes (the ``robot`` scene backend's, URDF/SDF) on Drake's
  SceneGraphCollisionChecker; its checkers provide :class:`~vcc_pipeline.capabilities.DrakePlant`;
- inflators ``iris-np``, ``iris-zo``, ``iris-np2`` (require a ``RobotScene``; they work on
  the run's checker when it is Drake's, else on ``ctx.view("drake")`` of the same scene).

pydrake is imported only when a checker is built or a region inflated, so listing the
plugins stays cheap.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import vcc_pipeline
from vcc_pipeline import Backend, VisibilityBackend, param
from vcc_pipeline.capabilities import DrakePlant, RobotScene

from .inflators import (
    IrisNp2Inflator,
    IrisNp2Params,
    IrisNpInflator,
    IrisNpParams,
    IrisZoInflator,
    IrisZoParams,
)

__all__ = ["DrakeVisibilityParams", "DrakeVisibility", "vcc_register_backends"]


@dataclass(frozen=True)
class DrakeVisibilityParams:
    """The ``[visibility]`` table of the ``drake`` backend."""

    edge_step: float = param(
        0.05,
        "segments are checked at steps of at most this length (Euclidean in "
        "configuration space: radians / metres)",
        gt=0,
    )
    num_threads: int = param(0, "threads for batched point / segment checks (0: every core)", ge=0)
    graph_method: Literal["coarse-to-fine", "drake"] = param(
        "coarse-to-fine",
        "coarse-to-fine: every pair checked at Drake's edge points, midpoints first, batched "
        "over all pairs (same graph, fewer checks); drake: pydrake.planning.VisibilityGraph",
    )


class DrakeVisibility(VisibilityBackend):
    """Visibility backend ``drake``: a :class:`~vcc_drake.checker.DrakeChecker` on a
    robot scene (the ``robot`` scene backend's)."""

    def __init__(self, params: DrakeVisibilityParams | None = None) -> None:
        self.params = params if params is not None else DrakeVisibilityParams()

    def checker(self, scene: RobotScene):
        from .checker import DrakeChecker

        return DrakeChecker(
            scene,
            edge_step=self.params.edge_step,
            num_threads=self.params.num_threads,
            graph_method=self.params.graph_method,
        )


@vcc_pipeline.hookimpl
def vcc_register_backends() -> list[Backend]:
    return [
        Backend(
            stage="visibility",
            name="drake",
            factory=DrakeVisibility,
            needs=("pydrake",),
            extra="drake",
            params=DrakeVisibilityParams,
            requires=(RobotScene,),
            provides=(DrakePlant,),
            description="robot scenes (URDF/SDF: robot + fixed obstacles) on Drake's "
            "SceneGraphCollisionChecker: batched parallel point and edge checks, "
            "coarse-to-fine batched visibility graph (or pydrake.planning.VisibilityGraph)",
        ),
        Backend(
            stage="inflator",
            name="iris-np",
            factory=IrisNpInflator,
            needs=("pydrake",),
            extra="drake",
            params=IrisNpParams,
            requires=(RobotScene,),
            description="Drake's IrisNp seeded with each clique's ellipsoid, one iteration "
            "(the paper's inflator); cliques in parallel worker processes",
        ),
        Backend(
            stage="inflator",
            name="iris-zo",
            factory=IrisZoInflator,
            needs=("pydrake",),
            extra="drake",
            params=IrisZoParams,
            requires=(RobotScene,),
            description="Drake's IrisZo (zero-order, collision checks only) seeded with "
            "each clique's ellipsoid, one iteration by default",
        ),
        Backend(
            stage="inflator",
            name="iris-np2",
            factory=IrisNp2Inflator,
            needs=("pydrake",),
            extra="drake",
            params=IrisNp2Params,
            requires=(RobotScene,),
            description="Drake's IrisNp2 seeded with each clique's ellipsoid, one iteration by default",
        ),
    ]
