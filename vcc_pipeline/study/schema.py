"""The study file: reading it and validating its own keys.

A study file (TOML; paths inside it resolve against its folder)::

    name = "village-cliques"             # optional; defaults to the file's stem
    base = "../pipelines/village.toml"   # the pipeline every variant starts from
    seeds = [0, 1, 2]                    # optional; defaults to the base's pipeline.seed
    tracer = "rerun"                     # optional; see below
    [set]                                # applied to every variant (optional)
    "pipeline.coverage_threshold" = 0.8
    [grid]                               # the variants: the cross product of these lists
    "clique_cover.backend" = ["greedy", "cpsat"]
    "sampler.num_samples" = [250, 500]

``tracer`` names the installed tracer that traces every run (into its run folder) and
that the ``vcc_study_end`` hook is told about; ``"none"`` switches tracing off. Left
out, it is the installed tracer when exactly one is installed, else none.

Each problem is one :class:`~vcc_pipeline.errors.ConfigError` naming the study file,
the key and the allowed values. The pipelines of the variants are validated in
:mod:`vcc_pipeline.study.plan`.
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import ConfigError

__all__ = ["STUDY_KEYS", "NO_TRACER", "StudyFile", "read_study", "reserved_keys"]

#: The keys a study file may hold (``tracer`` last: it was added after the others).
STUDY_KEYS = ("name", "base", "seeds", "set", "grid", "tracer")
#: The ``tracer`` value that switches tracing off.
NO_TRACER = "none"


@dataclass(frozen=True)
class StudyFile:
    """A study file whose own keys are valid (its pipelines are not checked yet)."""

    file: Path
    name: str
    base: Path
    #: None when the file leaves ``seeds`` out (the base pipeline's seed is used)
    seeds: tuple[int, ...] | None
    tracer: str | None
    set: dict[str, Any]
    grid: dict[str, list[Any]]


def fail(message: str, file: Path, key: str | None = None, value: Any = None, allowed=None) -> ConfigError:
    """The study's ConfigError (the caller raises it)."""
    return ConfigError(message, file=file, key=key, value=value, allowed=allowed)


def reserved_keys(tracers) -> dict[str, str]:
    """Keys a study may not set (``vcc ablate`` sets them per run), with the reason."""
    out = {"pipeline.seed": "use the study's seeds = [...]"}
    for name in sorted(tracers):
        out[f"trace.{name}"] = (
            "vcc ablate writes each run's trace into its run folder "
            "(choose the tracer with the study's tracer = ...)"
        )
    return out


def _flatten(table: dict, file: Path, section: str, prefix: str = "") -> dict[str, Any]:
    """``{"a.b": 1}`` and ``{"a": {"b": 1}}`` both give ``{"a.b": 1}``."""
    out: dict[str, Any] = {}
    for key, value in table.items():
        path = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_flatten(value, file, section, prefix=f"{path}."))
            continue
        parts = path.split(".")
        if len(parts) < 2 or not all(parts):
            raise fail(
                "expected a key path SECTION.KEY",
                file,
                f"{section}.{path}",
                value,
                'e.g. "clique_cover.backend"',
            )
        out[path] = value
    return out


def _read_toml(file: Path) -> dict[str, Any]:
    try:
        with file.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise fail("study file not found", file) from None
    except IsADirectoryError:
        raise fail("is a directory, expected a study TOML file", file) from None
    except tomllib.TOMLDecodeError as exc:
        raise fail(f"not valid TOML: {exc}", file) from None
    except UnicodeDecodeError as exc:
        raise fail(f"not a UTF-8 text file: {exc}", file) from None


def _base(data: dict, file: Path) -> Path:
    allowed = "the path of a pipeline TOML file"
    if "base" not in data:
        raise fail("required key is missing", file, "base", allowed=allowed)
    if not isinstance(data["base"], str) or not data["base"]:
        raise fail("expected a path string", file, "base", data["base"], allowed)
    base = Path(data["base"]).expanduser()
    base = base if base.is_absolute() else (file.resolve().parent / base).resolve()
    if not base.is_file():
        raise fail(
            "pipeline file not found" if not base.exists() else "not a file",
            file,
            "base",
            str(base),
            f"{allowed}, relative to the study file",
        )
    return base


def _seeds(data: dict, file: Path) -> tuple[int, ...] | None:
    if "seeds" not in data:
        return None
    seeds = data["seeds"]
    if (
        not isinstance(seeds, list)
        or not seeds
        or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds)
    ):
        raise fail("expected a non-empty array of integers >= 0", file, "seeds", seeds, "e.g. [0, 1, 2]")
    if len(set(seeds)) != len(seeds):
        raise fail("a seed is listed twice", file, "seeds", seeds)
    return tuple(seeds)


def _tracer(data: dict, file: Path, tracers) -> str | None:
    installed = sorted(tracers)
    allowed = [*installed, NO_TRACER]
    if "tracer" not in data:
        return installed[0] if len(installed) == 1 else None
    name = data["tracer"]
    if not isinstance(name, str):
        raise fail("expected a tracer name", file, "tracer", name, allowed)
    if name == NO_TRACER:
        return None
    if name not in tracers:
        raise fail("unknown tracer (its plugin may not be installed)", file, "tracer", name, allowed)
    return name


def _tables(data: dict, file: Path, tracers) -> tuple[dict[str, Any], dict[str, list]]:
    for section in ("set", "grid"):
        if section in data and not isinstance(data[section], dict):
            raise fail("expected a table", file, section, data[section], f"a [{section}] table")
    settings = _flatten(data.get("set", {}), file, "set")
    grid = _flatten(data.get("grid", {}), file, "grid")
    reserved = reserved_keys(tracers)
    for section, table in (("set", settings), ("grid", grid)):
        for key in table:
            if key in reserved:
                raise fail(f"may not be set in a study: {reserved[key]}", file, f'{section}."{key}"')
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise fail(
                "expected a non-empty array of values",
                file,
                f'grid."{key}"',
                values,
                'an array, e.g. ["greedy", "cpsat"]',
            )
        shown = [json.dumps(v, sort_keys=True, default=str) for v in values]
        if len(set(shown)) != len(shown):
            raise fail("the same value is listed twice", file, f'grid."{key}"', values)
        if key in settings:
            raise fail("is both in [set] and in [grid]", file, f'grid."{key}"')
    return settings, grid


def read_study(path: Path | str, tracers) -> StudyFile:
    """Read a study file and validate its own keys. ``tracers``: the names of the
    installed tracers. Raises ConfigError."""
    file = Path(path)
    data = _read_toml(file)
    for key in data:
        if key not in STUDY_KEYS:
            raise fail("unknown key", file, key, allowed=STUDY_KEYS)
    name = data.get("name", file.stem)
    if not isinstance(name, str) or not name:
        raise fail("expected a non-empty string", file, "name", name, "a study name")
    base = _base(data, file)
    settings, grid = _tables(data, file, tracers)
    return StudyFile(
        file=file,
        name=name,
        base=base,
        seeds=_seeds(data, file),
        tracer=_tracer(data, file, tracers),
        set=settings,
        grid=grid,
    )
