"""Reliability: kill -9 and resume, SIGINT/SIGTERM, stuck stages, faults in stages."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import types
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import pytest
import yaml

from vcc_pipeline import Backend, Region, StageError, hookimpl, param
from vcc_pipeline.capabilities import ConvexObstacles
from vcc_pipeline.config import load_pipeline
from vcc_pipeline.registry import load_registry
from vcc_pipeline.runner import Run

ROOT = Path(__file__).resolve().parents[1]
VCC = Path(sys.executable).parent / "vcc"
VILLAGE = (ROOT / "pipelines" / "village.toml", ["--set", "pipeline.coverage_threshold=0.75"])
FLIPPER = (
    ROOT / "pipelines" / "flipper3.toml",
    [
        "--set",
        "sampler.num_samples=80",
        "--set",
        "clique_cover.min_clique_size=5",
        "--set",
        "pipeline.coverage_threshold=0.97",
        "--set",
        "coverage.num_samples=2000",
        "--set",
        "inflator.num_workers=2",
    ],
)


def _start(pipeline, extra, out, env=None):
    return subprocess.Popen(
        [str(VCC), "run", str(pipeline), *extra, "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )


def _finished_iterations(out: Path) -> int:
    try:
        return len(json.loads((out / "checkpoint.json").read_text())["records"])
    except (OSError, ValueError):
        return 0


def _wait_for(out, proc, iterations, timeout=120):
    deadline = time.monotonic() + timeout
    while _finished_iterations(out) < iterations:
        assert proc.poll() is None, f"run ended early: {proc.communicate()}"
        assert time.monotonic() < deadline, "no checkpoint in time"
        time.sleep(0.02)


def _children(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True)
    return [int(x) for x in out.stdout.split()]


def _assert_gone(pids: list[int], timeout: float = 10.0) -> None:
    deadline = time.monotonic() + timeout
    alive = pids
    while alive and time.monotonic() < deadline:
        time.sleep(0.2)
        alive = [
            p
            for p in alive
            if Path(f"/proc/{p}").exists() and "zombie" not in Path(f"/proc/{p}/status").read_text().lower()
        ]
    assert not alive, f"orphaned processes still running: {alive}"


@pytest.mark.parametrize("case", [VILLAGE, FLIPPER], ids=["polytope", "drake"])
def test_kill9_then_resume_equals_uninterrupted(case, tmp_path):
    pipeline, extra = case
    ref = tmp_path / "ref"
    done = subprocess.run(
        [str(VCC), "run", str(pipeline), *extra, "--out", str(ref)], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    reference = json.loads((ref / "summary.json").read_text())
    assert reference["iterations"] >= 2, "the case must take several iterations"

    out = tmp_path / "killed"
    proc = _start(pipeline, extra, out)
    _wait_for(out, proc, 1)
    children = _children(proc.pid)
    assert children or pipeline == VILLAGE[0], "the Drake run should have worker processes"
    proc.kill()
    proc.wait()
    _assert_gone(children)  # worker processes do not outlive the killed run
    assert not (out / "summary.json").exists()
    yaml.safe_load((out / "regions.yaml").read_text())  # whole files, never half
    json.loads((out / "checkpoint.json").read_text())
    assert not list(out.glob(".*.tmp"))

    resumed = subprocess.run([str(VCC), "run", "--resume", str(out)], capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    assert (out / "regions.yaml").read_text() == (ref / "regions.yaml").read_text()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["terminated_by"] == "coverage"
    assert summary["iterations"] == reference["iterations"]
    assert summary["coverage"] == reference["coverage"]


def test_sigint_stops_fast_and_keeps_everything(tmp_path):
    pipeline, extra = VILLAGE
    out = tmp_path / "run"
    proc = _start(pipeline, extra, out)
    _wait_for(out, proc, 1)
    kept = _finished_iterations(out)
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert time.monotonic() - t0 < 5
    assert proc.returncode == 1
    assert "vcc run --resume" in err and "Traceback" not in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["terminated_by"] == "interrupted"
    assert summary["iterations"] >= kept
    regions = yaml.safe_load((out / "regions.yaml").read_text())
    assert len(regions) == summary["num_regions"] > 0


STUCK_PLUGIN = '''
import signal, time
from dataclasses import dataclass
from vcc_pipeline import Backend, hookimpl, param
from vcc_pipeline.sampling import draw_free_points

@dataclass(frozen=True)
class P:
    num_samples: int = param(200, "K", ge=1)

class Stuck:
    """Iteration 0 samples normally; later it blocks in 'native code' (signals masked in
    this thread, as a long C++ solver call would keep Python from seeing them)."""
    def __init__(self, params):
        self.params = params
    def sample(self, ctx, regions):
        if ctx.iteration >= 1:
            signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
            time.sleep(60)
        return draw_free_points(ctx.checker, ctx.rng("sampler"), self.params.num_samples, 10**6,
                                regions=regions)[0]

@hookimpl
def vcc_register_backends():
    return [Backend("sampler", "stuck", Stuck, P)]
'''


def test_sigterm_during_a_stuck_stage(tmp_path):
    (tmp_path / "stuck_plugin.py").write_text(STUCK_PLUGIN)
    env = {**os.environ, "PYTHONPATH": str(tmp_path), "VCC_PLUGINS": "stuck_plugin"}
    pipeline, extra = VILLAGE
    out = tmp_path / "run"
    proc = _start(pipeline, [*extra, "--set", "sampler.backend=stuck"], out, env=env)
    _wait_for(out, proc, 1)
    t0 = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert time.monotonic() - t0 < 10
    assert proc.returncode == 1
    assert "interrupted while a stage was running" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["terminated_by"] == "interrupted" and summary["iterations"] == 1
    assert len(yaml.safe_load((out / "regions.yaml").read_text())) == summary["num_regions"] > 0


def test_resume_refuses_a_changed_pipeline(tiny2d, tmp_path, capsys):
    from vcc_pipeline.cli import main

    out = tmp_path / "out"
    assert (
        main(
            [
                "run",
                str(tiny2d),
                "--out",
                str(out),
                "--set",
                "pipeline.max_iterations=1",
                "--set",
                "pipeline.coverage_threshold=1.0",
            ]
        )
        == 0
    )
    capsys.readouterr()
    assert main(["run", "--resume", str(out), "--set", "clique_cover.min_clique_size=9"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"vcc: error: {out / 'checkpoint.json'}: clique_cover.min_clique_size: "), err
    assert (
        "(allowed: pipeline.max_iterations, pipeline.time_limit_s, pipeline.executor, "
        "pipeline.address, trace, pipeline.prune, pipeline.prune_holdout, pipeline.bridge, "
        "pipeline.fresh_coverage_samples may change)"
    ) in err
    assert main(["run", "--resume", str(tmp_path / "nothing")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"vcc: error: {tmp_path / 'nothing' / 'checkpoint.json'}: no checkpoint here"), err
    # the limits may change: continue for one more iteration
    assert main(["run", "--resume", str(out), "--set", "pipeline.max_iterations=2"]) == 0
    assert json.loads((out / "summary.json").read_text())["iterations"] == 2


def test_resume_with_a_changed_prune_equals_a_fresh_run_with_it(tiny2d, tmp_path, capsys):
    """What acts only after the loop (pruning, bridging, the fresh samples) may change on
    resume: the checkpoint holds the unpruned regions, so the resumed run ends as a fresh
    run with the new settings. Overshoot may not: it moves the stopping point."""
    from vcc_pipeline.cli import main

    untrimmed = [str(tiny2d), "--set", "pipeline.trim_last_iteration=false"]  # leaves regions to prune
    runs = {name: tmp_path / name for name in ("none", "greedy", "resumed")}
    none = ["--set", "pipeline.prune=none"]
    greedy = ["--set", "pipeline.prune=greedy", "--set", "pipeline.prune_holdout=2000"]
    greedy += ["--set", "pipeline.fresh_coverage_samples=3000"]
    assert main(["run", *untrimmed, "--out", str(runs["none"]), *none]) == 0
    assert main(["run", *untrimmed, "--out", str(runs["greedy"]), *greedy]) == 0
    assert main(["run", *untrimmed, "--out", str(runs["resumed"]), *none]) == 0
    capsys.readouterr()
    assert main(["run", "--resume", str(runs["resumed"]), *greedy]) == 0

    def result(name):
        summary = json.loads((runs[name] / "summary.json").read_text())
        return summary, yaml.safe_load((runs[name] / "regions.yaml").read_text())

    (s_none, r_none), (s_greedy, r_greedy), (s_res, r_res) = map(result, ("none", "greedy", "resumed"))
    assert s_greedy["prune"]["regions_removed"] > 0 and len(r_greedy) < len(r_none)
    assert r_res == r_greedy  # the same regions, bit for bit (yaml of exact floats)
    assert s_res["prune"] == s_greedy["prune"] and s_res["iterations"] == s_greedy["iterations"]
    assert s_res["fresh_coverage"] == s_greedy["fresh_coverage"]
    assert s_res["fresh_coverage"]["requested_samples"] == 3000
    assert s_res["pipeline"]["pipeline"]["prune"] == "greedy"
    # back to no pruning: the checkpoint's regions again
    assert main(["run", "--resume", str(runs["resumed"]), *none]) == 0
    assert result("resumed")[1] == r_none
    capsys.readouterr()
    assert main(["run", "--resume", str(runs["resumed"]), "--set", "pipeline.overshoot=0.05"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"vcc: error: {runs['resumed'] / 'checkpoint.json'}: pipeline.overshoot: "), err
    assert "changed: pipeline.overshoot" in err and "pipeline.prune, pipeline.prune_holdout" in err


# -- faults in stages, injected through plugins -------------------------------------------
@dataclass(frozen=True)
class FaultParams:
    fault: Literal["raise_first", "non_finite", "miss_seed", "unbounded", "transient"] = param(
        "non_finite", ""
    )


class FaultyInflator:
    """The real iris inflator, with one injected fault in the first iteration."""

    def __init__(self, params):
        from vcc_polytope.iris import IrisInflator, IrisParams

        self.fault = params.fault
        self.inner = IrisInflator(IrisParams())
        self.first = {}
        self.calls = 0

    def inflate(self, ctx, ellipsoids, points, regions):
        self.calls += 1
        if ctx.iteration > 0:
            return self.inner.inflate(ctx, ellipsoids, points, regions)
        first = self.first.setdefault(ctx.iteration, ellipsoids[0].center.tobytes())
        if self.fault == "raise_first" and any(e.center.tobytes() == first for e in ellipsoids):
            raise RuntimeError("solver failed")
        if self.fault == "transient" and self.calls == 1:
            raise RuntimeError("transient failure")
        out = self.inner.inflate(ctx, ellipsoids, points, regions)
        if self.fault == "non_finite":
            out[0] = Region(out[0].A * np.nan, out[0].b, out[0].seed, out[0].iteration)
        elif self.fault == "miss_seed":
            out[0] = Region(out[0].A, out[0].b - 1e3, out[0].seed, out[0].iteration)
        elif self.fault == "unbounded":
            r = out[0]
            keep = r.A[:, 0] <= 0  # no row bounds x0 from above
            out[0] = Region(r.A[keep], r.b[keep], r.seed, r.iteration)
        return out


@dataclass(frozen=True)
class BadSamplerParams:
    num_samples: int = param(100, "K")


class BadSampler:
    def __init__(self, params):
        pass

    def sample(self, ctx, regions):
        return np.zeros((5, ctx.dimension + 1))


def _fault_registry():
    mod = types.SimpleNamespace()

    @hookimpl
    def vcc_register_backends():
        return [
            Backend("inflator", "faulty", FaultyInflator, FaultParams, requires=(ConvexObstacles,)),
            Backend("sampler", "bad", BadSampler, BadSamplerParams),
        ]

    mod.vcc_register_backends = vcc_register_backends
    return load_registry([(mod, "fault-injector 0.0")])


@pytest.mark.parametrize(
    "fault, needle",
    [
        (
            "raise_first",
            "clique 0 skipped: backend 'faulty' (fault-injector 0.0) raised RuntimeError: solver failed",
        ),
        (
            "non_finite",
            "region 0 dropped: the region from backend 'faulty' (fault-injector 0.0) has non-finite A or b",
        ),
        ("miss_seed", "does not contain its seed"),
        ("unbounded", "is unbounded"),
        ("transient", "retrying clique by clique"),
    ],
)
def test_stage_faults_are_recorded_and_the_run_goes_on(tiny2d, fault, needle):
    cfg = load_pipeline(
        tiny2d, ["inflator.backend=faulty", f"inflator.fault={fault}"], registry=_fault_registry()
    )
    result = Run(cfg).execute()
    assert result.terminated_by == "coverage"
    messages = [w.message for w in result.warnings]
    assert any(needle in m for m in messages), messages
    assert all(
        w.stage == "inflator" and w.backend == "faulty" for w in result.warnings if "faulty" in w.message
    )
    for r in result.regions:
        assert np.all(np.isfinite(r.A)) and np.all(r.A @ r.seed <= r.b + 1e-9)


def test_contract_breach_in_a_batch_names_the_plugin(tiny2d):
    cfg = load_pipeline(tiny2d, ["sampler.backend=bad"], registry=_fault_registry())
    with pytest.raises(StageError, match=r"sampler.*'bad'.*fault-injector 0.0"):
        Run(cfg).execute()


def test_worker_death_is_survived(tmp_path):
    """A Drake inflation worker killed mid-run: the pool is rebuilt and the cliques redone."""
    from vcc_drake.inflators import IrisNpInflator, IrisNpParams
    from vcc_pipeline.context import RunContext
    from vcc_pipeline.scenes import load_checker

    pipeline, extra = FLIPPER
    cfg = load_pipeline(pipeline, [e for e in extra if e != "--set"])
    ctx = RunContext(cfg, load_checker(cfg))
    points = cfg.stages["sampler"].instantiate().sample(ctx, [])
    graph = ctx.checker.visibility_graph(points)
    cliques = cfg.stages["clique_cover"].instantiate().cover(ctx, graph, points)
    ellipsoids = cfg.stages["ellipsoid"].instantiate().fit(ctx, points, cliques)[:4]
    inflator = IrisNpInflator(IrisNpParams(num_workers=2))
    try:
        expected = inflator.inflate(ctx, ellipsoids, points, [])
        pool = inflator._pool.running
        victim = next(iter(pool._processes.values()))
        victim.kill()
        victim.join()
        again = inflator.inflate(ctx, ellipsoids, points, [])
    finally:
        inflator.close()
    assert [r.b.tolist() for r in again] == [r.b.tolist() for r in expected]
    assert any("worker process died" in w.message for w in ctx.warnings)
