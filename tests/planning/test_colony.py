"""The default colony (planning/colony.py): it never consults the exact
solution or any other whole-map search, what it learns is never wrong, its
shortcuts keep the move rules, and seeded runs behave as the README says."""

from __future__ import annotations

import ast
import dataclasses
import importlib
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import bcaca_mav.planning.bcaca as guided_module
import bcaca_mav.planning.exact as exact_module
from bcaca_mav.config import load_mission
from bcaca_mav.errors import NoPathError
from bcaca_mav.grid import GridMap, from_rows
from bcaca_mav.planning import colony
from bcaca_mav.planning.bcaca import plan_bcaca_guided
from bcaca_mav.planning.colony import Memory, board, fly_round, octile_to, plan_bcaca, update_pheromone
from bcaca_mav.planning.legroom import LegRoom, advance, arrives, to_go_bound
from bcaca_mav.planning.moves import (
    DIRECTIONS,
    NO_HEADING,
    STEP_LENGTH,
    MoveRules,
    allowed_turns,
    move_mask,
    path_length,
    path_turns,
    path_violation,
)
from bcaca_mav.planning.params import ColonyParams, move_budget
from bcaca_mav.planning.shortcuts import improve_path

from .support import MISSIONS, REPO, picture, room_rules

PLANNING = REPO / "bcaca_mav" / "planning"

# ------------------------------------------------------------ no oracle


def _forbidden_functions() -> dict[int, str]:
    """id -> name of every function of exact.py and of the guided colony's
    cost-to-go machinery, and of scipy's distance transforms and graph searches."""
    found = {}
    for module in (exact_module,):
        for name, value in vars(module).items():
            if callable(value) and getattr(value, "__module__", None) == module.__name__:
                found[id(value)] = f"{module.__name__}.{name}"
    for name in ("cost_to_go", "shortest_path", "corridor_search", "_Colony", "plan_bcaca_guided", "_plan"):
        found[id(getattr(guided_module, name))] = f"{guided_module.__name__}.{name}"
    for modname in ("scipy.ndimage", "scipy.sparse.csgraph"):
        try:
            module = importlib.import_module(modname)
        except ImportError:
            continue
        for name in dir(module):
            value = getattr(module, name)
            if callable(value) and not isinstance(value, type):
                found[id(value)] = f"{modname}.{name}"
    return found


@pytest.fixture
def oracle_raises(monkeypatch):
    """Every forbidden function raises, wherever a module of bcaca_mav (or
    scipy) holds a reference to it, including names bound by ``from ... import``."""
    forbidden = _forbidden_functions()

    def tripwire(name):
        def call(*args, **kwargs):
            raise AssertionError(f"the default colony called {name}")

        return call

    patched = 0
    for modname, module in list(sys.modules.items()):
        if module is None or not (modname.startswith("bcaca_mav") or modname.startswith("scipy")):
            continue
        for attr, value in list(vars(module).items()):
            if id(value) in forbidden and callable(value):
                monkeypatch.setattr(module, attr, tripwire(forbidden[id(value)]))
                patched += 1
    # exact.py's own functions, and the names the guided module imported from it.
    assert exact_module.cost_to_go.__name__ == exact_module.shortest_path.__name__ == "call"
    assert guided_module.cost_to_go.__name__ == "call" and patched > 8
    return forbidden


def _called_files(fn):
    """Source files of every Python function called while fn runs (a profile hook)."""
    files: set[str] = set()

    def hook(frame, event, arg):
        if event == "call":
            files.add(frame.f_code.co_filename)
        elif event == "c_call":
            files.add(getattr(arg, "__module__", None) or "")

    old = sys.getprofile()
    sys.setprofile(hook)
    try:
        fn()
    finally:
        sys.setprofile(old)
    return files


@pytest.mark.parametrize("mission", MISSIONS, ids=[p.stem for p in MISSIONS])
def test_the_default_never_calls_the_exact_planner_or_a_map_search(mission, oracle_raises):
    cfg = load_mission(mission)
    files = _called_files(lambda: plan_bcaca(cfg.grid, cfg.start, cfg.goal, cfg.rules, ColonyParams(), np.random.default_rng(0)))
    assert not any(f.endswith(str(Path("planning") / "exact.py")) for f in files), sorted(files)
    assert not any("scipy" in f for f in files), sorted(f for f in files if "scipy" in f)


