"""Shortcuts along a path: the local search that uses nothing but the path.

Between two cells p_i and p_j of the path (i < j), the straightest 8-connected
connection (the grid's line of sight, as Bresenham draws it, or its two
variants with the diagonal moves first or last) replaces the path's part
between them when it is shorter, runs over free cells, keeps the corner rule
and the turn limit inside and at both ends. p_i == p_j is the same rule for a
loop: it goes when the turn where it is cut out is allowed. Every connection
of a pair has the octile length, the shortest any path between them can have,
so the pair is skipped when the path's part is no longer than that.

Greedy, farthest j first, a few passes. No search over the map: only cells on
straight lines between cells the ants flew over are looked at.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numba
import numpy as np

from bcaca_mav.grid import Cell, GridMap
from bcaca_mav.planning.moves import DIRECTIONS, NO_HEADING, STEP_LENGTH, MoveRules, allowed_turns, move_mask

SQRT2 = math.sqrt(2.0)
#: move index of (d_row, d_col), at (d_row + 1) * 3 + (d_col + 1); -1 for (0, 0).
_DIR_INDEX = np.full(9, -1, dtype=np.int64)
for _k, (_dr, _dc) in enumerate(DIRECTIONS):
    _DIR_INDEX[(_dr + 1) * 3 + (_dc + 1)] = _k
_PASSES = 4


@numba.njit(cache=True)
def _segment_move(s, n, n_diag, diag, straight, variant):  # pragma: no cover - compiled
    """Move s (0-based) of a straightest connection with n moves, n_diag of
    them diagonal. variant 0: the diagonals spread evenly along the way
    (Bresenham); 1: diagonals first; 2: diagonals last. Computed move by move
    so that a blocked connection costs only the moves up to the obstacle."""
    if variant == 0:
        is_diag = (s + 1) * n_diag // n > s * n_diag // n
    elif variant == 1:
        is_diag = s < n_diag
    else:
        is_diag = s >= n - n_diag
    return diag if is_diag else straight


@numba.njit(cache=True)
def _shortcut_pass(path, h0, cols, moves, turn_ok, offset, step, dir_index):  # pragma: no cover - compiled
    """One greedy pass over path (flat cells); returns the new path."""
    n = path.shape[0]
    out = np.empty(n, dtype=np.int64)
    prefix = np.zeros(n)
    heading = np.empty(n, dtype=np.int64)  # heading[i]: the move path[i] -> path[i + 1]
    for i in range(n - 1):
        r_a, c_a = path[i] // cols, path[i] % cols
        r_b, c_b = path[i + 1] // cols, path[i + 1] % cols
        dr, dc = r_b - r_a, c_b - c_a
        heading[i] = dir_index[(dr + 1) * 3 + (dc + 1)]
        prefix[i + 1] = prefix[i] + step[heading[i]]
    seg = np.empty(max(n, 1), dtype=np.int64)
    out[0] = path[0]
    size = 1
    h_in = h0
    i = 0
    while i < n - 1:
        r0, c0 = path[i] // cols, path[i] % cols
        taken = False
        for j in range(n - 1, i + 1, -1):
            r1, c1 = path[j] // cols, path[j] % cols
            adr, adc = abs(r1 - r0), abs(c1 - c0)
            octile = max(adr, adc) + (SQRT2 - 1.0) * min(adr, adc)
            if octile >= prefix[j] - prefix[i] - 1e-9:
                continue
            h_out = heading[j] if j < n - 1 else -1
            dr, dc = r1 - r0, c1 - c0
            sr = (dr > 0) - (dr < 0)
            sc = (dc > 0) - (dc < 0)
            m = max(adr, adc)
            n_diag = min(adr, adc)
            diag = dir_index[(sr + 1) * 3 + (sc + 1)]
            straight = dir_index[(sr + 1) * 3 + 1] if adr > adc else dir_index[4 + sc]
            for variant in range(3):
                if n_diag == 0 or n_diag == m:
                    if variant > 0:
                        break  # one straight line: the variants are the same
                ok = True
                h = h_in
                cell = path[i]
                for s in range(m):
                    k = _segment_move(s, m, n_diag, diag, straight, variant)
                    seg[s] = k
                    if not (moves[cell, k] and turn_ok[h, k]):
                        ok = False
                        break
                    cell += offset[k]
                    h = k
                if ok and h_out >= 0 and not turn_ok[h, h_out]:
                    ok = False
                if ok:
                    cell = path[i]
                    for s in range(m):
                        cell += offset[seg[s]]
                        out[size] = cell
                        size += 1
                    h_in = h
                    i = j
                    taken = True
                    break
            if taken:
                break
        if not taken:
            out[size] = path[i + 1]
            size += 1
            h_in = heading[i]
            i += 1
    return out[:size].copy()


def improve_path(
    grid: GridMap, path: Sequence[Cell], rules: MoveRules, mask: np.ndarray | None = None, turn_ok: np.ndarray | None = None
) -> list[Cell]:
    """The path with shortcuts and without loops, never longer, from the same
    start to the same goal and keeping the move rules; the path itself when
    there is nothing to gain. ``mask``: move_mask(grid, rules) and
    ``turn_ok``: allowed_turns(rules), if at hand."""
    if len(path) < 3:
        return list(path)
    rows, cols = grid.shape
    moves = (mask if mask is not None else move_mask(grid, rules)).reshape(rows * cols, 8)
    turn_ok = turn_ok if turn_ok is not None else allowed_turns(rules)
    offset = np.array([dr * cols + dc for dr, dc in DIRECTIONS], dtype=np.int64)
    h0 = NO_HEADING if rules.start_heading is None else rules.start_heading
    flat = np.array([r * cols + c for r, c in path], dtype=np.int64)
    for _ in range(_PASSES):
        shorter = _shortcut_pass(flat, h0, cols, moves, turn_ok, offset, STEP_LENGTH, _DIR_INDEX)
        if shorter.shape[0] == flat.shape[0] and (shorter == flat).all():
            break
        flat = shorter
    return [(int(c) // cols, int(c) % cols) for c in flat]
