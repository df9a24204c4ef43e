"""``vcc ablate``: run every variant x seed of a study and compare them.

A study file (TOML; paths inside it resolve against its folder)::

    name = "village-cliques"             # optional; defaults to the file's stem
    base = "../pipelines/village.toml"   # the pipeline every variant starts from
    seeds = [0, 1, 2]                    # optional; defaults to the base's pipeline.seed
    [set]                                # applied to every variant (optional)
    "pipeline.coverage_threshold" = 0.8
    [grid]                               # the variants: the cross product of these lists
    "clique_cover.backend" = ["greedy", "cpsat"]
    "sampler.num_samples" = [250, 500]

Everything is validated before any run starts: the study's own keys, then every
variant's pipeline (as ``vcc validate`` would, scene included). Each run is
``load_pipeline(base, overrides, seed=...)`` + :class:`~vcc_pipeline.runner.Run` with a
:class:`~vcc_pipeline.results.ResultsWriter` into ``OUT/runs/<variant>-seed<k>/`` and,
when the Rerun tracer is installed, ``trace.rerun`` set to ``trace.rrd`` in that folder.
Runs go to local processes (``concurrent.futures.ProcessPoolExecutor``) or to a Ray
cluster (``--executor ray``; Ray is imported only then). A run whose folder already holds
a ``summary.json`` of the same pipeline that ended normally is not repeated, so running
a study again resumes it. At the end ``OUT/results.csv`` and ``OUT/results.md`` get one
row per variant (mean and standard deviation over the seeds of regions, runtime and
measured coverage, with alpha, K and s_min) and ``OUT/ablation.rrd`` puts every run's
coverage and region count side by side (written by the ``vcc_rerun`` plugin package).

The core imports no backend library: Ray and the Rerun writer are imported lazily.
"""

from __future__ import annotations

import csv
import importlib
import io
import itertools
import json
import math
import multiprocessing
import os
import re
import shutil
import statistics
import sys
import tempfile
import tomllib
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from .errors import ConfigError, InputError, VccError
from .workers import exit_with_parent

__all__ = [
    "Study",
    "Variant",
    "RunTask",
    "load_study",
    "plan_runs",
    "run_study",
    "summarize",
    "main",
    "execute_run",
    "warm_up",
    "STUDY_KEYS",
    "FINISHED",
]

STUDY_KEYS = ("name", "base", "seeds", "set", "grid")
#: ``terminated_by`` values of a finished run (not repeated on resume).
FINISHED = ("coverage", "iteration_limit", "time_limit")
#: Keys a study may not set: ``vcc ablate`` sets them per run.
RESERVED = {
    "pipeline.seed": "use the study's seeds = [...]",
    "trace.rerun": "vcc ablate writes each run's trace into its run folder",
}
TRACE_FILE = "trace.rrd"


@dataclass(frozen=True)
class Variant:
    """One point of the grid: its folder-safe name and the values of the grid keys."""

    name: str
    values: dict[str, Any]
    overrides: tuple[str, ...]


@dataclass(frozen=True)
class Study:
    """A validated study file."""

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
    #: whether runs are traced (the ``rerun`` tracer is installed)
    traced: bool = True


@dataclass(frozen=True)
class RunTask:
    """One run of a study: picklable, so it can go to another process or machine."""

    variant: str
    seed: int
    run_id: str
    base: str
    overrides: tuple[str, ...]
    traced: bool


# -- the study file --------------------------------------------------------------------
def _fail(message: str, file: Path, key: str | None = None, value: Any = None, allowed=None):
    return ConfigError(message, file=file, key=key, value=value, allowed=allowed)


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
            raise _fail("expected a key path SECTION.KEY", file, f"{section}.{path}", value,
                        "e.g. \"clique_cover.backend\"")
        out[path] = value
    return out


