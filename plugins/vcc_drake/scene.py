"""Robot scenes for Drake: a checked robot scene (:class:`vcc_urdf.scene.RobotSceneData`,
from the ``robot`` scene backend) -> a MultibodyPlant and a SceneGraphCollisionChecker.

:func:`build_scene` is the one way a Drake scene is built, in the main process and in
the inflators' worker processes alike (Drake objects do not pickle, so workers rebuild
it from the picklable scene data). The scene rules (welds, mimic joints, limits, boxes,
packages) are checked once, Drake-free, by :mod:`vcc_urdf`; here they are applied:

- the packages the scene resolved are added to Drake's package map (nothing else is
  looked up, nothing downloaded);
- the model text is parsed from memory when it needs changes, line for line the same as
  the file: ``<mimic>`` elements are blanked (a mimic follower is welded with its leader,
  and Drake cannot remove a joint of a plant holding a coupler constraint), and collision
  meshes Drake cannot read are replaced: a .stl (or .STL) by an .obj twin beside it when
  there is one, otherwise converted with trimesh into a cache (``mesh_cache`` or
  ``$VCC_CACHE_DIR/meshes`` or ``~/.cache/vcc_pipeline/meshes``). The model file is
  never edited. Drake's parser warnings are collected and logged as one line naming the
  user's file and lines;
- welded joints are looked up by name after every removal (a removed joint is gone);
- every root link (a link that is the child of no joint) is welded to the world at its
  default pose; every remaining non-fixed joint is a DOF, in Drake's position order;
- fixed links and the ``[scene] boxes`` are obstacles.
"""

from __future__ import annotations

import hashlib
import logging
import multiprocessing
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vcc_pipeline import ConfigError, SceneError
from vcc_urdf.joints import JointInfo, check_base_link, joint_limits, plan_welds
from vcc_urdf.options import RobotSceneOptions
from vcc_urdf.scene import RobotSceneData, naming_file

log = logging.getLogger("vcc_pipeline")

__all__ = ["DrakeSceneOptions", "DrakeScene", "build_scene", "mesh_cache_dir"]

#: The former name of :class:`vcc_urdf.options.RobotSceneOptions` (same keys).
DrakeSceneOptions = RobotSceneOptions


def mesh_cache_dir(options: RobotSceneOptions) -> Path:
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
_MIMIC_RE = re.compile(r"<mimic\b[^>]*/>|<mimic\b[^>]*>.*?</mimic\s*>", re.S)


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
        raise SceneError(
            f"{stl}: the .stl mesh holds no solid (no triangles or fewer than 4 "
            "distinct vertices); Drake cannot use it for collisions"
        )
    try:
        cache.mkdir(parents=True, exist_ok=True)
        tmp = out.with_suffix(f".tmp{os.getpid()}")
        mesh.export(tmp, file_type="obj")
        os.replace(tmp, out)
    except Exception as exc:
        raise SceneError(f"{stl}: could not convert the .stl mesh to .obj: {exc}") from None
    return out


def _blank(m: re.Match) -> str:
    """The matched text as blanks, its line breaks kept (line numbers stay the file's)."""
    return re.sub(r"[^\n]", " ", m.group(0))


def _rewrite_text(text: str, scene: RobotSceneData) -> str | None:
    """The model text with ``<mimic>`` blanked, .stl meshes replaced by .obj files and the
    other relative mesh paths made absolute (the text is parsed from memory); None when
    nothing needs rewriting."""
    changed = False
    cache = mesh_cache_dir(scene.options)

    def stl(m: re.Match) -> str:
        nonlocal changed
        uri = m.group("path").strip()
        path = scene.resolve(uri) if uri.lower().endswith(".stl") else None
        if path is None or not path.is_file():
            return m.group(0)  # collision meshes were checked by the scene; not a .stl
        twin = path.with_suffix(".obj")
        obj = twin if twin.is_file() else _convert_stl(path, cache)
        changed = True
        return f"{m.group('pre')}file://{obj.resolve()}{m.group('post')}"

    new = _MESH_RE.sub(stl, text)
    if scene.kind == "urdf" and _MIMIC_RE.search(new):
        new = _MIMIC_RE.sub(_blank, new)
        changed = True
    if not changed:
        return None
    base = Path(scene.file).resolve().parent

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


class _ParserWarnings(logging.Filter):
    """Holds back Drake's warnings while a model is parsed, each mapped to the user's
    file (``<literal-string>.urdf:47`` -> ``FILE:47``), and logs them as one line."""

    _LINE = re.compile(r"^(?:<literal-string>\.\w+|[^:\s]+\.(?:urdf|sdf|xml)):(\d+):\s*(?:warning:\s*)?")

    def __init__(self, file: Path) -> None:
        super().__init__()
        self.file = file
        self.found: dict[str, list[str]] = {}

    def filter(self, record: logging.LogRecord) -> bool:
        if record.levelno < logging.WARNING:
            return True
        text = record.getMessage().strip()
        m = self._LINE.match(text)
        line, what = (m.group(1), text[m.end() :]) if m else ("?", text)
        self.found.setdefault(what.splitlines()[0] if what else text, []).append(line)
        return False

    def __enter__(self) -> _ParserWarnings:
        logging.getLogger("drake").addFilter(self)
        return self

    def __exit__(self, *exc) -> None:
        logging.getLogger("drake").removeFilter(self)
        if not self.found or multiprocessing.parent_process() is not None:
            return  # worker processes rebuild the same scene: the parent has said it
        count = sum(len(v) for v in self.found.values())
        parts = [
            f"{what} (line{'s' if len(lines) > 1 else ''} {', '.join(lines)})"
            for what, lines in self.found.items()
        ]
        log.warning(
            "%s: Drake's parser: %d warning%s: %s",
            self.file,
            count,
            "s" if count > 1 else "",
            "; ".join(parts),
        )


