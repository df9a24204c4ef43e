"""Exact polytope visibility graphs (and IRIS regions) against their baselines.

    python benchmarks/bench_visibility.py [--points 500] [--boxes 300] [--repeat 3]

1. 500 free points among 300 random boxes in [0, 10]^3: the checker's fast visibility
   graph against the generic pairwise ``CollisionChecker.visibility_graph`` (which
   clips every pair against every obstacle); the two graphs must be equal.
2. The same on the Village scene (``scenes/village.toml``) with 500 free samples.
3. IRIS on the Village: milliseconds per region for random ellipsoids around free
   samples, for both obstacle orders (with the regions' mean volume).

Times are the best of ``--repeat`` runs (the generic baseline runs once).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from vcc_pipeline.checker import CollisionChecker
from vcc_polytope.checker import PolytopeChecker
from vcc_polytope.iris import inflate_region
from vcc_polytope.scene import load_scene, scene_from_dict

ROOT = Path(__file__).resolve().parents[1]


def random_boxes(rng, count: int, n: int = 3, size: float = 10.0):
    obstacles = []
    for _ in range(count):
        c = rng.uniform(0, size, n)
        h = rng.uniform(0.15, 0.6, n)
        obstacles.append({"lower": (c - h).tolist(), "upper": (c + h).tolist()})
    return scene_from_dict(
        {"domain": {"lower": [0.0] * n, "upper": [size] * n}, "obstacles": obstacles},
        file="<random boxes>",
    )


def free_samples(checker: PolytopeChecker, rng, count: int) -> np.ndarray:
    out = np.zeros((0, checker.dimension))
    while out.shape[0] < count:
        q = rng.uniform(checker.lower, checker.upper, (4 * count, checker.dimension))
        out = np.vstack([out, q[checker.check_points(q)]])
    return out[:count]


def best_of(fn, repeat: int):
    best, result = float("inf"), None
    for _ in range(repeat):
        t = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - t)
    return best, result


def compare(label: str, checker: PolytopeChecker, pts: np.ndarray, repeat: int) -> None:
    t_fast, g_fast = best_of(lambda: checker.visibility_graph(pts), repeat)
    t_gen, g_gen = best_of(lambda: CollisionChecker.visibility_graph(checker, pts), 1)
    same = (g_fast != g_gen).nnz == 0
    k = pts.shape[0]
    print(
        f"{label}: {k} points, {checker.num_obstacles} obstacles, "
        f"{g_fast.nnz // 2} of {k * (k - 1) // 2} pairs visible\n"
        f"  fast visibility graph     {t_fast:8.3f} s\n"
        f"  generic pairwise graph    {t_gen:8.3f} s   ({t_gen / t_fast:.1f}x slower)\n"
        f"  graphs equal: {same}"
    )
    if not same:
        raise SystemExit("the fast and the generic visibility graphs differ")


def bench_iris(checker: PolytopeChecker, rng, count: int) -> None:
    """Random ellipsoids (semi-axes 0.3 to 3) around free samples; both orders."""
    centers = free_samples(checker, rng, count)
    mats = []
    for _ in range(count):
        Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        radii = rng.uniform(0.3, 3.0, 3)
        mats.append((Q / radii**2) @ Q.T)
    probe = rng.uniform(checker.lower, checker.upper, (100_000, 3))
    for order in ("distance", "vertex"):
        inflate_region(checker.padded_scene, centers[0], mats[0], order)  # warm up
        t = time.perf_counter()
        regions = [inflate_region(checker.padded_scene, c, E, order) for c, E in zip(centers, mats)]
        dt = (time.perf_counter() - t) / count
        faces = np.mean([A.shape[0] - 6 for A, _ in regions])
        volume = np.mean([np.all(probe @ A.T <= b, axis=1).mean() for A, b in regions])
        print(
            f"  IRIS (order {order!r}): {dt * 1e3:.2f} ms per region ({count} regions, "
            f"{faces:.1f} obstacle hyperplanes, mean volume {volume:.2e} of the domain)"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--points", type=int, default=500)
    ap.add_argument("--boxes", type=int, default=300)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--village", type=Path, default=ROOT / "scenes" / "village.toml")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)

    checker = PolytopeChecker(random_boxes(rng, args.boxes))
    compare("random boxes in [0, 10]^3", checker, free_samples(checker, rng, args.points), args.repeat)

    village = PolytopeChecker(load_scene(args.village))
    compare("Village", village, free_samples(village, rng, args.points), args.repeat)
    bench_iris(village, rng, 100)


if __name__ == "__main__":
    main()
