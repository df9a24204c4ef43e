"""The ``vcc`` command line.

Exit status: 0 done; 2 invalid input (message on stderr); 1 failure during the run
(or the run was interrupted; what was computed is written all the same).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import signal
import socket
import sys
import threading
import time
from pathlib import Path

from . import __version__
from .analysis import stopped_short_text
from .backends import ALL_STAGES, SCENE_STAGE, STAGES
from .capabilities import describe as describe_capabilities
from .config import load_pipeline, load_pipeline_data
from .errors import ConfigError, InputError, VccError
from .observers import PROGRESS_LOGGER, ProgressDisplay, ProgressLines
from .params import describe_params
from .registry import describe, load_registry
from .results import (
    CHECKPOINT,
    RUN_START,
    ResultsWriter,
    load_run_state,
    start_run_dir,
    write_interrupted_summary,
)
from .runner import Run
from .scenes import load, load_scene_object

EXIT_OK, EXIT_FAILURE, EXIT_INPUT = 0, 1, 2


class _ArgumentParser(argparse.ArgumentParser):
    def error(self, message: str):  # argparse's usage errors are input errors: exit 2
        self.print_usage(sys.stderr)
        self.exit(EXIT_INPUT, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    p = _ArgumentParser(
        prog="vcc", description="Cover C-free with few convex sets (Visibility Clique Cover)."
    )
    p.add_argument("--version", action="version", version=f"vcc-pipeline {__version__}")
    p.add_argument("-v", "--verbose", action="store_true", help="log every warning as it happens")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_ArgumentParser)

    run = sub.add_parser("run", help="run a pipeline, or continue an interrupted run")
    run.add_argument(
        "pipeline",
        type=Path,
        nargs="?",
        help="pipeline TOML file (optional with --resume: the run's own is used)",
    )
    _add_set(run)
    run.add_argument("--out", type=Path, help="output directory (default runs/<name>-<timestamp>)")
    run.add_argument("--seed", type=int, help="override pipeline.seed")
    run.add_argument(
        "--resume",
        type=Path,
        metavar="DIR",
        help="continue the run whose output directory is DIR from its last checkpoint",
    )
    run.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        help="no progress on stderr (neither the terminal's status line nor, elsewhere, the "
        "line per stage and iteration); warnings still in full at the end",
    )

    val = sub.add_parser("validate", help="check a pipeline and its scene without running it")
    val.add_argument("pipeline", type=Path)
    _add_set(val)

    abl = sub.add_parser("ablate", help="run a study: every variant x seed, then a comparison table")
    abl.add_argument("study", type=Path, help="study TOML file")
    abl.add_argument("--out", type=Path, required=True, help="study directory (reused to resume)")
    abl.add_argument(
        "--executor",
        choices=["local", "ray"],
        default="local",
        help="local processes (default) or a Ray cluster",
    )
    abl.add_argument("--workers", type=int, default=None, help="parallel runs (default: number of CPUs)")
    _add_address(abl)

    ver = sub.add_parser("verify", help="independent coverage and collision estimates for a region set")
    ver.add_argument("regions", type=Path, help="regions.yaml (ours or Drake's)")
    ver.add_argument(
        "--pipeline", type=Path, required=True, help="the pipeline whose scene the regions cover"
    )
    _add_set(ver)
    ver.add_argument("--json", action="store_true", help="print JSON instead of a table")
    ver.add_argument("--samples", type=int, default=10000, help="free samples for coverage (default 10000)")
    ver.add_argument(
        "--region-samples", type=int, default=1000, help="samples inside each region (default 1000)"
    )
    ver.add_argument("--confidence", type=float, default=0.95, help="confidence level (default 0.95)")
    ver.add_argument("--seed", type=int, default=0, help="seed of the verification samples (default 0)")
    ver.add_argument(
        "--checker",
        choices=["exact", "run"],
        default="exact",
        help="exact (default): the exact geometry, i.e. the exact counterpart of a conservative "
        "visibility checker (spheres -> drake); run: the pipeline's own checker",
    )

    _add_plan(sub)

    plg = sub.add_parser("plugins", help="list every backend per stage with its parameters and origin")
    plg.add_argument("--json", action="store_true", help="print JSON instead of text")
    return p


def _add_address(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--address",
        metavar="HOST:PORT",
        default=None,
        help="the Ray cluster of --executor ray (default: RAY_ADDRESS, else a Ray "
        "started on this machine); docs/cluster.md",
    )


def _add_plan(sub) -> None:
    pl = sub.add_parser("plan", help="a trajectory through a region set (Drake's GcsTrajectoryOptimization)")
    pl.add_argument("regions", type=Path, help="regions.yaml (ours or Drake's)")
    pl.add_argument("--pipeline", type=Path, required=True, help="the pipeline whose scene the regions cover")
    _add_set(pl)
    for end in ("start", "goal"):
        pl.add_argument(
            f"--{end}",
            required=True,
            metavar="Q",
            help="a configuration: comma list, or a name from the pipeline's sampler.seeds_file",
        )
    pl.add_argument("--out", type=Path, help="trajectory CSV (default: plan.csv beside REGIONS)")
    pl.add_argument("--order", type=int, default=1, help="Bezier order of each segment (default 1)")
    pl.add_argument(
        "--check-step",
        type=float,
        default=0.005,
        help="dense check spacing, as a share of the box diagonal (default 0.005)",
    )
    pl.add_argument(
        "--max-rounded-paths",
        type=int,
        default=10,
        help="GCS: paths rounded from the convex relaxation (default 10)",
    )
    pl.add_argument(
        "--margin",
        type=float,
        default=1e-4,
        help="plan in regions shrunk by this share of the box diagonal (default 1e-4)",
    )


def _add_set(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a pipeline key, e.g. --set clique_cover.backend=greedy (repeatable)",
    )


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.WARNING if args.verbose else logging.ERROR,
        format="vcc: %(levelname)s: %(message)s",
    )
    _show_progress_log(not getattr(args, "quiet", False))
    try:
        if args.command == "run":
            return _run(args)
        if args.command == "validate":
            return _validate(args)
        if args.command == "verify":
            return _verify(args)
        if args.command == "plan":
            from .plan import cli_main as plan_main

            return plan_main(args)
        if args.command == "ablate":
            from .study import main as ablate_main

            return ablate_main(args)
        return _plugins(args)
    except InputError as exc:
        print(f"vcc: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except VccError as exc:
        print(f"vcc: run failed: {exc}", file=sys.stderr)
        return EXIT_FAILURE


def _validate(args) -> int:
    from .api import Pipeline

    config = load_pipeline(args.pipeline, args.overrides)
    pipe = Pipeline(config)
    _check_backend_inputs(config, pipe.loaded)
    facts = pipe.describe()
    print(
        f"{args.pipeline}: valid ({config.name}: {facts['dimension']}-D scene "
        f"{config.scene_file}; " + ", ".join(f"{s}={config.stages[s].backend}" for s in STAGES) + ")"
    )
    for line in describe_lines(facts):
        print(line)
    return EXIT_OK


def _check_backend_inputs(config, loaded) -> None:
    """The stage backends' own inputs (e.g. a seeds file), as a run checks them."""
    from .context import RunContext
    from .runner import check_backend_inputs
    from .scenes import instantiate

    ctx = RunContext(config=config, checker=loaded.checker, scene=loaded.scene)
    check_backend_inputs([instantiate(config.stages[s]) for s in STAGES], ctx)