def _toml_value(value: Any, file: Path, key: str) -> str:
    """A Python value read from TOML, written back as a TOML value (for ``--set``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # JSON string escapes are TOML basic-string escapes
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v, file, key) for v in value) + "]"
    if isinstance(value, dict):
        items = ", ".join(f"{json.dumps(k)} = {_toml_value(v, file, key)}" for k, v in value.items())
        return "{" + items + "}"
    raise _fail("unsupported value type", file, key, value, "a TOML string, number, boolean or array")


def _label(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list):
        return "-".join(_label(v) for v in value)
    return str(value)


def _variant_names(grid: dict[str, list[Any]], combos: list[tuple]) -> list[str]:
    if not grid:
        return ["base"]
    keys = list(grid)
    leaves = [k.split(".")[-1] for k in keys]
    shown = [leaf if leaves.count(leaf) == 1 else key for leaf, key in zip(leaves, keys)]
    names = []
    for combo in combos:
        text = ",".join(f"{s}={_label(v)}" for s, v in zip(shown, combo))
        names.append(re.sub(r"[^A-Za-z0-9._=,+-]+", "-", text).strip("-") or "variant")
    seen: dict[str, int] = {}
    out = []
    for n in names:
        seen[n] = seen.get(n, 0) + 1
        out.append(n if names.count(n) == 1 else f"{n}-{seen[n]}")
    return out


def _path_keys(config, keys: Iterable[str]) -> set[str]:
    """The keys among ``keys`` whose parameter is a path (they resolve against the
    study file's folder, not the current directory)."""
    out = set()
    for key in keys:
        section, _, name = key.partition(".")
        if "." in name:
            continue
        if section == "scene":
            value = config.scene_file if name == "file" else getattr(config.scene_options, name, None)
        elif section == "pipeline":
            value = getattr(config.pipeline, name, None)
        elif section == "trace":
            value = next((getattr(t.params, name) for t in config.trace.values()
                          if hasattr(t.params, name)), None)
        elif section in config.stages:
            value = getattr(config.stages[section].params, name, None)
        else:
            value = None
        if isinstance(value, Path):
            out.add(key)
    return out


def load_study(path: Path | str, *, registry=None, check_scenes: bool = True) -> Study:
    """Read and fully validate a study file: its keys, then every variant's pipeline
    (and scene, unless ``check_scenes`` is false). Raises ConfigError."""
    from .config import load_pipeline
    from .registry import load_registry

    file = Path(path)
    try:
        with file.open("rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise _fail("study file not found", file) from None
    except IsADirectoryError:
        raise _fail("is a directory, expected a study TOML file", file) from None
    except tomllib.TOMLDecodeError as exc:
        raise _fail(f"not valid TOML: {exc}", file) from None
    except UnicodeDecodeError as exc:
        raise _fail(f"not a UTF-8 text file: {exc}", file) from None
    for key in data:
        if key not in STUDY_KEYS:
            raise _fail("unknown key", file, key, allowed=STUDY_KEYS)
    folder = file.resolve().parent

    name = data.get("name", file.stem)
    if not isinstance(name, str) or not name:
        raise _fail("expected a non-empty string", file, "name", name, "a study name")

    if "base" not in data:
        raise _fail("required key is missing", file, "base", allowed="the path of a pipeline TOML file")
    if not isinstance(data["base"], str) or not data["base"]:
        raise _fail("expected a path string", file, "base", data["base"], "the path of a pipeline TOML file")
    base = Path(data["base"]).expanduser()
    base = base if base.is_absolute() else (folder / base).resolve()
    if not base.is_file():
        raise _fail("pipeline file not found" if not base.exists() else "not a file",
                    file, "base", str(base), "the path of a pipeline TOML file, relative to the study file")

    for section in ("set", "grid"):
        if section in data and not isinstance(data[section], dict):
            raise _fail("expected a table", file, section, data[section], f"a [{section}] table")
    settings = _flatten(data.get("set", {}), file, "set")
    grid = _flatten(data.get("grid", {}), file, "grid")
    for section, table in (("set", settings), ("grid", grid)):
        for key in table:
            if key in RESERVED:
                raise _fail(f"may not be set in a study: {RESERVED[key]}", file, f'{section}."{key}"')
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise _fail("expected a non-empty array of values", file, f'grid."{key}"', values,
                        "an array, e.g. [\"greedy\", \"cpsat\"]")
        shown = [json.dumps(v, sort_keys=True, default=str) for v in values]
        if len(set(shown)) != len(shown):
            raise _fail("the same value is listed twice", file, f'grid."{key}"', values)
        if key in settings:
            raise _fail("is both in [set] and in [grid]", file, f'grid."{key}"')

    registry = registry if registry is not None else load_registry()
    traced = "rerun" in registry.tracers
    def load(raw: dict[str, Any], seed: int | None):
        """The variant's pipeline; paths set in the study resolve against its folder."""
        raw = dict(raw)

        def relative(value) -> bool:
            return isinstance(value, str) and bool(value) and not Path(value).expanduser().is_absolute()

        def anchor(value: str) -> str:
            return str((folder / Path(value).expanduser()).resolve())

        if relative(raw.get("scene.file")):  # checked while loading: fix it first
            raw["scene.file"] = anchor(raw["scene.file"])
        overrides = [f"{k}={_toml_value(v, file, k)}" for k, v in raw.items()]
        config = load_pipeline(base, overrides, seed=seed, registry=registry)
        fix = [k for k in _path_keys(config, raw) if relative(raw[k])]
        if fix:
            raw.update({k: anchor(raw[k]) for k in fix})
            overrides = [f"{k}={_toml_value(v, file, k)}" for k, v in raw.items()]
            config = load_pipeline(base, overrides, seed=seed, registry=registry)
        return config, tuple(overrides)

    try:
        base_config, _ = load(settings, None)
    except ConfigError as exc:
        raise _study_error(exc, file, base, "base", settings, grid) from None

    if "seeds" in data:
        seeds = data["seeds"]
        if (not isinstance(seeds, list) or not seeds
                or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds)):
            raise _fail("expected a non-empty array of integers >= 0", file, "seeds", seeds, "e.g. [0, 1, 2]")
        if len(set(seeds)) != len(seeds):
            raise _fail("a seed is listed twice", file, "seeds", seeds)
        seeds = tuple(seeds)
    else:
        seeds = (base_config.seed,)

    combos = list(itertools.product(*grid.values())) if grid else [()]
    names = _variant_names(grid, combos)
    variants = []
    resolved: dict[tuple[str, int], dict] = {}
    checked_scenes: set = set()
    for vname, combo in zip(names, combos):
        values = dict(zip(grid, combo))
        raw = {**settings, **values}
        try:
            config, overrides = load(raw, seeds[0])
            if check_scenes:
                scene_key = (str(config.scene_file), config.stages["visibility"].backend,
                             repr(config.stages["visibility"].params), repr(config.scene_options))
                if scene_key not in checked_scenes:
                    from .scenes import load_checker

                    load_checker(config)
                    checked_scenes.add(scene_key)
        except ConfigError as exc:
            raise _study_error(exc, file, base, vname, settings, grid) from None
        except InputError as exc:
            raise _fail(f"variant {vname}: {exc}", file, "base", str(base)) from None
        for seed in seeds:
            resolved[(vname, seed)] = _comparable(config.resolved(), seed)
        variants.append(Variant(vname, values, overrides))
    return Study(file=file, name=name, base=base, seeds=seeds, set=settings, grid=grid,
                 variants=tuple(variants), resolved=resolved, traced=traced)


def _study_error(exc: ConfigError, file: Path, base: Path, variant: str, settings, grid) -> ConfigError:
    key = None
    if exc.key in grid:
        key = f'grid."{exc.key}"'
    elif exc.key in settings:
        key = f'set."{exc.key}"'
    where = "the base pipeline" if variant == "base" else f"variant {variant}"
    return ConfigError(f"{where} is invalid: {exc}", file=file, key=key,
                       value=exc.value if key else None)


def _comparable(resolved: dict, seed: int) -> dict:
    """The resolved pipeline as JSON values, without the trace section, for ``seed``."""
    out = json.loads(json.dumps({k: v for k, v in resolved.items() if k != "trace"}))
    out["pipeline"]["seed"] = seed
    return out


# -- planning and resuming ---------------------------------------------------------------
def run_name(variant: str, seed: int) -> str:
    return f"{variant}-seed{seed}"


def plan_runs(study: Study) -> list[RunTask]:
    """Every variant x seed, in order."""
    return [
        RunTask(v.name, seed, run_name(v.name, seed), str(study.base), v.overrides, study.traced)
        for v in study.variants
        for seed in study.seeds
    ]


def finished_summary(study: Study, task: RunTask, run_dir: Path) -> dict | None:
    """The run's summary when it finished earlier with the same pipeline, else None."""
    try:
        summary = json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if summary.get("terminated_by") not in FINISHED:
        return None
    if _comparable(summary.get("pipeline", {}), task.seed) != study.resolved.get((task.variant, task.seed)):
        return None
    if task.traced and not (run_dir / TRACE_FILE).is_file():
        return None
    return summary


# -- executing one run (in a worker process) ---------------------------------------------
def execute_run(task: RunTask, run_dir: str | Path) -> dict:
    """Run one task into ``run_dir``; returns ``{"summary": ...}`` or ``{"error": ...}``.
    Never raises (the error text crosses process boundaries)."""
    from .config import load_pipeline
    from .results import ResultsWriter
    from .runner import Run

    run_dir = Path(run_dir)
    try:
        overrides = list(task.overrides)
        if task.traced:
            overrides.append(f"trace.rerun={json.dumps(str((run_dir / TRACE_FILE).resolve()))}")
        config = load_pipeline(task.base, overrides, seed=task.seed)
        run_dir.mkdir(parents=True, exist_ok=True)
        for stale in ("summary.json", TRACE_FILE):
            (run_dir / stale).unlink(missing_ok=True)
        Run(config, [ResultsWriter(run_dir)], run_id=task.run_id).execute()
    except BaseException as exc:  # noqa: BLE001 - reported to the driver
        text = f"{type(exc).__name__}: {exc}"
        if isinstance(exc, KeyboardInterrupt):
            text = "interrupted"
        return {"error": text}
    try:
        return {"summary": json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))}
    except (OSError, ValueError) as exc:
        return {"error": f"the run left no readable summary.json: {exc}"}


