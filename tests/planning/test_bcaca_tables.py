"""The paper's and the guided colony's per-state tables: filled where ants go,
equal to eqs. 9-10 written out over the whole map."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from bcaca_mav.config import default_params
from bcaca_mav.grid import GridMap
from bcaca_mav.planning.bcaca import GOAL_TEMPERATURE_CELLS, _Colony
from bcaca_mav.planning.exact import cost_to_go
from bcaca_mav.planning.moves import DIR_COL, DIR_ROW, STEP_LENGTH, MoveRules, allowed_turns, move_mask
from bcaca_mav.planning.sector import obstacle_terms, shift_to_move


def _colony(mode: str, grid: GridMap, rules: MoveRules) -> _Colony:
    params = default_params("bcaca-guided" if mode == "guided" else "bcaca-paper")
    return _Colony(grid, (0, 0), (grid.rows - 1, grid.cols - 1), rules, replace(params, mode=mode), np.random.default_rng(3))


def _walled(n: int) -> GridMap:
    free = np.ones((n, n), dtype=bool)
    free[n // 3, : 2 * n // 3] = False
    free[2 * n // 3, n // 3 :] = False
    return GridMap(free)


def test_guided_ants_fill_only_the_states_they_are_in():
    grid = _walled(200)
    colony = _colony("guided", grid, MoveRules(max_turn_deg=90))
    for _ in range(3):
        colony.run_round()
    filled = int((colony.slot[: colony.n_states] >= 0).sum())
    assert filled == colony.used[0] - 3 > 0
    # The ants' states, not the map's: a few percent of 200 x 200 x 9.
    assert filled < 0.05 * colony.n_states


@pytest.mark.parametrize("mode", ["guided", "paper"])
def test_rows_filled_on_demand_are_the_whole_map_tables(mode):
    grid = _walled(24)
    rules = MoveRules(max_turn_deg=90)
    colony = _colony(mode, grid, rules)
    rows, cols = grid.shape
    n = rows * cols * 9
    states = np.arange(n, dtype=np.int32)
    at = colony.ensure(states)
    got = colony.likelihood[at]
    # eqs. 9-10 over the whole map at once, as the colony once held them.
    params = colony.params
    goal = colony.goal
    mask = move_mask(grid, rules)
    a1, a2, a3 = params.alphas
    f2, f3 = obstacle_terms(grid, params.rr, params.half_angle_deg, params.d0_cells)
    if mode == "guided":
        mask = mask.copy()
        mask[0, 1, 4] = mask[1, 0, 2] = mask[1, 1, 3] = False  # no move back into the start
        ctg = cost_to_go(grid, goal, rules, mask)
        next_ctg = shift_to_move(ctg[:, :, :8], np.inf)
        cand = mask[:, :, None, :] & allowed_turns(rules)[None, None] & np.isfinite(next_ctg)[:, :, None, :]
        through = STEP_LENGTH + np.where(np.isfinite(next_ctg), next_ctg, 1e9)
        here = np.where(np.isfinite(ctg), ctg, 0.0)
        regret = np.maximum(through[:, :, None, :] - here[:, :, :, None], 0.0)
        f = np.exp(regret * (-a1 / GOAL_TEMPERATURE_CELLS)) * ((f2**a2 * f3**a3)[:, :, None, :] * cand)
    else:
        cand = mask[:, :, None, :] & allowed_turns(rules)[None, None]
        rr_, cc_ = np.mgrid[0:rows, 0:cols]
        f1 = shift_to_move(np.repeat((1.0 / np.maximum(np.hypot(rr_ - goal[0], cc_ - goal[1]), 1e-12))[:, :, None], 8, 2), 0.0)
        f = (a1 * f1 + a2 * f2 + a3 * f3)[:, :, None, :] * cand
    f = f.reshape(n, 8)
    # Next to the goal the ant enters it (from row 23, col 22 it moves east: k = 0).
    for k, cell in ((0, (23, 22)), (6, (22, 23)), (7, (22, 22))):
        s = (cell[0] * cols + cell[1]) * 9 + np.flatnonzero(cand[cell[0], cell[1], :, k])
        f[s] = 0.0
        f[s, k] = 1.0
    total = f.sum(axis=1, keepdims=True)
    want = np.divide(f, total, out=np.zeros_like(f), where=total > 0)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=0)
    # Impossible moves lead to the stuck state, moves into the goal to arrival,
    # the rest to the state they enter.
    nxt = colony.transitions[at]
    possible = cand.reshape(n, 8)
    assert ((nxt == n + 2) == ~possible).all()
    assert nxt[(23 * cols + 22) * 9 + 8, 0] == n
    s, k = np.nonzero(possible & (nxt < n))
    assert (nxt[s, k] == (s // 9 + DIR_ROW[k] * cols + DIR_COL[k]) * 9 + k).all()
