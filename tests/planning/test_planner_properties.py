"""Properties every planner must keep, on random small maps: a successful path
keeps the move rules from start to goal (the room rules too, where drawn), is never shorter than the exact
optimum, and one seed gives one result."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bcaca_mav.errors import NoPathError
from bcaca_mav.grid import GridMap
from bcaca_mav.planning.exact import shortest_path
from bcaca_mav.planning.moves import MoveRules, path_length, path_turns, path_violation

from .support import (
    PLANNER_NAMES,
    assert_record_consistent,
    available_planners,
    picture,
    room_rules,
    small_params,
    without_time,
)


@st.composite
def problems(draw):
    rows = draw(st.integers(6, 12))
    cols = draw(st.integers(6, 12))
    # Free cells three times out of four; shrinking goes towards an open map.
    cells = draw(st.lists(st.sampled_from([True, True, True, False]),
                          min_size=rows * cols, max_size=rows * cols))
    free = np.array(cells, dtype=bool).reshape(rows, cols)
    open_cells = [tuple(int(v) for v in c) for c in np.argwhere(free)]
    if len(open_cells) < 2:
        free[0, 0] = free[-1, -1] = True
        open_cells = [(0, 0), (rows - 1, cols - 1)]
    # start == goal has its own test (test_start_is_goal).
    start = draw(st.sampled_from(open_cells))
    goal = draw(st.sampled_from([c for c in open_cells if c != start]))
    rules = MoveRules(**room_rules(draw, st, dict(max_turn_deg=draw(st.sampled_from([45, 90, 135, 180])),
                                                  corner_cutting=draw(st.booleans()),
                                                  start_heading=draw(st.one_of(st.none(), st.integers(0, 7))))))
    seed = draw(st.integers(0, 2**32 - 1))
    return GridMap(free), start, goal, rules, seed


def run(name, grid, start, goal, rules, seed):
    """The planner's result, or None when it raised NoPathError (allowed only
    where no path exists: checked by the caller)."""
    planner = available_planners()[name]
    try:
        return planner(grid, start, goal, rules, small_params(name, ants=5, rounds=3),
                       np.random.default_rng(seed))
    except NoPathError:
        return None


def optimum(grid, start, goal, rules) -> float:
    try:
        return shortest_path(grid, start, goal, rules)[1]
    except NoPathError:
        return math.inf


PROPERTY_SETTINGS = settings(max_examples=30, deadline=None,
                             suppress_health_check=[HealthCheck.too_slow])


@pytest.mark.parametrize("name", PLANNER_NAMES)
@PROPERTY_SETTINGS
@given(problem=problems())
def test_paths_keep_the_rules_and_never_beat_exact(name, problem):
    grid, start, goal, rules, seed = problem
    result = run(name, grid, start, goal, rules, seed)
    best = optimum(grid, start, goal, rules)
    if result is None:
        assert math.isinf(best), f"{name} raised NoPathError on a solvable map" + \
            picture(grid, start, goal)
        return
    shown = picture(grid, start, goal, result) + f"\n{rules}, seed {seed}, exact {best:.4f}"
    if not result.success:
        assert result.path == (), shown
        assert name != "exact", shown
        return
    assert result.path[0] == start and result.path[-1] == goal, shown
    why = path_violation(grid, result.path, rules)
    assert why is None, why + shown
    assert result.length_cells == pytest.approx(path_length(result.path), abs=1e-9), shown
    assert (result.turns, result.max_turn_deg) == path_turns(result.path, rules.start_heading), \
        shown
    assert result.max_turn_deg <= rules.max_turn_deg, shown
    assert result.length_cells >= best - 1e-9, shown
    if name == "exact":
        assert result.length_cells == pytest.approx(best, abs=1e-9), shown


@pytest.mark.parametrize("name", PLANNER_NAMES)
@PROPERTY_SETTINGS
@given(problem=problems())
def test_the_colony_record_is_consistent(name, problem):
    grid, start, goal, rules, seed = problem
    result = run(name, grid, start, goal, rules, seed)
    if result is None or not result.ants_lost_per_round:
        return
    assert_record_consistent(result, picture(grid, start, goal, result) + f"\n{rules}, seed {seed}")


@pytest.mark.parametrize("name", PLANNER_NAMES)
@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(problem=problems())
def test_same_seed_same_result(name, problem):
    grid, start, goal, rules, seed = problem
    first = run(name, grid, start, goal, rules, seed)
    second = run(name, grid, start, goal, rules, seed)
    if first is None or second is None:
        assert first is second is None
        return
    assert without_time(first) == without_time(second), picture(grid, start, goal, first)


@pytest.mark.parametrize("name", PLANNER_NAMES)
def test_start_is_goal(name):
    # Not a loop back to the start: the one-cell path.
    grid = GridMap(np.ones((4, 5), dtype=bool))
    result = run(name, grid, (1, 2), (1, 2), MoveRules(max_turn_deg=90), 0)
    assert result is not None and result.success, picture(grid, (1, 2), (1, 2), result)
    assert result.path == ((1, 2),) and result.length_cells == 0.0, \
        picture(grid, (1, 2), (1, 2), result)
