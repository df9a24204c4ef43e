"""The combined recording of an ablation study (``OUT/ablation.rrd``).

One recording (application id ``ablation:<study>``) holding, for every run of the study,
its coverage and its region count as time series, so the variants sit side by side:

- ``coverage/<variant>/seed<k>`` and ``regions/<variant>/seed<k>``, each logged on both
  timelines, ``wall_time`` (the run's elapsed time) and ``iteration`` (0 before the first
  iteration, then 1, 2, ...);
- ``coverage/<variant>/mean`` on ``wall_time`` and ``regions/<variant>/mean`` on
  ``iteration`` (the mean over the seeds, each seed's curve held at its last value);
- ``results``: the study's results table (markdown).

All series of one variant share its colour. Rerun's time-series views plot against the
timeline selected in the time panel, so the blueprint puts coverage and regions side by
side: select ``wall_time`` for coverage against time, ``iteration`` for regions against
iteration.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from .geometry import palette

__all__ = ["write_ablation_recording", "study_series", "write_study_recording"]


def _part(text: str) -> str:
    return rr.escape_entity_path_part(text)


def _step_mean(curves: list[tuple[np.ndarray, np.ndarray]], grid: np.ndarray) -> np.ndarray:
    """Mean of step functions (each held at its last value) sampled at ``grid``."""
    vals = []
    for x, y in curves:
        idx = np.searchsorted(x, grid, side="right") - 1
        vals.append(y[np.clip(idx, 0, len(y) - 1)])
    return np.mean(vals, axis=0)


def write_ablation_recording(path: Path | str, study: str, series: list[dict], table: str = "") -> None:
    """Write the combined recording. ``series``: one dict per run with ``variant``,
    ``seed``, ``run_id`` and equal-length lists ``iteration``, ``wall_time_s``,
    ``coverage``, ``regions``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    variants = list(dict.fromkeys(s["variant"] for s in series))
    colors = {v: c for v, c in zip(variants, palette(len(variants)))}
    rec = rr.RecordingStream(f"ablation:{study}", recording_id=f"ablation:{study}")
    bp = rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                rrb.TimeSeriesView(origin="coverage", name="coverage (select the wall_time timeline)"),
                rrb.TimeSeriesView(origin="regions", name="regions (select the iteration timeline)"),
            ),
            rrb.TextDocumentView(origin="results", name="results"),
            row_shares=[3, 1],
        ),
        collapse_panels=False,
    )
    rec.save(path, default_blueprint=bp)
    try:
        if table:
            rec.log("results", rr.TextDocument(table, media_type=rr.MediaType.MARKDOWN), static=True)
        for s in series:
            v = s["variant"]
            label = f"{v} seed{s['seed']}"
            for metric in ("coverage", "regions"):
                entity = f"{metric}/{_part(v)}/seed{s['seed']}"
                rec.log(entity, rr.SeriesLines(names=label, colors=colors[v], widths=1.0), static=True)
                rec.send_columns(
                    entity,
                    indexes=[
                        rr.TimeColumn("iteration", sequence=s["iteration"]),
                        rr.TimeColumn("wall_time", duration=s["wall_time_s"]),
                    ],
                    columns=rr.Scalars.columns(scalars=np.asarray(s[metric], dtype=float)),
                )
        for v in variants:
            runs = [s for s in series if s["variant"] == v]
            t = [np.asarray(s["wall_time_s"], dtype=float) for s in runs]
            grid = np.unique(np.concatenate(t))
            cov = _step_mean([(x, np.asarray(s["coverage"], dtype=float)) for x, s in zip(t, runs)], grid)
            it = [np.asarray(s["iteration"], dtype=np.int64) for s in runs]
            igrid = np.arange(0, max(int(x.max()) for x in it) + 1)
            reg = _step_mean([(x, np.asarray(s["regions"], dtype=float)) for x, s in zip(it, runs)], igrid)
            for metric, timeline, xs, ys in (
                ("coverage", "wall_time", grid, cov),
                ("regions", "iteration", igrid, reg),
            ):
                entity = f"{metric}/{_part(v)}/mean"
                rec.log(entity, rr.SeriesLines(names=f"{v} mean", colors=colors[v], widths=3.0), static=True)
                index = (
                    rr.TimeColumn(timeline, duration=xs)
                    if timeline == "wall_time"
                    else rr.TimeColumn(timeline, sequence=xs)
                )
                rec.send_columns(entity, indexes=[index], columns=rr.Scalars.columns(scalars=ys))
    finally:
        rec.flush()
        rec.disconnect()


def study_series(runs) -> list[dict]:
    """The series :func:`write_ablation_recording` takes, from a study's finished runs
    (``vcc_study_end``'s ``runs``: each with ``variant``, ``seed``, ``run_id`` and
    ``summary``, the run's ``summary.json``)."""
    out = []
    for run in runs:
        recs = run.summary.get("iteration_records", [])
        out.append(
            {
                "variant": run.variant,
                "seed": run.seed,
                "run_id": run.run_id,
                "iteration": [0] + [int(r["iteration"]) + 1 for r in recs],
                "wall_time_s": [0.0] + [float(r["elapsed_s"]) for r in recs],
                "coverage": [0.0] + [float(r["coverage"]) for r in recs],
                "regions": [0] + [int(r["num_regions"]) for r in recs],
            }
        )
    return out


def write_study_recording(path: Path, study, runs, table_file: Path) -> Path:
    """Write the combined recording of a study to ``path`` (its results table read from
    ``table_file`` when it exists) and return ``path``."""
    table = Path(table_file).read_text(encoding="utf-8") if Path(table_file).is_file() else ""
    write_ablation_recording(path, study.name, study_series(runs), table)
    return Path(path)
