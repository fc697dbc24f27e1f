"""A planned grid path -> a turn-limited waypoint mission with MAVLink meaning.

Waypoints sit at cell centres where the path changes direction (straight runs
of cells are merged), plus the start and the goal. From the path to the items
the builder works in one local frame, metres east and north of the geo origin
(bcaca_mav.mission.enu), where the grid is flat. The track is predicted on
that plane in the grid's own axes, map metres (bcaca_mav.mission.obstacles,
where the obstacles are), and a landing's approach point joins the waypoints
in the local frame. Latitude/longitude are made once, where the items are
made. The turn at every waypoint, the angle between the leg flown into it
and the leg flown out of it, must not exceed ``vehicle.max_turn_deg``;
otherwise `TurnLimitError` names the waypoint and its angle. Nothing is
smoothed or dropped to make a path fit: a path that turns too sharply is
refused.

On the map, grid turns are whole multiples of 45 degrees. On the Earth they
come out a little off: measured on the geodetic legs (each leg as east/north
in the tangent plane at its waypoint, pymap3d; :func:`turn_angles_deg`, as
`show` measures a mission), the flat map bends over the ellipsoid by ~1e-4
degrees at 10 km from the origin; and the items carry the positions rounded to
1e-7 degrees (at most `E7_ROUNDING_M` away), which can change a turn by up to
:func:`rounding_tolerance_deg` (at most 0.18 degrees between 10 m legs), too
little to matter to a vehicle that accepts a waypoint within metres. The
check allows `TURN_TOLERANCE_DEG`, above the bend and far below the 45 degrees
between two possible grid turns.

Items, in order (ArduPilot; PX4 is the same without the home item):

0. home: NAV_WAYPOINT, frame GLOBAL (0), the start cell at the geo origin's
   altitude (AMSL). ArduPilot overwrites it with its real home; it is also
   ``Mission.home``.
1. NAV_TAKEOFF at the start cell, ``takeoff_alt_m`` (param1: minimum pitch,
   15 degrees for planes, 0 for copters).
2. DO_CHANGE_SPEED (only when ``cruise_speed_m_s`` is set): param1 speed type
   (1 ground speed for copters, 0 airspeed for planes), param2 m/s, param3 -1
   (throttle unchanged), frame MISSION (2).
3. NAV_WAYPOINT at each turn point after the start, and the goal, at
   ``cruise_alt_m``: param2 the acceptance radius, param4 the yaw (the bearing
   of the leg flown into it, whole degrees, so a PX4 copter faces where it
   flies; measured between the items' own rounded positions). On ArduPilot
   only what it keeps (see `ArduPilotStorage`).
4. the end action: RTL (frame MISSION, no coordinates), LAND at the goal
   (altitude 0), or NAV_LOITER_UNLIM at the goal at cruise altitude. A plane
   lands with DO_LAND_START, an approach waypoint on the final leg and
   NAV_LAND; where that straight approach does not fit the map, with
   DO_LAND_START, NAV_LOITER_TO_ALT (a loiter-down tangent to the final leg)
   and NAV_LAND (bcaca_mav.vehicle, bcaca_mav.mission.track).

ArduPilot does not keep every field of an item (AP_Mission packs each command
into a few bytes); a value it drops would read back as something else and
mislead whoever reads the file. So for ArduPilot the builder emits what the
vehicle will hold, and warns where that loses a configured value.

Frames: items with a position use MAV_FRAME_GLOBAL_RELATIVE_ALT (3), as
QGroundControl stores them; the integer coordinates are those a
MISSION_ITEM_INT carries (degrees * 1e7, rounded, range-checked), so frame 3
and its *_INT twin 6 mean the same item. The end action's own manoeuvre (the
flight home after RTL) is the autopilot's and is not turn-checked.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import shapely
from pymavlink.dialects.v20 import common as mavlink
from shapely.geometry import Point

from bcaca_mav.config import GeoConfig, MissionConfig, VehicleConfig
from bcaca_mav.errors import ConfigError, NoPathError, TurnLimitError, UnflyableError
from bcaca_mav.geo import FLAT_MAP_LIMIT_M, check_geo, leg_enu, map_extent_m
from bcaca_mav.grid import Cell
from bcaca_mav.mission.coords import NAV_POSITION_COMMANDS
from bcaca_mav.mission.enu import EnuPath, bearing_deg, turn_deg
from bcaca_mav.mission.fence import fence_items
from bcaca_mav.mission.items import Firmware, Mission, MissionItem
from bcaca_mav.mission.obstacles import MapObstacles, cell_xy
from bcaca_mav.mission.smooth import smooth_path
from bcaca_mav.mission.track import PredictedTrack, check_track, predict_track
from bcaca_mav.planning.moves import DIRECTIONS
from bcaca_mav.planning.result import PlanResult
from bcaca_mav.vehicle import PlaneKinematics

log = logging.getLogger(__name__)

TURN_TOLERANCE_DEG = 1e-3

#: How far rounding to 1e-7 degrees can move a point: half a unit in latitude
#: and in longitude (1e-7 degrees of latitude are 1.11 cm, of longitude at most that).
E7_ROUNDING_M = 0.5e-7 * 111_320.0 * 2 ** 0.5

FRAME_REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
FRAME_MISSION = mavlink.MAV_FRAME_MISSION


def waypoints_from_path(path: Sequence[Cell]) -> tuple[Cell, ...]:
    """The start, every cell where the direction of travel changes, and the goal."""
    cells = [tuple(map(int, c)) for c in path]
    if len(cells) <= 2:
        return tuple(cells)  # type: ignore[arg-type]
    kept = [cells[0]]
    for prev, cell, nxt in zip(cells, cells[1:], cells[2:]):
        if (cell[0] - prev[0], cell[1] - prev[1]) != (nxt[0] - cell[0], nxt[1] - cell[1]):
            kept.append(cell)
    kept.append(cells[-1])
    return tuple(kept)  # type: ignore[arg-type]


def turn_angles_deg(lat_deg, lon_deg, alt_m: float = 0.0) -> np.ndarray:
    """The turn at each inner vertex of a polyline at altitude ``alt_m`` (AMSL)
    in degrees (0 = straight on, 180 = straight back), shape (n - 2,). Both
    legs are taken as east/north in the tangent plane at the vertex."""
    lat = np.asarray(lat_deg, dtype=float)
    lon = np.asarray(lon_deg, dtype=float)
    if lat.size < 3:
        return np.zeros(0)
    e_in, n_in = leg_enu(lat[1:-1], lon[1:-1], lat[:-2], lon[:-2], alt_m)   # vertex -> previous
    e_out, n_out = leg_enu(lat[1:-1], lon[1:-1], lat[2:], lon[2:], alt_m)   # vertex -> next
    # The incoming direction is vertex - previous, i.e. minus (e_in, n_in).
    return turn_deg(-e_in, -n_in, e_out, n_out)


def _legs(lat_deg, lon_deg, alt_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Each leg of a polyline as (east_m, north_m) in the tangent plane at its start."""
    lat = np.asarray(lat_deg, dtype=float)
    lon = np.asarray(lon_deg, dtype=float)
    if lat.size < 2:
        return np.zeros(0), np.zeros(0)
    return leg_enu(lat[:-1], lon[:-1], lat[1:], lon[1:], alt_m)


