"""Executors: where a study's runs go. Local processes, or a Ray cluster (Ray is
imported only when that executor is chosen)."""

from __future__ import annotations

import contextlib
import json
import multiprocessing
import shutil
import tempfile
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import replace
from pathlib import Path

from .. import inputs
from ..errors import InputError
from ..inputs import InputBundle, input_files, localize, materialise, restore
from ..workers import ClusterError, connect_ray, exit_with_parent
from .plan import RunTask

__all__ = ["EXECUTORS", "Done", "ClusterError", "execute_run", "warm_up", "run_local", "run_ray", "run_tasks"]

#: Called in the driver with each task and its outcome (``{"summary": ...}`` or
#: ``{"error": ...}``) as runs finish.
Done = Callable[[RunTask, dict], None]


def execute_run(task: RunTask, run_dir: str | Path) -> dict:
    """Run one task into ``run_dir``; returns ``{"summary": ...}`` or ``{"error": ...}``.
    Never raises (the error text crosses process boundaries)."""
    from ..config import apply_overrides, validate_pipeline
    from ..results import ResultsWriter
    from ..runner import Run

    run_dir = Path(run_dir)
    try:
        values: dict = {"pipeline.seed": task.seed}
        if task.tracer is not None and task.trace_file is not None:
            values[f"trace.{task.tracer}"] = str((run_dir / task.trace_file).resolve())
        data = apply_overrides(task.data, values, file=Path(task.base))
        config = validate_pipeline(data, file=Path(task.base))
        run_dir.mkdir(parents=True, exist_ok=True)
        for stale in ("summary.json", task.trace_file):
            if stale:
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
            out["files"] = {
                p.name: p.read_bytes()
                for p in run_dir.iterdir()
                if p.is_file() and not p.name.startswith(".")
            }
        return out


_WARM = False


def _execute_remote(task: RunTask, bundle: InputBundle) -> dict:
    """A study's task on a Ray worker: its input files materialised on this node, the
    pipeline's paths pointed at them, the run's files returned with the driver's paths."""
    global _WARM
    if not _WARM:
        warm_up()
        _WARM = True
    import ray

    root = materialise(ray, bundle)
    out = _execute_collect(replace(task, data=localize(task.data, bundle, root)))
    files = out.get("files", {})
    for name, blob in files.items():
        if name.endswith(".json"):
            files[name] = restore(blob.decode("utf-8"), root).encode("utf-8")
    if "summary.json" in files:
        out["summary"] = json.loads(files["summary.json"])
    if "error" in out:
        out["error"] = restore(out["error"], root)
    return out


def _resolved(task: RunTask, known: dict[str, list[Path]]) -> tuple[RunTask, list[Path]]:
    """The task with its variant's pipeline fully resolved (every path absolute, so a
    worker can point each at its copy), and the files the run reads (``known``: those
    of each pipeline seen, seeds aside)."""
    from ..config import apply_overrides, validate_pipeline

    base = Path(task.base)
    config = validate_pipeline(apply_overrides(task.data, {"pipeline.seed": task.seed}, file=base), file=base)
    data = {k: v for k, v in config.resolved().items() if k != "trace"}
    key = json.dumps({k: v for k, v in data.items() if k != "pipeline"}, sort_keys=True, default=str)
    if key not in known:
        known[key] = input_files(config)
    return replace(task, data=data), known[key]


def warm_up() -> None:
    """Worker start-up: load the plugins and build each tracer once, so the imports they
    need (a tracer's SDK, for one) are not timed as part of the worker's first run."""
    from ..registry import load_registry

    exit_with_parent()
    for rt in load_registry().tracers.values():
        with contextlib.suppress(Exception):  # a tracer that cannot be built with its defaults
            rt.spec.factory(rt.spec.params())


def run_local(tasks: list[RunTask], runs_dir: Path, workers: int, done: Done) -> None:
    """Run the tasks in ``workers`` local processes (spawned, so no fork of threads)."""
    context = multiprocessing.get_context("spawn")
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


def _unpack(runs_dir: Path, task: RunTask, files: dict[str, bytes]) -> None:
    """Write a run's files (sent back by its worker) into its folder, all or nothing: a
    driver killed here leaves the old folder or the new one, never a mix."""
    run_dir = runs_dir / task.run_id
    tmp = Path(tempfile.mkdtemp(dir=runs_dir, prefix=f".{task.run_id}."))
    try:
        for fname, blob in files.items():
            (tmp / fname).write_bytes(blob)
        if run_dir.exists():
            shutil.rmtree(run_dir)
        tmp.rename(run_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


#: retries of a task whose worker process died (Ray's system-failure retries)
RAY_TASK_RETRIES = 3


def run_ray(
    tasks: list[RunTask], runs_dir: Path, workers: int | None, done: Done, address: str | None = None
) -> None:
    """Run the tasks as Ray tasks on the cluster at ``address`` (else ``RAY_ADDRESS``,
    else a Ray started here). The files the runs read travel through Ray's object store
    (:mod:`vcc_pipeline.inputs`); each worker runs into a temporary folder of its own
    node and sends the run's files back as the task's result: no shared disk is assumed.
    A task whose worker dies is retried (``RAY_TASK_RETRIES``)."""
    ray = connect_ray(address, workers)
    known: dict[str, list[Path]] = {}
    resolved = [_resolved(t, known) for t in tasks]
    bundle = inputs.pack(ray, sorted({f for _, files in resolved for f in files}))
    remote = ray.remote(num_cpus=1, max_retries=RAY_TASK_RETRIES)(_execute_remote)
    refs = {remote.remote(r, bundle): t for t, (r, _) in zip(tasks, resolved)}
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
                    _unpack(runs_dir, task, files)
                done(task, out)
    except KeyboardInterrupt:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise


EXECUTORS = {"local": run_local, "ray": run_ray}


def run_tasks(
    executor: str, tasks: list[RunTask], runs_dir: Path, workers: int, done: Done, address: str | None = None
) -> None:
    """Run ``tasks`` with the named executor (``address``: the Ray cluster's); raises
    InputError for an unknown executor, ClusterError for an unreachable cluster."""
    if executor not in EXECUTORS:
        raise InputError(f"unknown executor {executor!r} (allowed: {', '.join(EXECUTORS)})")
    if executor == "ray":
        run_ray(tasks, runs_dir, workers, done, address)
    else:
        EXECUTORS[executor](tasks, runs_dir, workers, done)
