"""A Drake-free model of a fixed-base URDF robot scene, shared by the ``fcl`` and
``pybullet`` checkers.

:func:`load_urdf_model` parses a URDF (with yourdfpy, no meshes loaded by it) into a
:class:`UrdfModel`: links, the kinematic tree, the DOFs, every link's collision
geometry (boxes, cylinders, spheres, capsules, meshes as the convex hull of their
vertices, read with trimesh), and the link pairs that are checked, following the same
rules as the ``drake`` backend (docs/robot-scenes.md) so a scene gives the same answers
with ``visibility.backend`` = drake, pybullet, fcl (or spheres, conservatively):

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
  vertices, scaled; ``package://NAME/...`` resolves as for every robot checker
  (:mod:`vcc_urdf.packages`);
- capsules: ``<capsule>`` and ``<drake:capsule>`` (``radius``, ``length`` of the
  cylinder along z), as Drake reads them (:mod:`vcc_urdf.capsules`);
- a collision shape the model does not read (an ellipsoid, an empty ``<geometry>``)
  or a mesh it cannot read is an input error naming the link and the key, never
  dropped: a checker without that shape would call colliding configurations free;
- welds, mimic joints, the base link and the limits are checked once, by the ``robot``
  scene backend (:mod:`vcc_urdf.scene`), whose :class:`RobotSceneData` this model is
  built from.

Kinematics is vectorised over many configurations: :meth:`UrdfModel.link_poses` maps
(N, n) configurations to (N, L, 4, 4) world transforms of every link.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vcc_pipeline import ConfigError, SceneError

from .capsules import CAPSULE_TAGS, capsule_sizes, urdf_for_yourdfpy
from .description import RobotDescription, describe
from .joints import joint_limits
from .options import RobotSceneOptions, box_transform
from .packages import find_package, package_of, resolve_uri
from .scene import RobotSceneData, load_robot_scene, missing_mesh

__all__ = [
    "UrdfSceneOptions",
    "RobotSceneOptions",
    "UrdfModel",
    "Geometry",
    "load_urdf_model",
    "urdf_model",
    "joint_limits",
]

#: The former name of :class:`~vcc_urdf.options.RobotSceneOptions` (same keys).
UrdfSceneOptions = RobotSceneOptions


@dataclass
class Geometry:
    """One collision shape of a link, in the link's frame.

    ``kind`` is ``box`` (``size`` full extents), ``cylinder`` (``size`` = radius,
    length; axis z), ``sphere`` (``size`` = radius,), ``capsule`` (``size`` = radius,
    length of the cylinder between the two half-spheres; axis z, as Drake's
    ``Capsule``) or ``convex`` (``vertices`` (V, 3) of the hull, in the geometry frame,
    scaled; ``faces`` (F, 3)).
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
            r, length = self.size
            return np.zeros(3), np.array([r, r, 0.5 * length])
        if self.kind == "sphere":
            return np.zeros(3), np.full(3, self.size[0])
        if self.kind == "capsule":
            r, length = self.size
            return np.zeros(3), np.array([r, r, 0.5 * length + r])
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
    return box_transform((*xyz, 0.0, 0.0, 0.0, *rpy))


# -- meshes ---------------------------------------------------------------------------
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
        raise SceneError(f"{path}: could not read the mesh: {_first_line(exc)}") from None
    out = (np.ascontiguousarray(hull.vertices, dtype=float), np.ascontiguousarray(hull.faces, dtype=np.int64))
    _HULLS[key] = out
    return out


def resolve_mesh_uri(uri: str, model_file: Path, package_paths=()) -> Path | None:
    """A mesh ``filename`` as a path (relative to the model file, ``file://`` or
    ``package://``, resolved as in :mod:`vcc_urdf.packages`); None when it cannot be."""
    name = package_of(uri)
    packages = {}
    if name is not None:
        folder, _ = find_package(name, Path(model_file), package_paths)
        packages = {} if folder is None else {name: folder}
    return resolve_uri(uri, Path(model_file), packages)


