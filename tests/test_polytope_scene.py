"""Polytope scene files: validation, clipping, vertices, the Village generator."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest

from vcc_pipeline.errors import InputError, SceneError
from vcc_polytope.scene import load_scene, scene_from_dict, scene_to_toml
from vcc_polytope.village import generate_village, village_toml
from vcc_polytope.village import main as village_main

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "scenes"


def scene_file(tmp_path: Path, text: str, name: str = "scene.toml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def box_scene(*boxes, lower=(0.0, 0.0), upper=(10.0, 10.0)):
    return scene_from_dict(
        {
            "domain": {"lower": list(lower), "upper": list(upper)},
            "obstacles": [{"lower": list(lo), "upper": list(hi)} for lo, hi in boxes],
        }
    )


# -- committed scenes -------------------------------------------------------------------
def test_committed_scenes_load():
    rooms = load_scene(SCENES / "rooms2d.toml")
    assert rooms.dimension == 2 and rooms.num_dropped == 0
    assert sum(o.kind == "polytope" for o in rooms.obstacles) == 1
    four = load_scene(SCENES / "boxes4d.toml")
    assert four.dimension == 4 and four.num_obstacles >= 3
    village = load_scene(SCENES / "village.toml")
    assert village.dimension == 3 and village.num_obstacles > 400
    assert village.is_box.all() and village.num_dropped == 0
    np.testing.assert_array_equal(village.lower, [-0.5, -0.5, 0.0])
    np.testing.assert_array_equal(village.upper, [39.5, 39.5, 10.0])


def test_committed_village_regenerates_exactly():
    text = (SCENES / "village.toml").read_text()
    cmd = "python -m vcc_polytope.village --seed 0 --side 39 --height 10 --density 0.15"
    assert cmd in text.splitlines()[3]
    assert text == village_toml(0, 39, 10.0, 0.15, out="scenes/village.toml")


# -- the Village generator --------------------------------------------------------------
def test_village_is_deterministic_and_seeded():
    a = generate_village(0, side=14, height=6.0)
    assert a == generate_village(0, side=14, height=6.0)
    assert a != generate_village(1, side=14, height=6.0)


def test_village_structure():
    lower, upper, obs = generate_village(3, side=19, height=8.0, density=0.3)
    assert lower == [-0.5, -0.5, 0.0] and upper == [19.5, 19.5, 8.0]
    names = [o["name"] for o in obs]
    runs = [o for o in obs if o["name"].startswith("building")]
    # walk starts at (i + 1) % 5 == 0: cells 4, 9, 14 on each axis, 3 x 3 buildings.
    by_building: dict[str, list] = {}
    for o in runs:
        by_building.setdefault(o["name"].split("-")[0], []).append(o)
    assert len(by_building) == 9
    cells = set()
    for boxes in by_building.values():
        walk = set()
        for o in boxes:
            lo, hi = np.array(o["lower"]), np.array(o["upper"])
            assert lo[2] == 0.0 and hi[2] == 8.0
            size = hi[:2] - lo[:2]
            assert min(size) == 1.0 and 1.0 <= max(size) <= 6.0  # one straight run
            assert np.array_equal(lo[:2], np.round(lo[:2]))  # on the cell grid
            walk |= {
                (int(x), int(y)) for x in range(int(lo[0]), int(hi[0])) for y in range(int(lo[1]), int(hi[1]))
            }
        starts = [c for c in walk if (c[0] + 1) % 5 == 0 and (c[1] + 1) % 5 == 0]
        assert starts and 2 <= len(walk) <= 6  # 5 moves visit at most 6 cells
        # the walk is connected: every cell but the start has a 4-neighbour in the walk
        assert all(
            any((x + dx, y + dy) in walk for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1))) for x, y in walk
        )
        cells |= walk
    for o in obs:
        lo, hi = np.array(o["lower"]), np.array(o["upper"])
        if o["name"].startswith("building"):
            continue
        cell = tuple(np.floor((lo[:2] + hi[:2]) / 2).astype(int))
        assert cell not in cells  # vegetation only on cells without a building
        np.testing.assert_allclose((lo[:2] + hi[:2]) / 2, np.array(cell) + 0.5)
        if o["name"].endswith("-trunk"):
            np.testing.assert_allclose(hi[:2] - lo[:2], [0.2, 0.2])
            assert lo[2] == 0.0 and 0.5 <= hi[2] <= 8.0 - 1.0
        elif o["name"].endswith("-foliage"):
            np.testing.assert_allclose(hi - lo, [1.0, 1.0, 1.0])
            assert lo[2] >= 0.5 and hi[2] <= 8.0
        else:
            assert o["name"].startswith("bush")
            w = (hi[0] - lo[0]) / 2
            assert 0.1 <= w <= 0.35
            assert lo[2] == 0.0 and hi[2] == pytest.approx(4 * w)
    trees = sum(n.endswith("-trunk") for n in names)
    bushes = sum(n.startswith("bush") for n in names)
    free_cells = 19 * 19 - len(cells & {(i, j) for i in range(19) for j in range(19)})
    assert 0.15 * free_cells < trees + bushes < 0.45 * free_cells
    assert trees > 0 and bushes > 0


def test_village_follows_the_authors_draw_order():
    """Seed s draws from RandomState(s), the first draw being the first building's
    first move: its first run goes from cell (4, 4) along DIRECTIONS[randint(0, 4)]."""
    from vcc_polytope.village import DIRECTIONS

    for seed in range(4):
        first = generate_village(seed, side=9, height=5.0)[2][0]
        d = DIRECTIONS[np.random.RandomState(seed).randint(0, 4)]
        lo, hi = np.array(first["lower"][:2]), np.array(first["upper"][:2])
        a, b = np.array([4, 4]), np.array([4, 4]) + d
        assert np.all(lo <= np.minimum(a, b)) and np.all(hi >= np.maximum(a, b) + 1)
        across = 1 - np.abs(d)  # the run is one cell wide across its direction
        assert (hi - lo) @ across == 1


def test_village_cli_writes_a_loadable_scene(tmp_path):
    out = tmp_path / "v.toml"
    assert village_main(["--seed", "2", "--side", "9", "--height", "5", "--out", str(out)]) == 0
    text = out.read_text()
    assert f"--seed 2 --side 9 --height 5 --density 0.15 --out {out}" in text
    scene = load_scene(out)
    assert scene.dimension == 3 and scene.num_obstacles == len(generate_village(2, 9, 5.0)[2])


# -- clipping, vertices, dropping -------------------------------------------------------
def test_boxes_are_clipped_and_outside_ones_dropped():
    s = box_scene(
        ((-1.0, 2.0), (1.0, 3.0)),  # sticks out on the left: clipped
        ((11.0, 1.0), (12.0, 2.0)),  # outside
        ((-2.0, 5.0), (0.0, 6.0)),  # touches the domain only on its boundary
        ((4.0, 4.0), (4.0, 6.0)),  # flat box: kept
    )
    assert s.num_obstacles == 2 and s.num_dropped == 2
    assert {d.index for d in s.dropped} == {1, 2}
    clipped, flat = s.obstacles
    np.testing.assert_array_equal(clipped.vertices.min(axis=0), [0.0, 2.0])
    np.testing.assert_array_equal(clipped.vertices.max(axis=0), [1.0, 3.0])
    assert clipped.vertices.shape == (4, 2)
    assert flat.vertices.shape == (2, 2)
    # Stacked arrays.
    assert s.facet_A.shape == (8, 2) and list(s.facet_start) == [0, 4, 8]
    assert s.vertices.shape == (6, 2) and list(s.vertex_start) == [0, 4, 6]


def test_polytope_vertices_and_clipping():
    tri = {"A": [[0.0, -1.0], [-2.0, 1.0], [2.0, 1.0]], "b": [-6.5, 3.5, 13.5], "name": "t"}
    s = scene_from_dict({"domain": {"lower": [0, 0], "upper": [10, 10]}, "obstacles": [tri]})
    (o,) = s.obstacles
    assert o.name == "t" and o.kind == "polytope"
    got = sorted(map(tuple, np.round(o.vertices, 9)))
    assert got == [(1.5, 6.5), (2.5, 8.5), (3.5, 6.5)]
    np.testing.assert_allclose(np.linalg.norm(o.A, axis=1), 1.0)
    # A half-plane x + y >= 15 is clipped to the domain's corner triangle.
    s = scene_from_dict(
        {"domain": {"lower": [0, 0], "upper": [10, 10]}, "obstacles": [{"A": [[-1.0, -1.0]], "b": [-15.0]}]}
    )
    got = sorted(map(tuple, np.round(s.obstacles[0].vertices, 9)))
    assert got == [(5.0, 10.0), (10.0, 5.0), (10.0, 10.0)]
    assert np.all(s.obstacles[0].vertices @ s.obstacles[0].A.T <= s.obstacles[0].b + 1e-9)


def test_empty_and_outside_polytopes_are_dropped():
    s = scene_from_dict(
        {
            "domain": {"lower": [0, 0], "upper": [10, 10]},
            "obstacles": [
                {"A": [[1.0, 0.0], [-1.0, 0.0]], "b": [1.0, -2.0]},  # empty
                {"A": [[-1.0, 0.0], [1.0, 0.0], [0, 1], [0, -1]], "b": [-12, 13, 1, 0]},  # outside
                {"A": [[1.0, 0.0], [-1.0, 0.0], [0, 1], [0, -1]], "b": [0, 1, 1, 0]},  # touches x=0
            ],
        }
    )
    assert s.num_obstacles == 0 and s.num_dropped == 3
    reasons = [d.reason for d in s.dropped]
    assert "empty" in reasons[0] and "outside" in reasons[1] and "boundary" in reasons[2]


def test_flat_polytope_is_an_error():
    flat = {"A": [[1.0, 0.0], [-1.0, 0.0], [0, 1], [0, -1]], "b": [3, -3, 5, -1]}
    with pytest.raises(SceneError, match=r"obstacles\[0\].*empty interior.*box"):
        scene_from_dict({"domain": {"lower": [0, 0], "upper": [10, 10]}, "obstacles": [flat]})


def test_padding_grows_every_obstacle():
    tri = {"A": [[0.0, -1.0], [-2.0, 1.0], [2.0, 1.0]], "b": [-6.5, 3.5, 13.5]}
    s = scene_from_dict(
        {
            "domain": {"lower": [0, 0], "upper": [10, 10]},
            "obstacles": [
                {"lower": [2.0, 2.0], "upper": [3.0, 3.0]},
                tri,
                {"lower": [10.1, 1.0], "upper": [11.0, 2.0]},  # outside, enters when padded
            ],
        }
    )
    assert s.num_obstacles == 2
    p = s.padded(0.25)
    assert p.padding == 0.25 and p.num_obstacles == 3
    np.testing.assert_allclose(p.obstacles[0].vertices.min(axis=0), [1.75, 1.75])
    np.testing.assert_allclose(p.obstacles[0].vertices.max(axis=0), [3.25, 3.25])
    np.testing.assert_allclose(p.obstacles[1].b[:3], s.obstacles[1].b[:3] + 0.25)
    np.testing.assert_allclose(p.obstacles[2].vertices.min(axis=0), [9.85, 0.75])
    assert s.padded(0.0) is s


def test_scene_to_toml_round_trip(tmp_path):
    obs = [
        {"name": 'a "box"', "lower": [0.5, -0.0], "upper": [1.0, 2.0]},
        {"A": [[1.0, 1.0], [-1.0, 0.0], [0.0, -1.0]], "b": [3.0, -0.5, -0.5]},
    ]
    text = scene_to_toml([0, 0], [4, 4], obs, header="two obstacles\nline two")
    assert text.startswith("# two obstacles\n# line two\n")
    s = load_scene(scene_file(tmp_path, text))
    assert s.num_obstacles == 2 and s.obstacles[0].name == 'a "box"'


# -- errors ---------------------------------------------------------------------------
def test_missing_file(tmp_path):
    with pytest.raises(SceneError, match="not found") as e:
        load_scene(tmp_path / "nope.toml")
    assert "nope.toml" in str(e.value)
    assert isinstance(e.value, InputError)


def test_malformed_toml(tmp_path):
    p = scene_file(tmp_path, "[domain]\nlower = [0, 0\n")
    with pytest.raises(SceneError, match="not valid TOML") as e:
        load_scene(p)
    assert str(p) in str(e.value)


DOMAIN = "[domain]\nlower = [0.0, 0.0]\nupper = [10.0, 10.0]\n"
OB = "[[obstacles]]\n"
GOOD_BOX = OB + "lower = [1.0, 1.0]\nupper = [2.0, 2.0]\n"

BAD = {
    "unknown top-level key": ("colour = 'red'\n" + DOMAIN, ["colour", "unknown key", "domain, obstacles"]),
    "no domain": (GOOD_BOX, ["domain", "missing"]),
    "domain not a table": ("domain = 3\n", ["domain = 3", "expected a table"]),
    "domain lower missing": ("[domain]\nupper = [1.0, 1.0]\n", ["domain.lower", "missing"]),
    "domain wrong type": (
        "[domain]\nlower = [0.0, 'a']\nupper = [1.0, 1.0]\n",
        ["domain.lower[1]", "'a'", "expected a number"],
    ),
    "domain bool": (
        "[domain]\nlower = [0.0, true]\nupper = [1.0, 1.0]\n",
        ["domain.lower[1]", "expected a number"],
    ),
    "domain not an array": (
        "[domain]\nlower = 0.0\nupper = [1.0, 1.0]\n",
        ["domain.lower", "expected an array"],
    ),
    "domain 1-D": ("[domain]\nlower = [0.0]\nupper = [1.0]\n", ["domain.lower", "at least 2"]),
    "domain dims differ": (
        "[domain]\nlower = [0.0, 0.0]\nupper = [1.0, 1.0, 1.0]\n",
        ["domain.upper", "expected 2 numbers"],
    ),
    "domain inf": ("[domain]\nlower = [0.0, 0.0]\nupper = [1.0, inf]\n", ["domain.upper[1]", "finite"]),
    "domain nan": ("[domain]\nlower = [nan, 0.0]\nupper = [1.0, 1.0]\n", ["domain.lower[0]", "finite"]),
    "domain lower >= upper": (
        "[domain]\nlower = [0.0, 5.0]\nupper = [1.0, 5.0]\n",
        ["domain.upper[1]", "must exceed", "5.0"],
    ),
    "obstacles not an array": (
        DOMAIN + "[obstacles]\nlower = [1.0, 1.0]\n",
        ["obstacles", "expected an array of tables"],
    ),
    "unknown obstacle key": (
        GOOD_BOX.replace("lower", "colour = 1\nlower"),
        ["obstacles[0].colour", "unknown key", "lower, upper, A, b"],
    ),
    "box upper missing": (OB + "lower = [1.0, 1.0]\n", ["obstacles[0].upper", "missing"]),
    "box wrong dimension": (
        GOOD_BOX + OB + "lower = [1.0, 1.0, 1.0]\nupper = [2.0, 2.0]\n",
        ["obstacles[1].lower", "expected 2 numbers", "got 3"],
    ),
    "box lower > upper": (
        OB + "lower = [1.0, 3.0]\nupper = [2.0, 2.0]\n",
        ["obstacles[0].upper[1]", "below", "3.0"],
    ),
    "box non-finite": (OB + "lower = [1.0, -inf]\nupper = [2.0, 2.0]\n", ["obstacles[0].lower[1]", "finite"]),
    "box string": (OB + "lower = '1.0'\nupper = [2.0, 2.0]\n", ["obstacles[0].lower", "expected an array"]),
    "both box and A/b": (
        OB + "lower = [1.0, 1.0]\nupper = [2.0, 2.0]\nA = [[1.0, 0.0]]\nb = [1.0]\n",
        ["obstacles[0]", "both box keys", "H-polytope keys"],
    ),
    "neither": (OB + "name = 'x'\n", ["obstacles[0]", "neither"]),
    "name not a string": (GOOD_BOX + "name = 3\n", ["obstacles[0].name", "expected a string"]),
    "A missing b": (OB + "A = [[1.0, 0.0]]\n", ["obstacles[0].b", "missing"]),
    "A empty": (OB + "A = []\nb = []\n", ["obstacles[0].A", "non-empty"]),
    "A not rows": (OB + "A = [1.0, 0.0]\nb = [1.0]\n", ["obstacles[0].A[0]", "row"]),
    "A wrong width": (
        OB + "A = [[1.0, 0.0], [1.0, 0.0, 2.0]]\nb = [1.0, 2.0]\n",
        ["obstacles[0].A[1]", "expected 2 numbers", "got 3"],
    ),
    "A non-finite": (OB + "A = [[1.0, nan]]\nb = [1.0]\n", ["obstacles[0].A[0][1]", "finite"]),
    "A zero row": (OB + "A = [[1.0, 0.0], [0.0, 0.0]]\nb = [1.0, 1.0]\n", ["obstacles[0].A[1]", "zero"]),
    "b wrong length": (
        OB + "A = [[1.0, 0.0], [0.0, 1.0]]\nb = [1.0]\n",
        ["obstacles[0].b", "expected 2 numbers", "got 1"],
    ),
    "b not an array": (OB + "A = [[1.0, 0.0]]\nb = 1.0\n", ["obstacles[0].b", "expected 1"]),
    "b wrong type": (OB + "A = [[1.0, 0.0]]\nb = ['x']\n", ["obstacles[0].b[0]", "number"]),
    "flat H-polytope": (
        OB + "A = [[1.0, 0.0], [-1.0, 0.0]]\nb = [3.0, -3.0]\n",
        ["obstacles[0]", "empty interior", "box", "thickness"],
    ),
    "unknown domain key": (
        "[domain]\nlower = [0.0, 0.0]\nupper = [1.0, 1.0]\nmid = 1\n",
        ["domain.mid", "unknown key", "lower, upper"],
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_scene_is_one_clear_error(tmp_path, case):
    text, needles = BAD[case]
    if "domain" not in text and case != "no domain":
        text = DOMAIN + text
    p = scene_file(tmp_path, text)
    with pytest.raises(SceneError) as e:
        load_scene(p)
    msg = str(e.value)
    assert msg.startswith(str(p)), msg
    for needle in needles:
        assert needle in msg, f"{needle!r} not in {msg!r}"
