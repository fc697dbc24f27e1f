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

Where no shortcut is taken, the path is straightened: the moves of its part
between p_i and p_j (at most REORDER_WINDOW of them, in at most three
directions) are made in another order, each direction's moves in one leg,
when the path has fewer turns so (counting the turns where the part joins the
path) and the new part keeps the rules as a shortcut must (or, failing
that, with one direction's moves in two legs around the others); the parts that
could save the most turns are tried first, those in two directions before
those in three, REORDER_TRIES of each a cell. The same moves
give the same length and end at p_j; a taut part's two directions reordered
are the connections with the diagonals first or last.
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
#: Reordering looks at parts of at most this many moves, and at most this many a cell.
REORDER_WINDOW = 256
REORDER_TRIES = 16
#: Where one direction's moves go in two legs, this many ways to split them at most.
SPLIT_TRIES = 16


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
def _fits(
    path, heading, slack, i, j, seg, m, h_in, s_in, first, moves, turn_ok, offset, step, room, start_room, goal_room,
    cap, goal_ok,
):  # pragma: no cover - compiled
    """Whether the moves seg[:m] from path[i] (entered with heading h_in and
    slack s_in; first: path[i] is the start) keep the rules, and the rest of
    the path from path[j] after them, until it is back in a state the old path
    had with no less slack (from there on it keeps the rules). Returns (ok,
    heading and slack on reaching path[j])."""
    n = path.shape[0]
    h = h_in
    sl = s_in
    cell = path[i]
    for s in range(m):
        k = seg[s]
        if not (moves[cell, k] and turn_ok[h, k]):
            return False, h, sl
        ok, sl = advance(h, sl, s == 0 and first, k, room, start_room, cap, step)
        if not ok:
            return False, h, sl
        cell += offset[k]
        h = k
    h_seg, s_seg = h, sl
    at_start = m == 0 and first
    q = j
    ok = True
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
    return ok, h_seg, s_seg


#: The orders of up to three move directions (indices into the directions used).
_ORDERS = np.array([[0, 1, 2], [0, 2, 1], [1, 0, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0]], dtype=np.int64)


@numba.njit(cache=True)
def _reordered(
    path, heading, slack, count, bends, i, j, seg, used, h_in, s_in, first, moves, turn_ok, offset, step, room,
    start_room, goal_room, cap, goal_ok,
):  # pragma: no cover - compiled
    """The moves of the path's part i..j in another order, each direction's in
    one leg (or, failing that, one direction's in two legs around the others),
    with fewer turns than the part has (joins counted): fills seg and returns
    _fits' (ok, heading, slack) for the order with the fewest that fits."""
    n = path.shape[0]
    k_used = 0
    for d in range(8):
        if count[d, j] > count[d, i]:
            used[k_used] = d
            k_used += 1
    h_out = heading[j] if j < n - 1 else NO_HEADING
    old = bends[j] - bends[i + 1]
    old += int(h_in != NO_HEADING and h_in != heading[i]) + int(h_out != NO_HEADING and heading[j - 1] != h_out)
    orders = 6 if k_used == 3 else k_used
    for want in range(k_used - 1, old):
        for o in range(orders):
            if k_used == 3:
                a, b, c = used[_ORDERS[o, 0]], used[_ORDERS[o, 1]], used[_ORDERS[o, 2]]
            elif k_used == 2:
                a, b, c = used[o], used[1 - o], -1
            else:
                a, b, c = used[0], -1, -1
            tail = c if c >= 0 else (b if b >= 0 else a)
            turns = k_used - 1 + int(h_in != NO_HEADING and h_in != a) + int(h_out != NO_HEADING and tail != h_out)
            if turns != want:
                continue
            at = 0
            for d in (a, b, c):
                if d < 0:
                    continue
                for _ in range(count[d, j] - count[d, i]):
                    seg[at] = d
                    at += 1
            ok, h_seg, s_seg = _fits(path, heading, slack, i, j, seg, j - i, h_in, s_in, first, moves, turn_ok, offset,
                                     step, room, start_room, goal_room, cap, goal_ok)
            if ok:
                return True, h_seg, s_seg
    if k_used == 1:
        return False, h_in, s_in
    # One direction's moves in two legs, before and after the others: a, (b, c), a.
    for want in range(k_used, old):
        for o in range(2 * k_used if k_used == 3 else 2):
            if k_used == 3:
                a, b, c = used[o // 2], used[(o // 2 + 1 + o % 2) % 3], used[(o // 2 + 2 - o % 2) % 3]
            else:
                a, b, c = used[o], used[1 - o], -1
            turns = k_used + int(h_in != NO_HEADING and h_in != a) + int(h_out != NO_HEADING and a != h_out)
            if turns != want:
                continue
            total = count[a, j] - count[a, i]
            tries = min(total - 1, SPLIT_TRIES)
            for t in range(tries):
                split = 1 + (t * (total - 2)) // max(tries - 1, 1) if tries > 1 else total // 2
                at = 0
                for leg in range(4):
                    d = a if leg == 0 or leg == 3 else (b if leg == 1 else c)
                    if d < 0:
                        continue
                    moves_d = split if leg == 0 else (total - split if leg == 3 else count[d, j] - count[d, i])
                    for _ in range(moves_d):
                        seg[at] = d
                        at += 1
                ok, h_seg, s_seg = _fits(path, heading, slack, i, j, seg, j - i, h_in, s_in, first, moves, turn_ok,
                                         offset, step, room, start_room, goal_room, cap, goal_ok)
                if ok:
                    return True, h_seg, s_seg
    return False, h_in, s_in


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
    # count[d, i]: moves of direction d among heading[:i]; bends[i]: turns among heading[:i].
    count = np.zeros((8, n), dtype=np.int64)
    bends = np.zeros(n, dtype=np.int64)
    for i in range(n - 1):
        prefix[i + 1] = prefix[i] + step[heading[i]]
        for d in range(8):
            count[d, i + 1] = count[d, i]
        count[heading[i], i + 1] += 1
        bends[i + 1] = bends[i] + (1 if i > 0 and heading[i] != heading[i - 1] else 0)
    seg = np.empty(max(n, 1), dtype=np.int64)
    used = np.empty(8, dtype=np.int64)
    gain = np.empty(REORDER_WINDOW + 1, dtype=np.int64)
    legs = np.zeros(REORDER_WINDOW + 1, dtype=np.int64)
    out[0] = path[0]
    size = 1
    h_in = h0
    s_in = -start_room
    i = 0
    while i < n - 1:
        r0, c0 = path[i] // cols, path[i] % cols
        taken = False
        m = 0
        h_seg, s_seg = h_in, s_in
        for j in range(n - 1, i + 1, -1):
            r1, c1 = path[j] // cols, path[j] % cols
            adr, adc = abs(r1 - r0), abs(c1 - c0)
            octile = max(adr, adc) + (SQRT2 - 1.0) * min(adr, adc)
            if octile >= prefix[j] - prefix[i] - 1e-9:
                continue
            # Shorter: the straightest connections.
            m = max(adr, adc)
            n_diag = min(adr, adc)
            sr = (r1 > r0) - (r1 < r0)
            sc = (c1 > c0) - (c1 < c0)
            diag = dir_index[(sr + 1) * 3 + (sc + 1)]
            straight = dir_index[(sr + 1) * 3 + 1] if adr > adc else dir_index[4 + sc]
            for variant in range(3):
                if (n_diag == 0 or n_diag == m) and variant > 0:
                    break  # one straight line: the variants are the same
                for s_ in range(m):
                    seg[s_] = _segment_move(s_, m, n_diag, diag, straight, variant)
                taken, h_seg, s_seg = _fits(path, heading, slack, i, j, seg, m, h_in, s_in, size == 1, moves,
                                            turn_ok, offset, step, room, start_room, goal_room, cap, goal_ok)
                if taken:
                    break
            if taken:
                break
        if not taken:
            # As long: the same moves in another order, with fewer turns; the
            # parts that could save the most turns first.
            last = min(n - 1, i + REORDER_WINDOW)
            for j in range(i + 2, last + 1):
                gain[j - i] = -1
                k_used = 0
                for d in range(8):
                    if count[d, j] > count[d, i]:
                        k_used += 1
                if k_used > 3:
                    continue
                h_out = heading[j] if j < n - 1 else NO_HEADING
                old = bends[j] - bends[i + 1]
                old += int(h_in != NO_HEADING and h_in != heading[i]) + int(h_out != NO_HEADING and heading[j - 1] != h_out)
                gain[j - i] = old - (k_used - 1)
                legs[j - i] = k_used
            for k_used in (2, 3):
                for _ in range(REORDER_TRIES):
                    j = -1
                    for q in range(last, i + 1, -1):
                        if legs[q - i] == k_used and gain[q - i] > 0 and (j < 0 or gain[q - i] > gain[j - i]):
                            j = q
                    if j < 0:
                        break
                    gain[j - i] = -1
                    taken, h_seg, s_seg = _reordered(path, heading, slack, count, bends, i, j, seg, used, h_in, s_in,
                                                     size == 1, moves, turn_ok, offset, step, room, start_room,
                                                     goal_room, cap, goal_ok)
                    if taken:
                        m = j - i
                        break
                if taken:
                    break
        if taken:
            cell = path[i]
            for s_ in range(m):
                cell += offset[seg[s_]]
                out[size] = cell
                size += 1
            h_in, s_in = h_seg, s_seg
            i = j
        else:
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
