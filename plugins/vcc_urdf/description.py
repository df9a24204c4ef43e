"""What a robot file says, read without Drake: links, joints (:class:`JointInfo`), the
mesh files each link uses and the model name. URDF is read fully; of an SDF only the
links and mesh URIs are read (its joints are Drake's to read)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vcc_pipeline import SceneError

from .joints import JointInfo, Mimic

__all__ = ["RobotDescription", "describe"]


@dataclass(frozen=True)
class RobotDescription:
    """A robot file's links, joints, mesh references (``(link, uri, collision)``) and,
    of a URDF, each collision element's shape (``(link, tag)``: the geometry's first
    child element, e.g. ``box``; ``""`` when it has none) and, in the same order, that
    element's attributes (``(("length", "0.3"), ("radius", "0.04"))``)."""

    file: Path
    kind: str  # "urdf" or "sdf"
    names: tuple[str, ...]  # model names (the URDF's <robot name>, the SDF's <model name>s)
    links: tuple[str, ...]
    joints: tuple[JointInfo, ...] = ()
    meshes: tuple[tuple[str, str, bool], ...] = field(default=())
    collision_shapes: tuple[tuple[str, str], ...] = field(default=())
    collision_attributes: tuple[tuple[tuple[str, str], ...], ...] = field(default=())


def describe(file: Path) -> RobotDescription:
    """Read ``file`` (.urdf, or .sdf / .xml); raises :class:`SceneError`."""
    file = Path(file)
    if not file.is_file():
        raise SceneError(f"{file}: model file not found")
    try:
        root = ET.parse(file).getroot()
    except ET.ParseError as exc:
        raise SceneError(f"{file}: could not parse the model file: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(f"{file}: cannot read the model file: {exc}") from None
    if root.tag == "robot":
        return _describe_urdf(file, root)
    if root.tag == "sdf":
        return _describe_sdf(file, root)
    raise SceneError(f"{file}: not a URDF (<robot>) or SDF (<sdf>) file (root element <{root.tag}>)")


def _float(text: str | None, default: float) -> float:
    return default if text is None else float(text)


def _urdf_joint(file: Path, el: ET.Element) -> JointInfo:
    name, kind = el.get("name", ""), el.get("type", "")
    parent, child = el.find("parent"), el.find("child")
    if parent is None or child is None:
        raise SceneError(f"{file}: joint {name!r} lacks its <parent> or <child> link")
    lo, hi = -np.inf, np.inf
    limit = el.find("limit")
    if kind != "continuous" and limit is not None:
        lo, hi = _float(limit.get("lower"), 0.0), _float(limit.get("upper"), 0.0)
    m = el.find("mimic")
    mimic = (
        None
        if m is None
        else Mimic(m.get("joint", ""), _float(m.get("multiplier"), 1.0), _float(m.get("offset"), 0.0))
    )
    return JointInfo(name, kind, parent.get("link", ""), child.get("link", ""), lo, hi, mimic)


def _describe_urdf(file: Path, root: ET.Element) -> RobotDescription:
    links = tuple(el.get("name", "") for el in root.findall("link"))
    try:
        joints = tuple(_urdf_joint(file, j) for j in root.findall("joint"))
    except ValueError as exc:
        raise SceneError(f"{file}: a joint limit or mimic value is not a number: {exc}") from None
    meshes = []
    for link in root.findall("link"):
        for part in ("collision", "visual"):
            for el in link.findall(f"{part}/geometry/mesh"):
                meshes.append((link.get("name", ""), el.get("filename", ""), part == "collision"))
    shapes, attributes = [], []
    for link in root.findall("link"):
        for col in link.findall("collision"):
            geometry = col.find("geometry")
            empty = geometry is None or len(geometry) == 0
            shapes.append((link.get("name", ""), "" if empty else geometry[0].tag))
            attributes.append(() if empty else tuple(sorted(geometry[0].attrib.items())))
    return RobotDescription(
        file, "urdf", (root.get("name", ""),), links, joints, tuple(meshes), tuple(shapes), tuple(attributes)
    )


def _describe_sdf(file: Path, root: ET.Element) -> RobotDescription:
    names, links, meshes = [], [], []
    for model in root.iter("model"):
        names.append(model.get("name", ""))
        for link in model.findall("link"):
            links.append(link.get("name", ""))
            for part in ("collision", "visual"):
                for el in link.findall(f"{part}/geometry/mesh/uri"):
                    meshes.append((link.get("name", ""), (el.text or "").strip(), part == "collision"))
    return RobotDescription(file, "sdf", tuple(names), tuple(links), (), tuple(meshes))
