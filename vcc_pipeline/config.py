"""Pipeline files: TOML loading, ``--set`` overrides and full validation.

Everything is checked before any work starts: sections, keys, types, ranges, backend
names, backend compatibility and cross-stage rules. Every problem is one
:class:`~vcc_pipeline.errors.ConfigError` naming the file, the key path, the bad value
and the allowed values.
"""

from __future__ import annotations

import copy
import dataclasses
import importlib.metadata
import tomllib
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from .backends import SCENE_STAGE, STAGES
from .capabilities import describe as describe_capabilities
from .errors import ConfigError, PluginError
from .params import did_you_mean, param, params_as_dict, parse_params
from .registry import (
    DISABLE_AUTOLOAD_ENV,
    RegisteredBackend,
    RegisteredTracer,
    Registry,
    load_registry,
)

__all__ = [
    "PipelineParams",
    "StageChoice",
    "TraceChoice",
    "PipelineConfig",
    "load_pipeline",
    "parse_override",
    "DEFAULT_BACKENDS",
]

#: Backends used when a stage's section (or its ``backend`` key) is left out.
DEFAULT_BACKENDS: dict[str, str] = {
    "sampler": "uniform",
    "clique_cover": "greedy",
    "ellipsoid": "mvee",
    "coverage": "monte-carlo",
}

SECTIONS = ("pipeline", "scene", *STAGES, "trace")


@dataclass(frozen=True)
class PipelineParams:
    """The ``[pipeline]`` section."""

    name: str = param("", "run name; defaults to the pipeline file's stem")
    seed: int = param(0, "random seed: same pipeline and seed give the same regions", ge=0)
    coverage_threshold: float = param(0.8, "alpha: stop once this fraction of C-free is covered", gt=0, le=1)
    max_iterations: int = param(50, "stop after this many Algorithm-1 iterations", ge=1)
    time_limit_s: float | None = param(None, "stop after this wall time (checked between iterations)", gt=0)
    trim_last_iteration: bool = param(
        True,
        "when an iteration reaches alpha, keep only as many of its regions (largest "
        "cliques first) as alpha needs; false: keep them all (Algorithm 1 as printed)",
    )
    required_plugins: tuple[str, ...] = param(
        (), 'plugin distributions the pipeline needs, as requirements (e.g. "vcc-qmc-sampler>=0.1")'
    )
    executor: Literal["local", "ray"] = param(
        "local", "where the backends' worker pools run: local processes, or Ray tasks (docs/cluster.md)"
    )
    address: str | None = param(
        None, 'the Ray cluster of executor = "ray" (HOST:PORT; default RAY_ADDRESS, else a Ray started here)'
    )
    prune: Literal["none", "greedy", "cpsat"] = param(
        "greedy",
        'after the run, drop the regions alpha does not need: "greedy" keeps a '
        "greedy set cover that still satisfies the coverage backend and keeps each overlap "
        'component connected; "cpsat": the fewest such regions by CP-SAT (ortools); "none" '
        "keeps every region",
    )
    prune_holdout: int = param(
        10000,
        "free samples of an independent stream on which the pruned regions must also "
        "cover alpha (guards against pruning to the coverage samples; 0: only the "
        "coverage backend decides)",
        ge=0,
    )
    bridge: Literal["none", "segment"] = param(
        "none",
        'after the run, when the overlap graph has several components: "segment" grows a '
        "region (the run's inflator) around a free segment from each smaller component "
        "to the largest (with the inflator's containment on, the region contains it)",
    )
    sample_clearance: float = param(
        0.0,
        "free samples (the sampler's, the coverage estimate's, the fresh coverage's and "
        "pruning's) must also be this far (metres) from every collision, on the exact "
        "geometry with the [scene] padding grown by it; the graph, the inflator and the "
        "region repair see the scene as it is (URDF scenes; 0: off; 0.01 is the VCC "
        "authors' robot setting, docs/robot-scenes.md)",
        ge=0,
    )
    overshoot: float = param(
        0.0,
        "keep iterating until the coverage estimate reaches alpha + overshoot, then let "
        "prune cut back to alpha: a set cover over a larger pool of regions",
        ge=0,
        lt=1,
    )
    region_repair_samples: int | None = param(
        None,
        "after each inflation, sample each new region this many times with the exact "
        "checker and cut off what collides, round after round (vcc_pipeline.repair; "
        "0: off; unset: 2000 on robot scenes, off elsewhere)",
        ge=0,
    )
    region_repair_rounds: int = param(
        3, "times the region repair may cut off what it found colliding and check again", ge=0
    )
    region_repair_margin: float = param(
        0.01, "move each repair plane this far (radians / metres) towards the region's centre", ge=0
    )
    fresh_coverage_samples: int = param(
        10000,
        "free samples drawn after the run, independent of the run's, to measure "
        "coverage with a two-sided interval and the regions' connectivity (0: skip)",
        ge=0,
    )


