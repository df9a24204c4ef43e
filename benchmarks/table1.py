"""Table I of the paper: VCC against the IOS baseline, over several seeds.

    python benchmarks/table1.py [--seeds 0 1 2] [--envs village flipper3 ur3-5dof iiwa7]
                                [--quick | --tiny] [--out docs/results.md] [--json rows.json]
                                [--load rows.json ...]

For each environment it runs ``pipelines/<env>.toml`` (VCC) and ``pipelines/ios-<env>.toml``
(IOS: ``singletons`` + ``sphere`` + IRIS with several iterations and the regions so far
as obstacles) for every seed, measures every result's coverage on one independent set
of free samples per environment (``vcc_pipeline.verify.verify_regions``), and writes
the table, the paper's numbers beside ours and the IOS/VCC ratios to ``--out``. That
file holds only the rows' numbers (and the paper's, marked); the discussion, and the
reasons the settings differ from the paper, are hand-written in docs/results-discussion.md.

The paper's settings are too expensive on 2 cores for ur3-5dof and iiwa7; the budgets
in ``ENVS`` are reduced there, Village runs with the authors' collision checker (a
robot of radius 0.1 in the checks, IRIS around the unpadded boxes), and the table lists
every changed setting. ``--quick`` reduces
every environment further (a smoke run); ``--tiny`` makes every run a few seconds
(alpha 0.5, a small independent check: what CI runs on Village). ``--json`` saves the rows; ``--load``
adds rows saved before (runs of the same environment, method and seed are not redone),
so the table can be built up one environment at a time; ``--no-run`` only writes the
table from the loaded rows. Every row records the command that measured it.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from vcc_pipeline.config import load_pipeline
from vcc_pipeline.results import host_cpu
from vcc_pipeline.runner import Run
from vcc_pipeline.scenes import load_checker
from vcc_pipeline.verify import VerifyOptions, coverage_sampler, verify_regions

ROOT = Path(__file__).resolve().parents[1]
# The hand-written discussion of the results (the generated file holds only the rows' numbers).
DISCUSSION_DOC = "docs/results-discussion.md"
_DEFAULT_CONFIDENCE = VerifyOptions().confidence

# Paper, Table I: (regions mean, std, time s) for IOS and VCC; alpha, K, s_min.
PAPER = {
    "village": {"ios": (198.0, 13.6, 2.7e3), "vcc": (93.9, 7.5, 1.7e3), "alpha": 0.8, "K": 500, "s_min": 10},
    "flipper3": {"ios": (10.4, 1.9, 2.0e2), "vcc": (6.7, 0.5, 4.9e1), "alpha": 0.9, "K": 500, "s_min": 10},
    "ur3-5dof": {
        "ios": (90.5, 18.8, 1.12e4),
        "vcc": (35.1, 1.6, 5.5e2),
        "alpha": 0.75,
        "K": 1000,
        "s_min": 10,
    },
    "iiwa7": {"ios": (482.6, 83.8, 8.9e4), "vcc": (46.3, 4.5, 5.7e3), "alpha": 0.7, "K": 1500, "s_min": 20},
}

# The robots' inflator in the table (both methods): IRIS-ZO, one iteration per clique for
# VCC, up to five with the regions so far as obstacles for IOS.
ZO_VCC = 'inflator={backend="iris-zo", num_workers=1}'
ZO_IOS = 'inflator={backend="iris-zo", num_workers=1, max_iterations=5, regions_as_obstacles=true}'

# The sphere-model checker (issue 16) for the graph; regions and checks on Drake's geometry.
SPHERES = "visibility.backend=spheres"
# The reduced-budget robot rows were measured with Drake's checker (the pipelines' default then).
DRAKE = "visibility.backend=drake"

# The VCC authors' Village setting (docs/results-discussion.md, "Village").
AUTHORS_VILLAGE = ["visibility.padding=0.1", "inflator.padded_obstacles=false"]

# The paper's algorithms, whatever the pipelines' defaults: no pruning or overshoot
# (issue 17 made them the defaults) and, for VCC on the Village and iiwa7, one IRIS
# iteration per clique.
_PLAIN = ["pipeline.prune=none", "pipeline.overshoot=0"]
PAPER_ALGORITHM = {
    env: {"vcc": _PLAIN, "ios": _PLAIN}
    for env in (
        "village",
        "flipper3",
        "ur3-5dof",
        "iiwa7",
        "ur3-5dof-spheres",
        "iiwa7-spheres",
        "iiwa7-paper-spheres",
        "iiwa7-paper-authors",
    )
}
PAPER_ALGORITHM["village"] = {"vcc": [*_PLAIN, "inflator.iterations=1"], "ios": _PLAIN}
PAPER_ALGORITHM["iiwa7-spheres"] = {"vcc": [*_PLAIN, "inflator.iteration_limit=1"], "ios": _PLAIN}

# Our settings. ``vcc`` / ``ios``: overrides of the pipelines (the reasons for each
# reduction: DISCUSSION_DOC). ``verify``: free samples and samples per region of the
# independent coverage / collision check.
ENVS = {
    "village": {
        "vcc": AUTHORS_VILLAGE,
        "ios": AUTHORS_VILLAGE,
        "verify": (10000, 300),
    },
    "flipper3": {"vcc": [], "ios": [], "verify": (5000, 100)},
    "ur3-5dof": {
        "vcc": [
            DRAKE,
            "sampler.num_samples=200",
            "pipeline.coverage_threshold=0.4",
            "pipeline.time_limit_s=1800",
            ZO_VCC,
        ],
        "ios": ["pipeline.coverage_threshold=0.4", "pipeline.time_limit_s=2400", ZO_IOS],
        "verify": (3000, 50),
    },
    # The paper's settings, with the graph, the samples and oracle checks by the `spheres`
    # checker; IRIS-NP grows the regions on Drake's exact geometry, and the independent
    # check uses Drake (the run's own coverage estimate already does: coverage.checker).
    "ur3-5dof-spheres": {
        "pipeline": "ur3-5dof",
        "vcc": [SPHERES],
        "ios": [SPHERES, "pipeline.time_limit_s=1800"],
        "verify": (5000, 2000),
    },
    "iiwa7": {
        "vcc": [
            DRAKE,
            "sampler.num_samples=200",
            "clique_cover.min_clique_size=10",
            "pipeline.coverage_threshold=0.3",
            "pipeline.time_limit_s=1800",
            ZO_VCC,
        ],
        "ios": ["pipeline.coverage_threshold=0.3", "pipeline.time_limit_s=2400", ZO_IOS],
        "verify": (3000, 50),
    },
    "iiwa7-spheres": {
        "pipeline": "iiwa7",
        "vcc": [SPHERES],
        "ios": [SPHERES, "pipeline.time_limit_s=1800"],
        "verify": (5000, 2000),
    },
    # As iiwa7-spheres, on the paper's own 7-DOF scene (scenes/iiwa7_paper.urdf: the
    # authors' iiwa7 with box collision geometry, gripper and shelves); ``paper``: the
    # row of the paper's Table I it is compared with.
    "iiwa7-paper-spheres": {
        "pipeline": "iiwa7-paper",
        "paper": "iiwa7",
        "vcc": [SPHERES],
        "ios": [SPHERES, "pipeline.time_limit_s=1800"],
        "verify": (5000, 2000),
    },
    # As iiwa7-paper-spheres, with the samples and the coverage of the VCC authors' code:
    # only configurations 1 cm clear of every collision count as free there (their
    # checker is Drake's minimum-distance constraint at 0.01), and their IRIS-NP margin.
    "iiwa7-paper-authors": {
        "pipeline": "iiwa7-paper",
        "paper": "iiwa7",
        "vcc": [SPHERES, "pipeline.sample_clearance=0.01", "inflator.configuration_space_margin=0.002"],
        "ios": [
            SPHERES,
            "pipeline.sample_clearance=0.01",
            "inflator.configuration_space_margin=0.002",
            "pipeline.time_limit_s=1800",
        ],
        "verify": (5000, 2000),
    },
}
# Smaller budgets for every environment: not results, smoke runs.
BUDGETS = {
    "quick": ["pipeline.time_limit_s=120"],
    "tiny": ["pipeline.coverage_threshold=0.5", "pipeline.time_limit_s=120"],
}
TINY_VERIFY = (1000, 20)


for _env, _settings in ENVS.items():  # the paper-setting variants of an environment
    PAPER.setdefault(_env, PAPER[_settings.get("paper", _settings.get("pipeline", _env))])


def pipeline_of(env: str) -> str:
    """The shipped pipeline an environment of the table runs (``pipelines/<name>.toml``)."""
    return ENVS[env].get("pipeline", env)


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


def _exact_name(cfg) -> str | None:
    """The exact view of the run's checker (``spheres``: ``drake``), None when it is exact."""
    return getattr(cfg.stages["visibility"].registered.spec, "exact_view", None)


