"""The mission builder: waypoints, turn limit, items, and its properties."""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import replace

import numpy as np
import pymap3d
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from bcaca_mav.config import VehicleConfig, load_mission
from bcaca_mav.errors import ConfigError, NoPathError, TurnLimitError
from bcaca_mav.geo import cell2geodetic, geodetic2cell
from bcaca_mav.mission.build import (
    TURN_TOLERANCE_DEG,
    build_mission,
    check_turns,
    leg_lengths_m,
    mission_items,
    rounding_tolerance_deg,
    turn_angles_deg,
    waypoints_from_path,
)
from bcaca_mav.mission.items import Firmware, MissionItem
from bcaca_mav.planning.exact import plan_exact
from bcaca_mav.planning.moves import MoveRules
from bcaca_mav.planning.result import PlanResult
from bcaca_mav.vehicle import CopterKinematics, PlaneKinematics

from .support import CANBERRA, MISSIONS, config_for, geos, grids, rows_config

NAV_WP, TAKEOFF, SPEED, RTL = (mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_TAKEOFF,
                               mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH)


def result_of(path) -> PlanResult:
    return PlanResult(planner="test", success=True, path=tuple(path), length_cells=0.0, turns=0, max_turn_deg=0)


def test_waypoints_merge_collinear_cells_and_keep_the_ends():
    path = [(0, 0), (0, 1), (0, 2), (1, 3), (2, 4), (3, 4), (4, 4)]
    assert waypoints_from_path(path) == ((0, 0), (0, 2), (2, 4), (4, 4))
    assert waypoints_from_path([(1, 1)]) == ((1, 1),)
    assert waypoints_from_path([(1, 1), (1, 2)]) == ((1, 1), (1, 2))


def test_turn_angles_on_geodetic_legs():
    rows, cols = np.array([0, 0, 3, 6]), np.array([0, 3, 6, 6])
    lat, lon = cell2geodetic(rows, cols, CANBERRA, (10, 10))
    # At the map's own altitude the grid's angles and lengths come back.
    assert turn_angles_deg(lat, lon, 584.0) == pytest.approx([45.0, 45.0], abs=1e-6)
    back = cell2geodetic(np.array([0, 0, 0]), np.array([0, 3, 1]), CANBERRA, (10, 10))
    assert turn_angles_deg(*back, 584.0) == pytest.approx([180.0], abs=1e-6)
    assert leg_lengths_m(lat, lon, 584.0) == pytest.approx([30.0, 30 * math.sqrt(2), 30.0], abs=1e-6)
    # On the ellipsoid's surface (altitude 0) east and north scale a little differently.
    assert turn_angles_deg(lat, lon) == pytest.approx([45.0, 45.0], abs=1e-4)


def test_items_for_ardupilot_copter():
    config = rows_config(["....", "....", "...."], (0, 0), (2, 3), any_angle=False)
    mission = build_mission(config, result_of([(0, 0), (0, 1), (1, 2), (2, 3)]))
    commands = [it.command for it in mission.items]
    assert commands == [NAV_WP, TAKEOFF, SPEED, NAV_WP, NAV_WP, RTL]
    home, takeoff, speed, wp1, wp2, rtl = mission.items
    assert (home.frame, home.z) == (mavlink.MAV_FRAME_GLOBAL, 584.0)
    assert (home.x, home.y) == (takeoff.x, takeoff.y)
    assert mission.home == (home.x / 1e7, home.y / 1e7, 584.0)
    assert (takeoff.frame, takeoff.z) == (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, 20.0)
    assert (speed.frame, speed.param1, speed.param2, speed.param3) == (mavlink.MAV_FRAME_MISSION, 1.0, 10.0, -1.0)
    # ArduCopter keeps neither the acceptance radius (WPNAV_RADIUS) nor the yaw: both 0.
    assert (wp1.frame, wp1.param2, wp1.z) == (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, 0.0, 30.0)
    assert (wp1.param4, wp2.param4) == (0.0, 0.0)
    lat, lon = cell2geodetic(np.array([0, 0, 2]), np.array([0, 1, 3]), CANBERRA, (3, 4))
    assert [(it.x, it.y) for it in (home, wp1, wp2)] == [
        (round(a * 1e7), round(b * 1e7)) for a, b in zip(lat, lon)]
    assert rtl == MissionItem(command=RTL, frame=mavlink.MAV_FRAME_MISSION)
    assert mission.fence == () and mission.rally == () and mission.firmware is Firmware.ARDUPILOT
    assert not any(it.current for it in mission.items)


