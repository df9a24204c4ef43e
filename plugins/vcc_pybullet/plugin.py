"""Registers the ``pybullet`` visibility backend (entry point ``pybullet = vcc_pybullet.plugin``).

pybullet prints a banner on stdout when imported; it is imported only when a checker is
built (and then with the banner sent to stderr), so ``vcc plugins --json`` stays JSON.
"""

from __future__ import annotations

from dataclasses import dataclass

import vcc_pipeline
from vcc_pipeline import Backend, VisibilityBackend, param
from vcc_pipeline.capabilities import RobotScene

__all__ = ["PyBulletVisibilityParams", "PyBulletVisibility", "vcc_register_backends"]


@dataclass(frozen=True)
class PyBulletVisibilityParams:
    """The ``[visibility]`` table of the ``pybullet`` backend (the ``drake`` backend's keys)."""

    edge_step: float = param(
        0.05,
        "segments are checked at steps of at most this length (Euclidean in "
        "configuration space: radians / metres)",
        gt=0,
    )
    num_threads: int = param(
        0,
        "worker processes for the visibility graph, each with its own PyBullet "
        "physics client (0: every core; 1: in this process)",
        ge=0,
    )


class PyBulletVisibility(VisibilityBackend):
    """Visibility backend ``pybullet``: a :class:`~vcc_pybullet.checker.PyBulletChecker`
    on a robot scene (the ``robot`` scene backend's)."""

    def __init__(self, params: PyBulletVisibilityParams | None = None) -> None:
        self.params = params if params is not None else PyBulletVisibilityParams()

    def checker(self, scene: RobotScene):
        from .checker import PyBulletChecker

        p = self.params
        return PyBulletChecker(scene, edge_step=p.edge_step, num_threads=p.num_threads)


@vcc_pipeline.hookimpl
def vcc_register_backends() -> list[Backend]:
    return [
        Backend(
            stage="visibility",
            name="pybullet",
            factory=PyBulletVisibility,
            needs=("pybullet", "yourdfpy", "trimesh"),
            extra="pybullet",
            params=PyBulletVisibilityParams,
            requires=(RobotScene,),
            description="fixed-base URDF scenes on PyBullet (DIRECT mode): numpy kinematics "
            "and broad phase, getClosestPoints at the padding, visibility graph in worker "
            "processes with a physics client each",
        ),
    ]
