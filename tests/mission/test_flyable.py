"""Flyable missions: kinematics, the predicted track, smoothing, refusals, plane items."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from bcaca_mav.cli import main
from bcaca_mav.config import VehicleConfig, load_mission
from bcaca_mav.errors import ConfigError, NoPathError, UnflyableError
from bcaca_mav.mission.build import build_mission, flight_plan, waypoints_from_path
from bcaca_mav.mission.obstacles import MapObstacles, cell_xy
from bcaca_mav.mission.smooth import smooth_path
from bcaca_mav.mission.track import arc_points, predict_track, turn_angles, turn_toward
from bcaca_mav.planning.exact import plan_exact
from bcaca_mav.planning.moves import MoveRules, path_length
from bcaca_mav.vehicle import GRAVITY_M_S2, CopterKinematics, PlaneKinematics

from .support import MISSIONS, grids

PLANE_MISSIONS = ("plane_ridge", "plane_lake")


# -- kinematics ---------------------------------------------------------------------


def test_plane_defaults_are_arduplanes_and_the_l1_period_binds():
    k = PlaneKinematics()
    assert (
        k.cruise_speed_m_s,
        k.bank_limit_deg,
        k.wp_radius_m,
        k.loiter_radius_m,
        k.l1_period_s,
        k.takeoff_alt_m,
        k.takeoff_dist_m,
    ) == (22.0, 65.0, 50.0, 80.0, 15.0, 50.0, 200.0)
    assert k.bank_radius_m == pytest.approx(22.0**2 / (GRAVITY_M_S2 * math.tan(math.radians(65))))
    # L1 / K = period v / (4 pi damping): 35 m, wider than the 23 m the bank allows.
    assert k.l1_radius_m == pytest.approx(15 * 22 / (4 * math.pi * 0.75))
    assert k.turn_radius_m == pytest.approx(k.l1_radius_m)
    assert replace(k, l1_period_s=5.0).turn_radius_m == pytest.approx(k.bank_radius_m)
    assert replace(k, turn_radius_given_m=60.0).turn_radius_m == 60.0
    assert k.turn_room_m(90.0) == pytest.approx(k.turn_radius_m)
    assert k.turn_room_m(180.0) == math.inf and k.turn_room_m(0.0) == 0.0
    assert k.autopilot_switch_m(45.0) == pytest.approx(25.0)  # min(WP_RADIUS, L1 79 m) * 45 / 90


@given(st.floats(1.0, 179.0), st.floats(1.0, 179.0))
def test_turn_room_grows_with_the_turn(a, b):
    k = PlaneKinematics()
    lo, hi = sorted((a, b))
    assert k.turn_room_m(lo) <= k.turn_room_m(hi) + 1e-9
    assert CopterKinematics().turn_room_m(lo) == CopterKinematics().turn_room_m(hi) == 2.0


# -- config -------------------------------------------------------------------------


def _mission_text(tmp_path: Path, vehicle: dict, name: str = "paper_concave") -> Path:
    data = yaml.safe_load((MISSIONS / f"{name}.yaml").read_text())
    data["map"] = {"rows": data["map"]["rows"]} if "rows" in data["map"] else data["map"]
    data["vehicle"] = {**data["vehicle"], **vehicle}
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_vehicle_keys_are_read(tmp_path):
    config = load_mission(
        _mission_text(
            tmp_path,
            {
                "type": "plane",
                "cruise_speed_m_s": 18,
                "bank_limit_deg": 45,
                "wp_radius_m": 30,
                "l1_period_s": 12,
                "takeoff_dist_m": 150,
            },
        )
    )
    k = config.vehicle.kinematics
    assert isinstance(k, PlaneKinematics)
    assert (k.cruise_speed_m_s, k.bank_limit_deg, k.wp_radius_m, k.l1_period_s, k.takeoff_dist_m) == (18, 45, 30, 12, 150)
    assert config.vehicle.takeoff_alt_m == 20.0  # the file's
    copter = load_mission(_mission_text(tmp_path, {"waypoint_radius_m": 3.5, "accel_m_s2": 1.5, "clearance_margin_m": 1.0}))
    assert copter.vehicle.kinematics == CopterKinematics(10.0, 1.5, 3.5)
    assert copter.vehicle.clearance_margin_m == 1.0


@pytest.mark.parametrize(
    "vehicle, message",
    [
        ({"bank_limit_deg": 45}, "vehicle.bank_limit_deg is a plane key; vehicle.type is copter"),
        ({"type": "plane", "waypoint_radius_m": 3}, "vehicle.waypoint_radius_m is a copter key; vehicle.type is plane"),
        ({"type": "plane", "bank_limit_deg": 45, "turn_radius_m": 30}, "vehicle.bank_limit_deg and turn_radius_m both"),
        ({"type": "plane", "bank_limit_deg": 95}, "vehicle.bank_limit_deg must be in (0, 89], got 95"),
        ({"clearance_margin_m": -1}, "vehicle.clearance_margin_m must be in [0, 1000], got -1"),
    ],
)
def test_bad_vehicle_keys_name_the_key(tmp_path, vehicle, message):
    with pytest.raises(
        ConfigError, match=message.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[").replace("]", r"\]")
    ):
        load_mission(_mission_text(tmp_path, vehicle))


def test_the_move_rules_carry_the_vehicles_room_in_cells():
    config = load_mission(MISSIONS / "plane_ridge.yaml")
    k = config.vehicle.kinematics
    rules = config.rules
    assert rules.turn_room_cells[1] == pytest.approx(k.turn_room_m(90) / 50.0)
    assert rules.start_room_cells == pytest.approx(k.takeoff_run_m / 50.0)
    assert rules.goal_room_cells == pytest.approx(k.landing_approach_m(40.0) / 50.0)
    # The margin, and the predicted track's known error on top of it.
    assert rules.clearance_cells == pytest.approx((20.0 + k.track_error_m) / 50.0)
    assert rules.goal_headings is not None and 2 in rules.goal_headings  # north fits the rollout
    # A copter on 10 m cells: every move holds its 2 m of room, so no room rule at all.
    copter = load_mission(MISSIONS / "paper_concave.yaml").rules
    assert copter.turn_room_cells is None and not copter.needs_room


# -- the predicted track ------------------------------------------------------------


def test_arcs_are_tangent_and_of_the_radius():
    pts = arc_points(np.array([0.0, 0.0]), np.array([1.0, 0.0]), 10.0, math.pi / 2)
    centre = np.array([0.0, 10.0])
    assert np.allclose(np.hypot(*(pts - centre).T), 10.0)
    assert np.allclose(pts[-1], [10.0, 10.0])
    arc = turn_toward(np.array([0.0, 0.0]), np.array([1.0, 0.0]), np.array([0.0, 100.0]), 10.0)
    end = arc[-1]
    heading = (arc[-1] - arc[-2]) / np.hypot(*(arc[-1] - arc[-2]))
    to_target = (np.array([0.0, 100.0]) - end) / np.hypot(*(np.array([0.0, 100.0]) - end))
    assert np.dot(heading, to_target) > 0.998
    assert turn_toward(np.array([0.0, 0.0]), np.array([1.0, 0.0]), np.array([0.0, 5.0]), 10.0) is None


@st.composite
def plane_legs(draw):
    """2-5 legs longer than 50 m with turns under 150 degrees, built leg by leg (drawing
    free points and filtering them threw most draws away)."""
    heading = draw(st.floats(-math.pi, math.pi))
    pts = [(draw(st.floats(-1000, 1000)), draw(st.floats(-1000, 1000)))]
    for i in range(draw(st.integers(2, 5))):
        if i:
            heading += math.radians(draw(st.floats(-149.0, 149.0)))
        length = draw(st.floats(51.0, 800.0))
        pts.append((pts[-1][0] + length * math.cos(heading), pts[-1][1] + length * math.sin(heading)))
    return pts


@settings(max_examples=40, deadline=None)
@given(plane_legs())
def test_plane_track_switches_where_param2_says_and_stays_near_the_legs(points):
    pts = np.array(points)
    legs = np.hypot(*np.diff(pts, axis=0).T)
    assume(np.all(legs > 50.0))
    angles = turn_angles(pts)
    assume(np.all(angles < 150.0))
    k = PlaneKinematics(takeoff_dist_m=0.0, takeoff_ground_m=0.0, climb_rate_m_s=100.0, takeoff_pitch_deg=45.0, takeoff_alt_m=1.0)
    try:
        track = predict_track(pts, k, end_action="LAND", cruise_alt_m=1.0)
    except UnflyableError as e:
        rooms = [k.turn_room_m(a) for a in angles]
        need = [rooms[0] + 1.0] + [a + b for a, b in zip(rooms, rooms[1:])] + [rooms[-1] + k.landing_approach_m(1.0)]
        assert any(n > L + 1e-6 for n, L in zip(need, legs)) or "never reaches" in str(e), str(e)
        return
    step = k.cruise_speed_m_s * 0.05 * 4  # one kept sample
    for i, a in enumerate(angles, start=1):
        assert track.switch_m[i] == pytest.approx(k.turn_room_m(a))
        # The last sample flown toward waypoint i is where the autopilot switched:
        # within param2 of it, or just past it, that is across the turn's bisector,
        # as far to the side as the plane still was off its leg.
        last = track.points_xy[np.flatnonzero(track.toward == i)[-1]]
        along = (pts[i] - pts[i - 1]) / np.hypot(*(pts[i] - pts[i - 1]))
        rel = last - pts[i - 1]
        off_leg = abs(float(along[0] * rel[1] - along[1] * rel[0]))
        assert np.hypot(*(last - pts[i])) <= max(track.switch_m[i], 0.0) + step + 1.5 * off_leg + 1e-6 or a < 1.0
    # The L1 law overshoots a leg by a fraction of its turn radius, never by a circle.
    from shapely.geometry import LineString, Point

    final = (pts[-1] - pts[-2]) / np.hypot(*(pts[-1] - pts[-2]))
    legs_line = LineString(np.vstack([pts, pts[-1] + final * k.rollout_m]))  # and the rollout
    stray = max(legs_line.distance(Point(p)) for p in track.points_xy)
    assert stray < 2.5 * k.turn_radius_m


def test_a_plane_turns_wider_than_its_radius_and_overshoots_the_new_leg_as_l1_does():
    # 45 deg at ArduPlane's defaults: Nu starts near 45 deg, so the radius is near
    # L1 / (K sin 45) = 50 m, not 35 m, and the plane swings past the new leg.
    pts = np.array([[0.0, 0.0], [1500.0, 0.0], [1500.0 + 1500.0 / math.sqrt(2), 1500.0 / math.sqrt(2)]])
    k = PlaneKinematics(takeoff_dist_m=0.0, takeoff_ground_m=0.0, climb_rate_m_s=100.0, takeoff_pitch_deg=45.0, takeoff_alt_m=1.0)
    track = predict_track(pts, k, end_action="LAND", cruise_alt_m=1.0)
    after = track.points_xy[track.toward == 2]
    u = (pts[2] - pts[1]) / np.hypot(*(pts[2] - pts[1]))
    rel = after - pts[1]
    side = u[0] * rel[:, 1] - u[1] * rel[:, 0]  # the inside of the turn is > 0
    assert side.min() < -1.0  # beyond the new leg, on the outside
    assert np.abs(side[-len(side) // 3 :]).max() < 0.5  # and back on it


def test_copter_track_cuts_corners_by_its_waypoint_radius():
    pts = np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 100.0]])
    track = predict_track(pts, CopterKinematics(waypoint_radius_m=5.0), end_action="LAND", cruise_alt_m=30)
    from shapely.geometry import Point

    assert track.line().distance(Point(100.0, 0.0)) == pytest.approx(5.0 * (math.sqrt(2) - 1), abs=0.05)
    assert track.length_m == pytest.approx(200.0 - 10.0 + 5.0 * math.pi / 2, abs=0.05)
    assert np.allclose(track.points_xy[[0, -1]], pts[[0, -1]])


# -- refusals -----------------------------------------------------------------------


def test_a_plane_on_ten_metre_cells_is_refused_with_the_waypoint_and_the_metres(tmp_path):
    config = load_mission(_mission_text(tmp_path, {"type": "plane", "cruise_speed_m_s": 22}), planner="bcaca")
    config = replace(config, rules=MoveRules(max_turn_deg=90))  # plan as if the plane were a point
    result = plan_exact(config.grid, config.start, config.goal, config.rules)
    with pytest.raises(
        UnflyableError,
        match=r"waypoint \d+ \(mission item \d+, cell \(\d+, \d+\)\) needs \d+ m of "
        r".*has \d+ m: cell_size_m 10 is too small for a plane at 22 m/s",
    ):
        build_mission(config, result)


def test_unflyable_export_and_fly_exit_3_with_one_line_and_nothing_written(tmp_path, capsys):
    mission = _mission_text(tmp_path, {"type": "plane"})
    out = tmp_path / "m.plan"
    assert main(["export", str(mission), "-o", str(out)]) == 3
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and "bcaca-mav: " in err
    assert not out.exists()
    assert main(["fly", str(mission)]) == 3  # refused before any simulator or upload
    captured = capsys.readouterr()
    assert "uploaded" not in captured.out and captured.err.count("\n") == 1


def test_a_track_too_close_to_an_obstacle_names_the_margin():
    config = load_mission(MISSIONS / "plane_lake.yaml")
    tight = replace(config, vehicle=replace(config.vehicle, clearance_margin_m=45.0), any_angle=False)
    result = plan_exact(config.grid, config.start, config.goal, config.rules)
    with pytest.raises(UnflyableError, match=r"clearance margin is 45 m \(vehicle.clearance_margin_m\)"):
        build_mission(tight, result)


# -- smoothing ----------------------------------------------------------------------


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(grids(), st.data())
def test_smoothing_keeps_path_cells_in_order_clear_shorter_and_with_fewer_turns(grid, data):
    cells = [tuple(map(int, c)) for c in np.argwhere(grid.free)]
    assume(len(cells) >= 2)
    start, goal = data.draw(st.sampled_from(cells)), data.draw(st.sampled_from(cells))
    assume(start != goal)
    try:
        result = plan_exact(grid, start, goal, MoveRules(max_turn_deg=180))
    except NoPathError:
        assume(False)
    obstacles = MapObstacles.from_grid(grid, 10.0, 1.0)
    smoothed = smooth_path(result.path, obstacles)
    idx = [result.path.index(c) for c in smoothed]
    assert idx == sorted(idx) and smoothed[0] == start and smoothed[-1] == goal
    xy = cell_xy(smoothed, 10.0)
    assert all(
        obstacles.segment_clear(a, b) or (i == 0 and len(smoothed) == 2) for i, (a, b) in enumerate(zip(xy, xy[1:]))
    ) or not obstacles.segment_clear(xy[0], xy[0] + 1e-6)
    assert path_length(smoothed) <= result.length_cells + 1e-9
    assert len(smoothed) <= len(waypoints_from_path(result.path))


def test_paper_concave_as_a_copter_flies_fewer_turns_on_the_same_or_shorter_legs():
    config = load_mission(MISSIONS / "paper_concave.yaml", planner="exact")
    result = plan_exact(config.grid, config.start, config.goal, config.rules)
    plan = flight_plan(config, result)
    # The exact path already has the fewest turns of its length (2): the
    # any-angle legs may not add any.
    assert plan.smoothed and len(plan.cells) - 1 <= plan.grid_waypoints
    assert path_length(plan.cells) <= result.length_cells


# -- plane items --------------------------------------------------------------------


@pytest.mark.parametrize("name", PLANE_MISSIONS)
def test_plane_items_take_off_along_the_runway_and_land_on_the_final_leg(name):
    config = load_mission(MISSIONS / f"{name}.yaml")
    result = plan_exact(config.grid, config.start, config.goal, config.rules)
    mission = build_mission(config, result)
    commands = [it.command for it in mission.items]
    assert commands[:3] == [mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_CMD_DO_CHANGE_SPEED]
    assert commands[-3:] == [mavlink.MAV_CMD_DO_LAND_START, mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LAND]
    takeoff = mission.items[1]
    k = config.vehicle.kinematics
    assert takeoff.param1 == k.takeoff_pitch_deg
    assert takeoff.param4 == {"plane_ridge": 90.0, "plane_lake": 0.0}[name]  # the start heading, compass
    plan = flight_plan(config, result)
    # Acceptance radii: where each predicted turn begins, whole metres up.
    wps = [it for it in mission.items[3:-3] if it.command == mavlink.MAV_CMD_NAV_WAYPOINT]
    assert [it.param2 for it in wps] == [math.ceil(v - 1e-6) for v in plan.track.switch_m[1:-1]]
    approach, land = mission.items[-2], mission.items[-1]
    from bcaca_mav.geo import geodetic2enu_plane

    (ae, an), (le, ln) = (geodetic2enu_plane(it.x / 1e7, it.y / 1e7, config.geo) for it in (approach, land))
    assert math.hypot(ae - le, an - ln) == pytest.approx(k.landing_approach_m(config.vehicle.cruise_alt_m), abs=0.5)
    assert (approach.z, land.z) == (config.vehicle.cruise_alt_m, 0.0)


@pytest.mark.parametrize("name", PLANE_MISSIONS + ("plane_field",))
def test_the_simulated_plane_flies_the_predicted_track_within_a_cell(name):
    from bcaca_mav.workflow import FlightOptions, fly

    config = load_mission(MISSIONS / f"{name}.yaml")
    # At 20x (fly's default) the telemetry still comes at its 4 Hz of simulated time
    # (start_simulator raises the wall rate with the speed-up); the obstacle check
    # joins the samples with straight lines, which cut a turn's inside.
    report = fly(config, flight=FlightOptions(speedup=20.0))
    assert report.flight.mission_completed and report.flight.landed
    assert report.stayed_clear
    cmp = report.comparison
    # Within the error the planner keeps on top of the margin, so the margin itself holds.
    assert cmp is not None and cmp.max_deviation_m < config.vehicle.kinematics.track_error_m
    assert cmp.closest_approach_m >= config.vehicle.clearance_margin_m


def test_vehicle_config_defaults_are_a_copter():
    assert VehicleConfig().kinematics == CopterKinematics()
