"""The mission file parser describes the map a file names without opening it; the
grid is built, and the map read, by bcaca_mav.config."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from test_import_graph import import_graph

from bcaca_mav.config import load_fleet, load_mission, mission_config
from bcaca_mav.errors import ConfigError
from bcaca_mav.mission_file import (
    GeoJsonMap,
    GeoTiffMap,
    GivenCell,
    GivenLatLon,
    GridFile,
    InlineRows,
    ZoneFile,
    parse_fleet,
    parse_mission,
)

REPO = Path(__file__).resolve().parents[1]
CMAC = {"lat_deg": -35.363261, "lon_deg": 149.16523}


def _mission(tmp_path: Path, map_entry: dict, start=(0, 0), goal=(1, 1), **extra) -> Path:
    path = tmp_path / "m.yaml"
    path.write_text(json.dumps({"map": map_entry, "start": start, "goal": goal, **extra}))  # JSON is YAML
    return path


def test_a_grid_file_that_is_not_there_is_described_and_the_build_says_it_is_missing(tmp_path: Path) -> None:
    path = _mission(tmp_path, {"file": "maps/nowhere.map"})
    mission = parse_mission(path)
    assert mission.map == GridFile(path=tmp_path / "maps" / "nowhere.map", format="movingai", one_is_free=True,
                                   threshold=0.5, where=f"{path}: map.file")
    assert mission.start == GivenCell((0, 0), f"{path}: start") and mission.goal == GivenCell((1, 1), f"{path}: goal")
    with pytest.raises(ConfigError) as info:
        mission_config(mission)
    assert str(info.value) == f"{path}: map.file: {tmp_path / 'maps' / 'nowhere.map'}: no such file"


def test_a_geotiff_that_is_not_there_is_described_and_the_build_says_it_is_missing(tmp_path: Path) -> None:
    path = _mission(tmp_path, {"geotiff": "dsm.tif", "values": "height", "no_fly": ["zones.geojson"],
                               "clearance_m": 5}, start=CMAC, goal=[3, 4], rally=[[2, 2]])
    mission = parse_mission(path)
    assert mission.map == GeoTiffMap(path=tmp_path / "dsm.tif", where=f"{path}: map.geotiff: dsm.tif", values="height",
                                     no_fly=(ZoneFile(tmp_path / "zones.geojson", f"{path}: map.no_fly: zones.geojson"),),
                                     clearance_m=5.0, ground_alt_m=None)
    assert mission.geo is None  # the raster places the map
    assert mission.start == GivenLatLon(CMAC["lat_deg"], CMAC["lon_deg"], f"{path}: start")
    assert mission.rally == (GivenCell((2, 2), f"{path}: rally[0]"),)
    pytest.importorskip("rasterio", reason="the geo extra (rasterio) is not installed")
    with pytest.raises(ConfigError) as info:
        load_mission(path)
    assert str(info.value).startswith(f"{path}: map.geotiff: dsm.tif: not a readable GeoTIFF (")
    assert "No such file or directory" in str(info.value)


def test_geojson_zones_that_are_not_there_are_described_and_the_build_says_they_are_missing(tmp_path: Path) -> None:
    path = _mission(tmp_path, {"geojson": ["a.geojson", "b.geojson"], "no_fly": "c.geojson", "cell_size_m": 10,
                               "padding_m": 60, "ground_alt_m": 584}, start=CMAC, goal=CMAC)
    mission = parse_mission(path)
    zone_file = lambda name, key: ZoneFile(tmp_path / name, f"{path}: map.{key}: {name}")  # noqa: E731
    assert mission.map == GeoJsonMap(files=(zone_file("a.geojson", "geojson"), zone_file("b.geojson", "geojson")),
                                     no_fly=(zone_file("c.geojson", "no_fly"),), cell_size_m=10.0, padding_m=60.0,
                                     clearance_m=10.0, ground_alt_m=584.0)
    assert mission.map.where == f"{path}: map.geojson: a.geojson"
    pytest.importorskip("shapely", reason="the geo extra (shapely) is not installed")
    with pytest.raises(ConfigError) as info:
        load_mission(path)
    assert str(info.value) == f"{path}: map.geojson: a.geojson: cannot read (No such file or directory)"


def test_inline_rows_are_described_as_the_file_gives_them(tmp_path: Path) -> None:
    path = _mission(tmp_path, {"rows": [".#", [1, 1]]})
    assert parse_mission(path).map == InlineRows(rows=(".#", [1, 1]), one_is_free=True, where=f"{path}: map.rows")
    assert load_mission(path).grid.free.tolist() == [[True, False], [True, True]]


def test_a_fleet_is_described_entry_by_entry_before_any_map_is_read(tmp_path: Path) -> None:
    _mission(tmp_path, {"geotiff": "dsm.tif", "values": "obstacle"})
    fleet = tmp_path / "fleet.yaml"
    fleet.write_text(json.dumps({"base": "m.yaml", "missions": [{"name": "a"}, {"name": "b", "goal": [2, 2]}]}))
    entries = parse_fleet(fleet)
    assert [e.name for e in entries] == ["a", "b"]
    assert entries[1].mission.source == f"{fleet}: missions[1] (b)"
    assert all(isinstance(e.mission.map, GeoTiffMap) and e.mission.map.path == tmp_path / "dsm.tif" for e in entries)
    pytest.importorskip("rasterio", reason="the geo extra (rasterio) is not installed")
    with pytest.raises(ConfigError, match=r"missions\[0\] \(a\): map.geotiff: dsm.tif: not a readable GeoTIFF"):
        load_fleet(fleet)


def _imported_from(graph: dict[str, set[str]], start: str) -> set[str]:
    seen, todo = set(), [start]
    while todo:
        for nxt in graph[todo.pop()] - seen:
            seen.add(nxt)
            todo.append(nxt)
    return seen


def test_the_parser_imports_neither_georef_nor_the_grid_builder() -> None:
    reached = _imported_from(import_graph(), "bcaca_mav.mission_file")
    assert "bcaca_mav.georef" not in reached and "bcaca_mav.config" not in reached


def test_parsing_a_geotiff_mission_loads_no_raster_library() -> None:
    code = ("import sys; from bcaca_mav.mission_file import parse_mission; "
            "parse_mission('missions/geotiff_dsm.yaml'); "
            "print(sorted(m for m in ('bcaca_mav.georef', 'rasterio', 'shapely', 'pyproj') if m in sys.modules))")
    proc = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"
