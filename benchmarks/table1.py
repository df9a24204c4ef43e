"""Table I of the paper: VCC against the IOS baseline, over several seeds.

    python benchmarks/table1.py [--seeds 0 1 2] [--envs village flipper3 ur3-5dof iiwa7]
                                [--quick | --tiny] [--out docs/results.md] [--json rows.json]
                                [--load rows.json ...]

For each environment it runs ``pipelines/<env>.toml`` (VCC) and ``pipelines/ios-<env>.toml``
(IOS: ``singletons`` + ``sphere`` + IRIS with several iterations and the regions so far
as obstacles) for every seed, measures every result's coverage on one independent set
of free samples per environment (``vcc_pipeline.verify.verify_regions``), and writes
the table, the paper's numbers beside ours and the IOS/VCC ratios to ``--out``.

The paper's settings are too expensive on 2 cores for ur3-5dof and iiwa7; the budgets
in ``ENVS`` are reduced there, Village runs with the authors' collision checker (a
robot of radius 0.1 in the checks, IRIS around the unpadded boxes), and the table says
so. ``--quick`` reduces
every environment further (a smoke run); ``--tiny`` makes every run a few seconds
(alpha 0.5, a small independent check: what CI runs on Village). ``--json`` saves the rows; ``--load``
adds rows saved before (runs of the same environment, method and seed are not redone),
so the table can be built up one environment at a time; ``--no-run`` only writes the
table from the loaded rows. Every row records the command that measured it.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from pathlib import Path

from vcc_pipeline.config import load_pipeline
from vcc_pipeline.runner import Run
from vcc_pipeline.scenes import load_checker
from vcc_pipeline.verify import VerifyOptions, verify_regions

ROOT = Path(__file__).resolve().parents[1]

# Paper, Table I: (regions mean, std, time s) for IOS and VCC; alpha, K, s_min.
PAPER = {
    "village": {"ios": (198.0, 13.6, 2.7e3), "vcc": (93.9, 7.5, 1.7e3), "alpha": 0.8, "K": 500, "s_min": 10},
    "flipper3": {"ios": (10.4, 1.9, 2.0e2), "vcc": (6.7, 0.5, 4.9e1), "alpha": 0.9, "K": 500, "s_min": 10},
    "ur3-5dof": {"ios": (90.5, 18.8, 1.12e4), "vcc": (35.1, 1.6, 5.5e2), "alpha": 0.75, "K": 1000, "s_min": 10},
    "iiwa7": {"ios": (482.6, 83.8, 8.9e4), "vcc": (46.3, 4.5, 5.7e3), "alpha": 0.7, "K": 1500, "s_min": 20},
}

# The robots' inflator in the table (both methods): IRIS-ZO, one iteration per clique for
# VCC, up to five with the regions so far as obstacles for IOS.
ZO_VCC = 'inflator={backend="iris-zo", num_workers=1}'
ZO_IOS = 'inflator={backend="iris-zo", num_workers=1, max_iterations=5, regions_as_obstacles=true}'

# The VCC authors' Village setting (see ENVS["village"]["why"]).
AUTHORS_VILLAGE = ["visibility.padding=0.1", "inflator.padded_obstacles=false"]

# Our settings. ``vcc`` / ``ios``: overrides of the pipelines; ``why``: the reason for
# any reduction (shown in the table). ``verify``: free samples and samples per region of
# the independent coverage / collision check.
ENVS = {
    "village": {
        "vcc": AUTHORS_VILLAGE, "ios": AUTHORS_VILLAGE,
        "why": "the paper's authors' checker (their code): the flying robot is a sphere of "
               "radius 0.1 when sampling, building the visibility graph and estimating "
               "coverage, while IRIS grows the regions around the unpadded boxes; so "
               "coverage counts the free space at least 0.1 from every obstacle, and the "
               "regions are collision-free for a point. With a point robot throughout "
               "(`pipelines/village.toml` as it is) the same seeds need VCC 125 / 111 / 132 "
               "and IOS 188 / 180 / 202 regions (docs/polytope-scenes.md)",
        "verify": (10000, 300),
    },
    "flipper3": {"vcc": [], "ios": [], "why": "", "verify": (5000, 100)},
    "ur3-5dof": {
        "vcc": ["sampler.num_samples=200", "pipeline.coverage_threshold=0.4",
                "pipeline.time_limit_s=1800", ZO_VCC],
        "ios": ["pipeline.coverage_threshold=0.4", "pipeline.time_limit_s=2400", ZO_IOS],
        "why": "K 1000 -> 200, alpha 0.75 -> 0.4, IRIS-ZO instead of IRIS-NP for both "
               "methods, and a time limit per run: on 2 cores a K = 1000 visibility graph "
               "takes many minutes per iteration, one 5-iteration IRIS-NP region of IOS "
               "~100 s (IRIS-ZO ~15-25 s), and IOS reached only 0.43 with 67 regions in "
               "1500 s at alpha 0.75 (VCC: 0.76 with 84 regions in 730 s)",
        "verify": (3000, 50),
    },
    "iiwa7": {
        "vcc": ["sampler.num_samples=200", "clique_cover.min_clique_size=10",
                "pipeline.coverage_threshold=0.3", "pipeline.time_limit_s=1800", ZO_VCC],
        "ios": ["pipeline.coverage_threshold=0.3", "pipeline.time_limit_s=2400", ZO_IOS],
        "why": "K 1500 -> 200, s_min 20 -> 10, alpha 0.7 -> 0.3, IRIS-ZO instead of "
               "IRIS-NP for both methods, and a time limit per run: a K = 300 graph alone "
               "takes ~5 min on 2 cores, and at alpha 0.5 VCC reached 0.49 with 78 regions "
               "in 1575 s",
        "verify": (3000, 50),
    },
}
# Smaller budgets for every environment: not results, smoke runs.
BUDGETS = {
    "quick": ["pipeline.time_limit_s=120"],
    "tiny": ["pipeline.coverage_threshold=0.5", "pipeline.time_limit_s=120"],
}
TINY_VERIFY = (1000, 20)


def merge_overrides(*groups: list[str]) -> list[str]:
    """The overrides of every group in order; a later one replaces an earlier one of the
    same key (so the table lists each key once, with the value that was used)."""
    merged: dict[str, str] = {}
    for group in groups:
        for text in group:
            key = text.split("=", 1)[0]
            merged.pop(key, None)  # re-inserted last: the order is the order of use
            merged[key] = text
    return list(merged.values())


def _region_checker(cfg, checker):
    """What the regions must be free of: the checker's padded obstacles, or the scene's
    own when the inflator ignores the padding (``padded_obstacles = false``)."""
    if getattr(cfg.stages["inflator"].params, "padded_obstacles", True):
        return checker
    from vcc_polytope.checker import PolytopeChecker

    return PolytopeChecker(checker.scene, padding=0.0)


def run_one(env: str, method: str, seed: int, budget: str | None, checkers: dict) -> dict:
    name = env if method == "vcc" else f"ios-{env}"
    overrides = merge_overrides(ENVS[env][method], BUDGETS.get(budget, []))
    cfg = load_pipeline(ROOT / "pipelines" / f"{name}.toml", overrides, seed=seed)
    if env not in checkers:
        checkers[env] = load_checker(cfg)
    checker = checkers[env]
    result = Run(cfg, checker=checker).execute()
    samples, per_region = TINY_VERIFY if budget == "tiny" else ENVS[env]["verify"]
    t0 = time.perf_counter()
    report = verify_regions({f"r{i}": r for i, r in enumerate(result.regions)}, checker,
                            VerifyOptions(samples=samples, region_samples=per_region,
                                          seed=7000 + list(ENVS).index(env)),
                            collision_checker=_region_checker(cfg, checker))
    return {
        "env": env, "method": method, "seed": seed, "budget": budget, "overrides": overrides,
        "regions": len(result.regions),
        "wall_time_s": result.wall_time_s,
        "iterations": result.iterations,
        "terminated_by": result.terminated_by,
        "coverage_estimate": result.coverage.fraction if result.coverage else None,
        "coverage_measured": report["coverage"],
        "coverage_ci": report["coverage_ci"],
        "regions_in_collision": report["regions_in_collision"],
        "verify_s": time.perf_counter() - t0,
        "stage_time_s": result.stage_time_s,
        # (regions, coverage estimate, elapsed s) after every iteration (VCC) or every 25th (IOS)
        "progress": [(rec.num_regions, rec.coverage.fraction, round(rec.elapsed_s, 1))
                     for rec in result.records[:: 1 if method == "vcc" else 25]],
        "warnings": len(result.warnings),
    }


def _budget(row: dict) -> str | None:
    """The reduced budget a row ran with (rows saved before ``budget`` had ``quick``)."""
    return row.get("budget") or ("quick" if row.get("quick") else None)


def _ms(vals):
    return (statistics.mean(vals), statistics.stdev(vals) if len(vals) > 1 else 0.0) if vals else (None, None)


def _f(x, digits=1):
    return "-" if x is None else f"{x:.{digits}f}"


def _t(x):
    return "-" if x is None else (f"{x:.1f}" if x < 100 else f"{x:.2e}")


def provenance(rows: list[dict], envs: list[str]) -> list[str]:
    """The commands that measured the rows in the table (rows record their command)."""
    commands = []
    for r in rows:
        if r["env"] in envs and r.get("command") and r["command"] not in commands:
            commands.append(r["command"])
    if not commands:
        return []
    return ["", "The runs were measured by:", "", *[f"- `{c}`" for c in commands]]


def write_table(rows: list[dict], out: Path, envs: list[str], command: str) -> None:
    lines = [
        "# Results: VCC against IOS (the paper's Table I)",
        "",
        f"Written by `{command}` on {platform.machine()} with 2 shared CPU cores "
        f"(the paper: a desktop i9). Every number below comes from a real run; each "
        f"run's coverage was measured afterwards on one independent set of free samples "
        f"per environment (`vcc_pipeline.verify.verify_regions`, the same samples for "
        f"every run of that environment).",
        *provenance(rows, envs),
        "",
        "IOS is a composition of our stages: sampler `uniform` with `num_samples = 1`, "
        "clique cover `singletons`, ellipsoid `sphere` (a small ball: the uninformed "
        "start), inflator with up to 5 IRIS iterations and `regions_as_obstacles = true` "
        "(`iris` for Village, `iris-np` for flipper3; `iris-zo` for ur3-5dof and iiwa7, "
        "for both methods there, see the settings column); see `pipelines/ios-*.toml`.",
        "",
        "## Table",
        "",
        "| environment | method | seeds | regions (ours) | regions (paper) | time s (ours) | time s (paper) | coverage est. | coverage measured | runs stopped by | settings |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    ratio_lines = [
        "## IOS / VCC ratios",
        "",
        "| environment | regions (ours) | regions (paper) | time (ours) | time (paper) |",
        "| --- | --- | --- | --- | --- |",
    ]
    notes = []
    for env in envs:
        paper = PAPER[env]
        stats = {}
        for method in ("vcc", "ios"):
            rs = [r for r in rows if r["env"] == env and r["method"] == method]
            pr, ps, pt = paper[method]
            if not rs:
                lines.append(f"| {env} | {method.upper()} | 0 | not run | {pr} ± {ps} | not run | {pt:.2g} | - | - | - | - |")
                continue
            reg = _ms([r["regions"] for r in rs])
            tim = _ms([r["wall_time_s"] for r in rs])
            est = _ms([r["coverage_estimate"] for r in rs if r["coverage_estimate"] is not None])
            mea = _ms([r["coverage_measured"] for r in rs])
            stops = {}
            for r in rs:
                stops[r["terminated_by"]] = stops.get(r["terminated_by"], 0) + 1
            stopped = ", ".join(f"{k} {v}" for k, v in sorted(stops.items()))
            ov = sorted({o for r in rs for o in r["overrides"]})
            settings = ("paper's" if not ov else "changed: " + ", ".join(f"`{o}`" for o in ov))
            budgets = sorted({b for b in map(_budget, rs) if b})
            if budgets:
                settings += " (" + ", ".join(f"--{b}" for b in budgets) + ")"
            stats[method] = (reg[0], tim[0])
            lines.append(
                f"| {env} | {method.upper()} | {len(rs)} | {_f(reg[0])} ± {_f(reg[1])} | {pr} ± {ps} "
                f"| {_t(tim[0])} ± {_t(tim[1])} | {pt:.2g} | {_f(est[0], 3)} | {_f(mea[0], 3)} ± {_f(mea[1], 3)} "
                f"| {stopped} | {settings} |"
            )
        if ENVS[env]["why"] and any(r["env"] == env for r in rows):
            notes.append(f"- **{env}**: {ENVS[env]['why']}.")
        pv, pi = PAPER[env]["vcc"], PAPER[env]["ios"]
        env_rows = [r for r in rows if r["env"] == env]
        complete = all(r["terminated_by"] == "coverage" for r in env_rows)
        vcc_done = all(r["terminated_by"] == "coverage" for r in env_rows if r["method"] == "vcc")
        if "vcc" in stats and "ios" in stats and not complete and vcc_done \
                and seed_comparison(env_rows)[0] == "fewer":
            # IOS stopped early with more regions (and time) than VCC needed: lower bounds.
            rr = stats["ios"][0] / stats["vcc"][0]
            tr = stats["ios"][1] / stats["vcc"][1]
            ratio_lines.append(f"| {env} | > {rr:.2f} (IOS stopped early) | {pi[0] / pv[0]:.2f} "
                               f"| > {tr:.2f} | {pi[2] / pv[2]:.2f} |")
        elif "vcc" in stats and "ios" in stats and not complete:
            ratio_lines.append(f"| {env} | n/a: runs stopped before coverage | {pi[0] / pv[0]:.2f} "
                               f"| n/a | {pi[2] / pv[2]:.2f} |")
        elif "vcc" in stats and "ios" in stats:
            rr = stats["ios"][0] / stats["vcc"][0] if stats["vcc"][0] else float("nan")
            tr = stats["ios"][1] / stats["vcc"][1] if stats["vcc"][1] else float("nan")
            ratio_lines.append(f"| {env} | {rr:.2f} | {pi[0] / pv[0]:.2f} | {tr:.2f} | {pi[2] / pv[2]:.2f} |")
        else:
            ratio_lines.append(f"| {env} | not run | {pi[0] / pv[0]:.2f} | not run | {pi[2] / pv[2]:.2f} |")
    lines.append("")
    lines.append(f"Paper settings (alpha, K, s_min): " + "; ".join(
        f"{e} {PAPER[e]['alpha']}, {PAPER[e]['K']}, {PAPER[e]['s_min']}" for e in envs) + ". "
        "Regions and times: mean ± sample standard deviation over the seeds. "
        "'coverage est.' is the run's own Monte-Carlo estimate at its end (mean), "
        "'coverage measured' the independent check.")
    if notes:
        lines += ["", "Changed settings (and why):", ""] + notes
    lines += ["", *ratio_lines, "", *status_lines(rows, envs), ""]
    per_run = ["## Runs", "", "| environment | method | seed | regions | time s | iterations | stopped by | coverage est. | measured (95% CI) | regions in collision (sampled) |",
               "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in sorted(rows, key=lambda r: (envs.index(r["env"]) if r["env"] in envs else 99, r["method"], r["seed"])):
        if r["env"] not in envs:
            continue
        lo, hi = r["coverage_ci"]
        per_run.append(
            f"| {r['env']} | {r['method'].upper()} | {r['seed']} | {r['regions']} | {r['wall_time_s']:.1f} "
            f"| {r['iterations']} | {r['terminated_by']} | {_f(r['coverage_estimate'], 3)} "
            f"| {r['coverage_measured']:.3f} ({lo:.3f}-{hi:.3f}) | {r['regions_in_collision']} |")
    lines += per_run + [""]
    discussion = DISCUSSION.strip()
    lines += [discussion, ""]
    out.write_text("\n".join(lines))


def status_lines(rows: list[dict], envs: list[str]) -> list[str]:
    """Per environment: how many runs, whether they all reached alpha, and whether VCC
    needed fewer regions than IOS (the claim the table tests)."""
    out = ["## Status", ""]
    for env in envs:
        rs = [r for r in rows if r["env"] == env]
        if not rs:
            out.append(f"- **{env}**: not run.")
            continue
        seeds = {m: sorted(r["seed"] for r in rs if r["method"] == m) for m in ("vcc", "ios")}
        stopped = [f"{r['method'].upper()} seed {r['seed']} ({r['terminated_by']})"
                   for r in rs if r["terminated_by"] != "coverage"]
        budgets = sorted({b for b in map(_budget, rs) if b})
        text = (f"- **{env}**: VCC seeds {seeds['vcc'] or 'none'}, IOS seeds "
                f"{seeds['ios'] or 'none'}; "
                + ("every run reached its coverage target" if not stopped
                   else "stopped before the coverage target: " + ", ".join(stopped)))
        if budgets:
            text += "; " + ", ".join(f"--{b}" for b in budgets) + " (a smoke run, not a result)"
        if seeds["vcc"] and seeds["ios"] and not stopped:
            v = statistics.mean(r["regions"] for r in rs if r["method"] == "vcc")
            i = statistics.mean(r["regions"] for r in rs if r["method"] == "ios")
            text += (f". VCC needs {'fewer' if v < i else 'NOT fewer'} regions than IOS "
                     f"({v:.1f} against {i:.1f} on average).")
        else:
            text += ". " + seed_comparison(rs)[1]
        out.append(text)
    return out


def seed_comparison(rs: list[dict]) -> tuple[str | None, str]:
    """Seed by seed, whether VCC needed fewer regions than IOS: ``("fewer" | "not fewer"
    | "undecided" | None, text)``. A seed where VCC reached alpha and IOS was stopped
    early with more regions than VCC's already counts as fewer (IOS's count is a lower
    bound); IOS stopped with fewer regions leaves the seed undecided."""
    vcc = {r["seed"]: r for r in rs if r["method"] == "vcc" and r["terminated_by"] == "coverage"}
    ios = {r["seed"]: r for r in rs if r["method"] == "ios"}
    parts, outcomes = [], set()
    for seed in sorted(set(vcc) & set(ios)):
        v, i = vcc[seed]["regions"], ios[seed]["regions"]
        if ios[seed]["terminated_by"] == "coverage":
            outcomes.add(v < i)
            parts.append(f"seed {seed}: VCC {v}, IOS {i}")
        elif i > v:
            outcomes.add(True)
            parts.append(f"seed {seed}: VCC {v}, IOS more than {i} "
                         f"(stopped at coverage {ios[seed]['coverage_estimate']:.3f})")
        else:
            outcomes.add(None)
            parts.append(f"seed {seed}: undecided (IOS stopped with {i})")
    if not parts:
        return None, "No comparison of regions (runs missing or stopped early)."
    verdict = "undecided" if None in outcomes else "not fewer" if False in outcomes else "fewer"
    head = {"fewer": "VCC needs fewer regions than IOS on every seed compared",
            "not fewer": "VCC does NOT need fewer regions than IOS on every seed",
            "undecided": "Not decided on every seed"}[verdict]
    return verdict, head + " (" + "; ".join(parts) + ")."


DISCUSSION = """
## Where we differ from the paper, and why