def test_px4_waypoints_carry_radius_and_yaw():
    config = rows_config(["....", "....", "...."], (0, 0), (2, 3), vehicle=VehicleConfig(firmware="px4"),
                         any_angle=False)
    wp1, wp2 = mission_items_of(build_mission(config, result_of([(0, 0), (0, 1), (1, 2), (2, 3)])), NAV_WP)
    # param4: the bearing of the leg into the waypoint (east, then south-east).
    assert (wp1.param2, wp1.param4, wp2.param4) == (2.0, 90.0, 135.0)


def test_ardupilot_plane_waypoints_keep_the_radius_in_whole_metres():
    # A plane's waypoints carry where its turn begins (param2); ArduPlane keeps that
    # in one byte of whole metres (AP_Mission), so the builder sends what it keeps.
    vehicle = VehicleConfig(vehicle_type="plane")
    items = mission_items([0, 10, 20, 30], [0, 10, 0, 10], vehicle, home_alt_m=584.0, yaw_deg=[0, 45, 135, 45],
                          acceptance_m=[0.0, 300.5, 12.7, 0.0])
    wps = [it for it in items if it.command == NAV_WP][1:]  # after home
    assert [(wp.param2, wp.param4) for wp in wps] == [(255.0, 0.0), (12.0, 0.0), (0.0, 0.0)]


def mission_items_of(mission, command):
    return [it for it in mission.items if it.command == command]


@pytest.mark.parametrize("end_action, command, alt", [
    ("LAND", mavlink.MAV_CMD_NAV_LAND, 0.0),
    ("LOITER", mavlink.MAV_CMD_NAV_LOITER_UNLIM, 30.0),
])
def test_end_actions_at_the_goal(end_action, command, alt):
    config = rows_config(["...."], (0, 0), (0, 3), vehicle=VehicleConfig(end_action=end_action))
    mission = build_mission(config, result_of([(0, 0), (0, 1), (0, 2), (0, 3)]))
    last, goal_wp = mission.items[-1], mission.items[-2]
    assert (last.command, last.frame, last.z) == (command, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, alt)
    assert (last.x, last.y) == (goal_wp.x, goal_wp.y)


def test_plane_without_speed():
    # 100 m cells: room for ArduPlane's 200 m takeoff run.
    config = rows_config(["...."], (0, 0), (0, 3), geo=replace(CANBERRA, cell_size_m=100.0),
                         vehicle=VehicleConfig(vehicle_type="plane", cruise_speed_m_s=None, kinematics=PlaneKinematics()))
    mission = build_mission(config, result_of([(0, 0), (0, 1), (0, 2), (0, 3)]))
    assert [it.command for it in mission.items] == [NAV_WP, TAKEOFF, NAV_WP, RTL]
    assert mission.items[1].param1 == 15.0  # a plane's takeoff pitch


def test_a_turn_sharper_than_the_vehicle_allows_names_the_waypoint():
    config = rows_config(["....", "....", "...."], (0, 0), (2, 2), vehicle=VehicleConfig(max_turn_deg=45.0),
                         any_angle=False)
    with pytest.raises(TurnLimitError, match=r"waypoint 1 \(mission item 3, cell \(0, 2\)\) turns 90\.0 "
                                             r"degrees, more than the vehicle's limit of 45"):
        build_mission(config, result_of([(0, 0), (0, 1), (0, 2), (1, 2), (2, 2)]))


