"""Resume at any moment: ``vcc run`` writes its resolved pipeline before any work, so a
run killed at any moment (``kill -9``) either resumes to the result of an uninterrupted
run or its folder says clearly what it holds (exit 2)."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from tests.conftest import PIPELINE_2D, SCENE_2D, write
from vcc_pipeline.cli import main

#: tiny2d taken to three iterations (three checkpoints) in about half a second
SETTINGS = [
    "--set",
    "pipeline.coverage_threshold=0.99",
    "--set",
    "sampler.num_samples=60",
    "--set",
    "pipeline.max_iterations=8",
]

#: a scene file that validates as a pipeline key but fails to load
BAD_SCENE = "[domain]\nlower = [0.0, 0.0]\nupper = [1.0]\n"

# A launcher that imports vcc once and forks each run: the runs are real processes, killed
# with SIGKILL, without paying Python's and the plugins' import time 40 times.
LAUNCHER = r"""
import json, os, sys
from vcc_pipeline.cli import main
from vcc_pipeline.registry import load_registry
load_registry()
for line in sys.stdin:
    cmd, arg = line.split(" ", 1)
    if cmd == "run":
        argv, log = json.loads(arg)
        pid = os.fork()
        if pid == 0:
            fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
            os.dup2(fd, 1); os.dup2(fd, 2)
            code = main(argv)
            sys.stdout.flush(); sys.stderr.flush()
            os._exit(code)
        print(pid, flush=True)
    elif cmd == "warm":  # one run in the launcher itself: its lazy imports, then forks inherit them
        argv, log = json.loads(arg)
        with open(log, "w") as fh:
            sys.stdout, sys.stderr = fh, fh
            code = main(argv)
            sys.stdout, sys.stderr = sys.__stdout__, sys.__stderr__
        print(code, flush=True)
    else:
        _, status = os.waitpid(int(arg), 0)
        print(os.waitstatus_to_exitcode(status), flush=True)