def _add_packages(package_map, packages: dict[str, Path]) -> None:
    for name, folder in packages.items():
        if package_map.Contains(name):
            if Path(package_map.GetPath(name)).resolve() == Path(folder).resolve():
                continue
            package_map.Remove(name)
        package_map.Add(name, str(folder))


def _parse(parser, scene: RobotSceneData) -> list:
    """Add the scene's model(s) to ``parser``'s plant; the model instances."""
    file = Path(scene.file)
    parser.SetAutoRenaming(True)
    _add_packages(parser.package_map(), scene.packages)
    try:
        text = file.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(f"{file}: cannot read the model file: {exc}") from None
    _warn_escaping_paths(file, text)
    rewritten = _rewrite_text(text, scene)
    with _ParserWarnings(file):
        try:
            if rewritten is None:
                models = parser.AddModels(str(file.resolve()))
            else:
                models = parser.AddModelsFromString(rewritten, "sdf" if scene.kind == "sdf" else "urdf")
        except SceneError:
            raise
        except Exception as exc:
            raise SceneError(f"{file}: Drake could not parse the model: {_first_line(exc)}") from None
    if not models:
        raise SceneError(f"{file}: the file holds no model")
    return models


_DRAKE_KINDS = {"revolute": "revolute", "prismatic": "prismatic", "weld": "fixed"}


def _plant_joints(plant) -> list[JointInfo]:
    """The plant's joints as the shared joint table (an SDF's welds are checked on it)."""
    out = []
    for ji in plant.GetJointIndices():
        j = plant.get_joint(ji)
        n = j.num_positions()
        kind = _DRAKE_KINDS.get(j.type_name(), j.type_name())
        lo = float(j.position_lower_limits()[0]) if n == 1 else -np.inf
        hi = float(j.position_upper_limits()[0]) if n == 1 else np.inf
        out.append(JointInfo(j.name(), kind, j.parent_body().name(), j.child_body().name(), lo, hi))
    return out


def _weld_joints(plant, welds: dict[str, float]) -> None:
    """Weld each joint at its position. Joints are looked up by name each time: removing
    a joint invalidates the objects of the removed one."""
    from pydrake.common.eigen_geometry import AngleAxis
    from pydrake.math import RigidTransform

    for name, q in welds.items():
        joint = plant.GetJointByName(name)
        kind = joint.type_name()
        if kind == "revolute":
            X_FM = RigidTransform(AngleAxis(q, joint.revolute_axis()), np.zeros(3))
        elif kind == "prismatic":
            X_FM = RigidTransform(joint.translation_axis() * q)
        else:
            raise ConfigError(
                f"is a {kind} joint; only revolute and prismatic joints can be welded",
                key="scene.weld_joints",
                value=name,
            )
        parent, child = joint.frame_on_parent(), joint.frame_on_child()
        _remove_actuators(plant, joint.index())
        try:
            plant.RemoveJoint(joint)
        except RuntimeError as exc:
            raise SceneError(
                f"joint {name!r}: Drake cannot weld it: {_first_line(exc)} (a "
                "<mimic> element or another constraint on the model?)"
            ) from None
        plant.WeldFrames(parent, child, X_FM)


def _remove_actuators(plant, joint_index) -> None:
    """Remove the actuators of a joint about to be welded (an SDF's joints have one)."""
    for ai in list(plant.GetJointActuatorIndices()):
        actuator = plant.get_joint_actuator(ai)
        if actuator.joint().index() == joint_index:
            plant.RemoveJointActuator(actuator)


def _weld_roots(plant, models) -> None:
    """Weld every root body of ``models`` to the world at its default pose."""
    world = plant.world_body()
    children = {plant.get_joint(j).child_body().index() for j in plant.GetJointIndices()}
    getter = getattr(plant, "GetDefaultFloatingBaseBodyPose", None) or plant.GetDefaultFreeBodyPose
    for m in models:
        for bi in plant.GetBodyIndices(m):
            if bi != world.index() and bi not in children:
                body = plant.get_body(bi)
                plant.WeldFrames(world.body_frame(), body.body_frame(), getter(body))


