"""The files a run reads, sent with its Ray tasks: no disk shared with the driver.

The driver lists the files a run reads (:func:`input_files`: the scene file, the files
its scene backend says the scene refers to, such as a robot's meshes, and each path
parameter naming a file, such as ``sampler.seeds_file``) and packs them
(:func:`pack`): each file's bytes go into Ray's object store once, keyed by the SHA-256
of their content. A task carries the small :class:`InputBundle` (paths, digests, object
references). On a worker, :func:`materialise` writes the files into a folder of its
node's temporary directory, laid out as the driver's absolute paths below that folder,
so references between the files (a URDF's relative mesh paths) keep working; a file
already on the node (same digest) is not fetched again. :func:`localize` then rewrites
each path of the task that names a packed file, or a folder holding one, to the copy,
and :func:`restore` maps the copies' paths in the run's text outputs back to the
driver's.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import os
import shutil
import sys
import sysconfig
import tempfile
import typing
import uuid
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any

__all__ = [
    "InputBundle",
    "input_files",
    "installed",
    "pack",
    "materialise",
    "localize",
    "active",
    "here",
    "restore",
]


@dataclass(frozen=True)
class InputBundle:
    """The input files of one or more runs, as a task carries them."""

    #: (absolute driver path, SHA-256 of the content) of every file, sorted by path
    files: tuple[tuple[str, str], ...]
    #: SHA-256 -> the Ray object reference of the file's bytes
    blobs: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)

    @property
    def key(self) -> str:
        """A digest of the paths and contents: the name of the bundle's folder on a node."""
        h = hashlib.sha256()
        for path, digest in self.files:
            h.update(f"{path}\0{digest}\n".encode())
        return h.hexdigest()[:32]

    def mapped(self) -> frozenset[str]:
        """The driver paths :func:`localize` rewrites: each file and the folders above it
        (``/`` aside)."""
        out: set[str] = set()
        for path, _ in self.files:
            p = PurePosixPath(path)
            out.add(str(p))
            out.update(str(a) for a in p.parents if a != PurePosixPath(p.anchor))
        return frozenset(out)


# -- the driver's side ----------------------------------------------------------------------
def installed(path: Path) -> bool:
    """Whether ``path`` lies in the Python installation (every node has its own copy)."""
    roots = {sys.prefix, sys.base_prefix, *sysconfig.get_paths().values()}
    p = Path(path).resolve()
    return any(p.is_relative_to(Path(r).resolve()) for r in roots if r)


def _path_values(params: Any) -> Iterable[Path]:
    """The ``Path`` values (also in tuples) of a parameter structure."""
    if params is None or not dataclasses.is_dataclass(params):
        return
    hints = typing.get_type_hints(type(params))
    for f in dataclasses.fields(params):
        hint = hints.get(f.name)
        if hint is not Path and Path not in typing.get_args(hint) and "Path" not in str(hint):
            continue
        value = getattr(params, f.name)
        for v in value if isinstance(value, (tuple, list)) else (value,):
            if isinstance(v, Path):
                yield v


def input_files(config, scene: Any = None) -> list[Path]:
    """The files a run of ``config`` reads: the scene file, what the scene backend's
    optional ``inputs(scene)`` names (``scene`` is loaded when not given), and every
    path parameter of ``[scene]`` and the stages that names an existing file. Trace
    files are outputs and are left out."""
    from .scenes import instantiate, load_scene_object

    files = {Path(config.scene_file).resolve()}
    refer = getattr(instantiate(config.scene), "inputs", None)
    if callable(refer):
        scene = scene if scene is not None else load_scene_object(config)
        files.update(Path(p).resolve() for p in refer(scene))
    for choice in (config.scene, *config.stages.values()):
        files.update(p.resolve() for p in _path_values(choice.params) if p.is_file())
    files.update(p.resolve() for p in _path_values(config.pipeline) if p.is_file())
    return sorted(p for p in files if p.is_file())


