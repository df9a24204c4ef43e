"""The study plan: every variant's pipeline, validated once, and the runs to do.

Each variant is the base pipeline's TOML data with the study's ``[set]`` and one point
of its ``[grid]`` applied as Python values (:func:`vcc_pipeline.config.apply_overrides`,
no TOML re-serialisation), validated once with
:func:`vcc_pipeline.config.validate_pipeline`. A relative path set in a study resolves
against the study file's folder.
"""

from __future__ import annotations

import copy
import itertools
import json
import re
import tomllib
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..backends import SCENE_STAGE, STAGES
from ..config import (
    DEFAULT_BACKENDS,
    PipelineParams,
    apply_overrides,
    default_scene_backend,
    validate_pipeline,
)
from ..errors import ConfigError, InputError, PluginError
from .schema import StudyFile, fail, read_study

__all__ = ["Variant", "Study", "RunTask", "load_study", "plan_runs", "run_name", "label"]


@dataclass(frozen=True)
class Variant:
    """One point of the grid: its folder-safe name, the values of the grid keys, and
    every key the study sets in it (``[set]`` and grid values, paths made absolute)."""

    name: str
    values: dict[str, Any]
    overrides: dict[str, Any]


@dataclass(frozen=True)
class Study:
    """A validated study: its file's keys, its variants and their resolved pipelines."""

    file: Path
    name: str
    base: Path
    seeds: tuple[int, ...]
    set: dict[str, Any]
    grid: dict[str, list[Any]]
    variants: tuple[Variant, ...]
    #: the resolved configuration (``PipelineConfig.resolved()``, trace left out) of
    #: every (variant name, seed)
    resolved: dict[tuple[str, int], dict] = field(default_factory=dict, repr=False)
    #: the tracer that traces every run, or None
    tracer: str | None = None
    #: the name of each run's trace file in its run folder (``trace<suffix>``), or None
    trace_file: str | None = None
    #: the base pipeline's TOML data, read once
    base_data: dict[str, Any] = field(default_factory=dict, repr=False)
    #: the plugin registry the study was validated with
    registry: Any = field(default=None, repr=False, compare=False)

    @property
    def traced(self) -> bool:
        """Whether the runs are traced."""
        return self.tracer is not None


@dataclass(frozen=True)
class RunTask:
    """One run of a study: picklable, so it can go to another process or machine."""

    variant: str
    seed: int
    run_id: str
    base: str
    #: the variant's pipeline data (the base with the study's values applied)
    data: dict[str, Any] = field(repr=False)
    tracer: str | None = None
    trace_file: str | None = None

    @property
    def traced(self) -> bool:
        """Whether the run is traced."""
        return self.tracer is not None


def run_name(variant: str, seed: int) -> str:
    """The run id and folder name of one variant x seed."""
    return f"{variant}-seed{seed}"


def plan_runs(study: Study) -> list[RunTask]:
    """Every variant x seed, in order."""
    data = {v.name: apply_overrides(study.base_data, v.overrides, file=study.base) for v in study.variants}
    return [
        RunTask(
            v.name,
            seed,
            run_name(v.name, seed),
            str(study.base),
            data[v.name],
            study.tracer,
            study.trace_file,
        )
        for v in study.variants
        for seed in study.seeds
    ]


# -- naming ------------------------------------------------------------------------------
def label(value: Any) -> str:
    """A grid value as it appears in variant names and tables."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list):
        return "-".join(label(v) for v in value)
    return str(value)


def _variant_names(grid: dict[str, list[Any]], combos: list[tuple]) -> list[str]:
    if not grid:
        return ["base"]
    keys = list(grid)
    leaves = [k.split(".")[-1] for k in keys]
    shown = [leaf if leaves.count(leaf) == 1 else key for leaf, key in zip(leaves, keys)]
    names = []
    for combo in combos:
        text = ",".join(f"{s}={label(v)}" for s, v in zip(shown, combo))
        names.append(re.sub(r"[^A-Za-z0-9._=,+-]+", "-", text).strip("-") or "variant")
    seen: dict[str, int] = {}
    out = []
    for n in names:
        seen[n] = seen.get(n, 0) + 1
        out.append(n if names.count(n) == 1 else f"{n}-{seen[n]}")
    return out


# -- paths set in a study ----------------------------------------------------------------
def _schema(data: dict, section: str, name: str, registry) -> type | None:
    """The parameter structure that holds ``section.name`` in pipeline ``data``."""
    table = data.get(section, {})
    table = table if isinstance(table, dict) else {}
    try:
        if section == "pipeline":
            return PipelineParams
        if section == "scene":
            backend = table.get("backend") or default_scene_backend(str(table.get("file", "")), registry)
            return registry.get(SCENE_STAGE, backend).spec.params if backend else None
        if section in STAGES:
            backend = table.get("backend", DEFAULT_BACKENDS.get(section))
            return registry.get(section, backend).spec.params if isinstance(backend, str) else None
        if section == "trace":
            return next(
                (
                    t.spec.params
                    for t in registry.tracers.values()
                    if name in typing.get_type_hints(t.spec.params)
                ),
                None,
            )
    except (PluginError, AttributeError):
        return None  # validation reports it
    return None


def _is_path(data: dict, key: str, registry) -> bool:
    section, _, name = key.partition(".")
    if "." in name:
        return False
    if section == "scene" and name == "file":
        return True
    schema = _schema(data, section, name, registry)
    hint = typing.get_type_hints(schema).get(name) if schema is not None else None
    return hint is Path or Path in typing.get_args(hint)


def _anchored(data: dict, values: dict[str, Any], folder: Path, registry) -> dict[str, Any]:
    """``values`` with each relative path (a path parameter of ``data``) made absolute
    against ``folder``."""
    out = dict(values)
    for key, value in values.items():
        if (
            isinstance(value, str)
            and value
            and not Path(value).expanduser().is_absolute()
            and _is_path(data, key, registry)
        ):
            out[key] = str((folder / Path(value).expanduser()).resolve())
    return out


# -- the whole study ---------------------------------------------------------------------
def _read_base(base: Path) -> dict[str, Any]:
    """The base pipeline's TOML data (read once for the whole study)."""
    try:
        with base.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"not valid TOML: {exc}", file=base) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read the pipeline file: {exc}", file=base) from None


