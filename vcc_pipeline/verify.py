"""``vcc verify``: an independent check of a region set against a pipeline's scene.

Two estimates, from samples independent of the run that made the regions:

- coverage of C-free: the share of uniform free configurations inside the union of the
  regions, with a two-sided Clopper-Pearson interval;
- for each region, the share of its volume in collision: uniform samples inside the
  region (hit-and-run from its Chebyshev centre, many chains at once), checked with the
  pipeline's collision checker, with a one-sided upper bound.

Both use the exact geometry by default: where the pipeline's visibility backend is
conservative (it declares ``Backend.exact_view``, e.g. ``spheres`` -> ``drake``), its
exact counterpart's checker on the same scene (:func:`verify_checker`); ``which = "run"``
keeps the pipeline's own checker.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from . import polytope
from .checker import CollisionChecker
from .errors import StageError
from .geometry import Region, in_any_region
from .polytope import clopper_pearson, clopper_pearson_upper
from .sampling import draw_free_points

if TYPE_CHECKING:
    from .config import PipelineConfig

__all__ = [
    "VerifyOptions",
    "verify_regions",
    "uniform_in_polytope",
    "verify_checker",
    "coverage_sampler",
    "CHECKER_CHOICES",
]

#: ``vcc verify --checker``: ``exact`` (default) the exact view of a conservative checker,
#: else the run's; ``run`` always the pipeline's own checker
CHECKER_CHOICES = ("exact", "run")


@dataclass(frozen=True)
class VerifyOptions:
    samples: int = 10000  # free samples for the coverage estimate
    region_samples: int = 1000  # samples inside each region
    confidence: float = 0.95
    seed: int = 0


def verify_checker(
    config: PipelineConfig, scene: Any, which: str = "exact", own: CollisionChecker | None = None
) -> tuple[CollisionChecker, str]:
    """The checker ``vcc verify`` uses on the loaded ``scene`` object, and its
    visibility backend's name: with ``which = "exact"`` the exact view
    (``Backend.exact_view``, with its default parameters) where the pipeline's
    visibility backend declares one, else the pipeline's checker (``own``, built when
    not given). A view whose library is missing is an input error naming
    ``--checker``."""
    from .errors import ConfigError
    from .scenes import build_checker

    if which not in CHECKER_CHOICES:
        raise ConfigError(f"unknown checker {which!r}", key="--checker", value=which, allowed=CHECKER_CHOICES)
    pipeline = config.stages["visibility"]
    name = pipeline.registered.spec.exact_view
    if which == "run" or name is None:
        return (own if own is not None else build_checker(config, scene)), pipeline.backend
    choice = config.choice("visibility", name)
    missing = choice.registered.spec.missing_modules()
    if missing:
        raise ConfigError(
            f"the visibility checker {pipeline.backend!r} is conservative; verify checks with its "
            f"exact counterpart {name!r}, which needs {', '.join(missing)}: "
            f"{choice.registered.spec.install_hint()}, or give --checker run",
            file=config.source,
            key="--checker",
            value=which,
            allowed=CHECKER_CHOICES,
        )
    return build_checker(config, scene, choice), name


def uniform_in_polytope(
    region: Region, count: int, rng: np.random.Generator, chains: int = 64, thin: int | None = None
) -> np.ndarray:
    """About-uniform points in a bounded, full-dimensional region by hit-and-run
    (:func:`vcc_pipeline.polytope.uniform_samples` from its Chebyshev centre).

    ``chains`` chains start at the Chebyshev centre, take a burn-in of ``20 n`` steps and
    then emit a point every ``thin`` (default ``n``) steps. Returns (count, n)."""
    return polytope.uniform_samples(region.A, region.b, count, rng, chains=chains, thin=thin)


def coverage_sampler(config: PipelineConfig, checker: CollisionChecker, name: str) -> CollisionChecker:
    """What draws verify's coverage samples: ``checker`` (of visibility backend ``name``),
    whose free points must also clear the geometry by ``pipeline.sample_clearance``
    (:func:`vcc_pipeline.scenes.clearance_checker`), as the run's samples did."""
    if config.pipeline.sample_clearance == 0:
        return checker
    from .checker import ClearanceFilter
    from .scenes import clearance_checker

    return ClearanceFilter(checker, clearance_checker(config, config.choice("visibility", name)))


def verify_regions(
    regions: dict[str, Region],
    checker: CollisionChecker,
    options: VerifyOptions = VerifyOptions(),
    collision_checker: CollisionChecker | None = None,
) -> dict:
    """Coverage of C-free with an interval, and each region's collision fraction.
    ``checker`` defines C-free for the coverage; ``collision_checker`` (default: the
    same) tests the points sampled in each region."""
    collider = checker if collision_checker is None else collision_checker
    rng = np.random.default_rng(np.random.SeedSequence([options.seed, 0x7E51F1]))
    if regions:
        dims = {r.dimension for r in regions.values()}
        if dims != {checker.dimension}:
            raise StageError(
                "verify", "", f"regions of dimension {sorted(dims)} for a {checker.dimension}-D scene"
            )
    free, draws = draw_free_points(checker, rng, options.samples, 1000 * options.samples)
    if free.shape[0] < options.samples:
        raise StageError("verify", "", f"found only {free.shape[0]} free samples in {draws} draws")
    inside = in_any_region(list(regions.values()), free)
    hits = int(inside.sum())
    lo, hi = clopper_pearson(hits, free.shape[0], options.confidence)
    rows: list[dict[str, Any]] = []
    for name, region in regions.items():
        try:
            pts = uniform_in_polytope(region, options.region_samples, rng)
        except ValueError as exc:
            rows.append(
                {
                    "name": name,
                    "collision_fraction": None,
                    "collision_upper_bound": None,
                    "samples": 0,
                    "problem": str(exc),
                }
            )
            continue
        colliding = int((~collider.check_points(pts)).sum())
        rows.append(
            {
                "name": name,
                "collision_fraction": colliding / pts.shape[0],
                "collision_upper_bound": clopper_pearson_upper(colliding, pts.shape[0], options.confidence),
                "samples": int(pts.shape[0]),
            }
        )
    return {
        "coverage": hits / free.shape[0],
        "coverage_ci": [lo, hi],
        "coverage_samples": int(free.shape[0]),
        "confidence": options.confidence,
        "num_regions": len(regions),
        "regions_in_collision": sum(1 for r in rows if r["collision_fraction"]),
        "regions": rows,
    }
