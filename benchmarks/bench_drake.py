"""Drake checker speed: point checks per second (free and colliding configurations) and
the visibility graph, coarse-to-fine against pydrake.planning.VisibilityGraph, on the
same points in one process (so machine load hits both alike; repeat to see the noise).

    python benchmarks/bench_drake.py scenes/flipper3.urdf --K 300
    python benchmarks/bench_drake.py scenes/ur3_shelf.urdf --K 150 --threads 2
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from vcc_drake.checker import DrakeChecker


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scene", type=Path)
    ap.add_argument("--K", type=int, default=300, help="free points in the visibility graph")
    ap.add_argument("--edge-step", type=float, default=0.05)
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--methods", nargs="+", default=["coarse-to-fine", "drake"])
    args = ap.parse_args(argv)

    c = DrakeChecker(args.scene, edge_step=args.edge_step, num_threads=args.threads)
    rng = np.random.default_rng(args.seed)
    pts = rng.uniform(c.lower, c.upper, size=(20000, c.dimension))
    t = time.perf_counter()
    free = c.check_points(pts)
    dt = time.perf_counter() - t
    fp, cp = pts[free][:5000], pts[~free][:5000]
    rates = []
    for sel in (fp, cp):
        t = time.perf_counter()
        c.check_points(sel)
        rates.append(len(sel) / max(time.perf_counter() - t, 1e-9))
    print(
        f"{args.scene.name}: {c.dimension} DOF, {c.num_threads} threads; free fraction "
        f"{free.mean():.2f}; points/s: uniform {len(pts) / dt:,.0f}, free {rates[0]:,.0f}, "
        f"colliding {rates[1]:,.0f}"
    )

    q = pts[free][: args.K]
    counted = {"n": 0}
    inner = c._points_free

    def counting(p):
        counted["n"] += p.shape[0]
        return inner(p)

    c._points_free = counting
    graphs = {}
    for method in args.methods:
        c.graph_method = method
        counted["n"] = 0
        t = time.perf_counter()
        g = c.visibility_graph(q)
        dt = time.perf_counter() - t
        graphs[method] = g.toarray()
        checks = f", {counted['n']:,} point checks" if method != "drake" else ""
        print(
            f"  graph K={len(q)} {method:>14}: {dt:7.2f} s, {g.nnz // 2:,} edges of "
            f"{len(q) * (len(q) - 1) // 2:,}{checks}"
        )
    if len(graphs) > 1:
        a, *rest = graphs.values()
        print("  same graph:", all((a == b).all() for b in rest))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
