"""Backend declarations and the stage interface each backend class implements.

Backends are plain classes, testable without pluggy: the constructor stores the
validated parameter structure, the stage method does the work. The runner wraps each
chosen backend in a small adapter that answers the stage's hook.

=============  ==================  =================================================
stage (TOML)   hook                backend method
=============  ==================  =================================================
sampler        vcc_sample          ``sample(ctx, regions) -> (K, n) array``
visibility     vcc_visibility_graph ``load_scene(file, options) -> CollisionChecker``;
                                   the hook calls ``ctx.checker.visibility_graph``
clique_cover   vcc_clique_cover    ``cover(ctx, graph, points) -> list[index array]``
ellipsoid      vcc_fit_ellipsoids  ``fit(ctx, points, cliques) -> list[Ellipsoid]``
inflator       vcc_inflate         ``inflate(ctx, ellipsoids, points, regions)``
coverage       vcc_check_coverage  ``estimate(ctx, regions) -> CoverageEstimate``
=============  ==================  =================================================
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from .hookspecs import hookimpl
from .params import NoParams

__all__ = ["Backend", "Tracer", "STAGES", "STAGE_HOOKS", "adapter_for"]

#: Stages in Algorithm-1 order; each is a TOML section of the pipeline file.
STAGES: tuple[str, ...] = (
    "sampler",
    "visibility",
    "clique_cover",
    "ellipsoid",
    "inflator",
    "coverage",
)

STAGE_HOOKS: dict[str, str] = {
    "sampler": "vcc_sample",
    "visibility": "vcc_visibility_graph",
    "clique_cover": "vcc_clique_cover",
    "ellipsoid": "vcc_fit_ellipsoids",
    "inflator": "vcc_inflate",
    "coverage": "vcc_check_coverage",
}


@dataclass(frozen=True)
class Backend:
    """A named implementation of one stage, declared by ``vcc_register_backends``.

    ``factory`` is called with an instance of ``params`` (a frozen dataclass, see
    :mod:`vcc_pipeline.params`). ``requires`` names capabilities the run's collision
    checker must have (e.g. the ``iris`` inflator requires ``"convex-obstacles"``);
    ``provides`` names those a visibility backend's checkers have. ``scene_params`` is
    the schema of the ``[scene]`` keys besides ``file`` (visibility backends only).
    """

    stage: str
    name: str
    factory: Callable[..., object]
    params: type = NoParams
    description: str = ""
    requires: frozenset[str] = field(default_factory=frozenset)
    provides: frozenset[str] = field(default_factory=frozenset)
    scene_params: type = NoParams

    def __post_init__(self) -> None:
        if self.stage not in STAGES:
            raise ValueError(f"unknown stage {self.stage!r}; stages: {', '.join(STAGES)}")
        object.__setattr__(self, "requires", frozenset(self.requires))
        object.__setattr__(self, "provides", frozenset(self.provides))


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
    suffix: str = ""


class _Adapter:
    def __init__(self, backend: object, name: str) -> None:
        self.backend = backend
        self.name = name


class _Sampler(_Adapter):
    @hookimpl
    def vcc_sample(self, ctx, regions):
        return self.backend.sample(ctx, regions)


class _Visibility(_Adapter):
    @hookimpl
    def vcc_visibility_graph(self, ctx, points):
        return ctx.checker.visibility_graph(points)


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
