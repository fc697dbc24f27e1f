"""Mission and fleet files (YAML) -> what they say, checked, as frozen descriptions.

This is the only place YAML is parsed. Every error is a `ConfigError` whose
message names the file and the key path and says what would be valid:
``missions/a.yaml: planner.ants must be > 0, got 0``.

A map, raster or zone file that a mission names is not opened here: the
description says which file and how to read it, and bcaca_mav.config loads it
and builds the grid. So a file's keys are checked before any map is read, and
this module depends on nothing that reads maps (not on bcaca_mav.georef).

Layout of a mission file (only map, start and goal are required)::

    map: {file: maps/x.map}            # or rows: [...]; matrix: one_is_free; image: threshold
                                       # or geotiff: x.tif with values: height|obstacle, clearance_m,
                                       # no_fly: [zones.geojson]; or geojson: zones.geojson with
                                       # cell_size_m, padding_m (these bring their own place on Earth)
    start: [row, col]                  # or {lat_deg, lon_deg} on a map placed on Earth
    goal: [row, col]
    start_heading: E                   # optional: E NE N NW W SW S SE, or compass degrees
    moves: {max_turn_deg: 90, corner_cutting: false, any_angle: true}
    planner: {name: bcaca, ants: 30, rounds: 10, ...}
    geo: {origin: {lat_deg, lon_deg, alt_m}, origin_at: top-left, cell_size_m: 10, rotation_deg: 0}
    vehicle: {firmware: ardupilot, type: copter, takeoff_alt_m: 20, cruise_alt_m: 30, ...}
      # kinematics (bcaca_mav/vehicle.py): clearance_margin_m; copter: accel_m_s2,
      # waypoint_radius_m; plane: bank_limit_deg or turn_radius_m, wp_radius_m,
      # loiter_radius_m, l1_period_s, l1_damping, takeoff_pitch_deg, takeoff_dist_m,
      # takeoff_ground_m, climb_rate_m_s,
      # glide_slope_deg or landing_approach_m, flare_alt_m, flare_sec_s, rollout_m
    rally: [[row, col], ...]
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import yaml

from bcaca_mav.errors import ConfigError, shown
from bcaca_mav.geo import ORIGIN_CORNERS, GeoConfig
from bcaca_mav.grid import Cell
from bcaca_mav.planning.moves import HEADING_NAMES, MoveRules
from bcaca_mav.planning.params import AcaParams, BcacaParams, ColonyParams, ExactParams
from bcaca_mav.textfile import read_text
from bcaca_mav.vehicle import CopterKinematics, Kinematics, PlaneKinematics

PLANNER_NAMES = ("bcaca", "bcaca-guided", "bcaca-paper", "aca", "exact")
#: The default colony's on/off changes (ColonyParams), each a mission file key.
COLONY_SWITCHES = ("learn", "dead_ends", "backtrack", "sample", "pheromone_bounds", "loop_erasure")
END_ACTIONS = ("RTL", "LAND", "LOITER")
FIRMWARES = ("ardupilot", "px4")
VEHICLE_TYPES = ("copter", "plane")


@dataclass(frozen=True)
class VehicleConfig:
    """The vehicle section: the autopilot, its altitudes and speed, and its kinematics."""

    firmware: str = "ardupilot"
    vehicle_type: str = "copter"
    takeoff_alt_m: float = 20.0
    cruise_alt_m: float = 30.0
    cruise_speed_m_s: float | None = 10.0
    acceptance_radius_m: float = 2.0
    max_turn_deg: float = 90.0
    end_action: str = "RTL"
    # How close (metres) the predicted track may come to an obstacle or the map's edge.
    clearance_margin_m: float = 2.0
    kinematics: Kinematics = field(default_factory=CopterKinematics)
    # The vehicle keys the mission file gives: those stay as written when the vehicle
    # on the link reports other values (bcaca_mav.vehicle_params).
    pinned: frozenset[str] = frozenset()


# What the map section says. A path is joined to the folder of the YAML file that
# names it; `where` (the file and key) starts every error message about that file.


@dataclass(frozen=True)
class GridFile:
    """A grid map file: Moving AI (.map), a gray image (.pgm, .png) or a 0/1 matrix."""

    path: Path
    format: str  # "movingai", "image" or "matrix"
    one_is_free: bool  # a matrix's convention
    threshold: float  # an image's: cells brighter than this (0..1 of full scale) are free
    where: str  # "m.yaml: map.file"


@dataclass(frozen=True)
class InlineRows:
    """Rows given in the mission file itself."""

    rows: tuple[Any, ...]  # each as the file gives it; grid.from_rows checks them
    one_is_free: bool
    where: str  # "m.yaml: map.rows"


@dataclass(frozen=True)
class ZoneFile:
    """A GeoJSON file of zones (no-fly areas, or buildings with height_m)."""

    path: Path
    where: str  # "m.yaml: map.no_fly: zones.geojson"


@dataclass(frozen=True)
class GeoTiffMap:
    """A raster whose CRS and transform place the grid on Earth."""

    path: Path
    where: str  # "m.yaml: map.geotiff: x.tif"
    values: str  # "height" (surface heights) or "obstacle" (non-zero blocks)
    no_fly: tuple[ZoneFile, ...]
    clearance_m: float
    ground_alt_m: float | None  # None: the height raster's ground at the start


@dataclass(frozen=True)
class GeoJsonMap:
    """Zones rasterised onto a grid in their UTM zone, which covers them and the
    positions given as lat/lon, with ``padding_m`` around."""

    files: tuple[ZoneFile, ...]  # at least one
    no_fly: tuple[ZoneFile, ...]
    cell_size_m: float
    padding_m: float
    clearance_m: float
    ground_alt_m: float | None

    @property
    def where(self) -> str:
        return self.files[0].where


MapSource = GridFile | InlineRows | GeoTiffMap | GeoJsonMap


@dataclass(frozen=True)
class GivenCell:
    """A position given as [row, col]; whether the map has it is for the map to say."""

    cell: Cell
    where: str  # "m.yaml: start"


@dataclass(frozen=True)
class GivenLatLon:
    """A position given as {lat_deg, lon_deg}; the map's placement finds its cell."""

    lat_deg: float
    lon_deg: float
    where: str


