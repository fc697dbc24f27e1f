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
that comes back to a state of its own path drops the loop; one that comes
back over its start (a start without heading) starts again from there. It
never goes straight back to the cell it came from (a path that does is never
the shortest; at the end of a corridor, that makes a dead end). Without a
turn limit, an ant also marks the cell it stands on as expendable when its
Moore neighbourhood shows that the colony can do without it (expendable.py).

An ant is lost when it is stuck with nowhere to turn back to, or when its
moves (turning back counts) run past a budget that follows what the colony
has learned (budget_moves): the paper's 1000 (more on a large map), or 3
moves per cell of the best length found, plus 4 for every state the ant is
the first to set an estimate of and every cell it raises one by. A fixed
``max_moves`` keeps the paper's kind of budget.

The ants of a round fly one after the other, as in the paper's loop (steps
5-6), each learning from the ones before; the walk is compiled with numba
(``cache=True``, so the compilation is paid once per installation).
"""

from __future__ import annotations

import logging
import math
import mmap
import time
from dataclasses import dataclass

import numba
import numpy as np

from bcaca_mav.errors import ConfigError, NoPathError
from bcaca_mav.grid import Cell, GridMap
from bcaca_mav.planning.expendable import expendable_cell
from bcaca_mav.planning.legroom import LegRoom, advance, arrives, octile, to_go_bound
from bcaca_mav.planning.moves import (
    DIR_COL,
    DIR_ROW,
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
from bcaca_mav.planning.params import ColonyParams, move_budget_of
from bcaca_mav.planning.result import PlanResult
from bcaca_mav.planning.sector import sector_offsets
from bcaca_mav.planning.shortcuts import improve_path

logger = logging.getLogger(__name__)
SQRT2 = math.sqrt(2.0)
#: max-min pheromone bounds, as a ratio tau_max / tau_min.
PHEROMONE_RANGE = 20.0
#: The shortcuts (O(n^2) in the path's length n) go over the shortest few
#: distinct round bests, not all of them: on 1024 x 1024 maps they were
#: two thirds of a run, and a longer round best seldom shortens below a shorter one.
SHORTCUT_CANDIDATES = 3


def octile_to(grid_shape: tuple[int, int], goal: Cell, cells: np.ndarray | None = None) -> np.ndarray:
    """float: the octile distance to the goal from every cell (flat order), or
    from the given flat cells, obstacles ignored. A closed formula of the
    goal's position (what an ant knows of the goal), not a search."""
    rows, cols = grid_shape
    r, c = np.divmod(np.arange(rows * cols) if cells is None else np.asarray(cells), cols)
    dr, dc = np.abs(r - goal[0]), np.abs(c - goal[1])
    return np.maximum(dr, dc) + (SQRT2 - 1.0) * np.minimum(dr, dc)


@dataclass(frozen=True)
class Board:
    """What does not change while the ants fly. Cells are flat indices
    i = row * cols + col, states i * 9 + heading.

    moves: bool (cells, 8), move k from cell i keeps the map, corner and
    clearance rules; turn_ok: bool (9, 8), [heading, move] within the turn limit;
    offset: int (8,), the flat index change of move k; free: bool (cells,);
    sector_row, sector_col, sector_dist (8, n) and sector_size (8,): the
    prediction sector of a candidate entered by move k (sector.py), which the
    ants sense where they fly (eqs. 7-8), not over the whole map;
    exponents: (a2, a3, d0) of the obstacle term; no_return: moves into the
    start cell are not taken (a start without heading); legs: the room rules;
    prune: ants mark expendable cells (expendable.py; no turn limit only).
    """

    rows: int
    cols: int
    moves: np.ndarray
    turn_ok: np.ndarray
    offset: np.ndarray
    free: np.ndarray
    sector_row: np.ndarray
    sector_col: np.ndarray
    sector_dist: np.ndarray
    sector_size: np.ndarray
    exponents: tuple[float, float, float]
    start_state: int
    goal_cell: int
    no_return: bool
    legs: LegRoom
    prune: bool


