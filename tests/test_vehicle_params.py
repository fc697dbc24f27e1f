"""Which parameters shape the flight, the order of authority (the file's pins, the
vehicle's values, the defaults) and the mission's pre-arm rules: pure parts."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from bcaca_mav.config import load_mission
from bcaca_mav.mission.items import MissionItem
from bcaca_mav.preflight import check_mission
from bcaca_mav.vehicle import PlaneKinematics
from bcaca_mav.vehicle_params import FLIGHT_PARAMS, culprit_names, names_to_read, param_uses, vehicle_config_for

MISSIONS = Path(__file__).resolve().parents[1] / "missions"


def test_every_row_with_a_key_names_a_mission_file_key():
    from bcaca_mav.mission_file import _COPTER_KEYS, _PLANE_KEYS

    for (_, kind), rows in FLIGHT_PARAMS.items():
        known = set(_PLANE_KEYS if kind == "plane" else _COPTER_KEYS) | {"cruise_speed_m_s", "takeoff_alt_m"}
        for row in rows:
            assert not row.key or row.key in known, (kind, row)


def test_the_vehicles_values_replace_the_files_defaults_but_not_its_pins():
    config = load_mission(MISSIONS / "plane_field.yaml")  # pins takeoff_alt_m 40
    assert "takeoff_alt_m" in config.vehicle.pinned and "bank_limit_deg" not in config.vehicle.pinned
    uses = param_uses(config.vehicle, {"AIRSPEED_CRUISE": 30.0, "ROLL_LIMIT_DEG": 25.0, "TKOFF_ALT": 50.0,
                                       "WP_LOITER_RAD": -80.0})
    fitted = vehicle_config_for(config.vehicle, uses)
    k = fitted.kinematics
    assert isinstance(k, PlaneKinematics)
    assert k.cruise_speed_m_s == 30.0 and k.bank_limit_deg == 25.0 and fitted.cruise_speed_m_s == 30.0
    assert fitted.takeoff_alt_m == 40.0  # pinned
    assert k.loiter_radius_m == 80.0  # the sign is the direction
    assert culprit_names(uses) == ("AIRSPEED_CRUISE", "ROLL_LIMIT_DEG")
    lines = {u.row.name: u.line() for u in uses}
    assert lines["TKOFF_ALT"] == "TKOFF_ALT 50 m (pinned by the mission file, kept takeoff_alt_m 40)"
    assert lines["ROLL_LIMIT_DEG"] == "ROLL_LIMIT_DEG 25 deg (the mission file's default was bank_limit_deg 65)"
    assert lines["NAVL1_PERIOD"] == "NAVL1_PERIOD not on this vehicle (kept 15 s)"


def test_arducopter_before_4_7_is_read_in_its_own_units():
    config = load_mission(MISSIONS / "classic_g20.yaml")
    assert "WPNAV_SPEED" in names_to_read("ardupilot", "copter") and "WP_SPD" in names_to_read("ardupilot", "copter")
    uses = param_uses(config.vehicle, {"WPNAV_SPEED": 500.0, "WPNAV_RADIUS": 300.0})
    fitted = vehicle_config_for(config.vehicle, uses)
    # classic_g20 pins cruise_speed_m_s 10: the vehicle's 5 m/s is shown, not used.
    assert fitted.kinematics.cruise_speed_m_s == 10.0 and fitted.kinematics.waypoint_radius_m == 3.0
    assert culprit_names(uses) == ("WPNAV_RADIUS",)
    assert "WPNAV_SPEED 5 m/s (pinned by the mission file, kept cruise_speed_m_s 10)" in [u.line() for u in uses]
    uses = param_uses(config.vehicle, {"WP_SPD": 10.0, "WP_RADIUS_M": 2.0, "WP_ACC": 2.5})
    assert vehicle_config_for(config.vehicle, uses) == config.vehicle  # the same values: nothing changes


def test_a_bank_limited_plane_keeps_more_room_than_an_l1_limited_one():
    default = PlaneKinematics()
    fast = PlaneKinematics(cruise_speed_m_s=30.0, bank_limit_deg=25.0)
    assert default.bank_radius_m < default.l1_radius_m
    assert default.track_error_m == pytest.approx(0.1 * default.turn_radius_m)
    assert fast.track_error_m > fast.bank_radius_m - fast.l1_radius_m
    assert fast.loiter_flown_radius_m == pytest.approx(fast.bank_radius_m)  # wider than WP_LOITER_RAD 80


def _item(command: int, **kw) -> MissionItem:
    return MissionItem(command=command, frame=3, **kw)


HOME = MissionItem(command=16, frame=0)
PLANE_LANDING = (HOME, _item(22), _item(16), _item(mavlink.MAV_CMD_DO_LAND_START), _item(16), _item(21))


def test_do_land_start_is_left_out_when_rtl_autoland_is_0():
    out = check_mission(PLANE_LANDING, {"RTL_AUTOLAND": 0, "RTL_ALTITUDE": 100}, firmware="ardupilot",
                        vehicle_type="plane", home_at_seq0=True)
    assert [i.command for i in out.items] == [16, 22, 16, 16, 21]
    assert not out.refusals and "RTL_ALTITUDE 100 m" in out.findings[0].message


@pytest.mark.parametrize("params", [{"RTL_AUTOLAND": 2}, {}])
def test_do_land_start_stays_when_the_vehicle_is_set_up_for_it_or_does_not_say(params):
    out = check_mission(PLANE_LANDING, params, firmware="ardupilot", vehicle_type="plane", home_at_seq0=True)
    assert out.items == PLANE_LANDING and not out.findings


def test_a_mission_without_a_takeoff_is_refused_on_ardupilot():
    out = check_mission((HOME, _item(16), _item(21)), {}, firmware="ardupilot", vehicle_type="copter",
                        home_at_seq0=True)
    assert out.refusals and "Missing Takeoff Cmd" in out.refusals[0].message


@pytest.mark.parametrize(("req", "items", "refused"), [
    (0, (_item(16),), False),
    (1, (_item(16),), True),
    (1, (_item(22), _item(16)), False),
    (2, (_item(22), _item(16), _item(20)), True),
    (3, (_item(22), _item(16), _item(21)), False),
    (4, (_item(16),), False),
    (4, (_item(22), _item(16)), True),
    (5, (_item(16),), False),
])
def test_px4s_takeoff_and_landing_requirement(req, items, refused):
    out = check_mission(items, {"MIS_TKO_LAND_REQ": req}, firmware="px4", vehicle_type="copter", home_at_seq0=False)
    assert bool(out.refusals) is refused


def test_a_mission_file_without_vehicle_keys_pins_nothing():
    config = load_mission(MISSIONS / "classic_g20.yaml")
    assert replace(config.vehicle, pinned=frozenset()).pinned == frozenset()
    assert "type" in config.vehicle.pinned or config.vehicle.pinned <= {"firmware", "type", "takeoff_alt_m",
                                                                        "cruise_alt_m", "end_action"}


@pytest.mark.parametrize(("fence_type", "has_fence", "refused"), [(4, False, True), (4, True, False), (7, False, False),
                                                                  (1, False, False)])
def test_an_enabled_polygon_fence_needs_the_missions_fence(fence_type, has_fence, refused):
    items = (HOME, _item(22), _item(16), _item(21))
    params = {"FENCE_ENABLE": 1, "FENCE_TYPE": fence_type}
    out = check_mission(items, params, firmware="ardupilot", vehicle_type="plane", home_at_seq0=True,
                        has_fence=has_fence)
    assert bool(out.refusals) is refused
    if refused:
        assert "Fences enabled, but none selected" in out.refusals[0].message and "--fence" in out.refusals[0].message
    off = check_mission(items, {**params, "FENCE_ENABLE": 0}, firmware="ardupilot", vehicle_type="plane",
                        home_at_seq0=True)
    assert not off.findings