def test_the_tripwire_catches_the_guided_colony(oracle_raises):
    # The same fixture stops the planner that does use the oracle: the check
    # above is not passing for want of teeth.
    cfg = load_mission(MISSIONS[0])
    with pytest.raises(AssertionError, match="called bcaca_mav.planning"):
        plan_bcaca_guided(cfg.grid, cfg.start, cfg.goal, cfg.rules, None, np.random.default_rng(0))


def test_the_profile_hook_sees_exact_when_it_runs():
    cfg = load_mission(MISSIONS[0])
    files = _called_files(lambda: plan_bcaca_guided(cfg.grid, cfg.start, cfg.goal, cfg.rules, None, np.random.default_rng(0)))
    assert any(f.endswith(str(Path("planning") / "exact.py")) for f in files)


def _planning_imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
        elif isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
    return names


def test_nothing_the_default_imports_reaches_a_map_search():
    # The colony's import closure inside bcaca_mav, read from the source.
    todo, seen = ["bcaca_mav.planning.colony"], set()
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        path = REPO / (name.replace(".", "/") + ".py")
        if not path.exists():
            path = REPO / name.replace(".", "/") / "__init__.py"
        text = path.read_text()
        imports = _planning_imports(path)
        assert not {i for i in imports if i.startswith(("scipy", "heapq", "networkx", "skimage"))}, (name, imports)
        assert "bcaca_mav.planning.exact" not in imports, name
        assert "bcaca_mav.planning.bcaca" not in imports, name
        for word in ("distance_transform", "cost_to_go", "shortest_path", "deque", "heappush"):
            assert word not in text, (name, word)
        todo += [i for i in imports if i.startswith("bcaca_mav")]
    assert "bcaca_mav.planning.shortcuts" in seen and "bcaca_mav.planning.sector" in seen


# --------------------------------------------------------- pure parts


@st.composite
def small_maps(draw, rooms=False):
    rows, cols = draw(st.integers(5, 11)), draw(st.integers(5, 11))
    cells = draw(st.lists(st.sampled_from([True, True, True, False]), min_size=rows * cols, max_size=rows * cols))
    free = np.array(cells, dtype=bool).reshape(rows, cols)
    free[0, 0] = free[-1, -1] = True
    base = dict(
        max_turn_deg=draw(st.sampled_from([45, 90, 135, 180])),
        corner_cutting=draw(st.booleans()),
        start_heading=draw(st.one_of(st.none(), st.integers(0, 7))),
    )
    rules = MoveRules(**(room_rules(draw, st, base) if rooms else base))
    return GridMap(free), rules, draw(st.integers(0, 2**32 - 1))


def random_walk(grid, rules, rng, steps):
    """A path under the rules from (0, 0), loops and all, as long as it lasts,
    cut back to its last cell where it may end (the goal's room and headings)."""
    mask, table, legs = move_mask(grid, rules), allowed_turns(rules), LegRoom.of(rules)
    pos, heading, path = (0, 0), NO_HEADING if rules.start_heading is None else rules.start_heading, [(0, 0)]
    slack, end = legs.start_slack, 1
    for _ in range(steps):
        moves = []
        for k in range(8):
            if mask[pos[0], pos[1], k] and table[heading, k]:
                ok, after = advance(heading, slack, len(path) == 1, k, legs.room, legs.start_room, legs.cap, STEP_LENGTH)
                if ok:
                    moves.append((k, after))
        if not moves:
            break
        k, slack = moves[int(rng.integers(len(moves)))]
        pos = (pos[0] + DIRECTIONS[k][0], pos[1] + DIRECTIONS[k][1])
        heading = k
        path.append(pos)
        if arrives(k, slack, legs.goal_room, legs.goal_ok):
            end = len(path)
    return path[:end]


SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(problem=small_maps(rooms=True), steps=st.integers(2, 80))
def test_shortcuts_keep_the_rules_and_the_ends_and_never_lengthen(problem, steps):
    grid, rules, seed = problem
    path = random_walk(grid, rules, np.random.default_rng(seed), steps)
    shown = picture(grid, path[0], path[-1], path=path) + f"\n{rules}\nwalk {path}"
    # The walk's own account of the room rules (legroom.py) agrees with moves.py's.
    assert path_violation(grid, path, rules) is None, shown
    better = improve_path(grid, path, rules)
    shown = picture(grid, path[0], path[-1], path=better) + f"\n{rules}\nwalk {path}"
    assert better[0] == path[0] and better[-1] == path[-1], shown
    assert path_violation(grid, better, rules) is None, shown
    assert path_length(better) <= path_length(path) + 1e-9, shown
    # Every cell of the result is on the walk or on a straight line between
    # two of its cells: at most the octile box of the walk.
    rows, cols = zip(*path)
    assert all(min(rows) <= r <= max(rows) and min(cols) <= c <= max(cols) for r, c in better), shown


def test_a_loop_goes():
    grid = from_rows(["....", "....", "...."])
    loop = [(1, 0), (1, 1), (0, 1), (0, 2), (1, 2), (1, 1), (1, 2), (1, 3)]
    # A loop through (1, 1) and (1, 2) on the way east: the straight line remains.
    assert improve_path(grid, loop, MoveRules(max_turn_deg=180)) == [(1, 0), (1, 1), (1, 2), (1, 3)]


def test_no_shortcut_through_a_blocked_corner():
    # fmt: off
    grid = from_rows(["..",
                      "#."])
    # fmt: on
    path = [(1, 1), (0, 1), (0, 0)]
    assert improve_path(grid, path, MoveRules(max_turn_deg=180, corner_cutting=False)) == path
    assert improve_path(grid, path, MoveRules(max_turn_deg=180, corner_cutting=True)) == [(1, 1), (0, 0)]


@given(rows=st.integers(1, 30), cols=st.integers(1, 30), data=st.data())
def test_octile_to_is_the_octile_distance(rows, cols, data):
    goal = (data.draw(st.integers(0, rows - 1)), data.draw(st.integers(0, cols - 1)))
    got = octile_to((rows, cols), goal).reshape(rows, cols)
    r, c = data.draw(st.integers(0, rows - 1)), data.draw(st.integers(0, cols - 1))
    dr, dc = abs(r - goal[0]), abs(c - goal[1])
    assert got[r, c] == pytest.approx(max(dr, dc) + (math.sqrt(2) - 1) * min(dr, dc))
    assert got[goal] == 0.0
    assert octile_to((rows, cols), goal, np.array([r * cols + c]))[0] == got[r, c]


@settings(max_examples=200, deadline=None)
@given(problem=small_maps(rooms=True), data=st.data())
def test_the_goal_bound_under_the_room_rules_is_never_above_the_truth(problem, data):
    # On an open map the true remaining length from a state is exact's shortest
    # path from there; the closed-form bound the ants start from may not exceed it.
    grid, rules, _ = problem
    grid = GridMap(np.ones(grid.shape, dtype=bool))
    rules = dataclasses.replace(rules, clearance_cells=0.0)
    legs = LegRoom.of(rules)
    goal = (data.draw(st.integers(0, grid.rows - 1)), data.draw(st.integers(0, grid.cols - 1)))
    start = (data.draw(st.integers(0, grid.rows - 1)), data.draw(st.integers(0, grid.cols - 1)))
    assume(start != goal)
    k = data.draw(st.integers(0, 7))
    from_state = dataclasses.replace(rules, start_heading=k)
    try:
        truth = exact_module.shortest_path(grid, start, goal, from_state)[1]
    except NoPathError:
        return
    # exact's start owes the start's room; the bound is asked at the slack that gives.
    bound = to_go_bound(start[0], start[1], k, legs.cap if rules.start_room_cells == 0 else -rules.start_room_cells,
                        goal[0], goal[1], legs.goal_room, legs.goal_ok, legs.approach, STEP_LENGTH)
    assert bound <= truth + 1e-9, (start, goal, k, rules, bound, truth)


