"""Plugin discovery and the registry of backends by (stage, name).

Every plugin module, built-in or third-party, is found through the entry-point group
``vcc_pipeline`` and implements ``vcc_register_backends``. :func:`load_registry` loads
them all into a registration PluginManager, calls ``check_pending()`` and collects the
declared backends, remembering where each came from.
"""

from __future__ import annotations

import difflib
import importlib
import importlib.metadata as md
import logging
import os
from collections.abc import Iterable
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

import pluggy

from . import hookspecs
from .backends import ALL_STAGES, Backend, Tracer
from .errors import PluginError

log = logging.getLogger("vcc_pipeline")

ENTRY_POINT_GROUP = "vcc_pipeline"
#: The distribution whose entry points are the built-in plugins.
BUILTIN_DISTRIBUTION = "vcc-pipeline"
#: Set to 1 to load no third-party entry points (the built-ins still load).
DISABLE_AUTOLOAD_ENV = "VCC_DISABLE_PLUGIN_AUTOLOAD"
#: Comma-separated plugin modules to load explicitly (also when autoload is disabled).
PLUGINS_ENV = "VCC_PLUGINS"

__all__ = ["Registry", "RegisteredBackend", "BrokenPlugin", "InvalidBackend", "load_registry"]


@dataclass(frozen=True)
class RegisteredBackend:
    """A declared backend and the plugin it came from."""

    spec: Backend
    origin: str

    @property
    def key(self) -> tuple[str, str]:
        return (self.spec.stage, self.spec.name)


@dataclass(frozen=True)
class RegisteredTracer:
    """A declared tracer and the plugin it came from."""

    spec: Tracer
    origin: str


@dataclass(frozen=True)
class BrokenPlugin:
    """An entry point that failed to load; reported, not fatal."""

    entry_point: str
    distribution: str
    error: str


@dataclass(frozen=True)
class InvalidBackend:
    """A declared backend that breaks its stage's interface; reported, never used."""

    stage: str
    name: str
    origin: str
    problem: str

    def message(self) -> str:
        return f"{self.stage} backend {self.name!r} from {self.origin} {self.problem}"


@dataclass
class Registry:
    """All backends known to this process, by stage and name."""

    backends: dict[tuple[str, str], RegisteredBackend] = field(default_factory=dict)
    tracers: dict[str, RegisteredTracer] = field(default_factory=dict)
    broken: list[BrokenPlugin] = field(default_factory=list)
    #: entry points skipped because VCC_DISABLE_PLUGIN_AUTOLOAD is set
    disabled: list[str] = field(default_factory=list)
    #: distributions whose plugins loaded
    distributions: set[str] = field(default_factory=set)
    #: declared backends that lack their stage's methods, by (stage, name)
    invalid: dict[tuple[str, str], InvalidBackend] = field(default_factory=dict)
    #: the registration plugin manager (``manager.hook.vcc_study_end``, for one)
    manager: pluggy.PluginManager | None = field(default=None, repr=False, compare=False)

    def add(self, spec: Backend, origin: str) -> None:
        key = (spec.stage, spec.name)
        problem = spec.interface_problem()
        if problem is not None:
            self.invalid[key] = InvalidBackend(spec.stage, spec.name, origin, problem)
            log.warning("%s", self.invalid[key].message())
            return
        if key in self.backends:
            other = self.backends[key].origin
            raise PluginError(
                f"backend {spec.stage}.{spec.name!r} is declared twice: by {other} "
                f"and by {origin}; uninstall one of them"
            )
        self.backends[key] = RegisteredBackend(spec, origin)

    def add_tracer(self, spec: Tracer, origin: str) -> None:
        if spec.name in self.tracers:
            other = self.tracers[spec.name].origin
            raise PluginError(
                f"tracer {spec.name!r} is declared twice: by {other} and by {origin}; uninstall one of them"
            )
        self.tracers[spec.name] = RegisteredTracer(spec, origin)

    def names(self, stage: str) -> list[str]:
        return sorted(name for (s, name) in self.backends if s == stage)

    def by_stage(self, stage: str) -> list[RegisteredBackend]:
        return [self.backends[(stage, n)] for n in self.names(stage)]

    def get(self, stage: str, name: str) -> RegisteredBackend:
        """The backend ``name`` of ``stage``, or a PluginError listing the choices."""
        try:
            return self.backends[(stage, name)]
        except KeyError:
            raise PluginError(self.unknown_message(stage, name)) from None

    def choices(self, stage: str) -> list[str]:
        """``name (origin)`` for every backend of ``stage``."""
        return [f"{r.spec.name} ({r.origin})" for r in self.by_stage(stage)]

    def unknown_message(self, stage: str, name: str) -> str:
        bad = self.invalid.get((stage, name))
        if bad is not None:
            return f"{bad.message()}; fix or uninstall that plugin"
        msg = f"unknown {stage} backend {name!r}"
        close = difflib.get_close_matches(name, self.names(stage), n=3)
        if close:
            msg += f" (did you mean {' or '.join(repr(c) for c in close)}?)"
        if self.broken:
            names = ", ".join(f"{b.entry_point} from {b.distribution}" for b in self.broken)
            msg += f"; plugins that failed to load (it may be one of them): {names}"
        elif self.disabled:
            msg += f"; {DISABLE_AUTOLOAD_ENV} is set, so these plugins were not loaded: " + ", ".join(
                self.disabled
            )
        else:
            msg += "; the plugin providing it may not be installed"
        return msg