GivenPosition = GivenCell | GivenLatLon


@dataclass(frozen=True)
class MissionFile:
    """A mission file's checked content. ``rules`` are the moves section's (the
    vehicle's room is added once the grid is known); ``geo`` is the geo section,
    None for a map that brings its own placement."""

    source: str  # the file (and fleet entry) that error messages name
    map: MapSource
    start: GivenPosition
    goal: GivenPosition
    rally: tuple[GivenPosition, ...]
    rules: MoveRules
    any_angle: bool
    planner: str
    params: ColonyParams | BcacaParams | AcaParams | ExactParams
    seed: int | None
    geo: GeoConfig | None
    vehicle: VehicleConfig


@dataclass(frozen=True)
class FleetMission:
    """One entry of a fleet file: its name and its mission."""

    name: str
    mission: MissionFile


class _Node:
    """A mapping read from YAML plus where it is, for error messages; keys are
    popped as they are read so that unknown keys can be reported."""

    def __init__(self, source: str, path: str, data: Any):
        self.source = source
        self.path = path
        if not isinstance(data, dict):
            raise self.error(f"must be a mapping of keys, got {_kind(data)}")
        self.data = dict(data)

    def key(self, name: str) -> str:
        return f"{self.path}.{name}" if self.path else name

    def error(self, msg: str, key: str | None = None) -> ConfigError:
        where = self.key(key) if key is not None else self.path
        return ConfigError(f"{self.source}: {where + ' ' if where else ''}{msg}")

    def has(self, name: str) -> bool:
        return name in self.data

    def raw(self, name: str, default: Any = ..., required: bool = False) -> Any:
        if name not in self.data:
            if required or default is ...:
                raise self.error("is missing", name)
            return default
        return self.data.pop(name)

    def child(self, name: str, required: bool = False) -> _Node | None:
        if name not in self.data and not required:
            return None
        return _Node(self.source, self.key(name), self.raw(name, required=True))

    def number(self, name: str, default: Any = ..., *, lo: float | None = None,
               hi: float | None = None, lo_open: bool = False, hi_open: bool = False,
               integer: bool = False) -> Any:
        value = self.raw(name, default)
        if value is default and default is not ...:
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(f"must be {'an integer' if integer else 'a number'}, got {_kind(value)}", name)
        if integer and not float(value).is_integer():
            raise self.error(f"must be an integer, got {shown(value)}", name)
        if not math.isfinite(value):
            raise self.error(f"must be a finite number, got {shown(value)}", name)
        bad_lo = lo is not None and (value <= lo if lo_open else value < lo)
        bad_hi = hi is not None and (value >= hi if hi_open else value > hi)
        if bad_lo or bad_hi:
            raise self.error(f"must be {_range_text(lo, hi, lo_open, hi_open)}, got {shown(value)}", name)
        return int(value) if integer else float(value)

    def boolean(self, name: str, default: bool) -> bool:
        value = self.raw(name, default)
        if not isinstance(value, bool):
            raise self.error(f"must be true or false, got {_kind(value)}", name)
        return value

    def choice(self, name: str, options: tuple[str, ...], default: Any = ..., *,
               fold_case: bool = True) -> str:
        value = self.raw(name, default)
        if not isinstance(value, str):
            raise self.error(f"must be one of {', '.join(options)}, got {_kind(value)}", name)
        for opt in options:
            if value == opt or (fold_case and value.lower() == opt.lower()):
                return opt
        raise self.error(f"must be one of {', '.join(options)}, got {shown(value)}", name)

    def done(self) -> None:
        if self.data:
            name = sorted(map(str, self.data))[0]
            raise self.error("is not a known key", name)


