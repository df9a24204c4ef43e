"""Village at alpha 0.8 over several seeds, beside the paper's VCC result.

    python benchmarks/bench_village.py [--seeds 0 1 2] [--set KEY=VALUE ...]

Prints one line per seed and the mean / standard deviation of regions, coverage and
wall time. The paper (Table I, desktop i9): VCC 93.9 +- 7.5 regions, 1.7e3 +- 3.4e2 s.
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

from vcc_pipeline.config import load_pipeline
from vcc_pipeline.runner import Run
from vcc_pipeline.scenes import load_checker

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pipeline", type=Path, default=ROOT / "pipelines" / "village.toml")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    ap.add_argument("--json", type=Path, help="also write the rows to this file")
    args = ap.parse_args()

    rows = []
    checker = None
    for seed in args.seeds:
        cfg = load_pipeline(args.pipeline, args.overrides, seed=seed)
        checker = checker or load_checker(cfg)
        result = Run(cfg, checker=checker).execute()
        row = {
            "seed": seed,
            "regions": len(result.regions),
            "coverage": result.coverage.fraction,
            "coverage_lower_bound": result.coverage.lower_bound,
            "iterations": result.iterations,
            "terminated_by": result.terminated_by,
            "wall_time_s": result.wall_time_s,
            "stage_time_s": result.stage_time_s,
        }
        rows.append(row)
        stages = ", ".join(f"{k} {v:.1f}" for k, v in result.stage_time_s.items())
        print(
            f"seed {seed}: {row['regions']} regions, coverage {row['coverage']:.3f} "
            f"(lb {row['coverage_lower_bound']:.3f}), {row['iterations']} iterations, "
            f"{row['wall_time_s']:.1f} s [{stages}] ({row['terminated_by']})",
            flush=True,
        )

    def ms(key):
        vals = [r[key] for r in rows]
        sd = statistics.stdev(vals) if len(vals) > 1 else 0.0
        return statistics.mean(vals), sd

    (rm, rs), (cm, cs), (tm, ts) = ms("regions"), ms("coverage"), ms("wall_time_s")
    print(f"ours : {rm:.1f} +- {rs:.1f} regions, coverage {cm:.3f} +- {cs:.3f}, {tm:.1f} +- {ts:.1f} s")
    print("paper: 93.9 +- 7.5 regions, alpha 0.8, 1.7e3 +- 3.4e2 s (VCC, Table I)")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