def leg_lengths_m(lat_deg, lon_deg, alt_m: float = 0.0) -> np.ndarray:
    """Horizontal length of each leg of a polyline at altitude ``alt_m``, metres, shape (n - 1,)."""
    return np.hypot(*_legs(lat_deg, lon_deg, alt_m))


def leg_bearings_deg(lat_deg, lon_deg, alt_m: float = 0.0) -> np.ndarray:
    """Compass bearing of each leg at its start (0 = north, clockwise), shape (n - 1,)."""
    return bearing_deg(*_legs(lat_deg, lon_deg, alt_m))


def rounding_tolerance_deg(leg_in_m, leg_out_m) -> np.ndarray:
    """The most that rounding both ends of two legs to 1e-7 degrees can change
    the turn between them (degrees): each leg's direction by 2 * E7_ROUNDING_M / length."""
    return np.degrees(2 * E7_ROUNDING_M / np.asarray(leg_in_m, dtype=float)
                      + 2 * E7_ROUNDING_M / np.asarray(leg_out_m, dtype=float))


def check_turns(lat_deg, lon_deg, max_turn_deg: float, names: Sequence[str] | None = None,
                alt_m: float = 0.0) -> np.ndarray:
    """The turn angles of the polyline; TurnLimitError at the first one above
    ``max_turn_deg`` (+ TURN_TOLERANCE_DEG). ``names`` label the vertices."""
    return check_turn_angles(turn_angles_deg(lat_deg, lon_deg, alt_m), max_turn_deg, names)


