"""Rerun traces of vcc-pipeline runs and the combined recording of ablation studies.

The tracer is switched on from a pipeline's ``[trace]`` section (``rerun = "PATH.rrd"``)
or ``--set trace.rerun=PATH.rrd``; see ``docs/tracing.md``. This package imports the
Rerun SDK only when a recording is written, so listing plugins stays cheap.
"""

from .plugin import RerunParams

__all__ = ["RerunParams"]