def _execute_collect(task: RunTask) -> dict:
    """For remote workers: run into a temporary folder and return its files' bytes."""
    with tempfile.TemporaryDirectory(prefix="vcc-ablate-") as tmp:
        run_dir = Path(tmp) / task.run_id
        out = execute_run(task, run_dir)
        if run_dir.is_dir():
            out["files"] = {p.name: p.read_bytes() for p in run_dir.iterdir()
                            if p.is_file() and not p.name.startswith(".")}
        return out


_WARM = False


def _execute_collect_warm(task: RunTask) -> dict:
    global _WARM
    if not _WARM:
        warm_up()
        _WARM = True
    return _execute_collect(task)


# -- executors ---------------------------------------------------------------------------
Done = Callable[[RunTask, dict], None]


def warm_up() -> None:
    """Worker start-up: load the plugins and build each tracer once, so the imports they
    need (the Rerun SDK, for one) are not timed as part of the worker's first run."""
    from .registry import load_registry

    exit_with_parent()
    for rt in load_registry().tracers.values():
        try:
            rt.spec.factory(rt.spec.params())
        except Exception:  # a tracer that cannot be built with its defaults: no warm-up
            pass


def _run_local(tasks: list[RunTask], runs_dir: Path, workers: int, done: Done) -> None:
    context = multiprocessing.get_context("spawn")  # no fork of a process with threads
    with ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=warm_up) as pool:
        futures = {pool.submit(execute_run, t, runs_dir / t.run_id): t for t in tasks}
        try:
            for fut in as_completed(futures):
                task = futures[fut]
                try:
                    out = fut.result()
                except Exception as exc:  # a worker died
                    out = {"error": f"worker failed: {type(exc).__name__}: {exc}"}
                done(task, out)
        except KeyboardInterrupt:
            pool.shutdown(wait=False, cancel_futures=True)
            raise