def _exact_checker(cfg, overrides: list[str]):
    """The checker of the independent check: the exact view where the run's checker is
    conservative (``spheres``: Drake on the same scene), else the run's own."""
    exact = _exact_name(cfg)
    if exact is None:
        return load_checker(cfg)
    exact_cfg = load_pipeline(cfg.source, [*overrides, f"visibility.backend={exact}"], seed=cfg.seed)
    return load_checker(exact_cfg)


def _region_checker(cfg, checker):
    """What the regions must be free of: the checker's padded obstacles, or the scene's
    own when the inflator ignores the padding (``padded_obstacles = false``)."""
    if getattr(cfg.stages["inflator"].params, "padded_obstacles", True):
        return checker
    from vcc_polytope.checker import PolytopeChecker

    return PolytopeChecker(checker.scene, padding=0.0)


def run_one(env: str, method: str, seed: int, budget: str | None, checkers: dict) -> dict:
    name = pipeline_of(env) if method == "vcc" else f"ios-{pipeline_of(env)}"
    overrides = merge_overrides(ENVS[env][method], BUDGETS.get(budget, []))
    paper = merge_overrides(PAPER_ALGORITHM[env][method], overrides)  # rows list only ours
    cfg = load_pipeline(ROOT / "pipelines" / f"{name}.toml", paper, seed=seed)
    if env not in checkers:
        checkers[env] = _exact_checker(cfg, paper)
    checker = checkers[env]
    result = Run(cfg).execute()
    samples, per_region = TINY_VERIFY if budget == "tiny" else ENVS[env]["verify"]
    options = VerifyOptions(samples=samples, region_samples=per_region, seed=7000 + list(ENVS).index(env))
    t0 = time.perf_counter()
    report = verify_regions(
        {f"r{i}": r for i, r in enumerate(result.regions)},
        coverage_sampler(cfg, checker, _exact_name(cfg) or cfg.stages["visibility"].backend),
        options,
        collision_checker=_region_checker(cfg, checker),
    )
    return {
        "env": env,
        "method": method,
        "seed": seed,
        "budget": budget,
        "overrides": overrides,
        "regions": len(result.regions),
        "wall_time_s": result.wall_time_s,
        "iterations": result.iterations,
        "terminated_by": result.terminated_by,
        "coverage_estimate": result.coverage.fraction if result.coverage else None,
        "coverage_measured": report["coverage"],
        "coverage_ci": report["coverage_ci"],
        "regions_in_collision": report["regions_in_collision"],
        # sampled in-region collisions over all regions: (colliding samples, samples)
        "in_region_collisions": [
            round(sum((r["collision_fraction"] or 0.0) * r["samples"] for r in report["regions"])),
            sum(r["samples"] for r in report["regions"]),
        ],
        "checker": type(checker).__name__,
        "free_space_loss": result.analysis.get("free_space_loss"),
        "verify_s": time.perf_counter() - t0,
        "stage_time_s": result.stage_time_s,
        # (regions, coverage estimate, elapsed s) after every iteration (VCC) or every 25th (IOS)
        "progress": [
            (rec.num_regions, rec.coverage.fraction, round(rec.elapsed_s, 1))
            for rec in result.records[:: 1 if method == "vcc" else 25]
        ],
        "warnings": len(result.warnings),
        "verify": asdict(options),
        "machine": f"{platform.machine()} ({host_cpu()}), {os.cpu_count()} CPUs",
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


def _recorded(rows: list[dict], key: str) -> list[str]:
    """The distinct values of ``key`` the rows record (rows saved before it existed: none)."""
    seen = []
    for r in rows:
        value = r.get(key)
        text = json.dumps(value, sort_keys=True) if isinstance(value, dict) else value
        if value is not None and text not in seen:
            seen.append(text)
    return seen


def header_lines(rows: list[dict], envs: list[str], command: str) -> list[str]:
    """Title, the rendering command, what the rows record about where and how they were
    measured, and the commands that measured them."""
    rs = [r for r in rows if r["env"] in envs]
    machines = _recorded(rs, "machine")
    checks = _recorded(rs, "verify")
    missing = sum(1 for r in rs if "machine" not in r)
    unchecked = sum(1 for r in rs if "verify" not in r)
    return [
        "# Results: VCC against IOS (the paper's Table I)",
        "",
        f"Generated by `{command}` from the rows it lists below; every number in this file "
        "is measured in those rows or computed from them, except the columns and lines "
        "marked 'paper' (the paper's Table I). Each run's coverage was measured afterwards "
        "on one independent set of free samples per environment "
        "(`vcc_pipeline.verify.verify_regions`).",
        "",
        "Machines recorded in the rows: "
        + ("; ".join(f"`{m}`" for m in machines) or "none")
        + (f" ({missing} rows record none)" if missing else "")
        + ".",
        "Independent checks (`VerifyOptions`) recorded in the rows: "
        + ("; ".join(f"`{c}`" for c in checks) or "none")
        + (f" ({unchecked} rows record none)" if unchecked else "")
        + ".",
        "",
        f"The settings, the reasons they differ from the paper, and a discussion of these "
        f"numbers: {DISCUSSION_DOC} (hand-written; it cites the rows it uses).",
        *provenance(rows, envs),
    ]


def _method_cells(env: str, method: str, rs: list[dict]) -> str:
    """One row of the main table: a method's runs in one environment."""
    pr, ps, pt = PAPER[env][method]
    if not rs:
        return (
            f"| {env} | {method.upper()} | 0 | not run | {pr} ± {ps} | not run | {pt:.2g} | - | - | - | - |"
        )
    reg = _ms([r["regions"] for r in rs])
    tim = _ms([r["wall_time_s"] for r in rs])
    est = _ms([r["coverage_estimate"] for r in rs if r["coverage_estimate"] is not None])
    mea = _ms([r["coverage_measured"] for r in rs])
    stops: dict[str, int] = {}
    for r in rs:
        stops[r["terminated_by"]] = stops.get(r["terminated_by"], 0) + 1
    stopped = ", ".join(f"{k} {v}" for k, v in sorted(stops.items()))
    ov = sorted({o for r in rs for o in r["overrides"]})
    settings = "paper's" if not ov else "changed: " + ", ".join(f"`{o}`" for o in ov)
    budgets = sorted({b for b in map(_budget, rs) if b})
    if budgets:
        settings += " (" + ", ".join(f"--{b}" for b in budgets) + ")"
    return (
        f"| {env} | {method.upper()} | {len(rs)} | {_f(reg[0])} ± {_f(reg[1])} | {pr} ± {ps} "
        f"| {_t(tim[0])} ± {_t(tim[1])} | {pt:.2g} | {_f(est[0], 3)} | {_f(mea[0], 3)} ± {_f(mea[1], 3)} "
        f"| {stopped} | {settings} |"
    )


def table_lines(rows: list[dict], envs: list[str]) -> list[str]:
    """The main table: per environment and method, means over the seeds beside the paper's."""
    lines = [
        "## Table",
        "",
        "| environment | method | seeds | regions (ours) | regions (paper) | time s (ours) | time s (paper) "
        "| coverage est. | coverage measured | runs stopped by | settings |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for env in envs:
        for method in ("vcc", "ios"):
            runs = [r for r in rows if r["env"] == env and r["method"] == method]
            lines.append(_method_cells(env, method, runs))
    lines += [
        "",
        "Paper settings (alpha, K, s_min): "
        + "; ".join(f"{e} {PAPER[e]['alpha']}, {PAPER[e]['K']}, {PAPER[e]['s_min']}" for e in envs)
        + ". "
        "Regions and times: mean ± sample standard deviation over the seeds. "
        "'coverage est.' is the run's own Monte-Carlo estimate at its end (mean), "
        "'coverage measured' the independent check.",
    ]
    return lines


def ratio_lines(rows: list[dict], envs: list[str]) -> list[str]:
    """IOS / VCC ratios of mean regions and time, ours beside the paper's; a lower bound
    (``>``) where IOS stopped early with more regions than VCC needed on every seed."""
    out = [
        "## IOS / VCC ratios",
        "",
        "| environment | regions (ours) | regions (paper) | time (ours) | time (paper) |",
        "| --- | --- | --- | --- | --- |",
    ]
    for env in envs:
        pv, pi = PAPER[env]["vcc"], PAPER[env]["ios"]
        paper_r, paper_t = f"{pi[0] / pv[0]:.2f}", f"{pi[2] / pv[2]:.2f}"
        rs = [r for r in rows if r["env"] == env]
        by = {m: [r for r in rs if r["method"] == m] for m in ("vcc", "ios")}
        if not by["vcc"] or not by["ios"]:
            out.append(f"| {env} | not run | {paper_r} | not run | {paper_t} |")
            continue
        mean = {
            m: (
                statistics.mean(r["regions"] for r in by[m]),
                statistics.mean(r["wall_time_s"] for r in by[m]),
            )
            for m in by
        }
        rr = mean["ios"][0] / mean["vcc"][0] if mean["vcc"][0] else float("nan")
        tr = mean["ios"][1] / mean["vcc"][1] if mean["vcc"][1] else float("nan")
        complete = all(r["terminated_by"] == "coverage" for r in rs)
        vcc_done = all(r["terminated_by"] == "coverage" for r in by["vcc"])
        if complete:
            out.append(f"| {env} | {rr:.2f} | {paper_r} | {tr:.2f} | {paper_t} |")
        elif vcc_done and seed_comparison(rs).verdict == "fewer":
            out.append(f"| {env} | > {rr:.2f} (IOS stopped early) | {paper_r} | > {tr:.2f} | {paper_t} |")
        else:
            out.append(f"| {env} | n/a: runs stopped before coverage | {paper_r} | n/a | {paper_t} |")
    return out


def _in_region(row: dict) -> str:
    """Colliding samples over samples inside the regions (rows before the field: '-')."""
    if "in_region_collisions" not in row:
        return "-"
    bad, total = row["in_region_collisions"]
    return f"{bad} / {total} = {100 * bad / total:.2f} %" if total else "0 / 0"


def runs_lines(rows: list[dict], envs: list[str]) -> list[str]:
    """Every run, one line each."""
    out = [
        "## Runs",
        "",
        "| environment | method | seed | regions | time s | iterations | stopped by | coverage est. "
        "| measured (CI) | regions in collision (sampled) | in-region collisions (sampled) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in sorted(
        (r for r in rows if r["env"] in envs), key=lambda r: (envs.index(r["env"]), r["method"], r["seed"])
    ):
        lo, hi = r["coverage_ci"]
        out.append(
            f"| {r['env']} | {r['method'].upper()} | {r['seed']} | {r['regions']} | {r['wall_time_s']:.1f} "
            f"| {r['iterations']} | {r['terminated_by']} | {_f(r['coverage_estimate'], 3)} "
            f"| {r['coverage_measured']:.3f} ({lo:.3f}-{hi:.3f}) | {r['regions_in_collision']} "
            f"| {_in_region(r)} |"
        )
    level = _recorded([r.get("verify") or {} for r in rows if r["env"] in envs], "confidence")
    recorded = ", ".join(map(str, level)) or (
        f"not recorded (the default of `VerifyOptions.confidence`, {_DEFAULT_CONFIDENCE})"
    )
    out += [
        "",
        f"CI: Clopper-Pearson interval of the measured coverage, at the confidence the "
        f"rows record: {recorded}.",
    ]
    return out


def write_table(rows: list[dict], out: Path, envs: list[str], command: str) -> None:
    """Write the results file: only the rows' numbers (and the paper's, marked as such)."""
    lines = [
        *header_lines(rows, envs, command),
        "",
        *table_lines(rows, envs),
        "",
        *ratio_lines(rows, envs),
        "",
        *status_lines(rows, envs),
        "",
        *runs_lines(rows, envs),
        "",
    ]
    out.write_text("\n".join(lines))


@dataclass(frozen=True)
class SeedOutcome:
    """One seed of the comparison: VCC's regions (it reached alpha) against IOS's."""

    seed: int
    vcc: int
    ios: int
    ios_stopped_by: str  # "coverage", or why IOS stopped early (its count is then a lower bound)
    ios_coverage: float | None
    outcome: str  # "fewer" | "not fewer" | "undecided"


@dataclass(frozen=True)
class Comparison:
    """Seed by seed, whether VCC needed fewer regions than IOS. ``verdict``: "fewer" (on
    every seed compared), "not fewer" (some seed not), "undecided" (some seed unknown),
    or None (no seed to compare)."""

    verdict: str | None
    seeds: tuple[SeedOutcome, ...]


def seed_comparison(rs: list[dict]) -> Comparison:
    """Compare the seeds where VCC reached alpha and IOS ran. IOS stopped early with more
    regions than VCC's already counts as fewer (IOS's count is a lower bound); IOS
    stopped with fewer regions leaves the seed undecided."""
    vcc = {r["seed"]: r for r in rs if r["method"] == "vcc" and r["terminated_by"] == "coverage"}
    ios = {r["seed"]: r for r in rs if r["method"] == "ios"}
    seeds = []
    for seed in sorted(set(vcc) & set(ios)):
        v, i, stop = vcc[seed]["regions"], ios[seed]["regions"], ios[seed]["terminated_by"]
        if stop == "coverage":
            outcome = "fewer" if v < i else "not fewer"
        else:
            outcome = "fewer" if i > v else "undecided"
        seeds.append(SeedOutcome(seed, v, i, stop, ios[seed]["coverage_estimate"], outcome))
    outcomes = {s.outcome for s in seeds}
    verdict = (
        None
        if not seeds
        else "undecided"
        if "undecided" in outcomes
        else "not fewer"
        if "not fewer" in outcomes
        else "fewer"
    )
    return Comparison(verdict, tuple(seeds))


def comparison_text(c: Comparison) -> str:
    """The comparison in words, every number from its seeds."""
    if c.verdict is None:
        return "No comparison of regions (runs missing or stopped early)."
    parts = []
    for s in c.seeds:
        if s.ios_stopped_by == "coverage":
            parts.append(f"seed {s.seed}: VCC {s.vcc}, IOS {s.ios}")
        elif s.outcome == "fewer":
            parts.append(
                f"seed {s.seed}: VCC {s.vcc}, IOS more than {s.ios} "
                f"(stopped at coverage {_f(s.ios_coverage, 3)})"
            )
        else:
            parts.append(f"seed {s.seed}: undecided (IOS stopped with {s.ios})")
    head = {
        "fewer": "VCC needs fewer regions than IOS on every seed compared",
        "not fewer": "VCC does NOT need fewer regions than IOS on every seed",
        "undecided": "Not decided on every seed",
    }[c.verdict]
    return head + " (" + "; ".join(parts) + ")."


@dataclass(frozen=True)
class EnvStatus:
    """What the rows of one environment show: seeds run, runs stopped before alpha
    (method, seed, why), reduced budgets, mean regions when every run reached alpha,
    and the seed-by-seed comparison."""

    env: str
    seeds: dict[str, list[int]]
    stopped: tuple[tuple[str, int, str], ...]
    budgets: tuple[str, ...]
    mean_regions: dict[str, float] | None
    comparison: Comparison


def env_status(rows: list[dict], env: str) -> EnvStatus | None:
    """The status of one environment (None: no rows)."""
    rs = [r for r in rows if r["env"] == env]
    if not rs:
        return None
    seeds = {m: sorted(r["seed"] for r in rs if r["method"] == m) for m in ("vcc", "ios")}
    stopped = tuple(
        (r["method"], r["seed"], r["terminated_by"]) for r in rs if r["terminated_by"] != "coverage"
    )
    means = None
    if seeds["vcc"] and seeds["ios"] and not stopped:
        means = {m: statistics.mean(r["regions"] for r in rs if r["method"] == m) for m in seeds}
    return EnvStatus(
        env, seeds, stopped, tuple(sorted({b for b in map(_budget, rs) if b})), means, seed_comparison(rs)
    )


def status_lines(rows: list[dict], envs: list[str]) -> list[str]:
    """Per environment, from ``env_status``: runs, whether they all reached alpha, and
    whether VCC needed fewer regions than IOS (the claim the table tests)."""
    out = ["## Status", ""]
    for env in envs:
        s = env_status(rows, env)
        if s is None:
            out.append(f"- **{env}**: not run.")
            continue
        text = (
            f"- **{env}**: VCC seeds {s.seeds['vcc'] or 'none'}, IOS seeds {s.seeds['ios'] or 'none'}; "
            + (
                "every run reached its coverage target"
                if not s.stopped
                else "stopped before the coverage target: "
                + ", ".join(f"{m.upper()} seed {seed} ({why})" for m, seed, why in s.stopped)
            )
        )
        if s.budgets:
            text += "; " + ", ".join(f"--{b}" for b in s.budgets) + " (a smoke run, not a result)"
        text += ". " + comparison_text(s.comparison)
        if s.mean_regions:
            text += f" Mean regions: VCC {s.mean_regions['vcc']:.1f}, IOS {s.mean_regions['ios']:.1f}."
        out.append(text)
    return out


def table_envs(rows: list[dict]) -> list[str]:
    """The environments of the table by default: those with rows, in the order of
    ``ENVS`` (all of them when there are no rows)."""
    have = {r["env"] for r in rows}
    return [env for env in ENVS if env in have] or list(ENVS)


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
    ap.add_argument(
        "--table-envs",
        nargs="+",
        choices=list(ENVS),
        help="environments in the table (default: those with rows, in the order of ENVS)",
    )
    ap.add_argument(
        "--no-run", action="store_true", help="run nothing: write the table from the --load rows only"
    )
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
                print(
                    f"{env:9s} {method.upper()} seed {seed}: {row['regions']} regions, "
                    f"{row['wall_time_s']:.1f} s, coverage est {row['coverage_estimate']:.3f} "
                    f"measured {row['coverage_measured']:.3f} ({row['terminated_by']})",
                    flush=True,
                )
                if args.json:
                    args.json.write_text(json.dumps(rows, indent=1))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    envs = args.table_envs or table_envs(rows)
    write_table(rows, args.out, envs, cmd)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
