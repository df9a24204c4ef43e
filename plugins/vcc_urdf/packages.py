"""``package://NAME/...`` and other mesh paths of a robot scene, resolved once for every
checker.

A package NAME is looked for, in this order (the first match wins):

1. ``[scene] package_paths``: each folder is NAME itself (its ``package.xml`` names
   NAME, or the folder is called NAME), or holds such a folder;
2. the folders above the model file: one whose ``package.xml`` names NAME, or one with
   a sub-folder NAME holding a ``package.xml`` (ROS's layout);
3. ``ROS_PACKAGE_PATH``: each folder and the folders below it (three levels), by the
   same rule as 1;
4. installed Python packages: an importable package NAME (``pybullet_data``), or a
   folder ``share/NAME`` installed by a Python distribution (cmeel's
   ``site-packages/cmeel.prefix/share/NAME``, as ``example-robot-data`` installs it,
   or ``<prefix>/share/NAME``).

A package that is not found is one :class:`~vcc_pipeline.SceneError` naming the model
file, the link that uses it and every place looked in.
"""

from __future__ import annotations

import importlib.util
import os
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

from vcc_pipeline import SceneError

__all__ = ["find_package", "resolve_packages", "resolve_uri", "package_of"]


def package_of(uri: str) -> str | None:
    """NAME of a ``package://NAME/...`` URI, else None."""
    uri = uri.strip()
    if not uri.startswith("package://"):
        return None
    return uri[len("package://") :].partition("/")[0]


def _manifest_name(folder: Path) -> str | None:
    manifest = folder / "package.xml"
    if not manifest.is_file():
        return None
    try:
        return (ET.parse(manifest).getroot().findtext("name") or "").strip()
    except (ET.ParseError, OSError):
        return None


def _is_package(folder: Path, name: str) -> bool:
    """``folder`` is package ``name``: its package.xml names it, or the folder is called
    ``name`` and holds a package.xml."""
    found = _manifest_name(folder)
    return found is not None and (found == name or folder.name == name)


def _in_folder(folder: Path, name: str) -> Path | None:
    if _is_package(folder, name) or (folder.name == name and folder.is_dir()):
        return folder
    if (folder / name).is_dir():
        return folder / name
    return None


def _upstream(model_file: Path, name: str) -> Path | None:
    base = model_file.resolve().parent
    for folder in [base, *base.parents]:
        if _manifest_name(folder) == name:
            return folder
        if _is_package(folder / name, name):
            return folder / name
    return None


def _ros_package_path(name: str) -> tuple[Path | None, list[str]]:
    roots = [Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
    for root in roots:
        if not root.is_dir():
            continue
        for folder, dirs, _ in os.walk(root):
            depth = len(Path(folder).relative_to(root).parts)
            if _is_package(Path(folder), name):
                return Path(folder), []
            if depth >= 3:
                dirs[:] = []
    return None, [
        f"ROS_PACKAGE_PATH ({', '.join(map(str, roots))})" if roots else "ROS_PACKAGE_PATH (not set)"
    ]


def _python_share(name: str) -> Path | None:
    spec = importlib.util.find_spec(name) if name.isidentifier() else None
    if spec is not None and spec.submodule_search_locations:
        return Path(list(spec.submodule_search_locations)[0])
    prefixes = [Path(p) / "cmeel.prefix" for p in sys.path if p]
    prefixes += [Path(sys.prefix), Path(sys.base_prefix)]
    for prefix in prefixes:
        folder = prefix / "share" / name
        if folder.is_dir():
            return folder
    return None


def find_package(name: str, model_file: Path, package_paths=()) -> tuple[Path | None, list[str]]:
    """The folder of package ``name`` and, when it is not found, the places looked in."""
    for folder in map(Path, package_paths):
        found = _in_folder(folder, name)
        if found is not None:
            return found.resolve(), []
    upstream = _upstream(model_file, name)
    if upstream is not None:
        return upstream, []
    ros, ros_looked = _ros_package_path(name)
    if ros is not None:
        return ros.resolve(), []
    python = _python_share(name)
    if python is not None:
        return python.resolve(), []
    looked = [
        f"[scene] package_paths ({', '.join(map(str, package_paths))})"
        if package_paths
        else "[scene] package_paths (none given)",
        f"package.xml files above {model_file.resolve().parent}",
        *ros_looked,
        f"installed Python packages (import {name}, site-packages/cmeel.prefix/share/"
        f"{name}, {sys.prefix}/share/{name})",
    ]
    return None, looked


def resolve_packages(file: Path, uses, package_paths=()) -> dict[str, Path]:
    """Folder of every package named by ``uses`` (``(link, uri)`` pairs); raises a
    :class:`SceneError` naming the file, the link and the places looked in."""
    out: dict[str, Path] = {}
    for link, uri in uses:
        name = package_of(uri)
        if name is None or name in out:
            continue
        folder, looked = find_package(name, file, package_paths)
        if folder is None:
            raise SceneError(
                f"{file}: link {link!r}: unknown package {name!r} in {uri}; looked in "
                + "; ".join(looked)
                + ". Add its folder to [scene] package_paths"
            )
        out[name] = folder
    return out


def resolve_uri(uri: str, model_file: Path, packages: dict[str, Path]) -> Path | None:
    """A mesh URI as a path: ``package://`` through ``packages``, ``file://``, or relative
    to the model file's folder. None for other schemes and unknown packages."""
    uri = uri.strip()
    name = package_of(uri)
    if name is not None:
        folder = packages.get(name)
        return None if folder is None else Path(folder) / uri[len("package://") + len(name) + 1 :]
    if uri.startswith("file://"):
        return Path(uri[len("file://") :])
    if "://" in uri:
        return None
    p = Path(uri)
    return p if p.is_absolute() else model_file.resolve().parent / p