def _kind(value: Any) -> str:
    if value is None:
        return "nothing (null)"
    if isinstance(value, bool):
        return f"a boolean ({value})"
    if isinstance(value, (int, float)):
        return f"a number ({shown(value)})"
    if isinstance(value, str):
        return f"a string ({shown(value)})"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "a mapping"
    return type(value).__name__


def _range_text(lo: float | None, hi: float | None, lo_open: bool, hi_open: bool) -> str:
    if lo is not None and hi is not None:
        return f"in {'(' if lo_open else '['}{_bound(lo)}, {_bound(hi)}{')' if hi_open else ']'}"
    if lo is not None:
        return f"{'>' if lo_open else '>='} {_bound(lo)}"
    return f"{'<' if hi_open else '<='} {_bound(hi)}"


def _bound(value: float) -> str:
    return str(int(value)) if float(value).is_integer() else f"{value:g}"  # 1000000, not 1e+06


def heading_index(value: Any, where: str) -> int:
    """A heading name (E, NE, ...) or compass degrees (0 = north, clockwise,
    multiples of 45) -> heading index (0 = east, counter-clockwise)."""
    if isinstance(value, str) and value.upper() in HEADING_NAMES:
        return HEADING_NAMES.index(value.upper())
    if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) \
            and float(value) % 45 == 0:
        return int(round((90 - float(value)) / 45)) % 8
    raise ConfigError(f"{where} must be one of {' '.join(HEADING_NAMES)} or compass degrees "
                      f"in multiples of 45, got {shown(value)}")


