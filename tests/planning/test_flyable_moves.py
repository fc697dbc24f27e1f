"""The flyability move rules: room for turns, takeoff and approach, rollout headings, clearance."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bcaca_mav.errors import NoPathError
from bcaca_mav.grid import GridMap, from_rows
from bcaca_mav.planning.exact import octile, shortest_path
from bcaca_mav.planning.moves import (
    DIRECTIONS,
    MoveRules,
    allowed_turns,
    clear_points,
    move_mask,
    path_length,
    path_violation,
    ray_headings,
)


def brute_force(grid: GridMap, start, goal, rules: MoveRules, bound: float) -> float:
    """The shortest path no longer than ``bound`` that path_violation accepts, by
    enumerating every move sequence (revisits allowed); inf when there is none."""
    mask = move_mask(grid, rules)
    table = allowed_turns(rules)
    best = math.inf
    path = [tuple(start)]

    def walk(heading: int, g: float) -> None:
        nonlocal best
        cell = path[-1]
        if cell == tuple(goal) and len(path) > 1 and g < best and path_violation(grid, path, rules) is None:
            best = g
        for k, (dr, dc) in enumerate(DIRECTIONS):
            if not mask[cell[0], cell[1], k] or not table[heading, k]:
                continue
            nxt = (cell[0] + dr, cell[1] + dc)
            ng = g + math.hypot(dr, dc)
            if ng + octile(nxt, goal) > min(bound, best) + 1e-9:
                continue
            path.append(nxt)
            walk(k, ng)
            path.pop()

    walk(8 if rules.start_heading is None else rules.start_heading, 0.0)
    return best


@st.composite
def room_cases(draw):
    rows, cols = draw(st.integers(3, 4)), draw(st.integers(3, 5))
    seed = draw(st.integers(0, 2**32 - 1))
    free = np.random.default_rng(seed).random((rows, cols)) >= draw(st.sampled_from([0.0, 0.15, 0.3]))
    cells = [tuple(map(int, c)) for c in np.argwhere(free)]
    if len(cells) < 2:
        free[:] = True
        cells = [tuple(map(int, c)) for c in np.argwhere(free)]
    start = draw(st.sampled_from(cells))
    goal = draw(st.sampled_from([c for c in cells if c != start]))
    room = tuple(sorted(draw(st.lists(st.sampled_from([0.0, 0.4, 0.8, 1.2, 2.0]), min_size=4, max_size=4))))
    rules = MoveRules(
        max_turn_deg=draw(st.sampled_from([90, 135, 180])),
        start_heading=draw(st.sampled_from([None, 0, 2, 6])),
        turn_room_cells=room,
        start_room_cells=draw(st.sampled_from([0.0, 1.0, 2.0])),
        goal_room_cells=draw(st.sampled_from([0.0, 1.0])),
    )
    return GridMap(free, name="room"), start, goal, rules


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(room_cases())
def test_exact_with_turn_room_is_optimal_against_brute_force(case):
    grid, start, goal, rules = case
    bound = 7.0
    try:
        path, length = shortest_path(grid, start, goal, rules)
    except NoPathError:
        assert brute_force(grid, start, goal, rules, bound) == math.inf
        return
    assert path_violation(grid, path, rules) is None
    assert length == pytest.approx(path_length(path))
    if length <= bound:
        assert brute_force(grid, start, goal, rules, bound) == pytest.approx(length)


def test_a_turn_needs_room_on_both_legs():
    grid = from_rows(["......", "......", "......"])
    rules = MoveRules(max_turn_deg=90, turn_room_cells=(1.0, 1.5, 3.0, 9.0))
    # Two 90-degree turns one cell apart: that leg holds 1, the two turns need 3.
    assert "is 1.00 cells, the turn at (1, 2) needs 3.00" in path_violation(
        grid, [(0, 0), (0, 1), (0, 2), (1, 2), (1, 3), (1, 4), (1, 5)], rules
    )
    path, _ = shortest_path(grid, (0, 0), (2, 5), rules)
    assert path_violation(grid, path, rules) is None
    assert path_violation(grid, path, MoveRules(max_turn_deg=90)) is None


def test_takeoff_run_and_final_approach_are_straight():
    grid = from_rows(["........", "........", "........"])
    rules = MoveRules(
        max_turn_deg=90, start_heading=0, turn_room_cells=(0.5, 1.0, 2.0, 9.0), start_room_cells=3.0, goal_room_cells=2.0
    )
    path, _ = shortest_path(grid, (2, 0), (0, 7), rules)
    assert path[:4] == [(2, 0), (2, 1), (2, 2), (2, 3)]  # the runway first
    assert path_violation(grid, path, rules) is None
    assert "takeoff run" in path_violation(grid, [(2, 0), (1, 0), (0, 0)], rules)


def test_goal_headings_say_where_the_rollout_fits():
    grid = from_rows(["#.....", "......", "......"])
    headings = ray_headings(grid.free, (0, 3), 2.0, 0.0)
    # North runs off the map; east, south, west fit two cells.
    assert {0, 4, 6} <= headings and 2 not in headings and 1 not in headings
    rules = MoveRules(max_turn_deg=180, goal_headings=frozenset({0}))
    path, _ = shortest_path(grid, (2, 0), (0, 3), rules)
    assert path[-2] == (0, 2)  # arrives heading east
    assert "arrives at the goal heading" in path_violation(grid, [(1, 3), (0, 3)], rules)


def test_clearance_keeps_moves_off_obstacles_and_the_edge():
    free = np.ones((5, 5), dtype=bool)
    free[2, 2] = False
    ok = clear_points(free, 0.6, 0.0, 0.0)
    # Cell centres 0.5 from the obstacle or the edge are too close for 0.6.
    assert not ok[2, 1] and not ok[0, 0] and not ok[1, 2]
    assert ok[1, 1]  # 0.71 from the obstacle's corner, 1.5 from the edge
    rules = MoveRules(max_turn_deg=180, clearance_cells=0.4)
    mask = move_mask(GridMap(free), rules)
    base = move_mask(GridMap(free), MoveRules(max_turn_deg=180))
    assert not (mask & ~base).any()  # clearance only removes moves
    # The diagonal from (1, 1) to (2, 1)... past the obstacle's corner: its midpoint is 0.5 away, fine at 0.4.
    assert mask[1, 1, 6]
    assert not move_mask(GridMap(free), MoveRules(max_turn_deg=180, clearance_cells=0.6))[1, 1, 6]


def test_rules_without_room_plan_exactly_as_before():
    grid = from_rows(["....#...", "..#.#...", "..#...#.", "........"])
    plain = MoveRules(max_turn_deg=90)
    roomy = MoveRules(max_turn_deg=90, turn_room_cells=(0.0, 0.0, 0.0, 0.0))
    assert shortest_path(grid, (3, 0), (0, 7), plain) == shortest_path(grid, (3, 0), (0, 7), roomy)
