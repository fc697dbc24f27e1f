"""Compiled searches behind planning/exact.py: A* over an integer state and
bucketed backward Dijkstras, in numba.

The A* kernel knows nothing of turns or legs. A state is
``(cell * n_head + head) * n_class + cls``; what a move does to (head, cls) is
a small table built in Python from the move rules (``StateTables``): -1 where
the move is not allowed, else the class after it. The same kernel thus
searches over cells (no turn limit), (cell, heading) (a turn limit), or
(cell, heading, leg class) (room for turns), exactly as the rules say.

States are stored by tiles of 8 x 8 cells, allocated when the search first
reaches a tile, not in arrays over the whole state space: a 4096 x 4096 map
with a turn limit and leg classes has billions of states, and A*, guided by
the exact length without turn limit or legs (``cell_costs``), reaches a band
around the path. Memory grows with the area searched (16 bytes a state of a
reached tile, plus the heap), not with the map; the states of neighbouring
cells share cache lines. Under room rules A* can instead take a bound per
state (``leg_heuristic`` read through ``_leg_bound``): 8 bytes per (cell,
heading) of the map and one byte of straight-run length, filled only in the
band of states a short enough path can pass through.

Compiled with ``cache=True``: the compilation is paid once per installation,
and each process pays only the cache load on its first call.
"""

from __future__ import annotations

import math

import numba
import numpy as np

SQRT2 = math.sqrt(2.0)


_TOL = 1e-9  # lengths are a + b sqrt 2: distinct ones differ by far more than their rounding


@numba.njit(cache=True, error_model="numpy")
def _before(f1: float, t1: int, g1: float, f2: float, t2: int, g2: float) -> bool:
    # Lower f first, then fewer turns; among equal (f, turns) the deeper
    # state, which A* on a grid with many equal-f states reaches the goal
    # through without widening.
    if f1 < f2 - _TOL:
        return True
    if f1 > f2 + _TOL:
        return False
    return t1 < t2 or (t1 == t2 and g1 > g2)


@numba.njit(cache=True, error_model="numpy")
def _heap_push(hf, ht, hg, hs, n, f, t, g, s) -> None:
    """Adds (f, t, g, s) to a heap of n entries; the arrays hold at least n + 1."""
    i = n
    while i > 0:
        up = (i - 1) >> 1
        if not _before(f, t, g, hf[up], ht[up], hg[up]):
            break
        hf[i], ht[i], hg[i], hs[i] = hf[up], ht[up], hg[up], hs[up]
        i = up
    hf[i], ht[i], hg[i], hs[i] = f, t, g, s


@numba.njit(cache=True, error_model="numpy")
def _heap_pop(hf, ht, hg, hs, n):
    """Removes the top (read by the caller beforehand) from a heap of n entries."""
    n -= 1
    f, t, g, s = hf[n], ht[n], hg[n], hs[n]
    i = 0
    while True:
        child = 2 * i + 1
        if child >= n:
            break
        if child + 1 < n and _before(hf[child + 1], ht[child + 1], hg[child + 1], hf[child], ht[child], hg[child]):
            child += 1
        if not _before(hf[child], ht[child], hg[child], f, t, g):
            break
        hf[i], ht[i], hg[i], hs[i] = hf[child], ht[child], hg[child], hs[child]
        i = child
    if n > 0:
        hf[i], ht[i], hg[i], hs[i] = f, t, g, s
    return n


_TILE_BITS = 3  # states are stored by tiles of 8 x 8 cells
_TILE = 1 << _TILE_BITS


@numba.njit(cache=True, error_model="numpy")
def _no_better(g, turns, at, length, n_turns) -> bool:
    """Whether (length, n_turns) does not improve on the state stored at ``at``."""
    return length > g[at] - _TOL and (length > g[at] + _TOL or n_turns >= turns[at])


