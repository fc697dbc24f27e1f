"""A planned grid path -> a turn-limited waypoint mission with MAVLink meaning.

Waypoints sit at cell centres where the path changes direction (straight runs
of cells are merged), plus the start and the goal. The turn at every waypoint,
the angle between the leg flown into it and the leg flown out of it, is
measured on the geodetic legs (each leg as east/north in the tangent plane at
the waypoint, pymap3d) and must not exceed ``vehicle.max_turn_deg``; otherwise
`TurnLimitError` names the waypoint and its angle. Nothing is smoothed or
dropped to make a path fit: a path that turns too sharply is refused.

Grid turns are whole multiples of 45 degrees; on the Earth they come out a
little off (the flat map bends over the ellipsoid: ~1e-4 degrees at 10 km from
the origin), so the check allows `TURN_TOLERANCE_DEG`, far below the 45
degrees between two possible grid turns. The check runs on the cell centres'
exact latitudes/longitudes; the items then carry them rounded to 1e-7 degrees
(at most `E7_ROUNDING_M` away), which can change a turn by up to
:func:`rounding_tolerance_deg` (at most 0.18 degrees between 10 m legs), too little
to matter to a vehicle that accepts a waypoint within metres.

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
   flies). On ArduPilot only what it keeps (see `ArduPilotStorage`).
4. the end action: RTL (frame MISSION, no coordinates), LAND at the goal
   (altitude 0), or NAV_LOITER_UNLIM at the goal at cruise altitude.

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
from collections.abc import Sequence

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from bcaca_mav.config import GeoConfig, MissionConfig, VehicleConfig
from bcaca_mav.errors import ConfigError, NoPathError, TurnLimitError
from bcaca_mav.geo import FLAT_MAP_LIMIT_M, cell2geodetic, check_geo, leg_enu, map_extent_m
from bcaca_mav.grid import Cell
from bcaca_mav.mission.coords import NAV_POSITION_COMMANDS, deg_to_e7
from bcaca_mav.mission.fence import fence_items
from bcaca_mav.mission.items import Firmware, Mission, MissionItem
from bcaca_mav.planning.result import PlanResult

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
    if np.any(np.hypot(e_in, n_in) == 0) or np.any(np.hypot(e_out, n_out) == 0):
        raise ValueError("a polyline with two equal consecutive points has no turn angle there")
    # The incoming direction is vertex - previous, i.e. minus (e_in, n_in).
    cross = (-e_in) * n_out - (-n_in) * e_out
    dot = (-e_in) * e_out + (-n_in) * n_out
    return np.degrees(np.abs(np.arctan2(cross, dot)))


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
    e, n = _legs(lat_deg, lon_deg, alt_m)
    return np.degrees(np.arctan2(e, n)) % 360.0


def rounding_tolerance_deg(leg_in_m, leg_out_m) -> np.ndarray:
    """The most that rounding both ends of two legs to 1e-7 degrees can change
    the turn between them (degrees): each leg's direction by 2 * E7_ROUNDING_M / length."""
    return np.degrees(2 * E7_ROUNDING_M / np.asarray(leg_in_m, dtype=float)
                      + 2 * E7_ROUNDING_M / np.asarray(leg_out_m, dtype=float))


def check_turns(lat_deg, lon_deg, max_turn_deg: float, names: Sequence[str] | None = None,
                alt_m: float = 0.0) -> np.ndarray:
    """The turn angles of the polyline; TurnLimitError at the first one above
    ``max_turn_deg`` (+ TURN_TOLERANCE_DEG). ``names`` label the vertices."""
    angles = turn_angles_deg(lat_deg, lon_deg, alt_m)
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


