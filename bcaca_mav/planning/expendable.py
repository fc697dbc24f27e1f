"""Expendable cells: what an ant can tell from its Moore neighbourhood alone
about the cell it stands on, so that the colony never enters it again.

After Sharon, Sturtevant and Felner, "Online Detection of Dead States in
Real-Time Agent-Centered Search" (SoCS 2013), whose benchmark is the Moving AI
maps. A cell is expendable when every two of its free neighbours (cells the
colony has not already given up) are joined, over those neighbours only, by
moves no longer in all than the two moves through the cell. Removing it then
changes no distance between the cells left (any path through it can go round
it, as short), nor whether the goal can be reached; repeated where ants go,
it fills in the pockets and wide dead ends where the learned estimates alone
rise a little per visit (LRTA*'s "heuristic depressions"). It looks at eight
cells and nothing else: no search over the map.

Only without a turn limit or room rules: going round a cell changes the
turns of a path. The start and the goal are never expendable, nor a
neighbour of the start (ants do not step back into it, so it cannot carry
the way round).
"""

from __future__ import annotations

import math

import numba
import numpy as np

SQRT2 = math.sqrt(2.0)
#: DIR_OF[dr + 1, dc + 1]: the move (moves.DIRECTIONS) from a cell to its neighbour at (dr, dc); -1 for itself.
DIR_OF = np.array([[3, 2, 1], [4, -1, 0], [5, 6, 7]], dtype=np.int64)


@numba.njit(cache=True)
def expendable_cell(cell, cols, moves, offset, gone, start_cell, goal_cell):  # pragma: no cover - compiled
    """Whether ``cell`` (flat) is expendable. moves: bool (cells, 8), the moves
    the rules allow; offset: int (8,), the flat index change of each move;
    gone: bool (cells,), the cells already found expendable."""
    if cell == start_cell or cell == goal_cell:
        return False
    dr8 = (0, -1, -1, -1, 0, 1, 1, 1)
    dc8 = (1, 1, 0, -1, -1, -1, 0, 1)
    ring = np.empty(8, dtype=np.int64)
    n = 0
    for k in range(8):
        if moves[cell, k]:
            nc = cell + offset[k]
            if nc == start_cell:
                return False
            if not gone[nc]:
                ring[n] = k
                n += 1
    if n <= 1:
        return True  # a dead end, or a cell the colony has cut off
    d = np.full((8, 8), np.inf)
    for i in range(n):
        d[i, i] = 0.0
        a = cell + offset[ring[i]]
        for j in range(n):
            if i == j:
                continue
            dr = dr8[ring[j]] - dr8[ring[i]]
            dc = dc8[ring[j]] - dc8[ring[i]]
            if abs(dr) > 1 or abs(dc) > 1:
                continue
            k = DIR_OF[dr + 1, dc + 1]
            if moves[a, k]:
                d[i, j] = SQRT2 if dr != 0 and dc != 0 else 1.0
    for m in range(n):
        for i in range(n):
            for j in range(n):
                if d[i, m] + d[m, j] < d[i, j]:
                    d[i, j] = d[i, m] + d[m, j]
    for i in range(n):
        for j in range(i + 1, n):
            via = (SQRT2 if ring[i] & 1 else 1.0) + (SQRT2 if ring[j] & 1 else 1.0)
            if d[i, j] > via + 1e-9:
                return False
    return True