def _run_ray(tasks: list[RunTask], runs_dir: Path, workers: int | None, done: Done) -> None:
    try:
        ray = importlib.import_module("ray")
    except ImportError:
        raise InputError(
            "--executor ray needs Ray, which is not installed: pip install 'vcc-pipeline[ray]' "
            "(or pip install 'ray>=2.9'); or use --executor local"
        ) from None
    if not ray.is_initialized():
        address = os.environ.get("RAY_ADDRESS") or None
        kwargs = {} if address or workers is None else {"num_cpus": workers}
        ray.init(address=address, ignore_reinit_error=True, log_to_driver=False, **kwargs)
    remote = ray.remote(num_cpus=1)(_execute_collect_warm)
    refs = {remote.remote(t): t for t in tasks}
    pending = list(refs)
    try:
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                task = refs[ref]
                try:
                    out = ray.get(ref)
                except Exception as exc:
                    out = {"error": f"ray task failed: {type(exc).__name__}: {exc}"}
                files = out.pop("files", {})
                if files:
                    run_dir = runs_dir / task.run_id
                    if run_dir.exists():
                        shutil.rmtree(run_dir)
                    run_dir.mkdir(parents=True)
                    for fname, blob in files.items():
                        (run_dir / fname).write_bytes(blob)
                done(task, out)
    except KeyboardInterrupt:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise


