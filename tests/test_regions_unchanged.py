"""Every shipped pipeline gives the regions recorded before the structural refactor.

The regions in ``tests/data/regions_before/`` were recorded with this module's
``record`` entry point (``python tests/test_regions_unchanged.py``) on the commit before
the scene-loading, capability and polytope-toolkit changes, at small budgets so the
whole comparison runs in CI. A change that alters what any shipped pipeline computes
for a given seed fails here.

Regions are reproducible on one CPU, not across CPUs: on an AMD Zen 5 host (LLVM's
``znver5``) the convex-IRIS pipelines (village, rooms2d, ios-village) differ from the
recording (made on Zen 1) from the first region on, by up to 2.6e-4 in a normal's
coefficient and 6e-3 in an offset (the same regions and facet counts), and IRIS-NP's
first regions on ur3-5dof and iiwa7 have other facets (iiwa7: 147 against 140); flipper3,
arm3 and the other IOS cases agree. So a CPU can have its own recording in
``regions_before/<cpu>/``, made with ``python tests/test_regions_unchanged.py --cpu
NAME ...`` from code that reproduces the main recording on the CPU it came from (the
znver5 one: fd5b367's code, which CI passed on Zen 1); the test uses it where it exists.
A CPU with no recording of its own passes when it reproduces any recording: an AMD Zen 3
host (``znver3``) reproduces the znver5 recording on every pipeline, fd5b367's code and
today's alike, so the variants belong to CPU families, not to single models.

The three IOS robot recordings (ios-flipper3, ios-ur3-5dof, ios-iiwa7) were made again
when ``iris-np`` came to run its iterations after the first in a second IrisNp call
(docs/architecture.md, "IRIS iterations per clique"): that call starts without the first
iteration's counter-examples as initial guesses, so IOS's five-iteration regions get
other facets. ``iiwa7`` keeps its recording with ``inflator.iteration_limit=1``, the
pipeline's value when it was made.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from vcc_pipeline.results import host_cpu

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "regions_before"

_SMALL = ["pipeline.max_iterations=2", "pipeline.time_limit_s=600"]
_ROBOT = [
    "pipeline.max_iterations=1",
    "pipeline.time_limit_s=600",
    "coverage.num_samples=300",
    "inflator.num_workers=1",
    # the region repair (on by default on robot scenes) came after the recording: it
    # only adds planes, which tests/test_repair.py checks against these same records
    "pipeline.region_repair_samples=0",
]

#: pipeline -> overrides that keep it to seconds (same overrides when recorded).
OVERRIDES: dict[str, list[str]] = {
    "village": _SMALL + ["sampler.num_samples=200"],
    "rooms2d": _SMALL,
    "ios-village": ["pipeline.max_iterations=5", "pipeline.time_limit_s=600"],
    "flipper3": _ROBOT + ["sampler.num_samples=80"],
    "ios-flipper3": _ROBOT + ["pipeline.max_iterations=3"],
    "arm3": _ROBOT + ["sampler.num_samples=80"],
    # recorded with the Drake checker, the default before `spheres` (which has its own tests)
    "ur3-5dof": _ROBOT
    + [
        "visibility.backend=drake",
        "sampler.num_samples=60",
        "clique_cover.min_clique_size=6",
        "visibility.edge_step=0.2",
    ],
    "ios-ur3-5dof": _ROBOT + ["pipeline.max_iterations=2", "inflator.iteration_limit=2"],
    "iiwa7": _ROBOT
    + [
        "visibility.backend=drake",
        "inflator.iteration_limit=1",  # recorded before the pipeline took three
        "sampler.num_samples=50",
        "clique_cover.min_clique_size=6",
        "visibility.edge_step=0.3",
    ],
    "ios-iiwa7": _ROBOT + ["pipeline.max_iterations=2", "inflator.iteration_limit=2"],
}


def run_regions(name: str):
    from vcc_pipeline.config import load_pipeline
    from vcc_pipeline.runner import Run

    config = load_pipeline(ROOT / "pipelines" / f"{name}.toml", OVERRIDES[name])
    result = Run(config).execute()
    assert result.error is None, result.error
    return result.regions


def references(name: str) -> list[Path]:
    """The recordings of ``name`` to compare with: this host's CPU's own where there is
    one, else the main one and then every other CPU's."""
    own = DATA / host_cpu() / f"{name}.yaml"
    if own.is_file():
        return [own]
    return [DATA / f"{name}.yaml", *sorted(DATA.glob(f"*/{name}.yaml"))]


def record() -> None:
    from vcc_pipeline.results import write_regions_yaml

    args = sys.argv[1:]
    out = DATA
    if args[:1] == ["--cpu"]:
        out, args = DATA / host_cpu(), args[1:]
    out.mkdir(parents=True, exist_ok=True)
    for name in args or OVERRIDES:
        regions = run_regions(name)
        write_regions_yaml(out / f"{name}.yaml", regions)
        print(name, len(regions), out, flush=True)


#: The longest cases (IRIS-NP on the 5- and 7-DOF arms: 75 s together alone, minutes under load;
#: IOS on ur3-5dof: 64 s on a Zen 3 host) run with ``-m slow`` (``make test-all``); the default
#: suite keeps flipper3, arm3 and ios-flipper3, which take the same path (Drake's graph,
#: IRIS-NP, IOS) in seconds.
SLOW = {"ur3-5dof", "iiwa7", "ios-iiwa7", "ios-ur3-5dof"}


@pytest.mark.parametrize(
    "name", [pytest.param(n, marks=pytest.mark.slow) if n in SLOW else n for n in sorted(OVERRIDES)]
)
def test_regions_unchanged(name):
    from vcc_pipeline.results import load_regions_yaml

    after = run_regions(name)
    failures = []
    for ref in references(name):
        where = f"against {ref.relative_to(ROOT)} on CPU {host_cpu()} (see the module docstring)"
        try:
            _assert_same(after, list(load_regions_yaml(ref).values()), where)
            return
        except AssertionError as e:
            failures.append(str(e))
    raise AssertionError("\n\n".join(failures))


def _assert_same(after, before, where: str) -> None:
    assert len(after) == len(before), f"{len(after)} regions, recorded {len(before)}, {where}"
    for i, (a, b) in enumerate(zip(after, before)):
        assert a.A.shape == b.A.shape, f"region {i}, {where}"
        np.testing.assert_allclose(a.A, b.A, rtol=1e-7, atol=1e-9, err_msg=f"region {i}, {where}")
        np.testing.assert_allclose(a.b, b.b, rtol=1e-7, atol=1e-9, err_msg=f"region {i}, {where}")


if __name__ == "__main__":
    record()
