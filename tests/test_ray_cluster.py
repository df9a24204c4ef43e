"""``vcc ablate --executor ray`` against a real local Ray cluster (``ray start --head``).

The cluster is started once for this module, bound to 127.0.0.1 with 2 CPUs, its own
temporary folder, a free port and a token of its own, and stopped at teardown (its own
processes only: ``ray stop`` would stop every Ray on the machine). Each study's regions
are compared with those of the local executor.

No disk is shared with the workers, for inputs either: the studies and big runs of
:func:`_vanishing` run in a driver whose input folder is renamed as soon as the inputs
are packed, before any task is submitted, so a worker that read a path of the driver's
would fail.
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
"sampler.seeds_file" = "seeds.csv"
[grid]
"sampler.num_samples" = [60, 120]
"""
#: the files of the study's folder that it reads
INPUTS = {"study.toml", "pipeline.toml", "scene.toml", "seeds.csv"}
RUNS = ["num_samples=120-seed0", "num_samples=120-seed1", "num_samples=60-seed0", "num_samples=60-seed1"]
#: what a worker process is called while it runs one of our tasks
TASK_TITLE = "ray::_execute_remote"
#: configurations that must be covered (free in SCENE_2D): an input file besides the scene
SEEDS = "0.5,0.5\n3.5,0.5\n"
#: a driver (``vcc`` with these arguments) whose input folder (argv[1]) is renamed to
#: FOLDER-gone once the inputs are packed: workers can read only what travelled. It
#: prints what it packed and the initializers of the Ray pools it started.
VANISHING = """
import json, sys
from pathlib import Path
from vcc_pipeline import inputs, workers
from vcc_pipeline.cli import main

folder, packed, pools = Path(sys.argv[1]), [], set()
real_pack, real_pool = inputs.pack, workers.RayPool.__init__

def pack(ray, files):
    files = list(files)
    bundle = real_pack(ray, files)
    if folder.exists():
        folder.rename(folder.with_name(folder.name + "-gone"))
    packed.append(sorted(map(str, files)))
    return bundle

def pool(self, workers, initializer, *args, **kwargs):
    pools.add(f"{initializer.__module__}.{initializer.__qualname__}")
    real_pool(self, workers, initializer, *args, **kwargs)

inputs.pack, workers.RayPool.__init__ = pack, pool
code = main(sys.argv[2:])
print(json.dumps({"packed": packed, "pools": sorted(pools)}))
sys.exit(code)
"""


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
    write(d / "seeds.csv", SEEDS)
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


