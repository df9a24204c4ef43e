"""Hostile input: random and mutated pipeline and scene files never cause a traceback.

`vcc validate` on any file ends with status 0 (the file happened to be valid) or 2 with
one message naming the file; any other outcome (an exception escaping, status 1) fails.
Hand-picked bad inputs check that the message also names the key and the allowed values.
"""

from __future__ import annotations

import contextlib
import io
import shutil
import string
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vcc_pipeline.cli import main

ROOT = Path(__file__).resolve().parents[1]
PIPELINE = (ROOT / "pipelines" / "rooms2d.toml").read_text()
SCENE = (ROOT / "scenes" / "rooms2d.toml").read_text()
URDF = (ROOT / "scenes" / "flipper3.urdf").read_text()
FLIPPER = (ROOT / "pipelines" / "flipper3.toml").read_text()

SETTINGS = settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large]
)


def _mutations(text: str):
    """Text edits: delete, duplicate, replace or insert a span."""
    n = len(text)
    pos = st.integers(0, n)
    junk = st.text(alphabet=string.printable + "[]{}=\"'\\\u00e9\u0000", max_size=12)

    def apply(edit):
        kind, i, j, s = edit
        i, j = sorted((i, j))
        j = min(j, i + 40)
        if kind == "delete":
            return text[:i] + text[j:]
        if kind == "duplicate":
            return text[:j] + text[i:j] + text[j:]
        if kind == "replace":
            return text[:i] + s + text[j:]
        return text[:i] + s + text[i:]

    edit = st.tuples(st.sampled_from(["delete", "duplicate", "replace", "insert"]), pos, pos, junk)
    return st.lists(edit, min_size=1, max_size=4).map(lambda edits: _fold(text, edits, apply))


def _fold(text, edits, apply):
    for e in edits:
        text = apply(e) if len(text) else text
    return text


def _numbers():
    return st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-(10**6), 10**6))


def _values():
    scalar = st.one_of(_numbers(), st.booleans(), st.text(max_size=8))
    return st.recursive(scalar, lambda inner: st.lists(inner, max_size=4), max_leaves=8)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return {float("inf"): "inf", float("-inf"): "-inf"}.get(v, "nan" if v != v else repr(v))
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return '"' + v.encode("unicode_escape").decode("ascii").replace('"', '\\"') + '"'
    return "[" + ", ".join(_toml_value(x) for x in v) + "]"


def _check(pipeline_text: str, scene_text: str, scene_name: str = "rooms2d.toml") -> tuple[int, str, Path]:
    """``vcc validate`` on the files in a fresh folder: (status, stderr, folder). Status 2
    must be one message that names one of the files given (the pipeline or its scene)."""
    root = Path(tempfile.mkdtemp(prefix="vcc-hostile-"))
    try:
        (root / "pipelines").mkdir()
        (root / "scenes").mkdir()
        path = root / "pipelines" / "p.toml"
        path.write_text(pipeline_text, encoding="utf-8", errors="surrogatepass")
        (root / "scenes" / scene_name).write_text(scene_text, encoding="utf-8", errors="surrogatepass")
        for mesh in (ROOT / "scenes").glob("*.obj"):
            shutil.copy(mesh, root / "scenes")
        err = io.StringIO()
        with contextlib.redirect_stderr(err):
            code = main(["validate", str(path)])
        err = err.getvalue()
        assert code in (0, 2), f"exit status {code}: {err}"
        if code == 2:
            assert err.startswith("vcc: error: ") and "Traceback" not in err, err
            assert str(root) in err, err  # names the file at fault
        return code, err, root
    finally:
        shutil.rmtree(root, ignore_errors=True)


def _error(pipeline_text: str, scene_text: str) -> tuple[str, Path]:
    code, err, root = _check(pipeline_text, scene_text)
    assert code == 2, err
    return err, root


@SETTINGS
@given(text=_mutations(PIPELINE))
def test_mutated_pipeline(text):
    _check(text, SCENE)


@SETTINGS
@given(text=_mutations(SCENE))
def test_mutated_polytope_scene(text):
    _check(PIPELINE, text)


KEYS = {
    "pipeline": ["name", "seed", "coverage_threshold", "max_iterations", "time_limit_s", "bogus"],
    "sampler": ["backend", "num_samples", "max_draws_factor"],
    "visibility": ["backend", "padding", "edge_step"],
    "clique_cover": ["backend", "min_clique_size", "restarts"],
    "ellipsoid": ["backend", "solver", "tolerance"],
    "inflator": ["backend", "order"],
    "coverage": ["backend", "num_samples", "confidence", "stop_on"],
    "scene": ["file"],
    "trace": ["rerun"],
}


@SETTINGS
@given(data=st.data())
def test_random_pipeline_values(data):
    lines = []
    for section, keys in KEYS.items():
        chosen = data.draw(st.lists(st.sampled_from(keys), unique=True, max_size=len(keys)))
        lines.append(f"[{section}]")
        for key in chosen:
            lines.append(f"{key} = {_toml_value(data.draw(_values()))}")
    _check("\n".join(lines) + "\n", SCENE)