@given(tau=st.lists(st.floats(0.01, 100.0), min_size=6, max_size=6), best=st.floats(1.0, 50.0), bounds=st.booleans())
def test_pheromone_evaporates_everywhere_and_stays_in_bounds(tau, best, bounds):
    params = ColonyParams(ants=30, pheromone_bounds=bounds)
    before = np.array(tau)
    after = before.copy()
    update_pheromone(after, params, [(np.array([0, 2, 3]), best)], best)
    untouched = [1, 4, 5]
    if bounds:
        tau_max = 30 / best
        assert (after >= tau_max / colony.PHEROMONE_RANGE - 1e-12).all() and (after <= tau_max + 1e-12).all()
    else:
        assert after[untouched] == pytest.approx(before[untouched] * (1 - params.r))
        assert after[[2, 3]] == pytest.approx(before[[2, 3]] * (1 - params.r) + params.r * 30 / best)
        assert after[0] == pytest.approx(before[0] * (1 - params.r))  # the start gets no deposit


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(problem=small_maps())
def test_what_the_colony_learns_is_never_wrong(problem):
    # Checked against the exact cost-to-go (the test may use the oracle; the
    # colony may not): every learned estimate stays at or below the true
    # remaining length, and a dead mark only ever falls on a state from which
    # the goal cannot be reached. (Under the room rules the marks depend on the
    # slack; that a solvable problem is never declared unsolvable is
    # test_planner_properties' part.)
    grid, rules, seed = problem
    start, goal = (0, 0), (grid.rows - 1, grid.cols - 1)
    params = ColonyParams(ants=5, rounds=3, max_moves=200)
    b = board(grid, start, goal, rules, params)
    memory = Memory.fresh(grid, goal)
    n = grid.rows * grid.cols * 9
    scratch = (np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64))
    rng = np.random.default_rng(seed)
    for i in range(params.rounds):
        fly_round(b, memory, params, rng, i, scratch)
    # The ants' graph: the rules, minus moves back into a start without heading.
    mask = b.moves.reshape(grid.rows, grid.cols, 8).copy()
    if b.no_return:
        for k, (dr, dc) in enumerate(DIRECTIONS):
            if 0 <= start[0] - dr < grid.rows and 0 <= start[1] - dc < grid.cols:
                mask[start[0] - dr, start[1] - dc, k] = False
    # Nor do the ants go straight back where they came from (never part of a
    # shortest path): with no turn limit their graph is that of a 135-degree one.
    ants_rules = dataclasses.replace(rules, max_turn_deg=135) if rules.max_turn_deg == 180 else rules
    truth = exact_module.cost_to_go(grid, goal, ants_rules, mask)
    true_state = truth[:, :, :8].reshape(-1)
    cell_to_go = memory.cell_to_go(grid.shape, goal)
    learned = np.maximum(memory.state_to_go.reshape(-1, 9)[:, :8].reshape(-1), np.repeat(cell_to_go, 8))
    goal_states = slice((goal[0] * grid.cols + goal[1]) * 8, (goal[0] * grid.cols + goal[1]) * 8 + 8)
    learned[goal_states] = 0.0
    finite = np.isfinite(true_state)
    assert (learned[finite] <= true_state[finite] + 1e-9).all(), picture(grid, start, goal)
    true_cell = np.where(np.isfinite(truth), truth, np.inf).min(axis=2).reshape(-1)
    ok = np.isfinite(true_cell)
    assert (cell_to_go[ok] <= true_cell[ok] + 1e-9).all(), picture(grid, start, goal)
    # Without the room rules every slack is the same: a dead mark is a dead end.
    dead = memory.dead.reshape(-1, 9)[:, :8].reshape(-1) > 0
    assert not (dead & finite).any(), picture(grid, start, goal)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(problem=small_maps(rooms=True), data=st.data())
def test_under_random_room_rules_the_colony_finds_a_flyable_path_where_one_is_easy(problem, data):
    # An open map and a path exact finds: the default colony (paper setting)
    # must arrive, with a path that keeps every rule, room rules included.
    grid, rules, seed = problem
    grid = GridMap(np.ones(grid.shape, dtype=bool))
    start, goal = (0, 0), (grid.rows - 1, grid.cols - 1)
    try:
        best = exact_module.shortest_path(grid, start, goal, rules)[1]
    except NoPathError:
        return
    result = plan_bcaca(grid, start, goal, rules, ColonyParams(), np.random.default_rng(seed))
    shown = picture(grid, start, goal, result) + f"\n{rules}, exact {best:.3f}"
    assert result.success, shown
    assert path_violation(grid, result.path, rules) is None, shown
    assert result.length_cells >= best - 1e-9, shown


# ------------------------------------------------- seeded behaviour


