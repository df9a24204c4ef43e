"""Registers the ``robot`` scene backend (entry point ``urdf = vcc_urdf.plugin``): URDF
and SDF files, checked Drake-free into a :class:`~vcc_urdf.scene.RobotSceneData` that
the ``drake``, ``pybullet`` and ``fcl`` visibility backends build their checkers from."""

from __future__ import annotations

import vcc_pipeline
from vcc_pipeline import Backend
from vcc_pipeline.capabilities import RobotScene

from .options import RobotSceneOptions
from .scene import RobotSceneLoader

__all__ = ["vcc_register_backends"]


@vcc_pipeline.hookimpl
def vcc_register_backends() -> list[Backend]:
    return [
        Backend(
            stage="scene",
            name="robot",
            factory=RobotSceneLoader,
            params=RobotSceneOptions,
            suffixes=(".urdf", ".sdf"),
            provides=(RobotScene,),
            description="robot scenes (URDF/SDF: a robot and its fixed obstacles, extra "
            "boxes): package paths, meshes, welds, mimic joints and limits checked once "
            "for every robot checker",
        ),
    ]
