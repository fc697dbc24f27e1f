"""The traditional ant colony algorithm: the baseline the BCACA paper compares
against (Dorigo's Ant System, as the usual grid path-planning code runs it).

Each round, m ants walk from the start. From its cell an ant may take any move
the shared move rules allow (free cell, no corner cutting unless allowed, turn
limit against its heading), minus the cells it has visited when ``tabu`` is on.
It picks one by roulette wheel with probability proportional to
``tau[cell]^alpha * (1 / d(cell, goal))^beta``, d the Euclidean distance; a
move onto the goal is always taken. An ant is lost (the paper's definition) if
it is not at the goal after ``max_moves`` moves, if it comes back to the start
cell, or if it has no move left. After each round every cell evaporates,
``tau = (1 - rho) tau``, and each ant that arrived adds ``Q / L`` on the cells
of its path, L its length. The best path of all rounds is the result.

All ants of a round step together as numpy rows; ants that arrived or were lost
are dropped from the active set. The per-cell weights change only between
rounds, so they are computed once a round, not at every step.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from bcaca_mav.errors import ConfigError
from bcaca_mav.grid import Cell, GridMap
from bcaca_mav.planning.moves import (
    DIR_COL,
    DIR_ROW,
    NO_HEADING,
    STEP_LENGTH,
    MoveRules,
    allowed_turns,
    check_endpoints,
    move_mask,
    path_turns,
)
from bcaca_mav.planning.params import AcaParams
from bcaca_mav.planning.result import PlanResult

# Cell weights are scaled into [_FLOOR, 1] each round, and the goal gets
# _GOAL_WEIGHT: a roulette draw of at least 2**-53 of the wheel then always
# lands on the goal when it is a candidate (d = 0: taken at once), and no
# candidate's weight is 0, so a row's total is 0 only when it has no candidate.
_FLOOR = 1e-200
_GOAL_WEIGHT = 1e200


@dataclass(frozen=True)
class _Board:
    """What does not depend on the ants. Cells are flat indices
    i = row * cols + col; an ant's state is i * 9 + heading.

    target: int (cells, 8), the cell move k lands on (i itself where not allowed).
    allowed: bool (cells * 9, 8), move k from the state keeps the move rules.
    log_eta: float (cells,), beta * log(1 / d(cell, goal)); 0 at the goal.
    """

    cols: int
    target: np.ndarray
    allowed: np.ndarray
    log_eta: np.ndarray


def _board(grid: GridMap, goal: Cell, rules: MoveRules, beta: float) -> _Board:
    rows, cols = grid.shape
    moves = move_mask(grid, rules).reshape(rows * cols, 8)
    index = np.arange(rows * cols)
    target = index[:, None] + (DIR_ROW * cols + DIR_COL)[None, :]
    target = np.where(moves, target, index[:, None])
    allowed = (moves[:, None, :] & allowed_turns(rules)[None, :, :]).reshape(-1, 8)
    rr, cc = np.divmod(index, cols)
    dist = np.hypot(rr - goal[0], cc - goal[1])
    # The goal's own weight is set apart (_GOAL_WEIGHT): keep its log finite here.
    dist[goal[0] * cols + goal[1]] = 1.0
    log_eta = -beta * np.log(dist)
    return _Board(cols=cols, target=target, allowed=allowed, log_eta=log_eta)


def _cell_weights(board: _Board, tau: np.ndarray, alpha: float, goal: int) -> np.ndarray:
    """float (cells,): tau^alpha * eta^beta scaled into [_FLOOR, 1], the goal
    _GOAL_WEIGHT. Computed through logarithms so that a large map's (1/d)^beta
    or long-evaporated tau cannot underflow before the scaling."""
    with np.errstate(divide="ignore"):
        logw = alpha * np.log(tau) + board.log_eta
    logw[goal] = -np.inf
    w = np.maximum(np.exp(logw - logw.max()), _FLOOR)
    w[goal] = _GOAL_WEIGHT
    return w


@dataclass(frozen=True)
class _Round:
    """One round's outcome. paths: the cell-index paths of the ants that arrived."""

    paths: tuple[np.ndarray, ...]
    lengths: tuple[float, ...]
    lost: int
    trapped: np.ndarray | None = None  # the lost ant that walked longest (the paper's Fig. 4)