@numba.njit(cache=True, error_model="numpy")
def _dominated(g, turns, base, better, hc, length, n_turns) -> bool:
    for j in range(better.shape[1]):
        other = better[hc, j]
        if other < 0:
            return False
        if _no_better(g, turns, base + other, length, n_turns):
            return True
    return False


@numba.njit(cache=True, error_model="numpy")
def astar(
    moves: np.ndarray,
    rows: int,
    cols: int,
    start_state: int,
    goal_cell: int,
    n_head: int,
    n_class: int,
    trans: np.ndarray,
    next_head: np.ndarray,
    goal_ok: np.ndarray,
    better: np.ndarray,
    to_go: np.ndarray,
    legs: tuple,
    max_touched: int,
    to_go_floor: float = np.inf,
):
    """A* from ``start_state`` to any state on ``goal_cell`` whose (head, cls)
    ``goal_ok`` accepts.

    moves: uint8 per cell, bit k set when move k leaves it (free, in bounds, no
    clipped corner, clear). trans: int (n_head * n_class, 8), the class after
    move k from (head, cls), -1 when the rules forbid it. next_head: int (8,),
    the head after move k. better: int (n_head * n_class, w), for each
    (head, cls) the (head, cls') of the same cell that allow everything it
    does, and more (-1 pads): a state is not pushed nor expanded when one of
    those was reached at no greater length, which keeps the search exact.
    to_go: per cell, a heuristic that is consistent under every allowed move,
    inf where the goal cannot be reached; where it is to_go_floor or more, the
    heuristic is max(octile distance, to_go_floor) (cell_costs_until). legs: (relaxed, runs, to_turn,
    to_arrive) of ``leg_heuristic`` for a heuristic per state instead, which
    knows the room the legs need; empty arrays to use to_go. max_touched:
    give up (length -1) once more states than that were touched (-1: never).

    Returns (states of the path from the start, its length, states touched,
    bytes of state storage); an empty path when the goal cannot be reached."""
    dr8 = np.array([0, -1, -1, -1, 0, 1, 1, 1])
    dc8 = np.array([1, 1, 0, -1, -1, -1, 0, 1])
    step8 = np.array([1.0, SQRT2, 1.0, SQRT2, 1.0, SQRT2, 1.0, SQRT2])
    per_cell = n_head * n_class
    # Lengths and back-pointers, allocated a tile of cells at a time when the
    # search first reaches it: memory follows the area searched, and the
    # states of neighbouring cells share cache lines. back: the move into the
    # state and the (head, cls) it came from, k * per_cell + hc; -1 at the start.
    tiles_c = (cols + _TILE - 1) >> _TILE_BITS
    tile_block = np.full(((rows + _TILE - 1) >> _TILE_BITS) * tiles_c, -1, dtype=np.int64)
    block = _TILE * _TILE * per_cell
    n_blocks = 0
    g = np.full(16 * block, np.inf)
    turns = np.zeros(16 * block, dtype=np.int32)
    back = np.empty(16 * block, dtype=np.int32)
    hf = np.empty(1 << 12, dtype=np.float64)
    ht = np.empty(1 << 12, dtype=np.int64)
    hg = np.empty(1 << 12, dtype=np.float64)
    hs = np.empty(1 << 12, dtype=np.int64)
    touched = 0

    cell = start_state // per_cell
    r, c = cell // cols, cell % cols
    tile_block[(r >> _TILE_BITS) * tiles_c + (c >> _TILE_BITS)] = 0
    n_blocks = 1
    base = (((r & (_TILE - 1)) << _TILE_BITS) | (c & (_TILE - 1))) * per_cell
    g[base + start_state - cell * per_cell] = 0.0
    back[base + start_state - cell * per_cell] = -1
    touched = 1
    relaxed, runs, to_turn, to_arrive = legs
    by_state = relaxed.size > 0
    goal_r, goal_c = goal_cell // cols, goal_cell % cols
    h0 = 0.0 if by_state else to_go[cell]  # the start's own state: any lower bound, 0
    _heap_push(hf, ht, hg, hs, 0, h0, 0, 0.0, start_state)
    n = 1
    end = -1
    while n > 0:
        ts, gs, state = ht[0], hg[0], hs[0]
        n = _heap_pop(hf, ht, hg, hs, n)
        cell = state // per_cell
        hc = state - cell * per_cell
        r, c = cell // cols, cell % cols
        base = tile_block[(r >> _TILE_BITS) * tiles_c + (c >> _TILE_BITS)] * block
        base += (((r & (_TILE - 1)) << _TILE_BITS) | (c & (_TILE - 1))) * per_cell
        if gs != g[base + hc] or ts != turns[base + hc]:
            continue  # a stale entry: the state was reached more cheaply since
        if _dominated(g, turns, base, better, hc, gs, ts):
            continue
        if cell == goal_cell and goal_ok[hc]:
            end = state
            break
        head = hc // n_class
        bitset = moves[cell]
        for k in range(8):
            if not (bitset >> k) & 1:
                continue
            cls = trans[hc, k]
            if cls < 0:
                continue
            nr, nc = r + dr8[k], c + dc8[k]
            ncell = nr * cols + nc
            nhc = next_head[k] * n_class + cls
            if by_state:
                hn = _leg_bound(nr, nc, cols, next_head[k], nhc, goal_r, goal_c, goal_ok, relaxed, runs, to_turn, to_arrive)
            else:
                hn = to_go[ncell]
                if hn >= to_go_floor:
                    a, b = abs(nr - goal_r), abs(nc - goal_c)
                    hn = max(max(a, b) + (SQRT2 - 1.0) * min(a, b), to_go_floor)
            if hn == np.inf:
                continue
            tile = (nr >> _TILE_BITS) * tiles_c + (nc >> _TILE_BITS)
            if tile_block[tile] < 0:
                if (n_blocks + 1) * block > g.size:
                    g = np.concatenate((g, np.full(g.size, np.inf)))
                    turns = np.concatenate((turns, np.zeros(turns.size, dtype=np.int32)))
                    back = np.concatenate((back, np.empty(back.size, dtype=np.int32)))
                tile_block[tile] = n_blocks
                n_blocks += 1
            nbase = tile_block[tile] * block + (((nr & (_TILE - 1)) << _TILE_BITS) | (nc & (_TILE - 1))) * per_cell
            ng = gs + step8[k]
            nt = ts + (1 if head < 8 and k != head else 0)
            if _no_better(g, turns, nbase + nhc, ng, nt) or _dominated(g, turns, nbase, better, nhc, ng, nt):
                continue
            if g[nbase + nhc] == np.inf:
                touched += 1
                if 0 <= max_touched < touched:
                    return np.empty(0, dtype=np.int64), -1.0, touched, n_blocks * block * 16 + hf.size * 32
            g[nbase + nhc] = ng
            turns[nbase + nhc] = nt
            back[nbase + nhc] = k * per_cell + hc
            if n == hf.size:
                hf = np.concatenate((hf, np.empty(n, dtype=np.float64)))
                ht = np.concatenate((ht, np.empty(n, dtype=np.int64)))
                hg = np.concatenate((hg, np.empty(n, dtype=np.float64)))
                hs = np.concatenate((hs, np.empty(n, dtype=np.int64)))
            _heap_push(hf, ht, hg, hs, n, ng + hn, nt, ng, ncell * per_cell + nhc)
            n += 1
    storage = n_blocks * block * 16 + hf.size * 32
    if end < 0:
        return np.empty(0, dtype=np.int64), np.inf, touched, storage
    cells = []
    s = end
    length = np.inf
    while True:
        cell = s // per_cell
        hc = s - cell * per_cell
        r, c = cell // cols, cell % cols
        at = tile_block[(r >> _TILE_BITS) * tiles_c + (c >> _TILE_BITS)] * block
        at += (((r & (_TILE - 1)) << _TILE_BITS) | (c & (_TILE - 1))) * per_cell + hc
        if s == end:
            length = g[at]
        cells.append(s)
        code = back[at]
        if code < 0:
            break
        k, phc = code // per_cell, code % per_cell
        s = ((r - dr8[k]) * cols + (c - dc8[k])) * per_cell + phc
    path = np.empty(len(cells), dtype=np.int64)
    for t in range(len(cells)):
        path[t] = cells[len(cells) - 1 - t]
    return path, length, touched, storage