def board(grid: GridMap, start: Cell, goal: Cell, rules: MoveRules, params: ColonyParams) -> Board:
    rows, cols = grid.shape
    sectors = [sector_offsets(k, params.rr, params.half_angle_deg) for k in range(8)]
    width = max(1, max(len(s) for s in sectors))
    sector_row = np.zeros((8, width), dtype=np.int64)
    sector_col = np.zeros((8, width), dtype=np.int64)
    sector_dist = np.zeros((8, width))
    for k, cells in enumerate(sectors):
        for j, (orow, ocol, dist) in enumerate(cells):
            sector_row[k, j], sector_col[k, j], sector_dist[k, j] = orow, ocol, dist
    _, a2, a3 = params.alphas
    h0 = NO_HEADING if rules.start_heading is None else rules.start_heading
    return Board(
        rows=rows,
        cols=cols,
        moves=move_mask(grid, rules).reshape(rows * cols, 8),
        turn_ok=allowed_turns(rules),
        offset=(DIR_ROW * cols + DIR_COL).astype(np.int64),
        free=np.ascontiguousarray(grid.free.reshape(-1)),
        sector_row=sector_row,
        sector_col=sector_col,
        sector_dist=sector_dist,
        sector_size=np.array([len(s) for s in sectors], dtype=np.int64),
        exponents=(float(a2), float(a3), float(params.d0_cells)),
        start_state=(start[0] * cols + start[1]) * 9 + h0,
        goal_cell=goal[0] * cols + goal[1],
        # A start without heading allows any first move, so no shortest path
        # comes back to it; the paper counts an ant that does as lost. With a
        # start heading the vehicle may have to loop back over its start.
        no_return=rules.start_heading is None,
        legs=LegRoom.of(rules),
        prune=params.expendable_cells and params.dead_ends and rules.max_turn_deg >= 180 and not rules.needs_room
        and rules.goal_headings is None,
    )


def untouched_zeros(n: int) -> np.ndarray:
    """float (n,) of zeros whose memory is committed 4 kB at a time, where it is
    first written. numpy asks the kernel for huge pages for large arrays, so a
    first write commits 2 MB; ants writing along their paths over a large map
    would then commit nearly all of it."""
    buffer = mmap.mmap(-1, max(1, n * 8))
    return np.frombuffer(buffer, dtype=np.float64, count=n)


@dataclass
class Memory:
    """What the colony has learned, shared by every ant of every round. All
    arrays start as zeros (or ones) and only the entries the ants reach are
    written, so their cost follows the ants' paths rather than the map's area.

    cell_learned: float (cells,), a lower bound on the remaining length from
    the cell whatever the heading (no turn limit, no room rules) as raised by
    the ants, 0 where nothing was learned (the octile distance holds then);
    state_to_go: float (cells * 9,), the same per (cell, heading) under the turn
    limit (not the room rules), inf for a dead end at any slack; dead: float
    (cells * 9,), slack + legs.offset at or below which the state is a dead end
    (0: none); mark_slack, mark_value: float (cells * 9,), the same for a
    finite bound: at or below that slack the remaining length is at least
    mark_value (learned where the room rules forbid the best move); tau: float
    (cells,), the pheromone; sensed: float (cells * 8,), the obstacle term
    f2^a2 f3^a3 of move k from the cell once an ant sensed it (0: not yet; it
    is always > 0); start_dead: bool (1,), an ant on the start found no live
    move (with the start's own rules: a proof that there is no path);
    learned_states: float (2,), how many states' estimates the ants have set,
    and the sum of the raises since, in cells (what the move budget grows with);
    gone: bool (cells,), the cells an ant found expendable (expendable.py).
    """

    cell_learned: np.ndarray
    state_to_go: np.ndarray
    dead: np.ndarray
    mark_slack: np.ndarray
    mark_value: np.ndarray
    tau: np.ndarray
    sensed: np.ndarray
    start_dead: np.ndarray
    learned_states: np.ndarray
    gone: np.ndarray

    @classmethod
    def fresh(cls, grid: GridMap, goal: Cell) -> Memory:
        n = grid.rows * grid.cols
        return cls(
            cell_learned=untouched_zeros(n),
            state_to_go=untouched_zeros(n * 9),
            dead=untouched_zeros(n * 9),
            mark_slack=untouched_zeros(n * 9),
            mark_value=untouched_zeros(n * 9),
            tau=np.ones(n),
            sensed=untouched_zeros(n * 8),
            start_dead=np.zeros(1, dtype=np.bool_),
            learned_states=np.zeros(2),
            gone=np.zeros(n, dtype=np.bool_),
        )

    def cell_to_go(self, shape: tuple[int, int], goal: Cell) -> np.ndarray:
        """float (cells,): the colony's lower bound on the remaining length per cell."""
        return np.maximum(octile_to(shape, goal), self.cell_learned)


