"""Georeferenced maps: GeoTIFF rasters and GeoJSON zones, placed on Earth by their CRS.

Ground truth is pyproj (the CRS's own transform); the flat-sheet model of
bcaca_mav.geo must put every cell centre within a tenth of a cell of it.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

rasterio = pytest.importorskip("rasterio", reason="the geo extra (rasterio) is not installed")
pyproj = pytest.importorskip("pyproj")
from affine import Affine  # noqa: E402

from bcaca_mav import georef  # noqa: E402
from bcaca_mav.config import load_mission  # noqa: E402
from bcaca_mav.errors import ConfigError  # noqa: E402
from bcaca_mav.geo import cell2geodetic, geodetic2cell  # noqa: E402

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
GEOD = pyproj.Geod(ellps="WGS84")


def _write_tif(path: Path, values: np.ndarray, *, crs="EPSG:32755", cell_m=10.0, x0=700000.0, y0=6085000.0, nodata=None) -> Path:
    with rasterio.open(
        path,
        "w",
        driver="GTiff",
        width=values.shape[1],
        height=values.shape[0],
        count=1,
        dtype=values.dtype,
        crs=crs,
        transform=Affine(cell_m, 0, x0, 0, -cell_m, y0),
        nodata=nodata,
    ) as ds:
        ds.write(values, 1)
    return path


def _mission(tmp_path: Path, map_entry: dict, start, goal, **extra) -> Path:
    doc = {"map": map_entry, "start": start, "goal": goal, **extra}
    path = tmp_path / "m.yaml"
    path.write_text(json.dumps(doc))  # JSON is YAML
    return path


def _true_lonlat(grid: georef.GeoGrid, rows, cols):
    to_wgs84 = pyproj.Transformer.from_crs(grid.crs, "EPSG:4326", always_xy=True)
    x, y = grid.transform @ (np.asarray(cols, float) + 0.5, np.asarray(rows, float) + 0.5)
    return to_wgs84.transform(x, y)


@pytest.mark.parametrize(
    ("crs", "x0", "y0", "cell_m", "shape"),
    [
        ("EPSG:32755", 700000.0, 6085000.0, 10.0, (120, 120)),  # Canberra, 2 deg off the central meridian
        ("EPSG:32632", 500000.0, 5300000.0, 5.0, (400, 300)),  # on the central meridian, northern hemisphere
        ("EPSG:32610", 300000.0, 4200000.0, 10.0, (1024, 1024)),  # 10 km, far off the meridian
    ],
    ids=["utm55s", "utm32n-meridian", "utm10n-10km"],
)
def test_the_placement_puts_every_cell_where_the_crs_does(crs, x0, y0, cell_m, shape, tmp_path) -> None:
    tif = _write_tif(tmp_path / "m.tif", np.zeros(shape, np.uint8), crs=crs, cell_m=cell_m, x0=x0, y0=y0)
    grid = georef.read_geotiff(tif, "m.tif")
    fit = georef.placement(grid, 0.0)
    geo, corner_error_m = fit.geo, fit.error_m
    assert georef.checked_placement(grid, 0.0) == geo
    rng = np.random.default_rng(1)
    rows, cols = rng.integers(0, shape[0], 200), rng.integers(0, shape[1], 200)
    true_lon, true_lat = _true_lonlat(grid, rows, cols)
    lat, lon = cell2geodetic(rows, cols, geo, shape)
    _, _, err_m = GEOD.inv(true_lon, true_lat, lon, lat)
    assert np.max(err_m) <= georef.MAX_PLACEMENT_ERROR_CELLS * geo.cell_size_m
    assert np.max(err_m) <= corner_error_m + 1e-6  # the corners bound the error inside
    back_r, back_c = geodetic2cell(true_lat, true_lon, geo, shape)
    assert np.array_equal(back_r, rows) and np.array_equal(back_c, cols)


def test_the_grid_is_turned_by_the_meridian_convergence(tmp_path) -> None:
    # Canberra lies east of zone 55's central meridian (147 E) in the south: UTM grid
    # north points west of true north there, so the grid's up is turned anticlockwise.
    tif = _write_tif(tmp_path / "m.tif", np.zeros((100, 100), np.uint8))
    geo = georef.placement(georef.read_geotiff(tif, "m.tif"), 0.0).geo
    factors = pyproj.Proj("EPSG:32755").get_factors(geo.origin_lon_deg, geo.origin_lat_deg)
    assert geo.rotation_deg == pytest.approx(factors.meridian_convergence, abs=0.01)  # pyproj: grid north from true north
    assert geo.rotation_deg < -1.0
    assert geo.cell_size_m == pytest.approx(10.0 / factors.meridional_scale, rel=1e-4)


def test_web_mercator_is_refused_since_its_cells_are_not_square_on_the_ground(tmp_path) -> None:
    # EPSG:3857 is spherical Mercator over ellipsoidal coordinates: not conformal,
    # and its 10 "metre" cells are about 8.1 m on the ground at Canberra.
    tif = _write_tif(tmp_path / "m.tif", np.zeros((200, 200), np.uint8), crs="EPSG:3857", x0=16600000.0, y0=-4210000.0)
    with pytest.raises(ConfigError, match="not square on the ground"):
        georef.checked_placement(georef.read_geotiff(tif, "m.tif"), 0.0)


def test_a_map_too_large_for_one_flat_grid_is_refused(tmp_path) -> None:
    tif = _write_tif(
        tmp_path / "m.tif", np.zeros((4000, 4000), np.uint8), crs="EPSG:32610", cell_m=100.0, x0=200000.0, y0=4500000.0
    )
    with pytest.raises(ConfigError, match="too large to place as one flat grid"):
        georef.checked_placement(georef.read_geotiff(tif, "m.tif"), 0.0)


def test_a_height_raster_blocks_what_stands_above_the_flight_altitude(tmp_path) -> None:
    heights = np.full((20, 20), 600.0, np.float32)
    heights[5, 5] = 620.0  # 620 + 10 clearance = 630 = flight altitude: just clear
    heights[5, 6] = 620.5  # 0.5 m too high
    heights[10, 10] = -9999.0  # no data
    tif = _write_tif(tmp_path / "h.tif", heights, nodata=-9999.0)
    path = _mission(
        tmp_path, {"geotiff": str(tif), "values": "height", "clearance_m": 10}, [19, 0], [0, 19], vehicle={"cruise_alt_m": 30}
    )
    config = load_mission(path)
    blocked = {tuple(map(int, c)) for c in np.argwhere(~config.grid.free)}
    assert blocked == {(5, 6), (10, 10)}
    assert config.geo.origin_alt_m == pytest.approx(600.0)  # the ground at the start


def test_an_obstacle_raster_blocks_non_zero_and_no_data_cells(tmp_path) -> None:
    flags = np.zeros((10, 10), np.uint8)
    flags[2, 3] = 1
    flags[4, 4] = 255
    tif = _write_tif(tmp_path / "o.tif", flags, nodata=255)
    config = load_mission(_mission(tmp_path, {"geotiff": str(tif), "values": "obstacle"}, [9, 0], [0, 9]))
    assert {tuple(map(int, c)) for c in np.argwhere(~config.grid.free)} == {(2, 3), (4, 4)}


def _zones_file(tmp_path: Path, grid: georef.GeoGrid, cells_by_name: dict[str, tuple[tuple[int, int], float | None]]):
    """Square zones a little inside the named cells (row, col), as WGS84 GeoJSON."""
    to_wgs84 = pyproj.Transformer.from_crs(grid.crs, "EPSG:4326", always_xy=True)
    features = []
    for name, ((r, c), height) in cells_by_name.items():
        ring = [(c + 0.2, r + 0.2), (c + 0.8, r + 0.2), (c + 0.8, r + 0.8), (c + 0.2, r + 0.8), (c + 0.2, r + 0.2)]
        lonlat = [list(to_wgs84.transform(*(grid.transform @ p))) for p in ring]
        props = {"name": name} | ({"height_m": height} if height is not None else {})
        features.append({"type": "Feature", "properties": props, "geometry": {"type": "Polygon", "coordinates": [lonlat]}})
    path = tmp_path / "zones.geojson"
    path.write_text(json.dumps({"type": "FeatureCollection", "features": features}))
    return path


def test_no_fly_zones_and_tall_buildings_are_burnt_onto_the_raster(tmp_path) -> None:
    tif = _write_tif(tmp_path / "h.tif", np.full((20, 20), 600.0, np.float32))
    grid = georef.read_geotiff(tif, "h.tif")
    zones = _zones_file(tmp_path, grid, {"no-fly": ((3, 4), None), "tall": ((8, 8), 25.0), "low": ((12, 12), 15.0)})
    config = load_mission(
        _mission(
            tmp_path,
            {"geotiff": str(tif), "values": "height", "no_fly": [str(zones)]},
            [19, 0],
            [0, 19],
            vehicle={"cruise_alt_m": 30},
        )
    )
    # 25 + 10 clearance > 30: blocked; 15 + 10 <= 30: the vehicle passes over it.
    assert {tuple(map(int, c)) for c in np.argwhere(~config.grid.free)} == {(3, 4), (8, 8)}


def test_a_geojson_map_covers_its_zones_and_positions(tmp_path) -> None:
    config = load_mission(MISSIONS / "geojson_zones.yaml")
    lat, lon = cell2geodetic(*config.start, config.geo, config.grid.shape)
    _, _, off_m = GEOD.inv(149.165230, -35.363261, float(lon), float(lat))
    assert off_m <= config.geo.cell_size_m / np.sqrt(2)  # the start cell holds SITL's home
    # Every zone without a height is blocked where it lies, and a zone blocks at least
    # its own area (every cell it touches).
    zones = georef.read_zones(MISSIONS / "maps" / "canberra_zones.geojson", "zones")
    utm = georef.project_zones([z for z in zones if z.height_m is None], georef.utm_crs_for(149.17, -35.36))
    assert (~config.grid.free).sum() >= sum(z.geometry.area for z in utm) / config.geo.cell_size_m**2
    for zone in zones:
        if zone.height_m is None:
            c = zone.geometry.centroid
            r, k = geodetic2cell(c.y, c.x, config.geo, config.grid.shape)
            assert not config.grid.free[int(r), int(k)], zone.name


def test_the_bundled_dsm_mission_starts_at_sitls_home_and_plans(tmp_path) -> None:
    from bcaca_mav.workflow import plan_mission

    config = load_mission(MISSIONS / "geotiff_dsm.yaml", planner="exact")
    assert config.start == (110, 10)
    assert config.geo.origin_alt_m == pytest.approx(584.0, abs=0.01)
    assert not config.grid.free[45 + 26, 75]  # the horseshoe ridge, south of its centre
    result = plan_mission(config)
    assert result.success and all(config.grid.free[c] for c in result.path)