def mission(stem):
    return load_mission(REPO / "missions" / f"{stem}.yaml")


@pytest.mark.parametrize("stem", ["paper_concave", "paper_same_side"])
def test_no_ant_lost_in_the_last_round_on_the_paper_maps(stem):
    cfg = mission(stem)
    for seed in range(5):
        result = plan_bcaca(cfg.grid, cfg.start, cfg.goal, cfg.rules, ColonyParams(), np.random.default_rng(seed))
        assert result.success and result.ants_lost_per_round[-1] == 0, picture(cfg.grid, cfg.start, cfg.goal, result)
        assert path_violation(cfg.grid, result.path, cfg.rules) is None


# A dead-end corridor right on the straight line: under a 90-degree limit an
# ant that enters cannot turn round in it.
# fmt: off
TRAP = from_rows(["..........",
                  "..........",
                  "..#######.",
                  "........#.",
                  "..#######.",
                  "..........",
                  ".........."])
# fmt: on
TRAP_START, TRAP_GOAL = (3, 0), (3, 9)


def test_turning_back_saves_the_ants_a_dead_end_kills():
    rules = MoveRules(max_turn_deg=90)
    on = plan_bcaca(TRAP, TRAP_START, TRAP_GOAL, rules, ColonyParams(), np.random.default_rng(1))
    off = plan_bcaca(TRAP, TRAP_START, TRAP_GOAL, rules, ColonyParams(backtrack=False), np.random.default_rng(1))
    assert on.success and on.ants_lost == 0, picture(TRAP, TRAP_START, TRAP_GOAL, on)
    assert off.ants_lost > 0, picture(TRAP, TRAP_START, TRAP_GOAL, off)
    # The dead end was marked for the colony: later rounds of the dying ants lose fewer.
    assert off.ants_lost_per_round[-1] < off.ants_lost_per_round[0], off.ants_lost_per_round


def test_learning_keeps_the_ants_out_of_the_concave_pocket():
    cfg = mission("paper_concave")
    lost = {}
    for learn in (True, False):
        params = ColonyParams(learn=learn)
        lost[learn] = sum(
            plan_bcaca(cfg.grid, cfg.start, cfg.goal, cfg.rules, params, np.random.default_rng(s)).ants_lost for s in range(3)
        )
    assert lost[True] < lost[False], lost


def test_a_proven_dead_start_is_no_path():
    # Under a 45-degree limit and a start heading into a closed pocket, every
    # move from the start ends in a dead end: the ants prove it and say so.
    # fmt: off
    grid = from_rows(["#####",
                      "#...#",
                      "#####",
                      "....."])
    # fmt: on
    rules = MoveRules(max_turn_deg=45, start_heading=0)
    with pytest.raises(NoPathError, match="dead end"):
        plan_bcaca(grid, (1, 1), (3, 4), rules, ColonyParams(ants=3, rounds=2), np.random.default_rng(0))


def test_same_seed_same_plan_and_the_record_adds_up():
    cfg = mission("paper_same_side")
    a, b = (plan_bcaca(cfg.grid, cfg.start, cfg.goal, cfg.rules, ColonyParams(), np.random.default_rng(3)) for _ in range(2))
    assert dataclasses.replace(a, time_s=0.0, extra={}) == dataclasses.replace(b, time_s=0.0, extra={})
    assert a.ants_total == 300 and len(a.best_length_per_round) == 10
    assert a.length_cells <= a.colony_best_length_cells + 1e-9


def test_mission_files_switch_the_colony_changes(tmp_path):
    from bcaca_mav.errors import ConfigError

    base = "map: {rows: ['....', '....']}\nstart: [0, 0]\ngoal: [1, 3]\n"
    path = tmp_path / "m.yaml"
    path.write_text(base + "planner: {name: bcaca, learn: false, sample: false, goal_temperature_cells: 0.5}\n")
    cfg = load_mission(path)
    assert isinstance(cfg.params, ColonyParams)
    assert (cfg.params.learn, cfg.params.sample, cfg.params.backtrack) == (False, False, True)
    assert cfg.params.goal_temperature_cells == 0.5
    path.write_text(base + "planner: {name: bcaca-guided, ants: 5}\n")
    assert load_mission(path).params.ants == 5
    path.write_text(base + "planner: {name: bcaca-guided, learn: false}\n")
    with pytest.raises(ConfigError, match="learn"):
        load_mission(path)


