"""Robot scenes for Drake: a URDF/SDF (robot + fixed obstacles) -> a collision checker.

:func:`build_scene` is the one way a scene is built, in the main process and in the
inflators' worker processes alike (Drake objects do not pickle, so workers rebuild the
scene from the file and the :class:`DrakeSceneOptions`).

Conventions (DESIGN.md "Scene files"):

- every root link (a link that is the child of no joint) is welded to the world at its
  default pose, so a URDF whose base link is not attached to ``world`` is fixed-base;
- every non-fixed joint is a degree of freedom, in Drake's position order; its limits
  come from the file unless ``[scene] lower`` / ``upper`` override them; unbounded
  limits (continuous joints) are an error unless overridden;
- fixed links (welded to the world) and the ``[scene] boxes`` are obstacles;
- collision meshes: Drake reads .obj; a .stl (or .STL) mesh is replaced by an .obj twin
  beside it when there is one, otherwise converted with trimesh into a cache
  (``mesh_cache`` or ``$VCC_CACHE_DIR/meshes`` or ``~/.cache/vcc_pipeline/meshes``).
  The model file is never edited; a rewritten copy is parsed from memory;
- ``package://NAME/...`` resolves through a ``package.xml`` above the file, or, when NAME
  is an installed Python package (``pybullet_data``), to that package's folder.
"""

from __future__ import annotations

import hashlib
import logging
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vcc_pipeline import ConfigError, SceneError, param
from vcc_urdf.urdf import joint_limits

log = logging.getLogger("vcc_pipeline")

__all__ = ["DrakeSceneOptions", "DrakeScene", "build_scene", "mesh_cache_dir"]


@dataclass(frozen=True)
class DrakeSceneOptions:
    """The ``[scene]`` keys (besides ``file``) of the ``drake`` visibility backend."""

    robot_models: tuple[str, ...] = param(
        (),
        "names of the model instances that are the robot (their bodies are checked "
        "against everything else and each other); default: every model instance with "
        "a movable joint",
    )
    base_link: str | None = param(
        None,
        "a link that must exist and be a root link (welded to the world); root links "
        "are welded to the world in any case, this only checks the name",
    )
    weld_joints: tuple[str, ...] = param(
        (),
        "names of revolute/prismatic joints to weld (removed from the DOFs) at "
        "weld_positions (default 0, clipped to the joint's limits)",
    )
    weld_positions: tuple[float, ...] | None = param(
        None, "positions of the welded joints, one per weld_joints entry"
    )
    lower: tuple[float, ...] | None = param(
        None, "joint lower limits overriding the file's, one per DOF (radians / metres)"
    )
    upper: tuple[float, ...] | None = param(
        None, "joint upper limits overriding the file's, one per DOF"
    )
    boxes: tuple[tuple[float, ...], ...] = param(
        (),
        "extra obstacle boxes welded to the world, each [x, y, z, size_x, size_y, "
        "size_z] or [x, y, z, size_x, size_y, size_z, roll, pitch, yaw] (metres, radians)",
    )
    padding: float = param(
        0.0, "collision padding (metres) between the robot and the environment", ge=0
    )
    self_padding: float | None = param(
        None, "collision padding between robot links; default: padding", ge=0
    )
    mesh_cache: Path | None = param(
        None, "folder for .obj conversions of .stl meshes (default: user cache folder)"
    )


def mesh_cache_dir(options: DrakeSceneOptions) -> Path:
    if options.mesh_cache is not None:
        return Path(options.mesh_cache)
    root = os.environ.get("VCC_CACHE_DIR")
    if root:
        return Path(root) / "meshes"
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "vcc_pipeline" / "meshes"


@dataclass
class DrakeScene:
    """A loaded robot scene."""

    diagram: object  # pydrake.planning.RobotDiagram
    plant: object  # MultibodyPlant
    checker: object  # pydrake.planning.SceneGraphCollisionChecker
    lower: np.ndarray
    upper: np.ndarray
    dof_names: list[str]
    robot_models: list[str]


_MESH_RE = re.compile(
    r"""(?P<pre>(?:filename\s*=\s*["'])|(?:<uri>\s*))(?P<path>[^"'<>]+?)(?P<post>\s*(?:["']|</uri>))"""
)


def _resolve_uri(uri: str, base: Path, package_map) -> Path | None:
    if uri.startswith("package://"):
        rest = uri[len("package://"):]
        pkg, _, sub = rest.partition("/")
        if package_map is None or not package_map.Contains(pkg):
            return None
        return Path(package_map.GetPath(pkg)) / sub
    if uri.startswith("file://"):
        return Path(uri[len("file://"):])
    if "://" in uri:
        return None
    p = Path(uri)
    return p if p.is_absolute() else (base / p)


