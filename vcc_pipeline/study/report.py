"""The study's report: per-variant statistics over the seeds, ``results.csv`` and
``results.md``."""

from __future__ import annotations

import csv
import io
import math
import statistics
from typing import Any

from .plan import Study, label, run_name

__all__ = ["summarize", "csv_text", "markdown"]

#: (column prefix, summary.json key) of the per-variant statistics
METRICS = (
    ("regions", "num_regions"),
    ("runtime_s", "wall_time_s"),
    ("coverage", "coverage"),
    ("coverage_lower_bound", "coverage_lower_bound"),
    ("iterations", "iterations"),
)


def _mean_std(values: list[float]) -> tuple[float, float]:
    if not values:
        return math.nan, math.nan
    return statistics.fmean(values), (statistics.stdev(values) if len(values) > 1 else 0.0)


def summarize(study: Study, summaries: dict[str, dict]) -> list[dict[str, Any]]:
    """One row per variant from the runs' summaries (keyed by run id): the grid values,
    alpha, K, s_min, the number of runs, and mean and standard deviation of each metric."""
    rows = []
    for v in study.variants:
        runs = [summaries[run_name(v.name, s)] for s in study.seeds if run_name(v.name, s) in summaries]
        pipe = runs[0]["pipeline"] if runs else study.resolved[(v.name, study.seeds[0])]
        row: dict[str, Any] = {"variant": v.name}
        for key, value in v.values.items():
            row[key] = label(value)
        row["alpha"] = pipe["pipeline"]["coverage_threshold"]
        row["K"] = pipe.get("sampler", {}).get("num_samples")
        row["s_min"] = pipe.get("clique_cover", {}).get("min_clique_size")
        row["runs"] = len(runs)
        row["seeds"] = " ".join(str(s) for s in study.seeds)
        for col, key in METRICS:
            vals = [float(r[key]) for r in runs if r.get(key) is not None]
            row[f"{col}_mean"], row[f"{col}_std"] = _mean_std(vals)
        rows.append(row)
    return rows


def csv_text(rows: list[dict]) -> str:
    """The rows as CSV (floats written exactly, NaN as an empty cell)."""
    buf = io.StringIO()
    if rows:
        writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        for r in rows:
            writer.writerow(
                {
                    k: (
                        repr(v)
                        if isinstance(v, float) and not math.isnan(v)
                        else ""
                        if isinstance(v, float)
                        else v
                    )
                    for k, v in r.items()
                }
            )
    return buf.getvalue()


def _pm(mean: float, std: float, digits: int) -> str:
    if math.isnan(mean):
        return "-"
    return f"{mean:.{digits}f} ± {std:.{digits}f}"


def markdown(study: Study, rows: list[dict]) -> str:
    """The rows as a markdown table, ``mean ± std`` over the seeds."""
    lines = [
        f"# Study {study.name}",
        "",
        f"Base pipeline `{study.base}`, seeds {', '.join(map(str, study.seeds))}; "
        "mean ± standard deviation over the seeds (like Table I of the paper).",
        "",
    ]
    if study.set:
        lines += [
            "Set for every variant: " + ", ".join(f"`{k} = {label(v)}`" for k, v in study.set.items()),
            "",
        ]
    grid_keys = list(study.grid)
    head = ["variant", *grid_keys, "alpha", "K", "s_min", "regions", "runtime (s)", "coverage", "runs"]
    lines.append("| " + " | ".join(head) + " |")
    lines.append("|" + "|".join(["---"] * len(head)) + "|")
    for r in rows:
        cells = [
            r["variant"],
            *(str(r[k]) for k in grid_keys),
            f"{r['alpha']:g}",
            str(r["K"]),
            str(r["s_min"]),
            _pm(r["regions_mean"], r["regions_std"], 1),
            _pm(r["runtime_s_mean"], r["runtime_s_std"], 1),
            _pm(r["coverage_mean"], r["coverage_std"], 3),
            f"{r['runs']}/{len(study.seeds)}",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
