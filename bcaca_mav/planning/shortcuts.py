"""Shortcuts along a path: the local search that uses nothing but the path.

Between two cells p_i and p_j of the path (i < j), the straightest 8-connected
connection (the grid's line of sight, as Bresenham draws it, or its two
variants with the diagonal moves first or last) replaces the path's part
between them when it is shorter, runs over free cells, keeps the corner rule
and the turn limit inside and at both ends. p_i == p_j is the same rule for a
loop: it goes when the turn where it is cut out is allowed. Every connection
of a pair has the octile length, the shortest any path between them can have,
so the pair is skipped when the path's part is no longer than that. Under
the room rules (legroom.py) a connection is taken only when its own legs
hold their turns' room and the rest of the path still does: the rest is
followed from p_j until it is back in a state the old path had, with no less
slack (after its next turn at the latest); the goal must still be reached
with the goal's room and an allowed heading.

Greedy, farthest j first, a few passes. No search over the map: only cells on
straight lines between cells the ants flew over are looked at.

The same connections also straighten the path: where the part between p_i
and p_j already has the octile length, a connection with the diagonal moves
first or last (one turn at most) replaces it when the path has fewer turns
with it, counting those where it joins the path (the farthest
STRAIGHTEN_TRIES such p_j are tried for each p_i).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numba
import numpy as np

from bcaca_mav.grid import Cell, GridMap
from bcaca_mav.planning.legroom import LegRoom, advance, arrives
from bcaca_mav.planning.moves import DIRECTIONS, NO_HEADING, STEP_LENGTH, MoveRules, allowed_turns, move_mask

SQRT2 = math.sqrt(2.0)
#: move index of (d_row, d_col), at (d_row + 1) * 3 + (d_col + 1); -1 for (0, 0).
_DIR_INDEX = np.full(9, -1, dtype=np.int64)
for _k, (_dr, _dc) in enumerate(DIRECTIONS):
    _DIR_INDEX[(_dr + 1) * 3 + (_dc + 1)] = _k
_PASSES = 4
STRAIGHTEN_TRIES = 16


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
def _path_slack(
    path, h0, cols, moves, turn_ok, step, dir_index, heading, slack, room, start_room, goal_room, cap, goal_ok
):  # pragma: no cover - compiled
    """Fills heading[i] (the move path[i] -> path[i + 1]) and slack[i] (the leg
    slack on reaching path[i], legroom.py); False when the path breaks a rule."""
    n = path.shape[0]
    slack[0] = -start_room
    h = h0
    for i in range(n - 1):
        r_a, c_a = path[i] // cols, path[i] % cols
        dr, dc = path[i + 1] // cols - r_a, path[i + 1] % cols - c_a
        if abs(dr) > 1 or abs(dc) > 1 or (dr == 0 and dc == 0):
            return False
        k = dir_index[(dr + 1) * 3 + (dc + 1)]
        heading[i] = k
        if not (moves[path[i], k] and turn_ok[h, k]):
            return False
        ok, ns = advance(h, slack[i], i == 0, k, room, start_room, cap, step)
        if not ok:
            return False
        slack[i + 1] = ns
        h = k
    return n < 2 or arrives(heading[n - 2], slack[n - 1], goal_room, goal_ok)


@numba.njit(cache=True)
def _turns_of(h_in, seg, m, h_out):  # pragma: no cover - compiled
    """Heading changes along h_in, seg[:m], h_out (NO_HEADING ends do not count)."""
    turns = 0
    h = h_in
    for s in range(m):
        if h != NO_HEADING and seg[s] != h:
            turns += 1
        h = seg[s]
    if h_out != NO_HEADING and h != NO_HEADING and h_out != h:
        turns += 1
    return turns


@numba.njit(cache=True)
def _shortcut_pass(
    path, h0, cols, moves, turn_ok, offset, step, dir_index, room, start_room, goal_room, cap, goal_ok
):  # pragma: no cover - compiled
    """One greedy pass over path (flat cells); returns the new path, or the path
    itself when it does not keep the rules to begin with."""
    n = path.shape[0]
    out = np.empty(n, dtype=np.int64)
    prefix = np.zeros(n)
    heading = np.empty(n, dtype=np.int64)  # heading[i]: the move path[i] -> path[i + 1]
    slack = np.empty(n)  # slack[i]: the leg slack on reaching path[i]
    if not _path_slack(path, h0, cols, moves, turn_ok, step, dir_index, heading, slack, room, start_room, goal_room,
                       cap, goal_ok):
        return path.copy()
    for i in range(n - 1):
        prefix[i + 1] = prefix[i] + step[heading[i]]
    seg = np.empty(max(n, 1), dtype=np.int64)
    out[0] = path[0]
    size = 1
    h_in = h0
    s_in = -start_room
    i = 0
    while i < n - 1:
        r0, c0 = path[i] // cols, path[i] % cols
        taken = False
        tries = 0
        for j in range(n - 1, i + 1, -1):
            r1, c1 = path[j] // cols, path[j] % cols
            adr, adc = abs(r1 - r0), abs(c1 - c0)
            octile = max(adr, adc) + (SQRT2 - 1.0) * min(adr, adc)
            m = max(adr, adc)
            n_diag = min(adr, adc)
            straighten = octile >= prefix[j] - prefix[i] - 1e-9
            old_turns = 0
            if straighten:
                # As long already: only a connection with fewer turns will do.
                if tries == STRAIGHTEN_TRIES or n_diag == 0 or n_diag == m:
                    continue
                tries += 1
                old_turns = _turns_of(h_in, heading[i:j], j - i, heading[j] if j < n - 1 else NO_HEADING)
            dr, dc = r1 - r0, c1 - c0
            sr = (dr > 0) - (dr < 0)
            sc = (dc > 0) - (dc < 0)
            diag = dir_index[(sr + 1) * 3 + (sc + 1)]
            straight = dir_index[(sr + 1) * 3 + 1] if adr > adc else dir_index[4 + sc]
            for variant in range(3):
                if n_diag == 0 or n_diag == m:
                    if variant > 0:
                        break  # one straight line: the variants are the same
                if straighten and variant == 0:
                    continue
                ok = True
                h = h_in
                sl = s_in
                cell = path[i]
                for s in range(m):
                    k = _segment_move(s, m, n_diag, diag, straight, variant)
                    seg[s] = k
                    if not (moves[cell, k] and turn_ok[h, k]):
                        ok = False
                        break
                    ok, sl = advance(h, sl, s == 0 and size == 1, k, room, start_room, cap, step)
                    if not ok:
                        break
                    cell += offset[k]
                    h = k
                if not ok:
                    continue
                if straighten and _turns_of(h_in, seg, m, heading[j] if j < n - 1 else NO_HEADING) >= old_turns:
                    continue
                # The rest of the path from p_j, until it is back in a state the
                # old path had with no more slack (from there on it keeps the rules).
                h_seg, s_seg = h, sl
                at_start = m == 0 and size == 1
                q = j
                while True:
                    if q == n - 1:
                        ok = h != NO_HEADING and arrives(h, sl, goal_room, goal_ok)
                        break
                    if h == heading[q - 1] and sl >= slack[q] - 1e-12:
                        break
                    k = heading[q]
                    if not turn_ok[h, k]:
                        ok = False
                        break
                    ok, sl = advance(h, sl, at_start, k, room, start_room, cap, step)
                    if not ok:
                        break
                    h = k
                    at_start = False
                    q += 1
                if ok:
                    cell = path[i]
                    for s in range(m):
                        cell += offset[seg[s]]
                        out[size] = cell
                        size += 1
                    h_in, s_in = h_seg, s_seg
                    i = j
                    taken = True
                    break
            if taken:
                break
        if not taken:
            ok, s_in = advance(h_in, s_in, size == 1, heading[i], room, start_room, cap, step)
            out[size] = path[i + 1]
            size += 1
            h_in = heading[i]
            i += 1
    return out[:size].copy()


def improve_path(
    grid: GridMap, path: Sequence[Cell], rules: MoveRules, mask: np.ndarray | None = None, turn_ok: np.ndarray | None = None
) -> list[Cell]:
    """The path with shortcuts and without loops, never longer, and
    straightened where that saves turns, from the same
    start to the same goal and keeping the move rules, room rules included;
    the path itself when there is nothing to gain or it breaks a rule. ``mask``: move_mask(grid, rules) and
    ``turn_ok``: allowed_turns(rules), if at hand."""
    if len(path) < 3:
        return list(path)
    rows, cols = grid.shape
    moves = (mask if mask is not None else move_mask(grid, rules)).reshape(rows * cols, 8)
    turn_ok = turn_ok if turn_ok is not None else allowed_turns(rules)
    offset = np.array([dr * cols + dc for dr, dc in DIRECTIONS], dtype=np.int64)
    h0 = NO_HEADING if rules.start_heading is None else rules.start_heading
    flat = np.array([r * cols + c for r, c in path], dtype=np.int64)
    legs = LegRoom.of(rules)
    for _ in range(_PASSES):
        shorter = _shortcut_pass(flat, h0, cols, moves, turn_ok, offset, STEP_LENGTH, _DIR_INDEX, legs.room,
                                 legs.start_room, legs.goal_room, legs.cap, legs.goal_ok)
        if shorter.shape[0] == flat.shape[0] and (shorter == flat).all():
            break
        flat = shorter
    return [(int(c) // cols, int(c) % cols) for c in flat]