- **Hardware and time.** The paper's times are from a desktop i9; ours are wall-clock
  times on 2 shared cores, and the commands listed at the top may have run side by
  side. Absolute times are not comparable with the paper's; compare the ratios, and
  only within one environment.
- **Village: the authors' scene and checker.** The scene follows the rules of the
  authors' own generator (docs/polytope-scenes.md), and the runs use their collision
  setting (above): a robot of radius 0.1 in the checks that sample, build the
  visibility graph and estimate coverage, IRIS around the unpadded boxes. Exact polytope
  checks, vectorised visibility graphs and a multistart greedy clique cover take a run
  from the paper's ~28 minutes to seconds. With a point robot throughout, both methods
  need more regions (VCC 125 / 111 / 132, IOS 188 / 180 / 202 on seeds 0-2): coverage
  then also counts the space near obstacles, the hardest to reach. Exact maximum
  cliques do not change the count (docs/cliques.md). The authors' script builds the
  village from each run's seed; here every run uses the village of seed 0. Beyond the
  paper, two IRIS iterations per clique (`inflator.iterations = 2`) bring VCC to
  87.3 ± 3.8 regions with the authors' checker (ten seeds, about 5 s per run;
  `studies/village-iris-iterations.toml`, docs/polytope-scenes.md); the table keeps the
  paper's one iteration.
