"""``vcc ablate``: run every variant x seed of a study and compare them.

The package has three parts:

- :mod:`~vcc_pipeline.study.schema` and :mod:`~vcc_pipeline.study.plan`: the study
  file, its validation (every variant's pipeline and scene, before any run starts),
  the variants x seeds and their names;
- :mod:`~vcc_pipeline.study.executors`: local processes, or Ray (imported only when
  chosen), and :mod:`~vcc_pipeline.study.resume` (a run whose ``summary.json`` matches
  is not repeated);
- :mod:`~vcc_pipeline.study.report`: statistics over the seeds, ``results.csv`` and
  ``results.md``.

:func:`run_study` ties them together and then calls the ``vcc_study_end`` hook of every
plugin (the ``vcc_rerun`` plugin writes the combined ``ablation.rrd`` there). The core
imports no backend library and names no tracer.
"""

from __future__ import annotations

from .driver import StudyResult, StudyRun, main, run_study
from .executors import execute_run, warm_up
from .plan import RunTask, Study, Variant, load_study, plan_runs, run_name
from .report import summarize
from .resume import FINISHED, finished_summary
from .schema import STUDY_KEYS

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
