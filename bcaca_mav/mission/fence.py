"""Obstacles -> geofence polygons.

Each 4-connected region of obstacle cells becomes one exclusion polygon: its
outline, traced along cell edges with collinear corners merged, so a wall of
forty cells costs four vertices, not 160. A region that encloses free cells (a
ring around a courtyard) cannot be one simple polygon without excluding the
courtyard too, so such a region is instead cut into rectangles (each row's
runs of cells, stacked while the run below spans the same columns). The map's
outer boundary is the inclusion polygon.

Outlines are traced with the region on the right-hand side and, where two of
its cells touch only at a corner, turning right first: that keeps cells that
meet diagonally apart, which is what 4-connectivity means, and makes every
outline a simple closed ring (it may touch itself at such a corner point).

Vertices are cell corners in "corner coordinates" (row, col): (r, c) is the
top-left corner of cell (r, c), so a map of R x C cells spans (0, 0)..(R, C).
"""

from __future__ import annotations

import logging
from collections import deque

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from bcaca_mav.geo import GeoConfig, cell2geodetic
from bcaca_mav.grid import GridMap
from bcaca_mav.mission.coords import deg_to_e7
from bcaca_mav.mission.items import MissionItem

log = logging.getLogger(__name__)

Corner = tuple[int, int]
Ring = tuple[Corner, ...]

# Unit steps (d_row, d_col) in clockwise order on screen (row grows downwards):
# east, south, west, north. Turning right is +1, left is -1.
_STEPS = ((0, 1), (1, 0), (0, -1), (-1, 0))


def obstacle_components(blocked: np.ndarray) -> list[np.ndarray]:
    """4-connected components of ``blocked`` (bool (rows, cols)), each as a bool mask."""
    rows, cols = blocked.shape
    label = np.full(blocked.shape, -1, dtype=np.int64)
    masks: list[np.ndarray] = []
    for r0, c0 in zip(*np.nonzero(blocked)):
        if label[r0, c0] >= 0:
            continue
        k = len(masks)
        mask = np.zeros(blocked.shape, dtype=bool)
        label[r0, c0] = k
        queue = deque([(int(r0), int(c0))])
        while queue:
            r, c = queue.popleft()
            mask[r, c] = True
            for dr, dc in _STEPS:
                rr, cc = r + dr, c + dc
                if 0 <= rr < rows and 0 <= cc < cols and blocked[rr, cc] and label[rr, cc] < 0:
                    label[rr, cc] = k
                    queue.append((rr, cc))
        masks.append(mask)
    return masks


def trace_outlines(mask: np.ndarray) -> list[Ring]:
    """Every closed boundary of the cells in ``mask``: the outer outline and one
    ring per enclosed hole, each with collinear corners merged."""
    rows, cols = mask.shape
    padded = np.zeros((rows + 2, cols + 2), dtype=bool)
    padded[1:-1, 1:-1] = mask
    # Directed boundary edges, clockwise around each cell (the cell on the right).
    out: dict[Corner, list[int]] = {}
    for r, c in zip(*np.nonzero(mask)):
        r, c = int(r), int(c)
        p = padded[r:r + 3, c:c + 3]  # p[1, 1] is the cell itself
        if not p[0, 1]:
            out.setdefault((r, c), []).append(0)          # top edge, eastwards
        if not p[1, 2]:
            out.setdefault((r, c + 1), []).append(1)      # right edge, southwards
        if not p[2, 1]:
            out.setdefault((r + 1, c + 1), []).append(2)  # bottom edge, westwards
        if not p[1, 0]:
            out.setdefault((r + 1, c), []).append(3)      # left edge, northwards
    rings: list[Ring] = []
    while out:
        start = min(out)
        first = out[start][0]
        vertex, heading = start, first
        corners: list[Corner] = []
        while True:
            out[vertex].remove(heading)
            if not out[vertex]:
                del out[vertex]
            dr, dc = _STEPS[heading]
            vertex = (vertex[0] + dr, vertex[1] + dc)
            choices = out.get(vertex, [])
            if vertex == start:
                # The first edge is used up but still closes the ring if the
                # turn rule would take it from here.
                choices = [*choices, first]
            nxt = _next_heading(heading, choices)
            if nxt != heading:
                corners.append(vertex)
            if vertex == start and nxt == first:
                break
            heading = nxt
        rings.append(_rotate_to_min(corners))
    return rings