def _study_error(exc: ConfigError, spec: StudyFile, variant: str) -> ConfigError:
    key = None
    if exc.key in spec.grid:
        key = f'grid."{exc.key}"'
    elif exc.key in spec.set:
        key = f'set."{exc.key}"'
    where = "the base pipeline" if variant == "base" else f"variant {variant}"
    return ConfigError(
        f"{where} is invalid: {exc}", file=spec.file, key=key, value=exc.value if key else None
    )


def comparable(resolved: dict, seed: int) -> dict:
    """The resolved pipeline as JSON values, without the trace section, for ``seed``."""
    out = json.loads(json.dumps({k: v for k, v in resolved.items() if k != "trace"}))
    out["pipeline"]["seed"] = seed
    return out


class _Pipelines:
    """Validates the study's pipelines, each once, and each distinct scene once."""

    def __init__(self, spec: StudyFile, base_data: dict, registry, check_scenes: bool) -> None:
        self.spec, self.base_data, self.registry = spec, base_data, registry
        self.check_scenes = check_scenes
        self.scenes: set = set()

    def overrides(self, values: dict[str, Any]) -> dict[str, Any]:
        raw = {**self.spec.set, **values}
        merged = apply_overrides(self.base_data, raw, file=self.spec.base)
        return _anchored(merged, raw, self.spec.file.resolve().parent, self.registry)

    def validate(self, overrides: dict[str, Any], seed: int | None):
        seeded = overrides if seed is None else {**overrides, "pipeline.seed": seed}
        data = apply_overrides(self.base_data, seeded, file=self.spec.base)
        return validate_pipeline(data, file=self.spec.base, registry=self.registry)

    def check_scene(self, config) -> None:
        """Load the variant's scene, once per distinct scene and checker."""
        if not self.check_scenes:
            return
        vis = config.stages["visibility"]
        key = (
            str(config.scene_file),
            config.scene.backend,
            repr(config.scene.params),
            vis.backend,
            repr(vis.params),
        )
        if key not in self.scenes:
            from ..scenes import load

            load(config)
            self.scenes.add(key)


def _variants(spec: StudyFile, pipes: _Pipelines, seeds: tuple[int, ...]):
    combos = list(itertools.product(*spec.grid.values())) if spec.grid else [()]
    variants, resolved = [], {}
    for vname, combo in zip(_variant_names(spec.grid, combos), combos):
        values = dict(zip(spec.grid, combo))
        try:
            overrides = pipes.overrides(values)
            config = pipes.validate(overrides, seeds[0])
            pipes.check_scene(config)
        except ConfigError as exc:
            raise _study_error(exc, spec, vname) from None
        except InputError as exc:
            raise fail(f"variant {vname}: {exc}", spec.file, "base", str(spec.base)) from None
        for seed in seeds:
            resolved[(vname, seed)] = comparable(config.resolved(), seed)
        variants.append(Variant(vname, values, overrides))
    return tuple(variants), resolved


def load_study(path: Path | str, *, registry=None, check_scenes: bool = True) -> Study:
    """Read and fully validate a study file: its keys, then every variant's pipeline
    (and scene, unless ``check_scenes`` is false). Raises ConfigError."""
    from ..registry import load_registry

    registry = registry if registry is not None else load_registry()
    spec = read_study(path, registry.tracers)
    try:
        base_data = _read_base(spec.base)
        pipes = _Pipelines(spec, base_data, registry, check_scenes)
        base_config = pipes.validate(pipes.overrides({}), None)
    except ConfigError as exc:
        raise _study_error(exc, spec, "base") from None
    seeds = spec.seeds if spec.seeds is not None else (base_config.seed,)
    variants, resolved = _variants(spec, pipes, seeds)
    trace_file = None
    if spec.tracer is not None:
        trace_file = "trace" + getattr(registry.tracers[spec.tracer].spec, "suffix", "")
    return Study(
        file=spec.file,
        name=spec.name,
        base=spec.base,
        seeds=seeds,
        set=spec.set,
        grid=spec.grid,
        variants=variants,
        resolved=resolved,
        tracer=spec.tracer,
        trace_file=trace_file,
        base_data=copy.deepcopy(base_data),
        registry=registry,
    )