@numba.njit(cache=True, error_model="numpy")
def _wider(stacks: np.ndarray) -> np.ndarray:
    wider = np.empty((stacks.shape[0], 2 * stacks.shape[1]), dtype=stacks.dtype)
    wider[:, : stacks.shape[1]] = stacks
    return wider


@numba.njit(cache=True, error_model="numpy")
def backward_costs(moves: np.ndarray, rows: int, cols: int, goal_cell: int, window: np.ndarray) -> np.ndarray:
    """float (rows * cols * 8,): the exact remaining length to the goal from
    (cell, h), h the move that entered the cell, under the turn window.

    Dijkstra backwards from the goal with buckets one cell long: every move
    costs at least 1, so when the search reaches the bucket [b, b + 1) no
    state left open can still lower a cost in it, and the bucket is settled in
    any order. Moves cost 1 or sqrt 2, so a settled state only fills the next
    two buckets: three rotating stacks are the whole queue.

    window: int (8, w): the headings h' that may turn into h (symmetric)."""
    dr8 = np.array([0, -1, -1, -1, 0, 1, 1, 1])
    dc8 = np.array([1, 1, 0, -1, -1, -1, 0, 1])
    step8 = np.array([1.0, SQRT2, 1.0, SQRT2, 1.0, SQRT2, 1.0, SQRT2])
    n_states = rows * cols * 8
    dist = np.full(n_states, np.inf)
    done = np.zeros(n_states, dtype=np.bool_)
    stacks = np.empty((3, 1024), dtype=np.int64)
    sizes = np.zeros(3, dtype=np.int64)
    for h in range(8):
        s = goal_cell * 8 + h
        dist[s] = 0.0
        stacks[0, sizes[0]] = s
        sizes[0] += 1
    bucket = 0
    width = window.shape[1]
    while sizes[0] + sizes[1] + sizes[2] > 0:
        b = bucket % 3
        while sizes[b] > 0:
            sizes[b] -= 1
            s = stacks[b, sizes[b]]
            if done[s]:
                continue
            done[s] = True
            cell, h = s // 8, s % 8
            pr, pc = cell // cols - dr8[h], cell % cols - dc8[h]
            if pr < 0 or pr >= rows or pc < 0 or pc >= cols:
                continue
            prev_cell = pr * cols + pc
            if not (moves[prev_cell] >> h) & 1:
                continue
            nd = dist[s] + step8[h]
            nb = int(math.floor(nd))
            for j in range(width):
                p = prev_cell * 8 + window[h, j]
                if done[p] or nd >= dist[p]:
                    continue
                dist[p] = nd
                # nd >= bucket + 1, and the bucket of a state is the floor of its cost.
                t = nb % 3
                if sizes[t] == stacks.shape[1]:
                    stacks = _wider(stacks)
                stacks[t, sizes[t]] = p
                sizes[t] += 1
        bucket += 1
    return dist


