"""Timings of the clique-cover and ellipsoid stages.

    python benchmarks/bench_stages.py [--repeats N] [--seed S] [--regions REGIONS.yaml]

1. ``greedy`` clique cover (s_min = 10), plain (restarts = 0) and with the default 64
   restarts, on random geometric graphs of K = 500, 1000, 1500 points in [0, 1]^3 (edge
   when closer than r = 0.3 or 0.5: about 8 % and 27 % density, cliques of tens to a
   hundred-odd points).
1b. Clique quality on real visibility graphs: 500 free points of the Village scene
   (``scenes/village.toml``, exact polytope checker), outside the regions of
   ``--regions`` when given (e.g. a finished run's ``regions.yaml``, to mimic a late
   iteration); the first clique of the plain and multi-start greedy against networkx's
   exact maximum clique. Skipped when the scene or the polytope plugin is missing.
2. ``mvee`` per clique, Khachiyan (default tolerance) against CVXPY + Clarabel, on the
   cliques of the K = 500 covers (3-D) and on random 7-D cliques, with the largest
   relative volume difference between the two.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from vcc_cliques import dense_adjacency, greedy_clique_cover, multistart_max_clique
from vcc_ellipsoids import mvee


def geometric_graph(k: int, radius: float, dim: int, seed: int):
    pts = np.random.default_rng(seed).random((k, dim))
    d2 = ((pts[:, None, :] - pts[None, :, :]) ** 2).sum(-1)
    adj = d2 < radius**2
    np.fill_diagonal(adj, False)
    return pts, adj


def best_of(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def bench_greedy(repeats: int, seed: int):
    print("greedy clique cover, s_min = 10, random geometric graphs in [0,1]^3")
    print(
        f"{'r':>5} {'K':>6} {'density':>8} {'restarts':>8} {'cliques':>8} {'largest':>8} "
        f"{'covered':>8} {'time':>9}"
    )
    covers = {}
    for radius in (0.3, 0.5):
        for k in (500, 1000, 1500):
            pts, adj = geometric_graph(k, radius, 3, seed)
            density = adj.sum() / (k * (k - 1))
            for restarts in (0, 64):
                cover = greedy_clique_cover(adj, 10, restarts)
                t = best_of(
                    lambda adj=adj, restarts=restarts: greedy_clique_cover(adj, 10, restarts), repeats
                )
                covered = sum(len(c) for c in cover)
                print(
                    f"{radius:>5} {k:>6} {density:>8.3f} {restarts:>8} {len(cover):>8} "
                    f"{max((len(c) for c in cover), default=0):>8} {covered:>8} "
                    f"{t * 1e3:>7.1f}ms"
                )
                if restarts == 64:
                    covers[(radius, k)] = (pts, cover)
    return covers


def bench_village_quality(seeds: int, regions_file: str | None) -> None:
    root = Path(__file__).resolve().parent.parent
    scene = root / "scenes" / "village.toml"
    try:
        import networkx as nx

        from vcc_polytope.plugin import PolytopeVisibility
        from vcc_polytope.scene import load_scene
    except ImportError as exc:
        print(f"(Village clique quality skipped: {exc})")
        return
    if not scene.exists():
        print(f"(Village clique quality skipped: no {scene})")
        return
    from vcc_sampling import draw_free_points

    checker = PolytopeVisibility().checker(load_scene(scene))
    regions = []
    if regions_file:
        from vcc_pipeline.results import load_regions_yaml

        regions = list(load_regions_yaml(Path(regions_file)).values())
    print(
        f"first clique on Village visibility graphs, K = 500, {len(regions)} regions "
        "excluded: greedy size / exact maximum clique size"
    )
    ratios = {0: [], 64: []}
    for s in range(seeds):
        pts, _ = draw_free_points(checker, np.random.default_rng(s), 500, 10**8, regions=regions)
        adj = dense_adjacency(checker.visibility_graph(pts))
        opt = len(nx.max_weight_clique(nx.from_numpy_array(adj.astype(np.int8)), weight=None)[0])
        sizes = {r: len(multistart_max_clique(adj, None, r)) for r in ratios}
        for r in ratios:
            ratios[r].append(sizes[r] / opt)
        cover = {r: greedy_clique_cover(adj, 10, r) for r in ratios}
        print(
            f"  seed {s}: density {adj.mean():.3f}, optimum {opt}, plain {sizes[0]}, "
            f"restarts=64 {sizes[64]}; cover (s_min 10) plain {len(cover[0])} cliques / "
            f"{sum(map(len, cover[0]))} vertices, restarts=64 {len(cover[64])} / "
            f"{sum(map(len, cover[64]))}"
        )
    for r, v in ratios.items():
        print(f"  restarts = {r:>2}: mean ratio {np.mean(v):.3f}, worst {np.min(v):.3f}")


def bench_mvee(label: str, cliques: list[np.ndarray]):
    tk, tc, rel = [], [], []
    for pts in cliques:
        t = time.perf_counter()
        _, ek, _ = mvee(pts, solver="khachiyan")
        tk.append(time.perf_counter() - t)
        t = time.perf_counter()
        _, ec, info = mvee(pts, solver="cvxpy")
        tc.append(time.perf_counter() - t)
        assert info["status"] == "optimal", info
        dv = 0.5 * (np.linalg.slogdet(ec)[1] - np.linalg.slogdet(ek)[1])
        rel.append(abs(np.expm1(dv)))
    sizes = [len(p) for p in cliques]
    print(
        f"{label:<34} {len(cliques):>4} cliques of {min(sizes)}-{max(sizes)} pts: "
        f"khachiyan median {statistics.median(tk) * 1e3:6.2f}ms "
        f"(max {max(tk) * 1e3:6.2f}ms), cvxpy median {statistics.median(tc) * 1e3:6.1f}ms; "
        f"max |vol_k / vol_cvxpy - 1| = {max(rel):.1e}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--village-seeds", type=int, default=5)
    ap.add_argument("--regions", default=None, help="regions.yaml to sample outside of")
    args = ap.parse_args()
    covers = bench_greedy(args.repeats, args.seed)
    print()
    bench_village_quality(args.village_seeds, args.regions)
    print()
    print("mvee per clique (first CVXPY call excluded: warm-up)")
    mvee(np.random.default_rng(0).random((10, 3)), solver="cvxpy")
    for radius in (0.3, 0.5):
        pts, cover = covers[(radius, 500)]
        bench_mvee(f"3-D cliques, K = 500, r = {radius}", [pts[c] for c in cover])
    rng = np.random.default_rng(args.seed)
    seven = [rng.normal(size=(m, 7)) * rng.uniform(0.2, 2, 7) for m in (10, 20, 40, 80, 160)]
    bench_mvee("7-D Gaussian cliques", seven)


if __name__ == "__main__":
    main()