# -- loading ----------------------------------------------------------------------------
def load_urdf_model(file: Path, options: RobotSceneOptions | None = None) -> UrdfModel:
    """Parse ``file`` into a :class:`UrdfModel`. Raises :class:`SceneError` (file
    problems) or :class:`ConfigError` (a ``[scene]`` key that does not fit the model)."""
    return urdf_model(load_robot_scene(Path(file), options))


def urdf_model(scene: RobotSceneData) -> UrdfModel:
    """The :class:`UrdfModel` of a checked robot scene (see :mod:`vcc_urdf.scene`)."""
    file, options = Path(scene.file), scene.options
    if scene.kind != "urdf":
        raise SceneError(
            f"{file}: the pybullet and fcl backends read URDF (.urdf) robot scenes; for an "
            "SDF use visibility backend 'drake', for a polytope scene (.toml) 'polytope'"
        )
    capsules = capsule_sizes(check_collision_shapes(file))
    robot = _read_urdf(file, capsules)
    tree = _Tree.build(file, robot)
    tree.weld(scene.welds)
    order = tree.order(file)
    dof, dof_names = tree.dofs(order)
    if tuple(dof_names) != tuple(scene.dof_names):  # both follow joints.dof_order's rule
        raise SceneError(
            f"{file}: internal error: DOFs {dof_names} differ from the scene's {list(scene.dof_names)}"
        )
    geometries, is_extra = _geometries(robot, tree.index, scene, capsules)
    group = tree.welded_groups()
    pairs, pads = _checked_pairs(geometries, group, tree.parent, options)
    return UrdfModel(
        file=file,
        name=robot.name,
        link_names=tree.link_names,
        parent=tree.parent,
        origin=tree.origin,
        joint_type=tree.joint_type,
        axis=tree.axis,
        dof=dof,
        order=order,
        dof_names=dof_names,
        lower=np.array(scene.lower, dtype=float),
        upper=np.array(scene.upper, dtype=float),
        geometries=geometries,
        group=group,
        pairs=pairs,
        pair_padding=pads,
        is_extra=np.array(is_extra, dtype=bool),
    )


#: The collision shapes the URDF model reads (``Geometry.kind``: box, cylinder, sphere,
#: capsule, convex from a mesh); Drake also reads these (``<drake:capsule>`` included).
SHAPES = ("box", "cylinder", "sphere", "capsule", "mesh")
_DRAKE_READS = ("{http://drake.mit.edu}ellipsoid",)


def check_collision_shapes(file: Path) -> RobotDescription:
    """Every collision element of the URDF has a shape the model reads (returns the
    file's description). A shape left out would make a checker optimistic (call
    colliding configurations free, unlike Drake on the same file), so it is an error
    naming the link, the shape and the key."""
    desc = describe(Path(file))
    for link, tag in desc.collision_shapes:
        if tag in SHAPES or tag in CAPSULE_TAGS:
            continue
        what = f"a <{_short(tag)}> collision geometry" if tag else "a collision element with no geometry"
        drake = tag in _DRAKE_READS
        raise ConfigError(
            f"link {link!r} has {what}, which the pybullet, fcl and spheres checkers "
            f"cannot read (they read {', '.join(SHAPES)}); leaving it out would let them "
            "call colliding configurations free"
            + ("; the drake checker reads it" if drake else "; give the link one of those shapes"),
            file=file,
            key="visibility.backend",
            allowed=["drake"] if drake else None,
        )
    return desc


def _short(tag: str) -> str:
    return tag.replace("{http://drake.mit.edu}", "drake:")


def _read_urdf(file: Path, capsules: dict):
    import yourdfpy

    source = urdf_for_yourdfpy(file, capsules)
    try:
        urdf = yourdfpy.URDF.load(
            source if not isinstance(source, Path) else str(source),
            build_scene_graph=False,
            build_collision_scene_graph=False,
            load_meshes=False,
            load_collision_meshes=False,
        )
    except Exception as exc:
        raise SceneError(f"{file}: could not parse the URDF: {_first_line(exc)}") from None
    return urdf.robot


