"""Georeferenced maps: GeoTIFF rasters and GeoJSON polygons become a grid placed on Earth.

rasterio reads a raster and its placement (CRS and affine transform), pyproj
projects between the map's CRS and WGS84, shapely holds the polygons and
rasterio.features burns them onto the grid. These are the ``geo`` extra
(``pip install 'bcaca-mav[geo]'``); nothing here is imported unless a mission
file asks for such a map.

The placement becomes the flat-sheet model of ``bcaca_mav.geo`` (a
``GeoConfig`` with its origin at the map's centre), fitted there: cell size and
rotation are measured along the grid's own axes on the WGS84 ellipsoid. The
fit is then checked against the CRS at the map's corners and edge midpoints,
and a map the model cannot place within a tenth of a cell is refused, rather
than flown a few metres off.

Units: metres and degrees. Heights in a height raster are metres above mean
sea level (a DSM: ground plus buildings and trees).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bcaca_mav.errors import ConfigError, shown
from bcaca_mav.geo import GeoConfig

#: The largest distance between where the CRS puts a cell and where the fitted
#: flat-sheet model puts it, as a share of a cell, before the map is refused.
MAX_PLACEMENT_ERROR_CELLS = 0.1
#: Cells and bytes a raster may have before it is refused (a 16384 x 16384 grid).
MAX_RASTER_CELLS = 16384 * 16384


def _require_geo_extra(what: str):
    try:
        import pyproj
        import rasterio
        import rasterio.features
        import shapely
    except ImportError as exc:
        raise ConfigError(f"{what} needs the geo extra ({exc.name} is missing): pip install 'bcaca-mav[geo]'") from None
    return rasterio, pyproj, shapely


@dataclass(frozen=True, eq=False)
class GeoGrid:
    """A raster's cells and where they are.

    ``values``: float64 array (rows, cols), NaN where the raster has no data;
    ``crs``: the pyproj CRS of the map; ``transform``: the affine transform from
    (col, row) pixel corners to CRS coordinates (rasterio's convention);
    ``source``: what to name in messages.
    """

    values: np.ndarray
    crs: Any
    transform: Any
    source: str

    @property
    def shape(self) -> tuple[int, int]:
        return self.values.shape  # type: ignore[return-value]


def read_geotiff(path: Path, source: str) -> GeoGrid:
    """Band 1 of a GeoTIFF, its no-data cells as NaN, its CRS and transform."""
    rasterio, pyproj, _ = _require_geo_extra(source)
    from rasterio.errors import RasterioError

    try:
        with rasterio.open(path) as ds:
            if ds.count < 1:
                raise ConfigError(f"{source}: the raster has no band")
            if ds.width * ds.height > MAX_RASTER_CELLS:
                raise ConfigError(f"{source}: {ds.height} x {ds.width} cells is more than {MAX_RASTER_CELLS} cells")
            if ds.crs is None:
                raise ConfigError(
                    f"{source}: the raster has no CRS, so it cannot be placed on Earth; "
                    "give it one (e.g. gdal_edit.py -a_srs EPSG:32755)"
                )
            band = ds.read(1, masked=True)
            crs = pyproj.CRS.from_user_input(ds.crs.to_wkt())
            transform = ds.transform
    except ConfigError:
        raise
    except (RasterioError, OSError, ValueError) as exc:
        raise ConfigError(f"{source}: not a readable GeoTIFF ({_first_line(exc)})") from None
    values = np.ma.filled(band.astype(np.float64), np.nan)
    values[~np.isfinite(values)] = np.nan
    grid = GeoGrid(values=values, crs=crs, transform=transform, source=source)
    _check_metric(grid)
    return grid


def _check_metric(grid: GeoGrid) -> None:
    crs, t = grid.crs, grid.transform
    if not crs.is_projected:
        raise ConfigError(
            f"{grid.source}: the raster's CRS ({crs.name}) is not projected; cells must be square "
            "in metres: reproject it, e.g. gdalwarp -t_srs EPSG:32755 (UTM)"
        )
    unit = crs.axis_info[0].unit_name if crs.axis_info else ""
    if unit not in ("metre", "meter"):
        raise ConfigError(f"{grid.source}: the raster's CRS measures in {unit or 'unknown units'}, not metres")
    sx, sy = math.hypot(t.a, t.d), math.hypot(t.b, t.e)
    if not (sx > 0 and sy > 0) or abs(sx - sy) > 1e-6 * max(sx, sy):
        raise ConfigError(f"{grid.source}: cells must be square, got {sx:g} x {sy:g} m")
    if abs(t.a * t.b + t.d * t.e) > 1e-9 * sx * sy:
        raise ConfigError(f"{grid.source}: the raster's transform is sheared; cells must be square")


@dataclass(frozen=True)
class Placement:
    """A grid's flat-sheet placement, and how well it fits: ``error_m`` is the
    largest distance between the CRS's and the model's cell centres at the map's
    corners and edge midpoints; ``up_cell_m``/``right_cell_m`` are a cell's
    ground size along the grid's two axes, measured at the centre."""

    geo: GeoConfig
    error_m: float
    up_cell_m: float
    right_cell_m: float


def placement(grid: GeoGrid, ground_alt_m: float) -> Placement:
    """The flat-sheet placement of ``grid``, fitted at its centre, and its error."""
    _, pyproj, _ = _require_geo_extra(grid.source)
    from bcaca_mav.geo import cell2geodetic

    rows, cols = grid.shape
    to_wgs84 = pyproj.Transformer.from_crs(grid.crs, "EPSG:4326", always_xy=True)
    geod = pyproj.Geod(ellps="WGS84")

    def lonlat(col_px, row_px):
        x, y = grid.transform @ (np.asarray(col_px, dtype=float), np.asarray(row_px, dtype=float))
        return to_wgs84.transform(x, y)

    lon0, lat0 = lonlat(cols / 2, rows / 2)
    # Measure the axes over half the map (at least one cell), each way from the centre.
    half_up, half_right = max(rows / 2, 1.0), max(cols / 2, 1.0)
    up_lon, up_lat = lonlat([cols / 2, cols / 2], [rows / 2 + half_up, rows / 2 - half_up])
    right_lon, right_lat = lonlat([cols / 2 - half_right, cols / 2 + half_right], [rows / 2, rows / 2])
    up_az, _, up_m = geod.inv(up_lon[0], up_lat[0], up_lon[1], up_lat[1])
    _, _, right_m = geod.inv(right_lon[0], right_lat[0], right_lon[1], right_lat[1])
    geo = GeoConfig(
        origin_lat_deg=float(lat0),
        origin_lon_deg=float(lon0),
        origin_alt_m=float(ground_alt_m),
        origin_at="center",
        cell_size_m=float((up_m / half_up + right_m / half_right) / 4),
        rotation_deg=float(up_az),
    )
    # Whether cells are square on the ground is a local matter: a few cells at the centre.
    step = min(half_up, half_right, 4.0)
    up_lon, up_lat = lonlat([cols / 2, cols / 2], [rows / 2 + step, rows / 2 - step])
    right_lon, right_lat = lonlat([cols / 2 - step, cols / 2 + step], [rows / 2, rows / 2])
    up_cell = geod.inv(up_lon[0], up_lat[0], up_lon[1], up_lat[1])[2] / (2 * step)
    right_cell = geod.inv(right_lon[0], right_lat[0], right_lon[1], right_lat[1])[2] / (2 * step)
    # Corners and edge midpoints: the model against the CRS, cell centres.
    r = np.array([0, 0, 0, rows // 2, rows // 2, rows - 1, rows - 1, rows - 1])
    c = np.array([0, cols // 2, cols - 1, 0, cols - 1, 0, cols // 2, cols - 1])
    true_lon, true_lat = lonlat(c + 0.5, r + 0.5)
    model_lat, model_lon = cell2geodetic(r, c, geo, grid.shape)
    _, _, err_m = geod.inv(true_lon, true_lat, model_lon, model_lat)
    return Placement(geo=geo, error_m=float(np.max(err_m)), up_cell_m=float(up_cell), right_cell_m=float(right_cell))


def checked_placement(grid: GeoGrid, ground_alt_m: float) -> GeoConfig:
    """The placement, or ConfigError when it is off by more than a tenth of a cell somewhere."""
    fit = placement(grid, ground_alt_m)
    cell_m, limit = fit.geo.cell_size_m, MAX_PLACEMENT_ERROR_CELLS
    rows, cols = grid.shape
    if abs(fit.up_cell_m - fit.right_cell_m) * max(rows, cols) / 2 > limit * cell_m:
        raise ConfigError(
            f"{grid.source}: cells are not square on the ground ({fit.right_cell_m:.3f} m east-west, "
            f"{fit.up_cell_m:.3f} m north-south) in {grid.crs.name}; reproject to a conformal CRS such as UTM"
        )
    if fit.error_m > limit * cell_m:
        raise ConfigError(
            f"{grid.source}: the map is too large to place as one flat grid ({fit.error_m:.1f} m off at its corners, "
            f"more than {limit:g} of a {cell_m:.3g} m cell); split it into smaller maps"
        )
    return fit.geo


def height_obstacles(heights: np.ndarray, flight_alt_amsl_m: float, clearance_m: float) -> np.ndarray:
    """Cells a vehicle flying at ``flight_alt_amsl_m`` cannot cross with ``clearance_m``
    of room above the surface; cells with no data (NaN) are blocked too."""
    with np.errstate(invalid="ignore"):
        return ~(heights + clearance_m <= flight_alt_amsl_m)


@dataclass(frozen=True)
class Zone:
    """A polygon from a GeoJSON file, in the map's CRS. ``height_m`` (above the
    ground) makes it a building the vehicle may overfly with enough room; without
    it the zone is no-fly at every altitude."""

    geometry: Any
    height_m: float | None
    name: str


def read_zones(path: Path, source: str) -> list[Zone]:
    """Polygon and MultiPolygon features of a GeoJSON file (RFC 7946: WGS84
    longitude, latitude), as shapely geometries in WGS84."""
    _, _, shapely = _require_geo_extra(source)
    from shapely.geometry import shape

    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"{source}: cannot read ({exc.strerror or exc})") from None
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise ConfigError(f"{source}: not a GeoJSON file ({_first_line(exc)})") from None
    if not isinstance(doc, dict) or doc.get("type") not in ("FeatureCollection", "Feature"):
        raise ConfigError(f"{source}: a GeoJSON FeatureCollection or Feature is needed, got {shown(_type_of(doc))}")
    features = doc.get("features") if doc["type"] == "FeatureCollection" else [doc]
    if not isinstance(features, list):
        raise ConfigError(f"{source}: features must be a list")
    zones = []
    for i, feature in enumerate(features):
        where = f"{source}: features[{i}]"
        if not isinstance(feature, dict) or not isinstance(feature.get("geometry"), dict):
            raise ConfigError(f"{where}: a Feature with a geometry is needed")
        kind = feature["geometry"].get("type")
        if kind not in ("Polygon", "MultiPolygon"):
            raise ConfigError(f"{where}: geometry type {shown(kind)}; only Polygon and MultiPolygon can be zones")
        try:
            geometry = shape(feature["geometry"])
        except (ValueError, TypeError, AttributeError, IndexError, shapely.errors.GEOSException) as exc:
            raise ConfigError(f"{where}: not a valid polygon ({_first_line(exc)})") from None
        lon_min, lat_min, lon_max, lat_max = geometry.bounds if not geometry.is_empty else (0, 0, 0, 0)
        if geometry.is_empty or not (-180 <= lon_min <= lon_max <= 180 and -90 <= lat_min <= lat_max <= 90):
            raise ConfigError(f"{where}: coordinates must be [longitude, latitude] in degrees (GeoJSON order)")
        if not geometry.is_valid:
            geometry = shapely.make_valid(geometry)
        props = feature.get("properties") or {}
        height = props.get("height_m") if isinstance(props, dict) else None
        if height is not None and (
            isinstance(height, bool) or not isinstance(height, (int, float)) or not math.isfinite(height) or height < 0
        ):
            raise ConfigError(f"{where}: properties.height_m must be a number >= 0, got {shown(height)}")
        name = str(props.get("name", f"feature {i}")) if isinstance(props, dict) else f"feature {i}"
        zones.append(Zone(geometry=geometry, height_m=None if height is None else float(height), name=name))
    if not zones:
        raise ConfigError(f"{source}: no polygon features")
    return zones


def utm_crs_for(lon_deg: float, lat_deg: float):
    """The UTM zone's CRS (WGS84) around a point."""
    _, pyproj, _ = _require_geo_extra("a GeoJSON map")
    zone = int((lon_deg + 180) // 6) % 60 + 1
    return pyproj.CRS.from_epsg((32600 if lat_deg >= 0 else 32700) + zone)


def project_zones(zones: Sequence[Zone], crs) -> list[Zone]:
    """The zones in ``crs`` coordinates."""
    _, pyproj, shapely = _require_geo_extra("a GeoJSON map")
    forward = pyproj.Transformer.from_crs("EPSG:4326", crs, always_xy=True).transform
    return [Zone(shapely.transform(z.geometry, forward, interleaved=False), z.height_m, z.name) for z in zones]


def grid_around(
    zones: Sequence[Zone], cell_size_m: float, padding_m: float, source: str, *, positions: Sequence[tuple[float, float]] = ()
) -> GeoGrid:
    """An empty grid in the zones' UTM zone that covers every zone and every
    (lat_deg, lon_deg) in ``positions`` (the start, the goal...), ``padding_m`` around."""
    _, pyproj, shapely = _require_geo_extra(source)
    from affine import Affine
    from shapely.geometry import MultiPoint

    extent = shapely.union_all([z.geometry for z in zones] + [MultiPoint([(lon, lat) for lat, lon in positions])])
    lon_min, lat_min, lon_max, lat_max = extent.bounds
    crs = utm_crs_for((lon_min + lon_max) / 2, (lat_min + lat_max) / 2)
    forward = pyproj.Transformer.from_crs("EPSG:4326", crs, always_xy=True).transform
    x_min, y_min, x_max, y_max = shapely.transform(extent, forward, interleaved=False).bounds
    x_min, y_min, x_max, y_max = x_min - padding_m, y_min - padding_m, x_max + padding_m, y_max + padding_m
    cols = max(1, math.ceil((x_max - x_min) / cell_size_m))
    rows = max(1, math.ceil((y_max - y_min) / cell_size_m))
    if rows * cols > MAX_RASTER_CELLS:
        raise ConfigError(
            f"{source}: a grid over the zones and the positions given would take {rows} x {cols} cells "
            f"of {cell_size_m:g} m, more than {MAX_RASTER_CELLS}; are the start and goal near the zones?"
        )
    transform = Affine(cell_size_m, 0.0, x_min, 0.0, -cell_size_m, y_max)
    return GeoGrid(values=np.zeros((rows, cols)), crs=crs, transform=transform, source=source)


def burn_zones(zones: Sequence[Zone], grid: GeoGrid, *, flight_alt_m: float, clearance_m: float) -> np.ndarray:
    """Cells touched by a no-fly zone, or by a building too tall to overfly at
    ``flight_alt_m`` above the ground with ``clearance_m`` to spare. A cell is
    blocked if a zone touches any part of it (rasterio's all_touched): the
    conservative choice for something a vehicle must not enter."""
    rasterio, _, _ = _require_geo_extra(grid.source)
    from rasterio.features import rasterize

    projected = project_zones(zones, grid.crs)
    blocking = [z.geometry for z in projected if z.height_m is None or z.height_m + clearance_m > flight_alt_m]
    if not blocking:
        return np.zeros(grid.shape, dtype=bool)
    burnt = rasterize(
        ((g, 1) for g in blocking), out_shape=grid.shape, transform=grid.transform, fill=0, all_touched=True, dtype="uint8"
    )
    return burnt.astype(bool)


def _type_of(doc: Any) -> str:
    return doc.get("type", "no type") if isinstance(doc, dict) else type(doc).__name__


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__