def _convert_stl(stl: Path, cache: Path) -> Path:
    data = stl.read_bytes()
    digest = hashlib.sha1(data).hexdigest()[:16]
    out = cache / f"{stl.stem}-{digest}.obj"
    if out.is_file():
        return out
    try:
        import trimesh
    except ImportError as exc:  # pragma: no cover - trimesh is a dependency
        raise SceneError(f"{stl}: .stl meshes need trimesh to convert them ({exc})") from None
    try:
        mesh = trimesh.load(stl, force="mesh")
    except Exception as exc:
        raise SceneError(f"{stl}: could not read the .stl mesh: {exc}") from None
    if len(getattr(mesh, "faces", ())) == 0 or len(np.unique(np.asarray(mesh.vertices), axis=0)) < 4:
        raise SceneError(f"{stl}: the .stl mesh holds no solid (no triangles or fewer than 4 "
                         "distinct vertices); Drake cannot use it for collisions")
    try:
        cache.mkdir(parents=True, exist_ok=True)
        tmp = out.with_suffix(f".tmp{os.getpid()}")
        mesh.export(tmp, file_type="obj")
        os.replace(tmp, out)
    except Exception as exc:
        raise SceneError(f"{stl}: could not convert the .stl mesh to .obj: {exc}") from None
    return out


def _rewrite_meshes(text: str, base: Path, options: DrakeSceneOptions, package_map) -> str | None:
    """The model text with .stl meshes replaced by .obj files (absolute paths), and
    every other relative mesh path made absolute; None when nothing needs rewriting."""
    changed = False
    cache = mesh_cache_dir(options)

    def repl(m: re.Match) -> str:
        nonlocal changed
        uri = m.group("path").strip()
        if not uri.lower().endswith(".stl"):
            return m.group(0)
        path = _resolve_uri(uri, base, package_map)
        if path is None:
            return m.group(0)
        if not path.is_file():
            raise SceneError(f"mesh file not found: {uri} (looked at {path})")
        twin = path.with_suffix(".obj")
        obj = twin if twin.is_file() else _convert_stl(path, cache)
        changed = True
        return f"{m.group('pre')}file://{obj.resolve()}{m.group('post')}"

    new = _MESH_RE.sub(repl, text)
    if not changed:
        return None

    # Make the remaining relative paths absolute: the text is parsed from memory.
    def absolute(m: re.Match) -> str:
        uri = m.group("path").strip()
        if "://" in uri:
            return m.group(0)
        if Path(uri).is_absolute():
            return f"{m.group('pre')}file://{uri}{m.group('post')}"
        if not re.search(r"\.(obj|vtk|gltf|glb|dae|png|jpg|mtl|sdf|urdf)$", uri, re.I):
            return m.group(0)
        return f"{m.group('pre')}file://{(base / uri).resolve()}{m.group('post')}"

    return _MESH_RE.sub(absolute, new)


def _warn_escaping_paths(file: Path, text: str) -> None:
    """Relative mesh paths resolve against the model file's folder; say so when one
    leads out of that folder, so a scene never reads files from elsewhere silently."""
    base = file.resolve().parent
    for m in _MESH_RE.finditer(text):
        uri = m.group("path").strip()
        if "://" in uri or Path(uri).is_absolute():
            continue
        target = (base / uri).resolve()
        if not target.is_relative_to(base):
            log.warning("%s: mesh path %r resolves outside the model's folder, to %s", file, uri, target)


def _add_python_packages(text: str, package_map) -> None:
    """``package://NAME/...`` with NAME unknown to Drake but an installed Python package
    (e.g. ``pybullet_data``): map NAME to that package's folder."""
    import importlib.util

    for name in sorted(set(re.findall(r"package://([A-Za-z0-9_.\-]+)/", text))):
        if package_map.Contains(name):
            continue
        spec = importlib.util.find_spec(name) if name.isidentifier() else None
        if spec is not None and spec.submodule_search_locations:
            package_map.Add(name, str(Path(list(spec.submodule_search_locations)[0]).resolve()))


def _rpy_transform(values):
    from pydrake.math import RigidTransform, RollPitchYaw

    xyz = np.asarray(values[:3], dtype=float)
    rpy = np.asarray(values[6:9], dtype=float) if len(values) == 9 else np.zeros(3)
    return RigidTransform(RollPitchYaw(rpy), xyz)


