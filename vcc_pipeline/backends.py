"""Backend declarations and the interface each backend class implements.

Backends are plain classes, testable without pluggy: the constructor stores the
validated parameter structure, the stage method does the work. The runner wraps each
chosen backend in a small adapter that answers the stage's hook. Each stage's
interface is a Protocol (:data:`STAGE_PROTOCOLS`), checked when a backend is
registered: a backend class without its stage method is reported then, not mid-run.

=============  ====================  ===============================================
stage (TOML)   hook                  backend methods
=============  ====================  ===============================================
scene          (set-up, no hook)     ``load(file) -> scene``
sampler        vcc_sample            ``sample(ctx, regions) -> (K, n) array``
visibility     vcc_visibility_graph  ``checker(scene) -> CollisionChecker`` (set-up);
                                     ``visibility_graph(ctx, points) -> csr_array``
clique_cover   vcc_clique_cover      ``cover(ctx, graph, points) -> list[index array]``
ellipsoid      vcc_fit_ellipsoids    ``fit(ctx, points, cliques) -> list[Ellipsoid]``
inflator       vcc_inflate           ``inflate(ctx, ellipsoids, points, regions)``
coverage       vcc_check_coverage    ``estimate(ctx, regions) -> CoverageEstimate``
=============  ====================  ===============================================
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

from .hookspecs import hookimpl
from .params import NoParams, did_you_mean

if TYPE_CHECKING:
    from pathlib import Path

    import numpy as np
    import scipy.sparse as sp

    from .checker import CollisionChecker
    from .context import RunContext
    from .geometry import CoverageEstimate, Ellipsoid, Region

__all__ = [
    "Backend",
    "Tracer",
    "STAGES",
    "SCENE_STAGE",
    "ALL_STAGES",
    "STAGE_HOOKS",
    "STAGE_PROTOCOLS",
    "STAGE_METHODS",
    "VisibilityBackend",
    "adapter_for",
    "stage_protocol_problem",
]

#: Stages in Algorithm-1 order; each is a TOML section of the pipeline file. Their
#: positions key the random streams (RunContext.rng), so the tuple never changes.
STAGES: tuple[str, ...] = (
    "sampler",
    "visibility",
    "clique_cover",
    "ellipsoid",
    "inflator",
    "coverage",
)

#: The set-up stage that turns ``[scene] file`` into a scene object (no hook, no RNG).
SCENE_STAGE = "scene"
ALL_STAGES: tuple[str, ...] = (SCENE_STAGE, *STAGES)

STAGE_HOOKS: dict[str, str] = {
    "sampler": "vcc_sample",
    "visibility": "vcc_visibility_graph",
    "clique_cover": "vcc_clique_cover",
    "ellipsoid": "vcc_fit_ellipsoids",
    "inflator": "vcc_inflate",
    "coverage": "vcc_check_coverage",
}


# -- the interface of each stage's backend ---------------------------------------------
@runtime_checkable
class SceneLoader(Protocol):
    def load(self, file: Path) -> object: ...


@runtime_checkable
class Sampler(Protocol):
    def sample(self, ctx: RunContext, regions: list[Region]) -> np.ndarray: ...


@runtime_checkable
class Visibility(Protocol):
    def checker(self, scene: Any) -> CollisionChecker: ...

    def visibility_graph(self, ctx: RunContext, points: np.ndarray) -> sp.csr_array: ...


@runtime_checkable
class CliqueCover(Protocol):
    def cover(self, ctx: RunContext, graph: sp.csr_array, points: np.ndarray) -> list[np.ndarray]: ...


@runtime_checkable
class EllipsoidFitter(Protocol):
    def fit(self, ctx: RunContext, points: np.ndarray, cliques: list[np.ndarray]) -> list[Ellipsoid]: ...


@runtime_checkable
class Inflator(Protocol):
    def inflate(
        self, ctx: RunContext, ellipsoids: list[Ellipsoid], points: np.ndarray, regions: list[Region]
    ) -> list[Region]: ...


@runtime_checkable
class CoverageChecker(Protocol):
    def estimate(self, ctx: RunContext, regions: list[Region]) -> CoverageEstimate: ...


STAGE_PROTOCOLS: dict[str, type] = {
    "scene": SceneLoader,
    "sampler": Sampler,
    "visibility": Visibility,
    "clique_cover": CliqueCover,
    "ellipsoid": EllipsoidFitter,
    "inflator": Inflator,
    "coverage": CoverageChecker,
}


#: The methods of each stage's Protocol (Python 3.11 does not list a Protocol's members).
STAGE_METHODS: dict[str, tuple[str, ...]] = {
    "scene": ("load",),
    "sampler": ("sample",),
    "visibility": ("checker", "visibility_graph"),
    "clique_cover": ("cover",),
    "ellipsoid": ("fit",),
    "inflator": ("inflate",),
    "coverage": ("estimate",),
}


def stage_protocol_problem(stage: str, obj: object) -> str | None:
    """What ``obj`` (a backend class or instance) lacks of ``stage``'s interface, or None."""
    missing = [m for m in STAGE_METHODS[stage] if not callable(getattr(obj, m, None))]
    if not missing:
        return None
    proto = STAGE_PROTOCOLS[stage].__name__
    methods = ", ".join(f"{m}()" for m in missing)
    return f"has no method {methods}, which a {stage} backend must have (vcc_pipeline.backends.{proto})"


