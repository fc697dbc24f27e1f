"""Moves on the grid: the Moore neighbourhood, headings, the turn ("cusp")
filter and the corner-cutting rule. Shared by every planner so that they all
solve exactly the same problem.

Headings are indices 0..7, counter-clockwise from east in 45-degree steps:
E, NE, N, NW, W, SW, S, SE, as (d_row, d_col). Row 0 is north, so "N" is
d_row = -1. ``NO_HEADING`` (8) is the state before the first move when no
start heading is given: any first move is allowed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bcaca_mav.errors import ConfigError
from bcaca_mav.grid import Cell, GridMap

DIRECTIONS: tuple[tuple[int, int], ...] = (
    (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1), (1, 0), (1, 1),
)
DIR_ROW = np.array([d[0] for d in DIRECTIONS], dtype=np.int64)
DIR_COL = np.array([d[1] for d in DIRECTIONS], dtype=np.int64)
STEP_LENGTH = np.array([math.hypot(*d) for d in DIRECTIONS])
NO_HEADING = 8
HEADING_NAMES = ("E", "NE", "N", "NW", "W", "SW", "S", "SE")


@dataclass(frozen=True)
class MoveRules:
    """What a vehicle may do from cell to cell.

    max_turn_deg: the largest change of heading at one cell, a multiple of 45
    in [45, 180] (180 = no limit). corner_cutting: whether a diagonal move may
    pass between two cells of which one is blocked. start_heading: the heading
    (0..7) the vehicle has at the start, or None for any first move.
    """

    max_turn_deg: int = 90
    corner_cutting: bool = False
    start_heading: int | None = None
    # Flyability (all in cells; the defaults ask for nothing). turn_room_cells[s - 1]:
    # the straight leg a turn of 45 * s degrees needs on each side of its cell (a
    # plane's R tan(theta / 2), a copter's waypoint radius); a leg between two turns
    # must hold both. start_room_cells: straight leg before the first turn (a plane's
    # takeoff run); goal_room_cells: straight leg into the goal after the last turn
    # (a plane's final approach). goal_headings: the headings the path may arrive at
    # the goal with (a plane's rollout must fit beyond it), None for any.
    # clearance_cells: no move passes closer than this to an obstacle or the map's edge.
    turn_room_cells: tuple[float, float, float, float] | None = None
    start_room_cells: float = 0.0
    goal_room_cells: float = 0.0
    goal_headings: frozenset[int] | None = None
    clearance_cells: float = 0.0

    def __post_init__(self) -> None:
        if isinstance(self.max_turn_deg, bool) or self.max_turn_deg not in (45, 90, 135, 180):
            raise ConfigError(f"max_turn_deg must be a multiple of 45 in [45, 180], got {self.max_turn_deg!r}")
        if self.start_heading is not None and self.start_heading not in range(8):
            raise ConfigError(f"start_heading must be a heading index 0..7 (E, NE, ... SE), got {self.start_heading!r}")
        if self.turn_room_cells is not None and (len(self.turn_room_cells) != 4 or min(self.turn_room_cells) < 0):
            raise ConfigError(f"turn_room_cells must be four lengths >= 0 (45, 90, 135, 180 degrees), "
                              f"got {self.turn_room_cells!r}")
        if self.start_room_cells < 0 or self.goal_room_cells < 0 or self.clearance_cells < 0:
            raise ConfigError("start_room_cells, goal_room_cells and clearance_cells must be >= 0")

    @property
    def needs_room(self) -> bool:
        """Whether legs have a minimum length (the search then tracks how long the current leg is)."""
        return (self.turn_room_cells is not None and max(self.turn_room_cells) > 0) \
            or self.start_room_cells > 0 or self.goal_room_cells > 0

    def room(self, turn: int) -> float:
        """The leg a turn of ``turn`` 45-degree steps (0..4) needs on each side, in cells."""
        if turn == 0 or self.turn_room_cells is None:
            return 0.0
        return self.turn_room_cells[turn - 1]

    @property
    def max_turn_steps(self) -> int:
        return self.max_turn_deg // 45


def check_endpoints(grid: GridMap, start: Cell, goal: Cell) -> None:
    """ConfigError unless start and goal are free cells inside the map."""
    for name, cell in (("start", start), ("goal", goal)):
        if not grid.in_bounds(cell):
            raise ConfigError(f"{name} {tuple(cell)} is outside the map (rows 0..{grid.rows - 1}, "
                              f"cols 0..{grid.cols - 1})")
        if not grid.free[cell]:
            raise ConfigError(f"{name} {tuple(cell)} is on an obstacle")


def turn_steps(h_from: int, h_to: int) -> int:
    """Heading change in 45-degree steps (0..4)."""
    d = abs(h_from - h_to) % 8
    return min(d, 8 - d)


def allowed_turns(rules: MoveRules) -> np.ndarray:
    """bool (9, 8): [heading, move] -> the move keeps within the turn limit.
    Row NO_HEADING allows every move."""
    table = np.ones((9, 8), dtype=bool)
    for h in range(8):
        for k in range(8):
            table[h, k] = turn_steps(h, k) <= rules.max_turn_steps
    return table


def move_mask(grid: GridMap, rules: MoveRules) -> np.ndarray:
    """bool (rows, cols, 8): from a free cell, move k lands on a free in-bounds
    cell and, unless corner cutting is on, does not clip a blocked corner."""
    free = grid.free
    rows, cols = free.shape
    padded = np.zeros((rows + 2, cols + 2), dtype=bool)
    padded[1:-1, 1:-1] = free
    mask = np.zeros((rows, cols, 8), dtype=bool)

    def shifted(dr: int, dc: int) -> np.ndarray:
        return padded[1 + dr: 1 + dr + rows, 1 + dc: 1 + dc + cols]

    for k, (dr, dc) in enumerate(DIRECTIONS):
        ok = free & shifted(dr, dc)
        if dr and dc and not rules.corner_cutting:
            ok &= shifted(dr, 0) & shifted(0, dc)
        mask[:, :, k] = ok
    if rules.clearance_cells > 0:
        mask &= clearance_move_mask(free, rules.clearance_cells)
    return mask


def clear_points(free: np.ndarray, margin_cells: float, d_row: float, d_col: float) -> np.ndarray:
    """bool (rows, cols): the point (row + d_row, col + d_col), d_* in {0, 0.5},
    is at least ``margin_cells`` from every obstacle cell (a unit square) and
    from the map's edge (outside the map counts as obstacle)."""
    rows, cols = free.shape
    reach = int(math.ceil(margin_cells + 1))
    padded = np.ones((rows + 2 * reach, cols + 2 * reach), dtype=bool)  # outside: obstacle
    padded[reach:reach + rows, reach:reach + cols] = ~free
    near = np.zeros((rows, cols), dtype=bool)
    for i in range(-reach, reach + 1):
        for j in range(-reach, reach + 1):
            # Distance from the point to the square of cell (row + i, col + j).
            gap_r = max(abs(i - d_row) - 0.5, 0.0)
            gap_c = max(abs(j - d_col) - 0.5, 0.0)
            if math.hypot(gap_r, gap_c) < margin_cells - 1e-9:
                near |= padded[reach + i: reach + i + rows, reach + j: reach + j + cols]
    return ~near