- **Trimming the last iteration.** VCC keeps only as many of its last iteration's
  regions as alpha needs (`pipeline.trim_last_iteration`, on by default; the authors'
  code also checks coverage after every region). IOS adds one region per iteration, so
  trimming never applies to it: the IOS rows of flipper3, ur3-5dof and iiwa7, measured
  before the option existed, are what it gives.
- **Our IOS.** One seed per iteration, a ball of radius 0.05 (Village) / 0.01 rad
  (robots) as the uninformed start, at most 5 IRIS iterations (the paper: "around five"),
  stopping early when the region stops growing (Village: `iris` with the MVIE by
  CVXPY/Clarabel; flipper3: IrisNp's `iteration_limit` and termination thresholds,
  previous regions as `configuration_obstacles`; ur3-5dof and iiwa7: IrisZo's
  `max_iterations` and thresholds, each earlier region it overlaps cut off by one
  separating hyperplane, since IrisZo takes no configuration obstacles). Every
  iteration draws one sample, so the core's per-iteration overhead (sampling, coverage
  estimate) is paid per region.
- **IRIS-ZO on the two large robots, for both methods.** The paper uses IRIS-NP
  everywhere. On 2 cores one 5-iteration IRIS-NP region of IOS takes about 100 s on
  ur3-5dof (IRIS-ZO: about 15 s), so IOS runs of tens of regions would take hours. Both
  methods use the same inflator with the same options there: one iteration per clique
  for VCC (the paper), up to five for IOS. IRIS-ZO's regions are collision-free only
  with high probability (at most a fraction `epsilon` = 0.01 of a region in collision,
  at confidence 1 - `delta`); the last column of the runs table counts the regions in
  which the independent sampled check found any collision.
