"""Capabilities: what a scene or a checker offers other backends, as Protocols.

A backend declares ``requires=(Proto, ...)``; scene and visibility backends declare
``provides=(Proto, ...)`` for the objects they return. Validation checks every stage's
requirements against what the run's scene and visibility backends provide (before any
work), and the loader checks that each loaded object really is an instance of what its
backend declared. That is the only gate: backends use the Protocol's members, never a
concrete class, so a third-party scene or checker that provides a capability works
with every backend that requires it.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["ConvexObstacle", "ConvexObstacles", "ConvexScene", "DrakePlant", "RobotScene", "describe"]


@runtime_checkable
class ConvexObstacle(Protocol):
    """A closed convex polytope ``{x : A x <= b}`` with its vertices (V, n)."""

    A: np.ndarray
    b: np.ndarray
    vertices: np.ndarray


@runtime_checkable
class ConvexObstacles(Protocol):
    """A checker whose obstacles are convex polytopes in configuration space.

    ``convex_obstacles(padded)`` returns them clipped to the box ``[lower, upper]``;
    with ``padded`` true, as the checker's queries see them (grown by its padding),
    else as the scene gives them. Required by the ``iris`` inflator.
    """

    lower: np.ndarray
    upper: np.ndarray

    def convex_obstacles(self, padded: bool = True) -> Sequence[ConvexObstacle]: ...


@runtime_checkable
class ConvexScene(Protocol):
    """A scene made of a box domain ``[lower, upper]`` and convex obstacles."""

    lower: np.ndarray
    upper: np.ndarray
    obstacles: Sequence[ConvexObstacle]


@runtime_checkable
class RobotScene(Protocol):
    """A robot scene described by a model file (URDF/SDF) and the ``[scene]`` options.

    Backends that need their own view of the robot (a Drake plant for IRIS-NP, a
    sphere model) build it from ``file`` and ``options``; the object is picklable, so
    worker processes rebuild the same view.
    """

    file: Path
    options: object


@runtime_checkable
class DrakePlant(Protocol):
    """A checker with a Drake plant, required by the Drake inflators (IRIS-NP, IRIS-ZO).

    ``drake_plant()`` returns the ``(RobotDiagram, MultibodyPlant)`` pair,
    ``drake_collision_checker()`` the ``pydrake.planning.SceneGraphCollisionChecker``,
    and ``rebuild_args()`` a picklable tuple from which a worker process builds the
    same checker.
    """

    def drake_plant(self) -> tuple: ...

    def drake_collision_checker(self) -> object: ...

    def rebuild_args(self) -> tuple: ...


def describe(capabilities: Sequence[type]) -> str:
    """``A, B`` for messages: the capabilities' names, sorted."""
    return ", ".join(sorted(c.__name__ for c in capabilities)) or "nothing"