def pack(ray, files: Iterable[Path]) -> InputBundle:
    """Put each distinct file content into Ray's object store once; the bundle that
    names them. The object references live as long as the bundle."""
    entries: dict[str, str] = {}
    blobs: dict[str, Any] = {}
    for file in files:
        data = Path(file).read_bytes()
        digest = hashlib.sha256(data).hexdigest()
        entries[str(Path(file).resolve())] = digest
        if digest not in blobs:
            blobs[digest] = ray.put(data)
    return InputBundle(tuple(sorted(entries.items())), blobs)


# -- the worker's side ----------------------------------------------------------------------
def _cache() -> Path:
    """This node's folder of materialised inputs (kept between tasks and runs)."""
    return Path(tempfile.gettempdir()) / f"vcc-inputs-{os.getuid()}"


_ROOTS: dict[str, Path] = {}  # bundle key -> its folder, in this process


def _blob(ray, bundle: InputBundle, digest: str, blobs: Path) -> Path:
    """The node's copy of one content (fetched from the object store when missing)."""
    target = blobs / digest
    if not target.is_file():
        data = ray.get(bundle.blobs[digest])
        if hashlib.sha256(data).hexdigest() != digest:
            raise OSError(f"input content {digest[:12]} arrived damaged")
        tmp = blobs / f".{digest}.{uuid.uuid4().hex}"
        tmp.write_bytes(data)
        os.replace(tmp, target)
    return target


def materialise(ray, bundle: InputBundle) -> Path:
    """The folder on this node holding ``bundle``'s files at ``folder / driver path``
    (written once per node: concurrent workers race to an atomic rename)."""
    if not bundle.files:
        return _cache()
    if bundle.key in _ROOTS and _ROOTS[bundle.key].is_dir():
        return _ROOTS[bundle.key]
    blobs, bundles = _cache() / "blobs", _cache() / "bundles"
    blobs.mkdir(parents=True, exist_ok=True)
    bundles.mkdir(parents=True, exist_ok=True)
    root = bundles / bundle.key
    if not root.is_dir():
        tmp = Path(tempfile.mkdtemp(dir=bundles, prefix=f".{bundle.key}."))
        for path, digest in bundle.files:
            target = tmp / PurePosixPath(path).relative_to("/")
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(_blob(ray, bundle, digest, blobs), target)  # a copy: runs may write
        try:
            tmp.rename(root)
        except OSError:  # another worker of this node put it in place first
            shutil.rmtree(tmp, ignore_errors=True)
    _ROOTS[bundle.key] = root
    return root


def localize(obj: Any, bundle: InputBundle, root: Path) -> Any:
    """``obj`` with every path (a ``str`` or ``Path``, also inside dicts, lists, tuples and
    dataclasses) that names a packed file, or a folder above one, pointing into ``root``."""
    mapped = bundle.mapped()
    if not mapped:
        return obj

    def walk(value: Any) -> Any:
        if isinstance(value, str):
            return str(root) + value if value in mapped else value
        if isinstance(value, Path):
            return root / value.relative_to("/") if str(value) in mapped else value
        if isinstance(value, dict):
            return {k: walk(v) for k, v in value.items()}
        if isinstance(value, (list, tuple)) and type(value) in (list, tuple):
            return type(value)(walk(v) for v in value)
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            changed = {
                f.name: new
                for f in dataclasses.fields(value)
                if f.init and (new := walk(old := getattr(value, f.name))) is not old
            }
            return dataclasses.replace(value, **changed) if changed else value
        return value

    return walk(obj)


_ACTIVE: list[tuple[InputBundle, Path]] = []  # the bundle of the Ray call running here


@contextlib.contextmanager
def active(bundle: InputBundle, root: Path) -> Iterator[None]:
    """Inside: :func:`here` points paths at ``root``'s copies (a worker's initializer runs so)."""
    _ACTIVE.append((bundle, root))
    try:
        yield
    finally:
        _ACTIVE.pop()


def here(obj: Any) -> Any:
    """``obj`` localized to the inputs of the Ray call running in this process, else
    ``obj`` itself. For objects whose paths travel inside a pickle a backend made itself
    (a checker pickled whole): call it where they are unpickled."""
    return localize(obj, *_ACTIVE[-1]) if _ACTIVE else obj


def restore(text: str, root: Path) -> str:
    """``text`` with the copies' paths below ``root`` named by the driver's paths again."""
    return text.replace(str(root), "")