def check_turn_angles(angles: np.ndarray, max_turn_deg: float, names: Sequence[str] | None = None) -> np.ndarray:
    """``angles`` (the turns at a polyline's inner vertices, degrees); TurnLimitError
    at the first one above ``max_turn_deg`` (+ TURN_TOLERANCE_DEG)."""
    over = np.flatnonzero(angles > max_turn_deg + TURN_TOLERANCE_DEG)
    if over.size:
        i = int(over[0]) + 1
        name = names[i] if names is not None else f"vertex {i}"
        raise TurnLimitError(f"{name} turns {angles[i - 1]:.1f} degrees, more than the vehicle's "
                             f"limit of {max_turn_deg:g} (vehicle.max_turn_deg); plan with "
                             f"moves.max_turn_deg <= {max_turn_deg:g}")
    return angles


class ArduPilotStorage:
    """The little the builder must know of what AP_Mission keeps (ArduPilot 4.x,
    AP_Mission::mavlink_int_to_mission_cmd; checked against ArduCopter SITL):

    - NAV_WAYPOINT: a copter keeps only the hold time (param1); the acceptance
      radius is WPNAV_RADIUS and the yaw follows WP_YAW_BEHAVIOR. A plane keeps
      the acceptance radius in a byte (whole metres, at most 255), not the yaw.
    - NAV_LAND param4 is kept as a direction: 0 reads back as 1.
    """

    LAND_PARAM4 = 1.0
    PLANE_RADIUS_MAX_M = 255

    @staticmethod
    def waypoint_radius_m(radius_m: float, plane: bool) -> float:
        if not plane:
            return 0.0
        return float(min(ArduPilotStorage.PLANE_RADIUS_MAX_M, int(radius_m)))


@dataclass(frozen=True)
class LoiterDown:
    """A loiter-down landing's NAV_LOITER_TO_ALT: the circle's radius, its direction
    (+1 clockwise seen from above, ArduPilot's positive radius; -1 counter-clockwise)
    and the altitude it descends to."""

    radius_m: float
    direction: int
    alt_m: float


