"""Resuming a study: a run that finished earlier with the same pipeline is not repeated."""

from __future__ import annotations

import json
from pathlib import Path

from .plan import RunTask, Study, comparable

__all__ = ["FINISHED", "finished_summary"]

#: ``terminated_by`` values of a finished run (not repeated on resume).
FINISHED = ("coverage", "iteration_limit", "time_limit")


def finished_summary(study: Study, task: RunTask, run_dir: Path) -> dict | None:
    """The run's summary when it finished earlier with the same pipeline (trace keys
    aside) and, for a traced study, left its trace file; else None."""
    try:
        summary = json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if summary.get("terminated_by") not in FINISHED:
        return None
    if comparable(summary.get("pipeline", {}), task.seed) != study.resolved.get((task.variant, task.seed)):
        return None
    if task.trace_file and not (run_dir / task.trace_file).is_file():
        return None
    return summary
