"""Running a whole study: plan, resume, execute, report, then the ``vcc_study_end`` hook."""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from ..errors import ConfigError, InputError, VccError
from .executors import run_tasks
from .plan import RunTask, Study, plan_runs
from .report import csv_text, markdown, summarize
from .resume import FINISHED, finished_summary

__all__ = ["StudyRun", "StudyResult", "run_study", "main"]


@dataclass(frozen=True)
class StudyRun:
    """A finished run of a study, as the ``vcc_study_end`` hook receives it."""

    variant: str
    seed: int
    run_id: str
    #: the run's folder (``OUT/runs/<run_id>``)
    run_dir: Path
    #: its ``summary.json``
    summary: dict[str, Any]
    #: its trace file, or None when the study is not traced
    trace: Path | None


@dataclass
class StudyResult:
    """What :func:`run_study` did: the table rows and which runs ran, were skipped or failed."""

    rows: list[dict]
    ran: list[str]
    skipped: list[str]
    failed: dict[str, str]
    out: Path
    #: the first file a ``vcc_study_end`` hook wrote (the combined recording), or None
    recording: Path | None
    #: every file the ``vcc_study_end`` hooks wrote
    outputs: tuple[Path, ...] = ()


Say = Callable[[str], None]


def _reporter(say: Say, todo: int, summaries: dict, ran: list, failed: dict):
    """The callback that records and prints each finished run."""
    count = [0]

    def done(task: RunTask, result: dict) -> None:
        count[0] += 1
        tag = f"[{count[0]}/{todo}] {task.run_id}"
        summary = result.get("summary")
        if summary is None or summary.get("terminated_by") not in FINISHED:
            stopped = summary.get("terminated_by") if summary is not None else "no summary"
            why = result.get("error") or f"stopped by {stopped}"
            if summary is not None and summary.get("error"):
                why = summary["error"]
            failed[task.run_id] = why
            say(f"{tag}: FAILED: {why}")
            return
        summaries[task.run_id] = summary
        ran.append(task.run_id)
        say(
            f"{tag}: {summary['num_regions']} regions, coverage {summary['coverage']:.3f}, "
            f"{summary['iterations']} iterations, {summary['wall_time_s']:.1f} s "
            f"(stopped by {summary['terminated_by']})"
        )

    return done


def _finished_runs(study: Study, tasks: list[RunTask], runs_dir: Path, summaries: dict) -> list[StudyRun]:
    return [
        StudyRun(
            t.variant,
            t.seed,
            t.run_id,
            runs_dir / t.run_id,
            summaries[t.run_id],
            runs_dir / t.run_id / t.trace_file if t.trace_file else None,
        )
        for t in tasks
        if t.run_id in summaries
    ]


def study_end(study: Study, runs: list[StudyRun], out: Path, say: Say) -> list[Path]:
    """Call every plugin's ``vcc_study_end``, each on its own: a plugin that raises is
    reported and the others still run. Returns the files they wrote."""
    manager = getattr(study.registry, "manager", None)
    if manager is None:
        return []
    written = []
    for impl in reversed(manager.hook.vcc_study_end.get_hookimpls()):
        try:
            path = impl.function(study=study, runs=runs, out_dir=out)
        except Exception as exc:  # a plugin's failure must not lose the study's results
            say(f"plugin {impl.plugin_name}: vcc_study_end failed: {type(exc).__name__}: {exc}")
            continue
        if path is not None:
            written.append(Path(path))
    return written


def _plan(study: Study, runs_dir: Path) -> tuple[list[RunTask], list[RunTask], dict[str, dict]]:
    """(all tasks, those to run, the summaries of those that finished earlier)."""
    tasks = plan_runs(study)
    summaries: dict[str, dict] = {}
    todo = []
    for t in tasks:
        s = finished_summary(study, t, runs_dir / t.run_id)
        if s is None:
            todo.append(t)
        else:
            summaries[t.run_id] = s
    return tasks, todo, summaries


def run_study(
    study: Study,
    out: Path | str,
    *,
    executor: str = "local",
    workers: int | None = None,
    stream: TextIO | None = None,
    address: str | None = None,
) -> StudyResult:
    """Run (or resume) a study into ``out``, write its table, then call the
    ``vcc_study_end`` hook (the combined recording, for one). ``address``: the Ray
    cluster of the ray executor (default ``RAY_ADDRESS``, else a Ray started here)."""
    from ..results import atomic_write_text

    stream = stream if stream is not None else sys.stderr
    out = Path(out)
    runs_dir = out / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    tasks, todo, summaries = _plan(study, runs_dir)
    skipped = [t.run_id for t in tasks if t.run_id in summaries]
    workers = max(1, min(workers if workers is not None else os.cpu_count() or 1, len(todo) or 1))

    def say(text: str) -> None:
        print(f"vcc ablate: {text}", file=stream, flush=True)

    say(
        f"study {study.name}: {len(study.variants)} variants x {len(study.seeds)} seeds = "
        f"{len(tasks)} runs; {len(skipped)} finished earlier, {len(todo)} to run "
        f"({executor} executor, {workers} workers)"
    )
    if not study.traced:
        say("no tracer is installed or chosen (the study's tracer = ...): no traces")
    for name in skipped:
        say(f"skip {name}: finished earlier")

    failed: dict[str, str] = {}
    ran: list[str] = []
    if todo:
        run_tasks(
            executor,
            todo,
            runs_dir,
            workers,
            _reporter(say, len(todo), summaries, ran, failed),
            address=address,
        )

    rows = summarize(study, summaries)
    atomic_write_text(out / "results.csv", csv_text(rows))
    atomic_write_text(out / "results.md", markdown(study, rows))
    outputs = study_end(study, _finished_runs(study, tasks, runs_dir, summaries), out, say)
    say(
        f"results in {out / 'results.md'} and {out / 'results.csv'}"
        + "".join(f"; combined trace {p}" for p in outputs)
    )
    if failed:
        say(
            f"{len(failed)} of {len(tasks)} runs failed: {', '.join(sorted(failed))}; "
            "run the study again to retry them"
        )
    return StudyResult(rows, ran, skipped, failed, out, outputs[0] if outputs else None, tuple(outputs))


def main(args) -> int:
    """``vcc ablate STUDY --out DIR [--executor local|ray [--address HOST:PORT]] [--workers N]``."""
    from .plan import load_study

    if args.workers is not None and args.workers < 1:
        raise ConfigError("must be at least 1", key="--workers", value=args.workers, allowed=">= 1")
    address = getattr(args, "address", None)
    if address is not None and args.executor != "ray":
        raise ConfigError(
            "is the Ray cluster's address: it needs --executor ray",
            key="--address",
            value=address,
            allowed="--executor ray --address HOST:PORT",
        )
    study = load_study(args.study)
    try:
        result = run_study(study, args.out, executor=args.executor, workers=args.workers, address=address)
    except KeyboardInterrupt:
        print("vcc ablate: interrupted; run the study again to resume it", file=sys.stderr)
        return 1
    except InputError:
        raise
    except VccError as exc:
        print(f"vcc ablate: failed: {exc}", file=sys.stderr)
        return 1
    return 1 if result.failed else 0
