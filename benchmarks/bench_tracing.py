"""What the Rerun tracer costs: Village wall time with and without tracing.

    python benchmarks/bench_tracing.py [--repeats 3] [--seed 0] [--set KEY=VALUE ...]

Runs the pipeline alternately without and with ``trace.rerun`` (default trace settings)
in one process, so both see the same warm caches; the first traced run also pays the
one-off import of the Rerun SDK, which is reported on its own line. Checks that tracing
does not change the regions. Goal (issue 6): tracing adds less than 10% to a run's wall
time on Village.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

from vcc_pipeline.config import load_pipeline
from vcc_pipeline.results import regions_yaml
from vcc_pipeline.runner import Run
from vcc_pipeline.scenes import load_checker

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pipeline", type=Path, default=ROOT / "pipelines" / "village.toml")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    ap.add_argument("--json", type=Path, help="also write the numbers to this file")
    args = ap.parse_args()

    tmp = Path(tempfile.mkdtemp(prefix="vcc-bench-tracing-"))
    plain = load_pipeline(args.pipeline, args.overrides, seed=args.seed)
    rrd = tmp / "trace.rrd"
    traced = load_pipeline(
        args.pipeline, [*args.overrides, f"trace.rerun={json.dumps(str(rrd))}"], seed=args.seed
    )
    checker = load_checker(plain)

    t0 = time.perf_counter()
    import rerun  # noqa: F401  (the one-off import, timed apart from the runs)

    import_s = time.perf_counter() - t0
    print(f"import rerun: {import_s:.2f} s (once per process)")

    times: dict[str, list[float]] = {"plain": [], "traced": []}
    cpu: dict[str, list[float]] = {"plain": [], "traced": []}  # all threads (Rerun's too)
    reference = None
    for i in range(args.repeats):
        for kind, cfg in (("plain", plain), ("traced", traced)):
            checker.point_checks = checker.segment_checks = 0
            t, c = time.perf_counter(), time.process_time()
            result = Run(cfg, checker=checker, run_id=f"bench-{kind}-{i}").execute()
            outside, cpu_s = time.perf_counter() - t, time.process_time() - c
            times[kind].append(result.wall_time_s)
            cpu[kind].append(cpu_s)
            text = regions_yaml(result.regions)
            if reference is None:
                reference = text
            elif text != reference:
                print(f"error: the {kind} run {i} found different regions", file=sys.stderr)
                return 1
            extra = f", trace {rrd.stat().st_size / 1e6:.1f} MB" if kind == "traced" else ""
            print(
                f"run {i} {kind:6s}: {result.wall_time_s:6.2f} s (Run.execute {outside:6.2f} s, "
                f"CPU {cpu_s:6.2f} s), "
                f"{len(result.regions)} regions, {result.iterations} iterations{extra}",
                flush=True,
            )

    mp, mt = statistics.fmean(times["plain"]), statistics.fmean(times["traced"])
    best_p, best_t = min(times["plain"]), min(times["traced"])
    print(f"mean: plain {mp:.2f} s, traced {mt:.2f} s: overhead {100 * (mt / mp - 1):+.1f}%")
    print(f"best: plain {best_p:.2f} s, traced {best_t:.2f} s: overhead {100 * (best_t / best_p - 1):+.1f}%")
    mc_p, mc_t = statistics.median(cpu["plain"]), statistics.median(cpu["traced"])
    md_p, md_t = statistics.median(times["plain"]), statistics.median(times["traced"])
    print(f"median: plain {md_p:.2f} s, traced {md_t:.2f} s: overhead {100 * (md_t / md_p - 1):+.1f}%")
    print(
        f"median CPU time (all threads): plain {mc_p:.2f} s, traced {mc_t:.2f} s: "
        f"overhead {100 * (mc_t / mc_p - 1):+.1f}%"
    )
    if args.json:
        args.json.write_text(json.dumps({"import_s": import_s, "wall_time_s": times, "cpu_s": cpu}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
