"""The map's obstacles as geometry, for line-of-sight and clearance checks.

Coordinates are map metres: x = col * cell_size_m, y = row * cell_size_m, so
that a cell centre is at whole multiples of the cell size and the cell is the
square of side cell_size_m around it (rows grow downwards; the mirror image of
east/north, which changes no distance). The geodetic placement of the map
(origin, rotation) is a rigid motion of this plane, so distances measured here
are the distances on the ground (to the flat-map accuracy of bcaca_mav.geo).

Shapely (GEOS) does the geometry: obstacle cells merge into polygons, the
outside of the map is one more obstacle, and the region a track may not enter
is their buffer by the clearance margin.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.geometry import LineString, Point, box
from shapely.geometry.base import BaseGeometry

from bcaca_mav.grid import GridMap


def cell_xy(cells, cell_size_m: float) -> np.ndarray:
    """(row, col) cells (or fractional positions) -> (n, 2) map metres (x, y)."""
    arr = np.asarray(cells, dtype=float).reshape(-1, 2)
    return np.column_stack([arr[:, 1], arr[:, 0]]) * cell_size_m


def xy_cell(xy: np.ndarray, cell_size_m: float) -> np.ndarray:
    """(n, 2) map metres -> (n, 2) fractional (row, col)."""
    arr = np.asarray(xy, dtype=float).reshape(-1, 2) / cell_size_m
    return np.column_stack([arr[:, 1], arr[:, 0]])


@dataclass(frozen=True)
class MapObstacles:
    """Obstacles and the map's outline of one grid, with a clearance margin.

    ``blocked`` is the obstacles (the outside of the map included) grown by
    ``margin_m``: a geometry that does not touch it keeps at least the margin
    from every obstacle and from the map's edge."""

    cell_size_m: float
    margin_m: float
    obstacles: BaseGeometry
    outline: BaseGeometry
    blocked: BaseGeometry = field(repr=False)

    @classmethod
    def from_grid(cls, grid: GridMap, cell_size_m: float, margin_m: float) -> MapObstacles:
        s = cell_size_m
        rows, cols = grid.shape
        boxes = []
        blocked = ~np.asarray(grid.free, dtype=bool)
        for r in range(rows):
            # Runs of obstacle cells along the row: one box each.
            line = np.concatenate(([False], blocked[r], [False])).astype(np.int8)
            edges = np.flatnonzero(np.diff(line))
            for c0, c1 in zip(edges[::2], edges[1::2]):
                boxes.append(box((c0 - 0.5) * s, (r - 0.5) * s, (c1 - 0.5) * s, (r + 0.5) * s))
        obstacles = shapely.unary_union(boxes) if boxes else shapely.GeometryCollection()
        outline = box(-0.5 * s, -0.5 * s, (cols - 0.5) * s, (rows - 0.5) * s)
        far = max(rows, cols) * s + 10.0 * (margin_m + s)
        outside = outline.buffer(far, join_style="mitre").difference(outline)
        forbidden = shapely.unary_union([obstacles, outside])
        # A hair under the margin: a leg exactly at the margin (a corridor's centre
        # line with the margin half its width) is clear, not touching.
        grown = forbidden.buffer(margin_m - 1e-6, quad_segs=8) if margin_m > 1e-6 else forbidden
        shapely.prepare(grown)
        return cls(cell_size_m=s, margin_m=margin_m, obstacles=obstacles, outline=outline, blocked=grown)

    def clear(self, geometry: BaseGeometry) -> bool:
        """Whether the geometry keeps the margin from every obstacle and the edge
        (touching the margin's boundary exactly counts as clear)."""
        return not self.blocked.intersects(geometry)

    def segment_clear(self, a_xy, b_xy) -> bool:
        return self.clear(LineString([tuple(a_xy), tuple(b_xy)]))

    def clearance_m(self, geometry: BaseGeometry) -> float:
        """The distance from the geometry to the nearest obstacle or the map's edge
        (0 when it touches or crosses one)."""
        if not self.outline.contains(geometry):
            return 0.0
        edge = self.outline.exterior.distance(geometry)
        if self.obstacles.is_empty:
            return float(edge)
        return float(min(edge, self.obstacles.distance(geometry)))

    def first_conflict_m(self, line: LineString) -> float | None:
        """How far along ``line`` it first comes closer than the margin (or leaves
        the map); None when it keeps clear."""
        if self.clear(line):
            return None
        inside = self.blocked.intersection(line)
        parts = getattr(inside, "geoms", [inside])
        distances = [line.project(Point(p)) for g in parts for p in g.coords]
        return float(min(distances)) if distances else 0.0
