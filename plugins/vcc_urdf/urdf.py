"""A Drake-free model of a fixed-base URDF robot scene, shared by the ``fcl`` and
``pybullet`` checkers.

:func:`load_urdf_model` parses a URDF (with yourdfpy, no meshes loaded by it) into a
:class:`UrdfModel`: links, the kinematic tree, the DOFs, every link's collision
geometry (boxes, cylinders, spheres, meshes as the convex hull of their vertices, read
with trimesh), and the link pairs that are checked, following the same rules as the
``drake`` backend (docs/robot-scenes.md) so a scene gives the same answers with
``visibility.backend`` = drake, pybullet or fcl:

- every root link is welded to the world at its default pose (fixed base); a link
  named ``world`` is the world;
- every non-fixed joint (revolute, continuous, prismatic) is a DOF, ordered as Drake
  orders positions: depth first from the world, a link's child joints in file order;
- limits come from the file unless ``[scene] lower`` / ``upper`` override them;
  ``weld_joints`` turns joints into fixed ones at ``weld_positions``;
- ``[scene] boxes`` are extra obstacles on the world;
- collision filtering is Drake's (SceneGraphCollisionChecker on a MultibodyPlant):
  links welded together (a welded group, the world's included) never collide with each
  other, nor the parent and child links of any joint; every other pair is checked;
- padding: a pair of URDF links uses ``self_padding`` (Drake counts every body of the
  URDF as the robot), a pair with an extra box uses ``padding``;
- meshes: the convex hull (Drake's collision geometry for meshes) of the mesh's
  vertices, scaled; ``package://NAME/...`` resolves through a ``package.xml`` named
  NAME above the file, or to an installed Python package NAME (``pybullet_data``).

Kinematics is vectorised over many configurations: :meth:`UrdfModel.link_poses` maps
(N, n) configurations to (N, L, 4, 4) world transforms of every link.
"""

from __future__ import annotations

import importlib.util
import logging
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vcc_pipeline import ConfigError, SceneError, param

log = logging.getLogger("vcc_pipeline")

__all__ = ["UrdfSceneOptions", "UrdfModel", "Geometry", "load_urdf_model"]


@dataclass(frozen=True)
class UrdfSceneOptions:
    """The ``[scene]`` keys (besides ``file``) of the ``pybullet`` and ``fcl`` visibility
    backends: the same names and meanings as the ``drake`` backend's."""

    robot_models: tuple[str, ...] = param(
        (),
        "model instances that are the robot; a URDF holds one model (the <robot> name), "
        "so this only checks the name",
    )
    base_link: str | None = param(
        None, "a link that must exist and be a root link (welded to the world); check only"
    )
    weld_joints: tuple[str, ...] = param(
        (), "revolute/prismatic joints to weld (removed from the DOFs) at weld_positions"
    )
    weld_positions: tuple[float, ...] | None = param(
        None, "positions of the welded joints (default 0, clipped to the joint's limits)"
    )
    lower: tuple[float, ...] | None = param(None, "joint lower limits overriding the file's, one per DOF")
    upper: tuple[float, ...] | None = param(None, "joint upper limits overriding the file's, one per DOF")
    boxes: tuple[tuple[float, ...], ...] = param(
        (),
        "extra obstacle boxes welded to the world, each [x, y, z, size_x, size_y, size_z] "
        "or [x, y, z, size_x, size_y, size_z, roll, pitch, yaw]",
    )
    padding: float = param(0.0, "collision padding (metres) between the robot and the extra boxes", ge=0)
    self_padding: float | None = param(
        None, "collision padding between the URDF's links; default: padding", ge=0
    )
    mesh_cache: Path | None = param(
        None, "accepted for compatibility with the drake backend (meshes are read directly)"
    )


@dataclass
class Geometry:
    """One collision shape of a link, in the link's frame.

    ``kind`` is ``box`` (``size`` full extents), ``cylinder`` (``size`` = radius,
    length; axis z), ``sphere`` (``size`` = radius,) or ``convex`` (``vertices`` (V, 3)
    of the hull, in the geometry frame, scaled; ``faces`` (F, 3)).
    """

    link: int
    kind: str
    size: tuple[float, ...]
    origin: np.ndarray  # (4, 4) geometry frame in the link frame
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None
    source: str = ""

    def local_box(self) -> tuple[np.ndarray, np.ndarray]:
        """Centre and half extents of a box around the shape, in the geometry frame."""
        if self.kind == "box":
            return np.zeros(3), 0.5 * np.asarray(self.size, dtype=float)
        if self.kind == "cylinder":
            r, l = self.size
            return np.zeros(3), np.array([r, r, 0.5 * l])
        if self.kind == "sphere":
            return np.zeros(3), np.full(3, self.size[0])
        lo, hi = self.vertices.min(axis=0), self.vertices.max(axis=0)
        return 0.5 * (lo + hi), 0.5 * (hi - lo)