def check_turn_limit(value: Any, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or float(value) % 45 != 0 or not 45 <= value <= 180:
        raise ConfigError(f"{where} must be a multiple of 45 in [45, 180], got {shown(value)}")
    return int(value)


def parse_mission(path: str | Path, *, planner: str | None = None, seed: int | None = None) -> MissionFile:
    """Read and check a mission file. ``planner``/``seed`` override the file."""
    path = Path(path)
    data = _yaml_document(path, "mission", empty="a mission needs map, start and goal")
    root = _Node(str(path), "", data)
    return _mission_from(root, path.parent, planner=planner, seed=seed)


#: Fleet files list at most this many missions.
MAX_FLEET_MISSIONS = 100_000


def parse_fleet(path: str | Path, *, planner: str | None = None, seed: int | None = None) -> tuple[FleetMission, ...]:
    """A fleet file: many missions in one file.

    Layout::

        base: paper_concave.yaml        # optional: a mission file every entry starts from
        missions:
          - name: north                 # names the output file; unique, letters, digits, - _ .
            start: [19, 0]              # any mission key: replaces the base's (or the entry's mission's)
            goal: [0, 19]
          - name: arena
            mission: other.yaml         # this entry starts from another mission file instead

    A path inside a map entry is relative to the file that gives that map entry.
    """
    path = Path(path)
    source = str(path)
    root = _Node(source, "", _yaml_document(path, "fleet"))
    base_doc, base_dir = None, path.parent
    if root.has("base"):
        base_doc, base_dir = _referenced_document(root, "base", path.parent)
    listed = root.raw("missions", required=True)
    if not isinstance(listed, list) or not listed:
        raise root.error("must be a non-empty list of missions", "missions")
    if len(listed) > MAX_FLEET_MISSIONS:
        raise root.error(f"lists {len(listed)} missions; at most {MAX_FLEET_MISSIONS}", "missions")
    root.done()
    entries: list[FleetMission] = []
    names: set[str] = set()
    for i, raw in enumerate(listed):
        entry = _Node(source, f"missions[{i}]", raw)
        name = entry.raw("name", required=True)
        if not isinstance(name, str) or not name or not all(ch.isascii() and (ch.isalnum() or ch in "-_.") for ch in name) \
                or name.startswith("."):
            raise entry.error(f"must be a file-name-safe name (letters, digits, - _ .), got {shown(name)}", "name")
        if name in names:
            raise entry.error(f"{shown(name)} is used by an earlier mission; names must be unique", "name")
        names.add(name)
        doc, doc_dir = dict(base_doc or {}), base_dir
        if entry.has("mission"):
            doc, doc_dir = _referenced_document(entry, "mission", path.parent)
            doc = dict(doc)
        if "map" in entry.data:
            doc_dir = path.parent
        doc.update(entry.data)
        mission = _mission_from(_Node(f"{source}: missions[{i}] ({name})", "", doc), doc_dir,
                                planner=planner, seed=seed)
        entries.append(FleetMission(name=name, mission=mission))
    return tuple(entries)


def _beside(base: Path, name: str) -> Path:
    """A file named in a YAML file: relative to that file's folder."""
    return base / name if not Path(name).is_absolute() else Path(name)


def _referenced_document(node: _Node, key: str, base: Path) -> tuple[dict, Path]:
    value = node.raw(key)
    if not isinstance(value, str) or not value:
        raise node.error(f"must be a mission file name, got {_kind(value)}", key)
    target = _beside(base, value)
    doc = _yaml_document(target, "mission", shown_as=f"{node.source}: {node.key(key)}: {value}")
    if not isinstance(doc, dict):
        raise node.error(f"{shown(value)} is not a mission file (a mapping of keys)", key)
    return doc, target.parent


def _yaml_document(path: Path, what: str, *, shown_as: str | None = None, empty: str = "") -> Any:
    """The YAML document of a file; errors name it (as ``shown_as`` when given)."""
    source = shown_as or str(path)
    try:
        text = read_text(path, what)
    except ConfigError as e:
        if shown_as is None:
            raise
        raise ConfigError(f"{shown_as}: {e}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f":{mark.line + 1}" if mark is not None else ""
        problem = getattr(e, "problem", None) or "malformed YAML"
        raise ConfigError(f"{source}{where}: not valid YAML ({problem})") from None
    except RecursionError:
        raise ConfigError(f"{source}: not a {what} file: nested too deeply to read") from None
    if data is None:
        raise ConfigError(f"{source}: empty file" + (f"; {empty}" if empty else ""))
    return data


def _mission_from(root: _Node, base: Path, *, planner: str | None, seed: int | None) -> MissionFile:
    map_node = root.child("map", required=True)
    assert map_node is not None
    located = _is_located(map_node)
    map_source = _located_map_from(map_node, base) if located else _map_from(map_node, base)
    start_raw, goal_raw = root.raw("start", required=True), root.raw("goal", required=True)
    start_heading = None
    if root.has("start_heading"):
        start_heading = heading_index(root.raw("start_heading"), f"{root.source}: start_heading")
    moves = root.child("moves")
    max_turn, corner, any_angle = 90, False, True
    if moves is not None:
        if moves.has("max_turn_deg"):
            max_turn = check_turn_limit(moves.raw("max_turn_deg"), f"{root.source}: moves.max_turn_deg")
        corner = moves.boolean("corner_cutting", False)
        any_angle = moves.boolean("any_angle", True)
        moves.done()
    rules = MoveRules(max_turn_deg=max_turn, corner_cutting=corner, start_heading=start_heading)
    name, params, file_seed = _planner_from(root.child("planner"), root.source)
    if planner is not None:
        if planner not in PLANNER_NAMES:
            raise ConfigError(f"--planner must be one of {', '.join(PLANNER_NAMES)}, got {shown(planner)}")
        if planner != name:
            params = default_params(planner)
        name = planner
    geo_node = root.child("geo")
    if located and geo_node is not None:
        kind = "geotiff" if isinstance(map_source, GeoTiffMap) else "geojson"
        raise root.error(f"is not needed: {map_node.key(kind)} places the map on Earth by its CRS; "
                         "remove the geo section", "geo")
    geo = _geo_from(geo_node) if geo_node is not None else None
    vehicle_node = root.child("vehicle")
    vehicle = _vehicle_from(vehicle_node, max_turn) if vehicle_node is not None \
        else VehicleConfig(max_turn_deg=float(max_turn))
    on_earth = located or geo is not None
    start = _position_from(start_raw, on_earth, root, "start")
    goal = _position_from(goal_raw, on_earth, root, "goal")
    rally: tuple[GivenPosition, ...] = ()
    if root.has("rally"):
        items = root.raw("rally")
        if not isinstance(items, list):
            raise root.error("must be a list of [row, col] cells", "rally")
        rally = tuple(_position_from(c, on_earth, root, f"rally[{i}]") for i, c in enumerate(items))
    root.done()
    return MissionFile(source=root.source, map=map_source, start=start, goal=goal, rally=rally, rules=rules,
                       any_angle=any_angle, planner=name, params=params,
                       seed=seed if seed is not None else file_seed, geo=geo, vehicle=vehicle)


def _position_from(value: Any, on_earth: bool, root: _Node, key: str) -> GivenPosition:
    """A cell given as [row, col], or as {lat_deg, lon_deg} on a map placed on Earth."""
    where = f"{root.source}: {key}"
    if not isinstance(value, dict):
        return GivenCell(_cell_value(value, where), where)
    if not on_earth:
        raise ConfigError(f"{where}: a position as lat_deg/lon_deg needs a map placed on Earth "
                          "(a geo section, or a GeoTIFF/GeoJSON map); give [row, col]")
    node = _Node(root.source, key, value)
    lat = node.number("lat_deg", lo=-90.0, hi=90.0)
    lon = node.number("lon_deg", lo=-180.0, hi=180.0)
    node.done()
    return GivenLatLon(lat, lon, where)


def _cell_value(value: Any, where: str) -> Cell:
    if (not isinstance(value, (list, tuple)) or len(value) != 2
            or any(isinstance(v, bool) or not isinstance(v, int) for v in value)):
        raise ConfigError(f"{where} must be [row, col] with whole numbers, got {shown(value)}")
    return int(value[0]), int(value[1])


def _map_from(node: _Node, base: Path) -> GridFile | InlineRows:
    has_file, has_rows = node.has("file"), node.has("rows")
    if has_file == has_rows:
        raise node.error("needs exactly one of 'file' (a .map, .pgm/.png or 0/1 matrix file) or 'rows'")
    one_is_free = node.boolean("one_is_free", True)
    threshold = node.number("threshold", 0.5, lo=0.0, hi=1.0)
    fmt = node.choice("format", ("movingai", "matrix", "image"), None) if node.has("format") else None
    if has_rows:
        rows = node.raw("rows")
        if not isinstance(rows, list):
            raise node.error("must be a list of strings or of 0/1 lists", "rows")
        node.done()
        return InlineRows(rows=tuple(rows), one_is_free=one_is_free, where=f"{node.source}: map.rows")
    file = node.raw("file")
    if not isinstance(file, str) or not file:
        raise node.error(f"must be a file name, got {_kind(file)}", "file")
    node.done()
    map_path = _beside(base, file)
    suffix = map_path.suffix.lower()
    fmt = fmt or ("movingai" if suffix == ".map" else "image" if suffix in (".pgm", ".png") else "matrix")
    return GridFile(path=map_path, format=fmt, one_is_free=one_is_free, threshold=threshold,
                    where=f"{node.source}: {node.key('file')}")


_LOCATED_KINDS = ("geotiff", "geojson")


def _is_located(node: _Node) -> bool:
    return any(node.has(k) for k in _LOCATED_KINDS)


def _located_map_from(node: _Node, base: Path) -> GeoTiffMap | GeoJsonMap:
    kinds = [k for k in _LOCATED_KINDS if node.has(k)]
    others = [k for k in ("file", "rows") if node.has(k)]
    if len(kinds) + len(others) != 1:
        raise node.error("needs exactly one of 'file', 'rows', 'geotiff' or 'geojson'")

    def path_of(value: Any, key: str) -> Path:
        if not isinstance(value, str) or not value:
            raise node.error(f"must be a file name, got {_kind(value)}", key)
        return _beside(base, value)

    def files(key: str) -> tuple[ZoneFile, ...]:
        value = node.raw(key, [])
        listed = value if isinstance(value, list) else [value]
        return tuple(ZoneFile(path_of(v, key), f"{node.source}: {node.key(key)}: {v}") for v in listed)

    clearance = node.number("clearance_m", 10.0, lo=0.0, hi=10000.0)
    ground = node.number("ground_alt_m", None, lo=-500.0, hi=9000.0) if node.has("ground_alt_m") else None
    if kinds[0] == "geotiff":
        target = node.raw("geotiff")
        where = f"{node.source}: {node.key('geotiff')}: {target}"
        values = node.choice("values", ("height", "obstacle"))
        path = path_of(target, "geotiff")
        no_fly = files("no_fly")
        node.done()
        return GeoTiffMap(path=path, where=where, values=values, no_fly=no_fly, clearance_m=clearance,
                          ground_alt_m=ground)
    found = files("geojson")
    if not found:
        raise node.error("must name at least one GeoJSON file", "geojson")
    no_fly = files("no_fly")
    cell_size = node.number("cell_size_m", lo=0.0, hi=10000.0, lo_open=True)
    padding = node.number("padding_m", 0.0, lo=0.0, hi=100000.0)
    node.done()
    return GeoJsonMap(files=found, no_fly=no_fly, cell_size_m=cell_size, padding_m=padding, clearance_m=clearance,
                      ground_alt_m=ground)


def default_params(planner: str) -> ColonyParams | BcacaParams | AcaParams | ExactParams:
    if planner == "bcaca":
        return ColonyParams()
    if planner == "bcaca-guided":
        return BcacaParams()
    if planner == "bcaca-paper":
        return BcacaParams(mode="paper", local_search=False)
    if planner == "aca":
        return AcaParams()
    return ExactParams()


def _planner_from(node: _Node | None, source: str) -> tuple[str, Any, int | None]:
    if node is None:
        return "bcaca", ColonyParams(), None
    name = node.choice("name", PLANNER_NAMES, "bcaca")
    seed = node.number("seed", None, lo=0, integer=True) if node.has("seed") else None
    defaults = default_params(name)
    values: dict[str, Any] = {}
    if name in ("bcaca", "bcaca-guided", "bcaca-paper"):
        if name == "bcaca-paper":
            values["mode"] = "paper"
        if name == "bcaca":
            for key in COLONY_SWITCHES:
                if node.has(key):
                    values[key] = node.boolean(key, True)
            if node.has("goal_temperature_cells"):
                values["goal_temperature_cells"] = node.number("goal_temperature_cells", lo=0.0, lo_open=True)
        if node.has("ants"):
            values["ants"] = _positive_int(node, "ants")
        if node.has("rounds"):
            values["rounds"] = _positive_int(node, "rounds")
        if node.has("r"):
            values["r"] = node.number("r", lo=0.0, hi=1.0, lo_open=True, hi_open=True)
        if node.has("rr"):
            values["rr"] = node.number("rr", lo=1.0, hi=50.0)
        if node.has("half_angle_deg"):
            values["half_angle_deg"] = node.number("half_angle_deg", lo=0.0, hi=180.0, lo_open=True)
        if node.has("alphas"):
            values["alphas"] = _alphas(node)
        if node.has("d0_cells"):
            values["d0_cells"] = node.number("d0_cells", lo=0.0, lo_open=True)
        if node.has("q"):
            values["q"] = node.number("q", lo=0.0, lo_open=True)
        if node.has("max_moves"):
            values["max_moves"] = _positive_int(node, "max_moves")
        if node.has("local_search"):
            values["local_search"] = node.boolean("local_search", True)
    elif name == "aca":
        if node.has("ants"):
            values["ants"] = _positive_int(node, "ants")
        if node.has("rounds"):
            values["rounds"] = _positive_int(node, "rounds")
        for key, kw in (("alpha", {"lo": 0.0}), ("beta", {"lo": 0.0}),
                        ("rho", {"lo": 0.0, "hi": 1.0, "lo_open": True, "hi_open": True}),
                        ("q", {"lo": 0.0, "lo_open": True})):
            if node.has(key):
                values[key] = node.number(key, **kw)
        if node.has("max_moves"):
            values["max_moves"] = _positive_int(node, "max_moves")
        if node.has("tabu"):
            values["tabu"] = node.boolean("tabu", True)
    node.done()
    known = {f.name for f in fields(defaults)}
    return name, type(defaults)(**{**{k: getattr(defaults, k) for k in known}, **values}), seed


def _positive(node: _Node, key: str) -> bool:
    value = node.data.get(key)
    if isinstance(value, (int, float)) and not isinstance(value, bool) and value <= 0:
        raise node.error(f"must be > 0, got {shown(value)}", key)
    return True


# Far beyond any useful colony, but bounded: a typo of a few zeros must be an
# error, not hours of planning or an allocation numpy refuses.
_INT_LIMITS = {"ants": 10_000, "rounds": 10_000, "max_moves": 1_000_000}


def _positive_int(node: _Node, key: str) -> int:
    _positive(node, key)
    return node.number(key, lo=1, hi=_INT_LIMITS.get(key), integer=True)


def _alphas(node: _Node) -> tuple[float, float, float]:
    value = node.raw("alphas")
    where = node.key("alphas")
    if (not isinstance(value, list) or len(value) != 3
            or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)
                   for v in value)):
        raise ConfigError(f"{node.source}: {where} must be a list of three numbers a1, a2, a3, got {shown(value)}")
    if any(v < 0 for v in value):
        raise ConfigError(f"{node.source}: {where} must all be >= 0, got {shown(value)}")
    if abs(sum(value) - 1.0) > 1e-6:
        raise ConfigError(f"{node.source}: {where} must sum to 1, got {shown(value)} (sum {sum(value):g})")
    return float(value[0]), float(value[1]), float(value[2])


