"""Seeded maps with concave obstacles for the planner benchmark.

    python bench/mapgen.py [--size 20] [--seed 0] [--count 1]    # prints the maps as ASCII

A map of ``size`` x ``size`` cells holds U-shaped pockets (three walls, the
open side facing a random way, one in two facing the start, so that the
straight line to the goal leads into them) and L-shaped walls, one or two
cells thick. The start is in the bottom-left corner, the goal in the top-right
one, as on the paper's Figure 1(a); both keep a free 3x3 block. A map is kept
only when the exact planner connects start and goal under the move rules
(default: 90-degree turn limit, no corner cutting); otherwise the generator
draws again from the same stream, so one seed always gives one map.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass

import numpy as np

from bcaca_mav.errors import NoPathError
from bcaca_mav.grid import Cell, GridMap
from bcaca_mav.planning.exact import shortest_path
from bcaca_mav.planning.moves import MoveRules


@dataclass(frozen=True)
class Problem:
    """One map with its start and goal, and the exact optimum under the rules."""

    grid: GridMap
    start: Cell
    goal: Cell
    optimum_cells: float


def _pocket(
    free: np.ndarray, rng: np.random.Generator, top: int, left: int, height: int, width: int, thick: int, opening: int
) -> None:
    """A U of the given outer size; opening 0..3: the open side is east, north, west, south."""
    block = np.zeros((height, width), dtype=bool)
    block[:thick, :] = block[-thick:, :] = True
    block[:, :thick] = block[:, -thick:] = True
    if opening == 0:
        block[thick:-thick, -thick:] = False
    elif opening == 1:
        block[:thick, thick:-thick] = False
    elif opening == 2:
        block[thick:-thick, :thick] = False
    else:
        block[-thick:, thick:-thick] = False
    rows, cols = free.shape
    h, w = min(height, rows - top), min(width, cols - left)
    free[top : top + h, left : left + w] &= ~block[:h, :w]


def _ell(free: np.ndarray, rng: np.random.Generator, top: int, left: int, length: int, thick: int) -> None:
    rows, cols = free.shape
    a, b = int(rng.integers(0, 2)), int(rng.integers(0, 2))
    vertical = slice(top, min(top + length, rows)), slice(left + a * (length - thick), left + a * (length - thick) + thick)
    horizontal = slice(top + b * (length - thick), top + b * (length - thick) + thick), slice(left, min(left + length, cols))
    free[vertical] = False
    free[horizontal] = False


def concave_map(size: int, seed: int, rules: MoveRules | None = None) -> Problem:
    """One seeded map; see the module docstring."""
    rules = rules if rules is not None else MoveRules(max_turn_deg=90)
    rng = np.random.default_rng(seed)
    start, goal = (size - 1, 0), (0, size - 1)
    while True:
        free = np.ones((size, size), dtype=bool)
        # One obstacle per 250 cells (at least 3), each at most a third of the
        # map and 14 cells across.
        n_obstacles = max(3, size * size // 250)
        reach = max(5, min(size // 3, 14))
        for _ in range(n_obstacles):
            height = int(rng.integers(4, reach + 1))
            width = int(rng.integers(4, reach + 1))
            thick = int(rng.integers(1, 3))
            top = int(rng.integers(0, size - 3))
            left = int(rng.integers(0, size - 3))
            # Half the pockets open towards the start (south or west): the goal
            # lies beyond their back wall.
            opening = int(rng.choice([2, 3])) if rng.random() < 0.5 else int(rng.integers(0, 4))
            if rng.random() < 0.75:
                _pocket(free, rng, top, left, height, width, thick, opening)
            else:
                _ell(free, rng, top, left, max(height, width), thick)
        for r, c in (start, goal):
            free[max(r - 1, 0) : r + 2, max(c - 1, 0) : c + 2] = True
        grid = GridMap(free, name=f"concave{size}-{seed}")
        try:
            _, optimum = shortest_path(grid, start, goal, rules)
        except NoPathError:
            continue
        return Problem(grid=grid, start=start, goal=goal, optimum_cells=optimum)


def concave_maps(size: int, count: int, first_seed: int = 0) -> list[Problem]:
    return [concave_map(size, first_seed + i) for i in range(count)]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--count", type=int, default=1)
    args = ap.parse_args(argv)
    for p in concave_maps(args.size, args.count, args.seed):
        print(f"{p.grid.name}: optimum {p.optimum_cells:.2f} cells")
        print(p.grid.to_ascii((), start=p.start, goal=p.goal))
    return 0


if __name__ == "__main__":
    sys.exit(main())