@numba.njit(cache=True)
def _sense(
    cell, k, sensed, free, rows, cols, offset, sector_row, sector_col, sector_dist, sector_size, a2, a3, d0
):  # pragma: no cover - compiled
    """f2^a2 f3^a3 (eqs. 7-8, a weighted geometric mean) of the candidate that
    move k enters from cell: what the ant senses in its prediction sector."""
    v = sensed[cell * 8 + k]
    if v > 0.0:
        return v
    nc = cell + offset[k]
    r0, c0 = nc // cols, nc % cols
    count = 0
    nearest = np.inf
    for j in range(sector_size[k]):
        r, c = r0 + sector_row[k, j], c0 + sector_col[k, j]
        if r < 0 or r >= rows or c < 0 or c >= cols or not free[r * cols + c]:
            count += 1
            if sector_dist[k, j] < nearest:
                nearest = sector_dist[k, j]
    if count == 0:
        v = 1.0
    else:
        # A weighted geometric mean rather than the paper's sum (eq. 9): with the
        # sum, f2 and f3 are ~1 in open space and floor every candidate at
        # a2 + a3, which drowns the goal term. f1 ** a1 enters in the walk.
        v = (1.0 / count) ** a2 * min(nearest / d0, 1.0) ** a3
    sensed[cell * 8 + k] = v
    return v