def test_a_path_that_breaks_a_rule_the_walk_does_not_know_is_refused(monkeypatch):
    # Stands in for a move rule added to moves.py after the walk was written.
    monkeypatch.setattr(colony, "path_violation", lambda grid, path, rules: "step 3: too tight a turn")
    cfg = mission("classic_g20")
    result = plan_bcaca(cfg.grid, cfg.start, cfg.goal, cfg.rules, ColonyParams(), np.random.default_rng(0))
    assert not result.success and result.path == ()
    assert result.extra["violation"] == "step 3: too tight a turn"


def test_the_move_budget_grows_with_the_map_so_a_long_path_fits():
    # A corridor 1299 moves long: with the paper's fixed 1000 moves every ant is lost.
    grid = GridMap(np.ones((2, 1300), dtype=bool))
    start, goal = (0, 0), (0, 1299)
    assert move_budget(ColonyParams(), grid.shape) == 6500
    assert move_budget(ColonyParams(), (20, 20)) == 1000  # the paper's setting keeps the paper's budget
    assert move_budget(ColonyParams(max_moves=300), grid.shape) == 300  # a given budget is kept
    small = ColonyParams(ants=3, rounds=1, max_moves=1000)
    assert not plan_bcaca(grid, start, goal, MoveRules(), small, np.random.default_rng(0)).success
    result = plan_bcaca(grid, start, goal, MoveRules(), ColonyParams(ants=3, rounds=1), np.random.default_rng(0))
    assert result.success and result.length_cells == pytest.approx(1299.0)


def test_the_move_budget_follows_what_the_colony_learns_so_a_winding_route_is_found():
    # 30 corridors of 60 cells: a route of about 1800 moves, past the paper's
    # 1000 (which the map's side, 59, does not raise). With that fixed budget
    # every ant is lost; the default budget grows as the ants learn.
    free = np.zeros((59, 60), dtype=bool)
    free[::2] = True
    for i in range(29):
        free[2 * i + 1, 59 if i % 2 == 0 else 0] = True
    grid = GridMap(free)
    start, goal = (0, 0), (58, 0)
    rules = MoveRules(max_turn_deg=180)
    optimum = exact_module.shortest_path(grid, start, goal, rules)[1]
    assert optimum > 1000
    fixed = ColonyParams(ants=5, rounds=2, max_moves=1000)
    assert not plan_bcaca(grid, start, goal, rules, fixed, np.random.default_rng(0)).success
    result = plan_bcaca(grid, start, goal, rules, ColonyParams(ants=5, rounds=2), np.random.default_rng(0))
    assert result.success and result.ants_lost == 0, picture(grid, start, goal, result)
    assert result.length_cells == pytest.approx(optimum)


def test_straightening_makes_the_same_moves_in_fewer_legs():
    # A staircase of E and SE moves in open space: the same moves, one leg each.
    grid = GridMap(np.ones((6, 12), dtype=bool))
    stairs = [(0, 0), (0, 1), (1, 2), (1, 3), (2, 4), (2, 5), (3, 6), (3, 7), (4, 8), (4, 9)]
    rules = MoveRules(max_turn_deg=90)
    straight = improve_path(grid, stairs, rules)
    assert path_length(straight) == pytest.approx(path_length(stairs))
    assert straight[0] == stairs[0] and straight[-1] == stairs[-1]
    assert path_violation(grid, straight, rules) is None
    assert path_turns(straight, None)[0] == 1 < path_turns(stairs, None)[0]


@pytest.mark.parametrize("path", MISSIONS, ids=lambda p: p.stem)
def test_on_the_bundled_missions_the_colony_turns_no_more_than_exact_where_as_long(path):
    cfg = load_mission(path)
    exact = exact_module.plan_exact(cfg.grid, cfg.start, cfg.goal, cfg.rules)
    for seed in range(3):
        result = plan_bcaca(cfg.grid, cfg.start, cfg.goal, cfg.rules, ColonyParams(), np.random.default_rng(seed))
        if abs(result.length_cells - exact.length_cells) < 1e-9:
            assert result.turns <= exact.turns, picture(cfg.grid, cfg.start, cfg.goal, result)
