"""Generator of the Village scene (VCC paper, ICRA 2024): a 3-D village for a flying
point robot, every obstacle an axis-aligned box.

    python -m vcc_polytope.village --seed 0 --side 39 --height 10 --density 0.15 \\
        --out scenes/village.toml

The layout follows the rules of the paper's authors' own Village generator (the
``Village.build`` of their research code, wernerpe/visiris ``uav_boxes.py``, called
there with side 39, height 10, density 0.15), which adapts Marcucci et al.'s village:

- the ground is a grid of unit cells ``[i, i + 1] x [j, j + 1]``, ``0 <= i, j < side``;
  the domain is ``[-0.5, side + 0.5]^2 x [0, height]`` (its floor is the ground);
- buildings: at every cell with ``(i + 1) % 5 == 0`` and ``(j + 1) % 5 == 0``, a walk of
  5 moves, each to one of the 4 neighbours uniformly (it may turn back); every straight
  run of the walk is one box of full height over the cells it passes (blocks that fall
  outside the domain are clipped when the scene is loaded);
- vegetation: every other cell, with probability ``density``, gets a tree or a bush
  (equally likely). A tree is a trunk ``0.2 x 0.2`` from the ground up to a unit foliage
  cube whose centre height is uniform in ``[1, height - 0.5]``; a bush is a square box
  centred on the cell, half-width uniform in ``[0.1, 0.35]`` and height (from the
  ground) four times its half-width.

Random numbers come from ``numpy.random.RandomState(seed)`` in the order of the
authors' generator, including the three colour draws it makes for every tree and bush,
so that a seed names the same village there and here (the order is followed from
their code; no instance of theirs is published to compare with).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from .scene import scene_to_toml

__all__ = ["generate_village", "village_toml", "main"]

BUILDING_EVERY = 5
WALK_MOVES = 5  # the first move, then 4 more
TRUNK_HALF = 0.1  # trunk cross-section 0.2 x 0.2
FOLIAGE_HALF = 0.5  # unit foliage cube
BUSH_HALF = (0.1, 0.35)
COLOUR_DRAWS = 3  # the authors' generator draws a colour for every tree and bush
DIRECTIONS = np.array([(1, 0), (0, 1), (-1, 0), (0, -1)])


def _walk_runs(rs: np.random.RandomState) -> tuple[list[tuple[int, int]], list[tuple]]:
    """The cells of one building's walk (relative to its start) and its straight runs
    as (first cell, last cell)."""
    d = DIRECTIONS[rs.randint(0, 4)]
    cells = [np.zeros(2, dtype=int), d.copy()]
    runs = [[cells[0], d.copy()]]
    for _ in range(WALK_MOVES - 1):
        step = DIRECTIONS[rs.randint(0, 4)]
        cells.append(cells[-1] + step)
        if (step == d).all():
            runs[-1][1] = runs[-1][1] + step
        else:
            runs.append([runs[-1][1].copy(), runs[-1][1] + step])
            d = step
    return [tuple(int(v) for v in c) for c in cells], [(tuple(a), tuple(b)) for a, b in runs]


def generate_village(
    seed: int = 0, side: int = 39, height: float = 10.0, density: float = 0.15
) -> tuple[list[float], list[float], list[dict]]:
    """The Village's domain (lower, upper) and obstacles (dicts with ``name``,
    ``lower``, ``upper``)."""
    if side < 1:
        raise ValueError(f"side must be >= 1, got {side}")
    if not height > 2.0:
        raise ValueError(f"height must exceed 2 (trees need room), got {height}")
    if not 0.0 <= density <= 1.0:
        raise ValueError(f"density must be in [0, 1], got {density}")
    rs = np.random.RandomState(seed)
    h = float(height)
    obstacles: list[dict] = []
    seen: set[tuple] = set()
    built: set[tuple[int, int]] = set()
    nbuild = 0
    for i in range(side):
        for j in range(side):
            if (i + 1) % BUILDING_EVERY or (j + 1) % BUILDING_EVERY:
                continue
            cells, runs = _walk_runs(rs)
            built.update((i + a, j + b) for a, b in cells)
            for k, (a, b) in enumerate(runs):
                lo = [float(i + min(a[0], b[0])), float(j + min(a[1], b[1])), 0.0]
                hi = [float(i + max(a[0], b[0]) + 1), float(j + max(a[1], b[1]) + 1), h]
                if (key := (*lo, *hi)) in seen:
                    continue  # the walk turned back over its own run
                seen.add(key)
                obstacles.append({"name": f"building{nbuild}-run{k}", "lower": lo, "upper": hi})
            nbuild += 1

    ntree = nbush = 0
    for i in range(side):
        for j in range(side):
            if (i, j) in built:
                continue
            r = rs.rand()
            if not r > 1.0 - density:
                continue
            cx, cy = i + 0.5, j + 0.5
            if r > 1.0 - 0.5 * density:
                w = float(rs.uniform(*BUSH_HALF))
                rs.rand(COLOUR_DRAWS)
                obstacles.append(
                    {
                        "name": f"bush{nbush}",
                        "lower": [cx - w, cy - w, 0.0],
                        "upper": [cx + w, cy + w, 4.0 * w],
                    }
                )
                nbush += 1
            else:
                z = float(rs.uniform([cx, cy, 1.0], [cx, cy, h - 0.5])[2])  # foliage centre
                rs.rand(COLOUR_DRAWS)
                obstacles.append(
                    {
                        "name": f"tree{ntree}-trunk",
                        "lower": [cx - TRUNK_HALF, cy - TRUNK_HALF, 0.0],
                        "upper": [cx + TRUNK_HALF, cy + TRUNK_HALF, z - FOLIAGE_HALF],
                    }
                )
                obstacles.append(
                    {
                        "name": f"tree{ntree}-foliage",
                        "lower": [cx - FOLIAGE_HALF, cy - FOLIAGE_HALF, z - FOLIAGE_HALF],
                        "upper": [cx + FOLIAGE_HALF, cy + FOLIAGE_HALF, z + FOLIAGE_HALF],
                    }
                )
                ntree += 1
    lower = [-0.5, -0.5, 0.0]
    upper = [side + 0.5, side + 0.5, h]
    return lower, upper, obstacles


def village_toml(
    seed: int = 0,
    side: int = 39,
    height: float = 10.0,
    density: float = 0.15,
    out: str | None = None,
) -> str:
    """The Village scene file's text, with a header giving the command that
    regenerates it."""
    lower, upper, obstacles = generate_village(seed, side, height, density)
    counts = {
        "buildings": len({o["name"].split("-")[0] for o in obstacles if o["name"].startswith("building")}),
        "runs": sum(o["name"].startswith("building") for o in obstacles),
        "trees": sum(o["name"].endswith("-trunk") for o in obstacles),
        "bushes": sum(o["name"].startswith("bush") for o in obstacles),
    }
    cmd = (
        f"python -m vcc_polytope.village --seed {seed} --side {side} "
        f"--height {_g(height)} --density {_g(density)}"
    )
    if out:
        cmd += f" --out {out}"
    header = (
        "Village scene (Visibility Clique Cover, ICRA 2024): a 3-D village for a flying\n"
        "point robot; every obstacle is an axis-aligned box. Generated, do not edit;\n"
        "regenerate with:\n"
        f"    {cmd}\n"
        f"{len(obstacles)} boxes: {counts['buildings']} buildings ({counts['runs']} boxes), "
        f"{counts['trees']} trees (trunk + foliage), {counts['bushes']} bushes."
    )
    return scene_to_toml(lower, upper, obstacles, header=header)


def _g(x: float) -> str:
    return f"{float(x):g}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m vcc_polytope.village",
        description="Write the Village polytope scene (a 3-D village of boxes).",
    )
    ap.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    ap.add_argument(
        "--side", type=int, default=39, help="grid cells 0..side-1 on each ground axis (default 39)"
    )
    ap.add_argument(
        "--height", type=float, default=10.0, help="height of the domain and of the buildings (default 10)"
    )
    ap.add_argument(
        "--density",
        type=float,
        default=0.15,
        help="probability of a tree or bush on a free cell (default 0.15)",
    )
    ap.add_argument("--out", type=Path, help="output file (default: standard output)")
    args = ap.parse_args(argv)
    try:
        text = village_toml(
            args.seed, args.side, args.height, args.density, out=str(args.out) if args.out else None
        )
    except ValueError as exc:
        ap.error(str(exc))
    if args.out is None:
        sys.stdout.write(text)
    else:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)
        print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
