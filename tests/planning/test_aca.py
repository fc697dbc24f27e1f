"""The traditional ACA baseline: Ant System rules, the paper's "ant lost",
the pheromone update, and its speed."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from bcaca_mav.errors import ConfigError
from bcaca_mav.grid import from_rows, load_movingai
from bcaca_mav.planning.aca import _board, _cell_weights, _walk, plan_aca
from bcaca_mav.planning.moves import (
    DIRECTIONS,
    NO_HEADING,
    MoveRules,
    allowed_turns,
    move_mask,
    path_violation,
)
from bcaca_mav.planning.params import AcaParams

from .support import BUNDLED_MAPS, picture

# Two routes of equal length around a block from (2, 0) to (2, 4): the first
# move is N or S, nothing else.
RING = from_rows([".....",
                  ".###.",
                  ".###.",
                  ".###.",
                  "....."])
RING_START, RING_GOAL = (2, 0), (2, 4)


def first_moves_north(paths, cols):
    return sum(int(p[1]) == 1 * cols + 0 for p in paths)


@pytest.mark.parametrize(("ratio", "expected"), [(1.0, 0.5), (3.0, 0.75)])
def test_roulette_follows_the_weights(ratio, expected):
    board = _board(RING, RING_GOAL, MoveRules(max_turn_deg=90), beta=0.0)
    weight = _cell_weights(board, np.ones(25), alpha=1.0, goal=RING_GOAL[0] * 5 + RING_GOAL[1])
    weight[1 * 5 + 0] *= ratio
    params = AcaParams(ants=2000, rounds=1)
    out = _walk(board, weight, 2 * 5 + 0, 2 * 5 + 4, NO_HEADING, params,
                np.random.default_rng(3))
    assert out.lost == 0
    share = first_moves_north(out.paths, 5) / params.ants
    assert share == pytest.approx(expected, abs=0.04)


def test_cell_weights_are_tau_alpha_times_inverse_distance_beta():
    grid = from_rows(["......"])
    goal = (0, 5)
    board = _board(grid, goal, MoveRules(max_turn_deg=180), beta=3.0)
    tau = np.array([1.0, 2.0, 1.0, 0.5, 1.0, 1.0])
    w = _cell_weights(board, tau, alpha=2.0, goal=5)
    expected = tau**2 * (1.0 / np.abs(np.arange(6) - 5.0).clip(1)) ** 3
    assert w[:5] / w[0] == pytest.approx(expected[:5] / expected[0])
    assert w[5] > 1e100 * w[:5].max()  # the goal: d = 0


def test_an_ant_next_to_the_goal_always_takes_it():
    # beta = 0: the heuristic alone would not prefer the goal.
    grid = from_rows(["...", "...", "..."])
    result = plan_aca(grid, (1, 1), (0, 1), MoveRules(max_turn_deg=180),
                      AcaParams(ants=50, rounds=2, beta=0.0), np.random.default_rng(0))
    assert result.path == ((1, 1), (0, 1))
    assert result.ants_lost_per_round == (0, 0)


def test_pheromone_evaporates_everywhere_and_each_ant_deposits_q_over_l():
    grid = from_rows(["....",
                      "####"])
    params = AcaParams(ants=7, rounds=1, rho=0.25, q=2.0)
    result = plan_aca(grid, (0, 0), (0, 3), MoveRules(max_turn_deg=90, start_heading=0), params,
                      np.random.default_rng(0))
    assert result.path == ((0, 0), (0, 1), (0, 2), (0, 3))
    tau = result.extra["tau"]
    on_path = 0.75 + 7 * 2.0 / 3.0
    assert tau[0].tolist() == pytest.approx([on_path] * 4)
    assert tau[1].tolist() == pytest.approx([0.75] * 4)


@pytest.mark.parametrize("tabu", [True, False])
def test_ants_that_come_back_to_the_start_are_lost(tabu):
    # From (0, 1) half the ants go west into the dead end: without tabu they
    # come back to the start, with tabu they have no move left. Lost either way.
    grid = from_rows(["...."])
    params = AcaParams(ants=400, rounds=1, alpha=0.0, beta=0.0, tabu=tabu)
    result = plan_aca(grid, (0, 1), (0, 3), MoveRules(max_turn_deg=180), params,
                      np.random.default_rng(1))
    assert result.path == ((0, 1), (0, 2), (0, 3))
    assert result.ants_lost_per_round[0] == pytest.approx(200, abs=40)


def test_ants_lost_after_max_moves():
    grid = from_rows(["....."])
    result = plan_aca(grid, (0, 0), (0, 4), MoveRules(), AcaParams(ants=5, rounds=3, max_moves=3),
                      np.random.default_rng(0))
    assert not result.success and result.path == ()
    assert result.ants_lost_per_round == (5, 5, 5)
    assert result.best_length_per_round == (math.inf,) * 3
    assert math.isinf(result.length_cells)


def test_unreachable_goal_is_no_error():
    grid = from_rows(["..#..",
                      "..#.."])
    result = plan_aca(grid, (0, 0), (0, 4), MoveRules(), AcaParams(ants=4, rounds=2),
                      np.random.default_rng(0))
    assert not result.success and result.ants_lost_per_round == (4, 4)


def test_start_heading_and_turn_limit_bind_the_first_move():
    grid = from_rows(["...",
                      "...",
                      "..."])
    rules = MoveRules(max_turn_deg=45, start_heading=0)  # facing east
    for seed in range(5):
        result = plan_aca(grid, (1, 0), (1, 2), rules, AcaParams(ants=8, rounds=2),
                          np.random.default_rng(seed))
        assert result.success
        assert path_violation(grid, result.path, rules) is None, picture(grid, (1, 0), (1, 2),
                                                                          result)


@pytest.mark.parametrize(("changes", "needle"), [
    ({"ants": 0}, "ants, rounds and max_moves must be >= 1"),
    ({"rounds": 0}, "ants, rounds and max_moves must be >= 1"),
    ({"rho": 1.0}, r"rho must be in \(0, 1\)"),
    ({"rho": 0.0}, r"rho must be in \(0, 1\)"),
])
def test_bad_parameters(changes, needle):
    with pytest.raises(ConfigError, match=needle):
        plan_aca(from_rows([".."]), (0, 0), (0, 1), MoveRules(), AcaParams(**changes),
                 np.random.default_rng(0))


@pytest.mark.parametrize(("cell", "why"), [((0, 2), "is on an obstacle"),
                                           ((5, 0), "is outside the map")])
def test_start_off_the_free_cells(cell, why):
    with pytest.raises(ConfigError, match=re.escape(f"start {cell} {why}")):
        plan_aca(from_rows(["..#"]), cell, (0, 0), MoveRules(), None, np.random.default_rng(0))


def test_thirty_ants_ten_rounds_on_20x20_fly_three_hundred_ants():
    # Its speed is bench/planners.py's business, not a test's.
    grid = load_movingai(BUNDLED_MAPS / "classic_g20.map")
    result = plan_aca(grid, (0, 0), (19, 19), MoveRules(), AcaParams(), np.random.default_rng(1))
    assert result.ants_total == 300 and len(result.ants_lost_per_round) == 10
    assert result.ants_lost <= 300 and all(0 <= n <= 30 for n in result.ants_lost_per_round)


def reference_ant(grid, start, goal, rules, beta, max_moves, rng):
    """One tabu ant of the first round (tau = 1), written straight from the
    definition, one cell at a time: (arrived, length)."""
    mask, table = move_mask(grid, rules), allowed_turns(rules)
    pos, heading, seen, length = start, NO_HEADING, {start}, 0.0
    for _ in range(max_moves):
        options = []
        for k, (dr, dc) in enumerate(DIRECTIONS):
            cell = (pos[0] + dr, pos[1] + dc)
            if mask[pos[0], pos[1], k] and table[heading, k] and cell not in seen:
                options.append((k, cell))
        if not options:
            return False, length
        goal_moves = [o for o in options if o[1] == goal]
        if goal_moves:
            k, cell = goal_moves[0]
        else:
            w = np.array([math.dist(c, goal) ** -beta for _, c in options])
            k, cell = options[rng.choice(len(options), p=w / w.sum())]
        pos, heading = cell, k
        seen.add(cell)
        length += math.hypot(*DIRECTIONS[k])
        if pos == goal:
            return True, length
    return False, length


@pytest.mark.parametrize("max_turn_deg", [90, 180])
def test_vectorised_ants_match_a_one_at_a_time_ant(max_turn_deg):
    grid = load_movingai(BUNDLED_MAPS / "classic_g20.map")
    rules, n = MoveRules(max_turn_deg=max_turn_deg), 600
    rng = np.random.default_rng(11)
    walks = [reference_ant(grid, (0, 0), (19, 19), rules, 7.0, 1000, rng) for _ in range(n)]
    ref_lost = sum(not ok for ok, _ in walks) / n
    ref_len = np.mean([length for ok, length in walks if ok])
    board = _board(grid, (19, 19), rules, beta=7.0)
    weight = _cell_weights(board, np.ones(400), alpha=1.0, goal=399)
    out = _walk(board, weight, 0, 399, NO_HEADING, AcaParams(ants=n), np.random.default_rng(12))
    # Same distribution: loss rates (about 0.92 here) within a few standard
    # errors, mean length of the arrived ants within a few percent.
    assert out.lost / n == pytest.approx(ref_lost, abs=0.05)
    assert np.mean(out.lengths) == pytest.approx(ref_len, rel=0.08)
