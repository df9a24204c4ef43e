"""``vcc ablate --executor ray`` against a real local Ray cluster (``ray start --head``).

The cluster is started once for this module, bound to 127.0.0.1 with 2 CPUs, its own
temporary folder, a free port and a token of its own, and stopped at teardown (its own
processes only: ``ray stop`` would stop every Ray on the machine). Each study's regions
are compared with those of the local executor.
"""

from __future__ import annotations

import importlib.util
import io
import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

from vcc_pipeline.cli import main as vcc
from vcc_pipeline.study import load_study, run_study

from .conftest import PIPELINE_2D, SCENE_2D, write

if importlib.util.find_spec("ray") is None:  # `make install` installs it; CI must run these
    if os.environ.get("CI"):
        raise RuntimeError("Ray is not installed: `make install` installs vcc-pipeline[all] with ray")
    pytest.skip("ray is not installed (pip install 'vcc-pipeline[ray]')", allow_module_level=True)

BIN = Path(sys.executable).parent
STUDY = """
base = "pipeline.toml"
seeds = [0, 1]
[set]
"pipeline.coverage_threshold" = 0.99
[grid]
"sampler.num_samples" = [60, 120]
"""
RUNS = ["num_samples=120-seed0", "num_samples=120-seed1", "num_samples=60-seed0", "num_samples=60-seed1"]
#: what a worker process is called while it runs one of our tasks
TASK_TITLE = "ray::_execute_collect_warm"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class Cluster:
    address: str
    env: dict[str, str]
    session: int  # the session (and process group) of every process of the cluster
    startup_s: float

    def processes(self) -> dict[int, str]:
        """pid -> command line of the cluster's live processes."""
        out = {}
        for proc in Path("/proc").iterdir():
            if not proc.name.isdigit():
                continue
            try:
                if os.getsid(int(proc.name)) != self.session:
                    continue
                stat = (proc / "stat").read_text().rsplit(")", 1)[1].split()
                if stat[0] != "Z":
                    out[int(proc.name)] = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode()
            except (OSError, ProcessLookupError, IndexError):
                continue
        return out


def _stop(session: int) -> None:
    for sig, wait_s in ((signal.SIGTERM, 3.0), (signal.SIGKILL, 10.0)):  # a throwaway cluster
        try:
            os.killpg(session, sig)
        except ProcessLookupError:
            return
        deadline = time.monotonic() + wait_s
        while time.monotonic() < deadline:
            try:
                os.killpg(session, 0)
            except ProcessLookupError:
                return
            time.sleep(0.1)