def describe_lines(facts: dict) -> list[str]:
    """``vcc validate``'s report of :meth:`vcc_pipeline.api.Pipeline.describe`'s facts."""
    names = facts["dof_names"] or [f"x{i}" for i in range(facts["dimension"])]
    what = "DOFs" if facts["dof_names"] else "dimensions"
    width = max(len(n) for n in names) if names else 0
    lines = [f"{what} ({len(names)}), with limits:"]
    lines += [
        f"  {n:<{width}}  [{lo:.4g}, {hi:.4g}]" for n, lo, hi in zip(names, facts["lower"], facts["upper"])
    ]
    if facts["links"] is not None:
        lines.append(f"links ({len(facts['links'])}): {', '.join(facts['links'])}")
    parts = []
    if facts["obstacles"] is not None:
        parts.append(f"{facts['obstacles']}")
    if facts["boxes"] is not None:
        parts.append(f"{facts['boxes']} [scene] boxes")
    if parts:
        fixed = " (and the file's fixed links)" if facts["links"] is not None else ""
        lines.append("obstacles: " + ", ".join(parts) + fixed)
    lines.append(
        f"collision-free: {100 * facts['free_fraction']:.1f}% of the box "
        f"({facts['free_samples']} samples, {facts['free_time_s']:.3f} s)"
    )
    if facts.get("free_space_loss") is not None:
        lines.append(
            f"against {facts['exact_view']} (the exact geometry) on the same samples: "
            f"{100 * facts['exact_free_fraction']:.1f}% free; this checker gives up "
            f"{100 * facts['free_space_loss']:.1f}% of that free space, and "
            f"{facts['unsound_samples']} samples it calls free collide"
        )
    rates = [f"{facts['point_checks_per_s']:,.0f} points/s"]
    if facts["segment_checks_per_s"]:
        rates.append(f"{facts['segment_checks_per_s']:,.0f} segments/s")
    if facts["graph_pairs_per_s"]:
        rates.append(
            f"visibility graph {facts['graph_pairs_per_s']:,.0f} pairs/s "
            f"(on {facts['graph_points_timed']} points)"
        )
    lines.append("check rates: " + ", ".join(rates))
    if facts["num_samples"] is not None:
        est = [
            f"{v:.2g} s {what_}"
            for what_, v in (("sampling", facts["sampling_s"]), ("visibility graph", facts["visibility_s"]))
            if v is not None
        ]
        lines.append(
            f"one iteration at K = {facts['num_samples']} ({facts['pairs']:,} pairs): "
            f"about {' + '.join(est) or 'unknown'} (clique cover and inflation not included)"
        )
    return lines


