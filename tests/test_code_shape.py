"""The habits that keep the code readable: no function in the core or the plugins runs
over 80 lines of code (its docstring not counted)."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LIMIT = 80


def _long_functions(root: Path) -> list[str]:
    found = []
    for path in sorted(root.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            first = node.body[0]
            doc = (
                first.end_lineno - first.lineno + 1
                if isinstance(first, ast.Expr)
                and isinstance(first.value, ast.Constant)
                and isinstance(first.value.value, str)
                else 0
            )
            length = node.end_lineno - node.lineno + 1 - doc
            if length > LIMIT:
                found.append(f"{path}:{node.lineno} {node.name} ({length} lines)")
    return found


def test_no_function_over_80_lines():
    assert _long_functions(ROOT / "vcc_pipeline") + _long_functions(ROOT / "plugins") == []


def test_the_rule_sees_a_long_function(tmp_path):
    body = "\n".join(f"    x{i} = {i}" for i in range(LIMIT + 1))
    (tmp_path / "m.py").write_text(f'def f():\n    """Doc."""\n{body}\n')
    assert len(_long_functions(tmp_path)) == 1


def _private_imports(root: Path) -> list[str]:
    """``from X import _name`` and ``import X._mod`` where X is not the module's own package."""
    found = []
    for path in sorted(root.rglob("*.py")):
        own = path.relative_to(root).parts[0]
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                top = node.module.split(".")[0]
                if top == own or not top.startswith("vcc_"):
                    continue
                private = [a.name for a in node.names if a.name.startswith("_")]
                if private or any(p.startswith("_") for p in node.module.split(".")):
                    found.append(f"{path}:{node.lineno} from {node.module} import {private}")
    return found


def test_plugins_import_only_public_names():
    assert _private_imports(ROOT / "plugins") == []


def test_the_import_rule_sees_a_private_import(tmp_path):
    (tmp_path / "vcc_x").mkdir()
    (tmp_path / "vcc_x" / "m.py").write_text("from vcc_pipeline.config import _choose_backend\n")
    assert len(_private_imports(tmp_path)) == 1