# -- the table ---------------------------------------------------------------------------
def _mean_std(values: list[float]) -> tuple[float, float]:
    if not values:
        return math.nan, math.nan
    return statistics.fmean(values), (statistics.stdev(values) if len(values) > 1 else 0.0)


def summarize(study: Study, summaries: dict[str, dict]) -> list[dict[str, Any]]:
    """One row per variant from the runs' summaries (keyed by run id)."""
    rows = []
    for v in study.variants:
        runs = [summaries[run_name(v.name, s)] for s in study.seeds if run_name(v.name, s) in summaries]
        pipe = runs[0]["pipeline"] if runs else study.resolved[(v.name, study.seeds[0])]
        row: dict[str, Any] = {"variant": v.name}
        for key, value in v.values.items():
            row[key] = _label(value)
        row["alpha"] = pipe["pipeline"]["coverage_threshold"]
        row["K"] = pipe.get("sampler", {}).get("num_samples")
        row["s_min"] = pipe.get("clique_cover", {}).get("min_clique_size")
        row["runs"] = len(runs)
        row["seeds"] = " ".join(str(s) for s in study.seeds)
        for col, key in (("regions", "num_regions"), ("runtime_s", "wall_time_s"),
                         ("coverage", "coverage"), ("coverage_lower_bound", "coverage_lower_bound"),
                         ("iterations", "iterations")):
            vals = [float(r[key]) for r in runs if r.get(key) is not None]
            row[f"{col}_mean"], row[f"{col}_std"] = _mean_std(vals)
        rows.append(row)
    return rows


def _csv_text(rows: list[dict]) -> str:
    buf = io.StringIO()
    if rows:
        writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        for r in rows:
            writer.writerow({k: (repr(v) if isinstance(v, float) and not math.isnan(v) else
                                 "" if isinstance(v, float) else v) for k, v in r.items()})
    return buf.getvalue()


def _pm(mean: float, std: float, digits: int) -> str:
    if math.isnan(mean):
        return "-"
    return f"{mean:.{digits}f} ± {std:.{digits}f}"