def _geo_from(node: _Node) -> GeoConfig:
    origin = node.child("origin", required=True)
    assert origin is not None
    lat = origin.number("lat_deg", lo=-90.0, hi=90.0)
    lon = origin.number("lon_deg", lo=-180.0, hi=180.0)
    alt = origin.number("alt_m", 0.0, lo=-500.0, hi=9000.0)
    origin.done()
    geo = GeoConfig(
        origin_lat_deg=lat, origin_lon_deg=lon, origin_alt_m=alt,
        origin_at=node.choice("origin_at", ORIGIN_CORNERS, "top-left"),
        cell_size_m=node.number("cell_size_m", 10.0, lo=0.0, hi=10000.0, lo_open=True),
        rotation_deg=node.number("rotation_deg", 0.0, lo=-360.0, hi=360.0),
    )
    node.done()
    return geo


_COPTER_KEYS = ("accel_m_s2", "waypoint_radius_m")
_PLANE_KEYS = ("bank_limit_deg", "turn_radius_m", "wp_radius_m", "loiter_radius_m", "l1_period_s", "l1_damping",
               "takeoff_pitch_deg", "takeoff_dist_m", "takeoff_ground_m", "climb_rate_m_s", "glide_slope_deg",
               "landing_approach_m", "flare_alt_m",
               "flare_sec_s", "rollout_m")