#: keys a resumed run may change: they decide when it stops or where it computes, not what,
#: or they act only after the loop, on the checkpoint's (unpruned) regions. Not
#: ``pipeline.overshoot``: it decides the stopping point and the last iteration's trimming.
RESUMABLE_CHANGES = (
    "pipeline.max_iterations",
    "pipeline.time_limit_s",
    "pipeline.executor",
    "pipeline.address",
    "trace",
    "pipeline.prune",
    "pipeline.prune_holdout",
    "pipeline.bridge",
    "pipeline.fresh_coverage_samples",
)


def _flatten(d: dict, prefix: str = "") -> dict[str, object]:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def _resume_config(args):
    """The configuration and state of the run in ``args.resume``."""
    data, state = load_run_state(args.resume)  # state None: killed before its first checkpoint
    source = Path(data["source"]) if data.get("source") else None
    if args.pipeline is not None:
        config = load_pipeline(args.pipeline, args.overrides, seed=args.seed)
    else:
        config = load_pipeline_data(data["pipeline"], source, args.overrides, seed=args.seed)
    # the checkpoint's pipeline re-validated: keys added since it was written take their defaults
    before = _flatten(load_pipeline_data(data["pipeline"], source, []).resolved())
    after = _flatten(config.resolved())
    changed = sorted(
        k
        for k in before.keys() | after.keys()
        if before.get(k) != after.get(k) and not k.startswith(RESUMABLE_CHANGES)
    )
    if changed:
        raise ConfigError(
            "a resumed run must keep its pipeline, or its regions would not be those of one "
            f"run; changed: {', '.join(changed)}",
            file=args.pipeline or args.resume / (RUN_START if state is None else CHECKPOINT),
            key=changed[0],
            allowed=", ".join(RESUMABLE_CHANGES) + " may change",
        )
    return config, state, data["run_id"]


