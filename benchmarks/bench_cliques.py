"""Maximum clique on real visibility graphs: ``cpsat`` (time to proven optimum),
``greedy`` (size against the optimum) and Drake's ``MaxCliqueSolverViaGreedy``.

    python benchmarks/bench_cliques.py [--sizes 500 1000 1500] [--seeds 1]
                                       [--time-limit 60] [--workers 2]
                                       [--scenes village flipper3 iiwa7] [--cover 10]

Graphs: ``K`` free samples of a scene drawn by the ``uniform`` sampler's
``draw_free_points`` and the scene checker's ``visibility_graph``. Village
(``scenes/village.toml``, exact polytope checker) always; ``pipelines/flipper3.toml``
and ``pipelines/iiwa7.toml`` when they exist and their scene loads (the Drake checker),
otherwise they are listed as skipped.

``--cover S_MIN`` also runs a whole truncated cover (partition, cliques of at least
S_MIN) on every graph: at every step the 64-start greedy clique and CP-SAT's proven
maximum clique of the same remaining graph (the cover goes on with the maximum one),
and the greedy backend's own cover beside it. It shows how far from exact our greedy
is where it matters, in the cover VCC inflates.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from vcc_cliques import cpsat_max_clique, dense_adjacency, greedy_max_clique, multistart_max_clique

ROOT = Path(__file__).resolve().parent.parent


def village_checker():
    from vcc_polytope.plugin import PolytopeVisibility
    from vcc_polytope.scene import load_scene

    return PolytopeVisibility().checker(load_scene(ROOT / "scenes" / "village.toml"))


def pipeline_checker(name: str):
    file = ROOT / "pipelines" / f"{name}.toml"
    if not file.exists():
        return None, f"no {file.relative_to(ROOT)}"
    try:
        from vcc_pipeline.config import load_pipeline
        from vcc_pipeline.registry import load_registry
        from vcc_pipeline.scenes import load_checker

        return load_checker(load_pipeline(file, registry=load_registry())), ""
    except Exception as exc:  # noqa: BLE001 - report and go on
        return None, f"{type(exc).__name__}: {exc}"


def drake_greedy(adj):
    try:
        import scipy.sparse as sp
        from pydrake.planning import MaxCliqueSolverViaGreedy
    except ImportError:
        return None
    t = time.perf_counter()
    res = MaxCliqueSolverViaGreedy().SolveMaxClique(sp.csc_matrix(adj))
    return int(np.count_nonzero(res)), time.perf_counter() - t


def bench_graph(label, adj, args):
    t = time.perf_counter()
    plain = greedy_max_clique(adj)
    t_plain = time.perf_counter() - t
    t = time.perf_counter()
    multi = multistart_max_clique(adj, None, 64)
    t_multi = time.perf_counter() - t
    t = time.perf_counter()
    res = cpsat_max_clique(
        adj,
        hint=multi,
        time_limit_s=args.time_limit,
        num_workers=args.workers,
        deterministic=not args.portfolio,
    )
    t_cp = time.perf_counter() - t
    dk = drake_greedy(adj)
    opt = f"{res.clique.size}" + ("" if res.optimal else f" (bound {res.bound})")
    dk_text = "n/a" if dk is None else f"{dk[0]:>4} {dk[1]:6.2f}s"
    print(
        f"{label:<18} {adj.shape[0]:>5} {adj.mean():7.3f} {opt:>12} {t_cp:8.2f}s "
        f"{res.info['solves']:>6} | {plain.size:>4} {t_plain:6.3f}s | {multi.size:>4} "
        f"{t_multi:6.3f}s | {dk_text}",
        flush=True,
    )


def bench_cover(label, adj, s_min, args):
    from vcc_cliques import greedy_clique_cover, truncated_cover

    steps = []

    def find(state):
        hint = multistart_max_clique(state.work, state.candidates, 64, state.degrees)
        res = cpsat_max_clique(
            state.work, state.candidates, hint=hint, time_limit_s=args.time_limit, num_workers=args.workers
        )
        steps.append((hint.size, res.clique.size, res.optimal))
        return res.clique

    t = time.perf_counter()
    exact = truncated_cover(adj, find, s_min)
    t_exact = time.perf_counter() - t
    t = time.perf_counter()
    greedy = greedy_clique_cover(adj, s_min, 64)
    t_greedy = time.perf_counter() - t
    short = [(g, o) for g, o, _ in steps if g < o]
    print(
        f"{label:<18} cover s_min {s_min}: exact {len(exact)} cliques ({t_exact:.2f}s, "
        f"{sum(opt for *_, opt in steps)}/{len(steps)} steps proven), greedy {len(greedy)} "
        f"cliques ({t_greedy:.2f}s); steps where greedy < optimum: {len(short)} "
        f"{short[:8]}; sizes exact {[c.size for c in exact][:12]} greedy "
        f"{[c.size for c in greedy][:12]}",
        flush=True,
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[500, 1000, 1500])
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--portfolio", action="store_true", help="deterministic = false")
    ap.add_argument(
        "--scenes",
        nargs="+",
        default=["village", "flipper3", "iiwa7"],
        choices=["village", "flipper3", "iiwa7"],
    )
    ap.add_argument(
        "--cover", type=int, metavar="S_MIN", help="also compare whole truncated covers (cliques >= S_MIN)"
    )
    args = ap.parse_args()
    from vcc_sampling import draw_free_points

    scenes = []
    for name in args.scenes:
        checker, why = (village_checker(), "") if name == "village" else pipeline_checker(name)
        scenes.append((name, checker, why))
    print(
        f"{'scene/seed':<18} {'K':>5} {'density':>7} {'optimum':>12} {'cpsat':>9} "
        f"{'solves':>6} | plain greedy | greedy x64   | Drake greedy"
    )
    for name, checker, why in scenes:
        if checker is None:
            print(f"{name:<18} skipped: {why}")
            continue
        for k in args.sizes:
            for s in range(args.seeds):
                pts, _ = draw_free_points(checker, np.random.default_rng(1000 * k + s), k, 10**8)
                adj = dense_adjacency(checker.visibility_graph(pts))
                bench_graph(f"{name}/{s}", adj, args)
                if args.cover:
                    bench_cover(f"{name}/{s}", adj, args.cover, args)


if __name__ == "__main__":
    main()
