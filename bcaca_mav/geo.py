"""Grid cells <-> local east/north metres <-> WGS84 latitude/longitude.

Units: metres and degrees throughout; latitude/longitude are WGS84 geodetic,
altitudes metres above mean sea level (the ellipsoid height pymap3d works in;
the difference does not matter at map scale). Functions follow pymap3d's
naming, ``<from>2<to>``, and are vectorised: row/col/east/north/lat/lon may be
numbers or numpy arrays of one shape, and the results have that shape.

The model: the grid is a flat sheet of square cells lying on the plane tangent
to the Earth at the geo origin (east/north/up with up = 0 at the origin's
altitude). Cell (row, col) has its centre at (col + 0.5, row + 0.5) cell sizes
from the grid's top-left outer corner, col growing to the right and row growing
downwards ("south" before rotation). The origin point (``GeoConfig.origin_*``)
is the point of the grid named by ``origin_at``: one of the four outer corners
or the centre. ``rotation_deg`` turns the grid's "up" (row 0 side) clockwise
from true north. Fractional rows/cols are points inside cells, so the top-left
corner of cell (r, c) is ``cell2enu(r - 0.5, c - 0.5, ...)``.

The geodesy itself is pymap3d's (enu2geodetic / geodetic2enu). A cell centre
survives cell -> lat/lon -> cell exactly for maps up to tens of kilometres
across; the tests check 10 km.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymap3d

from bcaca_mav.errors import ConfigError

ORIGIN_CORNERS = ("top-left", "top-right", "bottom-left", "bottom-right", "center")


@dataclass(frozen=True)
class GeoConfig:
    """Where the grid lies on Earth. origin_* is the point named by origin_at
    (a corner of the map's outer edge, or its centre); rotation_deg turns the
    grid's "up" (row 0 side) clockwise from true north."""

    origin_lat_deg: float
    origin_lon_deg: float
    origin_alt_m: float
    origin_at: str = "top-left"
    cell_size_m: float = 10.0
    rotation_deg: float = 0.0

#: Above this extent (metres, the map's diagonal) the flat-sheet model starts to
#: bend noticeably away from the ellipsoid; the builder logs a warning.
FLAT_MAP_LIMIT_M = 10_000.0


def check_geo(geo: GeoConfig, shape: tuple[int, int]) -> None:
    """Raise ConfigError unless ``geo`` and the grid ``shape`` (rows, cols) are usable."""
    rows, cols = shape
    if rows <= 0 or cols <= 0:
        raise ConfigError(f"geo: the grid shape must be positive (rows, cols), got {shape}")
    if not (math.isfinite(geo.origin_lat_deg) and -90.0 <= geo.origin_lat_deg <= 90.0):
        raise ConfigError(f"geo.origin.lat_deg must be in [-90, 90], got {geo.origin_lat_deg!r}")
    if not (math.isfinite(geo.origin_lon_deg) and -180.0 <= geo.origin_lon_deg <= 180.0):
        raise ConfigError(f"geo.origin.lon_deg must be in [-180, 180], got {geo.origin_lon_deg!r}")
    if not math.isfinite(geo.origin_alt_m):
        raise ConfigError(f"geo.origin.alt_m must be a finite number, got {geo.origin_alt_m!r}")
    if not (math.isfinite(geo.cell_size_m) and geo.cell_size_m > 0):
        raise ConfigError(f"geo.cell_size_m must be > 0, got {geo.cell_size_m!r}")
    if not math.isfinite(geo.rotation_deg):
        raise ConfigError(f"geo.rotation_deg must be a finite number, got {geo.rotation_deg!r}")
    if geo.origin_at not in ORIGIN_CORNERS:
        raise ConfigError(f"geo.origin_at must be one of {', '.join(ORIGIN_CORNERS)}, "
                          f"got {geo.origin_at!r}")


def map_extent_m(geo: GeoConfig, shape: tuple[int, int]) -> float:
    """The map's diagonal in metres."""
    return geo.cell_size_m * math.hypot(*shape)


def _origin_offset(geo: GeoConfig, shape: tuple[int, int]) -> tuple[float, float]:
    """Where the origin point is, in cells from the top-left outer corner: (down, right)."""
    rows, cols = shape
    return {
        "top-left": (0.0, 0.0),
        "top-right": (0.0, float(cols)),
        "bottom-left": (float(rows), 0.0),
        "bottom-right": (float(rows), float(cols)),
        "center": (rows / 2.0, cols / 2.0),
    }[geo.origin_at]


def cell2enu(row, col, geo: GeoConfig, shape: tuple[int, int]):
    """Cell centre(s) -> (east_m, north_m) from the geo origin point."""
    check_geo(geo, shape)
    down0, right0 = _origin_offset(geo, shape)
    s = geo.cell_size_m
    right = (np.asarray(col, dtype=float) + 0.5 - right0) * s
    up = -(np.asarray(row, dtype=float) + 0.5 - down0) * s
    th = math.radians(geo.rotation_deg)
    # The grid's up axis points to bearing th, its right axis to bearing th + 90.
    east = right * math.cos(th) + up * math.sin(th)
    north = -right * math.sin(th) + up * math.cos(th)
    return east, north


def enu2cell(east, north, geo: GeoConfig, shape: tuple[int, int], *, fractional: bool = False):
    """(east_m, north_m) from the geo origin -> (row, col) of the cell containing
    the point, as int arrays (or, with ``fractional``, the float position whose
    cell centre is at whole numbers). Points off the map give rows/cols outside
    0..rows-1 / 0..cols-1; the caller decides whether that is an error."""
    check_geo(geo, shape)
    down0, right0 = _origin_offset(geo, shape)
    s = geo.cell_size_m
    e = np.asarray(east, dtype=float)
    n = np.asarray(north, dtype=float)
    th = math.radians(geo.rotation_deg)
    right = e * math.cos(th) - n * math.sin(th)
    up = e * math.sin(th) + n * math.cos(th)
    row_f = down0 - up / s - 0.5
    col_f = right0 + right / s - 0.5
    if fractional:
        return row_f, col_f
    # The centre is at a whole number, so the cell is the nearest whole number.
    return np.floor(row_f + 0.5).astype(np.int64), np.floor(col_f + 0.5).astype(np.int64)


def enu2geodetic_plane(east, north, geo: GeoConfig):
    """Points of the tangent plane at the geo origin (up = 0) -> (lat_deg, lon_deg, alt_m)."""
    e = np.asarray(east, dtype=float)
    n = np.asarray(north, dtype=float)
    lat, lon, alt = pymap3d.enu2geodetic(e, n, np.zeros_like(e), geo.origin_lat_deg,
                                         geo.origin_lon_deg, geo.origin_alt_m)
    return np.asarray(lat, dtype=float), _wrap_lon(np.asarray(lon, dtype=float)), np.asarray(alt, dtype=float)


def cell2geodetic(row, col, geo: GeoConfig, shape: tuple[int, int]):
    """Cell centre(s) -> (lat_deg, lon_deg)."""
    east, north = cell2enu(row, col, geo, shape)
    lat, lon, _ = enu2geodetic_plane(east, north, geo)
    return lat, lon


def geodetic2enu_plane(lat, lon, geo: GeoConfig):
    """(lat_deg, lon_deg) -> (east_m, north_m) of the point of the origin's
    tangent plane straight above or below it.

    A lat/lon has no height of its own here; taking the origin's altitude
    would put it below the plane (which rises away from the origin, 7.8 m at
    10 km) and shift east/north by about a centimetre at 10 km. One correction
    step with the plane's height at the first estimate removes that.
    """
    lat = _check_lat(lat)
    lon = _check_lon(lon)
    h0 = np.full(np.shape(lat), geo.origin_alt_m, dtype=float)
    args = (geo.origin_lat_deg, geo.origin_lon_deg, geo.origin_alt_m)
    e, n, _ = pymap3d.geodetic2enu(lat, lon, h0, *args)
    _, _, h_plane = pymap3d.enu2geodetic(e, n, np.zeros_like(np.asarray(e, dtype=float)), *args)
    e, n, _ = pymap3d.geodetic2enu(lat, lon, h_plane, *args)
    return np.asarray(e, dtype=float), np.asarray(n, dtype=float)


def geodetic2cell(lat, lon, geo: GeoConfig, shape: tuple[int, int], *, fractional: bool = False):
    """(lat_deg, lon_deg) -> (row, col) of the containing cell (see enu2cell)."""
    east, north = geodetic2enu_plane(lat, lon, geo)
    return enu2cell(east, north, geo, shape, fractional=fractional)


def _check_range(values, lo: float, hi: float, name: str) -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    ok = np.isfinite(arr) & (arr >= lo) & (arr <= hi)
    if not np.all(ok):
        raise ValueError(f"{lo:g} <= {name} <= {hi:g} degrees, got {arr[~ok].flat[0]!r}")
    return arr


def _check_lat(lat) -> np.ndarray:
    return _check_range(lat, -90.0, 90.0, "latitude")


def _check_lon(lon) -> np.ndarray:
    return _check_range(lon, -180.0, 180.0, "longitude")


def _wrap_lon(lon: np.ndarray) -> np.ndarray:
    # A map near the antimeridian gives longitudes past 180; keep the MAVLink range.
    return (lon + 180.0) % 360.0 - 180.0


def leg_enu(lat_from, lon_from, lat_to, lon_to, alt_m: float = 0.0):
    """The leg from one point to another, both at altitude ``alt_m``, as
    (east_m, north_m) in the tangent plane at the leg's start. Vectorised over
    matching arrays. (The altitude matters a little: east and north scale
    differently with height, 1e-5 degrees in a leg's direction at 600 m.)"""
    lat_from = _check_lat(lat_from)
    lon_from = _check_lon(lon_from)
    lat_to = _check_lat(lat_to)
    lon_to = _check_lon(lon_to)
    h = np.full(np.broadcast(lat_from, lat_to).shape, float(alt_m))
    e, n, _ = pymap3d.geodetic2enu(lat_to, lon_to, h, lat_from, lon_from, h)
    return np.asarray(e, dtype=float), np.asarray(n, dtype=float)
