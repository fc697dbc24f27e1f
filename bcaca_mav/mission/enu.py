"""A mission's points in the map's local frame: metres east and north of the geo
origin, on the plane tangent to the Earth there (bcaca_mav.geo).

The builder works in this frame from the planned cells to the items. The grid
is flat here, a cell centre exactly where the grid puts it, so a turn, a leg's
length and its bearing are the map's own; latitude/longitude, and the
integers of degrees * 1e7 the items carry, are made once, by
:meth:`EnuPath.to_e7`. The same plane geometry (:func:`turn_deg`,
:func:`bearing_deg`) measures a mission's geodetic legs once each leg is put
into east/north metres at its own point (bcaca_mav.mission.build).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bcaca_mav.geo import GeoConfig, cell2enu, enu2geodetic_plane
from bcaca_mav.mission.coords import deg_to_e7
from bcaca_mav.mission.obstacles import xy_cell


def turn_deg(east_in_m, north_in_m, east_out_m, north_out_m) -> np.ndarray:
    """The turn from the direction flown in to the direction flown out, degrees
    (0 = straight on, 180 = straight back); vectorised over matching arrays."""
    e_in, n_in = np.asarray(east_in_m, dtype=float), np.asarray(north_in_m, dtype=float)
    e_out, n_out = np.asarray(east_out_m, dtype=float), np.asarray(north_out_m, dtype=float)
    if np.any(np.hypot(e_in, n_in) == 0) or np.any(np.hypot(e_out, n_out) == 0):
        raise ValueError("a polyline with two equal consecutive points has no turn angle there")
    cross = e_in * n_out - n_in * e_out
    dot = e_in * e_out + n_in * n_out
    return np.degrees(np.abs(np.arctan2(cross, dot)))


def bearing_deg(east_m, north_m) -> np.ndarray:
    """Compass bearing of a direction (0 = north, clockwise), degrees in [0, 360)."""
    return np.degrees(np.arctan2(east_m, north_m)) % 360.0


@dataclass(frozen=True, eq=False)
class EnuPath:
    """Points in order, (east_m, north_m) from ``geo``'s origin point, read-only
    arrays of one shape (n,)."""

    east_m: np.ndarray
    north_m: np.ndarray
    geo: GeoConfig

    def __post_init__(self) -> None:
        east = np.array(self.east_m, dtype=float).reshape(-1)
        north = np.array(self.north_m, dtype=float).reshape(-1)
        if east.shape != north.shape:
            raise ValueError(f"east_m and north_m differ in length: {east.size} and {north.size}")
        east.setflags(write=False)
        north.setflags(write=False)
        object.__setattr__(self, "east_m", east)
        object.__setattr__(self, "north_m", north)

    @classmethod
    def from_cells(cls, cells, geo: GeoConfig, shape: tuple[int, int]) -> EnuPath:
        """Cell centres (row, col), or fractional positions, of a grid of ``shape``."""
        rows, cols = np.asarray(cells, dtype=float).reshape(-1, 2).T
        return cls(*cell2enu(rows, cols, geo, shape), geo=geo)

    @classmethod
    def from_map_xy(cls, xy, geo: GeoConfig, shape: tuple[int, int]) -> EnuPath:
        """Points in map metres (bcaca_mav.mission.obstacles), where tracks are predicted."""
        return cls.from_cells(xy_cell(np.asarray(xy, dtype=float), geo.cell_size_m), geo, shape)

    def __len__(self) -> int:
        return int(self.east_m.size)

    def then(self, other: EnuPath) -> EnuPath:
        """These points followed by ``other``'s (of the same origin)."""
        if other.geo != self.geo:
            raise ValueError("the two paths are in the frames of different origins")
        return EnuPath(np.concatenate([self.east_m, other.east_m]),
                       np.concatenate([self.north_m, other.north_m]), geo=self.geo)

    def legs_m(self) -> tuple[np.ndarray, np.ndarray]:
        """Each leg as (east_m, north_m), shape (n - 1,)."""
        return np.diff(self.east_m), np.diff(self.north_m)

    def leg_lengths_m(self) -> np.ndarray:
        return np.hypot(*self.legs_m())

    def leg_bearings_deg(self) -> np.ndarray:
        return bearing_deg(*self.legs_m())

    def turn_angles_deg(self) -> np.ndarray:
        """The turn at each inner point, degrees, shape (n - 2,)."""
        if len(self) < 3:
            return np.zeros(0)
        e, n = self.legs_m()
        return turn_deg(e[:-1], n[:-1], e[1:], n[1:])

    def to_e7(self) -> tuple[np.ndarray, np.ndarray]:
        """(lat, lon) as int64 degrees * 1e7, rounded, as MISSION_ITEM_INT carries them."""
        lat, lon, _ = enu2geodetic_plane(self.east_m, self.north_m, self.geo)
        return deg_to_e7(lat, lon)

