"""The Table I script (benchmarks/table1.py): a tiny VCC-against-IOS comparison on Village."""

from __future__ import annotations

import importlib.util
import json
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# A number standing alone (not part of a name such as `iiwa7`, `ur3-5dof`, `x86_64`).
NUMBER = re.compile(r"(?<![\w./])(?<![A-Za-z]-)(\d+(?:\.\d+)?(?:e[+-]?\d+)?)(?![\w.])")


@pytest.fixture(scope="module")
def table1():
    spec = importlib.util.spec_from_file_location("table1", ROOT / "benchmarks" / "table1.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["table1"] = module  # dataclasses look their module up while being defined
    spec.loader.exec_module(module)
    yield module
    sys.modules.pop("table1", None)


def _leaves(value):
    """Every number in a JSON value, strings (commands, overrides) included."""
    if isinstance(value, bool):
        return
    if isinstance(value, (int, float)):
        yield float(value)
    elif isinstance(value, str):
        yield from (float(t) for t in NUMBER.findall(value))
    elif isinstance(value, dict):
        for v in value.values():
            yield from _leaves(v)
    elif isinstance(value, (list, tuple)):
        for v in value:
            yield from _leaves(v)


def _unit(token: str) -> float:
    """Half the unit in the last place of a rendered number: how far rounding moved it."""
    mantissa, _, exp = token.partition("e")
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    return 0.5 * 10.0 ** (int(exp or 0) - decimals)


def _unexplained(text: str, pool: set[float]) -> list[str]:
    return [
        t for t in NUMBER.findall(text) if not any(abs(float(t) - v) <= _unit(t) * (1 + 1e-9) for v in pool)
    ]


def test_later_override_of_a_key_replaces_the_earlier(table1):
    merged = table1.merge_overrides(["a.b=1", "c=2"], ["a.b=3"])
    assert merged == ["c=2", "a.b=3"]


def test_number_check_catches_a_stale_number():
    """The check the tiny render must pass fails on a number from nowhere."""
    assert (
        _unexplained(
            "| village | 93 | 0.801 ± 0.0 | 1.7e+03 | ur3-5dof | iiwa7 |", {93.0, 0.8012, 0.0, 1720.0}
        )
        == []
    )
    assert _unexplained("VCC 125 / 111 regions, 87.3 ± 3.8", {125.0, 87.31, 3.8}) == ["111"]


def test_tiny_comparison_on_village(table1, tmp_path):
    out, rows_file = tmp_path / "results.md", tmp_path / "rows.json"
    argv = ["--envs", "village", "--seeds", "0", "--tiny", "--out", str(out), "--json", str(rows_file)]
    table1.main(argv)
    rows = json.loads(rows_file.read_text())
    by_method = {r["method"]: r for r in rows}
    assert set(by_method) == {"vcc", "ios"}
    for r in rows:
        assert r["terminated_by"] == "coverage"
        assert r["coverage_estimate"] >= 0.5
        assert r["coverage_measured"] > 0.4
        assert r["regions_in_collision"] == 0
        assert r["verify"]["samples"] == table1.TINY_VERIFY[0] and r["machine"]
    # The paper's claim, on the smallest budget: VCC needs fewer regions than IOS.
    vcc, ios = by_method["vcc"]["regions"], by_method["ios"]["regions"]
    assert vcc < ios
    status = table1.env_status(rows, "village")
    assert status.stopped == () and status.budgets == ("tiny",)
    assert status.seeds == {"vcc": [0], "ios": [0]}
    assert status.mean_regions == {"vcc": vcc, "ios": ios}
    ios_cov = by_method["ios"]["coverage_estimate"]
    assert status.comparison == table1.Comparison(
        "fewer", (table1.SeedOutcome(0, vcc, ios, "coverage", ios_cov, "fewer"),)
    )
    assert table1.env_status(rows, "iiwa7") is None

    text = out.read_text()
    # Every number in the file is one of its rows' (or computed from them: means, std 0
    # of one seed, the IOS / VCC ratios), the paper's, or one of the command's.
    pool = set(_leaves(rows)) | set(_leaves(argv)) | {0.0}
    paper = table1.PAPER.values()
    pool |= set(_leaves([[*p["vcc"], *p["ios"], p["alpha"], p["K"], p["s_min"]] for p in paper]))
    pool |= {p["ios"][k] / p["vcc"][k] for p in table1.PAPER.values() for k in (0, 2)}
    pool |= {ios / vcc, by_method["ios"]["wall_time_s"] / by_method["vcc"]["wall_time_s"]}
    assert _unexplained(text, pool) == []
    assert "Where we differ" not in text  # the discussion that was hard-coded
    assert table1.DISCUSSION_DOC in text and (ROOT / table1.DISCUSSION_DOC).exists()
    assert "| village | VCC | 1 |" in text and "| village | IOS | 1 |" in text
    assert "(--tiny)" in text
    assert "pipeline.coverage_threshold=0.5" in text and text.count("`pipeline.time_limit_s=") == 2
    assert "The runs were measured by:" in text and "--tiny --out" in text

    # --load: rows saved before are reused, not rerun; the table is rebuilt from them.
    again, only = tmp_path / "again.md", tmp_path / "only.md"
    table1.main(
        ["--envs", "village", "--seeds", "0", "--tiny", "--load", str(rows_file), "--out", str(again)]
    )
    table1.main(["--no-run", "--load", str(rows_file), "--out", str(only)])
    for other in (again, only):
        assert other.read_text().split("## Table", 1)[1] == text.split("## Table", 1)[1]


def _row(method, seed, regions, stop, cov):
    return {
        "env": "e",
        "method": method,
        "seed": seed,
        "regions": regions,
        "terminated_by": stop,
        "coverage_estimate": cov,
    }


def test_ios_stopped_early_with_more_regions_is_a_lower_bound(table1):
    rows = [
        _row("vcc", 0, 25, "coverage", 0.33),
        _row("ios", 0, 60, "time_limit", 0.25),
        _row("vcc", 1, 20, "coverage", 0.31),
        _row("ios", 1, 30, "coverage", 0.30),
    ]
    c = table1.seed_comparison(rows)
    assert c.verdict == "fewer"
    assert [(s.seed, s.vcc, s.ios, s.ios_stopped_by, s.outcome) for s in c.seeds] == [
        (0, 25, 60, "time_limit", "fewer"),
        (1, 20, 30, "coverage", "fewer"),
    ]
    rows[1]["regions"] = 10  # stopped with fewer regions: nothing is known
    c = table1.seed_comparison(rows)
    assert c.verdict == "undecided" and [s.outcome for s in c.seeds] == ["undecided", "fewer"]
    rows[3]["regions"] = 12  # both done and IOS fewer on seed 1
    rows[1]["regions"] = 60
    c = table1.seed_comparison(rows)
    assert c.verdict == "not fewer" and [s.outcome for s in c.seeds] == ["fewer", "not fewer"]


def test_nothing_to_compare(table1):
    """VCC stopped early, or no IOS run for its seed: no verdict, no seeds."""
    c = table1.seed_comparison(
        [
            _row("vcc", 0, 5, "time_limit", 0.2),
            _row("ios", 0, 9, "coverage", 0.5),
            _row("vcc", 1, 5, "coverage", 0.5),
        ]
    )
    assert c == table1.Comparison(None, ())
    status = table1.env_status([_row("vcc", 0, 5, "time_limit", 0.2)], "e")
    assert status.stopped == (("vcc", 0, "time_limit"),) and status.mean_regions is None


def test_committed_results_are_the_render_of_the_committed_rows(table1, tmp_path):
    """docs/results.md is what the script writes from docs/results-rows.json: no hand edits."""
    out = tmp_path / "results.md"
    table1.main(["--no-run", "--load", str(ROOT / "docs" / "results-rows.json"), "--out", str(out)])
    body = out.read_text().split("\n", 3)[3]  # the line naming the command differs
    assert body == (ROOT / "docs" / "results.md").read_text().split("\n", 3)[3]


def test_discussion_cites_rows_that_exist():
    """Every `rows env/method/seeds` citation in the hand-written discussion names rows
    that docs/results-rows.json holds."""
    rows = json.loads((ROOT / "docs" / "results-rows.json").read_text())
    have = {(r["env"], r["method"], r["seed"]) for r in rows}
    text = (ROOT / "docs" / "results-discussion.md").read_text()
    cited = re.findall(r"([a-z][\w-]*)/(vcc|ios)/(\d+)(?:-(\d+))?", text)
    assert len(cited) >= 10
    for env, method, first, last in cited:
        for seed in range(int(first), int(last or first) + 1):
            assert (env, method, seed) in have, (env, method, seed)