def _markdown(study: Study, rows: list[dict]) -> str:
    lines = [
        f"# Study {study.name}",
        "",
        f"Base pipeline `{study.base}`, seeds {', '.join(map(str, study.seeds))}; "
        "mean ± standard deviation over the seeds (like Table I of the paper).",
        "",
    ]
    if study.set:
        lines += ["Set for every variant: " + ", ".join(f"`{k} = {_label(v)}`" for k, v in study.set.items()), ""]
    grid_keys = list(study.grid)
    head = ["variant", *grid_keys, "alpha", "K", "s_min", "regions", "runtime (s)", "coverage", "runs"]
    lines.append("| " + " | ".join(head) + " |")
    lines.append("|" + "|".join(["---"] * len(head)) + "|")
    for r in rows:
        cells = [r["variant"], *(str(r[k]) for k in grid_keys), f"{r['alpha']:g}",
                 str(r["K"]), str(r["s_min"]), _pm(r["regions_mean"], r["regions_std"], 1),
                 _pm(r["runtime_s_mean"], r["runtime_s_std"], 1),
                 _pm(r["coverage_mean"], r["coverage_std"], 3), f"{r['runs']}/{len(study.seeds)}"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _series(study: Study, summaries: dict[str, dict]) -> list[dict]:
    out = []
    for v in study.variants:
        for seed in study.seeds:
            s = summaries.get(run_name(v.name, seed))
            if s is None:
                continue
            recs = s.get("iteration_records", [])
            out.append({
                "variant": v.name,
                "seed": seed,
                "run_id": run_name(v.name, seed),
                "iteration": [0] + [int(r["iteration"]) + 1 for r in recs],
                "wall_time_s": [0.0] + [float(r["elapsed_s"]) for r in recs],
                "coverage": [0.0] + [float(r["coverage"]) for r in recs],
                "regions": [0] + [int(r["num_regions"]) for r in recs],
            })
    return out


# -- the whole study ---------------------------------------------------------------------
@dataclass
class StudyResult:
    rows: list[dict]
    ran: list[str]
    skipped: list[str]
    failed: dict[str, str]
    out: Path
    recording: Path | None


def run_study(
    study: Study,
    out: Path | str,
    *,
    executor: str = "local",
    workers: int | None = None,
    stream: TextIO | None = None,
) -> StudyResult:
    """Run (or resume) a study into ``out`` and write its table and combined recording."""
    from .results import atomic_write_text

    stream = stream if stream is not None else sys.stderr
    out = Path(out)
    runs_dir = out / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    tasks = plan_runs(study)
    summaries: dict[str, dict] = {}
    todo = []
    for t in tasks:
        s = finished_summary(study, t, runs_dir / t.run_id)
        if s is None:
            todo.append(t)
        else:
            summaries[t.run_id] = s
    skipped = [t.run_id for t in tasks if t.run_id in summaries]
    if workers is None:
        workers = os.cpu_count() or 1
    workers = max(1, min(workers, len(todo) or 1))

    def say(text: str) -> None:
        print(f"vcc ablate: {text}", file=stream, flush=True)

    say(f"study {study.name}: {len(study.variants)} variants x {len(study.seeds)} seeds = "
        f"{len(tasks)} runs; {len(skipped)} finished earlier, {len(todo)} to run "
        f"({executor} executor, {workers} workers)")
    if not study.traced:
        say("the rerun tracer is not installed (pip install rerun-sdk): no .rrd traces")
    for name in skipped:
        say(f"skip {name}: finished earlier")

    failed: dict[str, str] = {}
    ran: list[str] = []
    count = [0]

    def done(task: RunTask, result: dict) -> None:
        count[0] += 1
        tag = f"[{count[0]}/{len(todo)}] {task.run_id}"
        summary = result.get("summary")
        if summary is None or summary.get("terminated_by") not in FINISHED:
            why = result.get("error") or f"stopped by {summary.get('terminated_by')}"
            if summary is not None and summary.get("error"):
                why = summary["error"]
            failed[task.run_id] = why
            say(f"{tag}: FAILED: {why}")
            return
        summaries[task.run_id] = summary
        ran.append(task.run_id)
        say(f"{tag}: {summary['num_regions']} regions, coverage {summary['coverage']:.3f}, "
            f"{summary['iterations']} iterations, {summary['wall_time_s']:.1f} s "
            f"(stopped by {summary['terminated_by']})")

    if todo:
        if executor == "ray":
            _run_ray(todo, runs_dir, workers, done)
        elif executor == "local":
            _run_local(todo, runs_dir, workers, done)
        else:
            raise InputError(f"unknown executor {executor!r} (allowed: local, ray)")

    rows = summarize(study, summaries)
    atomic_write_text(out / "results.csv", _csv_text(rows))
    table = _markdown(study, rows)
    atomic_write_text(out / "results.md", table)
    recording = _write_recording(study, out / "ablation.rrd", summaries, table, say)
    say(f"results in {out / 'results.md'} and {out / 'results.csv'}"
        + (f"; combined trace {recording}" if recording else ""))
    if failed:
        say(f"{len(failed)} of {len(tasks)} runs failed: {', '.join(sorted(failed))}; "
            "run the study again to retry them")
    return StudyResult(rows, ran, skipped, failed, out, recording)


def _write_recording(study: Study, path: Path, summaries, table: str, say) -> Path | None:
    try:
        writer = importlib.import_module("vcc_rerun.ablation")
    except ImportError as exc:
        say(f"no combined ablation.rrd: the vcc_rerun plugin package or rerun-sdk is missing ({exc})")
        return None
    writer.write_ablation_recording(path, study.name, _series(study, summaries), table)
    return path


def main(args) -> int:
    """``vcc ablate STUDY --out DIR [--executor local|ray] [--workers N]``."""
    if args.workers is not None and args.workers < 1:
        raise ConfigError("must be at least 1", key="--workers", value=args.workers, allowed=">= 1")
    study = load_study(args.study)
    try:
        result = run_study(study, args.out, executor=args.executor, workers=args.workers)
    except KeyboardInterrupt:
        print("vcc ablate: interrupted; run the study again to resume it", file=sys.stderr)
        return 1
    except InputError:
        raise
    except VccError as exc:
        print(f"vcc ablate: failed: {exc}", file=sys.stderr)
        return 1
    return 1 if result.failed else 0
