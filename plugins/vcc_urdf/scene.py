"""The ``robot`` scene backend: a URDF/SDF file and its ``[scene]`` options, checked once
(Drake-free) into a small picklable :class:`RobotSceneData` that every robot checker
(``drake``, ``pybullet``, ``fcl``, the sphere model) builds from, in the main process and
in worker processes alike.

Loading checks, in this order: the file parses; every ``package://`` package resolves
(:mod:`vcc_urdf.packages`); every collision mesh file exists (``FILE: link 'L': mesh
file not found: URI (looked at PATH)``, the same message for every checker); the welds,
mimic joints, base link and robot model names fit the model, and the limit overrides
have one entry per DOF (:mod:`vcc_urdf.joints`). An SDF's joints are read by Drake, so
for an SDF the joint checks run when the ``drake`` checker builds its plant.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, fields
from pathlib import Path

from vcc_pipeline import ConfigError, SceneError

from .description import RobotDescription, describe
from .joints import check_base_link, dof_order, joint_limits, plan_welds
from .options import RobotSceneOptions
from .packages import find_package, package_of, resolve_packages, resolve_uri

__all__ = [
    "RobotSceneData",
    "RobotSceneLoader",
    "as_robot_scene",
    "load_robot_scene",
    "missing_mesh",
    "naming_file",
]


@dataclass(frozen=True)
class RobotSceneData:
    """A checked robot scene: what every robot checker needs to build itself.

    ``packages`` maps each ``package://`` name of the file to its folder; ``welds``
    maps each welded joint (mimic followers included) to its position. ``dof_names``,
    ``lower`` and ``upper`` are the DOFs and limits (overrides applied) of a URDF; for an
    SDF they are empty and ``kind`` is ``"sdf"``.
    """

    file: Path
    options: RobotSceneOptions = field(default_factory=RobotSceneOptions)
    kind: str = "urdf"
    packages: dict[str, Path] = field(default_factory=dict)
    welds: dict[str, float] = field(default_factory=dict)
    dof_names: tuple[str, ...] = ()
    lower: tuple[float, ...] = ()
    upper: tuple[float, ...] = ()
    links: tuple[str, ...] = ()

    @property
    def dimension(self) -> int:
        return len(self.dof_names)

    def resolve(self, uri: str) -> Path | None:
        """A mesh URI of the file as a path (None for unknown schemes)."""
        return resolve_uri(uri, self.file, self.packages)

    def __reduce__(self):
        # unpickled inside a Ray call, the paths point at the node's copies of the inputs
        return (_unpickle_scene, (tuple(getattr(self, f.name) for f in fields(self)),))


def _unpickle_scene(values: tuple) -> RobotSceneData:
    from vcc_pipeline.inputs import here

    return here(RobotSceneData(*values))


def missing_mesh(file: Path, link: str, uri: str, path: Path | None) -> SceneError:
    """The one message for a collision mesh that is not there, for every checker."""
    where = f" (looked at {path})" if path is not None else ""
    return SceneError(f"{file}: link {link!r}: mesh file not found: {uri}{where}")


@contextmanager
def naming_file(file: Path) -> Iterator[None]:
    """A :class:`ConfigError` raised inside that names no file is raised again naming
    ``file`` (the model the ``[scene]`` key does not fit)."""
    try:
        yield
    except ConfigError as exc:
        if exc.file is not None:
            raise
        named = ConfigError(str(exc), file=file)
        named.key, named.value, named.allowed = exc.key, exc.value, exc.allowed
        raise named from None


def _check_meshes(desc: RobotDescription, packages: dict[str, Path]) -> None:
    for link, uri, collision in desc.meshes:
        if not collision:
            continue
        path = resolve_uri(uri, desc.file, packages)
        if path is None or not path.is_file():
            raise missing_mesh(desc.file, link, uri, path)


def _check_models(desc: RobotDescription, options: RobotSceneOptions) -> None:
    for name in options.robot_models:
        if name not in desc.names:
            raise ConfigError(
                "no model instance of that name",
                key="scene.robot_models",
                value=name,
                allowed=list(desc.names),
            )


def load_robot_scene(file: Path, options: RobotSceneOptions | None = None) -> RobotSceneData:
    """Check ``file`` with ``options`` into a :class:`RobotSceneData`; raises
    :class:`SceneError` (file problems) or :class:`ConfigError` (a ``[scene]`` key that
    does not fit the model, naming it)."""
    options = options if options is not None else RobotSceneOptions()
    file = Path(file)
    if file.suffix.lower() not in (".urdf", ".sdf", ".xml"):
        raise SceneError(
            f"{file}: robot scenes are URDF (.urdf) or SDF (.sdf) files; for a "
            "polytope scene (.toml) use scene backend 'polytope'"
        )
    desc = describe(file)
    uses = [(link, uri) for link, uri, _ in desc.meshes if package_of(uri) is not None]
    packages = resolve_packages(file, uses, options.package_paths)
    _check_meshes(desc, packages)
    if desc.kind != "urdf":
        return RobotSceneData(file, options, "sdf", packages, links=desc.links)
    with naming_file(file):
        return _urdf_scene(desc, options, packages)


def _urdf_scene(desc: RobotDescription, options: RobotSceneOptions, packages) -> RobotSceneData:
    """The joint rules of a URDF checked (:mod:`vcc_urdf.joints`)."""
    file = desc.file
    _check_models(desc, options)
    joints = list(desc.joints)
    links = list(desc.links)
    welds = plan_welds(joints, options)
    check_base_link(joints, links, options)
    dofs = dof_order(joints, links, welds)
    if not dofs:
        raise SceneError(f"{file}: the model has no movable joint (nothing to plan for)")
    names = [j.name for j in dofs]
    lower, upper = joint_limits(
        file, names, [j.lower for j in dofs], [j.upper for j in dofs], options, [j.child for j in dofs]
    )
    return RobotSceneData(
        file,
        options,
        "urdf",
        packages,
        welds,
        tuple(names),
        tuple(float(v) for v in lower),
        tuple(float(v) for v in upper),
        tuple(links),
    )


def as_robot_scene(scene, options: RobotSceneOptions | None = None) -> RobotSceneData:
    """``scene`` itself when it is a checked robot scene; the scene checked from the file
    ``scene`` with ``options``, or from any scene with ``.file`` and ``.options`` (the
    ``RobotScene`` capability), by the ``robot`` scene backend's rules."""
    if isinstance(scene, (str, Path)):
        return load_robot_scene(Path(scene), options)
    if options is not None:
        raise TypeError("options are given with the file, not with a loaded scene")
    if isinstance(scene, RobotSceneData):
        return scene
    return load_robot_scene(Path(scene.file), scene.options)