def _add_boxes(plant, boxes) -> None:
    from pydrake.geometry import Box
    from pydrake.math import RigidTransform, RollPitchYaw
    from pydrake.multibody.plant import CoulombFriction

    for i, box in enumerate(boxes):
        rpy = np.asarray(box[6:9], dtype=float) if len(box) == 9 else np.zeros(3)
        X = RigidTransform(RollPitchYaw(rpy), np.asarray(box[:3], dtype=float))
        plant.RegisterCollisionGeometry(
            plant.world_body(), X, Box(*box[3:6]), f"vcc_box_{i}", CoulombFriction(0.9, 0.5)
        )


def _robot_instances(plant, models, options: RobotSceneOptions) -> list:
    """The robot's model instances: ``[scene] robot_models``, or every instance with a
    movable joint (all of those must be in the robot)."""
    movable = sorted(
        {
            plant.get_joint(ji).model_instance()
            for ji in plant.GetJointIndices()
            if plant.get_joint(ji).num_positions() > 0
        },
        key=int,
    )
    if not options.robot_models:
        return movable
    available = [plant.GetModelInstanceName(mi) for mi in models]
    robot = []
    for name in options.robot_models:
        if not plant.HasModelInstanceNamed(name):
            raise ConfigError(
                "no model instance of that name", key="scene.robot_models", value=name, allowed=available
            )
        robot.append(plant.GetModelInstanceByName(name))
    missing = [m for m in movable if m not in robot]
    if missing:
        raise ConfigError(
            "leaves out model instances with movable joints: "
            + ", ".join(plant.GetModelInstanceName(m) for m in missing),
            key="scene.robot_models",
            value=list(options.robot_models),
        )
    return robot


def _collision_checker(
    builder, robot, options: RobotSceneOptions, edge_step: float, num_threads: int, file: Path
):
    from pydrake.common import Parallelism
    from pydrake.planning import CollisionCheckerParams, SceneGraphCollisionChecker

    params = CollisionCheckerParams()
    params.model = builder.Build()
    params.robot_model_instances = list(robot)
    params.edge_step_size = float(edge_step)
    params.env_collision_padding = float(options.padding)
    params.self_collision_padding = options.robot_padding
    params.implicit_context_parallelism = Parallelism(max(1, int(num_threads)))
    # No configuration_distance_function: Drake's default (LinearDistanceAndInterpolation
    # Provider, weight 1 per revolute / prismatic DOF) is the Euclidean distance, computed
    # in C++. A Python callback here would take the GIL on every edge check and serialise
    # Drake's parallel edge checks (VisibilityGraph, IrisFromCliqueCover).
    try:
        return SceneGraphCollisionChecker(params)
    except Exception as exc:
        raise SceneError(f"{file}: Drake could not build a collision checker: {_first_line(exc)}") from None


def _welds(plant, models, scene: RobotSceneData) -> dict[str, float]:
    """The scene's welds (a URDF's were planned Drake-free); an SDF's are planned here
    on the plant's joints, by the same rules."""
    if scene.kind == "urdf":
        return dict(scene.welds)
    joints = _plant_joints(plant)
    links = [plant.get_body(b).name() for m in models for b in plant.GetBodyIndices(m)]
    welds = plan_welds(joints, scene.options)
    check_base_link(joints, links, scene.options)
    return welds


def build_scene(scene: RobotSceneData, *, edge_step: float = 0.05, num_threads: int = 1) -> DrakeScene:
    """Build the Drake plant and collision checker of a checked robot scene.

    Raises :class:`SceneError` (file problems) or :class:`ConfigError` (a ``[scene]``
    option that does not fit the model, naming the file and the key).
    """
    with naming_file(Path(scene.file)):
        return _build(scene, edge_step, num_threads)


def _build(scene: RobotSceneData, edge_step: float, num_threads: int) -> DrakeScene:
    from pydrake.planning import RobotDiagramBuilder

    file, options = Path(scene.file), scene.options
    builder = RobotDiagramBuilder(time_step=0.0)
    plant = builder.plant()
    models = _parse(builder.parser(), scene)
    _weld_joints(plant, _welds(plant, models, scene))
    _weld_roots(plant, models)
    _add_boxes(plant, options.boxes)
    plant.Finalize()
    n = plant.num_positions()
    if n == 0:
        raise SceneError(f"{file}: the model has no movable joint (nothing to plan for)")
    if plant.num_velocities() != n:
        raise SceneError(f"{file}: quaternion (ball or floating) joints are not supported")
    dof_names = _dof_names(plant)
    if scene.kind == "urdf" and tuple(dof_names) != tuple(scene.dof_names):
        log.warning(
            "%s: Drake orders the DOFs %s, the other robot checkers %s; limit "
            "overrides follow Drake's order here",
            file,
            dof_names,
            list(scene.dof_names),
        )
    lower, upper = joint_limits(
        file, dof_names, plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits(), options
    )
    robot = _robot_instances(plant, models, options)
    checker = _collision_checker(builder, robot, options, edge_step, num_threads, file)
    return DrakeScene(
        diagram=checker.model(),
        plant=checker.plant(),
        checker=checker,
        lower=lower,
        upper=upper,
        dof_names=dof_names,
        robot_models=[checker.plant().GetModelInstanceName(m) for m in robot],
    )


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