@dataclass(frozen=True)
class StageChoice:
    """The backend chosen for one stage and its validated parameters."""

    stage: str
    backend: str
    params: Any
    registered: RegisteredBackend

    @property
    def origin(self) -> str:
        return self.registered.origin

    def instantiate(self) -> object:
        return self.registered.spec.factory(self.params)


@dataclass(frozen=True)
class TraceChoice:
    """A tracer switched on by the ``[trace]`` section, with its validated parameters."""

    name: str
    params: Any
    registered: RegisteredTracer

    def instantiate(self) -> object:
        return self.registered.spec.factory(self.params)


@dataclass(frozen=True)
class PipelineConfig:
    """A fully validated pipeline."""

    source: Path | None
    pipeline: PipelineParams
    scene_file: Path
    scene: StageChoice
    stages: dict[str, StageChoice]
    trace: dict[str, TraceChoice]
    #: the registry the pipeline was validated against (for views of other backends)
    registry: Registry | None = dataclasses.field(default=None, compare=False, repr=False)

    def choice(self, stage: str, name: str, params: Any = None) -> StageChoice:
        """A StageChoice of another backend of ``stage`` (its default parameters unless
        ``params`` is given); the pipeline's own choice when ``name`` is the chosen one."""
        own = self.stages.get(stage) if stage != SCENE_STAGE else self.scene
        if own is not None and own.backend == name and params is None:
            return own
        registry = self.registry if self.registry is not None else load_registry()
        try:
            registered = registry.get(stage, name)
        except PluginError as exc:
            raise ConfigError(
                str(exc),
                file=self.source,
                key=f"{stage}.backend",
                value=name,
                allowed=registry.choices(stage),
            ) from None
        return StageChoice(
            stage, name, params if params is not None else registered.spec.params(), registered
        )

    @property
    def scene_options(self) -> Any:
        """The scene backend's validated ``[scene]`` keys (besides ``file``, ``backend``)."""
        return self.scene.params

    @property
    def name(self) -> str:
        return self.pipeline.name

    @property
    def seed(self) -> int:
        return self.pipeline.seed

    @property
    def coverage_threshold(self) -> float:
        return self.pipeline.coverage_threshold

    def resolved(self) -> dict[str, Any]:
        """The configuration with every default filled in, as plain values."""
        out: dict[str, Any] = {
            "pipeline": params_as_dict(self.pipeline),
            "scene": {
                "file": str(self.scene_file),
                "backend": self.scene.backend,
                **params_as_dict(self.scene.params),
            },
        }
        for stage in STAGES:
            choice = self.stages[stage]
            out[stage] = {"backend": choice.backend, **params_as_dict(choice.params)}
        if self.trace:
            out["trace"] = {k: v for t in self.trace.values() for k, v in params_as_dict(t.params).items()}
        return out


