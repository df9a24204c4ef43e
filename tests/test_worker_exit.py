"""Worker processes end with their parent, even inside a native call that holds the GIL."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

PARENT = """
import os, re, sys, time
from vcc_pipeline.workers import WorkerPool


def hold_the_gil():
    print(os.getpid(), flush=True)
    re.fullmatch(r"(a|aa)+b", "a" * 80)  # the regex engine keeps the GIL for hours


if __name__ == "__main__":
    pool = WorkerPool()
    pool.get(1).submit(hold_the_gil)
    time.sleep(600)
"""


@pytest.mark.skipif(
    not sys.platform.startswith("linux"), reason="the kernel's parent-death signal is Linux's"
)
def test_a_worker_in_a_gil_holding_call_ends_when_its_parent_is_killed(tmp_path):
    script = tmp_path / "parent.py"
    script.write_text(textwrap.dedent(PARENT))
    parent = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    try:
        worker = int(parent.stdout.readline())
        time.sleep(1.5)  # past the polling thread's first look: the worker is inside re now
        assert Path(f"/proc/{worker}").exists()
    finally:
        parent.kill()
        parent.wait()
    deadline = time.monotonic() + 5
    while _running(worker) and time.monotonic() < deadline:
        time.sleep(0.1)
    survived = _running(worker)
    if survived:
        os.kill(worker, signal.SIGKILL)
    assert not survived, f"worker {worker} outlived its killed parent"


def _running(pid: int) -> bool:
    status = Path(f"/proc/{pid}/status")
    try:
        return "zombie" not in status.read_text().lower()
    except FileNotFoundError:
        return False
