"""How much of C-free can k IRIS-NP regions cover? Candidates grown from many seeds.

    python benchmarks/best_k_regions.py [--pipeline pipelines/flipper3.toml] [--k 5]
        [--seeds 150] [--rounds 2] [--runs DIR ...] [--grow]

Candidate regions (Drake's IrisNp on the pipeline's scene, its default options): from
``--seeds`` uniform free configurations with a ball as the starting metric, one and five
IRIS iterations; the regions of earlier runs (``--runs``, each a run directory); then
``--rounds`` rounds of 60 more, seeded at free samples that the best k so far leave
uncovered (metric: the inverse covariance of the 40 uncovered samples nearest the seed,
one iteration; and a ball, three iterations). After each step a local search (300 random
starts, swapping one region at a time for the one that adds the most) gives the best k it
finds on 8,000 free samples (seed 12345). A lower bound of what k regions of this kind
can cover, not a proof of the best. Prints one JSON line per step.

``--grow`` then tries to enlarge the best k by local moves: each facet but the joint
limits in turn is dropped (the joint limits stay) and the relaxed region is cut free again by the region
repair (:func:`vcc_pipeline.repair.repair_polytope`, 2000 samples, up to 6 rounds, the
pipeline's checker); the move is kept when the repair's last check finds no collision
and the region then holds more of 20,000 training free samples (another stream) that
the other k - 1 leave uncovered. Two passes over the k regions; then the union on the
8,000 samples and each grown region's collisions on 5000 fresh samples inside it.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


def best_subset(M: np.ndarray, k: int, starts: int = 300, seed: int = 0) -> tuple[float, list[int]]:
    """Largest coverage (share of the columns of M) of k rows found by local search."""
    rng = np.random.default_rng(seed)
    best: tuple[float, list[int]] = (0.0, [])
    for _ in range(starts):
        S = [int(i) for i in rng.choice(M.shape[0], k, replace=False)]
        c, better = M[S].any(0).mean(), True
        while better:
            better = False
            for i in range(k):
                rest = M[[S[j] for j in range(k) if j != i]].any(0)
                gain = (M & ~rest).sum(1)
                r = int(gain.argmax())
                c2 = (rest.sum() + gain[r]) / M.shape[1]
                if c2 > c + 1e-12:
                    S[i], c, better = r, c2, True
        if c > best[0]:
            best = (float(c), sorted(S))
    return best


def _inside(A: np.ndarray, b: np.ndarray, X: np.ndarray) -> np.ndarray:
    from vcc_pipeline.polytope import contains

    return contains(A, b, X, tol=1e-9)


def grow_one(checker, A, b, others, T, rng):
    """One pass of facet moves on {A x <= b} (see the module docstring)."""
    from vcc_pipeline.polytope import chebyshev_center
    from vcc_pipeline.repair import repair_polytope

    n = A.shape[1]
    box_A, box_b = np.vstack([np.eye(n), -np.eye(n)]), np.r_[checker.upper, -checker.lower]
    center = chebyshev_center(A, b)[0]
    score = int((_inside(A, b, T) & ~others).sum())
    i = 0
    while i < A.shape[0]:
        if any(np.array_equal(A[i], a) and b[i] >= c for a, c in zip(box_A, box_b)):
            i += 1  # a joint limit (or a copy of one the relaxations added): dropping it is no move
            continue
        A2, b2 = np.vstack([np.delete(A, i, 0), box_A]), np.r_[np.delete(b, i), box_b]
        A3, b3, info = repair_polytope(
            checker.check_points, A2, b2, center, np.eye(n), rng, samples=2000, rounds=6
        )
        s3 = int((_inside(A3, b3, T) & ~others).sum())
        if info["final_collisions"] == 0 and s3 > score + len(T) // 1000:
            A, b, score = A3, b3, s3
        i += 1
    return A, b


def grow_best(checker, chosen, Q, t0) -> None:
    """Grow the chosen regions against each other; print the union and collisions."""
    from vcc_pipeline.polytope import uniform_samples

    n = checker.dimension
    rng = np.random.default_rng(99)
    T = rng.uniform(checker.lower, checker.upper, size=(60000, n))
    T = T[checker.check_points(T)][:20000]
    cur = list(chosen)
    for rnd in range(2):
        for j in range(len(cur)):
            others = np.zeros(len(T), dtype=bool)
            for o, (A, b) in enumerate(cur):
                if o != j:
                    others |= _inside(A, b, T)
            cur[j] = grow_one(checker, *cur[j], others, T, rng)
        union = np.any([_inside(A, b, Q) for A, b in cur], axis=0).mean()
        sizes = [round(float(_inside(A, b, Q).mean()), 3) for A, b in cur]
        out = dict(step=f"grown, pass {rnd + 1}", cover=round(float(union), 4), sizes=sizes)
        print(json.dumps(dict(out, s=round(time.perf_counter() - t0, 1))), flush=True)
    hits = []
    for A, b in cur:
        X = uniform_samples(A, b, 5000, np.random.default_rng(3))
        hits.append(int((~np.asarray(checker.check_points(X), dtype=bool)).sum()))
    print(json.dumps(dict(step="grown, collisions of 5000 inside each", collisions=hits)), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pipeline", default="pipelines/flipper3.toml")
    ap.add_argument("--k", type=int, default=5)
    ap.add_argument("--seeds", type=int, default=150)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--runs", nargs="*", default=[])
    ap.add_argument("--grow", action="store_true", help="then grow the best k (see above)")
    args = ap.parse_args()

    from vcc_drake.inflators import IrisNpParams, inflate_one
    from vcc_pipeline.api import load_regions
    from vcc_pipeline.config import load_pipeline
    from vcc_pipeline.scenes import load

    checker = load(load_pipeline(args.pipeline, [])).checker
    n = checker.dimension
    rng = np.random.default_rng(12345)
    Q = rng.uniform(checker.lower, checker.upper, size=(20000, n))
    Q = Q[checker.check_points(Q)][:8000]
    rows: list[np.ndarray] = []
    polytopes: list[tuple[np.ndarray, np.ndarray]] = []
    t0 = time.perf_counter()

    def candidate(center, metric, iterations, seed):
        try:
            A, b = inflate_one(
                checker, "iris-np", IrisNpParams(iteration_limit=iterations), center, metric, seed, 1
            )
        except RuntimeError:  # IrisNp: the seed is within the margin of a collision
            return
        rows.append(_inside(A, b, Q))
        polytopes.append((A, b))

    def report(step):
        M = np.array(rows)
        c, S = best_subset(M, args.k)
        print(
            json.dumps(
                dict(
                    step=step,
                    candidates=len(rows),
                    k=args.k,
                    best_cover=round(c, 4),
                    sizes=[round(float(M[s].mean()), 3) for s in S],
                    largest=round(float(M.mean(1).max()), 3),
                    s=round(time.perf_counter() - t0, 1),
                )
            ),
            flush=True,
        )
        return S

    for run in args.runs:
        for r in load_regions(str(Path(run) / "regions.yaml")).values():
            rows.append(_inside(r.A, r.b, Q))
            polytopes.append((r.A, r.b))
    seeds = rng.uniform(checker.lower, checker.upper, size=(4 * args.seeds, n))
    seeds = seeds[checker.check_points(seeds)][: args.seeds]
    for it in (1, 5):
        for i, c in enumerate(seeds):
            candidate(c, 100.0 * np.eye(n), it, 1000 + i)
    best = report("random seeds")
    for rnd in range(args.rounds):
        U = Q[~np.array(rows)[best].any(0)]
        for j, i in enumerate(np.random.default_rng(rnd).choice(len(U), min(60, len(U)), replace=False)):
            near = U[np.argsort(np.linalg.norm(U - U[i], axis=1))[:40]]
            candidate(U[i], np.linalg.inv(np.cov(near.T) + 1e-4 * np.eye(n)), 1, 5000 + 100 * rnd + j)
            candidate(U[i], 100.0 * np.eye(n), 3, 7000 + 100 * rnd + j)
        best = report(f"uncovered round {rnd + 1}")
    if args.grow:
        grow_best(checker, [polytopes[i] for i in best], Q, t0)


if __name__ == "__main__":
    main()