def parse_override(text: str) -> tuple[list[str], Any]:
    """``"a.b=VALUE"`` -> (["a", "b"], value): VALUE is read as a TOML value where it
    parses as one, otherwise kept as a plain string."""
    if "=" not in text:
        raise ConfigError(f"override {text!r} is not KEY=VALUE", key="--set", allowed="KEY.PATH=VALUE")
    key, raw = text.split("=", 1)
    path = key.strip().split(".")
    if not all(path):
        raise ConfigError(f"bad key path {key!r} in override", key="--set", allowed="KEY.PATH=VALUE")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return path, value


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError("pipeline file not found", file=path) from None
    except IsADirectoryError:
        raise ConfigError("is a directory, expected a pipeline TOML file", file=path) from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"not valid TOML: {exc}", file=path) from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"not a UTF-8 text file: {exc}", file=path) from None


def _apply_override(data: dict, path: list[str], value: Any, file: Path | None) -> None:
    node = data
    for i, part in enumerate(path[:-1]):
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            raise ConfigError(
                "cannot set a key below a value that is not a table",
                file=file,
                key=".".join(path[: i + 1]),
                value=child,
            )
        node = child
    node[path[-1]] = value


def load_pipeline(
    path: Path | str,
    overrides: Iterable[str] = (),
    *,
    seed: int | None = None,
    registry: Registry | None = None,
) -> PipelineConfig:
    """Read, override and validate a pipeline file (does not load the scene)."""
    path = Path(path)
    return load_pipeline_data(_read_toml(path), path, overrides, seed=seed, registry=registry)


def load_pipeline_data(
    data: dict[str, Any],
    path: Path | None,
    overrides: Iterable[str] = (),
    *,
    seed: int | None = None,
    registry: Registry | None = None,
) -> PipelineConfig:
    """Override and validate a pipeline given as a dict (``path``: where it came from)."""
    data = copy.deepcopy(data)
    cwd_keys: set[str] = set()
    for text in overrides:
        key_path, value = parse_override(text)
        _apply_override(data, key_path, value, path)
        cwd_keys.add(".".join(key_path))
    if seed is not None:
        data.setdefault("pipeline", {})
        if isinstance(data["pipeline"], dict):
            data["pipeline"]["seed"] = seed
    return validate_pipeline(data, file=path, cwd_keys=frozenset(cwd_keys), registry=registry)


def validate_pipeline(
    data: dict[str, Any],
    *,
    file: Path | None,
    cwd_keys: frozenset[str] = frozenset(),
    registry: Registry | None = None,
) -> PipelineConfig:
    """Validate a pipeline given as a dict (what a TOML file parses to)."""
    data = copy.deepcopy(data)
    registry = registry if registry is not None else load_registry()
    base_dir = (file.parent if file is not None else Path.cwd()).resolve()

    for section, value in data.items():
        if section not in SECTIONS:
            raise ConfigError(
                "unknown section" + did_you_mean(section, SECTIONS), file=file, key=section, allowed=SECTIONS
            )
        if not isinstance(value, dict):
            raise ConfigError(
                "expected a table",
                file=file,
                key=section,
                value=value,
                allowed=f"a [{section}] table",
            )

    pipeline = parse_params(
        PipelineParams,
        data.get("pipeline", {}),
        file=file,
        section="pipeline",
        base_dir=base_dir,
        cwd_keys=cwd_keys,
    )
    if not pipeline.name:
        stem = file.stem if file is not None else "pipeline"
        pipeline = dataclasses.replace(pipeline, name=stem)

    _check_required_plugins(pipeline.required_plugins, registry, file)
    if pipeline.overshoot > 0 and pipeline.coverage_threshold + pipeline.overshoot >= 1:
        raise ConfigError(
            f"coverage_threshold + overshoot = {pipeline.coverage_threshold + pipeline.overshoot:g} "
            "cannot be reached (the run would go on to max_iterations)",
            file=file,
            key="pipeline.overshoot",
            value=pipeline.overshoot,
            allowed=f"0 <= overshoot < {1 - pipeline.coverage_threshold:g} (1 - coverage_threshold)",
        )

    stages = {
        stage: _choose_backend(stage, data.get(stage, {}), registry, file, base_dir, cwd_keys)
        for stage in STAGES
    }

    scene_file, scene = _choose_scene(data.get("scene"), registry, file, base_dir, cwd_keys)
    _check_requirements(scene, stages, registry, file)
    _check_cross_stage(stages, file)

    trace = _parse_trace(data.get("trace", {}), registry, file, base_dir, cwd_keys)

    return PipelineConfig(
        source=file.resolve() if file is not None else None,
        pipeline=pipeline,
        scene_file=scene_file,
        scene=scene,
        stages=stages,
        trace=trace,
        registry=registry,
    )


