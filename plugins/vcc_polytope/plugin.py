"""Registration of the polytope backends (entry point ``polytope = vcc_polytope.plugin``).

- scene ``polytope``: polytope scene files (``.toml``; provides ``ConvexScene``);
- visibility ``polytope``: the exact checker on such a scene (provides
  ``ConvexObstacles``);
- inflator ``iris``: one IRIS iteration for convex obstacles (requires
  ``ConvexObstacles``).
"""

from __future__ import annotations

import pathlib
from dataclasses import dataclass

import vcc_pipeline
from vcc_pipeline import Backend, VisibilityBackend, param
from vcc_pipeline.capabilities import ConvexObstacles, ConvexScene

from .checker import PolytopeChecker
from .iris import IrisInflator, IrisParams
from .scene import PolytopeScene, load_scene

__all__ = ["PolytopeCheckerParams", "PolytopeSceneLoader", "PolytopeVisibility", "vcc_register_backends"]


class PolytopeSceneLoader:
    """Scene backend ``polytope``: reads and validates a polytope scene file."""

    def __init__(self, params: object = None) -> None:
        self.params = params

    def load(self, file: pathlib.Path) -> PolytopeScene:
        """The scene of ``file`` (raises SceneError naming the file and key)."""
        return load_scene(file)


@dataclass(frozen=True)
class PolytopeCheckerParams:
    """Parameters of the ``polytope`` visibility backend (the ``[visibility]`` table)."""

    padding: float = param(
        0.0,
        "push every obstacle face out by this distance (row a x <= b becomes "
        "a x <= b + padding ||a||): a safety margin for a robot of this radius",
        ge=0,
    )


class PolytopeVisibility(VisibilityBackend):
    """Visibility backend ``polytope``: an exact
    :class:`~vcc_polytope.checker.PolytopeChecker` (closed obstacles, no sampling) on a
    polytope scene."""

    def __init__(self, params: PolytopeCheckerParams | None = None) -> None:
        self.params = params if params is not None else PolytopeCheckerParams()

    def checker(self, scene: PolytopeScene) -> PolytopeChecker:
        return PolytopeChecker(scene, padding=self.params.padding)


@vcc_pipeline.hookimpl
def vcc_register_backends() -> list[Backend]:
    return [
        Backend(
            stage="scene",
            name="polytope",
            factory=PolytopeSceneLoader,
            suffixes=(".toml",),
            provides=(ConvexScene,),
            description="polytope scene files (TOML): a box domain in R^n and convex "
            "obstacles (boxes, H-polytopes), validated strictly",
        ),
        Backend(
            stage="visibility",
            name="polytope",
            factory=PolytopeVisibility,
            params=PolytopeCheckerParams,
            requires=(ConvexScene,),
            provides=(ConvexObstacles,),
            description="exact checker for polytope scene files (boxes and H-polytopes "
            "in R^n): closed obstacles, segments clipped against the faces, fast exact "
            "visibility graph",
        ),
        Backend(
            stage="inflator",
            name="iris",
            factory=IrisInflator,
            params=IrisParams,
            requires=(ConvexObstacles,),
            description="one IRIS iteration for convex obstacles (Deits & Tedrake "
            "2015): separating hyperplanes at the obstacles' closest points in the "
            "ellipsoid's metric, nearest first, intersected with the domain",
        ),
    ]
