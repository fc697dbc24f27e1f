"""Mission configuration: a mission file's description made into the grid to plan on.

bcaca_mav.mission_file reads and checks the YAML; here the map it names is
loaded (a grid file, a GeoTIFF, GeoJSON zones), the start, goal and rally
points are placed on it and checked, and the vehicle's room goes into the move
rules. Errors are `ConfigError`s naming the file and key, as the parser's are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from bcaca_mav import georef
from bcaca_mav.errors import ConfigError, shown
from bcaca_mav.geo import ORIGIN_CORNERS, GeoConfig, geodetic2cell
from bcaca_mav.grid import Cell, GridMap, from_rows, load_image, load_matrix, load_movingai
from bcaca_mav.mission_file import (
    COLONY_SWITCHES,
    END_ACTIONS,
    FIRMWARES,
    MAX_FLEET_MISSIONS,
    PLANNER_NAMES,
    VEHICLE_TYPES,
    GeoJsonMap,
    GeoTiffMap,
    GivenCell,
    GivenLatLon,
    GivenPosition,
    GridFile,
    InlineRows,
    MissionFile,
    VehicleConfig,
    check_turn_limit,
    default_params,
    heading_index,
    parse_fleet,
    parse_mission,
)
from bcaca_mav.planning.moves import MoveRules, ray_headings
from bcaca_mav.planning.params import AcaParams, BcacaParams, ColonyParams, ExactParams

__all__ = [
    "COLONY_SWITCHES",
    "END_ACTIONS",
    "FIRMWARES",
    "MAX_FLEET_MISSIONS",
    "ORIGIN_CORNERS",
    "PLANNER_NAMES",
    "VEHICLE_TYPES",
    "FleetEntry",
    "GeoConfig",
    "MissionConfig",
    "VehicleConfig",
    "check_cell",
    "check_turn_limit",
    "default_params",
    "flight_rules",
    "heading_index",
    "load_fleet",
    "load_mission",
    "mission_config",
    "parse_cell_text",
]


@dataclass(frozen=True)
class MissionConfig:
    source: str
    grid: GridMap
    start: Cell
    goal: Cell
    rules: MoveRules
    planner: str
    params: ColonyParams | BcacaParams | AcaParams | ExactParams
    seed: int | None
    geo: GeoConfig | None
    vehicle: VehicleConfig
    rally: tuple[Cell, ...] = ()
    # Straight legs over free space instead of the grid's staircases (bcaca_mav.mission.smooth).
    any_angle: bool = True


def parse_cell_text(text: str, what: str) -> Cell:
    """'R,C' (as typed on the command line) -> (row, col)."""
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        return int(parts[0]), int(parts[1])
    except ValueError:
        raise ConfigError(f"{what}: {shown(text)} is not a cell; write ROW,COL with whole numbers, e.g. 0,19") from None


def check_cell(grid: GridMap, cell: Cell, where: str) -> Cell:
    if not grid.in_bounds(cell):
        raise ConfigError(f"{where} {list(cell)} is outside the map (rows 0..{grid.rows - 1}, "
                          f"cols 0..{grid.cols - 1})")
    if not grid.free[cell]:
        raise ConfigError(f"{where} {list(cell)} is on an obstacle; choose a free cell")
    return cell


def load_mission(path: str | Path, *, planner: str | None = None, seed: int | None = None) -> MissionConfig:
    """Read and validate a mission file. ``planner``/``seed`` override the file."""
    return mission_config(parse_mission(path, planner=planner, seed=seed))


@dataclass(frozen=True)
class FleetEntry:
    """One vehicle's mission of a fleet file: its name and its checked configuration."""

    name: str
    config: MissionConfig


def load_fleet(path: str | Path, *, planner: str | None = None, seed: int | None = None) -> tuple[FleetEntry, ...]:
    """A fleet file (layout: bcaca_mav.mission_file.parse_fleet): every mission
    checked, its map loaded, before any is planned."""
    return tuple(FleetEntry(name=entry.name, config=mission_config(entry.mission))
                 for entry in parse_fleet(path, planner=planner, seed=seed))


def mission_config(mission: MissionFile) -> MissionConfig:
    """The mission a file describes, on its map: the map loaded, the positions
    placed and checked, the vehicle's room in the move rules."""
    map_source = mission.map
    if isinstance(map_source, (GeoTiffMap, GeoJsonMap)):
        located = _located_map(map_source, mission)
        grid, geo = located.layout, located.geo
    else:
        located = None
        grid, geo = _grid_from(map_source), mission.geo
    start = _place(mission.start, grid, geo)
    goal = _place(mission.goal, grid, geo)
    if located is not None:
        grid, geo = located.finish(start, mission.vehicle)
    start = check_cell(grid, start, mission.start.where)
    goal = check_cell(grid, goal, mission.goal.where)
    rules = mission.rules
    if geo is not None:
        rules = flight_rules(rules, mission.vehicle, geo.cell_size_m, grid, goal)
    rally = tuple(check_cell(grid, _place(given, grid, geo), given.where) for given in mission.rally)
    return MissionConfig(source=mission.source, grid=grid, start=start, goal=goal, rules=rules,
                         planner=mission.planner, params=mission.params, seed=mission.seed,
                         geo=geo, vehicle=mission.vehicle, rally=rally, any_angle=mission.any_angle)


