"""The plugin author's path: docs that match the code, the example plugin installed for
real, and the safety rules (broken, duplicate, disabled and required plugins)."""

from __future__ import annotations

import inspect
import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from vcc_pipeline import hookspecs

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "vcc-qmc-sampler"
DOC = ROOT / "docs" / "plugins.md"
VCC = Path(sys.executable).parent / "vcc"


# -- docs/plugins.md cannot drift ------------------------------------------------------
def _spec_hooks() -> dict[str, list[str]]:
    return {
        name: list(inspect.signature(fn).parameters)
        for name, fn in vars(hookspecs).items()
        if name.startswith("vcc_") and callable(fn)
    }


def test_every_hook_documented_with_its_signature():
    documented = {
        m.group(1): [a.strip() for a in m.group(2).split(",") if a.strip()]
        for m in re.finditer(r"^#{3,4} `(vcc_\w+)\((.*)\)`$", DOC.read_text(), re.M)
    }
    assert documented == _spec_hooks()


def test_tutorial_code_is_the_example_verbatim():
    text = DOC.read_text()
    blocks = re.findall(r"^`([^`\n]+)`:\n\n```\w*\n(.*?)```\n", text, re.M | re.S)
    assert {name for name, _ in blocks} >= {
        "src/vcc_qmc_sampler/sampler.py",
        "src/vcc_qmc_sampler/plugin.py",
        "pyproject.toml",
        "tests/test_qmc_sampler.py",
    }
    for name, body in blocks:
        assert body == (EXAMPLE / name).read_text(), f"docs/plugins.md differs from {name}"


# -- the example, installed as a user would ---------------------------------------------
@pytest.fixture(scope="module")
def example_site(tmp_path_factory) -> Path:
    """The example plugin pip-installed into its own folder (added with PYTHONPATH)."""
    target = tmp_path_factory.mktemp("site")
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--quiet",
            "--no-deps",
            "--no-build-isolation",
            "--target",
            str(target),
            str(EXAMPLE),
        ],
        check=True,
        capture_output=True,
    )
    return target


def _env(*paths: Path, **extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("VCC_DISABLE_PLUGIN_AUTOLOAD", "VCC_PLUGINS")}
    env["PYTHONPATH"] = os.pathsep.join(str(p) for p in paths)
    env.update(extra)
    return env


def _vcc(*args, env) -> subprocess.CompletedProcess:
    return subprocess.run([str(VCC), *map(str, args)], capture_output=True, text=True, env=env)


def test_installed_example_is_listed_and_runs(example_site, tiny2d, tmp_path):
    env = _env(example_site)
    proc = _vcc("plugins", "--json", env=env)
    assert proc.returncode == 0, proc.stderr
    row = next(r for r in json.loads(proc.stdout) if (r["stage"], r["name"]) == ("sampler", "qmc"))
    assert row["origin"].startswith("vcc-qmc-sampler 0.1.0")
    assert [p["name"] for p in row["params"]] == ["num_samples", "sequence", "max_draws_factor"]

    out = tmp_path / "out"
    proc = _vcc(
        "run",
        tiny2d,
        "--out",
        out,
        "--set",
        "sampler.backend=qmc",
        "--set",
        "sampler.sequence=halton",
        env=env,
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["backends"]["sampler"]["origin"].startswith("vcc-qmc-sampler")
    assert summary["terminated_by"] == "coverage"

    proc = _vcc(
        "validate", tiny2d, "--set", "sampler.backend=qmc", "--set", "sampler.sequence=random", env=env
    )
    assert proc.returncode == 2
    assert "sampler.sequence = 'random'" in proc.stderr and "'halton'" in proc.stderr


def test_example_own_tests_pass_with_the_fixtures(example_site):
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(EXAMPLE / "tests")],
        capture_output=True,
        text=True,
        env=_env(example_site),
        cwd=EXAMPLE,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "2 passed" in proc.stdout