_KINDS = {"revolute": "revolute", "continuous": "revolute", "prismatic": "prismatic", "fixed": "fixed"}


@dataclass
class _Tree:
    """The kinematic tree of a URDF, links indexed with the world at 0."""

    link_names: list[str]
    index: dict[str, int]
    parent: np.ndarray
    origin: np.ndarray
    joint_type: list[str]
    axis: np.ndarray
    joint_of: dict[int, object]
    children: dict[int, list[int]]
    joint_pos: dict[int, int]

    @classmethod
    def build(cls, file: Path, robot) -> _Tree:
        names = [link.name for link in robot.links]
        if len(set(names)) != len(names):
            raise SceneError(f"{file}: duplicate link names")
        link_names = ["world"] + [n for n in names if n != "world"]
        L = len(link_names)
        t = cls(
            link_names,
            {n: i for i, n in enumerate(link_names)},
            np.full(L, -1, dtype=int),
            np.broadcast_to(np.eye(4), (L, 4, 4)).copy(),
            ["world"] + ["fixed"] * (L - 1),
            np.zeros((L, 3)),
            {},
            {i: [] for i in range(L)},
            {},
        )
        for k, j in enumerate(robot.joints):
            t._add_joint(file, j, k)
        # Roots (other than the world) are welded to the world at their default pose.
        for r in [i for i in range(1, L) if t.parent[i] == -1]:
            t.parent[r] = 0
            t.children[0].append(r)
        return t

    def _add_joint(self, file: Path, j, k: int) -> None:
        if j.parent not in self.index or j.child not in self.index:
            raise SceneError(f"{file}: joint {j.name!r} names an unknown link")
        c, p = self.index[j.child], self.index[j.parent]
        if self.parent[c] != -1 or c == 0:
            raise SceneError(f"{file}: link {j.child!r} is the child of two joints")
        if j.type not in _KINDS:
            raise SceneError(
                f"{file}: joint {j.name!r} is a {j.type} joint; only revolute, "
                "continuous, prismatic and fixed joints are supported"
            )
        self.parent[c] = p
        self.children[p].append(c)
        self.joint_of[c] = j
        self.joint_pos[c] = k
        self.origin[c] = np.eye(4) if j.origin is None else np.asarray(j.origin, dtype=float)
        self.joint_type[c] = _KINDS[j.type]
        if self.joint_type[c] != "fixed":
            a = np.asarray(j.axis if j.axis is not None else (1.0, 0.0, 0.0), dtype=float)
            if np.linalg.norm(a) == 0:
                raise SceneError(f"{file}: joint {j.name!r} has a zero axis")
            self.axis[c] = a / np.linalg.norm(a)

    def weld(self, welds: dict[str, float]) -> None:
        """Turn the welded joints into fixed ones at their positions."""
        by_name = {j.name: c for c, j in self.joint_of.items()}
        for name, q in welds.items():
            c = by_name[name]
            self.origin[c] = self.origin[c] @ _motion(self.joint_type[c], self.axis[c], np.array([q]))[0]
            self.joint_type[c] = "fixed"

    def order(self, file: Path) -> list[int]:
        """Links depth first from the world, child joints in file order (Drake's DOF order)."""
        L = len(self.link_names)
        for k in self.children:
            self.children[k].sort(key=lambda c: self.joint_pos.get(c, L + c))
        order: list[int] = []
        stack, seen = [0], set()
        while stack:
            k = stack.pop()
            if k in seen:
                raise SceneError(f"{file}: the joints form a loop")
            seen.add(k)
            order.append(k)
            stack.extend(reversed(self.children[k]))
        if len(order) != L:
            raise SceneError(f"{file}: the joints form a loop")
        return order

    def dofs(self, order: list[int]) -> tuple[np.ndarray, list[str]]:
        dof = np.full(len(self.link_names), -1, dtype=int)
        names: list[str] = []
        for k in order:
            if self.joint_type[k] in ("revolute", "prismatic"):
                dof[k] = len(names)
                names.append(self.joint_of[k].name)
        return dof, names

    def welded_groups(self) -> np.ndarray:
        """Union-find over the fixed joints: the welded group of each link."""
        group = np.arange(len(self.link_names))

        def find(i):
            while group[i] != i:
                group[i] = group[group[i]]
                i = group[i]
            return i

        for k in range(1, len(group)):
            if self.joint_type[k] == "fixed":
                a, b = find(k), find(self.parent[k])
                group[max(a, b)] = min(a, b)
        return np.array([find(i) for i in range(len(group))])


