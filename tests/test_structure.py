"""Scene loading, capabilities and stage interfaces (docs/architecture.md, "Plugin model").

A checker provided by a third party with the ``ConvexObstacles`` capability works with
``iris`` (one class and one declaration, no edit elsewhere); a backend without its stage
method is one clear error; scene backends are chosen by file suffix.
"""

from __future__ import annotations

import types

import numpy as np
import pytest

from vcc_pipeline import Backend, CollisionChecker, VisibilityBackend, hookimpl
from vcc_pipeline.capabilities import ConvexObstacles, ConvexScene, RobotScene
from vcc_pipeline.config import load_pipeline
from vcc_pipeline.errors import ConfigError, StageError
from vcc_pipeline.registry import load_registry
from vcc_pipeline.runner import Run
from vcc_pipeline.scenes import load

from .test_plugin_author import _env, _fake_distribution, _vcc


class ConvexBoxes(CollisionChecker):
    """A third-party checker: its own point test, obstacles given as H-polytopes."""

    def __init__(self, scene) -> None:
        super().__init__()
        self.lower, self.upper = scene.lower.copy(), scene.upper.copy()
        self._obstacles = list(scene.obstacles)

    def convex_obstacles(self, padded: bool = True):
        return self._obstacles

    def _points_free(self, points):
        hit = np.zeros(points.shape[0], dtype=bool)
        for o in self._obstacles:
            hit |= np.all(points @ o.A.T <= o.b, axis=1)
        return ~hit

    def _segments_free(self, starts, ends):
        t = np.linspace(0.0, 1.0, 200)
        free = np.ones(starts.shape[0], dtype=bool)
        for s in t:
            free &= self._points_free(starts + s * (ends - starts))
        return free


class ConvexBoxesVisibility(VisibilityBackend):
    def __init__(self, params) -> None:
        self.params = params

    def checker(self, scene):
        return ConvexBoxes(scene)


def _plugin(**declared):
    mod = types.SimpleNamespace()

    @hookimpl
    def vcc_register_backends():
        return [Backend("visibility", "convex-boxes", ConvexBoxesVisibility, **declared)]

    mod.vcc_register_backends = vcc_register_backends
    return load_registry([(mod, "third-party 1.0")])


def test_third_party_convex_checker_works_with_iris(tiny2d):
    registry = _plugin(requires=(ConvexScene,), provides=(ConvexObstacles,))
    overrides = ["visibility.backend=convex-boxes", "pipeline.max_iterations=2"]
    config = load_pipeline(tiny2d, overrides, registry=registry)
    result = Run(config).execute()
    assert result.error is None and len(result.regions) > 0
    assert isinstance(load(config).checker, ConvexBoxes)
    pts = np.random.default_rng(0).uniform(0, 4, (4000, 2))
    checker = load(config).checker
    for region in result.regions:  # iris kept clear of the third-party checker's obstacles
        assert checker.check_points(pts[region.contains(pts)]).all()


def test_undeclared_capability_is_a_validation_error(tiny2d):
    registry = _plugin(requires=(ConvexScene,))  # forgot provides=(ConvexObstacles,)
    with pytest.raises(ConfigError) as err:
        load_pipeline(tiny2d, ["visibility.backend=convex-boxes"], registry=registry)
    text = str(err.value)
    assert "inflator.backend" in text and "ConvexObstacles" in text and "convex-boxes" in text
    assert "polytope" in text  # a visibility backend that provides it


def test_visibility_requirement_on_the_scene(tiny2d):
    registry = _plugin(requires=(RobotScene,), provides=(ConvexObstacles,))
    with pytest.raises(ConfigError) as err:
        load_pipeline(tiny2d, ["visibility.backend=convex-boxes"], registry=registry)
    assert "visibility.backend" in str(err.value) and "RobotScene" in str(err.value)
    assert "scene backend 'polytope'" in str(err.value)


def test_declared_capability_is_checked_on_the_loaded_object(tiny2d):
    class Liar(ConvexBoxesVisibility):
        def checker(self, scene):
            from vcc_polytope.checker import PolytopeChecker

            inner = PolytopeChecker(scene)
            box = CollisionChecker.__new__(CollisionChecker)
            CollisionChecker.__init__(box)
            box.lower, box.upper = inner.lower, inner.upper
            return box  # no convex_obstacles()

    mod = types.SimpleNamespace()
    mod.vcc_register_backends = hookimpl(
        lambda: [Backend("visibility", "liar", Liar, requires=(ConvexScene,), provides=(ConvexObstacles,))]
    )
    registry = load_registry([(mod, "liar 0.1")])
    config = load_pipeline(tiny2d, ["visibility.backend=liar"], registry=registry)
    with pytest.raises(StageError) as err:
        load(config)
    assert "liar" in str(err.value) and "ConvexObstacles" in str(err.value)