@numba.njit(cache=True, error_model="numpy")
def cell_costs(moves: np.ndarray, rows: int, cols: int, goal_cell: int) -> np.ndarray:
    """float (rows * cols,): the exact remaining length to the goal from each
    cell over the allowed moves, with no turn limit and no legs (inf where the
    goal cannot be reached). A lower bound under any stricter rules over the
    same moves, and consistent under every move, hence a heuristic for them.
    The same bucketed Dijkstra as ``backward_costs``, over cells."""
    offset = np.array([1, 1 - cols, -cols, -cols - 1, -1, cols - 1, cols, cols + 1])
    return _cell_dijkstra(incoming_moves(moves, rows, cols), -offset, goal_cell, -1)[0]


@numba.njit(cache=True, error_model="numpy")
def incoming_moves(moves: np.ndarray, rows: int, cols: int) -> np.ndarray:
    """uint8 per cell: bit k set when move k into the cell (from the cell behind it) is allowed."""
    offset = np.array([1, 1 - cols, -cols, -cols - 1, -1, cols - 1, cols, cols + 1])
    # incoming[y] bit k: the move k into y from y - offset[k] is allowed. The
    # backward search then needs no bounds checks nor divisions per cell.
    incoming = np.zeros(rows * cols, dtype=np.uint8)
    for x in range(rows * cols):
        bits = moves[x]
        if bits:
            for k in range(8):
                if (bits >> k) & 1:
                    incoming[x + offset[k]] |= np.uint8(1 << k)
    return incoming


