"""Capsules in a URDF: ``<capsule radius length>`` and ``<drake:capsule ...>``, as Drake
reads them (a cylinder of ``length`` along the z axis of the collision frame, capped by
half-spheres of ``radius``; ``length`` is the cylinder's, not the whole capsule's).

yourdfpy does not read them, so :func:`capsule_sizes` takes them from the file's
description and :func:`urdf_for_yourdfpy` gives yourdfpy the file with each capsule
replaced by a placeholder sphere, which keeps every collision element in its place.
"""

from __future__ import annotations

import io
import math
import xml.etree.ElementTree as ET
from pathlib import Path

from vcc_pipeline import ConfigError

from .description import RobotDescription

__all__ = ["CAPSULE_TAGS", "capsule_sizes", "urdf_for_yourdfpy"]

#: the capsule elements Drake reads in a URDF ``<geometry>``
CAPSULE_TAGS = ("capsule", "{http://drake.mit.edu}capsule")


def capsule_sizes(desc: RobotDescription) -> dict[tuple[str, int], tuple[float, float]]:
    """``(link name, index of the collision element in the link) -> (radius, length)``
    of every capsule; a missing, non-numeric or non-positive size is an error naming
    the file, the link and the attribute."""
    out: dict[tuple[str, int], tuple[float, float]] = {}
    seen: dict[str, int] = {}
    for (link, tag), attrs in zip(desc.collision_shapes, desc.collision_attributes):
        k = seen.get(link, 0)
        seen[link] = k + 1
        if tag in CAPSULE_TAGS:
            given = dict(attrs)
            out[(link, k)] = (
                _size(desc.file, link, given, "radius"),
                _size(desc.file, link, given, "length"),
            )
    return out


def _size(file: Path, link: str, attrs: dict[str, str], name: str) -> float:
    text = attrs.get(name)
    try:
        value = float(text) if text is not None else math.nan
    except ValueError:
        value = math.nan
    ok = value > 0 if name == "radius" else value >= 0
    if not (ok and math.isfinite(value)):
        rule = "a number > 0" if name == "radius" else "a number >= 0"
        raise ConfigError(
            f"link {link!r} has a <capsule> whose {name} is {text!r}; it must be {rule} (metres)",
            file=file,
            key="scene.file",
        )
    return value


def urdf_for_yourdfpy(file: Path, capsules: dict) -> Path | io.BytesIO:
    """``file`` itself when it has no capsule; else the file's XML with every capsule
    replaced by ``<sphere radius="1"/>``, as a stream yourdfpy can load."""
    if not capsules:
        return file
    root = ET.parse(file).getroot()
    for link in root.findall("link"):
        for col in link.findall("collision"):
            geometry = col.find("geometry")
            if geometry is None or len(geometry) == 0 or geometry[0].tag not in CAPSULE_TAGS:
                continue
            geometry.remove(geometry[0])
            geometry.insert(0, ET.Element("sphere", radius="1"))
    return io.BytesIO(ET.tostring(root))
