"""docs/own-robot.md runs as written: every ```sh / ```toml / ```python block, in order.

``toml`` blocks are saved under the name their first comment line gives
(``# NAME.toml: ...``); ``sh`` blocks run in bash with this interpreter's folder first
on PATH (``vcc``, ``python``, ``pip``); ``python`` blocks share one namespace, as cells
of a notebook. Everything runs in a fresh folder at the page's own (small) budgets.
"""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "own-robot.md"
PANDA = (
    Path(sysconfig.get_paths()["purelib"])
    / "cmeel.prefix"
    / "share"
    / "example-robot-data"
    / "robots"
    / "panda_description"
    / "urdf"
    / "panda.urdf"
)
BLOCK = re.compile(r"^```(\w+)\n(.*?)^```$", re.S | re.M)


def code_blocks(text: str) -> list[tuple[str, str]]:
    """The (language, code) of every fenced block of ``text``, in order."""
    return [(m[1], m[2]) for m in BLOCK.finditer(text)]


def _missing() -> str | None:
    if importlib.util.find_spec("pydrake") is None:
        return "pydrake is not installed (pip install 'vcc-pipeline[drake]')"
    if not PANDA.is_file():
        return f"example-robot-data is not installed (pip install -e '.[robots]'): no {PANDA}"
    from vcc_pipeline.registry import load_registry

    names = load_registry().names("scene")
    if "robot" not in names:
        return f"no 'robot' scene backend is registered (scene backends: {', '.join(names)})"
    return None


def test_the_page_has_the_walk_through_blocks():
    blocks = code_blocks(PAGE.read_text())
    langs = [lang for lang, _ in blocks]
    assert langs[:3] == ["sh", "toml", "sh"] and "python" in langs
    code = "\n".join(c for _, c in blocks)
    for needle in (
        "pip install example-robot-data",
        "vcc validate panda-shelf.toml",
        "api.load(",
        "pipe.run(out=",
        "vcc verify",
        "GcsTrajectoryOptimization",
        "pipe.check_path(",
        "boxes = [",
    ):
        assert needle in code, needle
    toml = dict(blocks)["toml"]
    assert "panda_finger_joint1" in toml  # the file as shipped, by its URI
    assert 'file = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"' in toml


def test_code_blocks_parser():
    text = "a\n```sh\necho 1\n```\n\n```python\nx = 1\n```\n```text\nnot run\n```\n"
    assert code_blocks(text) == [("sh", "echo 1\n"), ("python", "x = 1\n"), ("text", "not run\n")]


def _run_sh(code: str, cwd: Path) -> str:
    env = {
        **os.environ,
        "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
        "PIP_DISABLE_PIP_VERSION_CHECK": "1",
        "PIP_NO_INPUT": "1",
    }  # installed: no network
    proc = subprocess.run(
        ["bash", "-euo", "pipefail", "-c", code],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode == 0, f"{code}\nstdout:\n{proc.stdout}\nstderr:\n{proc.stderr}"
    return proc.stdout


@pytest.mark.skipif(_missing() is not None, reason=str(_missing()))
def test_every_block_runs_in_order(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "own_robot_doc"}
    outputs = []
    for lang, code in code_blocks(PAGE.read_text()):
        if lang == "toml":
            name = re.match(r"# (\S+\.toml)", code)[1]
            (tmp_path / name).write_text(code)
        elif lang == "sh":
            outputs.append(_run_sh(code, tmp_path))
        elif lang == "python":
            exec(compile(code, f"{PAGE}:python block", "exec"), namespace)
    text = "\n".join(outputs)
    assert "DOFs (7), with limits:" in text and "panda_joint7" in text
    assert "3 [scene] boxes" in text and "panda_hand" in text
    assert re.search(r"regions with sampled collisions: \d+ of \d+", text)
    result, check = namespace["result"], namespace["check"]
    assert result.regions and result.final_check["num_regions"] == len(result.regions)
    assert (tmp_path / "runs" / "panda" / "summary.json").is_file()
    assert namespace["solution"].is_success()
    assert check.points.shape == (201, 7)
    printed = capsys.readouterr().out
    assert "planned: True" in printed and "collision-free: " in printed
