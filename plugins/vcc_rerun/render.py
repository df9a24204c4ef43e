"""Render a recording's data to a PNG with matplotlib (no Rerun viewer needed).

    python -m vcc_rerun.render TRACE.rrd OUT.png [--iteration K]

Reads the .rrd back and draws, as the default blueprint lays it out: the C-space view at
iteration K (default: the last) -- obstacles, the regions found so far, that iteration's
visibility edges, samples and cliques (first two drawn coordinates) -- beside the
coverage and region-count time series and the text log. This is a picture of the
trace's data drawn by matplotlib, not a screenshot of the Rerun viewer (which needs a
display). matplotlib is not a dependency of vcc-pipeline: install it to use this.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from .reading import read_recording


def _rgba(packed: int) -> tuple[float, float, float, float]:
    v = int(packed) & 0xFFFFFFFF
    return ((v >> 24) & 255) / 255, ((v >> 16) & 255) / 255, ((v >> 8) & 255) / 255, (v & 255) / 255


def _latest(rows: list[dict], key: str, iteration: int):
    best = None
    for r in rows:
        if r.get(key) is not None and r.get("iteration", 0) <= iteration:
            best = r
    return best


def render(path: Path, out: Path, iteration: int | None = None) -> Path:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from matplotlib.collections import LineCollection
        from matplotlib.patches import Polygon
    except ImportError as exc:
        raise SystemExit(f"vcc_rerun.render needs matplotlib ({exc}): pip install matplotlib") from None

    rec = read_recording(path)
    steps, coverage = rec.scalars("metrics/coverage")
    last = steps[-1] if steps else 0
    k = last if iteration is None else iteration

    fig = plt.figure(figsize=(13, 6.5), dpi=110)
    grid = fig.add_gridspec(3, 2, width_ratios=[3, 2], height_ratios=[1, 1, 0.8])
    ax = fig.add_subplot(grid[:, 0])
    ax.set_title(f"cspace at iteration {k} — {rec.application_id} / {rec.recording_id}")
    box = rec.rows.get("cspace/domain", [{}])[0]
    if "Boxes3D:centers" in box:
        c, h = np.asarray(box["Boxes3D:centers"][0]), np.asarray(box["Boxes3D:half_sizes"][0])
        ax.set_xlim(c[0] - h[0], c[0] + h[0])
        ax.set_ylim(c[1] - h[1], c[1] + h[1])
    for r in rec.rows.get("cspace/obstacles", []):
        for strip in r.get("LineStrips3D:strips") or []:
            ax.add_patch(Polygon(np.asarray(strip)[:, :2], closed=True, color=(0.43, 0.35, 0.31), zorder=1))
    for entity in rec.entities:
        if not entity.startswith("cspace/regions/"):
            continue
        for r in rec.rows[entity]:
            if r.get("iteration", 0) <= k and r.get("LineStrips3D:strips"):
                color = _rgba(r["LineStrips3D:colors"][0])
                ring = np.asarray(r["LineStrips3D:strips"][0])[:, :2]
                ax.add_patch(
                    Polygon(
                        ring, closed=True, facecolor=(*color[:3], 0.35), edgecolor=color[:3], lw=1.0, zorder=2
                    )
                )
    edges = _latest(rec.rows.get("cspace/edges", []), "LineStrips3D:strips", k)
    if edges is not None and edges.get("iteration") == k:
        segs = [np.asarray(s)[:, :2] for s in edges["LineStrips3D:strips"]]
        ax.add_collection(LineCollection(segs, colors=[(0.35, 0.55, 0.86, 0.25)], lw=0.4, zorder=3))
    samples = _latest(rec.rows.get("cspace/samples", []), "Points3D:positions", k)
    if samples is not None and samples.get("iteration") == k:
        p = np.asarray(samples["Points3D:positions"])
        ax.scatter(p[:, 0], p[:, 1], s=4, color="0.45", zorder=4)
    cliques = _latest(rec.rows.get("cspace/cliques", []), "Points3D:positions", k)
    if cliques is not None and cliques.get("iteration") == k:
        p = np.asarray(cliques["Points3D:positions"])
        ax.scatter(p[:, 0], p[:, 1], s=12, c=[_rgba(c) for c in cliques["Points3D:colors"]], zorder=5)
    ax.set_aspect("equal")

    _metrics_panels(fig, grid, rec)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out


def _metrics_panels(fig, grid, rec) -> None:
    """The coverage and region-count time series and the last log lines (right column)."""
    cov_ax = fig.add_subplot(grid[0, 1])
    cov_ax.set_title("metrics/coverage (iteration timeline)")
    for entity, label in (
        ("metrics/coverage", "coverage"),
        ("metrics/coverage_lower_bound", "lower bound"),
        ("metrics/coverage_threshold", "alpha"),
    ):
        x, y = rec.scalars(entity)
        cov_ax.plot(x, y, marker="o", ms=3, label=label)
    cov_ax.legend(loc="lower right", fontsize=8)
    reg_ax = fig.add_subplot(grid[1, 1])
    reg_ax.set_title("metrics/regions")
    x, y = rec.scalars("metrics/regions")
    reg_ax.plot(x, y, marker="o", ms=3, color="tab:green")
    reg_ax.set_xlabel("iteration")
    from matplotlib.ticker import MaxNLocator

    for a in (cov_ax, reg_ax):
        a.xaxis.set_major_locator(MaxNLocator(integer=True))
    log_ax = fig.add_subplot(grid[2, 1])
    log_ax.axis("off")
    lines = [f"{r['TextLog:level'][0]}: {r['TextLog:text'][0]}" for r in rec.rows.get("log", [])]
    wrapped = "\n".join((t[:75] + "…") if len(t) > 76 else t for t in lines[-6:])
    log_ax.text(0, 1, "log\n" + wrapped, va="top", family="monospace", fontsize=7)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("trace", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--iteration", type=int)
    args = ap.parse_args(argv)
    print(render(args.trace, args.out, args.iteration))
    return 0


if __name__ == "__main__":
    sys.exit(main())