class VisibilityBackend:
    """Base class of visibility backends: the graph comes from the run's checker, or,
    with ``[pipeline] executor = "ray"``, from its pairs sharded over the Ray cluster
    (:func:`vcc_pipeline.workers.sharded_visibility_graph`).

    Subclasses implement :meth:`checker` and may override :meth:`visibility_graph`.
    """

    def checker(self, scene: Any) -> CollisionChecker:
        raise NotImplementedError

    def visibility_graph(self, ctx: RunContext, points: np.ndarray) -> sp.csr_array:
        if ctx.config.pipeline.executor == "ray":
            from .workers import sharded_visibility_graph

            return sharded_visibility_graph(ctx, points)
        from .checker import visibility_graph_reporting

        return visibility_graph_reporting(ctx.checker, points, ctx.progress_callback("visibility", "pairs"))


def _capabilities(value: object, what: str, stage: str, name: str) -> tuple[type, ...]:
    items = tuple(value) if isinstance(value, (tuple, list, set, frozenset)) else (value,)
    for c in items:
        if not (isinstance(c, type) and getattr(c, "_is_protocol", False)):
            raise ValueError(
                f"backend {stage}.{name!r}: {what} must hold typing.Protocol classes (see "
                f"vcc_pipeline.capabilities), got {c!r}"
            )
    return tuple(sorted(set(items), key=lambda c: c.__name__))


@dataclass(frozen=True)
class Backend:
    """A named implementation of one stage, declared by ``vcc_register_backends``.

    ``factory`` is called with an instance of ``params`` (a frozen dataclass, see
    :mod:`vcc_pipeline.params`) and returns an object with the stage's methods (module
    docstring). ``requires`` are capabilities (Protocols of
    :mod:`vcc_pipeline.capabilities`) the run's scene or checker must have; scene and
    visibility backends declare in ``provides`` the capabilities of the objects they
    return. ``suffixes`` (scene backends only) are the file suffixes the backend is the
    default for, e.g. ``(".urdf", ".sdf")``. ``needs`` names the Python modules the
    backend imports when it works (e.g. ``("pydrake",)``) and ``extra`` the optional
    dependency group that installs them, so choosing a backend whose library is missing
    is one input error naming the ``pip install`` command. ``exact_view`` (visibility
    backends only) is set by a backend whose checker is *conservative* (it never calls a
    colliding configuration free, but may call free ones colliding, e.g. ``spheres``): it
    names the visibility backend whose checker answers exactly on the same scene (e.g.
    ``"drake"``), so stages that measure the real free space (the coverage samples, the
    run's final check) use that view (:meth:`RunContext.exact_checker`). None: the
    checker is exact itself.
    """

    stage: str
    name: str
    factory: Callable[..., object]
    params: type = NoParams
    description: str = ""
    requires: tuple[type, ...] = ()
    provides: tuple[type, ...] = ()
    suffixes: tuple[str, ...] = ()
    needs: tuple[str, ...] = ()
    extra: str | None = None
    exact_view: str | None = None

    def __post_init__(self) -> None:
        if self.stage not in ALL_STAGES:
            raise ValueError(
                f"unknown stage {self.stage!r} (stages: {', '.join(ALL_STAGES)})"
                + did_you_mean(self.stage, ALL_STAGES)
            )
        for what in ("requires", "provides"):
            caps = _capabilities(getattr(self, what), what, self.stage, self.name)
            object.__setattr__(self, what, caps)
        if self.suffixes and self.stage != SCENE_STAGE:
            raise ValueError(f"backend {self.stage}.{self.name!r}: only scene backends have suffixes")
        object.__setattr__(self, "suffixes", tuple(s.lower() for s in self.suffixes))
        exact = self.exact_view
        if exact is not None and (self.stage != "visibility" or not isinstance(exact, str)):
            raise ValueError(
                f"backend {self.stage}.{self.name!r}: exact_view is the name of a visibility "
                "backend, declared by visibility backends only"
            )

    def missing_modules(self) -> list[str]:
        """The modules of ``needs`` that cannot be imported here."""
        return missing_modules(self.needs)

    def install_hint(self) -> str:
        return install_hint(self.needs, self.extra)

    def interface_problem(self) -> str | None:
        """What the factory lacks of the stage's interface (classes only), or None."""
        if not isinstance(self.factory, type):
            return None  # a function: its result is checked when instantiated
        return stage_protocol_problem(self.stage, self.factory)


