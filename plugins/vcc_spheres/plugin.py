"""Registers the ``spheres`` visibility backend (entry point ``spheres = vcc_spheres.plugin``).

Its checker is conservative (never calls a colliding configuration free, may call free
ones colliding), so it declares ``exact_view="drake"``: the coverage stage and the run's
final check measure the real free space with Drake's checker on the same scene.
Input it cannot model (a shape the URDF model does not read, a mesh it cannot read, an
unbounded joint, a sphere budget short of the protrusion) is one input error naming the
model file, the link and the key, raised when the checker is built (before any work).

numba is imported only when a checker is built, so listing the plugins stays cheap.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

import vcc_pipeline
from vcc_pipeline import Backend, ConfigError, VisibilityBackend, param
from vcc_pipeline.capabilities import RobotScene

__all__ = ["SpheresParams", "SpheresVisibility", "vcc_register_backends"]


@dataclass(frozen=True)
class SpheresParams:
    """The ``[visibility]`` table of the ``spheres`` backend."""

    protrusion: float = param(
        0.004,
        "how far (metres) the spheres may stick out of each collision geometry, "
        "along its face normals (ignored when spheres_per_link is set)",
        gt=0,
    )
    spheres_per_link: int | None = param(
        None,
        "a fixed number of spheres per link (split over its geometries by volume) "
        "instead of a protrusion target",
        ge=1,
    )
    max_spheres: int = param(1024, "most spheres per geometry the protrusion target may use", ge=1)
    edge_mode: Literal["certified", "sampled"] = param(
        "certified",
        "certified: a segment is free when configurations with positive "
        "clearance certify all of it (no collision between checked points can be missed); "
        "sampled: points at steps of edge_step",
    )
    edge_step: float = param(0.05, "step (Euclidean in configuration space) of the sampled mode", gt=0)
    max_evals: int = param(
        20000,
        "configurations a certified segment may check; more: counted as not free",
        ge=1,
    )
    refine: float = param(
        0.75,
        "certified mode: a lower bound at least this share of what a checked configuration "
        "must show is kept instead of refined to finer spheres (1: refine every one); "
        "smaller checks more configurations, each for less; no answer changes",
        gt=0,
        le=1,
    )
    num_threads: int = param(0, "numba threads (0: every core)", ge=0)
    cache_dir: Path | None = param(
        None,
        "where sphere sets are cached (default $VCC_CACHE_DIR/spheres or ~/.cache/vcc_pipeline/spheres)",
    )
    export_urdf: Path | None = param(None, "write the sphere model as a URDF of spheres here")


#: A mesh hull thinner than this (metres, its smallest principal extent) is flat.
FLAT = 1e-9


def check_solids(model) -> None:
    """Every mesh hull of the model has a volume: the sphere model encloses solids and
    tests obstacles as H-polytopes, neither of which a flat hull has."""
    for g in model.geometries:
        if g.kind != "convex":
            continue
        v = g.vertices - g.vertices.mean(axis=0)
        thickness = np.ptp(v @ np.linalg.svd(v, full_matrices=False)[2].T, axis=0).min()
        if thickness <= FLAT:
            raise ConfigError(
                f"link {model.link_names[g.link]!r}: the convex hull of the collision mesh "
                f"{g.source} is flat (no volume), which the sphere model cannot enclose or "
                "test; give the link a solid mesh or primitive",
                key="scene.file",
            )


class SpheresVisibility(VisibilityBackend):
    """Visibility backend ``spheres``: a :class:`~vcc_spheres.checker.SphereChecker` on
    the robot scene's URDF (the same ``[scene]`` keys as the other URDF checkers)."""

    def __init__(self, params: SpheresParams | None = None) -> None:
        self.params = params if params is not None else SpheresParams()

    def checker(self, scene):
        from vcc_urdf.urdf import load_urdf_model

        try:
            model = load_urdf_model(Path(scene.file), scene.options)
            check_solids(model)
            return self._build(scene, model)
        except ConfigError as exc:  # a key the model does not fit: name the model too
            raise exc.with_file(scene.file) from None

    def _build(self, scene, model):
        from .checker import SphereChecker

        p = self.params
        return SphereChecker(
            model,
            options=scene.options,
            protrusion=p.protrusion,
            spheres_per_link=p.spheres_per_link,
            max_spheres=p.max_spheres,
            edge_mode=p.edge_mode,
            edge_step=p.edge_step,
            max_evals=p.max_evals,
            refine=p.refine,
            num_threads=p.num_threads,
            cache_dir=p.cache_dir,
            export_urdf=p.export_urdf,
        )


@vcc_pipeline.hookimpl
def vcc_register_backends() -> list[Backend]:
    return [
        Backend(
            stage="visibility",
            name="spheres",
            factory=SpheresVisibility,
            params=SpheresParams,
            requires=(RobotScene,),
            exact_view="drake",
            needs=("numba",),
            extra="spheres",
            description="fixed-base URDF scenes, moving links as enclosing spheres (never "
            "optimistic): numba kernels batched over configurations, certified segments",
        ),
    ]
