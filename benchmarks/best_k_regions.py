"""How much of C-free can k IRIS-NP regions cover? Candidates grown from many seeds.

    python benchmarks/best_k_regions.py [--pipeline pipelines/flipper3.toml] [--k 5]
        [--seeds 150] [--rounds 2] [--runs DIR ...]

Candidate regions (Drake's IrisNp on the pipeline's scene, its default options): from
``--seeds`` uniform free configurations with a ball as the starting metric, one and five
IRIS iterations; the regions of earlier runs (``--runs``, each a run directory); then
``--rounds`` rounds of 60 more, seeded at free samples that the best k so far leave
uncovered (metric: the inverse covariance of the 40 uncovered samples nearest the seed,
one iteration; and a ball, three iterations). After each step a local search (300 random
starts, swapping one region at a time for the one that adds the most) gives the best k it
finds on 8,000 free samples (seed 12345). A lower bound of what k regions of this kind
can cover, not a proof of the best. Prints one JSON line per step.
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pipeline", default="pipelines/flipper3.toml")
    ap.add_argument("--k", type=int, default=5)
    ap.add_argument("--seeds", type=int, default=150)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--runs", nargs="*", default=[])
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
    t0 = time.perf_counter()

    def grow(center, metric, iterations, seed):
        try:
            A, b = inflate_one(
                checker, "iris-np", IrisNpParams(iteration_limit=iterations), center, metric, seed, 1
            )
        except RuntimeError:  # IrisNp: the seed is within the margin of a collision
            return
        rows.append(np.all(b + 1e-9 >= Q @ A.T, axis=1))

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
            rows.append(np.all(r.b + 1e-9 >= Q @ r.A.T, axis=1))
    seeds = rng.uniform(checker.lower, checker.upper, size=(4 * args.seeds, n))
    seeds = seeds[checker.check_points(seeds)][: args.seeds]
    for it in (1, 5):
        for i, c in enumerate(seeds):
            grow(c, 100.0 * np.eye(n), it, 1000 + i)
    best = report("random seeds")
    for rnd in range(args.rounds):
        U = Q[~np.array(rows)[best].any(0)]
        for j, i in enumerate(np.random.default_rng(rnd).choice(len(U), min(60, len(U)), replace=False)):
            near = U[np.argsort(np.linalg.norm(U - U[i], axis=1))[:40]]
            grow(U[i], np.linalg.inv(np.cov(near.T) + 1e-4 * np.eye(n)), 1, 5000 + 100 * rnd + j)
            grow(U[i], 100.0 * np.eye(n), 3, 7000 + 100 * rnd + j)
        best = report(f"uncovered round {rnd + 1}")


if __name__ == "__main__":
    main()