def point_clearance(free: np.ndarray, row: float, col: float, within: float) -> float:
    """Distance (cells) from the point (row, col) to the nearest obstacle cell
    square or the map's edge, looked for up to ``within``; ``within`` if none is nearer."""
    rows, cols = free.shape
    best = min(within, row + 0.5, col + 0.5, rows - 0.5 - row, cols - 0.5 - col)
    reach = int(math.ceil(within)) + 1
    r0, c0 = int(round(row)), int(round(col))
    for r in range(max(0, r0 - reach), min(rows, r0 + reach + 1)):
        for c in range(max(0, c0 - reach), min(cols, c0 + reach + 1)):
            if not free[r, c]:
                d = math.hypot(max(abs(r - row) - 0.5, 0.0), max(abs(c - col) - 0.5, 0.0))
                best = min(best, d)
    return best


def ray_headings(free: np.ndarray, cell: Cell, length_cells: float, margin_cells: float) -> frozenset[int]:
    """The headings h along which the straight line from ``cell`` for
    ``length_cells`` stays ``margin_cells`` clear of obstacles and the map's edge
    (sampled every quarter cell): where a plane can roll out after landing."""
    ok = set()
    n = max(1, int(math.ceil(length_cells * 4)))
    for h, (dr, dc) in enumerate(DIRECTIONS):
        ur, uc = dr / math.hypot(dr, dc), dc / math.hypot(dr, dc)
        if all(point_clearance(free, cell[0] + ur * length_cells * i / n, cell[1] + uc * length_cells * i / n,
                               margin_cells + 1) >= margin_cells for i in range(n + 1)):
            ok.add(h)
    return frozenset(ok)


