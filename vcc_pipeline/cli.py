"""The ``vcc`` command line.

Exit status: 0 done; 2 invalid input (message on stderr); 1 failure during the run
(or the run was interrupted; what was computed is written all the same).
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import sys
import time
from pathlib import Path

from . import __version__
from .backends import STAGES
from .config import load_pipeline
from .errors import InputError, VccError
from .observers import ProgressDisplay
from .params import describe_params
from .registry import describe, load_registry
from .results import ResultsWriter
from .runner import Run, load_checker

EXIT_OK, EXIT_FAILURE, EXIT_INPUT = 0, 1, 2


class _ArgumentParser(argparse.ArgumentParser):
    def error(self, message: str):  # argparse's usage errors are input errors: exit 2
        self.print_usage(sys.stderr)
        self.exit(EXIT_INPUT, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    p = _ArgumentParser(prog="vcc", description="Cover C-free with few convex sets (Visibility Clique Cover).")
    p.add_argument("--version", action="version", version=f"vcc-pipeline {__version__}")
    p.add_argument("-v", "--verbose", action="store_true", help="log every warning as it happens")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_ArgumentParser)

    run = sub.add_parser("run", help="run a pipeline")
    run.add_argument("pipeline", type=Path, help="pipeline TOML file")
    _add_set(run)
    run.add_argument("--out", type=Path, help="output directory (default runs/<name>-<timestamp>)")
    run.add_argument("--seed", type=int, help="override pipeline.seed")

    val = sub.add_parser("validate", help="check a pipeline and its scene without running it")
    val.add_argument("pipeline", type=Path)
    _add_set(val)

    plg = sub.add_parser("plugins", help="list every backend per stage with its parameters and origin")
    plg.add_argument("--json", action="store_true", help="print JSON instead of text")
    return p


def _add_set(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
        help="override a pipeline key, e.g. --set clique_cover.backend=greedy (repeatable)",
    )


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.WARNING if args.verbose else logging.ERROR,
        format="vcc: %(levelname)s: %(message)s",
    )
    try:
        if args.command == "run":
            return _run(args)
        if args.command == "validate":
            return _validate(args)
        return _plugins(args)
    except InputError as exc:
        print(f"vcc: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except VccError as exc:
        print(f"vcc: run failed: {exc}", file=sys.stderr)
        return EXIT_FAILURE


def _validate(args) -> int:
    config = load_pipeline(args.pipeline, args.overrides)
    checker = load_checker(config)
    print(
        f"{args.pipeline}: valid ({config.name}: {checker.dimension}-D scene "
        f"{config.scene_file}; "
        + ", ".join(f"{s}={config.stages[s].backend}" for s in STAGES)
        + ")"
    )
    return EXIT_OK


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def _run(args) -> int:
    config = load_pipeline(args.pipeline, args.overrides, seed=args.seed)
    checker = load_checker(config)
    out = args.out or Path("runs") / f"{config.name}-{time.strftime('%Y%m%d-%H%M%S')}"
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        run = Run(config, [ProgressDisplay(), ResultsWriter(out)], checker=checker, run_id=out.name)
        result = run.execute()
    except VccError as exc:
        print(f"vcc: run failed: {exc}\nvcc: what was computed is in {out}", file=sys.stderr)
        return EXIT_FAILURE
    except Exception as exc:
        print(
            f"vcc: run failed: {type(exc).__name__}: {exc}\nvcc: what was computed is in {out}",
            file=sys.stderr,
        )
        return EXIT_FAILURE
    finally:
        signal.signal(signal.SIGTERM, previous)
    cov = result.coverage
    cov_text = "n/a" if cov is None else f"{cov.fraction:.3f} (lower bound {cov.lower_bound:.3f})"
    print(
        f"{config.name}: {len(result.regions)} regions, coverage {cov_text}, "
        f"alpha {config.coverage_threshold}, {result.iterations} iterations, "
        f"{result.wall_time_s:.1f} s, stopped by {result.terminated_by}; "
        f"{len(result.warnings)} warnings; results in {out}"
    )
    return EXIT_OK if result.terminated_by != "interrupted" else EXIT_FAILURE


def _plugins(args) -> int:
    registry = load_registry()
    rows = describe(registry)
    if args.json:
        print(json.dumps(rows, indent=2))
        return EXIT_OK
    for stage in STAGES:
        print(f"[{stage}]")
        entries = registry.by_stage(stage)
        if not entries:
            print("  (no backend installed)")
        for rb in entries:
            spec = rb.spec
            extra = ""
            if spec.requires:
                extra += f"  requires: {', '.join(sorted(spec.requires))}"
            if spec.provides:
                extra += f"  provides: {', '.join(sorted(spec.provides))}"
            print(f"  {spec.name}  -- {spec.description}")
            print(f"      origin: {rb.origin}{extra}")
            for label, schema in (("", spec.params), ("scene.", spec.scene_params)):
                for prm in describe_params(schema):
                    default = "(required)" if prm.required else f"= {prm.default!r}"
                    bounds = f" [{prm.bounds}]" if prm.bounds else ""
                    print(f"      {label}{prm.name}: {prm.type} {default}{bounds}  {prm.help}")
        print()
    for b in registry.broken:
        print(f"plugin {b.entry_point} from {b.distribution} failed to load: {b.error}", file=sys.stderr)
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