def _vehicle_from(node: _Node, max_turn_default: int) -> VehicleConfig:
    pinned = frozenset(map(str, node.data))
    vehicle_type = node.choice("type", VEHICLE_TYPES, "copter")
    plane = vehicle_type == "plane"
    for key in _COPTER_KEYS if plane else _PLANE_KEYS:
        if node.has(key):
            raise node.error(f"is a {'copter' if plane else 'plane'} key; vehicle.type is {vehicle_type}", key)
    defaults: Kinematics = PlaneKinematics() if plane else CopterKinematics()
    speed = None
    if node.has("cruise_speed_m_s"):
        raw = node.data.get("cruise_speed_m_s")
        speed = None if raw is None else node.number("cruise_speed_m_s", lo=0.0, hi=100.0, lo_open=True)
        node.data.pop("cruise_speed_m_s", None)
    else:
        speed = defaults.cruise_speed_m_s if plane else VehicleConfig.cruise_speed_m_s
    takeoff_alt = node.number("takeoff_alt_m", PlaneKinematics.takeoff_alt_m if plane else 20.0,
                              lo=0.0, hi=10000.0, lo_open=True)
    kinematics = _plane_from(node, speed, takeoff_alt) if plane else _copter_from(node, speed)
    vehicle = VehicleConfig(
        firmware=node.choice("firmware", FIRMWARES, "ardupilot"),
        vehicle_type=vehicle_type,
        takeoff_alt_m=takeoff_alt,
        cruise_alt_m=node.number("cruise_alt_m", 30.0, lo=0.0, hi=10000.0, lo_open=True),
        cruise_speed_m_s=speed,
        acceptance_radius_m=node.number("acceptance_radius_m", 2.0, lo=0.0, hi=1000.0, lo_open=True),
        max_turn_deg=node.number("max_turn_deg", float(max_turn_default), lo=0.0, hi=180.0, lo_open=True),
        end_action=node.choice("end_action", END_ACTIONS, "RTL"),
        clearance_margin_m=node.number("clearance_margin_m", VehicleConfig.clearance_margin_m, lo=0.0, hi=1000.0),
        kinematics=kinematics,
        pinned=pinned,
    )
    node.done()
    return vehicle