def _next_heading(heading: int, choices: list[int]) -> int:
    for turn in (1, 0, 3):  # right, straight, left
        h = (heading + turn) % 4
        if h in choices:
            return h
    raise AssertionError("a boundary edge chain broke off; the edge set is not closed")


def _rotate_to_min(corners: list[Corner]) -> Ring:
    i = corners.index(min(corners))
    return tuple(corners[i:] + corners[:i])


def background_holes(mask: np.ndarray) -> int:
    """How many 8-connected regions of cells outside ``mask`` it encloses."""
    rows, cols = mask.shape
    padded = np.zeros((rows + 2, cols + 2), dtype=bool)
    padded[1:-1, 1:-1] = mask
    seen = padded.copy()
    regions = 0
    for r0, c0 in zip(*np.nonzero(~padded)):
        if seen[r0, c0]:
            continue
        regions += 1
        seen[r0, c0] = True
        queue = deque([(int(r0), int(c0))])
        while queue:
            r, c = queue.popleft()
            for dr in (-1, 0, 1):
                for dc in (-1, 0, 1):
                    rr, cc = r + dr, c + dc
                    if 0 <= rr < rows + 2 and 0 <= cc < cols + 2 and not seen[rr, cc]:
                        seen[rr, cc] = True
                        queue.append((rr, cc))
    return regions - 1  # the region around the padded border is the outside


def rectangles(mask: np.ndarray) -> list[Ring]:
    """The cells of ``mask`` as rectangles: runs of each row, stacked downwards
    while the next row has a run over exactly the same columns."""
    rows, _ = mask.shape
    open_runs: dict[tuple[int, int], int] = {}  # (col0, col1) -> first row
    done: list[tuple[int, int, int, int]] = []
    for r in range(rows + 1):
        runs = set(_runs(mask[r])) if r < rows else set()
        for run in list(open_runs):
            if run not in runs:
                done.append((open_runs.pop(run), r, *run))
        for run in runs:
            open_runs.setdefault(run, r)
    done.sort()
    return [((r0, c0), (r0, c1), (r1, c1), (r1, c0)) for r0, r1, c0, c1 in done]


def _runs(row: np.ndarray) -> list[tuple[int, int]]:
    padded = np.concatenate(([False], row, [False])).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2])]


def obstacle_polygons(free: np.ndarray) -> list[Ring]:
    """Exclusion polygons, in corner coordinates, covering exactly the obstacle
    cells of ``free`` (bool (rows, cols), True = free): one outline per
    4-connected region, rectangles for a region that encloses free cells."""
    polygons: list[Ring] = []
    for mask in obstacle_components(~np.asarray(free, dtype=bool)):
        rings = trace_outlines(mask)
        if len(rings) == 1:
            polygons.append(rings[0])
        else:
            polygons.extend(rectangles(mask))
    return polygons


def boundary_polygon(shape: tuple[int, int]) -> Ring:
    """The map's outer edge, in corner coordinates."""
    rows, cols = shape
    return ((0, 0), (0, cols), (rows, cols), (rows, 0))


def corners2geodetic(ring: Ring, geo: GeoConfig, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Corner coordinates -> (lat_deg, lon_deg) arrays. Corner (r, c) lies half a
    cell up and left of the centre of cell (r, c)."""
    pts = np.asarray(ring, dtype=float)
    return cell2geodetic(pts[:, 0] - 0.5, pts[:, 1] - 0.5, geo, shape)


def polygon_items(ring: Ring, geo: GeoConfig, shape: tuple[int, int], *, inclusion: bool) -> list[MissionItem]:
    """One fence polygon as MAVLink vertex items (vertex count in param1, frame GLOBAL)."""
    lat, lon = corners2geodetic(ring, geo, shape)
    x, y = deg_to_e7(lat, lon)
    command = (mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION if inclusion
               else mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
    return [MissionItem(command=command, frame=mavlink.MAV_FRAME_GLOBAL, param1=float(len(ring)),
                        x=int(xi), y=int(yi)) for xi, yi in zip(x, y)]


def fence_items(grid: GridMap, geo: GeoConfig) -> tuple[MissionItem, ...]:
    """The inclusion polygon of the map's boundary, then one exclusion polygon per obstacle region."""
    items = polygon_items(boundary_polygon(grid.shape), geo, grid.shape, inclusion=True)
    polygons = obstacle_polygons(grid.free)
    for ring in polygons:
        items.extend(polygon_items(ring, geo, grid.shape, inclusion=False))
    log.info("geofence: 1 inclusion polygon, %d exclusion polygons, %d vertices",
             len(polygons), len(items))
    return tuple(items)
