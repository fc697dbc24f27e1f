"""The room rules of moves.py (``leg_room_violation``) as a state a walk carries
move by move, for the compiled walks (the colony's ants and its shortcuts).

The state after a move is the heading and the leg's *slack*: the length of the
current straight leg less the room its first turn (or the start) asks of it.
A turn of s steps at the end of the leg is allowed when the slack holds
room(s); the new leg then starts with slack step - room(s). The goal is
reached when the slack holds the goal's room and the heading is one the goal
allows. At the start (the path's first cell) the first leg owes the start's
room, and a vehicle with no start room turns on the spot for free.

More slack never allows less, so a walk state (cell, heading, slack) is
dominated by the same cell and heading with more slack: the colony's dead
marks hold for every slack at or below the one they were learned at, and a
loop may be cut only where the earlier visit had at least the slack of the
later one. Above ``cap`` every rule holds, so slack is clipped there and
states past it are the same. Without room rules every slack is 0 = cap.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from bcaca_mav.planning.moves import DIR_COL, DIR_ROW, NO_HEADING, STEP_LENGTH, MoveRules

#: slack tolerance, as in moves.leg_room_violation.
EPS = 1e-9


@dataclass(frozen=True)
class LegRoom:
    """The room rules as arrays for the compiled walks.

    room: float (5,), the room a turn of s steps needs (room[0] = 0);
    start_room, goal_room: the start's and the goal's room; cap: the slack past
    which every rule holds; goal_ok: bool (8,), the headings the goal may be
    reached with; offset: a constant that makes every reachable slack + offset
    positive (dead marks are stored that way, 0 meaning none); approach: int
    (8,), the fewest moves of heading g the last leg into the goal can have
    (it holds the goal's room and at least the least room its own start asks)."""

    room: np.ndarray
    start_room: float
    goal_room: float
    cap: float
    goal_ok: np.ndarray
    offset: float
    approach: np.ndarray

    @classmethod
    def of(cls, rules: MoveRules) -> LegRoom:
        room = np.array([rules.room(s) for s in range(5)], dtype=float)
        finite = [float(v) for v in [*room, rules.goal_room_cells] if math.isfinite(v)]
        goal_ok = np.ones(8, dtype=np.bool_)
        if rules.goal_headings is not None:
            goal_ok[:] = False
            goal_ok[list(rules.goal_headings)] = True
        start_room = float(rules.start_room_cells)
        lowest = max([v for v in [*room, start_room] if math.isfinite(v)], default=0.0)
        # The last leg starts at a turn or at the start: it owes the least of their rooms.
        owed = min(float(v) for v in [*room[1:], start_room])
        last_leg = rules.goal_room_cells + (owed if math.isfinite(owed) else 0.0)
        approach = np.array([max(1, math.ceil(last_leg / s - EPS)) for s in STEP_LENGTH], dtype=np.int64)
        return cls(
            room=room,
            start_room=start_room,
            goal_room=float(rules.goal_room_cells),
            cap=max(finite, default=0.0),
            goal_ok=goal_ok,
            offset=lowest + 2.0,
            approach=approach,
        )

    @property
    def plain_goal(self) -> bool:
        """No room or heading rule at the goal: the bound to go is the octile distance."""
        return self.goal_room <= 0.0 and bool(self.goal_ok.all()) and bool((self.approach == 1).all())

    @property
    def start_slack(self) -> float:
        """The slack at the start cell, for the dominance comparisons: a walk back
        at the start is no worse off than at any slack at or below this one."""
        return -self.start_room


@numba.njit(cache=True)
def turn_size(h, k):  # pragma: no cover - compiled
    """Heading change from h to move k in 45-degree steps; 0 from NO_HEADING."""
    if h == NO_HEADING:
        return 0
    d = abs(h - k) % 8
    return min(d, 8 - d)


@numba.njit(cache=True)
def advance(h, slack, at_start, k, room, start_room, cap, step):  # pragma: no cover - compiled
    """(allowed, slack after) for move k from heading h with this slack; at_start:
    the walk stands on the path's first cell. The turn limit is not checked here."""
    s = turn_size(h, k)
    if at_start:
        if s > 0 and start_room > 0.0:
            return False, 0.0
        ns = step[k] - start_room
    elif s == 0:
        ns = slack + step[k]
    else:
        if slack < room[s] - EPS:
            return False, 0.0
        ns = step[k] - room[s]
    if ns > cap:
        ns = cap
    return True, ns


@numba.njit(cache=True)
def arrives(k, slack, goal_room, goal_ok):  # pragma: no cover - compiled
    """Whether a walk that entered the goal with move k and this slack ends there."""
    return goal_ok[k] and slack >= goal_room - EPS


@numba.njit(cache=True)
def octile(dr, dc):  # pragma: no cover - compiled
    dr, dc = abs(dr), abs(dc)
    return max(dr, dc) + (math.sqrt(2.0) - 1.0) * min(dr, dc)


@numba.njit(cache=True)
def to_go_bound(row, col, k, slack, goal_row, goal_col, goal_room, goal_ok, approach, step):  # pragma: no cover
    """A lower bound on the length still to go from (row, col) entered with move
    k at this slack, obstacles ignored: a closed formula of the goal's position
    and the room rules, like the octile distance it replaces (not a search).
    The path ends with a straight leg of an allowed heading g and at least
    approach[g] moves, so it passes the point approach[g] moves before the
    goal on that line, unless it already flies that last leg with enough
    slack. Without room rules and goal headings it is the octile distance."""
    dr, dc = goal_row - row, goal_col - col
    if goal_ok[k]:
        # On the goal's line of heading k, n moves before it?
        n = max(abs(dr), abs(dc))
        if n > 0 and dr == n * DIR_ROW[k] and dc == n * DIR_COL[k] and slack + n * step[k] >= goal_room - EPS:
            return octile(dr, dc)
    best = np.inf
    for g in range(8):
        if goal_ok[g]:
            m = approach[g]
            v = octile(dr - m * DIR_ROW[g], dc - m * DIR_COL[g]) + m * step[g]
            if v < best:
                best = v
    return best
