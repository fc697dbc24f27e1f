"""Any-angle legs: a grid path's staircases replaced by straight legs over free space.

String pulling along the planned path: from each kept cell, the leg goes to
the furthest later cell of the path that it can see, a straight line that
keeps the clearance margin from every obstacle and from the map's edge
(:class:`bcaca_mav.mission.obstacles.MapObstacles`). Points that end up in a
straight line with their neighbours are dropped, so that among legs of equal
length the one with fewer turns is kept. The result is never longer than the
grid path (each leg is a shortcut of the cells it replaces) and has at most
as many turns as its grid turn points.

Smoothing changes the turns; the builder checks the turn limit and the room
of each turn again on the smoothed legs, and keeps the planned waypoints when
the smoothed ones do not pass.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from bcaca_mav.grid import Cell
from bcaca_mav.mission.obstacles import MapObstacles, cell_xy


def smooth_path(path: Sequence[Cell], obstacles: MapObstacles) -> tuple[Cell, ...]:
    """The start, the kept turn cells and the goal of ``path`` after string pulling."""
    cells = [tuple(map(int, c)) for c in path]
    if len(cells) <= 2:
        return tuple(cells)  # type: ignore[arg-type]
    xy = cell_xy(cells, obstacles.cell_size_m)
    kept = [0]
    i = 0
    while i < len(cells) - 1:
        j = i + 1
        # Forward while the leg from i still sees the next cell: the path is
        # continuous, so the first cell it cannot see ends the shortcut.
        while j + 1 < len(cells) and obstacles.segment_clear(xy[i], xy[j + 1]):
            j += 1
        kept.append(j)
        i = j
    return tuple(cells[k] for k in drop_collinear(xy, kept))  # type: ignore[misc]


def drop_collinear(xy: np.ndarray, kept: list[int]) -> list[int]:
    """``kept`` without the indices whose point lies on the line between its neighbours."""
    out = [kept[0]]
    for k, nxt in zip(kept[1:], kept[2:]):
        a, b, c = xy[out[-1]], xy[k], xy[nxt]
        cross = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])
        dot = (b[0] - a[0]) * (c[0] - b[0]) + (b[1] - a[1]) * (c[1] - b[1])
        if abs(cross) > 1e-9 * max(1.0, abs(dot)) or dot <= 0:
            out.append(k)
    out.append(kept[-1])
    return out