class _Interrupts:
    """SIGINT / SIGTERM stop the run within ``grace_s`` seconds.

    The first signal raises KeyboardInterrupt in the main thread: the runner stops and
    writes everything with ``terminated_by = "interrupted"``. A stage busy in native code
    (a long solver call) cannot see that exception; a watchdog thread, woken through
    ``signal.set_wakeup_fd``, then waits ``grace_s``, writes the interrupted summary
    from the last checkpoint and ends the process.
    """

    def __init__(self, out: Path, grace_s: float = 3.0) -> None:
        self.out = out
        self.grace_s = grace_s
        self.done = threading.Event()

    def __enter__(self):
        self._previous = {sig: signal.signal(sig, self._handler) for sig in (signal.SIGINT, signal.SIGTERM)}
        self._rsock, self._wsock = socket.socketpair()
        self._wsock.setblocking(False)
        self._old_fd = signal.set_wakeup_fd(self._wsock.fileno(), warn_on_full_buffer=False)
        threading.Thread(target=self._watch, daemon=True).start()
        return self

    def __exit__(self, *exc):
        self.done.set()
        signal.set_wakeup_fd(self._old_fd)
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._wsock.close()
        return False

    def _handler(self, signum, frame):
        if not self.done.is_set():
            raise KeyboardInterrupt

    def _watch(self) -> None:
        wanted = {int(signal.SIGINT), int(signal.SIGTERM)}
        while not self.done.is_set():
            try:
                data = self._rsock.recv(64)
            except OSError:
                return
            if not data:
                return
            if wanted & set(data):
                break
        if self.done.wait(self.grace_s):
            return
        written = write_interrupted_summary(self.out)
        print(
            "\nvcc: interrupted while a stage was running; "
            + (
                f"results of the last finished iteration are in {self.out}"
                if written
                else "no iteration had finished, nothing to keep"
            ),
            file=sys.stderr,
            flush=True,
        )
        os._exit(EXIT_FAILURE)


def _run(args) -> int:
    state = None
    if args.resume is not None:
        if args.out is not None and args.out.resolve() != args.resume.resolve():
            raise InputError("--resume DIR continues in DIR; do not give --out as well")
        config, state, run_id = _resume_config(args)
        out = args.resume
    elif args.pipeline is None:
        raise InputError("vcc run needs a PIPELINE file (or --resume DIR)")
    else:
        config = load_pipeline(args.pipeline, args.overrides, seed=args.seed)
        out = args.out or Path("runs") / f"{config.name}-{time.strftime('%Y%m%d-%H%M%S')}"
        run_id = out.name
        start_run_dir(out, config, run_id)  # before any work: a kill from here on resumes
    loaded = load(config)
    writer = ResultsWriter(out, state.records if state else None)
    try:
        with _Interrupts(out):
            shown = [] if args.quiet else _progress_observers(args.verbose)
            result = Run(
                config,
                [*shown, writer],
                checker=loaded.checker,
                scene=loaded.scene,
                run_id=run_id,
                resume=state,
            ).execute()
    except InputError:
        raise  # a backend's own input (e.g. a seeds file), checked before the run: exit 2
    except VccError as exc:
        print(f"vcc: run failed: {exc}\nvcc: what was computed is in {out}", file=sys.stderr)
        return EXIT_FAILURE
    except Exception as exc:
        print(
            f"vcc: run failed: {type(exc).__name__}: {exc}\nvcc: what was computed is in {out}",
            file=sys.stderr,
        )
        return EXIT_FAILURE
    _print_warnings(result.warnings)
    print(closing_line(config, result, out))
    if result.terminated_by == "interrupted":
        print(f"vcc: interrupted; continue with: vcc run --resume {out}", file=sys.stderr)
        return EXIT_FAILURE
    return EXIT_OK