@pytest.fixture(scope="module")
def cluster():
    tmp = Path(tempfile.mkdtemp(prefix="vccray-", dir="/tmp"))  # short: Ray's socket paths
    port = _free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_")}
    # a token of this cluster's own; and node addresses on the loopback interface
    env.update(
        RAY_AUTH_TOKEN=secrets.token_hex(32),
        RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER="0",
        RAY_USAGE_STATS_ENABLED="0",
        OMP_NUM_THREADS="1",
    )
    t0 = time.monotonic()
    start = subprocess.Popen(
        [
            str(BIN / "ray"),
            "start",
            "--head",
            "--node-ip-address",
            "127.0.0.1",
            "--num-cpus",
            "2",
            "--temp-dir",
            str(tmp),
            "--port",
            str(port),
            "--include-dashboard",
            "false",
            "--disable-usage-stats",
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        log, _ = start.communicate(timeout=180)
    except subprocess.TimeoutExpired:
        _stop(start.pid)
        raise
    c = Cluster(f"127.0.0.1:{port}", env, start.pid, time.monotonic() - t0)
    try:
        assert start.returncode == 0 and "Ray runtime started" in log, log
        print(f"\nray start --head: {c.startup_s:.1f} s")
        yield c
    finally:
        _stop(c.session)
        left = c.processes()
        shutil.rmtree(tmp, ignore_errors=True)
        assert not left, f"cluster processes still running: {left}"


@pytest.fixture(scope="module")
def study_dir(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("study")
    write(d / "scene.toml", SCENE_2D)
    write(d / "pipeline.toml", PIPELINE_2D)
    write(d / "study.toml", STUDY)
    return d


@pytest.fixture(scope="module")
def local_regions(study_dir) -> dict[str, str]:
    """Every run's regions.yaml from the local executor."""
    out = study_dir / "local"
    result = run_study(load_study(study_dir / "study.toml"), out, workers=2, stream=io.StringIO())
    assert sorted(result.ran) == RUNS and not result.failed
    return _regions(out)


def _regions(out: Path) -> dict[str, str]:
    return {
        p.name: (p / "regions.yaml").read_text()
        for p in sorted((out / "runs").iterdir())
        if not p.name.startswith(".")
    }


def _ablate(cluster: Cluster, study_dir: Path, out: Path, *extra: str, env=None) -> subprocess.Popen:
    return subprocess.Popen(
        [
            str(BIN / "vcc"),
            "ablate",
            str(study_dir / "study.toml"),
            "--out",
            str(out),
            "--executor",
            "ray",
            *extra,
        ],
        env=env or cluster.env,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )


def test_study_on_the_cluster_equals_the_local_executor(cluster, study_dir, local_regions):
    out = study_dir / "ray"
    t0 = time.monotonic()
    proc = _ablate(cluster, study_dir, out, "--address", cluster.address)
    _, err = proc.communicate(timeout=300)
    print(f"study of 4 runs on the cluster: {time.monotonic() - t0:.1f} s")
    assert proc.returncode == 0, err
    assert "4 runs; 0 finished earlier, 4 to run (ray executor" in err and "FAILED" not in err, err
    assert _regions(out) == local_regions
    traced = load_study(study_dir / "study.toml").traced
    for name in RUNS:  # every output came back to the driver's folder
        summary = json.loads((out / "runs" / name / "summary.json").read_text())
        assert summary["terminated_by"] == "coverage" and summary["run_id"] == name
        assert (out / "runs" / name / "checkpoint.json").is_file()
        assert (out / "runs" / name / "trace.rrd").is_file() == traced
    assert not [p for p in (out / "runs").iterdir() if p.name.startswith(".")]


def test_a_killed_worker_is_retried(cluster, study_dir, local_regions):
    out = study_dir / "worker-killed"
    proc = _ablate(cluster, study_dir, out, "--address", cluster.address)
    deadline = time.monotonic() + 120
    killed = None
    while killed is None:
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        busy = [pid for pid, cmd in cluster.processes().items() if cmd.startswith(TASK_TITLE)]
        if busy:
            killed = busy[0]
            os.kill(killed, signal.SIGKILL)
        time.sleep(0.01)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    assert "FAILED" not in err and err.count("regions, coverage") == 4, err
    assert _regions(out) == local_regions
    assert killed not in cluster.processes()


def _written_runs(out: Path) -> set[str]:
    """Runs whose folder the driver has put in place (not its hidden temporary folders,
    which a kill can leave half-written)."""
    return {p.parent.name for p in (out / "runs").glob("*/summary.json") if not p.parent.name.startswith(".")}


def test_a_killed_driver_resumes_with_the_missing_runs(cluster, study_dir, local_regions):
    out = study_dir / "driver-killed"
    env = {**cluster.env, "RAY_ADDRESS": cluster.address}  # RAY_ADDRESS is honoured
    proc = _ablate(cluster, study_dir, out, env=env)
    deadline = time.monotonic() + 120
    while not _written_runs(out):
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.005)
    proc.kill()
    proc.communicate()
    kept = _written_runs(out)
    assert 1 <= len(kept) < 4, kept

    again = _ablate(cluster, study_dir, out, env=env)
    _, err = again.communicate(timeout=300)
    assert again.returncode == 0, err
    assert f"4 runs; {len(kept)} finished earlier, {4 - len(kept)} to run" in err, err
    assert all(f"skip {name}: finished earlier" in err for name in kept), err
    assert err.count("regions, coverage") == 4 - len(kept), err
    assert _regions(out) == local_regions


def test_an_unreachable_cluster_is_one_error_and_loses_nothing(study_dir, local_regions, capsys):
    out = study_dir / "unreachable"
    shutil.copytree(study_dir / "local", out)
    shutil.rmtree(out / "runs" / RUNS[0])  # one run to do
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    address = f"127.0.0.1:{_free_port()}"
    t0 = time.monotonic()
    assert (
        vcc(
            [
                "ablate",
                str(study_dir / "study.toml"),
                "--out",
                str(out),
                "--executor",
                "ray",
                "--address",
                address,
            ]
        )
        == 1
    )
    assert time.monotonic() - t0 < 30
    err = capsys.readouterr().err
    failed = [line for line in err.splitlines() if "failed" in line]
    assert failed == [
        f"vcc ablate: failed: cannot reach the Ray cluster at {address} (Connection "
        "refused); start it with `ray start --head` (docs/cluster.md) or check "
        "--address / RAY_ADDRESS"
    ], err
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before


#: a run whose inflator grows its cliques in 2 workers of the run's executor
BIG_RUN = [
    "--set",
    "inflator.backend=oracle-zo",
    "--set",
    "inflator.num_workers=2",
    "--set",
    "inflator.epsilon=0.05",
    "--set",
    "inflator.mixing_steps=10",
    "--set",
    "pipeline.coverage_threshold=0.9",
]


def test_a_big_run_across_the_cluster_equals_the_local_run(cluster, study_dir, capsys):
    """``[pipeline] executor = "ray"``: the visibility graph's pairs and the per-clique
    inflation run as Ray tasks on the cluster; the regions are those of the local run."""
    pipe = study_dir / "pipeline.toml"
    local = study_dir / "big-local"
    assert vcc(["run", str(pipe), "--out", str(local), *BIG_RUN]) == 0
    out = study_dir / "big-ray"
    proc = subprocess.Popen(
        [
            str(BIN / "vcc"),
            "run",
            str(pipe),
            "--out",
            str(out),
            *BIG_RUN,
            "--set",
            "pipeline.executor=ray",
            "--set",
            f"pipeline.address={cluster.address}",
        ],
        env=cluster.env,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    titles = set()
    while proc.poll() is None:  # what the cluster's workers run
        titles |= {cmd.split()[0] for cmd in cluster.processes().values() if cmd.startswith("ray::_")}
        time.sleep(0.01)
    _, err = proc.communicate()
    assert proc.returncode == 0, err
    assert "ray::_ray_call" in titles, titles
    assert (out / "regions.yaml").read_text() == (local / "regions.yaml").read_text()
    ours, theirs = (json.loads((d / "summary.json").read_text()) for d in (out, local))
    edges = [[r["num_edges"] for r in s["iteration_records"]] for s in (ours, theirs)]
    assert edges[0] == edges[1]
    assert ours["pipeline"]["pipeline"]["executor"] == "ray" and ours["warnings"] == theirs["warnings"] == []


def test_a_task_returns_its_files_and_keeps_none(study_dir, tmp_path, monkeypatch):
    """What a worker does on its own node: run into a temporary folder, send every file
    back in the task's result, keep nothing; it is told no path of the driver's."""
    from vcc_pipeline.study.executors import _execute_collect
    from vcc_pipeline.study.plan import plan_runs

    study = load_study(study_dir / "study.toml")
    task = plan_runs(study)[0]
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    monkeypatch.setattr(tempfile, "tempdir", None)
    out = _execute_collect(task)
    expected = {"checkpoint.json", "regions.yaml", "summary.json"}
    expected |= {"trace.rrd"} if study.traced else set()
    assert set(out["files"]) == expected
    assert json.loads(out["files"]["summary.json"]) == out["summary"]
    assert list(tmp_path.iterdir()) == []


def test_address_needs_the_ray_executor(study_dir, capsys):
    assert (
        vcc(
            [
                "ablate",
                str(study_dir / "study.toml"),
                "--out",
                str(study_dir / "x"),
                "--address",
                "127.0.0.1:6379",
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert "--address" in err and "needs --executor ray" in err and "(allowed: --executor ray" in err, err
