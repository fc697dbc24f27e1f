"""The exact reference against published optimal lengths, cost_to_go
against shortest_path, and the compiled search against the pure-Python one
it replaced (tests/planning/exact_reference.py) on random maps and rules."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bcaca_mav.config import load_mission
from bcaca_mav.errors import ConfigError, NoPathError
from bcaca_mav.grid import GridMap, from_rows, load_movingai
from bcaca_mav.planning.exact import cost_to_go, octile, plan_exact, shortest_path
from bcaca_mav.planning.moves import (
    DIRECTIONS,
    NO_HEADING,
    MoveRules,
    allowed_turns,
    move_mask,
    path_length,
    path_turns,
    path_violation,
)

from . import exact_reference
from .support import BUNDLED_MAPS, DATA, REPO, picture, read_scen

ARENA = load_movingai(DATA / "arena.map")
ARENA_QUERIES = read_scen(DATA / "arena.map.scen")
UNLIMITED = MoveRules(max_turn_deg=180, corner_cutting=False)


def test_arena_scen_has_all_queries():
    assert len(ARENA_QUERIES) == 130


@pytest.mark.parametrize(("start", "goal", "optimal"), ARENA_QUERIES, ids=[f"{s}-{g}" for s, g, _ in ARENA_QUERIES])
def test_arena_optimal_lengths(start, goal, optimal):
    path, length = shortest_path(ARENA, start, goal, UNLIMITED)
    assert length == pytest.approx(optimal, abs=1e-6), picture(ARENA, start, goal, path=path)
    assert path[0] == start and path[-1] == goal
    assert path_violation(ARENA, path, UNLIMITED) is None
    assert path_length(path) == pytest.approx(length, abs=1e-9)


# data/README.md: known optimal lengths from (0, 0) to (19, 19).
KNOWN = [
    ("classic_g20.map", MoveRules(max_turn_deg=90), 37.8995),
    ("classic_g20.map", MoveRules(max_turn_deg=135), 37.8995),
    ("classic_g20.map", MoveRules(max_turn_deg=180), 37.8995),
    ("classic_g20.map", MoveRules(max_turn_deg=45), 39.5563),
    ("classic_g20.map", MoveRules(max_turn_deg=180, corner_cutting=True), 34.3848),
    ("turnpenalty_g20.map", MoveRules(max_turn_deg=45), 33.3137),
    ("turnpenalty_g20.map", MoveRules(max_turn_deg=90), 33.3137),
    ("turnpenalty_g20.map", MoveRules(max_turn_deg=180), 33.3137),
    ("turnpenalty_g20.map", MoveRules(max_turn_deg=180, corner_cutting=True), 30.9706),
]


@pytest.mark.parametrize(
    ("name", "rules", "optimal"),
    KNOWN,
    ids=[f"{n[:-4]}-{r.max_turn_deg}{'-cc' if r.corner_cutting else ''}" for n, r, _ in KNOWN],
)
def test_known_optimal_lengths(name, rules, optimal):
    grid = load_movingai(BUNDLED_MAPS / name)
    result = plan_exact(grid, (0, 0), (19, 19), rules)
    assert result.success
    assert result.length_cells == pytest.approx(optimal, abs=1e-4), picture(grid, (0, 0), (19, 19), result)
    assert path_violation(grid, result.path, rules) is None
    assert result.max_turn_deg <= rules.max_turn_deg


WALLED = from_rows(["..#..", "..#..", "..#.."])


def test_unreachable_goal_says_why():
    with pytest.raises(
        NoPathError,
        match=r"no path from \(0, 0\) to \(0, 4\) with turns of at "
        r"most 90 degrees and no corner cutting",
    ):
        plan_exact(WALLED, (0, 0), (0, 4), MoveRules(max_turn_deg=90))


def test_turn_limit_alone_can_make_a_goal_unreachable():
    # A dead-end corridor: with 90 degrees at most the vehicle cannot turn back.
    grid = from_rows(["....."])
    assert shortest_path(grid, (0, 2), (0, 0), MoveRules(max_turn_deg=180))[1] == 2.0
    with pytest.raises(NoPathError):
        shortest_path(grid, (0, 2), (0, 0), MoveRules(max_turn_deg=90, start_heading=0))


def test_start_is_goal():
    result = plan_exact(WALLED, (1, 1), (1, 1), MoveRules())
    assert result.path == ((1, 1),) and result.length_cells == 0.0


def random_grid(rng: np.random.Generator, rows: int, cols: int, density: float) -> GridMap:
    return GridMap(rng.random((rows, cols)) >= density)


@pytest.mark.parametrize("max_turn_deg", [45, 90, 135, 180])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cost_to_go_agrees_with_shortest_path(max_turn_deg, seed):
    rng = np.random.default_rng(seed)
    grid = random_grid(rng, 9, 11, 0.25)
    free = np.argwhere(grid.free)
    goal = tuple(int(v) for v in free[rng.integers(len(free))])
    rules = MoveRules(max_turn_deg=max_turn_deg, corner_cutting=bool(seed % 2))
    ctg = cost_to_go(grid, goal, rules)
    assert ctg.shape == grid.shape + (9,)
    assert np.isinf(ctg[~grid.free]).all()
    for cell in free[rng.permutation(len(free))[:12]]:
        start = (int(cell[0]), int(cell[1]))
        for heading in (NO_HEADING, *range(8)):
            start_heading = None if heading == NO_HEADING else heading
            try:
                _, length = shortest_path(grid, start, goal, MoveRules(max_turn_deg, rules.corner_cutting, start_heading))
            except NoPathError:
                length = math.inf
            assert ctg[start][heading] == pytest.approx(length, abs=1e-9), f"heading {heading}" + picture(grid, start, goal)


def test_start_on_an_obstacle_is_refused():
    # Even when it is also the goal: no "path" on an obstacle.
    with pytest.raises(ConfigError, match="on an obstacle"):
        plan_exact(WALLED, (0, 2), (0, 2), MoveRules())


def test_cells_outside_the_map_are_refused():
    # Negative indices must not wrap round to the other side of the map.
    with pytest.raises(ConfigError, match="outside the map"):
        shortest_path(WALLED, (-1, 0), (-2, 0), MoveRules())


INF = math.inf


@st.composite
def rule_cases(draw, max_side: int = 9):
    """A small random map, two free cells on it and move rules with every option drawn."""
    rows, cols = draw(st.integers(2, max_side)), draw(st.integers(2, max_side))
    free = np.random.default_rng(draw(st.integers(0, 2**32 - 1))).random((rows, cols)) >= draw(
        st.sampled_from([0.0, 0.1, 0.2, 0.3])
    )
    cells = [tuple(map(int, c)) for c in np.argwhere(free)]
    if len(cells) < 2:
        free[:] = True
        cells = [tuple(map(int, c)) for c in np.argwhere(free)]
    start, goal = draw(st.sampled_from(cells)), draw(st.sampled_from(cells))
    lengths = st.sampled_from([0.0, 0.3, 0.6, 1.0, 1.5, 2.2, INF])
    room = draw(st.none() | st.tuples(lengths, lengths, lengths, lengths))
    rules = MoveRules(
        max_turn_deg=draw(st.sampled_from([45, 90, 135, 180])),
        corner_cutting=draw(st.booleans()),
        start_heading=draw(st.sampled_from([None, *range(8)])),
        turn_room_cells=room,
        start_room_cells=draw(st.sampled_from([0.0, 0.0, 1.0, 2.5])),
        goal_room_cells=draw(st.sampled_from([0.0, 0.0, 1.0, 3.0])),
        goal_headings=draw(st.none() | st.frozensets(st.integers(0, 7), min_size=1)),
        clearance_cells=draw(st.sampled_from([0.0, 0.0, 0.3, 0.5])),
    )
    return GridMap(free, name="random"), start, goal, rules


def plain_states(legs: bool) -> int | None:
    """With legs: every search under room rules gives up on the plain heuristic
    at once and runs with the one that knows the room (exact._search_with_legs)."""
    return 0 if legs else None


def reference_length(grid, start, goal, rules, mask=None) -> float:
    try:
        path, length = exact_reference.shortest_path(grid, start, goal, rules, mask=mask)
    except NoPathError:
        return INF
    return length


def checked_length(grid, start, goal, rules, mask=None, legs=False) -> float:
    """The compiled search's length, after checking its path keeps the rules."""
    try:
        path, length = shortest_path(grid, start, goal, rules, mask=mask, plain_states=plain_states(legs))
    except NoPathError:
        return INF
    assert path[0] == start and path[-1] == goal
    assert path_violation(grid, path, rules) is None, picture(grid, start, goal, path=path)
    assert path_length(path) == pytest.approx(length, abs=1e-9)
    return length