def build_scene(
    file: Path,
    options: DrakeSceneOptions | None = None,
    *,
    edge_step: float = 0.05,
    num_threads: int = 1,
) -> DrakeScene:
    """Parse ``file`` into a RobotDiagram and a SceneGraphCollisionChecker.

    Raises :class:`SceneError` (file problems) or :class:`ConfigError` (a ``[scene]``
    option that does not fit the model, naming the key).
    """
    from pydrake.common import Parallelism
    from pydrake.geometry import Box
    from pydrake.multibody.plant import CoulombFriction
    from pydrake.planning import (
        CollisionCheckerParams,
        RobotDiagramBuilder,
        SceneGraphCollisionChecker,
    )

    options = options if options is not None else DrakeSceneOptions()
    file = Path(file)
    if not file.is_file():
        raise SceneError(f"{file}: model file not found")
    ext = file.suffix.lower()
    if ext not in (".urdf", ".sdf", ".xml"):
        raise SceneError(
            f"{file}: the drake backend reads URDF (.urdf) or SDF (.sdf) robot scenes; "
            "for a polytope scene (.toml) use visibility backend 'polytope'"
        )
    kind = "sdf" if ext == ".sdf" else "urdf"

    builder = RobotDiagramBuilder(time_step=0.0)
    plant = builder.plant()
    parser = builder.parser()
    parser.SetAutoRenaming(True)
    try:
        parser.package_map().PopulateUpstreamToDrive(str(file.resolve()))
    except Exception:
        pass
    try:
        text = file.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(f"{file}: cannot read the model file: {exc}") from None
    _add_python_packages(text, parser.package_map())
    _warn_escaping_paths(file, text)
    rewritten = _rewrite_meshes(text, file.resolve().parent, options, parser.package_map())
    try:
        if rewritten is None:
            models = parser.AddModels(str(file.resolve()))
        else:
            models = parser.AddModelsFromString(rewritten, kind)
    except SceneError:
        raise
    except Exception as exc:
        raise SceneError(f"{file}: Drake could not parse the model: {_first_line(exc)}") from None
    if not models:
        raise SceneError(f"{file}: the file holds no model")

    world = plant.world_body()
    # Weld joints asked for.
    if options.weld_positions is not None and len(options.weld_positions) != len(options.weld_joints):
        raise ConfigError(
            f"has {len(options.weld_positions)} entries for {len(options.weld_joints)} "
            "weld_joints", key="scene.weld_positions", value=list(options.weld_positions),
        )
    all_joints = [plant.get_joint(j) for j in plant.GetJointIndices()]
    joint_names = [j.name() for j in all_joints]
    for i, name in enumerate(options.weld_joints):
        matches = [j for j in all_joints if j.name() == name]
        if not matches:
            raise ConfigError(
                "no joint of that name in the model", key="scene.weld_joints", value=name,
                allowed=[n for n, j in zip(joint_names, all_joints) if j.num_positions() > 0],
            )
        joint = matches[0]
        _weld_joint(plant, joint, None if options.weld_positions is None else options.weld_positions[i])

    # Weld every root link to the world at its default pose.
    joints = [plant.get_joint(j) for j in plant.GetJointIndices()]
    children = {j.child_body().index() for j in joints}
    roots = []
    for m in models:
        for bi in plant.GetBodyIndices(m):
            body = plant.get_body(bi)
            if bi != world.index() and bi not in children:
                roots.append(body)
    for body in roots:
        getter = getattr(plant, "GetDefaultFloatingBaseBodyPose", None) or plant.GetDefaultFreeBodyPose
        X = getter(body)
        plant.WeldFrames(world.body_frame(), body.body_frame(), X)
    if options.base_link is not None:
        names = [plant.get_body(b).name() for m in models for b in plant.GetBodyIndices(m)]
        if options.base_link not in names:
            raise ConfigError("no link of that name in the model", key="scene.base_link",
                              value=options.base_link, allowed=names)
        if options.base_link not in [b.name() for b in roots] + ["world"]:
            attached = [j.name() for j in joints if j.child_body().name() == options.base_link]
            if any(plant.get_joint(plant.GetJointByName(a).index()).num_positions() > 0 for a in attached):
                raise ConfigError("is the child of a movable joint, not the robot's base",
                                  key="scene.base_link", value=options.base_link)

    # Extra obstacle boxes.
    for i, box in enumerate(options.boxes):
        if len(box) not in (6, 9) or min(box[3:6]) <= 0:
            raise ConfigError(
                "each box is [x, y, z, size_x, size_y, size_z] (+ roll, pitch, yaw) with "
                "positive sizes", key=f"scene.boxes[{i}]", value=list(box),
            )
        plant.RegisterCollisionGeometry(
            world, _rpy_transform(box), Box(*box[3:6]), f"vcc_box_{i}", CoulombFriction(0.9, 0.5)
        )

    plant.Finalize()
    n = plant.num_positions()
    if n == 0:
        raise SceneError(f"{file}: the model has no movable joint (nothing to plan for)")
    if plant.num_velocities() != n:
        raise SceneError(f"{file}: quaternion (ball or floating) joints are not supported")

    lower = np.array(plant.GetPositionLowerLimits(), dtype=float)
    upper = np.array(plant.GetPositionUpperLimits(), dtype=float)
    dof_names = _dof_names(plant)
    lower, upper = joint_limits(file, dof_names, lower, upper, options)

    # Robot model instances.
    movable = sorted({
        j.model_instance() for j in (plant.get_joint(ji) for ji in plant.GetJointIndices())
        if j.num_positions() > 0
    }, key=int)
    if options.robot_models:
        robot = []
        available = [plant.GetModelInstanceName(plant.GetModelInstanceByName(plant.GetModelInstanceName(mi)))
                     for mi in models]
        for name in options.robot_models:
            if not plant.HasModelInstanceNamed(name):
                raise ConfigError("no model instance of that name", key="scene.robot_models",
                                  value=name, allowed=available)
            robot.append(plant.GetModelInstanceByName(name))
        missing = [m for m in movable if m not in robot]
        if missing:
            raise ConfigError(
                "leaves out model instances with movable joints: "
                + ", ".join(plant.GetModelInstanceName(m) for m in missing),
                key="scene.robot_models", value=list(options.robot_models),
            )
    else:
        robot = movable

    diagram = builder.Build()
    params = CollisionCheckerParams()
    params.model = diagram
    params.robot_model_instances = list(robot)
    params.edge_step_size = float(edge_step)
    params.env_collision_padding = float(options.padding)
    params.self_collision_padding = float(
        options.padding if options.self_padding is None else options.self_padding
    )
    params.implicit_context_parallelism = Parallelism(max(1, int(num_threads)))
    # No configuration_distance_function: Drake's default (LinearDistanceAndInterpolation
    # Provider, weight 1 per revolute / prismatic DOF) is the Euclidean distance, computed
    # in C++. A Python callback here would take the GIL on every edge check and serialise
    # Drake's parallel edge checks (VisibilityGraph, IrisFromCliqueCover).
    try:
        checker = SceneGraphCollisionChecker(params)
    except Exception as exc:
        raise SceneError(f"{file}: Drake could not build a collision checker: {_first_line(exc)}") from None
    return DrakeScene(
        diagram=checker.model(),
        plant=checker.plant(),
        checker=checker,
        lower=lower,
        upper=upper,
        dof_names=dof_names,
        robot_models=[checker.plant().GetModelInstanceName(m) for m in robot],
    )


