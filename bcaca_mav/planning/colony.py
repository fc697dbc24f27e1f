"""The default BCACA: the paper's colony, with only what the paper gives an ant.

An ant (a simulated UAV) knows its Moore neighbourhood, what it senses in the
prediction sector of each candidate (radius RR, 80 degrees; sector.py), the
goal's position, the pheromone, and what the colony has learned in earlier
moves and rounds. Nothing here searches the map, before, during or after the
walk: there is no cost-to-go, no distance transform and no call into
exact.py (tests/planning/test_colony.py makes every one of them raise).

Per move of an ant in state s = (cell n, heading h), as in the paper:

1. candidates: the free Moore neighbours W_k that keep the turn limit and the
   corner rule (moves.py), minus those the colony has marked dead;
2. prior P(W_k) = tau(W_k) / sum tau                                (eq. 4)
3. likelihood from f1 (goal), f2 and f3 (sector obstacle terms)     (eqs. 6-10)
4. posterior ~ prior x likelihood                                   (eq. 11)
5. decision: the largest posterior (eq. 12), exact ties broken at random; a
   draw from the posterior instead is a switch (``sample``), measured worse:
   the learned estimates already make each ant walk differently from the last;
6. after each round, pheromone along the round's and the overall best path
   (eqs. 13-14, with evaporation everywhere and max-min bounds).

What the colony learns, and how f1 uses it. Every state carries an estimate
of the length still to go, shared by all ants (stigmergy, like the
pheromone). It starts at the octile distance from the cell to the goal: the
goal's position is all an ant knows of it. An ant standing in s looks at its
candidates and raises the estimate of s to the best "step + estimate of W_k"
they offer (the learning rule of Korf's LRTA*, 1990): where the straight line
promised too much (the back of a concave pocket), the promise rises, and
later ants stop walking in. A state with no live candidate gets infinity: a
dead end, for every ant after. The estimates only ever rise and stay below
the true remaining length, so a dead mark is never wrong. f1 of a candidate
is exp(-regret / T), the regret being how much its estimate exceeds the best
candidate's: the paper's goal attraction, measured relative to the
alternatives and corrected by experience.

An ant that reaches a dead end turns back along its own track to the last
state with a live move (it is not lost: the paper's ants die there). An ant
that comes back to a state of its own path drops the loop. It is lost after
``max_moves`` moves (turning back counts), or when it is stuck with nowhere
to turn back to.

The ants of a round fly one after the other, as in the paper's loop (steps
5-6), each learning from the ones before; the walk is compiled with numba
(``cache=True``, so the compilation is paid once per installation).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numba
import numpy as np

from bcaca_mav.errors import ConfigError, NoPathError
from bcaca_mav.grid import Cell, GridMap
from bcaca_mav.planning.moves import (
    DIR_COL,
    DIR_ROW,
    DIRECTIONS,
    NO_HEADING,
    STEP_LENGTH,
    MoveRules,
    allowed_turns,
    check_endpoints,
    move_mask,
    path_length,
    path_turns,
    path_violation,
)
from bcaca_mav.planning.params import ColonyParams
from bcaca_mav.planning.result import PlanResult
from bcaca_mav.planning.sector import obstacle_terms
from bcaca_mav.planning.shortcuts import improve_path

logger = logging.getLogger(__name__)
SQRT2 = math.sqrt(2.0)
#: max-min pheromone bounds, as a ratio tau_max / tau_min.
PHEROMONE_RANGE = 20.0


def octile_to(grid_shape: tuple[int, int], goal: Cell) -> np.ndarray:
    """float (rows * cols,): the octile distance from every cell to the goal,
    obstacles ignored. A closed formula of the goal's position (what an ant
    knows of the goal), not a search."""
    rows, cols = grid_shape
    r, c = np.divmod(np.arange(rows * cols), cols)
    dr, dc = np.abs(r - goal[0]), np.abs(c - goal[1])
    return np.maximum(dr, dc) + (SQRT2 - 1.0) * np.minimum(dr, dc)


@dataclass(frozen=True)
class Board:
    """What does not change while the ants fly. Cells are flat indices
    i = row * cols + col, states i * 9 + heading.

    moves: bool (cells, 8), move k from cell i keeps the map and corner rules
    (and does not re-enter the start when the start has no heading);
    turn_ok: bool (9, 8), [heading, move] within the turn limit;
    offset: int (8,), the flat index change of move k;
    obstacle: float (cells, 8), f2^a2 f3^a3 of the candidate move k enters.
    """

    cols: int
    moves: np.ndarray
    turn_ok: np.ndarray
    offset: np.ndarray
    obstacle: np.ndarray
    start_state: int
    goal_cell: int


def board(grid: GridMap, start: Cell, goal: Cell, rules: MoveRules, params: ColonyParams) -> Board:
    rows, cols = grid.shape
    mask = move_mask(grid, rules)
    if rules.start_heading is None:
        # A start without heading allows any first move, so no shortest path
        # comes back to it; the paper counts an ant that does as lost. With a
        # start heading the vehicle may have to loop back over its start.
        mask = mask.copy()
        for k, (dr, dc) in enumerate(DIRECTIONS):
            r0, c0 = start[0] - dr, start[1] - dc
            if 0 <= r0 < rows and 0 <= c0 < cols:
                mask[r0, c0, k] = False
    f2, f3 = obstacle_terms(grid, params.rr, params.half_angle_deg, params.d0_cells)
    _, a2, a3 = params.alphas
    # A weighted geometric mean rather than the paper's sum (eq. 9): with the
    # sum, f2 and f3 are ~1 in open space and floor every candidate at
    # a2 + a3, which drowns the goal term. f1 ** a1 enters in the walk.
    obstacle = (f2**a2) * (f3**a3)
    h0 = NO_HEADING if rules.start_heading is None else rules.start_heading
    return Board(
        cols=cols,
        moves=mask.reshape(rows * cols, 8),
        turn_ok=allowed_turns(rules),
        offset=(DIR_ROW * cols + DIR_COL).astype(np.int64),
        obstacle=np.ascontiguousarray(obstacle.reshape(rows * cols, 8)),
        start_state=(start[0] * cols + start[1]) * 9 + h0,
        goal_cell=goal[0] * cols + goal[1],
    )


@dataclass
class Memory:
    """What the colony has learned, shared by every ant of every round.

    cell_to_go: float (cells,), a lower bound on the remaining length from the
    cell whatever the heading (no turn limit), raised by the ants;
    state_to_go: float (cells * 9,), the same per (cell, heading) under the
    turn limit, inf for a dead end; tau: float (cells,), the pheromone.
    """

    cell_to_go: np.ndarray
    state_to_go: np.ndarray
    tau: np.ndarray

    @classmethod
    def fresh(cls, grid: GridMap, goal: Cell) -> Memory:
        n = grid.rows * grid.cols
        return cls(cell_to_go=octile_to(grid.shape, goal), state_to_go=np.zeros(n * 9), tau=np.ones(n))


@numba.njit(cache=True)
def _fly(
    moves,
    turn_ok,
    offset,
    step,
    obstacle,
    cell_to_go,
    state_to_go,
    tau,
    rng,
    ants,
    start_state,
    goal_cell,
    max_moves,
    learn,
    dead_ends,
    backtrack,
    sample,
    loop_erasure,
    sharpness,
    stamp,
    where,
    tag0,
    paths,
    path_len,
    length,
    trail,
    trail_len,
    arrived,
):  # pragma: no cover - compiled
    """Fly the ``ants`` ants of one round one after the other, drawing from
    the numpy Generator rng (numba advances its state). Writes per ant a: paths[a, :path_len[a]] the states of its
    path (loops and dead branches dropped) and length[a] its length,
    trail[a, :trail_len[a]] every cell it flew over, arrived[a]. stamp/where: scratch (states,), which ant last
    put a state on its path and where; tag0 keeps tags unique across rounds."""
    inf = np.inf
    value = np.empty(8)
    weight = np.empty(8)
    for a in range(ants):
        tag = tag0 + a + 1
        state = start_state
        depth = 0
        paths[a, 0] = state
        stamp[state] = tag
        where[state] = 0
        trail[a, 0] = state // 9
        t = 0
        arrived[a] = False
        while t < max_moves:
            cell = state // 9
            h = state % 9
            best = inf
            k_goal = -1
            for k in range(8):
                value[k] = inf
                if not (moves[cell, k] and turn_ok[h, k]):
                    continue
                nc = cell + offset[k]
                if nc == goal_cell:
                    k_goal = k
                    break
                v = state_to_go[nc * 9 + k]
                if cell_to_go[nc] > v:
                    v = cell_to_go[nc]
                value[k] = step[k] + v
                if value[k] < best:
                    best = value[k]
            if k_goal >= 0:
                # The goal is a neighbour: f1 = 1/dist is infinite there.
                t += 1
                depth += 1
                paths[a, depth] = goal_cell * 9 + k_goal
                trail[a, t] = goal_cell
                arrived[a] = True
                break
            if learn:
                # The cell's bound without the turn limit: any heading may
                # take any free move, so it holds for every state of the cell.
                relaxed = inf
                for k in range(8):
                    if moves[cell, k]:
                        nc = cell + offset[k]
                        v = 0.0 if nc == goal_cell else cell_to_go[nc]
                        if step[k] + v < relaxed:
                            relaxed = step[k] + v
                if relaxed > cell_to_go[cell]:
                    cell_to_go[cell] = relaxed
                if best > state_to_go[state] and (best < inf or dead_ends):
                    state_to_go[state] = best
            elif best == inf and dead_ends:
                state_to_go[state] = inf
            if best == inf:
                if backtrack and depth > 0:
                    # Turn back along the own track; the dead branch leaves the path.
                    depth -= 1
                    state = paths[a, depth]
                    t += 1
                    trail[a, t] = state // 9
                    continue
                break
            total = 0.0
            for k in range(8):
                if value[k] < inf:
                    weight[k] = tau[cell + offset[k]] * math.exp((best - value[k]) * sharpness) * obstacle[cell, k]
                else:
                    weight[k] = 0.0
                total += weight[k]
            pick = -1
            if sample:
                x = rng.random() * total
                acc = 0.0
                for k in range(8):
                    if weight[k] > 0.0:
                        acc += weight[k]
                        pick = k
                        if acc >= x:
                            break
            else:
                top = 0.0
                for k in range(8):
                    if weight[k] > top:
                        top = weight[k]
                ties = 0
                for k in range(8):
                    if weight[k] > 0.0 and weight[k] >= top * (1.0 - 1e-12):
                        ties += 1
                choose = int(rng.random() * ties) if ties > 1 else 0
                for k in range(8):
                    if weight[k] > 0.0 and weight[k] >= top * (1.0 - 1e-12):
                        if choose == 0:
                            pick = k
                            break
                        choose -= 1
            nxt = (cell + offset[pick]) * 9 + pick
            t += 1
            trail[a, t] = nxt // 9
            if loop_erasure and stamp[nxt] == tag and where[nxt] <= depth and paths[a, where[nxt]] == nxt:
                depth = where[nxt]
            else:
                depth += 1
                paths[a, depth] = nxt
                stamp[nxt] = tag
                where[nxt] = depth
            state = nxt
        path_len[a] = depth + 1
        trail_len[a] = t + 1
        total = 0.0
        for i in range(1, depth + 1):
            total += step[paths[a, i] % 9]
        length[a] = total


@dataclass(frozen=True)
class Round:
    """One round: the shortest path an ant flew (flat cells) and its length
    (None, inf when no ant arrived), the number lost, and one lost ant's trail
    (or None)."""

    best: np.ndarray | None
    best_length: float
    lost: int
    trapped: np.ndarray | None


def fly_round(
    b: Board,
    memory: Memory,
    params: ColonyParams,
    rng: np.random.Generator,
    round_index: int,
    scratch: tuple[np.ndarray, np.ndarray],
) -> Round:
    m, t_max = params.ants, params.max_moves
    paths = np.empty((m, t_max + 1), dtype=np.int64)
    trail = np.empty((m, t_max + 1), dtype=np.int64)
    path_len = np.empty(m, dtype=np.int64)
    length = np.empty(m)
    trail_len = np.empty(m, dtype=np.int64)
    arrived = np.empty(m, dtype=np.bool_)
    stamp, where = scratch
    _fly(
        b.moves,
        b.turn_ok,
        b.offset,
        STEP_LENGTH,
        b.obstacle,
        memory.cell_to_go,
        memory.state_to_go,
        memory.tau,
        rng,
        m,
        b.start_state,
        b.goal_cell,
        t_max,
        params.learn,
        params.dead_ends,
        params.backtrack,
        params.sample,
        params.loop_erasure,
        params.alphas[0] / params.goal_temperature_cells,
        stamp,
        where,
        round_index * m,
        paths,
        path_len,
        length,
        trail,
        trail_len,
        arrived,
    )
    lost = np.flatnonzero(~arrived)
    trapped = trail[lost[0], : trail_len[lost[0]]].copy() if lost.size else None
    if not arrived.any():
        return Round(best=None, best_length=math.inf, lost=int(lost.size), trapped=trapped)
    a = int(np.flatnonzero(arrived)[np.argmin(length[arrived])])
    return Round(best=paths[a, : path_len[a]] // 9, best_length=float(length[a]), lost=int(lost.size), trapped=trapped)


def update_pheromone(tau: np.ndarray, params: ColonyParams, paths: list[tuple[np.ndarray, float]], best_length: float) -> None:
    """Evaporation on every cell, deposit r Q / L along the given paths
    (eqs. 13-14 with L for d), and max-min bounds around the best length.
    The paper's rule only raises tau along one path and never lowers it
    elsewhere, so the first round's path would lock in."""
    q = float(params.ants) if params.q is None else params.q
    tau *= 1.0 - params.r
    for cells, length in paths:
        tau[cells[1:]] += params.r * q / length
    if params.pheromone_bounds and math.isfinite(best_length):
        tau_max = q / best_length
        np.clip(tau, tau_max / PHEROMONE_RANGE, tau_max, out=tau)