def flight_rules(rules: MoveRules, vehicle: VehicleConfig, cell_size_m: float, grid: GridMap,
                 goal: Cell) -> MoveRules:
    """The move rules with the vehicle's flyability in cells: the room each turn
    needs (R tan(theta / 2), or a copter's waypoint radius), a plane's takeoff
    run and final approach (a loiter-down's, bcaca_mav.mission.track, where no
    straight one fits at the goal), the headings its rollout fits, and the
    clearance margin with the predicted track's error (track_error_m). Room
    that any single move already holds is left out, so that a copter on
    ordinary cells plans exactly as without it."""
    k = vehicle.kinematics
    room = tuple(k.turn_room_m(45.0 * s) / cell_size_m for s in range(1, 5))
    start_room = k.takeoff_run_m / cell_size_m
    landing = vehicle.end_action == "LAND"
    goal_room = k.landing_approach_m(vehicle.cruise_alt_m) / cell_size_m if landing else 0.0
    finite = [v for v in room if math.isfinite(v)]
    biggest = max(finite, default=0.0)
    trivial = len(finite) == 4 and 2 * biggest <= 1.0 and start_room + biggest <= 1.0 and biggest + goal_room <= 1.0
    margin = (vehicle.clearance_margin_m + k.track_error_m) / cell_size_m  # the predicted track's error too
    goal_headings = None
    if k.is_plane and landing and k.rollout_m > 0:
        goal_headings = ray_headings(grid.free, goal, k.rollout_m / cell_size_m, margin)
        if not goal_headings & {(h + 4) % 8 for h in ray_headings(grid.free, goal, goal_room, margin)}:
            goal_room = k.loiter_approach_m / cell_size_m  # no straight approach fits: a loiter-down's
    return replace(rules, turn_room_cells=None if trivial else room,  # type: ignore[arg-type]
                   start_room_cells=0.0 if trivial else start_room, goal_room_cells=0.0 if trivial else goal_room,
                   goal_headings=goal_headings, clearance_cells=margin)


def _place(given: GivenPosition, grid: GridMap, geo: GeoConfig | None) -> Cell:
    if isinstance(given, GivenCell):
        return given.cell
    assert geo is not None  # the parser refuses a lat/lon on a map not placed on Earth
    row, col = geodetic2cell(given.lat_deg, given.lon_deg, geo, grid.shape)
    cell = (int(row), int(col))
    if not grid.in_bounds(cell):
        raise ConfigError(f"{given.where} (lat {given.lat_deg:.7f}, lon {given.lon_deg:.7f}) is outside the map")
    return cell


def _grid_from(source: GridFile | InlineRows) -> GridMap:
    if isinstance(source, InlineRows):
        return from_rows(source.rows, name=source.where, one_is_free=source.one_is_free)
    try:
        if source.format == "movingai":
            return load_movingai(source.path)
        if source.format == "image":
            return load_image(source.path, threshold=source.threshold)
        return load_matrix(source.path, one_is_free=source.one_is_free)
    except ConfigError as e:
        # The map's own error, and which mission file sent us there.
        raise ConfigError(f"{source.where}: {e}") from None


@dataclass(frozen=True, eq=False)
class _LocatedMap:
    """A map that brings its own place on Earth (GeoTIFF, GeoJSON). Its
    obstacles wait for the start cell and the vehicle: a height raster blocks
    what stands above the flight altitude, which is the cruise altitude above
    the ground at the start, less the clearance."""

    source: str
    raster: georef.GeoGrid  # values (heights, or obstacle flags) and placement
    values: str  # "height" or "obstacle"
    zones: tuple[georef.Zone, ...]
    clearance_m: float
    ground_alt_m: float | None  # None: the height raster's ground at the start

    @property
    def layout(self) -> GridMap:
        return GridMap(np.ones(self.raster.shape, dtype=bool), name=self.source)

    @property
    def geo(self) -> GeoConfig:
        return georef.checked_placement(self.raster, self.ground_alt_m or 0.0)

    def finish(self, start: Cell, vehicle: VehicleConfig) -> tuple[GridMap, GeoConfig]:
        values = self.raster.values
        if self.values == "height":
            ground = float(values[start]) if self.ground_alt_m is None else self.ground_alt_m
            if not math.isfinite(ground):
                raise ConfigError(f"{self.source}: the start cell {list(start)} has no height in the raster")
            blocked = georef.height_obstacles(values, ground + vehicle.cruise_alt_m, self.clearance_m)
        else:
            ground = self.ground_alt_m or 0.0
            blocked = ~(values == 0)  # NaN (no data) blocks too
        if self.zones:
            blocked |= georef.burn_zones(self.zones, self.raster, flight_alt_m=vehicle.cruise_alt_m,
                                  clearance_m=self.clearance_m)
        return GridMap(~blocked, name=self.source), georef.checked_placement(self.raster, ground)


def _located_map(source: GeoTiffMap | GeoJsonMap, mission: MissionFile) -> _LocatedMap:
    zones: list[georef.Zone] = []
    if isinstance(source, GeoTiffMap):
        raster = georef.read_geotiff(source.path, source.where)
        for zone_file in source.no_fly:
            zones += georef.read_zones(zone_file.path, zone_file.where)
        values = source.values
    else:
        for zone_file in source.files + source.no_fly:
            zones += georef.read_zones(zone_file.path, zone_file.where)
        # The grid covers the positions given as lat/lon too, so that they are on it.
        positions = [(p.lat_deg, p.lon_deg) for p in (mission.start, mission.goal, *mission.rally)
                     if isinstance(p, GivenLatLon)]
        raster = georef.grid_around(zones, source.cell_size_m, source.padding_m, source.where, positions=positions)
        values = "obstacle"
    return _LocatedMap(source=source.where, raster=raster, values=values, zones=tuple(zones),
                       clearance_m=source.clearance_m, ground_alt_m=source.ground_alt_m)
