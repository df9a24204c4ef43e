"""Point-check throughput and visibility-graph time per checker (drake, pybullet, fcl),
and oracle-zo vs Drake's IrisZo per region, measured in the same run.

    .venv/bin/python benchmarks/bench_checkers.py [--points 5000] [--graph 500]
        [--graph-iiwa 500] [--threads 2] [--regions 5]

Timings on a shared machine are noisy: compare the checkers within one run.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCENES = {"flipper3": ROOT / "scenes" / "flipper3.urdf", "iiwa7": ROOT / "scenes" / "iiwa7_shelves.urdf"}


def make(kind, file, threads):
    if kind == "drake":
        from vcc_drake.checker import DrakeChecker

        return DrakeChecker(file, num_threads=threads)
    if kind == "fcl":
        from vcc_fcl.checker import FclChecker

        return FclChecker(file, num_threads=threads)
    from vcc_pybullet.checker import PyBulletChecker

    return PyBulletChecker(file, num_threads=threads)


def bench_checkers(args):
    rows = []
    for scene, file in SCENES.items():
        k = args.graph if scene == "flipper3" else args.graph_iiwa
        for kind in ("drake", "pybullet", "fcl"):
            c = make(kind, file, args.threads)
            rng = np.random.default_rng(0)
            q = rng.uniform(c.lower, c.upper, size=(args.points, c.dimension))
            c.check_points(q[:100])
            t = time.perf_counter()
            c.check_points(q)
            pts = args.points / (time.perf_counter() - t)
            free = q[c.check_points(q)][:k]
            graph_s = None
            if k > 0:
                c.visibility_graph(free[:30])  # warm the worker pool, if any
                t = time.perf_counter()
                g = c.visibility_graph(free)
                graph_s = time.perf_counter() - t
            rows.append(
                {
                    "scene": scene,
                    "checker": kind,
                    "point_checks_per_s": round(pts),
                    "graph_k": int(free.shape[0]),
                    "graph_s": graph_s and round(graph_s, 2),
                    "edges": int(g.nnz // 2) if k > 0 else None,
                }
            )
            print(json.dumps(rows[-1]), flush=True)
            getattr(c, "close", lambda: None)()
    return rows


def bench_inflators(args):
    """oracle-zo vs Drake's IrisZo on the Drake flipper3 checker, same ellipsoids."""
    from vcc_drake.checker import DrakeChecker
    from vcc_drake.inflators import IrisZoParams, inflate_one
    from vcc_oracle.zo import OracleZoParams, grow_region

    c = DrakeChecker(SCENES["flipper3"], num_threads=args.threads)
    rng = np.random.default_rng(1)
    q = rng.uniform(c.lower, c.upper, size=(2000, 3))
    seeds = q[c.check_points(q)][: args.regions]
    E = np.eye(3) * 100.0
    t = time.perf_counter()
    for s in seeds:
        inflate_one(c, "iris-zo", IrisZoParams(), s, E, 0, c.num_threads)
    drake = (time.perf_counter() - t) / len(seeds)
    t = time.perf_counter()
    for i, s in enumerate(seeds):
        grow_region(
            c.check_points,
            c.lower,
            c.upper,
            s,
            E,
            None,
            OracleZoParams(containment=False),
            np.random.default_rng(i),
        )
    ours = (time.perf_counter() - t) / len(seeds)
    row = {
        "scene": "flipper3",
        "checker": "drake",
        "iris_zo_s_per_region": round(drake, 3),
        "oracle_zo_s_per_region": round(ours, 3),
    }
    print(json.dumps(row), flush=True)
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=5000)
    ap.add_argument("--graph", type=int, default=500, help="K for flipper3's visibility graph")
    ap.add_argument("--graph-iiwa", type=int, default=500, help="K for iiwa7's (slow: ~0.5 h at 500)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--regions", type=int, default=5)
    args = ap.parse_args()
    bench_checkers(args)
    bench_inflators(args)


if __name__ == "__main__":
    main()