def test_check_turns_allows_exactly_the_limit_and_not_more():
    lat, lon = cell2geodetic(np.array([0, 0, 2]), np.array([0, 2, 2]), replace(CANBERRA, rotation_deg=33.0),
                             (5, 5))
    assert check_turns(lat, lon, 90.0, alt_m=584.0) == pytest.approx([90.0], abs=1e-6)
    with pytest.raises(TurnLimitError, match="vertex 1 turns 90.0"):
        check_turns(lat, lon, 89.9, alt_m=584.0)


def test_missing_geo_and_failed_plans_are_refused():
    config = rows_config(["...."], (0, 0), (0, 3), geo=None)
    with pytest.raises(ConfigError, match="test.yaml: geo is missing"):
        build_mission(config, result_of([(0, 0), (0, 1)]))
    failed = PlanResult(planner="bcaca", success=False, path=(), length_cells=math.inf, turns=0, max_turn_deg=0)
    with pytest.raises(NoPathError, match="found no path"):
        build_mission(replace(config, geo=CANBERRA), failed)


def test_rally_points_at_cell_centres_and_cruise_altitude():
    config = rows_config(["....", "...."], (0, 0), (0, 3), rally=[(1, 1), (1, 2)])
    mission = build_mission(config, result_of([(0, 0), (0, 1), (0, 2), (0, 3)]))
    assert [it.command for it in mission.rally] == [mavlink.MAV_CMD_NAV_RALLY_POINT] * 2
    rows, cols = geodetic2cell(np.array([it.lat_deg for it in mission.rally]),
                               np.array([it.lon_deg for it in mission.rally]), CANBERRA, (2, 4))
    assert list(zip(rows.tolist(), cols.tolist())) == [(1, 1), (1, 2)]
    assert {(it.frame, it.z) for it in mission.rally} == {(mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, 30.0)}


def _count_geodesy(monkeypatch) -> Counter:
    calls: Counter = Counter()

    def counting(name):
        real = getattr(pymap3d, name)

        def counted(*args, **kwargs):
            calls[name] += 1
            return real(*args, **kwargs)
        return counted

    for name in ("enu2geodetic", "geodetic2enu"):
        monkeypatch.setattr(pymap3d, name, counting(name))
    return calls


@pytest.mark.parametrize("case", ["copter", "plane_field"])
def test_latitude_and_longitude_are_made_once_for_the_items(case, monkeypatch):
    if case == "copter":
        config = rows_config(["....", "....", "...."], (0, 0), (2, 3))
        result = result_of([(0, 0), (0, 1), (1, 2), (2, 3)])
    else:
        # Three landings and two sets of legs tried, a loiter-down's centre among the items.
        config = load_mission(MISSIONS / "plane_field.yaml")
        result = plan_exact(config.grid, config.start, config.goal, config.rules)
    calls = _count_geodesy(monkeypatch)
    mission = build_mission(config, result)
    assert len(mission.items) > 4
    # Cells -> the local frame -> latitude/longitude once; back once, for the yaw
    # measured between the items' rounded positions.
    assert calls == {"enu2geodetic": 1, "geodetic2enu": 1}


# ------------------------------------------------------------------ properties


def _free_cells(grid):
    return [tuple(map(int, c)) for c in np.argwhere(grid.free)]


@st.composite
def planned(draw):
    grid = draw(grids())
    free = _free_cells(grid)
    assume(len(free) >= 2)
    start = draw(st.sampled_from(free))
    goal = draw(st.sampled_from(free))
    assume(start != goal)
    rules = MoveRules(max_turn_deg=draw(st.sampled_from([45, 90, 135, 180])))
    try:
        result = plan_exact(grid, start, goal, rules)
    except NoPathError:
        assume(False)
    # A point vehicle (no corner cut, no margin): these properties are about the
    # conversion to items; flyability has its own tests.
    vehicle = VehicleConfig(max_turn_deg=float(rules.max_turn_deg),
                            end_action=draw(st.sampled_from(["RTL", "LAND", "LOITER"])),
                            cruise_speed_m_s=draw(st.sampled_from([None, 7.5])),
                            clearance_margin_m=0.0, kinematics=CopterKinematics(waypoint_radius_m=0.0))
    config = config_for(grid, start, goal, rules=rules, geo=draw(geos()), vehicle=vehicle)
    return config, result


