"""The pure-Python exact search that planning/exact.py compiled, kept as the
reference its kernel is tested against: heap A* over (cell, heading) and over
(cell, heading, previous turn, steps on the leg), and the numpy bucketed
Dijkstra for the cost-to-go."""

from __future__ import annotations

import functools
import heapq
import math

import numpy as np

from bcaca_mav.errors import NoPathError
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
)

SQRT2 = math.sqrt(2.0)


def octile(a: Cell, b: Cell) -> float:
    dr, dc = abs(a[0] - b[0]), abs(a[1] - b[1])
    return max(dr, dc) + (SQRT2 - 1.0) * min(dr, dc)


@functools.lru_cache(maxsize=16)
def _moves_by_cell(grid: GridMap, corner_cutting: bool, clearance_cells: float = 0.0) -> list[list[tuple[int, int, float]]]:
    """Per cell id (row * cols + col): its possible moves as (k, next cell id,
    length). Built once per map and rule set: repeated queries on one map
    (a benchmark, a mission planned again) skip it."""
    rules = MoveRules(corner_cutting=corner_cutting, clearance_cells=clearance_cells)
    return _move_lists(move_mask(grid, rules), grid.cols)


def _move_lists(mask: np.ndarray, cols: int) -> list[list[tuple[int, int, float]]]:
    offsets = [dr * cols + dc for dr, dc in DIRECTIONS]
    steps = STEP_LENGTH.tolist()
    flat = mask.reshape(-1, 8).tolist()
    return [[(k, i + offsets[k], steps[k]) for k in range(8) if row[k]] for i, row in enumerate(flat)]