"""


class Launcher:
    def __init__(self) -> None:
        env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
        self.proc = subprocess.Popen(
            [sys.executable, "-c", LAUNCHER],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            env=env,
        )

    def _ask(self, line: str) -> int:
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()
        answer = self.proc.stdout.readline()
        assert answer, "the launcher died"
        return int(answer)

    def start(self, argv: list[str], log: Path) -> int:
        return self._ask("run " + json.dumps([argv, str(log)]))

    def wait(self, pid: int) -> int:
        return self._ask(f"wait {pid}")

    def warm(self, argv: list[str], log: Path) -> int:
        return self._ask("warm " + json.dumps([argv, str(log)]))

    def run(self, argv: list[str], log: Path) -> int:
        return self.wait(self.start(argv, log))

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=30)


@pytest.fixture
def launcher():
    lau = Launcher()
    yield lau
    lau.close()


def _pipeline(tmp_path: Path) -> Path:
    write(tmp_path / "scene.toml", SCENE_2D)
    return write(tmp_path / "pipeline.toml", PIPELINE_2D)


def _outcome(out: Path) -> dict:
    """What must not depend on interruptions: regions and per-iteration results."""
    summary = json.loads((out / "summary.json").read_text())
    records = [
        {k: v for k, v in r.items() if k not in ("stage_time_s", "elapsed_s")}
        for r in summary["iteration_records"]
    ]
    return {
        "regions": (out / "regions.yaml").read_text(),
        "records": records,
        **{k: summary[k] for k in ("num_regions", "coverage", "iterations", "terminated_by")},
    }


def _files_whole(out: Path) -> None:
    """Every file a killed run left is whole (atomic writes), never half-written."""
    for name in ("pipeline.json", "checkpoint.json", "summary.json"):
        if (out / name).exists():
            json.loads((out / name).read_text())
    if (out / "regions.yaml").exists():
        yaml.safe_load((out / "regions.yaml").read_text())


def test_run_writes_its_pipeline_before_any_work(tmp_path, capsys):
    pipe = _pipeline(tmp_path)
    out = tmp_path / "out"
    # a scene that fails to load: the run stops before any iteration, its pipeline is kept
    write(tmp_path / "bad.toml", BAD_SCENE)
    assert main(["run", str(pipe), "--out", str(out), "--set", f"scene.file={tmp_path / 'bad.toml'}"]) == 2
    assert "domain.upper" in capsys.readouterr().err
    start = json.loads((out / "pipeline.json").read_text())
    assert start["run_id"] == "out" and start["pipeline"]["scene"]["file"] == str(tmp_path / "bad.toml")
    assert start["pipeline"]["pipeline"]["name"] == "tiny2d"


def test_resume_before_the_first_checkpoint_starts_from_the_beginning(tmp_path, capsys):
    pipe = _pipeline(tmp_path)
    ref, out = tmp_path / "ref", tmp_path / "out"
    assert main(["run", str(pipe), "--out", str(ref), *SETTINGS]) == 0
    assert main(["run", str(pipe), "--out", str(out), *SETTINGS]) == 0
    # the folder as a run killed before its first checkpoint leaves it
    for name in ("checkpoint.json", "summary.json", "regions.yaml"):
        (out / name).unlink()
    (out / ".regions.yaml.abc123.tmp").write_text("half a fi")
    capsys.readouterr()
    assert main(["run", "--resume", str(out)]) == 0
    assert _outcome(out) == _outcome(ref)
    assert not list(out.glob(".*.tmp"))


def test_resume_may_change_where_the_run_computes(tmp_path, capsys):
    pipe = _pipeline(tmp_path)
    ref, out = tmp_path / "ref", tmp_path / "out"
    assert main(["run", str(pipe), "--out", str(ref), *SETTINGS]) == 0
    assert main(["run", str(pipe), "--out", str(out), *SETTINGS, "--set", "pipeline.max_iterations=1"]) == 0
    # executor and address say where, not what: a resumed run may change them
    assert (
        main(
            [
                "run",
                "--resume",
                str(out),
                "--set",
                "pipeline.max_iterations=8",
                "--set",
                "pipeline.address=127.0.0.1:6379",
            ]
        )
        == 0
    )
    assert _outcome(out) == _outcome(ref)


def test_resume_of_a_folder_without_run_files_names_what_it_holds(tmp_path, capsys):
    empty, other, nothing = tmp_path / "empty", tmp_path / "other", tmp_path / "nothing"
    empty.mkdir()
    write(other / "notes.txt", "x")
    for folder, holds in (
        (empty, f"{empty} is empty"),
        (other, f"{other} holds only notes.txt"),
        (nothing, f"{nothing} does not exist"),
    ):
        assert main(["run", "--resume", str(folder)]) == 2
        err = capsys.readouterr().err
        assert err.startswith(
            f"vcc: error: {folder / 'checkpoint.json'}: no checkpoint here, "
            "nor the pipeline.json a run writes before any work"
        ), err
        assert f"({holds})" in err and f"vcc run PIPELINE --out {folder}" in err, err


def test_unreadable_run_start_is_named(tmp_path, capsys):
    out = tmp_path / "out"
    write(out / "pipeline.json", '{"version": 1, "run_id": "out"}')
    assert main(["run", "--resume", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"vcc: error: {out / 'pipeline.json'}: not a readable run start (KeyError"), err


def test_a_new_run_clears_the_files_of_an_earlier_one(tmp_path, capsys):
    pipe = _pipeline(tmp_path)
    out = tmp_path / "out"
    assert main(["run", str(pipe), "--out", str(out), *SETTINGS]) == 0
    # a new run into the same folder whose scene fails: no stale checkpoint may be resumed
    write(tmp_path / "bad.toml", BAD_SCENE)
    bad = ["--set", f"scene.file={tmp_path / 'bad.toml'}"]
    assert main(["run", str(pipe), "--out", str(out), *SETTINGS, *bad]) == 2
    assert sorted(p.name for p in out.iterdir()) == ["pipeline.json"]


def _progress(out: Path) -> int:
    """-1: nothing written yet; 0: the pipeline only; k: k iterations checkpointed."""
    try:
        return len(json.loads((out / "checkpoint.json").read_text())["records"])
    except FileNotFoundError:
        return 0 if (out / "pipeline.json").exists() else -1


def _running(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def _wait_progress(out: Path, pid: int, at_least: int, timeout: float = 30.0) -> float:
    """Wait until ``out`` shows ``at_least`` progress (or the run ended); the time then."""
    deadline = time.monotonic() + timeout
    while _progress(out) < at_least and _running(pid):
        assert time.monotonic() < deadline, f"no progress {at_least} in {out}"
        time.sleep(0.001)
    return time.monotonic()


def _timeline(launcher: Launcher, argv: list[str], out: Path, log: Path) -> list[float]:
    """Run to the end, noting when each stage of progress showed: the gaps between them."""
    t0 = time.monotonic()
    pid = launcher.start(argv, log)
    times = [_wait_progress(out, pid, k) for k in range(4)]
    assert launcher.wait(pid) == 0, log.read_text()
    ends = [*times, time.monotonic()]
    return [b - a for a, b in zip([t0, *ends], ends)]


def test_kill9_at_random_moments(tmp_path, launcher):
    """20 runs killed at random moments in every phase of a run (before it wrote anything,
    before its first checkpoint, between checkpoints, while it writes its results): each
    folder resumes to the uninterrupted result, or (nothing written) says what it holds."""
    pipe = _pipeline(tmp_path)
    argv = lambda out: ["run", str(pipe), "--out", str(out), *SETTINGS]  # noqa: E731
    assert launcher.warm(argv(tmp_path / "warm"), tmp_path / "warm.log") == 0
    ref = tmp_path / "ref"
    gaps = _timeline(launcher, argv(ref), ref, tmp_path / "ref.log")
    reference = _outcome(ref)
    assert reference["iterations"] == 3, "the case must write three checkpoints"

    rng = random.Random(18)
    seen = {"nothing written": 0, "from the beginning": 0, "from a checkpoint": 0, "finished": 0}
    for i in range(20):
        phase = i % 5 - 1  # wait for this progress, then kill at a random moment of the next gap
        out = tmp_path / f"run{i:02d}"
        pid = launcher.start(argv(out), tmp_path / f"{i}.log")
        if phase >= 0:
            _wait_progress(out, pid, phase)
        time.sleep(rng.uniform(0.0, gaps[phase + 1]))
        os.kill(pid, signal.SIGKILL)
        code = launcher.wait(pid)
        assert code in (0, -signal.SIGKILL), (i, code)
        _files_whole(out)
        kind = (
            "finished"
            if code == 0
            else "from a checkpoint"
            if (out / "checkpoint.json").exists()
            else "from the beginning"
            if (out / "pipeline.json").exists()
            else "nothing written"
        )
        seen[kind] += 1
        log = tmp_path / f"{i}.resume.log"
        code = launcher.run(["run", "--resume", str(out)], log)
        err = log.read_text()
        if kind == "nothing written":
            assert code == 2 and f"{out / 'checkpoint.json'}: no checkpoint here" in err, err
            assert f"vcc run PIPELINE --out {out}" in err, err
            continue
        assert code == 0, (i, phase, kind, err)
        assert _outcome(out) == reference, (i, phase, kind)
        assert not list(out.glob(".*.tmp"))
    print(f"kill -9 trials, phases {[round(g, 3) for g in gaps]} s: {seen}")
    assert seen["from the beginning"] and seen["from a checkpoint"], seen