@dataclass(frozen=True)
class Tracer:
    """An observer that a pipeline switches on from its ``[trace]`` section.

    ``params`` is a frozen dataclass holding a field named ``name`` (e.g. ``rerun``: the
    output path); the tracer is on when that key is set. Its other fields are further
    ``[trace]`` keys, by convention prefixed ``<name>_``. ``factory(params)`` returns a
    pluggy plugin object (hook wrappers and lifecycle hooks) registered in each run.
    ``suffix`` is the file suffix of its output (e.g. ``".rrd"``): ``vcc ablate`` names
    each run's trace ``trace<suffix>``.
    """

    name: str
    factory: Callable[..., object]
    params: type
    description: str = ""
    needs: tuple[str, ...] = ()
    extra: str | None = None
    suffix: str = ""

    def missing_modules(self) -> list[str]:
        return missing_modules(self.needs)

    def install_hint(self) -> str:
        return install_hint(self.needs, self.extra)


#: The distribution of the built-in backends (named in install hints).
DISTRIBUTION = "vcc-pipeline"


def missing_modules(modules: tuple[str, ...]) -> list[str]:
    """Those of ``modules`` that cannot be found (without importing them)."""
    import importlib.util

    missing = []
    for name in modules:
        try:
            found = importlib.util.find_spec(name) is not None
        except (ImportError, ValueError):
            found = False
        if not found:
            missing.append(name)
    return missing


def install_hint(modules: tuple[str, ...], extra: str | None) -> str:
    if extra:
        return f"install it with: pip install '{DISTRIBUTION}[{extra}]'"
    return f"install the package that provides {', '.join(modules)}"


class _Adapter:
    def __init__(self, backend: Any, name: str) -> None:
        self.backend = backend
        self.name = name


class _Sampler(_Adapter):
    @hookimpl
    def vcc_sample(self, ctx, regions):
        return self.backend.sample(ctx, regions)


class _Visibility(_Adapter):
    @hookimpl
    def vcc_visibility_graph(self, ctx, points):
        return self.backend.visibility_graph(ctx, points)


class _CliqueCover(_Adapter):
    @hookimpl
    def vcc_clique_cover(self, ctx, graph, points):
        return self.backend.cover(ctx, graph, points)


class _Ellipsoid(_Adapter):
    @hookimpl
    def vcc_fit_ellipsoids(self, ctx, points, cliques):
        return self.backend.fit(ctx, points, cliques)


class _Inflator(_Adapter):
    @hookimpl
    def vcc_inflate(self, ctx, ellipsoids, points, regions):
        return self.backend.inflate(ctx, ellipsoids, points, regions)


class _Coverage(_Adapter):
    @hookimpl
    def vcc_check_coverage(self, ctx, regions):
        return self.backend.estimate(ctx, regions)


_ADAPTERS = {
    "sampler": _Sampler,
    "visibility": _Visibility,
    "clique_cover": _CliqueCover,
    "ellipsoid": _Ellipsoid,
    "inflator": _Inflator,
    "coverage": _Coverage,
}


def adapter_for(stage: str, backend: object, name: str) -> object:
    """The pluggy plugin object that answers ``stage``'s hook with ``backend``."""
    return _ADAPTERS[stage](backend, name)
