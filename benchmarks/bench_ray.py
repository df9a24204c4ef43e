"""The visibility graph's pairs on 1 against 2 Ray workers, and Ray's overhead per task.

    python benchmarks/bench_ray.py [--address HOST:PORT] [--samples 1500] [--repeat 3]

Village (pipelines/village.toml) with ``[pipeline] executor = "ray"``: K free samples,
their K (K - 1) / 2 pairs sharded over the workers (4 shards per worker) by
:func:`vcc_pipeline.workers.sharded_visibility_graph`, each worker rebuilding the checker
from the pipeline configuration once (not timed: a warm-up call first). The graph is
checked against the single-process one. Without ``--address`` a Ray with 2 CPUs is
started in this process. Overhead per task: sequential round trips of a call that does
nothing, through the same pool. Input files (:mod:`vcc_pipeline.inputs`): ``--inputs-mb``
MB of fresh random files packed into the object store, materialised by a Ray task
(fetched), then again under other paths with the same contents (nothing fetched).
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from vcc_pipeline import inputs
from vcc_pipeline.config import load_pipeline
from vcc_pipeline.context import RunContext
from vcc_pipeline.sampling import draw_free_points
from vcc_pipeline.scenes import load
from vcc_pipeline.workers import RayPool, connect_ray, executor_scope, sharded_visibility_graph

ROOT = Path(__file__).resolve().parents[1]


def _noop() -> None:
    return None


def _best(call, repeat: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = call()
        times.append(time.perf_counter() - t0)
    return min(times), out


def _materialise(bundle) -> float:
    import ray

    t0 = time.perf_counter()
    inputs.materialise(ray, bundle)
    return time.perf_counter() - t0


def _inputs(ray, megabytes: int) -> None:
    """Pack ``megabytes`` MB of fresh files (1 MB each); materialise them in a Ray task,
    then the same contents under other paths."""
    remote = ray.remote(num_cpus=1)(_materialise)
    times = []
    with tempfile.TemporaryDirectory() as tmp:
        for copy in ("a", "b"):
            folder = Path(tmp) / copy
            if copy == "a":
                folder.mkdir()
                for i in range(megabytes):
                    (folder / f"mesh{i}.obj").write_bytes(os.urandom(2**20))
            else:  # the same contents as a/, other paths
                shutil.copytree(Path(tmp) / "a", folder)
            t0 = time.perf_counter()
            bundle = inputs.pack(ray, sorted(folder.iterdir()))
            packed = time.perf_counter() - t0
            t0 = time.perf_counter()
            inside = ray.get(remote.remote(bundle))
            times.append((packed, time.perf_counter() - t0, inside))
    (p1, r1, m1), (p2, r2, m2) = times
    print(
        f"inputs, {megabytes} files of 1 MB: pack {p1:.3f} s; a task materialising them "
        f"{r1:.3f} s (materialise {m1:.3f} s, fetched); the same contents under other paths: "
        f"pack {p2:.3f} s, task {r2:.3f} s (materialise {m2:.3f} s, nothing fetched)"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--address", default=None, help="a Ray cluster (default: a Ray started here, 2 CPUs)")
    ap.add_argument("--samples", type=int, default=1500, help="K (default 1500)")
    ap.add_argument("--repeat", type=int, default=3, help="timed repeats, best kept (default 3)")
    ap.add_argument("--tasks", type=int, default=200, help="no-op round trips for the overhead (default 200)")
    ap.add_argument("--inputs-mb", type=int, default=20, help="MB of input files to send (default 20)")
    args = ap.parse_args()

    sets = ["pipeline.executor=ray"] + ([f"pipeline.address={args.address}"] if args.address else [])
    config = load_pipeline(ROOT / "pipelines" / "village.toml", sets)
    loaded = load(config)
    ctx = RunContext(config=config, checker=loaded.checker, scene=loaded.scene)
    points, _ = draw_free_points(loaded.checker, np.random.default_rng(0), args.samples, 10**7)
    pairs = args.samples * (args.samples - 1) // 2
    t_local, reference = _best(lambda: loaded.checker.visibility_graph(points), args.repeat)
    t_pairs, _ = _best(lambda: loaded.checker.check_segments(points[:-1], points[1:]), 1)

    t0 = time.perf_counter()
    ray = connect_ray(args.address, num_cpus=2)
    print(
        f"Ray {ray.__version__}: connected in {time.perf_counter() - t0:.1f} s; "
        f"cluster CPUs {ray.cluster_resources().get('CPU')}"
    )
    print(
        f"Village, K = {args.samples} ({pairs} pairs); single-process graph "
        f"(the checker's own, vectorised) {t_local:.3f} s"
    )
    rows = {}
    with executor_scope("ray", args.address):
        for workers in (1, 2):
            t0 = time.perf_counter()
            graph = sharded_visibility_graph(ctx, points, workers=workers)  # warm-up: start, rebuild
            warm = time.perf_counter() - t0
            assert (graph != reference).nnz == 0, "the sharded graph differs from the local one"
            best, _ = _best(lambda w=workers: sharded_visibility_graph(ctx, points, workers=w), args.repeat)
            rows[workers] = best
            print(
                f"{workers} Ray worker(s): {best:.3f} s per graph ({4 * workers} shards, "
                f"{best / (4 * workers):.3f} s per shard); first call {warm:.1f} s"
            )
    print(f"speed-up 1 -> 2 workers: {rows[1] / rows[2]:.2f}x")

    pool = RayPool(2, None, ())
    pool.submit(_noop).result()
    trips = []
    for _ in range(args.tasks):
        t0 = time.perf_counter()
        pool.submit(_noop).result()
        trips.append(time.perf_counter() - t0)
    pool.shutdown()
    print(
        f"overhead per task (no-op round trip): median {1e3 * statistics.median(trips):.2f} ms, "
        f"mean {1e3 * statistics.fmean(trips):.2f} ms over {args.tasks}"
    )
    print(f"(for scale: {args.samples - 1} segments checked in one call here in {t_pairs:.4f} s)")
    _inputs(ray, args.inputs_mb)


if __name__ == "__main__":
    main()