def mission_items(x_e7: Sequence[int], y_e7: Sequence[int], vehicle: VehicleConfig, *,
                  home_alt_m: float, yaw_deg: Sequence[float], acceptance_m: Sequence[float] | None = None,
                  approach_e7: tuple[int, int] | None = None,
                  runway_bearing_deg: float = 0.0, loiter: LoiterDown | None = None) -> tuple[MissionItem, ...]:
    """The items for a waypoint polyline given as ints (degrees * 1e7): point 0
    is the start (home and takeoff), points 1.. the NAV_WAYPOINTs; ``yaw_deg``
    one per point (the first is unused). ``acceptance_m`` (one per point) replaces
    ``vehicle.acceptance_radius_m`` in the waypoints' param2. A plane landing
    (``approach_e7``, the approach waypoint) ends in DO_LAND_START, the approach
    waypoint and NAV_LAND instead of a waypoint at the goal; with ``loiter`` the
    approach point is a loiter-down's centre and NAV_LOITER_TO_ALT replaces the
    approach waypoint."""
    firmware = Firmware(vehicle.firmware)
    plane = vehicle.vehicle_type == "plane"
    kinematics = vehicle.kinematics
    ardupilot = firmware is Firmware.ARDUPILOT
    if ardupilot and not plane and vehicle.acceptance_radius_m != VehicleConfig.acceptance_radius_m:
        # Said loudly only for a radius someone chose; the default is dropped quietly.
        log.warning("vehicle.acceptance_radius_m %g: ArduCopter ignores it (set WPNAV_RADIUS on the vehicle "
                    "instead); the waypoints carry none", vehicle.acceptance_radius_m)
    start_x, start_y = int(x_e7[0]), int(y_e7[0])
    items: list[MissionItem] = []
    if ardupilot:
        items.append(MissionItem(command=mavlink.MAV_CMD_NAV_WAYPOINT, frame=mavlink.MAV_FRAME_GLOBAL,
                                 x=start_x, y=start_y, z=float(home_alt_m)))
    pitch = float(kinematics.takeoff_pitch_deg) if isinstance(kinematics, PlaneKinematics) else (15.0 if plane else 0.0)
    items.append(MissionItem(command=mavlink.MAV_CMD_NAV_TAKEOFF, frame=FRAME_REL, param1=pitch,
                             param4=float(runway_bearing_deg) if plane else 0.0,
                             x=start_x, y=start_y, z=float(vehicle.takeoff_alt_m)))
    if vehicle.cruise_speed_m_s is not None:
        items.append(MissionItem(command=mavlink.MAV_CMD_DO_CHANGE_SPEED, frame=FRAME_MISSION,
                                 param1=0.0 if plane else 1.0, param2=float(vehicle.cruise_speed_m_s),
                                 param3=-1.0))
    landing = approach_e7 is not None
    last = len(x_e7) - 1
    for i, (x, y, yaw) in enumerate(zip(x_e7[1:], y_e7[1:], yaw_deg[1:]), start=1):
        if landing and i == last:
            break  # the goal is the landing point
        radius = float(vehicle.acceptance_radius_m) if acceptance_m is None else float(acceptance_m[i])
        if ardupilot:
            kept = ArduPilotStorage.waypoint_radius_m(radius, plane)
            if plane and radius > ArduPilotStorage.PLANE_RADIUS_MAX_M:
                log.warning("waypoint %d switches %g m before the turn; ArduPlane keeps at most %g m, so it turns "
                            "later than predicted", i, radius, kept)
            radius = kept
        items.append(MissionItem(command=mavlink.MAV_CMD_NAV_WAYPOINT, frame=FRAME_REL,
                                 param2=radius, param4=0.0 if ardupilot else float(yaw),
                                 x=int(x), y=int(y), z=float(vehicle.cruise_alt_m)))
    end_x, end_y = int(x_e7[-1]), int(y_e7[-1])
    if landing:
        assert approach_e7 is not None
        # ArduPlane's landing sequence: DO_LAND_START marks it (RTL with RTL_AUTOLAND
        # jumps here); the descent runs on the slope from the approach waypoint's
        # height to NAV_LAND, along the final leg.
        items.append(MissionItem(command=mavlink.MAV_CMD_DO_LAND_START, frame=FRAME_REL, x=end_x, y=end_y))
        if loiter is not None:
            # NAV_LOITER_TO_ALT: param2 the radius (negative: counter-clockwise; AP_Mission
            # keeps whole metres and the sign as loiter_ccw), param4 1 = leave on the
            # tangent and fly the final leg from there (loiter_xtrack).
            items.append(MissionItem(command=mavlink.MAV_CMD_NAV_LOITER_TO_ALT, frame=FRAME_REL,
                                     param2=float(round(loiter.radius_m)) * loiter.direction, param4=1.0,
                                     x=int(approach_e7[0]), y=int(approach_e7[1]), z=float(loiter.alt_m)))
        else:
            items.append(MissionItem(command=mavlink.MAV_CMD_NAV_WAYPOINT, frame=FRAME_REL,
                                     param4=0.0 if ardupilot else float(yaw_deg[-1]),
                                     x=int(approach_e7[0]), y=int(approach_e7[1]), z=float(vehicle.cruise_alt_m)))
        items.append(MissionItem(command=mavlink.MAV_CMD_NAV_LAND, frame=FRAME_REL, param4=float(yaw_deg[-1]),
                                 x=end_x, y=end_y, z=0.0))
    elif vehicle.end_action == "RTL":
        items.append(MissionItem(command=mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, frame=FRAME_MISSION))
    elif vehicle.end_action == "LAND":
        items.append(MissionItem(command=mavlink.MAV_CMD_NAV_LAND, frame=FRAME_REL,
                                 param4=ArduPilotStorage.LAND_PARAM4 if ardupilot else 0.0,
                                 x=end_x, y=end_y, z=0.0))
    elif vehicle.end_action == "LOITER":
        items.append(MissionItem(command=mavlink.MAV_CMD_NAV_LOITER_UNLIM, frame=FRAME_REL,
                                 x=end_x, y=end_y, z=float(vehicle.cruise_alt_m)))
    else:
        raise ConfigError(f"vehicle.end_action must be one of RTL, LAND, LOITER, got {vehicle.end_action!r}")
    return tuple(items)