@numba.njit(cache=True, error_model="numpy")
def cell_costs_until(incoming: np.ndarray, cols: int, goal_cell: int, start_cell: int):
    """``cell_costs`` only as far as the start: (costs, reach). The cells with
    a remaining length below ``reach`` (a whole number) have it in costs; every
    other cell has at least reach, and costs >= reach there (or inf). A*
    reads max(octile, reach) for those (``astar``'s to_go_floor): a heuristic
    as consistent as the whole pass, exact wherever a path no longer than the
    shortest can go, and found over a disk around the goal instead of the map.
    reach is inf when the start cannot reach the goal (costs is then the whole
    pass). incoming: ``incoming_moves`` of the map's moves."""
    offset = np.array([1, 1 - cols, -cols, -cols - 1, -1, cols - 1, cols, cols + 1])
    return _cell_dijkstra(incoming, -offset, goal_cell, start_cell)


@numba.njit(cache=True, error_model="numpy")
def cell_costs_from(moves: np.ndarray, rows: int, cols: int, start_cell: int) -> np.ndarray:
    """float (rows * cols,): the exact length from the start to each cell over
    the allowed moves, with no turn limit and no legs (inf where it cannot be
    reached): a lower bound on the length of any path's part up to the cell."""
    offset = np.array([1, 1 - cols, -cols, -cols - 1, -1, cols - 1, cols, cols + 1])
    return _cell_dijkstra(moves, offset, start_cell, -1)[0]


@numba.njit(cache=True, error_model="numpy")
def _cell_dijkstra(bits_of: np.ndarray, offset: np.ndarray, source: int, stop: int):
    """Lengths from ``source`` over the cells, where bit k of bits_of[y] says a
    step of length step8[k] leads from y to y + offset[k]; and the length below
    which they are all final: the search ends with the bucket that settles
    ``stop`` (-1: never; inf when it is not reached)."""
    step8 = np.array([1.0, SQRT2, 1.0, SQRT2, 1.0, SQRT2, 1.0, SQRT2])
    n_cells = bits_of.shape[0]
    dist = np.full(n_cells, np.inf)
    done = np.zeros(n_cells, dtype=np.bool_)
    stacks = np.empty((3, 1024), dtype=np.int64)
    sizes = np.zeros(3, dtype=np.int64)
    dist[source] = 0.0
    stacks[0, 0] = source
    sizes[0] = 1
    bucket = 0
    while sizes[0] + sizes[1] + sizes[2] > 0:
        b = bucket % 3
        while sizes[b] > 0:
            sizes[b] -= 1
            y = stacks[b, sizes[b]]
            if done[y]:
                continue
            done[y] = True
            dy = dist[y]
            bits = bits_of[y]
            for k in range(8):
                if not (bits >> k) & 1:
                    continue
                x = y + offset[k]
                nd = dy + step8[k]
                if done[x] or nd >= dist[x]:
                    continue
                dist[x] = nd
                t = int(nd) % 3
                if sizes[t] == stacks.shape[1]:
                    stacks = _wider(stacks)
                stacks[t, sizes[t]] = x
                sizes[t] += 1
        bucket += 1
        if stop >= 0 and done[stop]:
            return dist, float(bucket)
    return dist, np.inf