class _StderrHandler(logging.Handler):
    """Writes to the ``sys.stderr`` of the moment (tests swap it between calls)."""

    def emit(self, record: logging.LogRecord) -> None:
        sys.stderr.write(self.format(record) + "\n")
        sys.stderr.flush()


def _show_progress_log(show: bool) -> None:
    """Messages on long work outside a run's stages (the first sphere fit of a robot's
    meshes, logged to ``PROGRESS_LOGGER`` at INFO) on stderr, as ``vcc: MESSAGE``,
    unless ``--quiet``."""
    log = logging.getLogger(PROGRESS_LOGGER)
    if not any(isinstance(h, _StderrHandler) for h in log.handlers):
        handler = _StderrHandler()
        handler.setFormatter(logging.Formatter("vcc: %(message)s"))
        log.addHandler(handler)
    log.setLevel(logging.INFO if show else logging.WARNING)
    log.propagate = False


def _progress_observers(verbose: bool) -> list:
    """The live status line on a terminal; one line per stage and iteration elsewhere
    (a file, a CI log); both on stderr, with the run's warnings as they happen."""
    display = ProgressDisplay(show_warnings=not verbose)
    return [display] if display.enabled else [display, ProgressLines()]


def closing_line(config, result, out: Path) -> str:
    """The line ``vcc run`` ends with: regions, coverage, why it stopped, warnings, the
    final collision check (with the ``vcc verify`` command) and the output folder."""
    cov = result.coverage
    cov_text = "n/a" if cov is None else f"{cov.fraction:.3f} (lower bound {cov.lower_bound:.3f})"
    text = (
        f"{config.name}: {len(result.regions)} regions, coverage {cov_text}, "
        f"alpha {config.coverage_threshold}, {result.iterations} iterations, "
        f"{result.wall_time_s:.1f} s, stopped by {result.terminated_by}; "
        f"{len(result.warnings)} warnings; "
    )
    check = result.final_check
    if check is not None and check["num_regions"]:
        pipeline = config.source if config.source is not None else "PIPELINE"
        text += (
            f"{check['regions_in_collision']} of {check['num_regions']} regions had sampled "
            f"collisions in the final check ({check['samples_per_region']} samples each; "
            f"vcc verify {out / 'regions.yaml'} --pipeline {pipeline} checks more); "
        )
    return text + f"results in {out}" + stopped_short_text(result.analysis, config.coverage_threshold)


def _print_warnings(warnings) -> None:
    """Every warning of the run, in full, on stderr (short forms were shown live)."""
    if not warnings:
        return
    print(f"vcc: {len(warnings)} warnings in this run:", file=sys.stderr)
    for w in warnings:
        print(f"  iteration {w.iteration + 1}, {w.stage} ({w.backend}): {w.message}", file=sys.stderr)