def rally_items(cells: Sequence[Cell], geo: GeoConfig, shape: tuple[int, int],
                alt_m: float) -> tuple[MissionItem, ...]:
    """NAV_RALLY_POINT items at cell centres, ``alt_m`` above home."""
    if not cells:
        return ()
    x, y = EnuPath.from_cells(cells, geo, shape).to_e7()
    return tuple(MissionItem(command=mavlink.MAV_CMD_NAV_RALLY_POINT, frame=FRAME_REL,
                             x=int(xi), y=int(yi), z=float(alt_m)) for xi, yi in zip(x, y))


@dataclass(frozen=True)
class FlightPlan:
    """The legs a mission flies and the track predicted along them.

    cells: the start, the waypoints and the goal (cell centres; after smoothing
    when the smoothed legs pass the checks). track: the predicted track in map
    metres (bcaca_mav.mission.track). smoothed: whether the any-angle legs were
    kept. names: how messages call each point."""

    cells: tuple[Cell, ...]
    track: PredictedTrack
    smoothed: bool
    names: tuple[str, ...]
    grid_waypoints: int


def _point_names(cells: Sequence[Cell], vehicle: VehicleConfig) -> list[str]:
    home_offset = 1 if vehicle.firmware == Firmware.ARDUPILOT.value else 0
    first_wp_seq = home_offset + 1 + (vehicle.cruise_speed_m_s is not None)
    plane_landing = vehicle.vehicle_type == "plane" and vehicle.end_action == "LAND"
    names = ["the start (takeoff) " + str(cells[0])]
    for k, cell in enumerate(cells[1:], start=1):
        if plane_landing and k == len(cells) - 1:
            names.append(f"the landing point (mission item {first_wp_seq + k + 1}, cell {cell})")
        else:
            names.append(f"waypoint {k} (mission item {first_wp_seq + k - 1}, cell {cell})")
    return names


def _unflyable_hint(config: MissionConfig) -> str:
    assert config.geo is not None
    k = config.vehicle.kinematics
    cell = config.geo.cell_size_m
    if isinstance(k, PlaneKinematics):
        return (f"cell_size_m {cell:g} is too small for a plane at {k.cruise_speed_m_s:g} m/s "
                f"(turn radius {k.turn_radius_m:.0f} m)")
    return f"vehicle.waypoint_radius_m {k.waypoint_radius_m:g} is too large for legs of cell_size_m {cell:g}"


def runway_direction(config: MissionConfig) -> tuple[float, float] | None:
    """The start heading in map metres (x = col, y = row), or None (the first leg's direction)."""
    h = config.rules.start_heading
    if h is None:
        return None
    dr, dc = DIRECTIONS[h]
    return float(dc), float(dr)


def predict_cells(config: MissionConfig, cells: Sequence[Cell], obstacles: MapObstacles,
                  margin_only: MapObstacles | None = None, landing: str = "straight",
                  loiter_side: int = 1) -> PredictedTrack:
    """The predicted track along waypoint cells, checked: the turn limit, the room
    of every turn, the takeoff and landing, and the clearance margin plus the
    prediction's error (``obstacles``; for a vehicle whose error is confined to
    its corners, that only near them and ``margin_only`` elsewhere); a plane
    lands as ``landing`` says (straight, or loiter on ``loiter_side``).
    TurnLimitError or UnflyableError otherwise."""
    geo, vehicle = config.geo, config.vehicle
    assert geo is not None
    names = _point_names(cells, vehicle)
    # On the map itself, where a grid turn is exactly what the planner turned; the
    # items' geodetic turns differ by the bend and the rounding (module docstring).
    check_turn_angles(EnuPath.from_cells(cells, geo, config.grid.shape).turn_angles_deg(),
                      vehicle.max_turn_deg, names)
    xy = cell_xy(cells, geo.cell_size_m)
    zone_m = vehicle.kinematics.track_error_zone_m
    if zone_m is not None and margin_only is not None:
        corners = shapely.unary_union([Point(p).buffer(zone_m) for p in xy[1:-1]])
        obstacles = replace(obstacles, blocked=shapely.unary_union([margin_only.blocked,
                                                                    obstacles.blocked.intersection(corners)]))
        shapely.prepare(obstacles.blocked)

    track = predict_track(xy, vehicle.kinematics, end_action=vehicle.end_action, cruise_alt_m=vehicle.cruise_alt_m,
                          runway_dir_xy=runway_direction(config), names=names, hint=_unflyable_hint(config),
                          landing=landing, loiter_side=loiter_side)
    check_track(track, obstacles, names, error_m=vehicle.kinematics.track_error_m)
    return track


