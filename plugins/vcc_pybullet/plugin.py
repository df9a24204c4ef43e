"""Registers the ``pybullet`` visibility backend (entry point ``pybullet = vcc_pybullet.plugin``).

pybullet prints a banner on stdout when imported; it is imported only when a scene is
loaded (and then with the banner sent to stderr), so ``vcc plugins --json`` stays JSON.
"""

from __future__ import annotations

import pathlib
from dataclasses import dataclass

import vcc_pipeline
from vcc_pipeline import Backend, param
from vcc_urdf.urdf import UrdfSceneOptions

__all__ = ["PyBulletVisibilityParams", "PyBulletVisibility", "vcc_register_backends"]


@dataclass(frozen=True)
class PyBulletVisibilityParams:
    """The ``[visibility]`` table of the ``pybullet`` backend (the ``drake`` backend's keys)."""

    edge_step: float = param(
        0.05, "segments are checked at steps of at most this length (Euclidean in "
        "configuration space: radians / metres)", gt=0,
    )
    num_threads: int = param(
        0, "worker processes for the visibility graph, each with its own PyBullet "
        "physics client (0: every core; 1: in this process)", ge=0,
    )


class PyBulletVisibility:
    """Visibility backend ``pybullet``: loads a URDF scene into a
    :class:`~vcc_pybullet.checker.PyBulletChecker`."""

    def __init__(self, params: PyBulletVisibilityParams | None = None) -> None:
        self.params = params if params is not None else PyBulletVisibilityParams()

    def load_scene(self, file: pathlib.Path, options: UrdfSceneOptions | None = None):
        from .checker import PyBulletChecker

        p = self.params
        return PyBulletChecker(file, options, edge_step=p.edge_step, num_threads=p.num_threads)


@vcc_pipeline.hookimpl
def vcc_register_backends() -> list[Backend]:
    return [
        Backend(
            stage="visibility",
            name="pybullet",
            factory=PyBulletVisibility,
            params=PyBulletVisibilityParams,
            scene_params=UrdfSceneOptions,
            provides={"urdf-scene"},
            description="fixed-base URDF scenes on PyBullet (DIRECT mode): numpy kinematics "
            "and broad phase, getClosestPoints at the padding, visibility graph in worker "
            "processes with a physics client each",
        ),
    ]