@pytest.mark.parametrize("legs", [False, True], ids=["plain-first", "room-heuristic"])
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rule_cases())
def test_the_compiled_search_is_as_short_as_the_pure_python_one(legs, case):
    grid, start, goal, rules = case
    length = checked_length(grid, start, goal, rules, legs=legs)
    assert length == pytest.approx(reference_length(grid, start, goal, rules), abs=1e-9), f"{rules}" + picture(grid, start, goal)


@pytest.mark.parametrize("legs", [False, True], ids=["plain-first", "room-heuristic"])
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rule_cases(), st.integers(0, 2**32 - 1))
def test_a_restricted_mask_is_honoured_as_before(legs, case, seed):
    # corridor_search passes a mask narrower than the map's own moves.
    grid, start, goal, rules = case
    mask = move_mask(grid, rules) & (np.random.default_rng(seed).random(grid.shape + (8,)) < 0.8)
    try:
        path, length = shortest_path(grid, start, goal, rules, mask=mask, plain_states=plain_states(legs))
    except NoPathError:
        length = INF
    else:
        for a, b in zip(path, path[1:]):
            assert mask[a[0], a[1], DIRECTIONS.index((b[0] - a[0], b[1] - a[1]))]
    assert length == pytest.approx(reference_length(grid, start, goal, rules, mask=mask), abs=1e-9)