def _walk(board: _Board, weight: np.ndarray, start: int, goal: int, h0: int,
          params: AcaParams, rng: np.random.Generator) -> _Round:
    """Send ``params.ants`` ants out at once; weight (cells,) from _cell_weights."""
    m, n_cells = params.ants, board.target.shape[0]
    trail = np.empty((m, params.max_moves + 1), dtype=np.int64)
    trail[:, 0] = start
    pos = np.full(m, start, dtype=np.int64)
    state = pos * 9 + h0
    length = np.zeros(m)
    n_moves = np.zeros(m, dtype=np.int64)
    visited = np.zeros((m, n_cells), dtype=bool) if params.tabu else None
    if visited is not None:
        visited[:, start] = True
    active = np.arange(m)
    arrived: list[np.ndarray] = []
    steps = 0
    while active.size and steps < params.max_moves:
        nxt = board.target[pos[active]]
        cand = board.allowed[state[active]]
        if visited is not None:
            cand &= ~visited[active[:, None], nxt]
        cum = np.cumsum(weight[nxt] * cand, axis=1)
        total = cum[:, 7]
        # 1 - u lies in (0, 1], so the draw is > 0 and <= total: the first
        # entry whose running sum reaches it is a candidate.
        draw = (1.0 - rng.random(active.size)) * total
        choice = np.count_nonzero(cum < draw[:, None], axis=1)
        has_move = total > 0.0
        steps += 1
        moving = active[has_move]
        k = choice[has_move]
        new = nxt[has_move, k]
        pos[moving] = new
        state[moving] = new * 9 + k
        length[moving] += STEP_LENGTH[k]
        n_moves[moving] = steps
        trail[moving, steps] = new
        if visited is not None:
            visited[moving, new] = True
        at_goal = new == goal
        arrived.append(moving[at_goal])
        active = moving[~at_goal & (new != start)]
    # Ants still walking after max_moves, stuck or back at the start are lost.
    done = np.sort(np.concatenate(arrived)) if arrived else np.zeros(0, dtype=np.int64)
    lost = np.setdiff1d(np.arange(m), done)
    trapped = None
    if lost.size:
        a = lost[np.argmax(n_moves[lost])]
        trapped = trail[a, : n_moves[a] + 1].copy()
    return _Round(paths=tuple(trail[a, : n_moves[a] + 1].copy() for a in done),
                  lengths=tuple(float(length[a]) for a in done), lost=m - done.size, trapped=trapped)


def _check(grid: GridMap, start: Cell, goal: Cell, params: AcaParams) -> None:
    check_endpoints(grid, start, goal)
    if params.ants < 1 or params.rounds < 1 or params.max_moves < 1:
        raise ConfigError(f"aca: ants, rounds and max_moves must be >= 1, got "
                          f"{params.ants}, {params.rounds}, {params.max_moves}")
    # rho = 1 would leave tau = 0 off the deposited cells, and 0^alpha is no weight.
    if not 0.0 < params.rho < 1.0:
        raise ConfigError(f"aca: rho must be in (0, 1), got {params.rho}")


def plan_aca(grid: GridMap, start: Cell, goal: Cell, rules: MoveRules,
             params: AcaParams | None = None,
             rng: np.random.Generator | None = None) -> PlanResult:
    """Planner entry point (the shared signature). No ant arriving is not an
    error: the result then has success False and an empty path.
    ``extra["tau"]``: the pheromone (rows, cols) after the last round;
    ``extra["trapped_trajectory"]``: the cells of the first round's lost ant
    that walked longest, or None."""
    t0 = time.perf_counter()
    params = params if params is not None else AcaParams()
    rng = rng if rng is not None else np.random.default_rng()
    _check(grid, start, goal, params)
    if start == goal:
        return PlanResult(planner="aca", success=True, path=(start,), length_cells=0.0,
                          turns=0, max_turn_deg=0, ants_lost_per_round=(0,) * params.rounds,
                          best_length_per_round=(0.0,) * params.rounds,
                          time_s=time.perf_counter() - t0, ants_per_round=params.ants,
                          colony_best_length_cells=0.0)
    board = _board(grid, goal, rules, params.beta)
    cols = board.cols
    s, g = start[0] * cols + start[1], goal[0] * cols + goal[1]
    h0 = NO_HEADING if rules.start_heading is None else rules.start_heading
    tau = np.ones(board.target.shape[0])
    best_len, best_path = math.inf, None
    trapped = None
    lost_per_round: list[int] = []
    best_per_round: list[float] = []
    for _ in range(params.rounds):
        weight = _cell_weights(board, tau, params.alpha, g)
        outcome = _walk(board, weight, s, g, h0, params, rng)
        tau *= 1.0 - params.rho
        for path, length in zip(outcome.paths, outcome.lengths):
            tau[np.unique(path)] += params.q / length
            if length < best_len:
                best_len, best_path = length, path
        if trapped is None and outcome.trapped is not None:
            trapped = tuple((int(i) // cols, int(i) % cols) for i in outcome.trapped)
        lost_per_round.append(outcome.lost)
        best_per_round.append(best_len)
    record = dict(ants_lost_per_round=tuple(lost_per_round),
                  best_length_per_round=tuple(best_per_round), ants_per_round=params.ants,
                  extra={"tau": tau.reshape(grid.shape), "trapped_trajectory": trapped})
    if best_path is None:
        return PlanResult(planner="aca", success=False, path=(), length_cells=math.inf,
                          turns=0, max_turn_deg=0, time_s=time.perf_counter() - t0,
                          colony_best_length_cells=math.inf, **record)
    path = tuple((int(i) // cols, int(i) % cols) for i in best_path)
    turns, max_turn = path_turns(path, rules.start_heading)
    return PlanResult(planner="aca", success=True, path=path, length_cells=best_len,
                      turns=turns, max_turn_deg=max_turn, time_s=time.perf_counter() - t0,
                      colony_best_length_cells=best_len, **record)