def shortest_path(
    grid: GridMap, start: Cell, goal: Cell, rules: MoveRules, mask: np.ndarray | None = None
) -> tuple[list[Cell], float]:
    """The shortest path and its length in cells. Raises NoPathError.
    ``mask`` (rows, cols, 8) may restrict the moves further (e.g. to a corridor)."""
    check_endpoints(grid, start, goal)
    cols = grid.cols
    moves = _moves_by_cell(grid, rules.corner_cutting, rules.clearance_cells) if mask is None else _move_lists(mask, cols)
    if rules.needs_room or rules.goal_headings is not None:
        # First with the octile distance, which is cheap and enough on open maps;
        # when that search grows past a budget, again guided by the remaining
        # length without the room rules: a lower bound on it with them (every
        # path they allow the plain rules allow too), consistent edge by edge and
        # far closer, at the price of one backward search over the map.
        found = _shortest_path_room(moves, cols, start, goal, rules, None, max_pops=20 * (grid.rows + grid.cols))
        if found is not None:
            return found
        plain = MoveRules(
            max_turn_deg=rules.max_turn_deg, corner_cutting=rules.corner_cutting, clearance_cells=rules.clearance_cells
        )
        ctg = cost_to_go(grid, goal, plain, move_mask(grid, plain) if mask is None else mask)
        found = _shortest_path_room(moves, cols, start, goal, rules, ctg.reshape(-1, 9).tolist())
        assert found is not None
        return found
    gr, gc = goal
    goal_id = gr * cols + gc
    turn_limited = rules.max_turn_steps < 4
    table = allowed_turns(rules).tolist()
    h0 = NO_HEADING if rules.start_heading is None or not turn_limited else rules.start_heading
    k_none = NO_HEADING

    # States are cell_id * 9 + heading; without a turn limit the heading is
    # always NO_HEADING and the search is over cells.
    start_state = (start[0] * cols + start[1]) * 9 + h0
    best = {start_state: 0.0}
    parent: dict[int, int] = {start_state: -1}
    heap = [(octile(start, goal), 0.0, start_state)]
    end_state = -1
    push, pop = heapq.heappush, heapq.heappop
    diag = SQRT2 - 2.0
    while heap:
        _, g, state = pop(heap)
        if g > best[state]:
            continue
        cell, h = divmod(state, 9)
        if cell == goal_id:
            end_state = state
            break
        allowed = table[h]
        for k, nxt_cell, step in moves[cell]:
            if not allowed[k]:
                continue
            nxt = nxt_cell * 9 + (k if turn_limited else k_none)
            ng = g + step
            if ng < best.get(nxt, math.inf) - 1e-12:
                best[nxt] = ng
                parent[nxt] = state
                r, c = divmod(nxt_cell, cols)
                dr, dc = abs(r - gr), abs(c - gc)
                push(heap, (ng + dr + dc + diag * (dr if dr < dc else dc), ng, nxt))
    if end_state < 0:
        raise _no_path(start, goal, rules)
    path: list[Cell] = []
    s = end_state
    while s >= 0:
        path.append(divmod(s // 9, cols))
        s = parent[s]
    path.reverse()
    return path, best[end_state]


def _no_path(start: Cell, goal: Cell, rules: MoveRules) -> NoPathError:
    extra = ""
    if rules.clearance_cells > 0:
        extra += f", {rules.clearance_cells:.2f} cells from obstacles"
    if rules.needs_room:
        extra += ", legs long enough for the vehicle's turns"
    return NoPathError(
        f"no path from {start} to {goal} with turns of at most {rules.max_turn_deg} degrees"
        f"{'' if rules.corner_cutting else ' and no corner cutting'}{extra}"
    )


_START = 5  # "previous turn" of the first leg: the start's room applies


def _shortest_path_room(
    moves: list[list[tuple[int, int, float]]],
    cols: int,
    start: Cell,
    goal: Cell,
    rules: MoveRules,
    to_go: list[list[float]] | None,
    max_pops: int | None = None,
) -> tuple[list[Cell], float] | None:
    """A* over (cell, heading, previous turn, steps on the current leg).

    A turn of s at the end of a leg is allowed when the leg (steps x step
    length) holds the previous turn's room and this one's; the goal is reached
    when the last leg holds the last turn's room and the goal's. Steps are
    counted up to a cap beyond which every condition holds, so states past the
    cap are equivalent and merged: the search is still exact. ``to_go`` (per
    cell, per heading) is the heuristic, the octile distance when None; None is
    returned when ``max_pops`` states were expanded without an answer."""
    room = [0.0] + [rules.room(t) for t in range(1, 5)]
    prev_need = room + [rules.start_room_cells]  # index: previous turn 0..4, or _START
    finite = [v for v in prev_need + [rules.goal_room_cells] if math.isfinite(v)]
    cap = int(math.ceil(2 * max(finite, default=0.0))) + 1
    m = cap + 1
    steps = STEP_LENGTH.tolist()
    turn_table = allowed_turns(rules).tolist()
    turn_size = [[min(abs(h - k) % 8, 8 - abs(h - k) % 8) for k in range(8)] for h in range(8)]
    goal_room = rules.goal_room_cells
    goal_headings = rules.goal_headings
    goal_id = goal[0] * cols + goal[1]
    h0 = NO_HEADING if rules.start_heading is None else rules.start_heading
    start_state = (((start[0] * cols + start[1]) * 9 + h0) * 6 + _START) * m
    if start == goal:
        return [start], 0.0
    best = {start_state: 0.0}
    parent: dict[int, int] = {start_state: -1}
    gr, gc = goal
    h_start = octile(start, goal) if to_go is None else to_go[start[0] * cols + start[1]][h0]
    if not math.isfinite(h_start):
        raise _no_path(start, goal, rules)
    heap = [(h_start, 0.0, start_state)]
    push, pop = heapq.heappush, heapq.heappop
    inf = math.inf
    diag = SQRT2 - 2.0
    end_state = -1
    pops = 0
    while heap:
        _, g, state = pop(heap)
        if g > best[state]:
            continue
        pops += 1
        if max_pops is not None and pops > max_pops:
            return None
        rest, n = divmod(state, m)
        rest, p = divmod(rest, 6)
        cell, h = divmod(rest, 9)
        leg = n * steps[h] if h < 8 else 0.0
        if cell == goal_id and h < 8 and leg >= prev_need[p] + goal_room - 1e-9 and (goal_headings is None or h in goal_headings):
            end_state = state
            break
        allowed = turn_table[h]
        for k, nxt_cell, step in moves[cell]:
            if not allowed[k]:
                continue
            if h == NO_HEADING:
                np_, nn = _START, 1
            elif k == h:
                np_, nn = p, (n + 1 if n < cap else cap)
            else:
                s = turn_size[h][k]
                if p == _START and n == 0:
                    # On the spot at the start: a vehicle with no takeoff run turns there freely.
                    if prev_need[_START] > 0:
                        continue
                    np_, nn = _START, 1
                else:
                    if leg < prev_need[p] + room[s] - 1e-9:
                        continue
                    np_, nn = s, 1
            if to_go is None:
                r, c = divmod(nxt_cell, cols)
                dr, dc = abs(r - gr), abs(c - gc)
                h_next = dr + dc + diag * (dr if dr < dc else dc)
            else:
                h_next = to_go[nxt_cell][k]
                if h_next == inf:
                    continue  # not even the plain rules reach the goal from there
            nxt = ((nxt_cell * 9 + k) * 6 + np_) * m + nn
            ng = g + step
            if ng < best.get(nxt, inf) - 1e-12:
                best[nxt] = ng
                parent[nxt] = state
                push(heap, (ng + h_next, ng, nxt))
    if end_state < 0:
        raise _no_path(start, goal, rules)
    path: list[Cell] = []
    s_ = end_state
    while s_ >= 0:
        path.append(divmod(s_ // (m * 6 * 9), cols))
        s_ = parent[s_]
    path.reverse()
    return path, best[end_state]


def cost_to_go(grid: GridMap, goal: Cell, rules: MoveRules, mask: np.ndarray | None = None) -> np.ndarray:
    """float (rows, cols, 9): the exact remaining length from (cell, heading)
    to the goal under the rules, inf where the goal cannot be reached.
    Heading index NO_HEADING (8) is a state that may move any way.

    Dijkstra backwards from the goal, settling whole buckets at once: every
    move costs at least 1, so no open state with a cost below (smallest open
    cost + 1) can still improve, and all of them are settled and expanded in
    one numpy step. The number of steps is the largest cost, not the number
    of states, and each step touches only the frontier.
    """
    if mask is None:
        mask = move_mask(grid, rules)
    rows, cols = grid.shape
    m = min(rules.max_turn_steps, 4)
    # State = cell * 8 + h, h the move that entered the cell. The states that
    # can precede (cell, h) are (cell - d_h, h') for every h' that may turn
    # into h: the turn window around h, which is symmetric.
    window = np.array([[(h + j) % 8 for j in range(-m, m + 1)] if m < 4 else list(range(8)) for h in range(8)])
    mask_flat = mask.reshape(rows * cols, 8)
    dist = np.full(rows * cols * 8, np.inf)
    settled = np.zeros(rows * cols * 8, dtype=bool)
    open_ids = (goal[0] * cols + goal[1]) * 8 + np.arange(8)
    dist[open_ids] = 0.0
    while open_ids.size:
        cost = dist[open_ids]
        now = cost < cost.min() + 1.0
        frontier, open_ids = open_ids[now], open_ids[~now]
        settled[frontier] = True
        cell, h = np.divmod(frontier, 8)
        r, c = np.divmod(cell, cols)
        pr, pc = r - DIR_ROW[h], c - DIR_COL[h]
        ok = (pr >= 0) & (pr < rows) & (pc >= 0) & (pc < cols)
        prev_cell = np.where(ok, pr * cols + pc, 0)
        ok &= mask_flat[prev_cell, h]
        frontier, h, prev_cell = frontier[ok], h[ok], prev_cell[ok]
        preds = (prev_cell[:, None] * 8 + window[h]).ravel()
        vals = np.repeat(dist[frontier] + STEP_LENGTH[h], window.shape[1])
        better = (vals < dist[preds]) & ~settled[preds]
        preds, vals = preds[better], vals[better]
        np.minimum.at(dist, preds, vals)
        open_ids = np.unique(np.concatenate([open_ids, preds]))
    entered = dist.reshape(rows, cols, 8)
    padded = np.full((rows + 2, cols + 2, 8), np.inf)
    padded[1:-1, 1:-1] = entered
    through = np.empty((rows, cols, 8))
    for k, (dr, dc) in enumerate(DIRECTIONS):
        through[:, :, k] = padded[1 + dr : 1 + dr + rows, 1 + dc : 1 + dc + cols, k] + STEP_LENGTH[k]
    through[~mask] = np.inf
    result = np.empty((rows, cols, 9))
    result[:, :, :8] = entered
    result[:, :, 8] = through.min(axis=2)
    result[goal[0], goal[1], 8] = 0.0
    return result