class RobotSceneLoader:
    """Scene backend ``robot``: ``load(file)`` checks a URDF/SDF with the ``[scene]``
    options into a :class:`RobotSceneData`."""

    def __init__(self, params: RobotSceneOptions | None = None) -> None:
        self.params = params if params is not None else RobotSceneOptions()

    def load(self, file: Path) -> RobotSceneData:
        return load_robot_scene(file, self.params)

    def inputs(self, scene: RobotSceneData) -> list[Path]:
        """The files besides the model file that the checkers read, for runs whose tasks
        carry their inputs (a Ray cluster): every mesh the file names that exists, and
        the ``package.xml`` of each package it uses; packages installed with Python or on
        ``ROS_PACKAGE_PATH`` are left out (each node resolves those itself)."""
        from vcc_pipeline.inputs import installed

        ros = [Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
        local = {
            name: folder
            for name, folder in scene.packages.items()
            if not installed(folder) and not any(Path(folder).is_relative_to(r) for r in ros)
        }
        out = [folder / "package.xml" for folder in local.values() if (folder / "package.xml").is_file()]
        for _, uri, _ in describe(scene.file).meshes:
            name = package_of(uri)
            path = scene.resolve(uri) if name is None or name in local else None
            if path is not None and path.is_file():
                out.append(path)
        return out

    def resolve_file(self, uri: str, base_dir: Path) -> Path:
        """The model file of a ``package://NAME/path`` URI (``[scene] file``), found by
        the package rules (``package_paths``, a ``package.xml`` above ``base_dir``, the
        pipeline's folder, ``ROS_PACKAGE_PATH``, installed Python packages)."""
        name = package_of(uri)
        if name is None:
            raise ValueError(f"not a package:// URI: {uri!r}")
        folder, looked = find_package(name, Path(base_dir) / "pipeline.toml", self.params.package_paths)
        if folder is None:
            raise ValueError(f"package {name!r} not found; looked in: {'; '.join(looked)}")
        return folder / uri[len("package://") + len(name) :].lstrip("/")