def _copter_from(node: _Node, speed: float | None) -> CopterKinematics:
    d = CopterKinematics()
    return CopterKinematics(
        cruise_speed_m_s=d.cruise_speed_m_s if speed is None else speed,
        accel_m_s2=node.number("accel_m_s2", d.accel_m_s2, lo=0.0, hi=100.0, lo_open=True),
        waypoint_radius_m=node.number("waypoint_radius_m", d.waypoint_radius_m, lo=0.0, hi=1000.0),
    )


def _plane_from(node: _Node, speed: float | None, takeoff_alt_m: float) -> PlaneKinematics:
    d = PlaneKinematics()
    radius = node.number("turn_radius_m", None, lo=0.0, hi=10000.0, lo_open=True) if node.has("turn_radius_m") else None
    if radius is not None and node.has("bank_limit_deg"):
        raise node.error("and turn_radius_m both give the turn radius; give one of them", "bank_limit_deg")
    approach = None
    if node.has("landing_approach_m"):
        if node.has("glide_slope_deg"):
            raise node.error("and landing_approach_m both give the final approach; give one of them", "glide_slope_deg")
        approach = node.number("landing_approach_m", lo=0.0, hi=100000.0, lo_open=True)
    return PlaneKinematics(
        cruise_speed_m_s=d.cruise_speed_m_s if speed is None else speed,
        bank_limit_deg=node.number("bank_limit_deg", d.bank_limit_deg, lo=0.0, hi=89.0, lo_open=True),
        turn_radius_given_m=radius,
        wp_radius_m=node.number("wp_radius_m", d.wp_radius_m, lo=0.0, hi=10000.0, lo_open=True),
        loiter_radius_m=node.number("loiter_radius_m", d.loiter_radius_m, lo=0.0, hi=10000.0, lo_open=True),
        l1_period_s=node.number("l1_period_s", d.l1_period_s, lo=1.0, hi=60.0),
        l1_damping=node.number("l1_damping", d.l1_damping, lo=0.6, hi=1.0),
        takeoff_pitch_deg=node.number("takeoff_pitch_deg", d.takeoff_pitch_deg, lo=0.0, hi=45.0, lo_open=True),
        takeoff_alt_m=takeoff_alt_m,
        takeoff_dist_m=node.number("takeoff_dist_m", d.takeoff_dist_m, lo=0.0, hi=100000.0),
        takeoff_ground_m=node.number("takeoff_ground_m", d.takeoff_ground_m, lo=0.0, hi=100000.0),
        climb_rate_m_s=node.number("climb_rate_m_s", d.climb_rate_m_s, lo=0.0, hi=100.0, lo_open=True),
        glide_slope_deg=node.number("glide_slope_deg", d.glide_slope_deg, lo=0.0, hi=45.0, lo_open=True),
        landing_approach_given_m=approach,
        flare_alt_m=node.number("flare_alt_m", d.flare_alt_m, lo=0.0, hi=100.0),
        flare_sec_s=node.number("flare_sec_s", d.flare_sec_s, lo=0.0, hi=60.0),
        rollout_m=node.number("rollout_m", d.rollout_m, lo=0.0, hi=10000.0),
    )