def flight_plan(config: MissionConfig, result: PlanResult) -> FlightPlan:
    """The legs to fly for a planned path: the any-angle (smoothed) legs when they
    pass every check, else the planned grid waypoints; a plane lands straight
    if either does so, else by a loiter-down. The error of the planned
    waypoints when nothing passes (with the loiter-down's, for a plane)."""
    geo, vehicle = config.geo, config.vehicle
    assert geo is not None
    # Legs and the predicted track keep the margin plus the prediction's known error, so
    # that the flown track keeps the margin itself.
    obstacles = MapObstacles.from_grid(config.grid, geo.cell_size_m,
                                       vehicle.clearance_margin_m + vehicle.kinematics.track_error_m)
    margin_only = None
    if vehicle.kinematics.track_error_zone_m is not None:
        margin_only = MapObstacles.from_grid(config.grid, geo.cell_size_m, vehicle.clearance_margin_m)
    grid_cells = waypoints_from_path(result.path)
    smoothed = smooth_path(result.path, obstacles) if config.any_angle else grid_cells
    legs = ([smoothed] if smoothed != grid_cells else []) + [grid_cells]
    landings = [("straight", 1)]
    if vehicle.vehicle_type == "plane" and vehicle.end_action == "LAND":
        # Where no straight approach fits: a loiter-down on either side of the final leg.
        landings += [("loiter", 1), ("loiter", -1)]
    failed: dict[str, Exception] = {}
    for landing, side in landings:
        for cells in legs:
            try:
                track = predict_cells(config, cells, obstacles, margin_only, landing, side)
            except (UnflyableError, TurnLimitError) as e:
                log.info("%s: the %s legs with a %s landing do not pass (%s)", config.source,
                         "any-angle" if cells is not grid_cells else "grid", landing, e)
                if cells is grid_cells:
                    failed.setdefault(landing, e)
                continue
            return FlightPlan(cells=cells, track=track, smoothed=cells is not grid_cells,
                              names=tuple(_point_names(cells, vehicle)), grid_waypoints=len(grid_cells) - 1)
    straight = failed["straight"]
    if "loiter" not in failed or isinstance(straight, TurnLimitError):
        raise straight
    raise UnflyableError(f"{straight}; no loiter-down fits either: {failed['loiter']}")