@dataclass(frozen=True)
class _SceneFile:
    file: Path = param(help="the scene: a polytope scene TOML, or a URDF/SDF")


def _choose_backend(
    stage: str,
    table: dict[str, Any],
    registry: Registry,
    file: Path | None,
    base_dir: Path,
    cwd_keys: frozenset[str],
) -> StageChoice:
    name = table.get("backend", DEFAULT_BACKENDS.get(stage))
    if name is None:
        raise ConfigError(
            "required key is missing",
            file=file,
            key=f"{stage}.backend",
            allowed=registry.choices(stage) or ["(no backend installed)"],
        )
    if not isinstance(name, str):
        raise ConfigError(
            "expected a backend name",
            file=file,
            key=f"{stage}.backend",
            value=name,
            allowed=registry.choices(stage),
        )
    try:
        registered = registry.get(stage, name)
    except PluginError as exc:
        raise ConfigError(
            str(exc),
            file=file,
            key=f"{stage}.backend",
            value=name,
            allowed=registry.choices(stage) or ["(no backend installed)"],
        ) from None
    _check_installed(registered.spec, f"{stage} backend {name!r}", f"{stage}.backend", file)
    params = parse_params(
        registered.spec.params,
        table,
        file=file,
        section=stage,
        base_dir=base_dir,
        cwd_keys=cwd_keys,
        ignore=frozenset({"backend"}),
    )
    return StageChoice(stage, name, params, registered)


def _check_installed(spec: Any, what: str, key: str, file: Path | None) -> None:
    """A backend (or tracer) whose library is not installed: one error with the fix."""
    missing = spec.missing_modules()
    if missing:
        raise ConfigError(
            f"{what} needs the Python module {', '.join(missing)}, which is not installed; "
            f"{spec.install_hint()}",
            file=file,
            key=key,
            value=spec.name,
        )


def _parse_trace(
    table: dict[str, Any], registry: Registry, file, base_dir: Path, cwd_keys: frozenset[str]
) -> dict[str, TraceChoice]:
    owner = {
        f.name: name for name, rt in registry.tracers.items() for f in dataclasses.fields(rt.spec.params)
    }
    for key, value in table.items():
        if key not in owner:
            hint = (
                ""
                if owner
                else ("; no tracer plugin is installed (the Rerun tracer, vcc_rerun, may not be installed)")
            )
            raise ConfigError(
                f"unknown trace key{did_you_mean(key, owner)}{hint}",
                file=file,
                key=f"trace.{key}",
                value=value,
                allowed=sorted(owner) or None,
            )
    active = {}
    for name, rt in sorted(registry.tracers.items()):
        own = {k: v for k, v in table.items() if owner[k] == name}
        if not own:
            continue
        if name not in own:
            extra = next(iter(own))
            raise ConfigError(
                f"has no effect unless trace.{name} is set", file=file, key=f"trace.{extra}", value=own[extra]
            )
        params = parse_params(
            rt.spec.params, own, file=file, section="trace", base_dir=base_dir, cwd_keys=cwd_keys
        )
        if getattr(params, name) is not None:
            _check_installed(rt.spec, f"tracer {name!r}", f"trace.{name}", file)
            active[name] = TraceChoice(name, params, rt)
    return active


