"""The exact reference: shortest path under the move rules.

A* over (cell, heading, leg class) states, where a state's heading is that
of the move that entered it, so the turn limit is a property of edges, and
its leg class says which turns the current straight leg already has room for
(see ``state_tables``). Among paths of the shortest length it returns one
with the fewest turns. The heuristic is the exact length without turn limit
or legs, from one backward pass over the cells: admissible and consistent
under any of the rules, since every path they allow is a plain path. Under
room rules that bound can fall a few percent short, and A* then opens a wide
band of states; past a budget the search starts again with a bound that keeps
each turn's room (exact_kernel.leg_heuristic), computed in a band around the
paths short enough to matter. The search itself is compiled
(planning/exact_kernel.py); this module turns the rules into its tables.

`cost_to_go` computes the same costs backwards from the goal for every state
(a bucketed Dijkstra); colony planners use it to know, before any ant walks,
which states cannot reach the goal.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field

import numpy as np

from bcaca_mav.errors import NoPathError
from bcaca_mav.grid import Cell, GridMap
from bcaca_mav.planning.exact_kernel import (
    astar,
    backward_costs,
    cell_costs,
    cell_costs_from,
    cell_costs_until,
    incoming_moves,
    leg_heuristic,
    leg_runs,
)
from bcaca_mav.planning.moves import (
    DIRECTIONS,
    NO_HEADING,
    STEP_LENGTH,
    MoveRules,
    allowed_turns,
    check_endpoints,
    move_mask,
    path_turns,
    turn_steps,
)
from bcaca_mav.planning.result import PlanResult

SQRT2 = math.sqrt(2.0)
_START = 5  # "previous turn" of the first leg: the start's room applies


def octile(a: Cell, b: Cell) -> float:
    dr, dc = abs(a[0] - b[0]), abs(a[1] - b[1])
    return max(dr, dc) + (SQRT2 - 1.0) * min(dr, dc)


def _pack(mask: np.ndarray) -> np.ndarray:
    """uint8 per cell (row * cols + col): bit k set when move k is allowed."""
    # The 8 moves of a cell are 8 consecutive bools: one packed byte each.
    return np.packbits(np.ascontiguousarray(mask, dtype=bool).reshape(-1), bitorder="little")


@functools.lru_cache(maxsize=8)
def _packed_moves(grid: GridMap, corner_cutting: bool, clearance_cells: float) -> np.ndarray:
    """The map's moves, built once per map and rule set: repeated queries on
    one map (a benchmark, a mission planned again) skip it."""
    return _pack(move_mask(grid, MoveRules(corner_cutting=corner_cutting, clearance_cells=clearance_cells)))


@functools.lru_cache(maxsize=8)
def _incoming(grid: GridMap, corner_cutting: bool, clearance_cells: float) -> np.ndarray:
    """The moves into each cell (exact_kernel.incoming_moves), once per map and rule set."""
    return incoming_moves(_packed_moves(grid, corner_cutting, clearance_cells), grid.rows, grid.cols)


@dataclass(frozen=True, eq=False)
class StateTables:
    """What a move does to the search state beside the cell (see exact_kernel).

    n_head: 9, the headings and NO_HEADING before the first move. n_class: leg
    classes per heading. trans[head * n_class + cls, k]: the class after move k,
    -1 when the rules forbid it. next_head[k]: the head after move k.
    goal_ok[head * n_class + cls]: the goal may be reached in that state.
    better[head * n_class + cls]: the classes of the same head that allow
    every move and arrival it does, and more (-1 pads)."""

    n_head: int
    n_class: int
    trans: np.ndarray
    next_head: np.ndarray
    goal_ok: np.ndarray
    better: np.ndarray
    start_head: int
    start_class: int
    # Room rules only (else empty): per (head, cls) the straight moves before the
    # easiest turn is allowed (-1: none ever, -2: the start's own class) and before
    # the goal may be reached (-1: never); per (head, move) the forced moves after
    # that turn in the relaxation of exact_kernel.leg_heuristic (0: not allowed) and
    # from which of them the goal may be reached; the headings the goal takes.
    to_turn: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))
    to_arrive: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))
    forced: np.ndarray = field(default_factory=lambda: np.empty((0, 0), dtype=np.int64))
    arrive: np.ndarray = field(default_factory=lambda: np.empty((0, 0), dtype=np.int64))
    goal_heads: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.bool_))


def _first_step_at(need: float, step: float) -> int:
    """The fewest straight steps of ``step`` cells whose length holds ``need``
    (-1: never), with the tolerance the leg check uses."""
    if not math.isfinite(need):
        return -1
    n = max(0, int(math.floor((need - 1e-9) / step)) - 1)
    while n * step < need - 1e-9:
        n += 1
    return n


@functools.lru_cache(maxsize=64)
def state_tables(rules: MoveRules) -> StateTables:
    """The state tables of the rules.

    Under room rules a state is (cell, heading, previous turn p, straight steps
    n on the current leg). What decides its future is only, for each turn the
    limit allows and for the goal, how many more straight steps the leg needs
    before that turn (or arrival) is allowed: the previous turn's room and this
    one's, or the start's. States with the same such counts are merged into one
    leg class; past the longest need every count is 0 and the steps stop
    counting. Class 0 is the start (no step yet), where a vehicle without a
    takeoff run may turn on the spot."""
    table = allowed_turns(rules)
    if not rules.needs_room and rules.goal_headings is None:
        # Even without a turn limit the heading is kept: among paths of one
        # length the search prefers the one with the fewest turns.
        return StateTables(
            9,
            1,
            np.where(table, 0, -1).astype(np.int64),
            np.arange(8, dtype=np.int64),
            np.ones(9, dtype=np.bool_),
            np.full((9, 1), -1, dtype=np.int64),
            NO_HEADING if rules.start_heading is None else rules.start_heading,
            0,
        )
    limit = rules.max_turn_steps
    prev_need = {p: rules.room(p) for p in range(1, limit + 1)}
    prev_need[_START] = rules.start_room_cells
    event_room = [rules.room(s) for s in range(1, limit + 1)] + [rules.goal_room_cells]  # turns 1..limit, the goal
    class_of: list[dict[tuple[int, int], int]] = []  # per heading: (p, n) -> class
    vectors: list[list[tuple[int, ...]]] = []  # per heading: class -> steps still needed per event
    last_n: list[int] = []
    for h in range(8):
        step = float(STEP_LENGTH[h])
        firsts = {p: [_first_step_at(need + room, step) for room in event_room] for p, need in prev_need.items()}
        top = max([1] + [n for f in firsts.values() for n in f])
        ids: dict[tuple[int, ...], int] = {}
        here: dict[tuple[int, int], int] = {}
        for p, f in firsts.items():
            for n in range(1, top + 1):
                vec = tuple(-1 if t < 0 else max(0, t - n) for t in f)
                here[(p, n)] = ids.setdefault(vec, len(ids) + 1)
        class_of.append(here)
        vectors.append([()] + list(ids))
        last_n.append(top)
    n_class = 1 + max(len(v) - 1 for v in vectors)
    trans = np.full((9 * n_class, 8), -1, dtype=np.int64)
    goal_ok = np.zeros(9 * n_class, dtype=np.bool_)
    for k in range(8):
        trans[NO_HEADING * n_class, k] = class_of[k][(_START, 1)]
    for h in range(8):
        for k in range(8):
            if not table[h, k]:
                continue
            if k == h:
                trans[h * n_class, k] = class_of[h][(_START, 1)]
            elif rules.start_room_cells <= 0:
                trans[h * n_class, k] = class_of[k][(_START, 1)]
        seen = set()
        for (p, n), cls in class_of[h].items():
            if cls in seen:
                continue
            seen.add(cls)
            vec = vectors[h][cls]
            row = h * n_class + cls
            goal_ok[row] = vec[-1] == 0 and (rules.goal_headings is None or h in rules.goal_headings)
            for k in range(8):
                if not table[h, k]:
                    continue
                if k == h:
                    trans[row, k] = class_of[h][(p, min(n + 1, last_n[h]))]
                elif vec[turn_steps(h, k) - 1] == 0:
                    trans[row, k] = class_of[k][(turn_steps(h, k), 1)]
    better = _dominating_classes(vectors, n_class)
    to_turn = np.full(9 * n_class, -2, dtype=np.int64)
    to_arrive = np.full(9 * n_class, -1, dtype=np.int64)
    for h in range(8):
        for cls in range(1, len(vectors[h])):
            vec = vectors[h][cls]
            turns_left = [v for v in vec[:-1] if v >= 0]
            to_turn[h * n_class + cls] = min(turns_left) if turns_left else -1
            to_arrive[h * n_class + cls] = vec[-1]
    finite = [rules.room(s) for s in range(1, limit + 1) if math.isfinite(rules.room(s))]
    easiest = min(finite, default=0.0)
    forced = np.zeros((8, 8), dtype=np.int64)
    arrive = np.zeros((8, 8), dtype=np.int64)
    for h in range(8):
        for k in range(8):
            room = rules.room(turn_steps(h, k))
            if k == h or not table[h, k] or not math.isfinite(room):
                continue
            step = float(STEP_LENGTH[k])
            forced[h, k] = max(1, _first_step_at(room + easiest, step))
            at = _first_step_at(room + rules.goal_room_cells, step)
            arrive[h, k] = max(1, at) if at >= 0 else forced[h, k]
    goal_heads = np.array([rules.goal_headings is None or h in rules.goal_headings for h in range(8)], dtype=np.bool_)
    return StateTables(
        9,
        n_class,
        trans,
        np.arange(8, dtype=np.int64),
        goal_ok,
        better,
        NO_HEADING if rules.start_heading is None else rules.start_heading,
        0,
        to_turn,
        to_arrive,
        forced,
        arrive,
        goal_heads,
    )


def _dominating_classes(vectors: list[list[tuple[int, ...]]], n_class: int) -> np.ndarray:
    """int (9 * n_class, w): per (heading, class), the classes of the heading
    that need no more steps before any turn or the goal (-1: never allowed)."""

    def at_least_as_free(a: tuple[int, ...], b: tuple[int, ...]) -> bool:
        return all(y < 0 or 0 <= x <= y for x, y in zip(a, b))

    rows: dict[int, list[int]] = {}
    for h, classes in enumerate(vectors):
        for c in range(1, len(classes)):
            rows[h * n_class + c] = [
                h * n_class + d for d in range(1, len(classes)) if d != c and at_least_as_free(classes[d], classes[c])
            ]
    better = np.full((9 * n_class, max([1] + [len(r) for r in rows.values()])), -1, dtype=np.int64)
    for row, found in rows.items():
        better[row, : len(found)] = found
    return better


def shortest_path(
    grid: GridMap,
    start: Cell,
    goal: Cell,
    rules: MoveRules,
    mask: np.ndarray | None = None,
    plain_states: int | None = None,
) -> tuple[list[Cell], float]:
    """The shortest path and its length in cells. Raises NoPathError.
    ``mask`` (rows, cols, 8) may restrict the moves further (e.g. to a corridor).
    ``plain_states``: under room rules, the states A* with the plain heuristic
    may touch before the room bound takes over (None: PLAIN_STATES_PER_CELL of
    the map, at least PLAIN_MIN_STATES)."""
    check_endpoints(grid, start, goal)
    if tuple(start) == tuple(goal):
        return [tuple(start)], 0.0
    cols = grid.cols
    moves = _packed_moves(grid, rules.corner_cutting, rules.clearance_cells) if mask is None else _pack(mask)
    t = state_tables(rules)
    goal_id = goal[0] * cols + goal[1]
    start_state = ((start[0] * cols + start[1]) * t.n_head + t.start_head) * t.n_class + t.start_class
    search = functools.partial(
        astar, moves, grid.rows, cols, start_state, goal_id, t.n_head, t.n_class, t.trans, t.next_head, t.goal_ok, t.better
    )
    # The heuristic: the exact length without turn limit or legs, from one
    # backward pass over the cells. Far closer than the octile distance on a
    # cluttered map (a tenth to a hundredth of the states touched), and it
    # prunes every cell the goal cannot be reached from at all.
    plain = (np.empty(0), np.empty(0, dtype=np.uint8), np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64))
    floor = math.inf
    if not t.to_turn.size:
        # Without room rules the pass stops at the start: A* goes no farther
        # from the goal than the start is (exact_kernel.cell_costs_until).
        incoming = _incoming(grid, rules.corner_cutting, rules.clearance_cells) if mask is None else incoming_moves(
            moves, grid.rows, cols)
        to_go, floor = cell_costs_until(incoming, cols, goal_id, start[0] * cols + start[1])
        budget = -1
    else:
        to_go = cell_costs(moves, grid.rows, cols, goal_id)
        budget = max(PLAIN_MIN_STATES, int(PLAIN_STATES_PER_CELL * grid.rows * cols)) if plain_states is None else plain_states
    states, length, _, _ = search(to_go, plain, budget, floor)
    if length < 0:
        states, length = _search_with_legs(search, t, moves, grid.rows, cols, start, goal_id)
    if states.size == 0:
        raise _no_path(start, goal, rules)
    rows_, cols_ = np.divmod(states // (t.n_head * t.n_class), cols)
    return list(zip(rows_.tolist(), cols_.tolist())), float(length)


#: Under room rules A* first runs with the plain length as heuristic, which is
#: enough when the room seldom binds (a plane on coarse cells), and gives up past
#: this many states touched per map cell (or PLAIN_MIN_STATES), where the
#: heuristic that knows the room (_search_with_legs) costs less than going on.
PLAIN_STATES_PER_CELL = 1 / 16
PLAIN_MIN_STATES = 20_000
#: The bands tried for that heuristic, as slack over the plain length (a
#: fraction of it; inf: the whole map).
LEG_BAND_SLACK = (0.025, 0.06, 0.15, math.inf)


def _search_with_legs(search, t: StateTables, moves: np.ndarray, rows: int, cols: int, start: Cell, goal_id: int):
    """A* under room rules with exact_kernel.leg_heuristic, a lower bound that
    keeps each turn's room. It is computed backwards from the goal over the
    states that a path no longer than a bound can pass through (the plain
    length from the start to them, plus theirs, within the bound); states
    outside are no candidates. A path found within the bound is the shortest;
    else the bound was too tight and grows."""
    from_start = cell_costs_from(moves, rows, cols, start[0] * cols + start[1])
    runs = leg_runs(moves, rows, cols)
    plain_length = from_start[goal_id]
    states, length = np.empty(0, dtype=np.int64), math.inf
    for slack in LEG_BAND_SLACK:
        bound = plain_length * (1.0 + slack) + 2.0
        relaxed = leg_heuristic(moves, runs, rows, cols, goal_id, t.forced, t.arrive, t.goal_heads, from_start, bound)
        states, length, _, _ = search(np.empty(0), (relaxed, runs, t.to_turn, t.to_arrive), -1)
        if length <= bound:
            break
    return states, length


def load_compiled(rules: MoveRules) -> None:
    """Loads (or compiles, the first time after an installation) every kernel a
    search under the rules can use, on a tiny map: for a caller that times
    its searches, or wants the first one quick."""
    grid = GridMap(np.ones((4, 4), dtype=bool))
    for plain_states in (None, 0):  # 0: the room bound's kernels too
        try:
            shortest_path(grid, (0, 0), (3, 3), rules, plain_states=plain_states)
        except NoPathError:
            pass  # rules the tiny map cannot hold; the kernels are loaded all the same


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


def plan_exact(
    grid: GridMap, start: Cell, goal: Cell, rules: MoveRules, params: object = None, rng: np.random.Generator | None = None
) -> PlanResult:
    """Planner entry point (the shared signature; params and rng are unused)."""
    t0 = time.perf_counter()
    path, length = shortest_path(grid, start, goal, rules)
    turns, max_turn = path_turns(path, rules.start_heading)
    return PlanResult(
        planner="exact",
        success=True,
        path=tuple(path),
        length_cells=length,
        turns=turns,
        max_turn_deg=max_turn,
        time_s=time.perf_counter() - t0,
        colony_best_length_cells=length,
    )


def cost_to_go(grid: GridMap, goal: Cell, rules: MoveRules, mask: np.ndarray | None = None) -> np.ndarray:
    """float (rows, cols, 9): the exact remaining length from (cell, heading)
    to the goal under the rules, inf where the goal cannot be reached.
    Heading index NO_HEADING (8) is a state that may move any way.

    A compiled Dijkstra backwards from the goal over (cell, entering
    heading), with a bucket queue (exact_kernel.backward_costs).
    """
    if mask is None:
        mask = move_mask(grid, rules)
    rows, cols = grid.shape
    m = min(rules.max_turn_steps, 4)
    # The states that can precede (cell, h) are (cell - d_h, h') for every h'
    # that may turn into h: the turn window around h, which is symmetric.
    window = np.array([[(h + j) % 8 for j in range(-m, m + 1)] if m < 4 else list(range(8)) for h in range(8)], dtype=np.int64)
    dist = backward_costs(_pack(mask), rows, cols, goal[0] * cols + goal[1], window)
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