def clearance_move_mask(free: np.ndarray, margin_cells: float) -> np.ndarray:
    """bool (rows, cols, 8): move k from a cell keeps ``margin_cells`` from obstacles
    at its start, its middle and its end. (The final word is the predicted track's
    exact check; this keeps planners from paths that cannot pass it.)"""
    rows, cols = free.shape
    centre = clear_points(free, margin_cells, 0.0, 0.0)
    halves = {(a, b): clear_points(free, margin_cells, a, b) for a in (0.0, 0.5) for b in (0.0, 0.5)}
    padded = np.zeros((rows + 2, cols + 2), dtype=bool)
    padded[1:-1, 1:-1] = centre
    mask = np.zeros((rows, cols, 8), dtype=bool)
    for k, (dr, dc) in enumerate(DIRECTIONS):
        end = padded[1 + dr: 1 + dr + rows, 1 + dc: 1 + dc + cols]
        # The middle of the move from (r, c) is (r + dr/2, c + dc/2): a half point of
        # the cell min(r, r + dr), min(c, c + dc).
        mid = halves[(0.5 if dr else 0.0, 0.5 if dc else 0.0)]
        pm = np.zeros((rows + 2, cols + 2), dtype=bool)
        pm[1:-1, 1:-1] = mid
        sr, sc = (-1 if dr < 0 else 0), (-1 if dc < 0 else 0)
        mid_here = pm[1 + sr: 1 + sr + rows, 1 + sc: 1 + sc + cols]
        mask[:, :, k] = centre & end & mid_here
    return mask


def heading_of(a: Cell, b: Cell) -> int:
    """The heading index of the move a -> b (b must be an 8-neighbour of a)."""
    return DIRECTIONS.index((b[0] - a[0], b[1] - a[1]))


def path_length(path: Sequence[Cell]) -> float:
    """Length in cells (1 straight, sqrt 2 diagonal)."""
    total = 0.0
    for a, b in zip(path, path[1:]):
        total += math.hypot(b[0] - a[0], b[1] - a[1])
    return total


def path_turns(path: Sequence[Cell], start_heading: int | None = None) -> tuple[int, int]:
    """(number of heading changes, largest change in degrees) along the path,
    counting the first move against ``start_heading`` when one is given."""
    headings = [heading_of(a, b) for a, b in zip(path, path[1:])]
    if start_heading is not None and headings:
        headings.insert(0, start_heading)
    turns = [turn_steps(a, b) for a, b in zip(headings, headings[1:])]
    nonzero = [t for t in turns if t]
    return len(nonzero), 45 * max(turns, default=0)


def path_violation(grid: GridMap, path: Sequence[Cell], rules: MoveRules) -> str | None:
    """Why ``path`` breaks the move rules, or None when it keeps them all."""
    if not path:
        return "empty path"
    mask = move_mask(grid, rules)
    if not grid.is_free(path[0]):
        return f"start {path[0]} is not a free cell"
    heading = NO_HEADING if rules.start_heading is None else rules.start_heading
    table = allowed_turns(rules)
    for i, (a, b) in enumerate(zip(path, path[1:])):
        delta = (b[0] - a[0], b[1] - a[1])
        if delta not in DIRECTIONS:
            return f"step {i}: {a} -> {b} is not a move to an 8-neighbour"
        k = DIRECTIONS.index(delta)
        if not mask[a[0], a[1], k]:
            return f"step {i}: {a} -> {b} enters an obstacle or cuts its corner"
        if not table[heading, k]:
            return f"step {i}: {a} -> {b} turns {45 * turn_steps(heading, k)} degrees, limit {rules.max_turn_deg}"
        heading = k
    return leg_room_violation(path, rules)


def leg_room_violation(path: Sequence[Cell], rules: MoveRules) -> str | None:
    """Why a path's straight legs are too short for its turns, or it arrives at
    the goal with a heading it may not, or None. A leg between two turns holds
    the room of both; the first leg the start's room and its turn's, the last
    its turn's and the goal's. A vehicle with no start room may turn on the
    spot at the start (a copter after its vertical takeoff)."""
    headings = [heading_of(a, b) for a, b in zip(path, path[1:])]
    if not headings:
        return None
    if rules.goal_headings is not None and headings[-1] not in rules.goal_headings:
        return f"arrives at the goal heading {HEADING_NAMES[headings[-1]]}, allowed " \
               f"{' '.join(HEADING_NAMES[h] for h in sorted(rules.goal_headings))}"
    prev_need = rules.start_room_cells
    first_turn = 0 if rules.start_heading is None else turn_steps(rules.start_heading, headings[0])
    if first_turn and rules.start_room_cells > 0:
        return f"turns {45 * first_turn} degrees at the start {tuple(path[0])}, which needs a straight takeoff run"
    start = 0
    for i in range(1, len(headings) + 1):
        if i < len(headings) and headings[i] == headings[start]:
            continue
        length = (i - start) * float(STEP_LENGTH[headings[start]])
        turn = turn_steps(headings[start], headings[i]) if i < len(headings) else 0
        need = prev_need + (rules.room(turn) if i < len(headings) else rules.goal_room_cells)
        if length < need - 1e-9:
            where = f"the turn at {tuple(path[i])}" if i < len(headings) else f"the goal {tuple(path[-1])}"
            return f"the leg {tuple(path[start])} -> {tuple(path[i])} is {length:.2f} cells, {where} needs {need:.2f}"
        prev_need = rules.room(turn)
        start = i
    return None