def _check(params: ColonyParams) -> None:
    if params.ants < 1 or params.rounds < 1 or params.max_moves < 1:
        raise ConfigError(
            f"bcaca: ants, rounds and max_moves must be >= 1, got {params.ants}, {params.rounds}, {params.max_moves}"
        )
    if not params.goal_temperature_cells > 0:
        raise ConfigError(f"bcaca: goal_temperature_cells must be > 0, got {params.goal_temperature_cells}")


def plan_bcaca(
    grid: GridMap,
    start: Cell,
    goal: Cell,
    rules: MoveRules,
    params: ColonyParams | None = None,
    rng: np.random.Generator | None = None,
) -> PlanResult:
    """Planner entry point (the shared signature). Raises NoPathError when the
    colony has proven that no path exists (the start state marked dead); when
    no ant arrived otherwise, success is False and the path empty.
    ``extra["trapped_trajectory"]``: the first lost ant's trail, or None;
    ``extra["learned_cells"]``: how many cells the ants' estimates raised."""
    t0 = time.perf_counter()
    params = params if params is not None else ColonyParams()
    rng = rng if rng is not None else np.random.default_rng()
    check_endpoints(grid, start, goal)
    _check(params)
    if start == goal:
        return PlanResult(
            planner="bcaca",
            success=True,
            path=(start,),
            length_cells=0.0,
            turns=0,
            max_turn_deg=0,
            ants_lost_per_round=(0,) * params.rounds,
            best_length_per_round=(0.0,) * params.rounds,
            time_s=time.perf_counter() - t0,
            ants_per_round=params.ants,
            colony_best_length_cells=0.0,
        )
    b = board(grid, start, goal, rules, params)
    memory = Memory.fresh(grid, goal)
    initial = memory.cell_to_go.copy()
    n_states = grid.rows * grid.cols * 9
    scratch = (np.zeros(n_states, dtype=np.int64), np.zeros(n_states, dtype=np.int64))
    cols = grid.cols
    best_path: np.ndarray | None = None
    best_length = math.inf
    round_bests: list[np.ndarray] = []
    lost_per_round: list[int] = []
    best_per_round: list[float] = []
    trapped = None
    for i in range(params.rounds):
        outcome = fly_round(b, memory, params, rng, i, scratch)
        round_best = None
        if outcome.best is not None:
            round_best = (outcome.best, outcome.best_length)
            round_bests.append(outcome.best)
            if outcome.best_length < best_length - 1e-12:
                best_path, best_length = round_best
        deposits = [round_best] if round_best else []
        if best_path is not None and (round_best is None or round_best[0] is not best_path):
            deposits.append((best_path, best_length))
        update_pheromone(memory.tau, params, deposits, best_length)
        if trapped is None and outcome.trapped is not None:
            trapped = tuple((int(c) // cols, int(c) % cols) for c in outcome.trapped)
        lost_per_round.append(outcome.lost)
        best_per_round.append(best_length)
        if not math.isfinite(memory.state_to_go[b.start_state]):
            break
    learned = int(np.count_nonzero(memory.cell_to_go > initial + 1e-9))
    extra = {"trapped_trajectory": trapped, "learned_cells": learned}
    def failed() -> PlanResult:
        return PlanResult(
            planner="bcaca",
            success=False,
            path=(),
            length_cells=math.inf,
            turns=0,
            max_turn_deg=0,
            ants_lost_per_round=tuple(lost_per_round),
            best_length_per_round=tuple(best_per_round),
            time_s=time.perf_counter() - t0,
            ants_per_round=params.ants,
            colony_best_length_cells=math.inf,
            extra=extra,
        )

    if best_path is None:
        if not math.isfinite(memory.state_to_go[b.start_state]):
            raise NoPathError(
                f"no path from {start} to {goal} with turns of at most {rules.max_turn_deg} degrees"
                f"{'' if rules.corner_cutting else ' and no corner cutting'}: every move from the "
                f"start leads into a dead end the ants marked"
            )
        return failed()
    final = [(int(c) // cols, int(c) % cols) for c in best_path]
    if params.local_search:
        # Only the ants' own paths: the best of each round, shortened.
        rule_mask = move_mask(grid, rules)
        seen: set[bytes] = set()
        for candidate in round_bests:
            if candidate.tobytes() in seen:
                continue
            seen.add(candidate.tobytes())
            cells = [(int(c) // cols, int(c) % cols) for c in candidate]
            better = improve_path(grid, cells, rules, rule_mask, b.turn_ok)
            # The rules are checked again as a whole (path_violation), so that a
            # rule moves.py gains later cannot slip through the shortcut.
            if path_length(better) < path_length(final) - 1e-9 and path_violation(grid, better, rules) is None:
                final = better
    why = path_violation(grid, final, rules)
    if why is not None:
        # The walk knows the rules moves.py had when it was written (map, corner,
        # turn limit); a rule added there since must not let a path through.
        logger.error("bcaca: the ants' path breaks a move rule the walk does not model: %s", why)
        extra["violation"] = why
        return failed()
    turns, max_turn = path_turns(final, rules.start_heading)
    return PlanResult(
        planner="bcaca",
        success=True,
        path=tuple(final),
        length_cells=path_length(final),
        turns=turns,
        max_turn_deg=max_turn,
        ants_lost_per_round=tuple(lost_per_round),
        best_length_per_round=tuple(best_per_round),
        time_s=time.perf_counter() - t0,
        ants_per_round=params.ants,
        colony_best_length_cells=best_length,
        extra=extra,
    )