def _choose_scene(
    table: Any, registry: Registry, file: Path | None, base_dir: Path, cwd_keys: frozenset[str]
) -> tuple[Path, StageChoice]:
    """The ``[scene]`` file and its scene backend (``backend``, or chosen by suffix)."""
    if table is None:
        raise ConfigError(
            "required section is missing", file=file, key="scene", allowed="a [scene] table with file = PATH"
        )
    if isinstance(table.get("file"), str) and "://" in table["file"]:
        return _scene_from_uri(table, registry, file, base_dir, cwd_keys)
    scene_file = parse_params(
        _SceneFile,
        {"file": table["file"]} if "file" in table else {},
        file=file,
        section="scene",
        base_dir=base_dir,
        cwd_keys=cwd_keys,
    ).file
    if not scene_file.is_file():
        raise ConfigError(
            "scene file not found" if not scene_file.exists() else "scene file is not a file",
            file=file,
            key="scene.file",
            value=str(scene_file),
        )
    if "backend" not in table:
        table = {**table, "backend": _scene_backend_for(scene_file, registry, file)}
    rest = {k: v for k, v in table.items() if k != "file"}
    return scene_file, _choose_backend(SCENE_STAGE, rest, registry, file, base_dir, cwd_keys)


def _scene_from_uri(
    table: dict, registry: Registry, file: Path | None, base_dir: Path, cwd_keys: frozenset[str]
) -> tuple[Path, StageChoice]:
    """``[scene] file`` given as a URI (``package://NAME/...``): the scene backend
    resolves it (its ``resolve_file(uri, base_dir)``) to a file."""
    uri = table["file"]
    name = table.get("backend") or default_scene_backend(uri, registry)
    if name is None:
        _scene_backend_for(Path(uri), registry, file)  # raises, listing the choices
    rest = {k: v for k, v in table.items() if k != "file"}
    choice = _choose_backend(
        SCENE_STAGE,
        {**rest, "backend": name},
        registry,
        file,
        base_dir if "scene.file" not in cwd_keys else Path.cwd(),
        cwd_keys,
    )
    resolve = getattr(choice.instantiate(), "resolve_file", None)
    if resolve is None:
        raise ConfigError(
            f"scene backend {name!r} does not resolve URIs; give a file path",
            file=file,
            key="scene.file",
            value=uri,
        )
    try:
        scene_file = Path(resolve(uri, base_dir if "scene.file" not in cwd_keys else Path.cwd()))
    except (ValueError, OSError) as exc:
        raise ConfigError(str(exc), file=file, key="scene.file", value=uri) from None
    if not scene_file.is_file():
        raise ConfigError(
            f"resolves to {scene_file}, which is not a file", file=file, key="scene.file", value=uri
        )
    return scene_file, choice


def default_scene_backend(scene_file: str | Path, registry: Registry) -> str | None:
    """The scene backend that reads files of ``scene_file``'s suffix by default, if one."""
    suffix = Path(scene_file).suffix.lower()
    names = [rb.spec.name for rb in registry.by_stage(SCENE_STAGE) if suffix in rb.spec.suffixes]
    return names[0] if len(names) == 1 else None


def _scene_backend_for(scene_file: Path, registry: Registry, file: Path | None) -> str:
    suffix = scene_file.suffix.lower()
    names = [rb.spec.name for rb in registry.by_stage(SCENE_STAGE) if suffix in rb.spec.suffixes]
    if len(names) == 1:
        return names[0]
    allowed = [
        f"{rb.spec.name} ({', '.join(rb.spec.suffixes) or 'no default suffix'}; {rb.origin})"
        for rb in registry.by_stage(SCENE_STAGE)
    ]
    why = (
        (f"several scene backends read {suffix!r} files ({', '.join(names)}): choose one with scene.backend")
        if names
        else (
            f"no installed scene backend reads {suffix or 'suffix-less'!r} files by default; "
            "set scene.backend or use a file of a known type"
        )
    )
    raise ConfigError(
        why,
        file=file,
        key="scene.backend",
        value=str(scene_file),
        allowed=allowed or ["(no scene backend installed)"],
    )


def _check_requirements(scene: StageChoice, stages: dict[str, StageChoice], registry: Registry, file) -> None:
    """Every stage's ``requires`` against what the scene and visibility backends provide."""
    scene_caps = set(scene.registered.spec.provides)
    _require(
        stages["visibility"],
        scene_caps,
        registry,
        file,
        f"scene backend {scene.backend!r} does not provide",
        "scene",
    )
    provided = scene_caps | set(stages["visibility"].registered.spec.provides)
    who = (
        f"neither scene backend {scene.backend!r} nor visibility backend "
        f"{stages['visibility'].backend!r} provides"
    )
    for stage in STAGES:
        if stage != "visibility":
            _require(stages[stage], provided, registry, file, who, "visibility")