def _distribution_of(ep: md.EntryPoint) -> tuple[str, str]:
    dist = getattr(ep, "dist", None)
    if dist is None:
        return "unknown distribution", ""
    return dist.metadata["Name"], dist.version


def make_registration_manager() -> pluggy.PluginManager:
    pm = pluggy.PluginManager(hookspecs.PROJECT)
    pm.add_hookspecs(hookspecs)
    return pm


def autoload_disabled() -> bool:
    """True when ``VCC_DISABLE_PLUGIN_AUTOLOAD`` is set to a non-empty value other than 0."""
    return os.environ.get(DISABLE_AUTOLOAD_ENV, "") not in ("", "0")


def load_registry(
    extra_plugins: Iterable[tuple[ModuleType | object, str]] = (),
    *,
    entry_points: bool = True,
) -> Registry:
    """Discover plugins and collect their backends.

    Loads, in this order: the entry points of the ``vcc_pipeline`` group (only
    vcc-pipeline's own built-ins when ``VCC_DISABLE_PLUGIN_AUTOLOAD=1``), the modules
    named in ``VCC_PLUGINS`` (comma-separated import paths), then ``extra_plugins``,
    (plugin object, origin) pairs given by tests and embedding applications. A plugin
    that fails to import is recorded in ``Registry.broken`` and skipped.
    """
    pm = make_registration_manager()
    registry = Registry(manager=pm)
    origins: dict[str, str] = {}
    if entry_points:
        only_builtins = autoload_disabled()
        eps = sorted(md.entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name)
        for ep in eps:
            dist_name, version = _distribution_of(ep)
            if only_builtins and dist_name != BUILTIN_DISTRIBUTION:
                registry.disabled.append(f"{ep.name} from {dist_name} {version}".strip())
                continue
            dist = f"{dist_name} {version}".strip()
            try:
                module = ep.load()
            except Exception as exc:  # any import failure: report and go on
                registry.broken.append(BrokenPlugin(ep.name, dist, f"{type(exc).__name__}: {exc}"))
                log.warning("plugin %s from %s failed to load: %s", ep.name, dist, exc)
                continue
            if pm.is_registered(module):
                continue
            name = f"{dist_name}:{ep.name}"
            pm.register(module, name=name)
            origins[name] = f"{dist} (entry point {ep.name} = {ep.value})"
            registry.distributions.add(dist_name)
    for module_name in filter(None, (m.strip() for m in os.environ.get(PLUGINS_ENV, "").split(","))):
        try:
            module = importlib.import_module(module_name)
        except Exception as exc:
            registry.broken.append(
                BrokenPlugin(module_name, f"{PLUGINS_ENV}", f"{type(exc).__name__}: {exc}")
            )
            log.warning("plugin module %s (from %s) failed to load: %s", module_name, PLUGINS_ENV, exc)
            continue
        if not pm.is_registered(module):
            pm.register(module, name=f"env:{module_name}")
            origins[f"env:{module_name}"] = f"module {module_name} (from {PLUGINS_ENV})"
    for i, (plugin, origin) in enumerate(extra_plugins):
        name = f"extra-{i}-{origin}"
        pm.register(plugin, name=name)
        origins[name] = origin
    try:
        pm.check_pending()
    except pluggy.PluginValidationError as exc:
        raise PluginError(f"a plugin implements an unknown hook: {exc}") from exc
    # Call each plugin's registration hook separately so every backend keeps its origin.
    for impl in reversed(pm.hook.vcc_register_backends.get_hookimpls()):
        origin = origins.get(impl.plugin_name, impl.plugin_name)
        try:
            specs: Any = impl.function()
        except Exception as exc:
            registry.broken.append(BrokenPlugin(impl.plugin_name, origin, repr(exc)))
            log.warning("plugin %s failed to declare its backends: %s", origin, exc)
            continue
        for spec in specs or []:
            if isinstance(spec, Backend):
                registry.add(spec, origin)
            elif isinstance(spec, Tracer):
                registry.add_tracer(spec, origin)
            else:
                raise PluginError(
                    f"plugin {origin}: vcc_register_backends returned {spec!r}, "
                    "expected vcc_pipeline.Backend or vcc_pipeline.Tracer objects"
                )
    return registry


def describe(registry: Registry) -> list[dict]:
    """Every backend as a plain dict (the ``vcc plugins --json`` format)."""
    from .params import describe_params

    rows = []
    for stage in ALL_STAGES:
        for rb in registry.by_stage(stage):
            s = rb.spec
            rows.append(
                {
                    "stage": stage,
                    "name": s.name,
                    "origin": rb.origin,
                    "description": s.description,
                    "params": [p.as_dict() for p in describe_params(s.params)],
                    "requires": [c.__name__ for c in s.requires],
                    "provides": [c.__name__ for c in s.provides],
                    "suffixes": list(s.suffixes),
                }
            )
    for name in sorted(registry.tracers):
        rt = registry.tracers[name]
        rows.append(
            {
                "stage": "trace",
                "name": name,
                "origin": rt.origin,
                "description": rt.spec.description,
                "params": [p.as_dict() for p in describe_params(rt.spec.params)],
                "requires": [],
                "provides": [],
                "suffixes": [],
            }
        )
    return rows
