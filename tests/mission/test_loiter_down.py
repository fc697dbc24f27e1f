"""A plane's loiter-down landing: DO_LAND_START, NAV_LOITER_TO_ALT, NAV_LAND where no
straight approach fits; its predicted track, its check on the map, and the
simulated plane flying NAV_LOITER_TO_ALT as ArduPlane does."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink
from shapely.geometry import LineString, Point

from bcaca_mav.config import load_mission
from bcaca_mav.errors import UnflyableError
from bcaca_mav.geo import geodetic2enu_plane
from bcaca_mav.grid import GridMap
from bcaca_mav.mission.build import build_mission, flight_plan, predict_cells
from bcaca_mav.mission.l1 import L1Flight
from bcaca_mav.mission.obstacles import MapObstacles, cell_xy
from bcaca_mav.mission.track import check_track, predict_track
from bcaca_mav.planning.exact import plan_exact
from bcaca_mav.vehicle import PlaneKinematics
from sim.geo import LocalFrame
from sim.items import VehicleType
from sim.vehicle import LoiterToAlt, Vehicle

from .support import MISSIONS

CENTRE = (600.0, 0.0)
EXIT_TO = (400.0, 700.0)


def _airborne(alt_m: float) -> Vehicle:
    v = Vehicle(VehicleType.PLANE, LocalFrame(-35.0, 149.0, 584.0))
    v.landed = False
    v.up_m = alt_m
    v.vn_m_s = v.cruise_speed_m_s  # heading north (the task's x), at cruise
    return v


def _fly_sim(alt_from_m: float, alt_to_m: float) -> tuple[np.ndarray, LoiterToAlt, Vehicle]:
    v = _airborne(alt_from_m)
    task = LoiterToAlt(*CENTRE, alt_to_m, 80.0, 1, EXIT_TO, True, (0.0, 0.0))
    track = [(v.north_m, v.east_m)]
    for _ in range(200_000):
        done = task.update(v, 0.02)
        track.append((v.north_m, v.east_m))
        if done:
            return np.array(track), task, v
    raise AssertionError("the loiter never ended")


def test_the_simulated_plane_circles_at_the_radius_descends_and_leaves_heading_for_the_next_waypoint():
    track, task, v = _fly_sim(100.0, 10.0)
    d = np.hypot(track[:, 0] - CENTRE[0], track[:, 1] - CENTRE[1])
    on = np.flatnonzero(np.abs(d - 80.0) < 5.0)
    # Once on the circle it stays on it (the L1 capture swings in by a tenth of the radius).
    assert len(on) and np.abs(d[on[0] :] - 80.0).max() < 12.0
    bearings = np.unwrap(np.arctan2(track[on[0] :, 1] - CENTRE[1], track[on[0] :, 0] - CENTRE[0]))
    assert bearings[-1] - bearings[0] > 0.5 * math.pi  # it circled (clockwise: the bearing grows), not flew through
    assert abs(v.up_m - 10.0) < 5.0
    course = math.atan2(v.ve_m_s, v.vn_m_s)
    want = math.atan2(EXIT_TO[1] - v.east_m, EXIT_TO[0] - v.north_m)
    assert abs(math.remainder(want - course, 2 * math.pi)) < math.radians(12.0)
    assert task.left_at == (v.north_m, v.east_m)  # param4 = 1: the next leg starts here


def test_the_predicted_loiter_is_the_one_the_simulated_plane_flies():
    flown, _, v = _fly_sim(100.0, 10.0)
    f = L1Flight(PlaneKinematics(), 0.0, 0.0, 0.0, alt_m=100.0)
    f.points.append((0.0, 0.0))
    f.toward.append(0)
    f.loiter_to_alt((0.0, 0.0), CENTRE, 80.0, 1, 10.0, 5.0, EXIT_TO, 0, "the loiter")
    predicted = LineString(f.array())
    assert max(predicted.distance(Point(p)) for p in flown[::10]) < 2.0
    assert math.hypot(f.x - v.north_m, f.y - v.east_m) < 10.0  # they leave at the same place


def test_plane_field_lands_by_a_loiter_down_tangent_to_the_final_leg():
    config = load_mission(MISSIONS / "plane_field.yaml")
    result = plan_exact(config.grid, config.start, config.goal, config.rules)
    plan = flight_plan(config, result)
    k = config.vehicle.kinematics
    obstacles = MapObstacles.from_grid(config.grid, 50.0, config.vehicle.clearance_margin_m + k.track_error_m)
    with pytest.raises(UnflyableError, match="landing approach"):
        predict_cells(config, plan.cells, obstacles, landing="straight")
    mission = build_mission(config, result)
    commands = [it.command for it in mission.items]
    assert commands[-3:] == [mavlink.MAV_CMD_DO_LAND_START, mavlink.MAV_CMD_NAV_LOITER_TO_ALT, mavlink.MAV_CMD_NAV_LAND]
    loiter, land = mission.items[-2], mission.items[-1]
    assert abs(loiter.param2) == k.loiter_radius_m and loiter.param4 == 1.0 and loiter.z == k.loiter_land_alt_m
    (ce, cn), (le, ln) = (geodetic2enu_plane(it.x / 1e7, it.y / 1e7, config.geo) for it in (loiter, land))
    # The exit tangent meets the final leg loiter_approach_m before the landing point.
    assert math.hypot(ce - le, cn - ln) == pytest.approx(math.hypot(k.loiter_approach_m, k.loiter_radius_m), abs=1.0)
    final = cell_xy(plan.cells[-2:], 50.0)
    leg = LineString(final)
    assert leg.distance(Point(plan.track.loiter[:2])) == pytest.approx(k.loiter_radius_m, abs=0.5)


def test_a_loiter_circle_too_close_to_an_obstacle_is_refused_with_the_radius():
    free = np.ones((30, 30), dtype=bool)
    pts = cell_xy([(25, 2), (25, 20)], 50.0)
    k = PlaneKinematics()
    track = predict_track(pts, k, end_action="LAND", cruise_alt_m=40.0, landing="loiter", loiter_side=1)
    cx, cy, radius, _ = track.loiter
    assert abs(cy - pts[1][1]) == pytest.approx(radius)  # beside the final leg (a row), tangent to it
    # An obstacle cell on the far side of the circle from the final leg.
    far_y = cy + (cy - pts[1][1])
    free[int(round(far_y / 50.0)), int(round(cx / 50.0))] = False
    obstacles = MapObstacles.from_grid(GridMap(free), 50.0, 20.0)
    check_track(track, MapObstacles.from_grid(GridMap(np.ones((30, 30), dtype=bool)), 50.0, 20.0), ["a", "b"])
    with pytest.raises(UnflyableError, match=r"loiter-down circle \(radius 80 m, WP_LOITER_RAD\) before b"):
        check_track(track, obstacles, ["a", "b"])


def test_neither_landing_fits_one_line_with_both_reasons():
    config = load_mission(MISSIONS / "plane_field.yaml")
    result = plan_exact(config.grid, config.start, config.goal, config.rules)
    tight = replace(config, vehicle=replace(config.vehicle, clearance_margin_m=40.0))
    with pytest.raises(UnflyableError) as e:
        build_mission(tight, result)
    text = str(e.value)
    straight = config.vehicle.kinematics.landing_approach_m(config.vehicle.cruise_alt_m)
    assert "\n" not in text and f"needs {straight:.0f} m of straight final leg" in text
    assert "no loiter-down fits either" in text
