"""Write the georeferenced sample maps beside this file (needs the geo extra).

- ``canberra_dsm.tif``: a surface-height raster (a DSM, metres above sea level)
  of 120 x 120 cells of 10 m in UTM zone 55S (EPSG:32755), around the ArduPilot
  SITL home at CMAC (-35.363261, 149.165230, 584 m). Rolling ground, a
  horseshoe ridge open to the south-west, a block of town buildings of 6-40 m
  and a strip of trees. A few cells have no data (a survey gap), which the
  planner treats as blocked.
- ``canberra_zones.geojson``: WGS84 polygons over the same area: a no-fly
  circle around a helipad, a restricted strip, and building footprints with a
  ``height_m`` property (above the ground).

The data are synthetic, made to look like a small town's: this script is how
they were made (seeded, so it writes the same files every time).

    python missions/maps/make_geo_samples.py
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pyproj
import rasterio
import shapely
from affine import Affine
from shapely.geometry import Point, Polygon, mapping

HERE = Path(__file__).resolve().parent
HOME = (-35.363261, 149.165230, 584.0)  # CMAC, ArduPilot SITL's default home
CRS = "EPSG:32755"
ROWS = COLS = 120
CELL_M = 10.0
START_CELL = (110, 10)  # the home is at this cell's centre


def _grid_origin() -> tuple[float, float]:
    to_utm = pyproj.Transformer.from_crs("EPSG:4326", CRS, always_xy=True)
    x, y = to_utm.transform(HOME[1], HOME[0])
    return x - (START_CELL[1] + 0.5) * CELL_M, y + (START_CELL[0] + 0.5) * CELL_M


def surface_m(rng: np.random.Generator) -> tuple[np.ndarray, list[tuple[int, int, int, int, float]]]:
    rows, cols = np.mgrid[0:ROWS, 0:COLS].astype(float)
    ground = HOME[2] + 0.03 * cols  # a gentle rise to the east
    for r0, c0, h, s in ((30, 30, 4.0, 25.0), (90, 80, 3.0, 18.0), (60, 100, 5.0, 30.0)):
        ground += h * np.exp(-((rows - r0) ** 2 + (cols - c0) ** 2) / (2 * s * s))
    ground -= ground[START_CELL] - HOME[2]
    # A horseshoe ridge around (45, 75), open to the south-west: a concave trap.
    d = np.hypot(rows - 45, cols - 75)
    angle = np.degrees(np.arctan2(-(rows - 45), cols - 75)) % 360  # 0 = east, counter-clockwise
    ring = np.exp(-((d - 26) ** 2) / (2 * 3.5**2)) * 55
    ring[(angle > 190) & (angle < 260)] = 0
    surface = ground + ring
    # Town: a grid of buildings south of the ridge.
    buildings = []
    for br in range(70, 100, 8):
        for bc in range(30, 62, 8):
            h = float(rng.choice([6.0, 9.0, 12.0, 18.0, 25.0, 32.0, 40.0]))
            r1, c1 = br + int(rng.integers(3, 6)), bc + int(rng.integers(3, 6))
            surface[br:r1, bc:c1] = ground[br:r1, bc:c1] + h
            buildings.append((br, bc, r1, c1, h))
    # Trees along a creek: tall enough to matter only for a vehicle flying low.
    creek = np.abs(rows - (20 + 0.35 * cols)) < 2.5
    surface[creek] += 8.0 + rng.random(int(creek.sum())) * 4.0
    surface[5:9, 100:106] = np.nan  # a survey gap
    return surface.astype(np.float32), buildings


def write_dsm(surface: np.ndarray) -> Path:
    x0, y0 = _grid_origin()
    path = HERE / "canberra_dsm.tif"
    with rasterio.open(
        path,
        "w",
        driver="GTiff",
        width=COLS,
        height=ROWS,
        count=1,
        dtype="float32",
        crs=CRS,
        transform=Affine(CELL_M, 0, x0, 0, -CELL_M, y0),
        nodata=-9999.0,
        compress="deflate",
        predictor=3,
        tiled=True,
        blockxsize=64,
        blockysize=64,
    ) as ds:
        ds.write(np.where(np.isnan(surface), -9999.0, surface).astype(np.float32), 1)
        ds.update_tags(DESCRIPTION="synthetic DSM around CMAC, metres above sea level; bcaca-mav sample")
    return path


def write_zones(buildings) -> Path:
    x0, y0 = _grid_origin()
    to_wgs84 = pyproj.Transformer.from_crs(CRS, "EPSG:4326", always_xy=True).transform

    def at(row: float, col: float) -> tuple[float, float]:
        return x0 + col * CELL_M, y0 - row * CELL_M

    def feature(geom, **props):
        lonlat = shapely.transform(geom, to_wgs84, interleaved=False)
        return {"type": "Feature", "properties": props, "geometry": _rounded(mapping(lonlat))}

    features = [
        feature(Point(*at(25, 20)).buffer(60.0, 16), name="helipad no-fly circle"),
        feature(Polygon([at(0, 55), at(0, 62), at(40, 62), at(40, 55)]), name="restricted strip"),
    ]
    for i, (r0, c0, r1, c1, h) in enumerate(buildings[::3]):
        features.append(feature(Polygon([at(r0, c0), at(r0, c1), at(r1, c1), at(r1, c0)]), name=f"building {i}", height_m=h))
    path = HERE / "canberra_zones.geojson"
    path.write_text(json.dumps({"type": "FeatureCollection", "features": features}, indent=1) + "\n")
    return path


def _rounded(geometry: dict) -> dict:
    def walk(x):
        if isinstance(x, (list, tuple)):
            if x and isinstance(x[0], float):
                return [round(v, 7) for v in x]
            return [walk(v) for v in x]
        return x

    return {"type": geometry["type"], "coordinates": walk(geometry["coordinates"])}


def main() -> None:
    rng = np.random.default_rng(20261216)
    surface, buildings = surface_m(rng)
    for path in (write_dsm(surface), write_zones(buildings)):
        print(f"{path.name}: {path.stat().st_size} bytes")
    assert math.isclose(float(surface[START_CELL]), HOME[2], abs_tol=1e-3)


if __name__ == "__main__":
    main()
