"""The core names no tracer and imports no plugin package: the combined recording is the
``vcc_rerun`` plugin's ``vcc_study_end``, and ``vcc ablate`` runs without it."""

from __future__ import annotations

import ast
import csv
import re
import subprocess
import sys
from pathlib import Path

from .conftest import PIPELINE_2D, SCENE_2D, write

CORE = Path(__file__).resolve().parents[1] / "vcc_pipeline"
PLUGIN_MODULE = re.compile(r"^vcc_rerun(\.|$)")


def _docstrings(tree: ast.AST) -> set[int]:
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                out.add(id(body[0].value))
    return out


def test_no_core_module_imports_vcc_rerun_or_names_its_tracer():
    found = []
    files = sorted(CORE.rglob("*.py"))
    assert CORE / "study" / "driver.py" in files
    for file in files:
        tree = ast.parse(file.read_text(encoding="utf-8"))
        docs = _docstrings(tree)
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            elif isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs:
                if node.value in ("rerun", "trace.rerun", "trace.rrd", "ablation.rrd"):
                    found.append(f"{file.relative_to(CORE)}:{node.lineno}: {node.value!r}")
                names = [node.value]  # import_module("vcc_rerun...")
            found += [f"{file.relative_to(CORE)}:{node.lineno}: {n}" for n in names if PLUGIN_MODULE.match(n)]
    assert not found, found


def test_ablate_runs_with_vcc_rerun_blocked(tmp_path):
    write(tmp_path / "scene.toml", SCENE_2D)
    write(tmp_path / "pipeline.toml", PIPELINE_2D)
    study = write(
        tmp_path / "study.toml",
        """
        base = "pipeline.toml"
        [set]
        "pipeline.max_iterations" = 1
        [grid]
        "sampler.num_samples" = [60, 80]
    """,
    )
    out = tmp_path / "out"
    code = (
        "import sys\n"
        "sys.modules['vcc_rerun'] = None  # any import of vcc_rerun now fails\n"
        "from vcc_pipeline.cli import main\n"
        f"rc = main(['ablate', {str(study)!r}, '--out', {str(out)!r}, '--workers', '1'])\n"
        "from vcc_pipeline.registry import load_registry\n"
        "assert 'rerun' not in load_registry().tracers\n"
        "bad = sorted(m for m in sys.modules if m.startswith(('vcc_rerun.', 'rerun')))\n"
        "assert not bad, bad\n"
        "sys.exit(rc)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "2 variants x 1 seeds = 2 runs" in proc.stderr and "no traces" in proc.stderr
    rows = list(csv.DictReader((out / "results.csv").open()))
    assert [r["variant"] for r in rows] == ["num_samples=60", "num_samples=80"]
    assert {r["runs"] for r in rows} == {"1"}
    assert not (out / "ablation.rrd").exists() and "combined trace" not in proc.stderr
    for run in (out / "runs").iterdir():
        assert (run / "summary.json").is_file()
        assert not any(p.suffix == ".rrd" for p in run.iterdir())