@numba.njit(cache=True)
def _fly(
    b_moves,
    turn_ok,
    offset,
    step,
    b_free,
    rows,
    cols,
    sector_row,
    sector_col,
    sector_dist,
    sector_size,
    a2,
    a3,
    d0,
    room,
    start_room,
    goal_room,
    cap,
    goal_ok,
    dead_offset,
    approach,
    plain_goal,
    cell_learned,
    state_to_go,
    dead,
    mark_slack,
    mark_value,
    tau,
    sensed,
    start_dead,
    gone,
    prune,
    rng,
    ants,
    start_state,
    goal_cell,
    no_return,
    budget,
    learned,
    best_known,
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
    slacks,
    trail,
    out,
    regs,
):  # pragma: no cover - compiled
    """Fly the ``ants`` ants of one round one after the other, drawing from
    the numpy Generator rng (numba advances its state).

    Row 0 of paths, slacks and trail is the flying ant's: paths[0] the states
    of its path (loops and dead branches dropped), slacks[0] the leg slack at
    each (legroom.py), trail[0] every cell it flew over. Row 1 of paths keeps
    the round's shortest arrived path (out[0] states long, best_known[1] its
    length), row 1 of trail the first lost ant's trail (out[1] cells); out[2]
    counts the ants lost. An ant is lost after budget_moves(budget, learned,
    best) moves (turning back counts), or stuck with nowhere to turn back to.

    When a row is full, the flying ant's registers go to regs (ant, state,
    depth, moves, learned[0] + learned[1] when it took off) and it returns with out[3] = 1; the caller widens the rows
    and calls again, and the ant flies on. stamp/where: scratch (states,),
    which ant last put a state on its path and where; tag0 keeps tags unique
    across rounds. learned: the states whose estimate the colony has set, and
    the sum of what it has raised them by since (in cells)."""
    inf = np.inf
    goal_row, goal_col = goal_cell // cols, goal_cell % cols
    start_cell = start_state // 9
    value = np.empty(8)
    weight = np.empty(8)
    after = np.empty(8)
    # The move that goes straight back, per heading (none before the first move).
    reverse = np.array([4, 5, 6, 7, 0, 1, 2, 3, -1])
    width = paths.shape[1]
    first = int(regs[0]) if out[3] == 1 else 0
    for a in range(first, ants):
        tag = tag0 + a + 1
        arrived = False
        if out[3] == 1:
            state, depth, t, known_before = int(regs[1]), int(regs[2]), int(regs[3]), regs[4]
            out[3] = 0
        else:
            known_before = learned[0] + learned[1]
            state = start_state
            depth = 0
            paths[0, 0] = state
            slacks[0, 0] = -start_room
            stamp[state] = tag
            where[state] = 0
            trail[0, 0] = state // 9
            t = 0
        while t < budget_moves(budget, learned[0] + learned[1] - known_before, min(best_known[0], best_known[1])):
            if t + 2 >= width:
                regs[0], regs[1], regs[2], regs[3], regs[4] = a, state, depth, t, known_before
                out[3] = 1
                return
            cell = state // 9
            h = state % 9
            if prune and not gone[cell] and expendable_cell(cell, cols, b_moves, offset, gone, start_cell, goal_cell):
                gone[cell] = True
            slack = slacks[0, depth]
            at_start = depth == 0
            r0, c0 = cell // cols, cell % cols
            best = inf  # over the moves the room rules allow now
            relaxed = inf  # over the moves the turn limit allows: the estimate of the state
            k_goal = -1
            for k in range(8):
                value[k] = inf
                if not (b_moves[cell, k] and turn_ok[h, k]):
                    continue
                if k == reverse[h] and state != start_state:
                    # Straight back to the cell it came from: a path with that
                    # in it is never the shortest (dropping the two moves keeps
                    # every rule), so an ant does not; where the corridor ends,
                    # it is a dead end, and the ant turns back along its track.
                    continue
                nc = cell + offset[k]
                if gone[nc]:
                    continue  # expendable (expendable.py): never entered again
                if no_return and nc == start_cell:
                    if not plain_goal:
                        continue
                    # Back over the start: the ant's path is cut back to the
                    # start (its loop dropped), where any first move is allowed.
                    # The way out of a pocket that only opens through the start.
                    known = state_to_go[start_state]
                    if cell_learned[nc] > known:
                        known = cell_learned[nc]
                    u = step[k] + max(known, octile(start_cell // cols - goal_row, start_cell % cols - goal_col))
                    if u < relaxed:
                        relaxed = u
                    if u < inf and dead[start_state] <= 0.0:
                        value[k] = u
                        after[k] = slacks[0, 0]
                        if u < best:
                            best = u
                    continue
                ok, ns = advance(h, slack, at_start, k, room, start_room, cap, step)
                if nc == goal_cell and goal_ok[k]:
                    if ok and arrives(k, ns, goal_room, goal_ok):
                        k_goal = k
                        break
                    if step[k] < relaxed:
                        relaxed = step[k]
                # The remaining length from the candidate, as the colony knows it:
                # what it learned, and the goal's position under the room rules
                # (at any slack for the state's estimate, at this one for the choice).
                known = state_to_go[nc * 9 + k]
                if cell_learned[nc] > known:
                    known = cell_learned[nc]
                r, c = r0 + DIR_ROW[k], c0 + DIR_COL[k]
                if plain_goal:
                    free_bound = octile(r - goal_row, c - goal_col)
                else:
                    free_bound = to_go_bound(r, c, k, cap, goal_row, goal_col, goal_room, goal_ok, approach, step)
                u = step[k] + max(known, free_bound)
                if u < relaxed:
                    relaxed = u
                s2 = nc * 9 + k
                if not ok or ns + dead_offset <= dead[s2] + 1e-12:
                    continue
                if ns + dead_offset <= mark_slack[s2] + 1e-12 and mark_value[s2] > known:
                    known = mark_value[s2]
                v = step[k] + max(known, free_bound)
                if ns < cap:
                    v = step[k] + max(known, to_go_bound(r, c, k, ns, goal_row, goal_col, goal_room, goal_ok, approach, step))
                if v < inf:
                    value[k] = v
                    after[k] = ns
                    if v < best:
                        best = v
            if k_goal >= 0:
                # The goal is a neighbour: f1 = 1/dist is infinite there.
                t += 1
                depth += 1
                paths[0, depth] = goal_cell * 9 + k_goal
                ok, ns = advance(h, slack, at_start, k_goal, room, start_room, cap, step)
                slacks[0, depth] = ns
                trail[0, t] = goal_cell
                arrived = True
                break
            if learn:
                # The cell's bound without the turn limit: any heading may
                # take any free move, so it holds for every state of the cell.
                cell_bound = inf
                for k in range(8):
                    if b_moves[cell, k]:
                        nc = cell + offset[k]
                        if gone[nc] or (no_return and nc == start_cell):
                            continue
                        if nc == goal_cell:
                            v = 0.0
                        else:
                            v = octile(r0 + DIR_ROW[k] - goal_row, c0 + DIR_COL[k] - goal_col)
                            if cell_learned[nc] > v:
                                v = cell_learned[nc]
                        if step[k] + v < cell_bound:
                            cell_bound = step[k] + v
                if cell_bound > cell_learned[cell]:
                    cell_learned[cell] = cell_bound
                if relaxed > state_to_go[state] and (relaxed < inf or dead_ends):
                    if state_to_go[state] == 0.0:
                        learned[0] += 1.0
                    elif relaxed < inf:
                        learned[1] += relaxed - state_to_go[state]
                    state_to_go[state] = relaxed
                if state_to_go[state] + 1e-12 < best < inf:
                    # The room rules forbid the best relaxed move here: what the
                    # allowed ones offer holds at this slack and every lower one.
                    # One mark per state; a newer one replaces an older it does
                    # not dominate, and the same slack only ever rises (LRTA*).
                    mark = slack + dead_offset
                    old_mark, old_value = mark_slack[state], mark_value[state]
                    if not (mark <= old_mark + 1e-12 and best <= old_value):
                        if mark >= old_mark - 1e-12 or best > old_value:
                            mark_slack[state] = mark
                            mark_value[state] = best
            elif relaxed == inf and dead_ends:
                if state_to_go[state] == 0.0:
                    learned[0] += 1.0
                state_to_go[state] = inf
            if best == inf:
                if dead_ends:
                    # Dead at this slack, so at every lower one; at the cap, at any.
                    mark = slack + dead_offset
                    if mark > dead[state]:
                        dead[state] = mark
                    if slack >= cap - 1e-12 and (at_start or state != start_state):
                        state_to_go[state] = inf
                    if at_start:
                        # Only the start itself proves no path: a vehicle back
                        # over its start later is on a leg, and may not turn there.
                        start_dead[0] = True
                if backtrack and depth > 0:
                    # Turn back along the own track; the dead branch leaves the path.
                    depth -= 1
                    state = paths[0, depth]
                    t += 1
                    trail[0, t] = state // 9
                    continue
                break
            total = 0.0
            for k in range(8):
                if value[k] < inf:
                    f23 = sensed[cell * 8 + k]
                    if f23 == 0.0:
                        f23 = _sense(
                            cell,
                            k,
                            sensed,
                            b_free,
                            rows,
                            cols,
                            offset,
                            sector_row,
                            sector_col,
                            sector_dist,
                            sector_size,
                            a2,
                            a3,
                            d0,
                        )
                    weight[k] = tau[cell + offset[k]] * math.exp((best - value[k]) * sharpness) * f23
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
            ns = after[pick]
            t += 1
            trail[0, t] = nxt // 9
            if no_return and nxt // 9 == start_cell:
                depth = 0
                state = start_state
                continue
            w = where[nxt]
            # A loop is cut only back to a visit with at least this slack, so
            # that every move after it keeps the room rules (legroom.py).
            if loop_erasure and stamp[nxt] == tag and w <= depth and paths[0, w] == nxt and slacks[0, w] >= ns - 1e-12:
                depth = w
            else:
                depth += 1
                paths[0, depth] = nxt
                slacks[0, depth] = ns
                stamp[nxt] = tag
                where[nxt] = depth
            state = nxt
        if arrived:
            total = 0.0
            for i in range(1, depth + 1):
                total += step[paths[0, i] % 9]
            if total < best_known[1]:
                best_known[1] = total
                out[0] = depth + 1
                paths[1, : depth + 1] = paths[0, : depth + 1]
        else:
            if out[2] == 0:
                out[1] = t + 1
                trail[1, : t + 1] = trail[0, : t + 1]
            out[2] += 1


@numba.njit(cache=True)
def budget_moves(budget, learned_by_ant, best_length):  # pragma: no cover - compiled
    """An ant's move budget: budget = (fixed, base, per best cell, per learned, cap).
    A fixed budget (> 0) is kept. Else it follows what the colony has learned:
    base moves (the paper's 1000, or more on a large map), or per_best moves
    per cell of the best length found once an ant has arrived, and per_learned
    more for each state the ant is the first to set an estimate of and each
    cell it raises an estimate by. LRTA*'s ant makes progress to the goal or
    raises an estimate on every move, so one that keeps learning is never
    stopped; one wandering over ground the colony knows is, after the base or
    the best path's budget. Where the goal cannot be reached the estimates rise
    without end, so the budget stops at the cap, longer than any route."""
    if budget[0] > 0:
        return int(budget[0])
    grown = budget[1]
    if best_length < np.inf and budget[2] * best_length > grown:
        grown = budget[2] * best_length
    return int(min(grown + budget[3] * learned_by_ant, budget[4]))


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
    best_length: float = math.inf,
) -> Round:
    """The ants of one round; best_length: the best length of the rounds before."""
    m = params.ants
    budget = move_budget_of(params, (b.rows, b.cols), int(b.free.sum()))
    width = int(budget[0] or budget[1]) + 2
    paths = np.empty((2, width), dtype=np.int64)
    trail = np.empty((2, width), dtype=np.int64)
    slacks = np.empty((1, width))
    out = np.zeros(4, dtype=np.int64)
    regs = np.zeros(5)
    best_known = np.array([best_length, math.inf])
    stamp, where = scratch
    legs = b.legs
    a2, a3, d0 = b.exponents
    while True:
        _fly(
            b.moves,
            b.turn_ok,
            b.offset,
            STEP_LENGTH,
            b.free,
            b.rows,
            b.cols,
            b.sector_row,
            b.sector_col,
            b.sector_dist,
            b.sector_size,
            a2,
            a3,
            d0,
            legs.room,
            legs.start_room,
            legs.goal_room,
            legs.cap,
            legs.goal_ok,
            legs.offset,
            legs.approach,
            legs.plain_goal,
            memory.cell_learned,
            memory.state_to_go,
            memory.dead,
            memory.mark_slack,
            memory.mark_value,
            memory.tau,
            memory.sensed,
            memory.start_dead,
            memory.gone,
            b.prune,
            rng,
            m,
            b.start_state,
            b.goal_cell,
            b.no_return,
            budget,
            memory.learned_states,
            best_known,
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
            slacks,
            trail,
            out,
            regs,
        )
        if out[3] == 0:
            break
        # An ant's row is full: wider rows, and it flies on.
        paths, trail, slacks = (_wider_rows(x) for x in (paths, trail, slacks))
    lost = int(out[2])
    trapped = trail[1, : out[1]].copy() if lost else None
    if not math.isfinite(best_known[1]):
        return Round(best=None, best_length=math.inf, lost=lost, trapped=trapped)
    return Round(best=paths[1, : out[0]] // 9, best_length=float(best_known[1]), lost=lost, trapped=trapped)


def _wider_rows(rows: np.ndarray) -> np.ndarray:
    wider = np.empty((rows.shape[0], 2 * rows.shape[1]), dtype=rows.dtype)
    wider[:, : rows.shape[1]] = rows
    return wider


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


def start_is_dead(b: Board, memory: Memory) -> bool:
    """Whether the ants have proven the start a dead end (at its own slack)."""
    return bool(memory.start_dead[0]) or not math.isfinite(memory.state_to_go[b.start_state])


def _shorter_or_straighter(path: list[Cell], than: list[Cell], rules: MoveRules) -> bool:
    """Shorter, or as long with fewer turns."""
    a, b = path_length(path), path_length(than)
    if a < b - 1e-9:
        return True
    return a < b + 1e-9 and path_turns(path, rules.start_heading)[0] < path_turns(than, rules.start_heading)[0]


def _check(params: ColonyParams) -> None:
    if params.ants < 1 or params.rounds < 1 or (params.max_moves is not None and params.max_moves < 1):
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
    n_states = grid.rows * grid.cols * 9
    scratch = (np.zeros(n_states, dtype=np.int64), np.zeros(n_states, dtype=np.int64))
    cols = grid.cols
    best_path: np.ndarray | None = None
    best_length = math.inf
    round_bests: list[np.ndarray] = []
    lengths: dict[bytes, float] = {}
    lost_per_round: list[int] = []
    best_per_round: list[float] = []
    trapped = None
    for i in range(params.rounds):
        outcome = fly_round(b, memory, params, rng, i, scratch, best_length)
        round_best = None
        if outcome.best is not None:
            round_best = (outcome.best, outcome.best_length)
            round_bests.append(outcome.best)
            lengths[outcome.best.tobytes()] = outcome.best_length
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
        if start_is_dead(b, memory):
            break
    raised = np.flatnonzero(memory.cell_learned)
    learned = int(np.count_nonzero(memory.cell_learned[raised] > octile_to(grid.shape, goal, raised) + 1e-9))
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
        if start_is_dead(b, memory):
            room = " and the legs the turns, the start and the goal need" if rules.needs_room else ""
            raise NoPathError(
                f"no path from {start} to {goal} with turns of at most {rules.max_turn_deg} degrees"
                f"{'' if rules.corner_cutting else ' and no corner cutting'}{room}: every move from the "
                f"start leads into a dead end the ants marked"
            )
        return failed()
    ants_best = [(int(c) // cols, int(c) % cols) for c in best_path]
    final = ants_best
    if params.local_search:
        # Only the ants' own paths: the best of each round, shortened (the
        # shortcuts keep the room rules themselves, shortcuts.py).
        rule_mask = b.moves.reshape(grid.rows, grid.cols, 8)
        distinct = {c.tobytes(): c for c in round_bests}
        for candidate in sorted(distinct.values(), key=lambda c: lengths[c.tobytes()])[:SHORTCUT_CANDIDATES]:
            cells = [(int(c) // cols, int(c) % cols) for c in candidate]
            better = improve_path(grid, cells, rules, rule_mask, b.turn_ok)
            if _shorter_or_straighter(better, final, rules):
                final = better
    # The rules are checked again as a whole, so that a rule moves.py gains
    # later cannot slip through the walk or the shortcuts.
    why = path_violation(grid, final, rules)
    if why is not None and final is not ants_best:
        logger.error("bcaca: the shortened path breaks a move rule (%s); the ants' own best path instead", why)
        final = ants_best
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
