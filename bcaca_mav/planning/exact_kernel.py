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
cells share cache lines.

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
    inf where the goal cannot be reached.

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
    _heap_push(hf, ht, hg, hs, 0, to_go[cell], 0, 0.0, start_state)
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
            hn = to_go[ncell]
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
            nhc = next_head[k] * n_class + cls
            ng = gs + step8[k]
            nt = ts + (1 if head < 8 and k != head else 0)
            if _no_better(g, turns, nbase + nhc, ng, nt) or _dominated(g, turns, nbase, better, nhc, ng, nt):
                continue
            if g[nbase + nhc] == np.inf:
                touched += 1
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
    step8 = np.array([1.0, SQRT2, 1.0, SQRT2, 1.0, SQRT2, 1.0, SQRT2])
    offset = np.array([1, 1 - cols, -cols, -cols - 1, -1, cols - 1, cols, cols + 1])
    n_cells = rows * cols
    # incoming[y] bit k: the move k into y from y - offset[k] is allowed. The
    # backward search then needs no bounds checks nor divisions per cell.
    incoming = np.zeros(n_cells, dtype=np.uint8)
    for x in range(n_cells):
        bits = moves[x]
        if bits:
            for k in range(8):
                if (bits >> k) & 1:
                    incoming[x + offset[k]] |= np.uint8(1 << k)
    dist = np.full(n_cells, np.inf)
    done = np.zeros(n_cells, dtype=np.bool_)
    stacks = np.empty((3, 1024), dtype=np.int64)
    sizes = np.zeros(3, dtype=np.int64)
    dist[goal_cell] = 0.0
    stacks[0, 0] = goal_cell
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
            bits = incoming[y]
            for k in range(8):
                if not (bits >> k) & 1:
                    continue
                x = y - offset[k]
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
    return dist
