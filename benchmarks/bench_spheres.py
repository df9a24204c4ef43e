"""The ``spheres`` checker against Drake on the exact geometry, in the same run.

    python benchmarks/bench_spheres.py soundness [--scenes iiwa7 iiwa7-paper ur3 flipper3 test]
        [--configs 100000] [--segments 10000] [--segment-length 0.5]
    python benchmarks/bench_spheres.py speed [--configs 20000] [--repeats 5]
    python benchmarks/bench_spheres.py graph [--k-iiwa 1500] [--k-ur3 1000] [--edge-mode certified]
        [--refine 0.75]
    python benchmarks/bench_spheres.py fit [--scenes ...] [--urdf FILE ...] [--protrusion 0.004]

soundness: random configurations (uniform in the limits): spheres-free but Drake-colliding
must be 0; the free-space loss is the fraction of Drake-free configurations spheres calls
colliding. Random segments (from a spheres-free start, a random direction, the given
length in radians, clipped to the limits): every one spheres calls free is checked by
Drake at 0.005 rad steps. speed: point checks per second on iiwa7, spheres and Drake's
CheckConfigsCollisionFree on the same configurations, measured in turn --repeats times
(medians; the ratio's range over the repeats, and the CPU numba compiled for). graph:
the visibility graph of K spheres-free samples (time, edges, configurations checked).
fit: the first-use sphere model of every moving link (no cache), its time and sphere
count, for the scenes (not `test`, which is written by the suite) and any URDF given with
--urdf (a robot of one's own).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

# iiwa7-paper: the paper's own 7-DOF scene (scenes/iiwa7_paper.urdf, pipelines/iiwa7-paper.toml)
SCENES = {
    "iiwa7": "iiwa7_shelves",
    "iiwa7-paper": "iiwa7_paper",
    "ur3": "ur3_shelf",
    "flipper3": "flipper3",
    "test": "test",
}
DEFAULT_PROTRUSION = 0.004  # the checker's default
PROTRUSION = dict.fromkeys(SCENES, DEFAULT_PROTRUSION)


def build(
    name: str,
    protrusion: float | None,
    edge_mode: str = "certified",
    max_spheres: int = 1024,
    refine: float | None = None,
):
    from vcc_drake.checker import DrakeChecker
    from vcc_drake.scene import DrakeSceneOptions
    from vcc_spheres.checker import SphereChecker
    from vcc_urdf.urdf import UrdfSceneOptions, load_urdf_model

    if name == "test":
        from test_spheres_soundness import EXTRA_BOX, TEST_URDF

        file = Path(tempfile.mkdtemp()) / "arm.urdf"
        file.write_text(TEST_URDF)
        uopt, dopt = UrdfSceneOptions(boxes=EXTRA_BOX), DrakeSceneOptions(boxes=EXTRA_BOX)
    else:
        file = ROOT / "scenes" / f"{SCENES[name]}.urdf"
        uopt, dopt = UrdfSceneOptions(), DrakeSceneOptions()
    p = PROTRUSION[name] if protrusion is None else protrusion
    t = time.perf_counter()
    extra = {} if refine is None else {"refine": refine}
    spheres = SphereChecker(
        load_urdf_model(file, uopt), protrusion=p, edge_mode=edge_mode, max_spheres=max_spheres, **extra
    )
    built = time.perf_counter() - t
    spheres.check_points(spheres.lower[None])  # compile (or load the numba cache)
    return (
        spheres,
        DrakeChecker(file, dopt),
        {"protrusion": p, "spheres": spheres.num_spheres, "build_s": round(built, 2)},
    )


def soundness(name, args) -> dict:
    spheres, drake, info = build(name, args.protrusion)
    rng = np.random.default_rng(args.seed)
    q = rng.uniform(spheres.lower, spheres.upper, size=(args.configs, spheres.dimension))
    s_free, d_free = spheres.check_points(q), drake.check_points(q)
    out = dict(
        scene=name,
        **info,
        configs=args.configs,
        drake_free=float(d_free.mean()),
        spheres_free=float(s_free.mean()),
        unsound_points=int(np.count_nonzero(s_free & ~d_free)),
        free_space_loss=float(np.count_nonzero(d_free & ~s_free) / max(1, d_free.sum())),
    )
    starts = q[s_free][: args.segments]
    step = rng.normal(size=starts.shape)
    ends = np.clip(
        starts + args.segment_length * step / np.linalg.norm(step, axis=1, keepdims=True),
        spheres.lower,
        spheres.upper,
    )
    t = time.perf_counter()
    free = spheres.check_segments(starts, ends)
    out["segment_s"] = round(time.perf_counter() - t, 3)
    bad = 0
    for block in np.array_split(np.flatnonzero(free), max(1, int(free.sum()) // 500)):
        pts, owner = [], []
        for k in block:
            n = int(np.ceil(np.linalg.norm(ends[k] - starts[k]) / 0.005))
            pts.append(starts[k] + np.linspace(0, 1, n + 1)[:, None] * (ends[k] - starts[k]))
            owner.append(np.full(n + 1, k))
        if pts:
            ok = drake.check_points(np.vstack(pts))
            bad += np.unique(np.concatenate(owner)[~ok]).size
    out.update(
        segments=int(len(starts)),
        segments_free=int(free.sum()),
        unsound_segments=int(bad),
        undecided_segments=spheres.undecided_segments,
    )
    return out


def speed(args) -> dict:
    from vcc_pipeline.results import host_cpu

    spheres, drake, info = build("iiwa7", args.protrusion)
    q = np.random.default_rng(args.seed).uniform(
        spheres.lower, spheres.upper, size=(args.configs, spheres.dimension)
    )
    few = q[: max(1, args.configs // 10)]  # Drake is slow: a tenth, scaled
    ts, td = [], []
    # Interleaved, so both see the same load. Each timed call follows an untimed one of
    # its own: after a parallel call, OpenMP threads spin for a while, and the first
    # spheres call after Drake's took 25 ms instead of 18.5 ms (40,000 configurations).
    for _ in range(args.repeats):
        spheres.check_points(q)
        t = time.perf_counter()
        spheres.check_points(q)
        ts.append(time.perf_counter() - t)
        drake.check_points(few[:500])
        t = time.perf_counter()
        drake.check_points(few)
        td.append((time.perf_counter() - t) * args.configs / len(few))
    ratios = sorted(d / s for d, s in zip(td, ts))
    return dict(
        scene="iiwa7",
        **info,
        configs=args.configs,
        repeats=args.repeats,
        spheres_per_s=round(args.configs / float(np.median(ts))),
        drake_per_s=round(args.configs / float(np.median(td))),
        ratio=round(float(np.median(ratios)), 1),
        ratio_range=[round(ratios[0], 1), round(ratios[-1], 1)],
        cpu=host_cpu(),
        cpus=os.cpu_count(),
        load=round(os.getloadavg()[0], 1),
    )


def graph(name, k, args) -> dict:
    spheres, _, info = build(name, args.protrusion, args.edge_mode, refine=args.refine)
    rng = np.random.default_rng(args.seed)
    pts = np.empty((0, spheres.dimension))
    while len(pts) < k:
        q = rng.uniform(spheres.lower, spheres.upper, size=(4 * k, spheres.dimension))
        pts = np.vstack([pts, q[spheres.check_points(q)]])
    pts = pts[:k]
    spheres.visibility_graph(pts[:3])  # compile (or load the numba cache) outside the timing
    spheres.segment_configs = spheres.undecided_segments = 0
    t = time.perf_counter()
    g = spheres.visibility_graph(pts)
    dt = time.perf_counter() - t
    return dict(
        scene=name,
        **info,
        edge_mode=args.edge_mode,
        refine=spheres.refine,
        K=k,
        graph_s=round(dt, 2),
        edges=int(g.nnz // 2),
        pairs=k * (k - 1) // 2,
        configs_checked=spheres.segment_configs,
        us_per_config=round(1e6 * dt / max(1, spheres.segment_configs), 2),
        undecided=spheres.undecided_segments,
        load=round(os.getloadavg()[0], 1),
    )


def fit(file: Path, protrusion: float) -> dict:
    from vcc_spheres.model import build_link_spheres
    from vcc_urdf.urdf import load_urdf_model

    model = load_urdf_model(file)
    t = time.perf_counter()
    spheres = build_link_spheres(
        model, model.group != model.group[0], protrusion_target=protrusion, use_cache=False
    )
    return {
        "fit": str(file),
        "protrusion": protrusion,
        "spheres": len(spheres.radius),
        "fit_s": round(time.perf_counter() - t, 2),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("what", choices=["soundness", "speed", "graph", "fit"])
    ap.add_argument("--scenes", nargs="+", default=list(SCENES), choices=list(SCENES))
    ap.add_argument("--configs", type=int, default=100_000)
    ap.add_argument("--segments", type=int, default=10_000)
    ap.add_argument("--segment-length", type=float, default=0.5)
    ap.add_argument("--protrusion", type=float, default=None, help="default: per scene")
    ap.add_argument("--k-iiwa", type=int, default=1500)
    ap.add_argument("--k-ur3", type=int, default=1000)
    ap.add_argument("--edge-mode", default="certified", choices=["certified", "sampled"])
    ap.add_argument(
        "--refine", type=float, default=None, help="graph: visibility.refine (default: the checker's)"
    )
    ap.add_argument("--repeats", type=int, default=5, help="speed: interleaved repeats (median)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--urdf", nargs="+", type=Path, default=[], help="fit: URDF files besides the scenes")
    args = ap.parse_args()
    if args.what == "soundness":
        jobs = [lambda s=s: soundness(s, args) for s in args.scenes]
    elif args.what == "speed":
        jobs = [lambda: speed(args)]
    elif args.what == "fit":
        files = [ROOT / "scenes" / f"{SCENES[s]}.urdf" for s in args.scenes if s != "test"] + args.urdf
        p = DEFAULT_PROTRUSION if args.protrusion is None else args.protrusion
        jobs = [lambda f=f: fit(f, p) for f in files]
    else:
        jobs = [lambda: graph("iiwa7", args.k_iiwa, args), lambda: graph("ur3", args.k_ur3, args)]
        jobs = [j for j, k in zip(jobs, (args.k_iiwa, args.k_ur3)) if k > 0]
    for job in jobs:
        print(json.dumps(job()), flush=True)


if __name__ == "__main__":
    main()