def _vanishing(cluster: Cluster, folder: Path, *args: str) -> tuple[str, list[list[str]]]:
    """Run ``vcc ARGS`` in a driver that renames ``folder`` once the inputs are packed;
    its stderr and the files it packed, each time it packed."""
    proc = subprocess.run(
        [sys.executable, "-c", VANISHING, str(folder), *args],
        env=cluster.env,
        text=True,
        capture_output=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert not folder.exists() and folder.with_name(folder.name + "-gone").is_dir()
    return proc.stderr, json.loads(proc.stdout.strip().splitlines()[-1])["packed"]


def test_study_on_the_cluster_equals_the_local_executor(cluster, study_dir, local_regions, tmp_path):
    """The study's inputs (pipeline, scene, seeds file) travel with the tasks: the
    driver's copies are gone before the first task starts."""
    inputs = tmp_path / "inputs"
    shutil.copytree(study_dir, inputs, ignore=lambda d, names: [n for n in names if n not in INPUTS])
    out = tmp_path / "ray"
    t0 = time.monotonic()
    err, packed = _vanishing(
        cluster,
        inputs,
        "ablate",
        str(inputs / "study.toml"),
        "--out",
        str(out),
        "--executor",
        "ray",
        "--address",
        cluster.address,
    )
    print(f"study of 4 runs on the cluster: {time.monotonic() - t0:.1f} s")
    assert packed == [[str(inputs / "scene.toml"), str(inputs / "seeds.csv")]]
    assert "4 runs; 0 finished earlier, 4 to run (ray executor" in err and "FAILED" not in err, err
    assert _regions(out) == local_regions
    traced = load_study(study_dir / "study.toml").traced
    for name in RUNS:  # every output came back to the driver's folder, naming its paths
        summary = json.loads((out / "runs" / name / "summary.json").read_text())
        assert summary["terminated_by"] == "coverage" and summary["run_id"] == name
        assert summary["pipeline"]["scene"]["file"] == str(inputs / "scene.toml")
        assert summary["pipeline"]["sampler"]["seeds_file"] == str(inputs / "seeds.csv")
        assert summary["required_points"]["count"] == 2, summary["required_points"]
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


def _titles(cluster: Cluster, proc: subprocess.Popen) -> set[str]:
    """What the cluster's workers ran (process titles) while ``proc`` ran."""
    titles = set()
    while proc.poll() is None:
        titles |= {cmd.split()[0] for cmd in cluster.processes().values() if cmd.startswith("ray::_")}
        time.sleep(0.01)
    return titles


def _big_run(cluster: Cluster, folder: Path, out: Path, *args: str) -> tuple[set[str], dict]:
    """``vcc run folder/pipeline.toml`` with ``executor = "ray"`` in a driver whose
    ``folder`` vanishes once the inputs are packed; the workers' titles, and what it
    packed and the initializers of its Ray pools."""
    ray = ["--set", "pipeline.executor=ray", "--set", f"pipeline.address={cluster.address}"]
    proc = subprocess.Popen(
        [
            sys.executable,
            "-c",
            VANISHING,
            str(folder),
            "run",
            str(folder / "pipeline.toml"),
            "--out",
            str(out),
        ]
        + [*args, *ray],
        env=cluster.env,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    titles = _titles(cluster, proc)
    stdout, err = proc.communicate()
    assert proc.returncode == 0, err
    assert not folder.exists() and folder.with_name(folder.name + "-gone").is_dir()
    return titles, json.loads(stdout.strip().splitlines()[-1])


def _same_run(ours: Path, theirs: Path) -> None:
    """The same regions and graphs, and no warnings, in two run folders."""
    assert (ours / "regions.yaml").read_text() == (theirs / "regions.yaml").read_text()
    a, b = (json.loads((d / "summary.json").read_text()) for d in (ours, theirs))
    edges = [[r["num_edges"] for r in s["iteration_records"]] for s in (a, b)]
    assert edges[0] == edges[1]
    assert a["warnings"] == b["warnings"] == [], a["warnings"]


def test_a_big_run_across_the_cluster_equals_the_local_run(cluster, study_dir, tmp_path, capsys):
    """``[pipeline] executor = "ray"``: the visibility graph's pairs and the per-clique
    inflation run as Ray tasks on the cluster, reading the scene that travelled with
    them; the regions are those of the local run."""
    local = tmp_path / "big-local"
    assert vcc(["run", str(study_dir / "pipeline.toml"), "--out", str(local), *BIG_RUN]) == 0
    folder = tmp_path / "big"
    folder.mkdir()
    for name in ("pipeline.toml", "scene.toml"):
        shutil.copy(study_dir / name, folder / name)
    out = tmp_path / "big-ray"
    titles, driver = _big_run(cluster, folder, out, *BIG_RUN)
    assert "ray::_ray_call" in titles, titles
    assert driver["packed"] == [[str(folder / "scene.toml")]]  # once for the run's pools
    assert driver["pools"] == ["vcc_oracle.zo._worker_init", "vcc_pipeline.workers._rebuild_checker"]
    _same_run(out, local)
    ours = json.loads((out / "summary.json").read_text())
    assert ours["pipeline"]["pipeline"]["executor"] == "ray"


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


# -- a robot scene: the Drake checker and IRIS-NP on the cluster ----------------------------
REPO = Path(__file__).resolve().parents[1]
ROBOT_PIPELINE = """
[pipeline]
name = "flipper-post"
seed = 0
coverage_threshold = 0.9
max_iterations = 1
fresh_coverage_samples = 500

[scene]
file = "flipper3_post.urdf"

[sampler]
num_samples = 60

[visibility]
backend = "drake"
num_threads = 1

[clique_cover]
min_clique_size = 6

[inflator]
backend = "iris-np"
num_workers = 2

[coverage]
num_samples = 500
"""
#: one run of the robot pipeline, its inflation in the Ray worker's own process
ROBOT_STUDY = """
base = "pipeline.toml"
seeds = [0]
[set]
"inflator.num_workers" = 1
"""
#: a post between the arm and the flipper, as a mesh beside the URDF (a 6 cm cube)
POST = """<link name="post">
    <inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0.05 -0.15 0.05"/><geometry><mesh filename="meshes/post.obj"/></geometry></collision>
  </link>
  <joint name="post_weld" type="fixed"><parent link="world"/><child link="post"/></joint>
</robot>"""
CUBE_OBJ = "".join(
    f"v {x} {y} {z}\n" for x in (-0.03, 0.03) for y in (-0.03, 0.03) for z in (-0.15, 0.15)
) + ("f 1 3 4 2\nf 5 6 8 7\nf 1 2 6 5\nf 3 7 8 4\nf 1 5 7 3\nf 2 4 8 6\n")


@pytest.fixture(scope="module")
def robot_dir(tmp_path_factory) -> Path:
    """flipper3 with a mesh obstacle (a URDF and the mesh it names, relative to it)."""
    d = tmp_path_factory.mktemp("robot")
    urdf = (REPO / "scenes" / "flipper3.urdf").read_text()
    write(d / "flipper3_post.urdf", urdf.replace("</robot>", POST))
    write(d / "meshes" / "post.obj", CUBE_OBJ)
    write(d / "pipeline.toml", ROBOT_PIPELINE)
    write(d / "study.toml", ROBOT_STUDY)
    return d


@pytest.fixture(scope="module")
def robot_local(robot_dir, tmp_path_factory) -> Path:
    """The robot pipeline run locally (two inflation worker processes)."""
    out = tmp_path_factory.mktemp("robot-local")
    assert vcc(["run", str(robot_dir / "pipeline.toml"), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["num_regions"] >= 2 and summary["backends"]["inflator"]["name"] == "iris-np", summary
    return out


def _robot_files(folder: Path) -> list[str]:
    return [str(folder / "flipper3_post.urdf"), str(folder / "meshes" / "post.obj")]


def test_a_robot_study_on_the_cluster_equals_the_local_run(cluster, robot_dir, robot_local, tmp_path):
    """A study of the Drake checker and IRIS-NP: the URDF and its mesh travel to the
    worker, which rebuilds the Drake scene from the pipeline's configuration."""
    folder = tmp_path / "robot"
    shutil.copytree(robot_dir, folder)
    out = tmp_path / "robot-study"
    t0 = time.monotonic()
    err, packed = _vanishing(
        cluster,
        folder,
        "ablate",
        str(folder / "study.toml"),
        "--out",
        str(out),
        "--executor",
        "ray",
        "--address",
        cluster.address,
    )
    print(f"robot study on the cluster: {time.monotonic() - t0:.1f} s")
    assert packed == [_robot_files(folder)]
    assert "1 runs; 0 finished earlier, 1 to run (ray executor" in err and "FAILED" not in err, err
    _same_run(out / "runs" / "base-seed0", robot_local)


def test_a_robot_big_run_across_the_cluster_equals_the_local_run(cluster, robot_dir, robot_local, tmp_path):
    """``executor = "ray"`` on the robot: Drake's checker rebuilt in each Ray worker for
    the graph's pairs, and IRIS-NP's cliques in two Ray workers."""
    folder = tmp_path / "robot"
    shutil.copytree(robot_dir, folder)
    out = tmp_path / "robot-ray"
    t0 = time.monotonic()
    titles, driver = _big_run(cluster, folder, out)
    print(f"robot big run on the cluster: {time.monotonic() - t0:.1f} s")
    assert "ray::_ray_call" in titles, titles
    assert driver["packed"] == [_robot_files(folder)]
    assert driver["pools"] == ["vcc_drake.inflators._worker_init", "vcc_pipeline.workers._rebuild_checker"]
    _same_run(out, robot_local)
