"""``[pipeline] prune``: drop the regions alpha does not need, keeping components connected."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from vcc_pipeline.cli import main
from vcc_pipeline.config import load_pipeline
from vcc_pipeline.connectivity import connectivity
from vcc_pipeline.prune import greedy_order, prune_indices, reconnect, shortest_satisfying_prefix
from vcc_pipeline.runner import Run


def _graph(r: int, edges) -> sp.csr_array:
    i, j = np.array(edges).T
    return sp.csr_array(
        (np.ones(2 * len(edges), dtype=bool), (np.concatenate([i, j]), np.concatenate([j, i]))), shape=(r, r)
    )


def test_greedy_order_takes_the_largest_new_cover_first():
    # samples 0-5; region 0 covers 0-3, region 1 covers 3-5, region 2 covers 4, region 3: 0-1
    member = np.zeros((6, 4), dtype=bool)
    member[0:4, 0] = True
    member[3:6, 1] = True
    member[4, 2] = True
    member[0:2, 3] = True
    assert greedy_order(member) == [0, 1, 2, 3]  # 2 and 3 add nothing: index order
    member[:, 0] = False
    member[0:3, 0] = True  # now region 1 (3 samples) ties region 0 (3): lower index first
    assert greedy_order(member)[:2] == [0, 1]


def test_shortest_prefix_is_found_by_bisection():
    calls = []

    def satisfied(idx):
        calls.append(list(idx))
        return len(idx) >= 5

    assert shortest_satisfying_prefix(list(range(9, -1, -1)), satisfied) == 5
    assert all(c == sorted(c) for c in calls) and len(calls) <= 4


def test_reconnect_adds_the_regions_on_a_shortest_path():
    # path 0-1-2-3 with a shortcut 0-4-3 that is as long; 5-6 a second component
    graph = _graph(7, [(0, 1), (1, 2), (2, 3), (0, 4), (4, 5), (5, 3)])
    labels = np.zeros(7, dtype=int)
    assert reconnect({0, 3}, graph, labels) in ({0, 1, 2, 3}, {0, 4, 5, 3})
    assert reconnect({0, 2}, graph, labels) == {0, 1, 2}
    two = _graph(6, [(0, 1), (1, 2), (3, 4), (4, 5)])
    assert reconnect({0, 2, 3, 5}, two, np.array([0, 0, 0, 1, 1, 1])) == {0, 1, 2, 3, 4, 5}
    assert reconnect({0, 2}, two, np.array([0, 0, 0, 1, 1, 1])) == {0, 1, 2}  # 2nd dropped


def test_prune_indices_keeps_a_connected_cover():
    # a chain of 4 regions; samples only in regions 0 and 3: the cover is {0, 3}, and
    # regions 1 and 2 come back to keep the chain connected
    member = np.zeros((10, 4), dtype=bool)
    member[:5, 0] = True
    member[5:, 3] = True
    graph = _graph(4, [(0, 1), (1, 2), (2, 3)])
    kept, added = prune_indices(
        member, graph, np.zeros(4, dtype=int), lambda idx: member[:, idx].any(axis=1).mean() >= 0.9
    )
    assert kept == [0, 1, 2, 3] and added == 2


def _tiny(tiny2d, *overrides):
    config = load_pipeline(tiny2d, ["pipeline.trim_last_iteration=false", *overrides])
    return config, Run(config).execute()


def test_pruned_run_keeps_a_satisfying_connected_subset(tiny2d):
    config, full = _tiny(tiny2d, "pipeline.prune=none")
    _, pruned = _tiny(tiny2d, "pipeline.prune=greedy")
    entry = pruned.analysis["prune"]
    assert entry["method"] == "greedy" and entry["regions_before"] == len(full.regions)
    assert entry["ordered_on"] == "the coverage backend's samples"
    assert 0 < len(pruned.regions) < len(full.regions)
    assert entry["regions_removed"] == len(full.regions) - len(pruned.regions)
    # the kept regions are the unpruned run's, in order
    kept = entry["kept"]
    assert kept == sorted(kept)
    for i, r in zip(kept, pruned.regions):
        assert np.array_equal(r.A, full.regions[i].A) and np.array_equal(r.b, full.regions[i].b)
    assert pruned.coverage.satisfied and pruned.coverage.fraction >= config.coverage_threshold
    assert pruned.coverage.fraction <= full.coverage.fraction
    # each component of the unpruned regions stays connected among the kept ones
    from vcc_pipeline.scenes import load

    checker = load(config).checker
    before = connectivity(full.regions, checker.lower, checker.upper).labels
    after = np.array(pruned.analysis["connectivity"]["region_component"])
    for a in range(len(kept)):
        for b in range(len(kept)):
            if before[kept[a]] == before[kept[b]]:
                assert after[a] == after[b]


def test_prune_none_keeps_every_region_and_an_unfinished_run_is_not_pruned(tiny2d):
    _, full = _tiny(tiny2d, "pipeline.prune=none")
    assert "prune" not in full.analysis
    _, short = _tiny(
        tiny2d, "pipeline.prune=greedy", "pipeline.max_iterations=1", "pipeline.coverage_threshold=0.999"
    )
    entry = short.analysis["prune"]
    assert entry["regions_removed"] == 0 and "did not reach alpha" in entry["skipped"]


def test_unknown_prune_method_is_an_input_error(tiny2d, capsys):
    assert main(["validate", str(tiny2d), "--set", "pipeline.prune=exact"]) == 2
    err = capsys.readouterr().err
    assert "pipeline.prune" in err and "'none'" in err and "'greedy'" in err and "exact" in err


def test_prune_keeps_a_region_for_each_required_configuration():
    # regions 0 and 1 cover the samples; region 2 holds only a user's configuration
    member = np.zeros((10, 3), dtype=bool)
    member[:6, 0] = True
    member[6:, 1] = True
    graph = _graph(3, [(0, 1), (1, 2)])
    ok = lambda idx: member[:, idx].any(axis=1).mean() >= 0.9  # noqa: E731
    assert prune_indices(member, graph, np.zeros(3, dtype=int), ok)[0] == [0, 1]
    required = np.array([[False, False, True], [True, False, False]])
    assert prune_indices(member, graph, np.zeros(3, dtype=int), ok, required)[0] == [0, 1, 2]


def test_a_checkpoint_from_before_the_new_keys_resumes(tiny2d, tmp_path, capsys):
    import json

    out = tmp_path / "run"
    assert (
        main(
            [
                "run",
                str(tiny2d),
                "--out",
                str(out),
                "--set",
                "pipeline.max_iterations=1",
                "--set",
                "pipeline.coverage_threshold=0.95",
            ]
        )
        == 0
    )
    path = out / "checkpoint.json"
    data = json.loads(path.read_text())
    for key in ("prune", "fresh_coverage_samples", "overshoot"):
        del data["pipeline"]["pipeline"][key]
    path.write_text(json.dumps(data))
    assert main(["run", "--resume", str(out), "--set", "pipeline.max_iterations=2"]) == 0
    resolved = json.loads((out / "summary.json").read_text())["pipeline"]["pipeline"]
    defaults = ("greedy", 10000, 0.0)
    assert (resolved["prune"], resolved["fresh_coverage_samples"], resolved["overshoot"]) == defaults
    # the missing overshoot was compared at its default: changing it is refused
    # (pruning may change on resume: it acts only after the loop)
    assert main(["run", "--resume", str(out), "--set", "pipeline.overshoot=0.02"]) == 2
    assert "changed: pipeline.overshoot" in capsys.readouterr().err


def _greedy_trap() -> np.ndarray:
    """Six samples: region 0 covers 4, regions 1 and 2 three each and together all six;
    greedy takes region 0 first and then needs both others."""
    member = np.zeros((6, 3), dtype=bool)
    member[:4, 0] = True
    member[[0, 1, 4], 1] = True
    member[[2, 3, 5], 2] = True
    return member


def test_exact_cover_beats_greedy_where_greedy_is_not_optimal():
    pytest.importorskip("ortools")
    from vcc_pipeline.prune import exact_cover

    member = _greedy_trap()
    assert greedy_order(member)[:1] == [0]
    chosen, optimal = exact_cover(member, 6, hint=[0, 1, 2])
    assert sorted(chosen) == [1, 2] and optimal
    # alpha 0.5 (3 samples): one region suffices, the largest or either other
    chosen, optimal = exact_cover(member, 3)
    assert len(chosen) == 1 and optimal


def test_prune_cpsat_keeps_the_smaller_exact_cover():
    pytest.importorskip("ortools")
    member = _greedy_trap()
    graph = _graph(3, [(0, 1), (0, 2), (1, 2)])
    full = lambda idx: member[:, idx].any(axis=1).all()  # noqa: E731
    labels = np.zeros(3, dtype=int)
    assert prune_indices(member, graph, labels, full)[0] == [0, 1, 2]
    assert prune_indices(member, graph, labels, full, method="cpsat", alpha=1.0)[0] == [1, 2]
    # a coverage backend that rejects the exact set (a stricter rule) keeps greedy's
    strict = lambda idx: full(idx) and 0 in idx  # noqa: E731
    assert prune_indices(member, graph, labels, strict, method="cpsat", alpha=1.0)[0] == [0, 1, 2]