- **Coverage.** Both methods stop on the pipeline's Monte-Carlo estimate (`alpha`); the
  measured column is the independent check.
- **Reduced budgets** for ur3-5dof and iiwa7, as listed above. The lower alpha there
  means VCC stops after one to four iterations, so its regions come from its largest
  cliques; smaller K gives fewer and smaller cliques per iteration. Our numbers are not
  directly comparable with the paper's for these two environments.
"""


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--envs", nargs="+", default=list(ENVS), choices=list(ENVS))
    ap.add_argument("--methods", nargs="+", default=["vcc", "ios"], choices=["vcc", "ios"])
    size = ap.add_mutually_exclusive_group()
    size.add_argument("--quick", action="store_true", help="a 120 s limit per run (smoke run)")
    size.add_argument("--tiny", action="store_true", help="alpha 0.5, seconds per run (CI)")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "results.md")
    ap.add_argument("--json", type=Path, help="write all rows (loaded and new) to this file")
    ap.add_argument("--load", type=Path, nargs="*", default=[], help="rows saved by --json before")
    ap.add_argument("--table-envs", nargs="+", choices=list(ENVS),
                    help="environments in the table (default: all four, in order)")
    ap.add_argument("--no-run", action="store_true",
                    help="run nothing: write the table from the --load rows only")
    args = ap.parse_args(argv)

    rows: list[dict] = []
    for f in args.load:
        rows += json.loads(f.read_text())
    done = {(r["env"], r["method"], r["seed"]) for r in rows}
    budget = "quick" if args.quick else "tiny" if args.tiny else None
    checkers: dict = {}
    cmd = " ".join(["python benchmarks/table1.py", *(sys.argv[1:] if argv is None else argv)])
    for env in [] if args.no_run else args.envs:
        for seed in args.seeds:
            for method in args.methods:
                if (env, method, seed) in done:
                    continue
                row = run_one(env, method, seed, budget, checkers)
                row["command"] = cmd
                rows.append(row)
                print(f"{env:9s} {method.upper()} seed {seed}: {row['regions']} regions, "
                      f"{row['wall_time_s']:.1f} s, coverage est {row['coverage_estimate']:.3f} "
                      f"measured {row['coverage_measured']:.3f} ({row['terminated_by']})", flush=True)
                if args.json:
                    args.json.write_text(json.dumps(rows, indent=1))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    envs = args.table_envs or list(ENVS)
    write_table(rows, args.out, envs, cmd)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
