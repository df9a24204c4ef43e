"""Generator of the Village scene (VCC paper, ICRA 2024): a 3-D village for a flying
point robot, every obstacle an axis-aligned box.

    python -m vcc_polytope.village --seed 0 --side 39 --height 10 --density 0.15 \\
        --out scenes/village.toml

The ground is a grid of unit cells centred at the integer points ``0..side`` on both
axes; the domain is ``[-0.5, side + 0.5]^2 x [0, height]``.

- ground: a slab ``[-0.5, side + 0.5]^2 x [0, GROUND]`` (``GROUND`` = 0.1);
- buildings: from every 5th cell on both axes (``i, j`` multiples of 5) a random walk of
  4 steps to one of the (in-grid) 4-neighbours; each cell visited gets a unit block
  ``[i - 0.5, i + 0.5] x [j - 0.5, j + 0.5] x [0, height]`` (full height);
- vegetation: every other cell, with probability ``density``, gets a tree or a bush
  (equally likely). A tree is a trunk ``0.2 x 0.2`` from the ground up to a unit foliage
  cube whose centre height is uniform in ``[1, height - 0.5]``; a bush is a square box
  centred on the cell, half-width uniform in ``[0.1, 0.35]`` and height (from the
  ground) four times its half-width. (Tree and bush sizes follow Marcucci et al.'s
  village, the source of the paper's scene.)

The same seed gives the same scene (one ``numpy.random.Generator``, draws in a fixed
order).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from .scene import scene_to_toml

__all__ = ["generate_village", "village_toml", "main", "GROUND"]

GROUND = 0.1  # thickness of the ground slab
TRUNK_HALF = 0.1  # trunk cross-section 0.2 x 0.2
BUSH_HALF = (0.1, 0.35)
WALK_STEPS = 4
BUILDING_EVERY = 5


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
    rng = np.random.default_rng(seed)
    lo_xy, hi_xy = -0.5, side + 0.5
    lower = [lo_xy, lo_xy, 0.0]
    upper = [hi_xy, hi_xy, float(height)]
    obstacles: list[dict] = [
        {"name": "ground", "lower": [lo_xy, lo_xy, 0.0], "upper": [hi_xy, hi_xy, GROUND]}
    ]

    occupied = np.zeros((side + 1, side + 1), dtype=bool)
    moves = np.array([(1, 0), (-1, 0), (0, 1), (0, -1)])
    nbuild = 0
    for i in range(0, side + 1, BUILDING_EVERY):
        for j in range(0, side + 1, BUILDING_EVERY):
            cells = [(i, j)]
            ci, cj = i, j
            for _ in range(WALK_STEPS):
                ok = [(ci + di, cj + dj) for di, dj in moves
                      if 0 <= ci + di <= side and 0 <= cj + dj <= side]
                ci, cj = ok[int(rng.integers(len(ok)))]
                if (ci, cj) not in cells:
                    cells.append((ci, cj))
            for b, (ci, cj) in enumerate(cells):
                if occupied[ci, cj]:
                    continue  # two walks met: the block is already there
                occupied[ci, cj] = True
                obstacles.append({
                    "name": f"building{nbuild}-block{b}",
                    "lower": [ci - 0.5, cj - 0.5, 0.0],
                    "upper": [ci + 0.5, cj + 0.5, float(height)],
                })
            nbuild += 1

    ntree = nbush = 0
    for i in range(side + 1):
        for j in range(side + 1):
            if occupied[i, j]:
                continue
            if rng.random() >= density:
                continue
            if rng.random() < 0.5:
                z = float(rng.uniform(1.0, height - 0.5))  # foliage centre
                obstacles.append({
                    "name": f"tree{ntree}-trunk",
                    "lower": [i - TRUNK_HALF, j - TRUNK_HALF, 0.0],
                    "upper": [i + TRUNK_HALF, j + TRUNK_HALF, z - 0.5],
                })
                obstacles.append({
                    "name": f"tree{ntree}-foliage",
                    "lower": [i - 0.5, j - 0.5, z - 0.5],
                    "upper": [i + 0.5, j + 0.5, z + 0.5],
                })
                ntree += 1
            else:
                w = float(rng.uniform(*BUSH_HALF))
                obstacles.append({
                    "name": f"bush{nbush}",
                    "lower": [i - w, j - w, 0.0],
                    "upper": [i + w, j + w, 4.0 * w],
                })
                nbush += 1
    return lower, upper, obstacles


def village_toml(
    seed: int = 0, side: int = 39, height: float = 10.0, density: float = 0.15,
    out: str | None = None,
) -> str:
    """The Village scene file's text, with a header giving the command that
    regenerates it."""
    lower, upper, obstacles = generate_village(seed, side, height, density)
    counts = {
        "blocks": sum(o["name"].startswith("building") for o in obstacles),
        "trees": sum(o["name"].endswith("-trunk") for o in obstacles),
        "bushes": sum(o["name"].startswith("bush") for o in obstacles),
    }
    cmd = (f"python -m vcc_polytope.village --seed {seed} --side {side} "
           f"--height {_g(height)} --density {_g(density)}")
    if out:
        cmd += f" --out {out}"
    header = (
        "Village scene (Visibility Clique Cover, ICRA 2024): a 3-D village for a flying\n"
        "point robot; every obstacle is an axis-aligned box. Generated, do not edit;\n"
        "regenerate with:\n"
        f"    {cmd}\n"
        f"{len(obstacles)} boxes: ground slab, {counts['blocks']} building blocks, "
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
    ap.add_argument("--side", type=int, default=39,
                    help="grid cells 0..side on each ground axis (default 39)")
    ap.add_argument("--height", type=float, default=10.0,
                    help="height of the domain and of the buildings (default 10)")
    ap.add_argument("--density", type=float, default=0.15,
                    help="probability of a tree or bush on a free cell (default 0.15)")
    ap.add_argument("--out", type=Path, help="output file (default: standard output)")
    args = ap.parse_args(argv)
    try:
        text = village_toml(args.seed, args.side, args.height, args.density,
                            out=str(args.out) if args.out else None)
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