@SETTINGS
@given(data=st.data())
def test_random_polytope_scenes(data):
    n = data.draw(st.integers(1, 4))
    vec = st.lists(_numbers(), min_size=max(0, n - 1), max_size=n + 1)
    lines = ["[domain]", f"lower = {_toml_value(data.draw(vec))}", f"upper = {_toml_value(data.draw(vec))}"]
    for _ in range(data.draw(st.integers(0, 4))):
        lines.append("[[obstacles]]")
        if data.draw(st.booleans()):
            lines += [f"lower = {_toml_value(data.draw(vec))}", f"upper = {_toml_value(data.draw(vec))}"]
        else:
            rows = data.draw(st.lists(vec, max_size=4))
            lines += [f"A = {_toml_value(rows)}", f"b = {_toml_value(data.draw(vec))}"]
    _check(PIPELINE, "\n".join(lines) + "\n")


@settings(max_examples=15, deadline=None, suppress_health_check=list(HealthCheck))
@given(text=_mutations(URDF))
def test_mutated_urdf(text):
    _check(FLIPPER, text, scene_name="flipper3.urdf")


def test_messages_name_the_problem():
    """Each message names the file, the key, the bad value and what is allowed."""
    err, root = _error(PIPELINE.replace("num_samples = 200", "num_samples = -5"), SCENE)
    assert f"{root / 'pipelines' / 'p.toml'}: sampler.num_samples = -5: out of range" in err
    assert "(allowed: 1 <= value)" in err
    err, root = _error(PIPELINE, SCENE.replace("upper = [10.0, 10.0]", "upper = [10.0]", 1))
    assert f"{root / 'scenes' / 'rooms2d.toml'}: domain.upper = [10.0]:" in err
    assert "(allowed: an array of 2 numbers)" in err


@pytest.mark.parametrize(
    "old, new, where, allowed",
    [
        (
            'backend = "greedy"',
            'backend = "nope"',
            "clique_cover.backend = 'nope'",
            ["greedy", "cpsat", "singletons"],
        ),
        (
            "[pipeline]",
            "[pipeline]\nbogus = 1",
            "pipeline.bogus: unknown key",
            ["coverage_threshold", "max_iterations", "seed", "time_limit_s"],
        ),
        ("[sampler]", "[sampler]\nnum_sample = 3", "sampler.num_sample: unknown key", ["num_samples"]),
        ("[pipeline]", "[pipelin]", "pipelin", ["pipeline", "sampler", "scene"]),
    ],
)
def test_pipeline_messages_name_key_and_allowed_values(old, new, where, allowed):
    assert old in PIPELINE
    err, root = _error(PIPELINE.replace(old, new, 1), SCENE)
    assert f"{root / 'pipelines' / 'p.toml'}: " in err and where in err, err
    listed = err.split("(allowed: ", 1)[1]
    assert all(a in listed for a in allowed), err


@pytest.mark.parametrize(
    "scene, where, allowed",
    [
        (
            "[domain]\nlower = [0.0, 0.0]\nupper = [1.0, 1.0]\nbogus = 1\n",
            "domain.bogus: unknown key",
            "lower, upper",
        ),
        (
            "[domain]\nlower = [0.0, 0.0]\nupper = [4.0, 4.0]\n[[obstacles]]\nlower = [1.0, 1.0]\n",
            "obstacles[0].upper: required key is missing",
            "an array of 2 numbers",
        ),
        ("[domain]\nlower = [1.0, 0.0]\nupper = [0.0, 1.0]\n", "domain.upper[0] = 0.0:", "a number > 1.0"),
        (
            "[domain]\nlower = [0.0, 0.0]\nupper = [1.0, 1.0]\n[[obstacles]]\nlower = [0.1, 0.1, 0.1]\n"
            "upper = [0.2, 0.2, 0.2]\n",
            "obstacles[0].lower = [0.1, 0.1, 0.1]:",
            "an array of 2 numbers",
        ),
    ],
)
def test_scene_messages_name_key_and_allowed_values(scene, where, allowed):
    err, root = _error(PIPELINE, scene)
    assert f"{root / 'scenes' / 'rooms2d.toml'}: {where}" in err, err
    assert f"(allowed: {allowed})" in err, err


def test_config_error_can_be_given_its_file():
    """A backend raises without the file; its caller names it (``ConfigError.with_file``)."""
    from vcc_pipeline.errors import ConfigError

    bare = ConfigError("no link of that name", key="scene.base_link", value="nope", allowed=["base", "l1"])
    named = bare.with_file("p.toml")
    assert str(named) == "p.toml: scene.base_link = 'nope': no link of that name (allowed: base, l1)"
    assert (named.file, named.key, named.value) == ("p.toml", "scene.base_link", "nope")
    assert named.allowed == ["base", "l1"]
    assert named.with_file("other.toml") is named


def test_unparsable_scene_names_the_file_and_line():
    err, root = _error(PIPELINE, "[domain\n")
    assert f"{root / 'scenes' / 'rooms2d.toml'}: not valid TOML:" in err and "line 1" in err, err


def test_scene_paths_resolve_against_the_file(tmp_path, capsys):
    """A relative scene path is resolved against the pipeline's folder, and the error
    shows the resolved path rather than guessing elsewhere."""
    (tmp_path / "sub").mkdir()
    p = tmp_path / "sub" / "p.toml"
    p.write_text(PIPELINE.replace('"../scenes/rooms2d.toml"', '"../../elsewhere/scene.toml"'))
    assert main(["validate", str(p)]) == 2
    err = capsys.readouterr().err
    missing = (tmp_path.parent / "elsewhere" / "scene.toml").resolve()
    assert f"{p}: scene.file = '{missing}': scene file not found" in err, err