def _require(choice: StageChoice, provided: set[type], registry: Registry, file, who: str, kind: str) -> None:
    needed = set(choice.registered.spec.requires)
    missing = needed - provided
    if not missing:
        return
    compatible = [rb.spec.name for rb in registry.by_stage(choice.stage) if set(rb.spec.requires) <= provided]
    providers = [rb.spec.name for rb in registry.by_stage(kind) if needed <= set(rb.spec.provides)]
    raise ConfigError(
        f"{choice.stage} backend {choice.backend!r} needs {describe_capabilities(list(missing))}, "
        f"which {who} ({kind} backends that do: {', '.join(providers) or 'none installed'})",
        file=file,
        key=f"{choice.stage}.backend",
        value=choice.backend,
        allowed=compatible or ["(none compatible)"],
    )


def _check_required_plugins(requirements: tuple[str, ...], registry: Registry, file) -> None:
    from packaging.requirements import InvalidRequirement, Requirement

    for i, text in enumerate(requirements):
        key = f"pipeline.required_plugins[{i}]"
        try:
            req = Requirement(text)
        except InvalidRequirement as exc:
            raise ConfigError(
                f"not a requirement: {exc}",
                file=file,
                key=key,
                value=text,
                allowed="a distribution name with an optional version, e.g. 'name>=1.0'",
            ) from None
        hint = f"install it with: pip install '{text}'"
        try:
            version = importlib.metadata.version(req.name)
        except importlib.metadata.PackageNotFoundError:
            raise ConfigError(
                f"required plugin {req.name!r} is not installed; {hint}", file=file, key=key, value=text
            ) from None
        if req.specifier and not req.specifier.contains(version, prereleases=True):
            raise ConfigError(
                f"required plugin {req.name!r} is installed at version {version}; {hint}",
                file=file,
                key=key,
                value=text,
            )
        canonical = {d.lower().replace("_", "-") for d in registry.distributions}
        if req.name.lower().replace("_", "-") not in canonical:
            why = next(
                (
                    f"it failed to load: {b.error}"
                    for b in registry.broken
                    if b.distribution.split(" ")[0].lower() == req.name.lower()
                ),
                None,
            )
            if why is None and registry.disabled:
                why = f"plugin autoloading is disabled ({DISABLE_AUTOLOAD_ENV} is set)"
            raise ConfigError(
                f"required plugin {req.name!r} {version} is installed but its plugins are "
                f"not loaded: {why or 'it declares no vcc_pipeline entry point'}",
                file=file,
                key=key,
                value=text,
            )


def _check_cross_stage(stages: dict[str, StageChoice], file) -> None:
    k = getattr(stages["sampler"].params, "num_samples", None)
    s_min = getattr(stages["clique_cover"].params, "min_clique_size", None)
    if k is not None and s_min is not None and k < s_min:
        raise ConfigError(
            f"K (sampler.num_samples) is smaller than s_min (clique_cover.min_clique_size "
            f"= {s_min}): no clique could ever be kept",
            file=file,
            key="sampler.num_samples",
            value=k,
            allowed=f">= {s_min}",
        )


def apply_overrides(
    data: dict[str, Any], overrides: dict[str, Any], *, file: Path | None = None
) -> dict[str, Any]:
    """A deep copy of pipeline ``data`` with each ``"section.key"`` of ``overrides`` set
    to its value, as given (Python values, not TOML text); ``file`` names the pipeline
    in errors. Validate the result with :func:`validate_pipeline`."""
    data = copy.deepcopy(data)
    for key, value in overrides.items():
        path = key.split(".")
        if not all(path):
            raise ConfigError(f"bad key path {key!r}", file=file, key=key, allowed="SECTION.KEY")
        _apply_override(data, path, copy.deepcopy(value), file)
    return data