def test_autoload_disabled_keeps_builtins_only(example_site, tiny2d):
    env = _env(example_site, VCC_DISABLE_PLUGIN_AUTOLOAD="1")
    names = {(r["stage"], r["name"]) for r in json.loads(_vcc("plugins", "--json", env=env).stdout)}
    assert ("sampler", "uniform") in names and ("sampler", "qmc") not in names
    proc = _vcc("validate", tiny2d, "--set", "sampler.backend=qmc", env=env)
    assert proc.returncode == 2
    assert proc.stderr.startswith(f"vcc: error: {tiny2d}: sampler.backend = 'qmc': "), proc.stderr
    assert (
        "VCC_DISABLE_PLUGIN_AUTOLOAD is set, so these plugins were not loaded: qmc from vcc-qmc-sampler"
    ) in proc.stderr
    assert "(allowed: uniform " in proc.stderr
    env["VCC_PLUGINS"] = "vcc_qmc_sampler.plugin"
    proc = _vcc("validate", tiny2d, "--set", "sampler.backend=qmc", env=env)
    assert proc.returncode == 0, proc.stderr


def test_required_plugins(example_site, tiny2d):
    env = _env(example_site)
    ok = _vcc("validate", tiny2d, "--set", 'pipeline.required_plugins=["vcc-qmc-sampler>=0.1"]', env=env)
    assert ok.returncode == 0, ok.stderr
    old = _vcc("validate", tiny2d, "--set", 'pipeline.required_plugins=["vcc-qmc-sampler>=2"]', env=env)
    assert old.returncode == 2 and "version 0.1.0" in old.stderr and "pip install" in old.stderr
    assert f"{tiny2d}: pipeline.required_plugins[0]" in old.stderr, old.stderr
    missing = _vcc("validate", tiny2d, "--set", 'pipeline.required_plugins=["vcc-nonexistent"]', env=env)
    assert missing.returncode == 2
    assert f"{tiny2d}: pipeline.required_plugins[0]" in missing.stderr, missing.stderr
    assert "pipeline.required_plugins[0]" in missing.stderr
    assert "not installed" in missing.stderr and "pip install 'vcc-nonexistent'" in missing.stderr


# -- broken and duplicate plugins, through real entry points ------------------------------
def _fake_distribution(root: Path, name: str, module: str, source: str) -> Path:
    """A minimal installed distribution: a module and a .dist-info with an entry point."""
    root.mkdir(parents=True, exist_ok=True)
    (root / f"{module}.py").write_text(textwrap.dedent(source))
    info = root / f"{name.replace('-', '_')}-1.0.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(f"[vcc_pipeline]\nplug = {module}\n")
    return root


def test_broken_plugin_is_reported_and_skipped(tmp_path, tiny2d):
    site = _fake_distribution(
        tmp_path / "site", "broken-plugin", "broken_mod", "raise ImportError('needs libfoo')\n"
    )
    env = _env(site)
    proc = _vcc("plugins", env=env)
    assert proc.returncode == 0
    assert "broken-plugin 1.0" in proc.stderr and "needs libfoo" in proc.stderr
    assert _vcc("validate", tiny2d, env=env).returncode == 0  # a pipeline not needing it
    proc = _vcc("validate", tiny2d, "--set", "sampler.backend=fancy", env=env)
    assert proc.returncode == 2
    assert proc.stderr.startswith(f"vcc: error: {tiny2d}: sampler.backend = 'fancy': "), proc.stderr
    assert "failed to load (it may be one of them): plug from broken-plugin 1.0" in proc.stderr
    assert "(allowed: uniform " in proc.stderr


def test_duplicate_backend_names_both_distributions(tmp_path):
    site = _fake_distribution(
        tmp_path / "site",
        "copycat",
        "copycat_mod",
        """
        from vcc_pipeline import Backend, hookimpl

        class S:
            def __init__(self, params):
                pass

            def sample(self, ctx, regions):
                raise NotImplementedError

        @hookimpl
        def vcc_register_backends():
            return [Backend("sampler", "uniform", S)]
        """,
    )
    proc = _vcc("plugins", env=_env(site))
    assert proc.returncode == 2
    assert "backend sampler.'uniform' is declared twice" in proc.stderr
    assert "copycat 1.0" in proc.stderr and "vcc-pipeline" in proc.stderr
    assert "Traceback" not in proc.stderr