def _weld_joint(plant, joint, position) -> None:
    from pydrake.common.eigen_geometry import AngleAxis
    from pydrake.math import RigidTransform
    from pydrake.multibody.tree import PrismaticJoint, RevoluteJoint

    lo = float(joint.position_lower_limits()[0]) if joint.num_positions() == 1 else -np.inf
    hi = float(joint.position_upper_limits()[0]) if joint.num_positions() == 1 else np.inf
    q = float(np.clip(0.0 if position is None else position, lo, hi))
    if isinstance(joint, RevoluteJoint):
        X_FM = RigidTransform(AngleAxis(q, joint.revolute_axis()), np.zeros(3))
    elif isinstance(joint, PrismaticJoint):
        X_FM = RigidTransform(joint.translation_axis() * q)
    else:
        raise ConfigError(
            f"is a {joint.type_name()} joint; only revolute and prismatic joints can be welded",
            key="scene.weld_joints", value=joint.name(),
        )
    parent = joint.frame_on_parent()
    child = joint.frame_on_child()
    plant.RemoveJoint(joint)
    plant.WeldFrames(parent, child, X_FM)


def _dof_names(plant) -> list[str]:
    names = [""] * plant.num_positions()
    for ji in plant.GetJointIndices():
        j = plant.get_joint(ji)
        for k in range(j.num_positions()):
            names[j.position_start() + k] = j.name() if j.num_positions() == 1 else f"{j.name()}[{k}]"
    return names


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__