def test_capabilities_must_be_protocols():
    with pytest.raises(ValueError, match="Protocol"):
        Backend("inflator", "old-style", object, requires={"convex-obstacles"})


def test_scene_backend_by_suffix_and_explicit(tiny2d, tmp_path):
    config = load_pipeline(tiny2d)
    assert config.scene.backend == "polytope" and config.resolved()["scene"]["backend"] == "polytope"
    odd = tmp_path / "scene.txt"
    odd.write_text((tiny2d.parent / "scene.toml").read_text())
    with pytest.raises(ConfigError) as err:
        load_pipeline(tiny2d, [f"scene.file={odd}"])
    assert "scene.backend" in str(err.value) and "polytope (.toml" in str(err.value)
    ok = load_pipeline(tiny2d, [f"scene.file={odd}", "scene.backend=polytope"])
    assert load(ok).checker.dimension == 2


def test_unknown_scene_key_names_the_scene_backend(tiny2d):
    with pytest.raises(ConfigError) as err:
        load_pipeline(tiny2d, ["scene.weld_joints=['a']"])
    assert "scene.weld_joints" in str(err.value)


def test_view_gives_the_run_checker_or_another_built_once(tiny2d):
    from vcc_pipeline.context import RunContext

    registry = _plugin(requires=(ConvexScene,), provides=(ConvexObstacles,))
    config = load_pipeline(tiny2d, registry=registry)
    loaded = load(config)
    ctx = RunContext(config, loaded.checker, scene=loaded.scene)
    assert ctx.view("polytope") is loaded.checker
    other = ctx.view("convex-boxes")
    assert isinstance(other, ConvexBoxes) and ctx.view("convex-boxes") is other
    with pytest.raises(ConfigError, match="did you mean 'polytope'"):
        ctx.view("polytop")


def test_backend_without_its_method_is_one_clear_error(tmp_path, tiny2d):
    site = _fake_distribution(
        tmp_path / "site",
        "half-done",
        "half_done_mod",
        """
        from vcc_pipeline import Backend, hookimpl

        class Inflator:
            def __init__(self, params):
                pass

            def grow(self, ctx, ellipsoids, points, regions):  # should be inflate()
                return []

        @hookimpl
        def vcc_register_backends():
            return [Backend("inflator", "half", Inflator)]
        """,
    )
    env = _env(site)
    proc = _vcc("plugins", env=env)
    assert proc.returncode == 1
    assert "inflator backend 'half'" in proc.stderr and "half-done 1.0" in proc.stderr
    assert "inflate()" in proc.stderr and "Traceback" not in proc.stderr
    proc = _vcc("validate", tiny2d, "--set", "inflator.backend=half", env=env)
    assert proc.returncode == 2 and "inflator.backend" in proc.stderr
    assert "half-done 1.0" in proc.stderr and "inflate()" in proc.stderr


# -- optional extras ------------------------------------------------------------------
BLOCKER = """
import os, sys
_BLOCK = set(os.environ["VCC_TEST_BLOCK"].split(","))
class _Blocker:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in _BLOCK:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None
sys.meta_path.insert(0, _Blocker())
"""
OPTIONAL = "pydrake,pybullet,fcl,rerun,ortools,yourdfpy,trimesh,numba,ray"


@pytest.fixture
def bare_env(tmp_path):
    """The environment of an install without any extra: optional libraries unimportable."""
    import os

    site = tmp_path / "bare-site"
    site.mkdir()
    (site / "sitecustomize.py").write_text(BLOCKER)
    env = dict(os.environ, PYTHONPATH=str(site), VCC_TEST_BLOCK=OPTIONAL)
    return env


def test_bare_install_runs_polytope_pipelines(bare_env, tmp_path):
    from .test_plugin_author import ROOT

    proc = _vcc("run", ROOT / "pipelines" / "rooms2d.toml", "--out", tmp_path / "r", env=bare_env)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "r" / "regions.yaml").is_file()


def test_backend_without_its_extra_names_the_install_command(bare_env, tiny2d):
    proc = _vcc("validate", tiny2d, "--set", "clique_cover.backend=cpsat", env=bare_env)
    assert proc.returncode == 2
    assert "clique_cover.backend" in proc.stderr and "ortools" in proc.stderr
    assert "pip install 'vcc-pipeline[cpsat]'" in proc.stderr
    proc = _vcc("validate", tiny2d, "--set", "trace.rerun=x.rrd", env=bare_env)
    assert proc.returncode == 2 and "pip install 'vcc-pipeline[rerun]'" in proc.stderr