def _verify(args) -> int:
    from .results import load_regions_yaml
    from .verify import VerifyOptions, coverage_sampler, verify_checker, verify_regions

    if args.samples < 1 or args.region_samples < 1 or not 0 < args.confidence < 1:
        raise InputError("--samples and --region-samples must be >= 1 and 0 < --confidence < 1")
    config = load_pipeline(args.pipeline, args.overrides)
    checker, checker_name = verify_checker(config, load_scene_object(config), args.checker)
    try:
        regions = load_regions_yaml(args.regions)
    except FileNotFoundError:
        raise InputError(f"{args.regions}: regions file not found") from None
    except Exception as exc:
        raise InputError(f"{args.regions}: not a regions file ({type(exc).__name__}: {exc})") from None
    report = verify_regions(
        regions,
        coverage_sampler(config, checker, checker_name),
        VerifyOptions(args.samples, args.region_samples, args.confidence, args.seed),
        collision_checker=checker,
    )
    report["regions_file"] = str(args.regions)
    report["pipeline"] = str(args.pipeline)
    report["checker"] = checker_name
    report["run_checker"] = config.stages["visibility"].backend
    if args.json:
        print(json.dumps(report, indent=2))
        return EXIT_OK
    lo, hi = report["coverage_ci"]
    pct = round(100 * report["confidence"])
    print(f"{args.regions}: {report['num_regions']} regions on the scene of {args.pipeline}")
    print(f"checker: {checker_text(report['checker'], report['run_checker'])}")
    print(
        f"coverage of C-free: {report['coverage']:.4f} ({pct}% interval {lo:.4f} - {hi:.4f}, "
        f"{report['coverage_samples']} free samples)"
    )
    print(f"{'region':<16} {'in collision':>12} {f'{pct}% upper':>10} {'samples':>8}")
    for row in report["regions"]:
        if row["collision_fraction"] is None:
            print(f"{row['name']:<16} {'-':>12} {'-':>10} {0:>8}  {row['problem']}")
            continue
        print(
            f"{row['name']:<16} {row['collision_fraction']:>12.4f} "
            f"{row['collision_upper_bound']:>10.4f} {row['samples']:>8}"
        )
    print(f"regions with sampled collisions: {report['regions_in_collision']} of {report['num_regions']}")
    return EXIT_OK


def checker_text(checker: str, run_checker: str) -> str:
    """``drake (the exact counterpart of the pipeline's spheres; --checker run uses spheres)``."""
    if checker == run_checker:
        return f"{checker} (the pipeline's visibility checker)"
    return (
        f"{checker} (the exact counterpart of the pipeline's {run_checker}; --checker run uses {run_checker})"
    )


def _plugins(args) -> int:
    registry = load_registry()
    rows = describe(registry)
    if args.json:
        print(json.dumps(rows, indent=2))
        return EXIT_OK
    for stage in ALL_STAGES:
        print(f"[{stage}]")
        entries = registry.by_stage(stage)
        if not entries:
            print("  (no backend installed)")
        for rb in entries:
            _print_backend(rb)
        print()
    print("[trace]")
    if not registry.tracers:
        print("  (no tracer installed)")
    for name in sorted(registry.tracers):
        rt = registry.tracers[name]
        print(f"  {name}  -- {rt.spec.description}")
        print(f"      origin: {rt.origin}")
        for prm in describe_params(rt.spec.params):
            default = "(required)" if prm.required else f"= {prm.default!r}"
            bounds = f" [{prm.bounds}]" if prm.bounds else ""
            print(f"      {prm.name}: {prm.type} {default}{bounds}  {prm.help}")
    print()
    for b in registry.broken:
        print(f"plugin {b.entry_point} from {b.distribution} failed to load: {b.error}", file=sys.stderr)
    for bad in registry.invalid.values():
        print(f"vcc: error: {bad.message()}", file=sys.stderr)
    return EXIT_FAILURE if registry.invalid else EXIT_OK


def _print_backend(rb) -> None:
    spec = rb.spec
    extra = ""
    if spec.suffixes:
        extra += f"  default for: {', '.join(spec.suffixes)}"
    if spec.requires:
        extra += f"  requires: {describe_capabilities(spec.requires)}"
    if spec.provides:
        extra += f"  provides: {describe_capabilities(spec.provides)}"
    print(f"  {spec.name}  -- {spec.description}")
    print(f"      origin: {rb.origin}{extra}")
    label = "scene." if spec.stage == SCENE_STAGE else ""
    for prm in describe_params(spec.params):
        default = "(required)" if prm.required else f"= {prm.default!r}"
        bounds = f" [{prm.bounds}]" if prm.bounds else ""
        print(f"      {label}{prm.name}: {prm.type} {default}{bounds}  {prm.help}")


if __name__ == "__main__":
    sys.exit(main())
