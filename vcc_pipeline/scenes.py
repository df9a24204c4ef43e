"""Scene loading: the one path from a pipeline's ``[scene]`` to a scene and a checker.

The scene backend (``[scene] backend``, chosen by file suffix when left out) reads the
file into a scene object; the visibility backend builds the run's collision checker
from it. Both objects are checked against the capabilities their backends declare.
The CLI, the runner, ``vcc verify``, studies, the Python API and the test fixtures all
call :func:`load`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from .backends import stage_protocol_problem
from .checker import CollisionChecker
from .config import PipelineConfig, StageChoice
from .errors import ConfigError, InputError, SceneError, StageError

__all__ = ["LoadedScene", "load", "load_checker", "build_checker", "clearance_checker", "instantiate"]


@dataclass(frozen=True)
class LoadedScene:
    """A pipeline's scene object and the collision checker built from it."""

    scene: Any
    checker: CollisionChecker


def instantiate(choice: StageChoice) -> Any:
    """The backend object of ``choice``, checked against its stage's interface."""
    backend = choice.instantiate()
    problem = stage_protocol_problem(choice.stage, backend)
    if problem is not None:
        raise StageError(choice.stage, choice.backend, f"(from {choice.origin}) {problem}")
    return backend


def _check_provides(choice: StageChoice, obj: object, what: str) -> None:
    for cap in choice.registered.spec.provides:
        if not isinstance(obj, cap):
            raise StageError(
                choice.stage,
                choice.backend,
                f"(from {choice.origin}) declares that its {what} provides {cap.__name__}, "
                f"but the {type(obj).__name__} it returned does not",
            )


def load_scene_object(config: PipelineConfig) -> Any:
    """The scene object of ``config`` (raises SceneError naming the file and backend)."""
    choice = config.scene
    loader = instantiate(choice)
    try:
        scene = loader.load(config.scene_file)
    except InputError:
        raise
    except Exception as exc:
        raise SceneError(
            f"{config.scene_file}: the {choice.backend!r} scene backend could not load "
            f"it: {type(exc).__name__}: {exc}"
        ) from exc
    _check_provides(choice, scene, "scene")
    return scene


def build_checker(config: PipelineConfig, scene: Any, choice: StageChoice | None = None) -> CollisionChecker:
    """The checker of the visibility backend ``choice`` (default: the pipeline's) on ``scene``."""
    choice = choice if choice is not None else config.stages["visibility"]
    backend = instantiate(choice)
    try:
        checker = backend.checker(scene)
    except InputError:
        raise
    except Exception as exc:
        raise SceneError(
            f"{config.scene_file}: the {choice.backend!r} visibility backend could not "
            f"build its checker: {type(exc).__name__}: {exc}"
        ) from exc
    if not isinstance(checker, CollisionChecker):
        raise StageError(
            "visibility",
            choice.backend,
            f"(from {choice.origin}) checker() did not return a CollisionChecker",
        )
    _check_provides(choice, checker, "checker")
    return checker


def load(config: PipelineConfig) -> LoadedScene:
    """Load ``config``'s scene and build its collision checker (raises InputError)."""
    scene = load_scene_object(config)
    return LoadedScene(scene, build_checker(config, scene))


def load_checker(config: PipelineConfig) -> CollisionChecker:
    """Shorthand for ``load(config).checker``."""
    return load(config).checker


def clearance_checker(config: PipelineConfig, exact: StageChoice) -> CollisionChecker:
    """The checker of the visibility backend ``exact`` on the scene loaded again with its
    ``padding`` and ``self_padding`` grown by ``pipeline.sample_clearance``: what free
    samples must also pass (:class:`~vcc_pipeline.checker.ClearanceFilter`). Raises
    ConfigError for a scene whose ``[scene]`` keys have no padding."""
    clearance = config.pipeline.sample_clearance
    options = config.scene_options
    if not hasattr(options, "padding"):
        raise ConfigError(
            f"the {config.scene.backend!r} scene has no [scene] padding to grow",
            file=config.source,
            key="pipeline.sample_clearance",
            value=clearance,
            allowed="0 for this scene; a clearance for URDF scenes",
        )
    robot = getattr(options, "robot_padding", options.padding)
    grown = dataclasses.replace(options, padding=options.padding + clearance, self_padding=robot + clearance)
    padded = dataclasses.replace(config, scene=dataclasses.replace(config.scene, params=grown))
    return build_checker(padded, load_scene_object(padded), exact)
