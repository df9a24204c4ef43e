"""Ours against Drake's own Visibility Clique Cover, on the same scene, in one process.

For each seed, runs

- ours: the pipeline (``vcc_pipeline.config.load_pipeline`` + ``vcc_pipeline.runner.Run``)
  on the loaded scene, as ``vcc run`` runs it, its region repair included (``--set
  pipeline.region_repair_samples=0`` keeps the regions as grown, as Drake returns them),
- Drake's: ``pydrake.planning.IrisInConfigurationSpaceFromCliqueCover`` with the same
  alpha (``coverage_termination_threshold``), K (``num_points_per_visibility_round``),
  s_min (``minimum_clique_size``), M (``num_points_per_coverage_check``), iteration
  limit, inflator (the pipeline's ``[inflator]``: ``iris-np`` -> ``IrisOptions``,
  ``iris-zo`` -> ``IrisZoOptions``, ``iris-np2`` -> ``IrisNp2Options``, with the same
  iteration count, margin and other settings) and the same ``SceneGraphCollisionChecker``
  (built by our scene loader: same geometry, padding and edge step), Drake's default
  max-clique solver (``MaxCliqueSolverViaGreedy``; the MIP one needs Gurobi / Mosek),

then measures both region sets with one independent Monte-Carlo check
(``vcc_pipeline.verify.verify_regions``: the same uniform free samples for coverage,
hit-and-run samples inside each region for its collision fraction) and prints a table.

    python benchmarks/drake_reference.py --pipeline pipelines/flipper3.toml --seeds 0 1 2
    python benchmarks/drake_reference.py --pipeline pipelines/arm3.toml --seeds 0 1 2 \\
        --set sampler.num_samples=300 --json runs/arm3-reference.json

Timings are wall-clock times of each method alone, with the scene loaded beforehand
(scene loading is not counted for either). Drake's reference uses the joint limits of the
model file: a pipeline that overrides them with ``[scene] lower / upper`` is refused.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from vcc_drake.inflators import drake_iris_options
from vcc_pipeline import Region
from vcc_pipeline.config import load_pipeline
from vcc_pipeline.runner import Run
from vcc_pipeline.scenes import LoadedScene, load
from vcc_pipeline.verify import VerifyOptions, verify_regions


def run_drake(cfg, checker, seed: int) -> tuple[list[Region], float]:
    from pydrake.common import Parallelism, RandomGenerator
    from pydrake.planning import IrisFromCliqueCoverOptions, IrisInConfigurationSpaceFromCliqueCover

    opts = IrisFromCliqueCoverOptions()
    opts.coverage_termination_threshold = cfg.coverage_threshold
    opts.num_points_per_visibility_round = cfg.stages["sampler"].params.num_samples
    opts.minimum_clique_size = cfg.stages["clique_cover"].params.min_clique_size
    opts.num_points_per_coverage_check = cfg.stages["coverage"].params.num_samples
    opts.iteration_limit = cfg.pipeline.max_iterations
    opts.parallelism = Parallelism(checker.num_threads)
    inflator = cfg.stages["inflator"]
    opts.iris_options = drake_iris_options(inflator.backend, inflator.params, seed)
    sets: list = []
    t0 = time.perf_counter()
    sets = IrisInConfigurationSpaceFromCliqueCover(
        checker.drake_checker, opts, RandomGenerator(int(seed)), sets
    )
    wall = time.perf_counter() - t0
    return [Region(np.array(h.A(), dtype=float), np.array(h.b(), dtype=float)) for h in sets], wall


def run_ours(cfg, loaded: LoadedScene) -> tuple[list[Region], float, dict]:
    t0 = time.perf_counter()
    result = Run(cfg, checker=loaded.checker, scene=loaded.scene).execute()
    wall = time.perf_counter() - t0
    if result.error:
        print(f"  ours: the run ended with an error: {result.error}", file=sys.stderr)
    extra = {
        "terminated_by": result.terminated_by,
        "iterations": result.iterations,
        "own_coverage": None if result.coverage is None else result.coverage.fraction,
        "stage_time_s": {k: round(v, 3) for k, v in result.stage_time_s.items()},
        "warnings": len(result.warnings),
        "region_repair": result.analysis.get("region_repair"),
    }
    return list(result.regions), wall, extra


def measure(regions: list[Region], checker, verify: VerifyOptions) -> dict:
    report = verify_regions({f"r{i}": r for i, r in enumerate(regions)}, checker, verify)
    fr = [r["collision_fraction"] for r in report["regions"] if r["collision_fraction"] is not None]
    # Volume-free summary of the in-region collision: the mean over regions and the worst.
    return {
        "coverage": report["coverage"],
        "coverage_ci": report["coverage_ci"],
        "collision_mean": float(np.mean(fr)) if fr else 0.0,
        "collision_max": float(np.max(fr)) if fr else 0.0,
        "regions_in_collision": report["regions_in_collision"],
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pipeline", required=True, type=Path)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--json", type=Path, help="write every number to this file")
    ap.add_argument("--verify-samples", type=int, default=10000, help="free samples for coverage")
    ap.add_argument("--region-samples", type=int, default=1000, help="samples inside each region")
    ap.add_argument("--only", choices=["ours", "drake"], help="run one side only")
    args = ap.parse_args(argv)

    import logging

    logging.getLogger("drake").setLevel(logging.WARNING)
    rows = []
    for seed in args.seeds:
        cfg = load_pipeline(args.pipeline, args.overrides, seed=seed)
        if cfg.stages["visibility"].backend != "drake":
            raise SystemExit('the reference needs a pipeline with [visibility] backend = "drake"')
        opts = cfg.scene_options
        if opts.lower is not None or opts.upper is not None:
            raise SystemExit("Drake's reference uses the model's joint limits; drop scene.lower/upper")
        loaded = load(cfg)
        checker = loaded.checker
        verify = VerifyOptions(
            samples=args.verify_samples, region_samples=args.region_samples, seed=10_000 + seed
        )
        for method in ("ours", "drake"):
            if args.only and method != args.only:
                continue
            print(f"seed {seed}: {method} ...", file=sys.stderr, flush=True)
            extra: dict = {}
            if method == "ours":
                regions, wall, extra = run_ours(cfg, loaded)
            else:
                regions, wall = run_drake(cfg, checker, seed)
            m = measure(regions, checker, verify)
            rows.append(
                {
                    "seed": seed,
                    "method": method,
                    "regions": len(regions),
                    "wall_s": round(wall, 2),
                    **m,
                    **extra,
                }
            )
            print(
                f"  {len(regions)} regions, {wall:.1f} s, coverage {m['coverage']:.3f}",
                file=sys.stderr,
                flush=True,
            )

    cfg0 = load_pipeline(args.pipeline, args.overrides)
    print(
        f"\n{cfg0.name}: alpha {cfg0.coverage_threshold}, K "
        f"{cfg0.stages['sampler'].params.num_samples}, s_min "
        f"{cfg0.stages['clique_cover'].params.min_clique_size}, inflator "
        f"{cfg0.stages['inflator'].backend}, clique cover (ours) "
        f"{cfg0.stages['clique_cover'].backend}; measured on {args.verify_samples} free samples, "
        f"{args.region_samples} per region"
    )
    head = (
        f"{'seed':>4}  {'method':<6} {'regions':>7} {'wall s':>8} {'coverage':>9} {'95% CI':>15} "
        f"{'coll. mean':>10} {'coll. max':>9}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        ci = f"[{r['coverage_ci'][0]:.3f},{r['coverage_ci'][1]:.3f}]"
        print(
            f"{r['seed']:>4}  {r['method']:<6} {r['regions']:>7} {r['wall_s']:>8.1f} "
            f"{r['coverage']:>9.3f} {ci:>15} {r['collision_mean']:>10.4f} {r['collision_max']:>9.4f}"
        )
    for method in ("ours", "drake"):
        sel = [r for r in rows if r["method"] == method]
        if sel:
            print(
                f"mean  {method:<6} {np.mean([r['regions'] for r in sel]):>7.1f} "
                f"{np.mean([r['wall_s'] for r in sel]):>8.1f} "
                f"{np.mean([r['coverage'] for r in sel]):>9.3f} {'':>15} "
                f"{np.mean([r['collision_mean'] for r in sel]):>10.4f} "
                f"{np.max([r['collision_max'] for r in sel]):>9.4f}"
            )
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(
            json.dumps({"pipeline": str(args.pipeline), "overrides": args.overrides, "rows": rows}, indent=2)
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
