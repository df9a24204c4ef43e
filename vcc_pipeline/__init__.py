"""vcc-pipeline: cover C-free with few convex sets by Visibility Clique Cover."""

from .backends import STAGES, Backend, Tracer, VisibilityBackend
from .checker import CollisionChecker
from .context import RunContext
from .errors import ConfigError, InputError, PluginError, SceneError, StageError, VccError
from .geometry import CoverageEstimate, Ellipsoid, Region, in_any_region
from .hookspecs import hookimpl, hookspec
from .observers import PROGRESS_LOGGER
from .params import NoParams, param

__version__ = "0.1.0"


def __getattr__(name: str):
    # ``vcc_pipeline.api`` without importing it (runner, results, verify) with the package
    if name == "api":
        import importlib

        return importlib.import_module(".api", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "STAGES",
    "Backend",
    "Tracer",
    "VisibilityBackend",
    "CollisionChecker",
    "RunContext",
    "ConfigError",
    "InputError",
    "PluginError",
    "SceneError",
    "StageError",
    "VccError",
    "CoverageEstimate",
    "Ellipsoid",
    "Region",
    "in_any_region",
    "hookimpl",
    "hookspec",
    "PROGRESS_LOGGER",
    "NoParams",
    "param",
]