def build_mission(config: MissionConfig, result: PlanResult, *, fence: bool = False) -> Mission:
    """The mission for a planned path (see the module docstring); with ``fence``
    also the geofence (map boundary included, obstacles excluded). Rally points
    come from ``config.rally``. Raises ConfigError without a geo section,
    NoPathError for an unsuccessful result, TurnLimitError for a turn above the
    vehicle's limit, UnflyableError for a mission whose predicted track does
    not fit the map (bcaca_mav.mission.track)."""
    geo = config.geo
    if geo is None:
        raise ConfigError(f"{config.source}: geo is missing; a mission needs "
                          "geo: {origin: {lat_deg, lon_deg, alt_m}, cell_size_m} to place the map on Earth")
    grid = config.grid
    check_geo(geo, grid.shape)
    if map_extent_m(geo, grid.shape) > FLAT_MAP_LIMIT_M:
        log.warning("%s: the map is %.0f m across; cells far from the origin are placed less "
                    "exactly beyond %.0f m", config.source, map_extent_m(geo, grid.shape), FLAT_MAP_LIMIT_M)
    if not result.success or not result.path:
        raise NoPathError(f"{config.source}: the {result.planner} planner found no path; nothing to build")
    vehicle = config.vehicle
    try:
        plan = flight_plan(config, result)
    except (UnflyableError, TurnLimitError) as e:
        raise type(e)(f"{config.source}: {e}") from None
    cells = plan.cells
    points = EnuPath.from_cells(cells, geo, grid.shape)
    acceptance = None
    approach_at = None
    loiter = None
    plane = vehicle.vehicle_type == "plane"
    if plane:
        # ArduPlane switches within param2 metres (a byte) when it is set: where the turn begins.
        acceptance = [min(255.0, float(math.ceil(v - 1e-6))) if v > 0 else 0.0 for v in plan.track.switch_m]
        landing_xy = plan.track.approach_xy if plan.track.loiter is None else plan.track.loiter[:2]
        if landing_xy is not None:
            approach_at = EnuPath.from_map_xy(landing_xy, geo, grid.shape)
        if plan.track.loiter is not None:
            loiter = LoiterDown(radius_m=plan.track.loiter[2], direction=plan.track.loiter[3],
                                alt_m=vehicle.kinematics.loiter_land_alt_m)
    # Latitude/longitude, once for every position the items carry.
    x, y = (points if approach_at is None else points.then(approach_at)).to_e7()
    approach = None
    if approach_at is not None:
        approach = (int(x[-1]), int(y[-1]))
        x, y = x[:-1], y[:-1]
    # The yaw on the items' rounded positions, not the map's: it is the bearing a reader of
    # the mission measures for the leg (`show`), and the two differ by up to the rounding
    # (0.09 degrees on a 10 m leg) plus the meridians' convergence (0.06 degrees 10 km
    # east of the origin at 35 degrees), enough to round to another whole degree.
    yaw = np.concatenate(([0.0], np.round(leg_bearings_deg(x / 1e7, y / 1e7, geo.origin_alt_m)) % 360.0))
    runway = 0.0
    if plane:
        runway_xy = runway_direction(config)
        if runway_xy is None:
            runway = float(yaw[1]) if len(yaw) > 1 else 0.0
        else:
            (e,), (n,) = EnuPath.from_cells([(0.0, 0.0), (runway_xy[1], runway_xy[0])], geo, grid.shape).legs_m()
            # math's atan2, not numpy's: they differ in the last bit now and then, and a
            # bearing on a tie (rotation_deg 0.5) would round the other way.
            runway = float(round(math.degrees(math.atan2(e, n))) % 360.0)
    items = mission_items(x, y, vehicle, home_alt_m=geo.origin_alt_m, yaw_deg=yaw, acceptance_m=acceptance,
                          approach_e7=approach, runway_bearing_deg=runway, loiter=loiter)
    fence_part = fence_items(grid, geo) if fence else ()
    rally = rally_items(config.rally, geo, grid.shape, vehicle.cruise_alt_m)
    home = (int(x[0]) / 1e7, int(y[0]) / 1e7, float(geo.origin_alt_m))
    log.info("%s: %d path cells -> %d waypoints (%d on the grid), %d mission items", config.source,
             len(result.path), len(cells) - 1, plan.grid_waypoints, len(items))
    return Mission(items=items, fence=fence_part, rally=rally, firmware=Firmware(vehicle.firmware),
                   home=home)


def mission_polyline(mission: Mission) -> tuple[list[int], np.ndarray, np.ndarray]:
    """The positions a mission flies through: (item seqs, lat_deg, lon_deg) of
    its positional NAV items in order (home excluded), consecutive duplicates
    (a LAND at the last waypoint) folded into the first."""
    start = 1 if mission.firmware is Firmware.ARDUPILOT and mission.items else 0
    seqs: list[int] = []
    pts: list[tuple[int, int]] = []
    for seq, item in enumerate(mission.items[start:], start=start):
        if item.command not in NAV_POSITION_COMMANDS:
            continue
        if pts and pts[-1] == (item.x, item.y):
            continue
        seqs.append(seq)
        pts.append((item.x, item.y))
    arr = np.asarray(pts, dtype=float).reshape(-1, 2)
    return seqs, arr[:, 0] / 1e7, arr[:, 1] / 1e7