@dataclass
class UrdfModel:
    """A loaded scene. Links are indexed 0..L-1 with the world at 0."""

    file: Path
    name: str
    link_names: list[str]
    parent: np.ndarray  # (L,) parent link index, -1 for the world
    origin: np.ndarray  # (L, 4, 4) joint frame in the parent link's frame
    joint_type: list[str]  # per link: "world", "fixed", "revolute", "prismatic"
    axis: np.ndarray  # (L, 3) joint axis in the joint frame
    dof: np.ndarray  # (L,) index of the link's DOF, -1 for none
    order: list[int]  # links in an order where parents come first
    dof_names: list[str]
    lower: np.ndarray
    upper: np.ndarray
    geometries: list[Geometry]
    group: np.ndarray  # (L,) welded group of each link (the world's group is group[0])
    pairs: np.ndarray  # (P, 2) link pairs checked, i < j
    pair_padding: np.ndarray  # (P,)
    is_extra: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))  # per geometry

    @property
    def num_links(self) -> int:
        return len(self.link_names)

    @property
    def dimension(self) -> int:
        return len(self.dof_names)

    def link_poses(self, q: np.ndarray) -> np.ndarray:
        """World transforms (N, L, 4, 4) of every link for configurations ``q`` (N, n)."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        N = q.shape[0]
        T = np.empty((N, self.num_links, 4, 4))
        T[:, 0] = np.eye(4)
        for link in self.order[1:]:
            p = self.parent[link]
            J = self.parent_pose_fixed(link)
            M = T[:, p] @ J  # (N, 4, 4)
            d = self.dof[link]
            if d >= 0:
                M = M @ _motion(self.joint_type[link], self.axis[link], q[:, d])
            T[:, link] = M
        return T

    def parent_pose_fixed(self, link: int) -> np.ndarray:
        return self.origin[link]

    def geometry_poses(self, q: np.ndarray, link_poses: np.ndarray | None = None) -> np.ndarray:
        """World transforms (N, G, 4, 4) of every geometry."""
        T = self.link_poses(q) if link_poses is None else link_poses
        links = np.array([g.link for g in self.geometries], dtype=int)
        origins = np.stack([g.origin for g in self.geometries]) if self.geometries else np.zeros((0, 4, 4))
        return T[:, links] @ origins[None]


# -- kinematics helpers -----------------------------------------------------------------
def _motion(kind: str, axis: np.ndarray, q: np.ndarray) -> np.ndarray:
    N = q.shape[0]
    M = np.broadcast_to(np.eye(4), (N, 4, 4)).copy()
    if kind == "prismatic":
        M[:, :3, 3] = q[:, None] * axis[None, :]
        return M
    x, y, z = axis
    c, s = np.cos(q), np.sin(q)
    C = 1.0 - c
    M[:, 0, 0] = c + x * x * C
    M[:, 0, 1] = x * y * C - z * s
    M[:, 0, 2] = x * z * C + y * s
    M[:, 1, 0] = y * x * C + z * s
    M[:, 1, 1] = c + y * y * C
    M[:, 1, 2] = y * z * C - x * s
    M[:, 2, 0] = z * x * C - y * s
    M[:, 2, 1] = z * y * C + x * s
    M[:, 2, 2] = c + z * z * C
    return M


def rpy_matrix(xyz, rpy) -> np.ndarray:
    """URDF origin: R = Rz(yaw) Ry(pitch) Rx(roll), then the translation."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    T = np.eye(4)
    T[:3, :3] = [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
    T[:3, 3] = np.asarray(xyz, dtype=float)
    return T


# -- mesh paths -------------------------------------------------------------------------
def resolve_mesh_uri(uri: str, model_file: Path) -> Path | None:
    """A mesh ``filename`` as a path: relative to the model file, ``file://``, or
    ``package://NAME/...`` (a ``package.xml`` named NAME in a folder above the model
    file, else an installed Python package NAME). None when it cannot be resolved."""
    uri = uri.strip()
    base = model_file.resolve().parent
    if uri.startswith("package://"):
        pkg, _, sub = uri[len("package://"):].partition("/")
        for folder in [base, *base.parents]:
            manifest = folder / "package.xml"
            if manifest.is_file():
                try:
                    name = ET.parse(manifest).getroot().findtext("name", "").strip()
                except ET.ParseError:
                    name = ""
                if name == pkg:
                    return folder / sub
            if (folder / pkg / "package.xml").is_file():
                return folder / pkg / sub
        spec = importlib.util.find_spec(pkg) if pkg.isidentifier() else None
        if spec is not None and spec.submodule_search_locations:
            return Path(list(spec.submodule_search_locations)[0]) / sub
        return None
    if uri.startswith("file://"):
        return Path(uri[len("file://"):])
    if "://" in uri:
        return None
    p = Path(uri)
    return p if p.is_absolute() else base / p


_HULLS: dict[tuple[str, tuple[float, ...]], tuple[np.ndarray, np.ndarray]] = {}


def convex_hull(path: Path, scale: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and triangles of the convex hull of a mesh file's vertices, scaled."""
    key = (str(path.resolve()), tuple(scale))
    if key in _HULLS:
        return _HULLS[key]
    import trimesh

    try:
        mesh = trimesh.load(path, force="mesh")
        pts = np.asarray(mesh.vertices, dtype=float) * np.asarray(scale, dtype=float)
        hull = trimesh.convex.convex_hull(pts)
    except Exception as exc:
        raise SceneError(f"{path}: could not read the mesh: {exc}") from None
    out = (np.ascontiguousarray(hull.vertices, dtype=float), np.ascontiguousarray(hull.faces, dtype=np.int64))
    _HULLS[key] = out
    return out


# -- loading ----------------------------------------------------------------------------
def load_urdf_model(file: Path, options: UrdfSceneOptions | None = None) -> UrdfModel:
    """Parse ``file`` into a :class:`UrdfModel`. Raises :class:`SceneError` (file
    problems) or :class:`ConfigError` (a ``[scene]`` key that does not fit the model)."""
    import yourdfpy

    options = options if options is not None else UrdfSceneOptions()
    file = Path(file)
    if not file.is_file():
        raise SceneError(f"{file}: model file not found")
    if file.suffix.lower() != ".urdf":
        raise SceneError(
            f"{file}: the pybullet and fcl backends read URDF (.urdf) robot scenes; for an "
            "SDF use visibility backend 'drake', for a polytope scene (.toml) 'polytope'"
        )
    try:
        urdf = yourdfpy.URDF.load(
            str(file), build_scene_graph=False, build_collision_scene_graph=False,
            load_meshes=False, load_collision_meshes=False,
        )
    except Exception as exc:
        raise SceneError(f"{file}: could not parse the URDF: {_first_line(exc)}") from None
    robot = urdf.robot
    if options.robot_models and any(m != robot.name for m in options.robot_models):
        bad = [m for m in options.robot_models if m != robot.name][0]
        raise ConfigError("no model instance of that name", key="scene.robot_models",
                          value=bad, allowed=[robot.name])

    names = [l.name for l in robot.links]
    if len(set(names)) != len(names):
        raise SceneError(f"{file}: duplicate link names")
    has_world = "world" in names
    link_names = ["world"] + [n for n in names if n != "world"]
    index = {n: i for i, n in enumerate(link_names)}
    L = len(link_names)
    parent = np.full(L, -1, dtype=int)
    origin = np.broadcast_to(np.eye(4), (L, 4, 4)).copy()
    joint_type = ["world"] + ["fixed"] * (L - 1)
    axis = np.zeros((L, 3))
    joint_of: dict[int, object] = {}
    children: dict[int, list[int]] = {i: [] for i in range(L)}
    for j in robot.joints:
        if j.parent not in index or j.child not in index:
            raise SceneError(f"{file}: joint {j.name!r} names an unknown link")
        c, p = index[j.child], index[j.parent]
        if parent[c] != -1 or c == 0:
            raise SceneError(f"{file}: link {j.child!r} is the child of two joints")
        parent[c] = p
        children[p].append(c)
        joint_of[c] = j
        origin[c] = np.eye(4) if j.origin is None else np.asarray(j.origin, dtype=float)
        t = j.type
        if t in ("revolute", "continuous"):
            joint_type[c] = "revolute"
        elif t == "prismatic":
            joint_type[c] = "prismatic"
        elif t == "fixed":
            joint_type[c] = "fixed"
        else:
            raise SceneError(f"{file}: joint {j.name!r} is a {t} joint; only revolute, "
                             "continuous, prismatic and fixed joints are supported")
        if joint_type[c] != "fixed":
            a = np.asarray(j.axis if j.axis is not None else (1.0, 0.0, 0.0), dtype=float)
            norm = np.linalg.norm(a)
            if norm == 0:
                raise SceneError(f"{file}: joint {j.name!r} has a zero axis")
            axis[c] = a / norm
    # Roots (other than the world) are welded to the world at their default pose.
    roots = [i for i in range(1, L) if parent[i] == -1]
    for r in roots:
        parent[r] = 0
        children[0].append(r)
    if options.base_link is not None:
        if options.base_link not in index:
            raise ConfigError("no link of that name in the model", key="scene.base_link",
                              value=options.base_link, allowed=link_names[1:] if has_world else names)
        b = index[options.base_link]
        if b != 0 and joint_type[b] != "fixed":
            raise ConfigError("is the child of a movable joint, not the robot's base",
                              key="scene.base_link", value=options.base_link)

    # Welds asked for.
    if options.weld_positions is not None and len(options.weld_positions) != len(options.weld_joints):
        raise ConfigError(
            f"has {len(options.weld_positions)} entries for {len(options.weld_joints)} weld_joints",
            key="scene.weld_positions", value=list(options.weld_positions),
        )
    by_name = {j.name: index[j.child] for j in robot.joints}
    for i, name in enumerate(options.weld_joints):
        movable = [j.name for j in robot.joints if joint_type[index[j.child]] != "fixed"]
        if name not in by_name:
            raise ConfigError("no joint of that name in the model", key="scene.weld_joints",
                              value=name, allowed=movable)
        c = by_name[name]
        if joint_type[c] == "fixed":
            raise ConfigError("is a fixed joint already", key="scene.weld_joints", value=name,
                              allowed=movable)
        lo, hi = _limits(joint_of[c])
        q = float(np.clip(0.0 if options.weld_positions is None else options.weld_positions[i], lo, hi))
        origin[c] = origin[c] @ _motion(joint_type[c], axis[c], np.array([q]))[0]
        joint_type[c] = "fixed"

    # Depth-first order from the world, child joints in file order (Drake's DOF order).
    joint_pos = {index[j.child]: k for k, j in enumerate(robot.joints)}
    for k in children:
        children[k].sort(key=lambda c: joint_pos.get(c, L + c))
    order: list[int] = []
    stack = [0]
    seen = set()
    while stack:
        k = stack.pop()
        if k in seen:
            raise SceneError(f"{file}: the joints form a loop")
        seen.add(k)
        order.append(k)
        stack.extend(reversed(children[k]))
    if len(order) != L:
        raise SceneError(f"{file}: the joints form a loop")
    dof = np.full(L, -1, dtype=int)
    dof_names, lower, upper = [], [], []
    for k in order:
        if joint_type[k] in ("revolute", "prismatic"):
            dof[k] = len(dof_names)
            j = joint_of[k]
            dof_names.append(j.name)
            lo, hi = _limits(j)
            lower.append(lo)
            upper.append(hi)
    n = len(dof_names)
    if n == 0:
        raise SceneError(f"{file}: the model has no movable joint (nothing to plan for)")
    lower = np.array(lower, dtype=float)
    upper = np.array(upper, dtype=float)
    lower, upper = joint_limits(file, dof_names, lower, upper, options)

    # Collision geometry.
    geometries: list[Geometry] = []
    for link in robot.links:
        li = index[link.name]
        for col in link.collisions:
            g = _geometry(li, col, file, link.name)
            if g is not None:
                geometries.append(g)
    is_extra = [False] * len(geometries)
    for i, box in enumerate(options.boxes):
        if len(box) not in (6, 9) or min(box[3:6]) <= 0:
            raise ConfigError("each box is [x, y, z, size_x, size_y, size_z] (+ roll, pitch, yaw) "
                              "with positive sizes", key=f"scene.boxes[{i}]", value=list(box))
        rpy = box[6:9] if len(box) == 9 else (0.0, 0.0, 0.0)
        geometries.append(Geometry(0, "box", tuple(float(v) for v in box[3:6]),
                                   rpy_matrix(box[:3], rpy), source=f"scene.boxes[{i}]"))
        is_extra.append(True)

    # Welded groups (union-find over fixed joints) and the checked pairs.
    group = np.arange(L)

    def find(i):
        while group[i] != i:
            group[i] = group[group[i]]
            i = group[i]
        return i

    for k in range(1, L):
        if joint_type[k] == "fixed":
            a, b = find(k), find(parent[k])
            group[max(a, b)] = min(a, b)
    group = np.array([find(i) for i in range(L)])
    with_geometry = sorted({g.link for g in geometries})
    pad = float(options.padding)
    self_pad = pad if options.self_padding is None else float(options.self_padding)
    pairs, pads = [], []
    for a_i, a in enumerate(with_geometry):
        for b in with_geometry[a_i + 1:]:
            if group[a] == group[b] or parent[a] == b or parent[b] == a:
                continue
            pairs.append((a, b))
            # The world (its own geometry and the extra boxes) is Drake's environment;
            # every URDF link is the robot.
            pads.append(pad if 0 in (a, b) else self_pad)
    return UrdfModel(
        file=file, name=robot.name, link_names=link_names, parent=parent, origin=origin,
        joint_type=joint_type, axis=axis, dof=dof, order=order, dof_names=dof_names,
        lower=lower, upper=upper, geometries=geometries, group=group,
        pairs=np.array(pairs, dtype=int).reshape(-1, 2), pair_padding=np.array(pads, dtype=float),
        is_extra=np.array(is_extra, dtype=bool),
    )


def _limits(joint) -> tuple[float, float]:
    if joint.type == "continuous" or joint.limit is None:
        lo, hi = -np.inf, np.inf
        if joint.limit is not None and joint.type != "continuous":
            lo = joint.limit.lower if joint.limit.lower is not None else -np.inf
            hi = joint.limit.upper if joint.limit.upper is not None else np.inf
        return float(lo), float(hi)
    lo = joint.limit.lower if joint.limit.lower is not None else 0.0
    hi = joint.limit.upper if joint.limit.upper is not None else 0.0
    return float(lo), float(hi)


def _geometry(link: int, col, file: Path, link_name: str) -> Geometry | None:
    T = np.eye(4) if col.origin is None else np.asarray(col.origin, dtype=float)
    geo = col.geometry
    if geo.box is not None:
        return Geometry(link, "box", tuple(float(v) for v in geo.box.size), T)
    if geo.cylinder is not None:
        return Geometry(link, "cylinder", (float(geo.cylinder.radius), float(geo.cylinder.length)), T)
    if geo.sphere is not None:
        return Geometry(link, "sphere", (float(geo.sphere.radius),), T)
    if geo.mesh is not None:
        path = resolve_mesh_uri(geo.mesh.filename, file)
        if path is None or not path.is_file():
            raise SceneError(f"{file}: mesh file not found: {geo.mesh.filename} (link {link_name!r}"
                             + (f", looked at {path})" if path is not None else ")"))
        scale = geo.mesh.scale
        if scale is None:
            scale = (1.0, 1.0, 1.0)
        elif np.isscalar(scale):
            scale = (float(scale),) * 3
        scale = tuple(float(s) for s in np.broadcast_to(np.asarray(scale, dtype=float), (3,)))
        v, f = convex_hull(path, scale)
        return Geometry(link, "convex", (), T, vertices=v, faces=f, source=str(path))
    log.warning("%s: link %r has a collision element with no supported geometry; ignored",
                file, link_name)
    return None


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def joint_limits(file, dof_names: list[str], lower: np.ndarray, upper: np.ndarray, options):
    """The model's joint limits with ``[scene] lower / upper`` applied, checked: one
    entry per DOF, finite, lower below upper. Shared by every URDF checker."""
    n = len(dof_names)
    lower, upper = np.array(lower, dtype=float), np.array(upper, dtype=float)
    for key, given, target in (("lower", options.lower, lower), ("upper", options.upper, upper)):
        if given is not None:
            if len(given) != n:
                raise ConfigError(
                    f"has {len(given)} entries; the model has {n} DOFs ({', '.join(dof_names)})",
                    key=f"scene.{key}", value=list(given),
                )
            target[:] = given
    bad = [dof_names[i] for i in range(n) if not (np.isfinite(lower[i]) and np.isfinite(upper[i]))]
    if bad:
        raise SceneError(f"{file}: joint limits are unbounded for {', '.join(bad)}; give them in "
                         "the model or override them with [scene] lower / upper")
    if np.any(lower >= upper):
        i = int(np.flatnonzero(lower >= upper)[0])
        raise ConfigError(f"lower limit {lower[i]} is not below upper limit {upper[i]} for {dof_names[i]}",
                          key="scene.lower" if options.lower is not None else "scene.upper")
    return lower, upper
