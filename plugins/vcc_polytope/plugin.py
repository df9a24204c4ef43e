"""Registration of the polytope backends (entry point ``polytope = vcc_polytope.plugin``).

- visibility ``polytope``: the exact checker for polytope scene files (provides the
  ``convex-obstacles`` capability);
- inflator ``iris``: one IRIS iteration for convex obstacles (requires it).
"""

from __future__ import annotations

import pathlib
from dataclasses import dataclass

import vcc_pipeline
from vcc_pipeline import Backend, param

from .checker import PolytopeChecker
from .iris import IrisInflator, IrisParams
from .scene import load_scene

__all__ = ["PolytopeCheckerParams", "PolytopeVisibility", "vcc_register_backends"]


@dataclass(frozen=True)
class PolytopeCheckerParams:
    """Parameters of the ``polytope`` visibility backend (the ``[visibility]`` table)."""

    padding: float = param(
        0.0,
        "push every obstacle face out by this distance (row a x <= b becomes "
        "a x <= b + padding ||a||): a safety margin for a robot of this radius",
        ge=0,
    )


class PolytopeVisibility:
    """Visibility backend ``polytope``: loads a polytope scene file into an exact
    :class:`~vcc_polytope.checker.PolytopeChecker` (closed obstacles, no sampling)."""

    def __init__(self, params: PolytopeCheckerParams | None = None) -> None:
        self.params = params if params is not None else PolytopeCheckerParams()

    def load_scene(self, file: pathlib.Path, options: object = None) -> PolytopeChecker:
        """Load and validate ``file`` (raises SceneError); ``options`` is the
        ``[scene]`` table's extra keys (none for this backend)."""
        return PolytopeChecker(load_scene(file), padding=self.params.padding)


@vcc_pipeline.hookimpl
def vcc_register_backends() -> list[Backend]:
    return [
        Backend(
            stage="visibility",
            name="polytope",
            factory=PolytopeVisibility,
            params=PolytopeCheckerParams,
            provides={"convex-obstacles"},
            description="exact checker for polytope scene files (boxes and H-polytopes "
            "in R^n): closed obstacles, segments clipped against the faces, fast exact "
            "visibility graph",
        ),
        Backend(
            stage="inflator",
            name="iris",
            factory=IrisInflator,
            params=IrisParams,
            requires={"convex-obstacles"},
            description="one IRIS iteration for convex obstacles (Deits & Tedrake "
            "2015): separating hyperplanes at the obstacles' closest points in the "
            "ellipsoid's metric, nearest first, intersected with the domain",
        ),
    ]