def _geometries(
    robot, index: dict[str, int], scene: RobotSceneData, capsules: dict
) -> tuple[list[Geometry], list[bool]]:
    """Every link's collision shapes, then the ``[scene] boxes`` on the world.
    ``capsules``: :func:`~vcc_urdf.capsules.capsule_sizes` (yourdfpy saw placeholders)."""
    geometries: list[Geometry] = []
    for link in robot.links:
        for k, col in enumerate(link.collisions):
            if (link.name, k) in capsules:
                T = np.eye(4) if col.origin is None else np.asarray(col.origin, dtype=float)
                geometries.append(Geometry(index[link.name], "capsule", capsules[(link.name, k)], T))
                continue
            geometries.append(_geometry(index[link.name], col, scene, link.name))
    is_extra = [False] * len(geometries)
    for i, box in enumerate(scene.options.boxes):
        geometries.append(
            Geometry(
                0, "box", tuple(float(v) for v in box[3:6]), box_transform(box), source=f"scene.boxes[{i}]"
            )
        )
        is_extra.append(True)
    return geometries, is_extra


def _checked_pairs(geometries, group, parent, options) -> tuple[np.ndarray, np.ndarray]:
    """Drake's collision filter: no pair within a welded group, nor a joint's parent and
    child. The world (its geometry and the extra boxes) is the environment: ``padding``;
    two URDF links: ``self_padding``."""
    with_geometry = sorted({g.link for g in geometries})
    pad, self_pad = float(options.padding), options.robot_padding
    pairs, pads = [], []
    for a_i, a in enumerate(with_geometry):
        for b in with_geometry[a_i + 1 :]:
            if group[a] == group[b] or parent[a] == b or parent[b] == a:
                continue
            pairs.append((a, b))
            pads.append(pad if 0 in (a, b) else self_pad)
    return np.array(pairs, dtype=int).reshape(-1, 2), np.array(pads, dtype=float)


def _geometry(link: int, col, scene: RobotSceneData, link_name: str) -> Geometry:
    T = np.eye(4) if col.origin is None else np.asarray(col.origin, dtype=float)
    geo = col.geometry
    if geo.box is not None:
        return Geometry(link, "box", tuple(float(v) for v in geo.box.size), T)
    if geo.cylinder is not None:
        return Geometry(link, "cylinder", (float(geo.cylinder.radius), float(geo.cylinder.length)), T)
    if geo.sphere is not None:
        return Geometry(link, "sphere", (float(geo.sphere.radius),), T)
    if geo.mesh is not None:
        path = scene.resolve(geo.mesh.filename)
        if path is None or not path.is_file():
            raise missing_mesh(scene.file, link_name, geo.mesh.filename, path)
        scale = geo.mesh.scale
        if scale is None:
            scale = (1.0, 1.0, 1.0)
        elif np.isscalar(scale):
            scale = (float(scale),) * 3
        scale = tuple(float(s) for s in np.broadcast_to(np.asarray(scale, dtype=float), (3,)))
        try:
            v, f = convex_hull(path, scale)
        except SceneError as exc:
            raise ConfigError(
                f"link {link_name!r}: {exc}; a checker cannot enclose or test a shape it cannot "
                "read (fix or replace the mesh)",
                file=scene.file,
                key="scene.file",
            ) from None
        return Geometry(link, "convex", (), T, vertices=v, faces=f, source=str(path))
    raise ConfigError(
        f"link {link_name!r} has a collision element with no geometry the model reads "
        f"({', '.join(SHAPES)}); leaving it out would let a checker call colliding "
        "configurations free",
        file=scene.file,
        key="visibility.backend",
    )


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__