ROOMY = [
    MoveRules(max_turn_deg=90),
    MoveRules(max_turn_deg=45, corner_cutting=True),
    MoveRules(max_turn_deg=90, turn_room_cells=(0.6, 0.6, 0.6, 0.6)),
    MoveRules(max_turn_deg=90, turn_room_cells=(0.29, 0.7, 1.69, INF), clearance_cells=0.5),
    MoveRules(
        max_turn_deg=135,
        start_heading=0,
        turn_room_cells=(0.73, 1.75, 4.23, INF),
        start_room_cells=2.0,
        goal_room_cells=3.0,
        goal_headings=frozenset({0, 6, 7}),
    ),
]


@pytest.mark.parametrize("legs", [False, True], ids=["plain-first", "room-heuristic"])
@pytest.mark.parametrize("rules", ROOMY, ids=range(len(ROOMY)))
@pytest.mark.parametrize("seed", [0, 1])
def test_the_compiled_search_agrees_on_larger_maps(rules, seed, legs):
    grid = random_grid(np.random.default_rng(seed), 48, 64, 0.2)
    free = [tuple(map(int, c)) for c in np.argwhere(grid.free)]
    start, goal = free[0], free[-1]
    length = checked_length(grid, start, goal, rules, legs=legs)
    assert length == pytest.approx(reference_length(grid, start, goal, rules), abs=1e-9)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rule_cases(max_side=8))
def test_the_compiled_cost_to_go_equals_the_numpy_one(case):
    grid, _, goal, rules = case
    rules = MoveRules(max_turn_deg=rules.max_turn_deg, corner_cutting=rules.corner_cutting, clearance_cells=rules.clearance_cells)
    ours, theirs = cost_to_go(grid, goal, rules), exact_reference.cost_to_go(grid, goal, rules)
    assert ours.shape == theirs.shape
    assert (np.isinf(ours) == np.isinf(theirs)).all()
    finite = np.isfinite(theirs)
    np.testing.assert_allclose(ours[finite], theirs[finite], atol=1e-9)