@numba.njit(cache=True, error_model="numpy")
def _pushed(stacks: np.ndarray, sizes: np.ndarray, b: int, state: int) -> np.ndarray:
    """Adds state to bucket b's stack; returns the stacks (wider when it was full)."""
    if sizes[b] == stacks.shape[1]:
        stacks = _wider(stacks)
    stacks[b, sizes[b]] = state
    sizes[b] += 1
    return stacks


@numba.njit(cache=True, error_model="numpy")
def leg_runs(moves: np.ndarray, rows: int, cols: int) -> np.ndarray:
    """uint8 (cells * 8,): how many moves k in a row may be made from the cell
    (capped at 255)."""
    dr8 = np.array([0, -1, -1, -1, 0, 1, 1, 1])
    dc8 = np.array([1, 1, 0, -1, -1, -1, 0, 1])
    runs = np.zeros(rows * cols * 8, dtype=np.uint8)
    for k in range(8):
        # The cell a move leads to is filled before the cell it leaves.
        for i in range(rows):
            r = rows - 1 - i if dr8[k] > 0 else i
            for j in range(cols):
                c = cols - 1 - j if dc8[k] > 0 else j
                x = r * cols + c
                if (moves[x] >> k) & 1:
                    ahead = runs[((r + dr8[k]) * cols + c + dc8[k]) * 8 + k]
                    runs[x * 8 + k] = ahead + 1 if ahead < 255 else 255
    return runs


@numba.njit(cache=True, error_model="numpy")
def leg_heuristic(
    moves: np.ndarray, runs: np.ndarray, rows: int, cols: int, goal_cell: int, forced: np.ndarray, arrive: np.ndarray,
    goal_heads: np.ndarray, from_start: np.ndarray, bound: float,
) -> np.ndarray:
    """float (cells * 8,): the exact remaining length from (cell, h) to the goal
    in a relaxation of the room rules, for ``_leg_bound``.

    In the relaxation a state (cell, h), h the move that entered the cell, may
    go straight or turn into any k the turn limit allows; a turn is followed by
    forced[h, k] straight moves (the room of the turn plus that of the easiest
    next one; 0: the turn is never allowed) and the state is free again. The
    goal may be reached in a free state whose heading goal_heads allows, or
    within a turn's forced moves from arrive[h, k] on. Every path under the room
    rules keeps these rules, so the length is a lower bound; it is computed by
    the bucketed Dijkstra of backward_costs, backwards from the goal, with
    buckets one cell long (every move costs at least 1).

    Only states x with from_start[x] + length <= bound are kept (inf for the
    rest), from_start a lower bound on the length from the start to x: no
    path within the bound passes through the others, nor through a state whose
    relaxed continuation does. Every state of a path within the bound keeps
    its exact length."""
    dr8 = np.array([0, -1, -1, -1, 0, 1, 1, 1])
    dc8 = np.array([1, 1, 0, -1, -1, -1, 0, 1])
    step8 = np.array([1.0, SQRT2, 1.0, SQRT2, 1.0, SQRT2, 1.0, SQRT2])
    longest = 1
    for h in range(8):
        for k in range(8):
            longest = max(longest, forced[h, k])
    ring = int(math.ceil(longest * SQRT2)) + 2
    dist = np.full(rows * cols * 8, np.inf)
    # A state is settled when its bucket comes, at the length it had then; an
    # entry whose length was lowered since is stale. No flag per state is kept:
    # a settled state's length is below any it could be offered.
    stacks = np.empty((ring, 256), dtype=np.int64)
    sizes = np.zeros(ring, dtype=np.int64)
    gr, gc = goal_cell // cols, goal_cell % cols
    for k in range(8):
        if goal_heads[k]:
            dist[goal_cell * 8 + k] = 0.0
            stacks[0, sizes[0]] = goal_cell * 8 + k
            sizes[0] += 1
    # Arrivals within a turn's forced moves: j moves of k from x after turning from h.
    for h in range(8):
        for k in range(8):
            if forced[h, k] == 0 or not goal_heads[k]:
                continue
            for j in range(max(1, arrive[h, k]), forced[h, k]):
                xr, xc = gr - j * dr8[k], gc - j * dc8[k]
                if xr < 0 or xr >= rows or xc < 0 or xc >= cols:
                    break
                x = xr * cols + xc
                if runs[x * 8 + k] < j:
                    continue
                d = j * step8[k]
                if d < dist[x * 8 + h] and from_start[x] + d <= bound + _TOL:
                    dist[x * 8 + h] = d
                    stacks = _pushed(stacks, sizes, int(d) % ring, x * 8 + h)
    bucket = 0
    left = 0
    for b in range(ring):
        left += sizes[b]
    while left > 0:
        b = bucket % ring
        while sizes[b] > 0:
            sizes[b] -= 1
            left -= 1
            s = stacks[b, sizes[b]]
            d = dist[s]
            if int(d) % ring != b:
                continue  # lowered into an earlier bucket since, and settled there
            y, k = s // 8, s % 8
            yr, yc = y // cols, y % cols
            # (y - d_k, k) went straight into (y, k); (y - m d_k, h) turned into k and made the m forced moves.
            for h in range(8):
                m = 1 if h == k else forced[h, k]
                if m == 0:
                    continue
                xr, xc = yr - m * dr8[k], yc - m * dc8[k]
                if xr < 0 or xr >= rows or xc < 0 or xc >= cols:
                    continue
                x = xr * cols + xc
                if runs[x * 8 + k] < m:
                    continue
                p = x * 8 + h
                nd = d + m * step8[k]
                if nd >= dist[p] or from_start[x] + nd > bound + _TOL:
                    continue
                dist[p] = nd
                # Pushed here, not through _pushed: the call costs this loop about 40 %.
                t = int(nd) % ring
                if sizes[t] == stacks.shape[1]:
                    stacks = _wider(stacks)
                stacks[t, sizes[t]] = p
                sizes[t] += 1
                left += 1
        bucket += 1
    return dist