def mission_items(x_e7: Sequence[int], y_e7: Sequence[int], vehicle: VehicleConfig, *,
                  home_alt_m: float, yaw_deg: Sequence[float]) -> tuple[MissionItem, ...]:
    """The items for a waypoint polyline given as ints (degrees * 1e7): point 0
    is the start (home and takeoff), points 1.. the NAV_WAYPOINTs; ``yaw_deg``
    one per point (the first is unused)."""
    firmware = Firmware(vehicle.firmware)
    plane = vehicle.vehicle_type == "plane"
    ardupilot = firmware is Firmware.ARDUPILOT
    radius_m = float(vehicle.acceptance_radius_m)
    if ardupilot:
        radius_m = ArduPilotStorage.waypoint_radius_m(radius_m, plane)
        if radius_m != vehicle.acceptance_radius_m:
            # Said loudly only for a radius someone chose; the default is dropped quietly.
            chosen = vehicle.acceptance_radius_m != VehicleConfig.acceptance_radius_m
            why = ("keeps whole metres up to 255" if plane
                   else "copters ignore it (set WPNAV_RADIUS on the vehicle instead)")
            log.log(logging.WARNING if chosen else logging.INFO,
                    "vehicle.acceptance_radius_m %g: ArduPilot %s; the waypoints carry %g",
                    vehicle.acceptance_radius_m, why, radius_m)
    start_x, start_y = int(x_e7[0]), int(y_e7[0])
    items: list[MissionItem] = []
    if ardupilot:
        items.append(MissionItem(command=mavlink.MAV_CMD_NAV_WAYPOINT, frame=mavlink.MAV_FRAME_GLOBAL,
                                 x=start_x, y=start_y, z=float(home_alt_m)))
    items.append(MissionItem(command=mavlink.MAV_CMD_NAV_TAKEOFF, frame=FRAME_REL,
                             param1=15.0 if plane else 0.0,
                             x=start_x, y=start_y, z=float(vehicle.takeoff_alt_m)))
    if vehicle.cruise_speed_m_s is not None:
        items.append(MissionItem(command=mavlink.MAV_CMD_DO_CHANGE_SPEED, frame=FRAME_MISSION,
                                 param1=0.0 if plane else 1.0, param2=float(vehicle.cruise_speed_m_s),
                                 param3=-1.0))
    for x, y, yaw in zip(x_e7[1:], y_e7[1:], yaw_deg[1:]):
        items.append(MissionItem(command=mavlink.MAV_CMD_NAV_WAYPOINT, frame=FRAME_REL,
                                 param2=radius_m, param4=0.0 if ardupilot else float(yaw),
                                 x=int(x), y=int(y), z=float(vehicle.cruise_alt_m)))
    end_x, end_y = int(x_e7[-1]), int(y_e7[-1])
    if vehicle.end_action == "RTL":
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
    rows, cols = np.asarray(cells, dtype=np.int64).T
    x, y = deg_to_e7(*cell2geodetic(rows, cols, geo, shape))
    return tuple(MissionItem(command=mavlink.MAV_CMD_NAV_RALLY_POINT, frame=FRAME_REL,
                             x=int(xi), y=int(yi), z=float(alt_m)) for xi, yi in zip(x, y))


def build_mission(config: MissionConfig, result: PlanResult, *, fence: bool = False) -> Mission:
    """The mission for a planned path (see the module docstring); with ``fence``
    also the geofence (map boundary included, obstacles excluded). Rally points
    come from ``config.rally``. Raises ConfigError without a geo section,
    NoPathError for an unsuccessful result, TurnLimitError for a turn above the
    vehicle's limit."""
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
    cells = waypoints_from_path(result.path)
    rows, cols = np.asarray(cells, dtype=np.int64).T
    lat, lon = cell2geodetic(rows, cols, geo, grid.shape)
    x, y = deg_to_e7(lat, lon)
    home_offset = 1 if vehicle.firmware == Firmware.ARDUPILOT.value else 0
    first_wp_seq = home_offset + 1 + (vehicle.cruise_speed_m_s is not None)
    names = ["the start (takeoff) " + str(cells[0])] + [
        f"waypoint {k} (mission item {first_wp_seq + k - 1}, cell {cell})"
        for k, cell in enumerate(cells[1:], start=1)]
    # The map lies at the origin's altitude; that is where its angles are exact.
    check_turns(lat, lon, vehicle.max_turn_deg, names, alt_m=geo.origin_alt_m)
    yaw = np.concatenate(([0.0], np.round(leg_bearings_deg(x / 1e7, y / 1e7, geo.origin_alt_m)) % 360.0))
    items = mission_items(x, y, vehicle, home_alt_m=geo.origin_alt_m, yaw_deg=yaw)
    fence_part = fence_items(grid, geo) if fence else ()
    rally = rally_items(config.rally, geo, grid.shape, vehicle.cruise_alt_m)
    home = (int(x[0]) / 1e7, int(y[0]) / 1e7, float(geo.origin_alt_m))
    log.info("%s: %d path cells -> %d waypoints, %d mission items", config.source,
             len(result.path), len(cells) - 1, len(items))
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

