"""Compatibility module: ``vcc ablate`` lives in :mod:`vcc_pipeline.study`."""

from __future__ import annotations

from .study import (
    FINISHED,
    STUDY_KEYS,
    RunTask,
    Study,
    StudyResult,
    StudyRun,
    Variant,
    execute_run,
    finished_summary,
    load_study,
    main,
    plan_runs,
    run_name,
    run_study,
    summarize,
    warm_up,
)

__all__ = [
    "Study",
    "Variant",
    "RunTask",
    "StudyRun",
    "StudyResult",
    "load_study",
    "plan_runs",
    "run_name",
    "run_study",
    "summarize",
    "finished_summary",
    "main",
    "execute_run",
    "warm_up",
    "STUDY_KEYS",
    "FINISHED",
]