@numba.njit(cache=True, error_model="numpy")
def _leg_bound(r, c, cols, head, hc, goal_r, goal_c, goal_ok, relaxed, runs, to_turn, to_arrive):
    """A lower bound on the remaining length from the state (r, c, hc) under the
    room rules, consistent under every move they allow: the leg goes on
    straight until its easiest turn is allowed (to_turn[hc] moves), then the
    relaxation (leg_heuristic) holds; or it reaches the goal straight ahead."""
    if head >= 8 or to_turn[hc] == -2:
        return 0.0  # the start's own states
    cell = r * cols + c
    if cell == goal_r * cols + goal_c and goal_ok[hc]:
        return 0.0
    dr8 = (0, -1, -1, -1, 0, 1, 1, 1)
    dc8 = (1, 1, 0, -1, -1, -1, 0, 1)
    step = SQRT2 if head & 1 else 1.0
    best = np.inf
    n = to_turn[hc]
    run = runs[cell * 8 + head]
    if n == 0:
        best = relaxed[cell * 8 + head]
    elif n > 0 and run >= n:
        best = n * step + relaxed[((r + n * dr8[head]) * cols + c + n * dc8[head]) * 8 + head]
    elif n > 0 and run == 255:
        best = n * step  # longer than the runs count: the length of the forced moves only
    # The goal straight ahead, reached before the leg may turn.
    dr, dc = goal_r - r, goal_c - c
    j = max(abs(dr), abs(dc))
    if j > 0 and dr == j * dr8[head] and dc == j * dc8[head] and to_arrive[hc] >= 0 and j >= to_arrive[hc]:
        if run >= j or run == 255:
            best = min(best, j * step)
    return best