PROPERTY = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])


def _waypoint_cells(config, mission):
    wps = [it for it in mission.items[1:] if it.command in (TAKEOFF, NAV_WP)]
    lat = np.array([it.x for it in wps]) / 1e7
    lon = np.array([it.y for it in wps]) / 1e7
    rows, cols = geodetic2cell(lat, lon, config.geo, config.grid.shape)
    return list(zip(rows.tolist(), cols.tolist())), lat, lon


@PROPERTY
@given(planned())
def test_waypoints_are_path_cells_in_order(case):
    config, result = case
    cells, _, _ = _waypoint_cells(config, build_mission(config, result))
    assert cells[0] == result.path[0] and cells[-1] == result.path[-1]
    positions = [result.path.index(c) for c in cells]
    assert positions == sorted(positions) and len(set(positions)) == len(positions)


@PROPERTY
@given(planned())
def test_no_turn_exceeds_the_limit(case):
    config, result = case
    _, lat, lon = _waypoint_cells(config, build_mission(config, result))
    if len(lat) < 3:
        return
    angles = turn_angles_deg(lat, lon, config.geo.origin_alt_m)
    legs = leg_lengths_m(lat, lon, config.geo.origin_alt_m)
    # On the items' own (rounded) coordinates, within what rounding to 1e-7 degrees can do.
    slack = TURN_TOLERANCE_DEG + rounding_tolerance_deg(legs[:-1], legs[1:])
    assert np.all(angles <= config.vehicle.max_turn_deg + slack)


@PROPERTY
@given(planned())
def test_polyline_through_the_waypoints_stays_in_free_cells(case):
    config, result = case
    _, lat, lon = _waypoint_cells(config, build_mission(config, result))
    rows, cols = geodetic2cell(lat, lon, config.geo, config.grid.shape, fractional=True)
    for (r0, c0, r1, c1) in zip(rows, cols, rows[1:], cols[1:]):
        n = max(2, int(16 * math.hypot(r1 - r0, c1 - c0)))
        t = (np.arange(n) + 0.5) / n
        rr = np.floor(r0 + t * (r1 - r0) + 0.5).astype(int)
        cc = np.floor(c0 + t * (c1 - c0) + 0.5).astype(int)
        assert np.all(config.grid.free[rr, cc]), config.grid.to_ascii(result.path)


@PROPERTY
@given(planned())
def test_ardupilot_and_px4_differ_exactly_by_the_home_item(case):
    config, result = case
    ap = build_mission(replace(config, vehicle=replace(config.vehicle, firmware="ardupilot")), result, fence=True)
    px4 = build_mission(replace(config, vehicle=replace(config.vehicle, firmware="px4")), result, fence=True)
    # ... and by what ArduPilot does not keep: the waypoints' acceptance radius (copters)
    # and yaw, and the landing's yaw (a direction, 1).
    def as_ardupilot_keeps(item):
        if item.command == NAV_WP:
            plane = config.vehicle.vehicle_type == "plane"
            return replace(item, param2=float(min(255, int(item.param2))) if plane else 0.0, param4=0.0)
        return replace(item, param4=1.0) if item.command == mavlink.MAV_CMD_NAV_LAND else item

    assert ap.items[1:] == tuple(as_ardupilot_keeps(it) for it in px4.items)
    assert ap.items[0].command == NAV_WP and ap.items[0].frame == mavlink.MAV_FRAME_GLOBAL
    assert (ap.fence, ap.rally, ap.home) == (px4.fence, px4.rally, px4.home)
    assert (ap.firmware, px4.firmware) == (Firmware.ARDUPILOT, Firmware.PX4)