def test_a_large_map_with_turn_room_is_planned_within_a_generous_budget():
    # The speed target is 1 s at 1024 x 1024 (bench/planners.py --scale); here
    # a quarter of that map gets ten times as long in processor time. The
    # pure-Python search took over a minute on it.
    free = np.random.default_rng(3).random((512, 512)) >= 0.2
    free[:2, :2] = free[-2:, -2:] = True
    grid = GridMap(free)
    rules = MoveRules(max_turn_deg=90, turn_room_cells=(0.29, 0.7, 1.69, INF), clearance_cells=0.5)
    shortest_path(grid, (0, 0), (1, 1), rules)  # the compiled code loaded, the map's moves built
    t0 = time.process_time()
    path, length = shortest_path(grid, (0, 0), (511, 511), rules)
    assert time.process_time() - t0 < 10.0
    assert path_violation(grid, path, rules) is None and length >= 511 * math.sqrt(2)


def fewest_turns(grid, start, goal, rules, length) -> int:
    """The fewest turns of a path of ``length`` that keeps the rules, by brute force."""
    table = allowed_turns(rules)
    mask = move_mask(grid, rules)
    best = math.inf
    path = [start]

    def walk(heading: int, g: float) -> None:
        nonlocal best
        if path[-1] == goal and abs(g - length) < 1e-9 and path_violation(grid, path, rules) is None:
            best = min(best, path_turns(path, rules.start_heading)[0])
        for k, (dr, dc) in enumerate(DIRECTIONS):
            cell = path[-1]
            if not mask[cell[0], cell[1], k] or not table[heading, k]:
                continue
            nxt = (cell[0] + dr, cell[1] + dc)
            ng = g + math.hypot(dr, dc)
            if ng + octile(nxt, goal) > length + 1e-9:
                continue
            path.append(nxt)
            walk(k, ng)
            path.pop()

    walk(NO_HEADING if rules.start_heading is None else rules.start_heading, 0.0)
    return best


@pytest.mark.parametrize("legs", [False, True], ids=["plain-first", "room-heuristic"])
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rule_cases(max_side=5))
def test_among_shortest_paths_the_one_with_fewest_turns(legs, case):
    grid, start, goal, rules = case
    try:
        path, length = shortest_path(grid, start, goal, rules, plain_states=plain_states(legs))
    except NoPathError:
        return
    if length > 6.0:
        return  # the brute force stays small
    assert path_turns(path, rules.start_heading)[0] == fewest_turns(grid, start, goal, rules, length), picture(
        grid, start, goal, path=path
    )


def test_paper_concave_is_planned_with_two_turns():
    # The bundled mission: 33.90 cells either way, but the pure-Python search
    # took a path with 4 turns where one with 2 exists.
    config = load_mission(REPO / "missions" / "paper_concave.yaml")
    path, length = shortest_path(config.grid, config.start, config.goal, config.rules)
    assert length == pytest.approx(33.8995, abs=1e-4)
    assert path_turns(path, config.rules.start_heading)[0] == 2


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), density=st.floats(0.0, 0.4))
def test_the_pass_that_stops_at_the_start_is_the_whole_pass_below_its_reach(seed, density):
    from bcaca_mav.planning.exact import _pack
    from bcaca_mav.planning.exact_kernel import cell_costs, cell_costs_until, incoming_moves

    rng = np.random.default_rng(seed)
    grid = GridMap(rng.random((24, 30)) >= density)
    free = np.flatnonzero(grid.free.reshape(-1))
    if free.size < 2:
        return
    goal, start = (int(v) for v in rng.choice(free, 2, replace=False))
    moves = _pack(move_mask(grid, MoveRules(max_turn_deg=180)))
    whole = cell_costs(moves, grid.rows, grid.cols, goal)
    costs, reach = cell_costs_until(incoming_moves(moves, grid.rows, grid.cols), grid.cols, goal, start)
    if not math.isfinite(whole[start]):
        assert reach == math.inf
        return
    assert whole[start] < reach
    below = whole < reach
    assert np.allclose(costs[below], whole[below])
    assert (costs[~below] >= reach).all() and (whole[~below] >= reach - 1e-9).all()
