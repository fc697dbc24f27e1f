"""Parameters: the tables, the parameter protocol as each firmware answers it, the
configuration checks, and flying with changed parameters (sans-IO, simulated time)."""

from __future__ import annotations

import math
import struct
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from sim_helpers import GCS, HOME, Station, count_msg, item, of_type, to_msg

from sim import Simulator, SimulatorConfig
from sim.__main__ import build_parser, config_from_args
from sim.autopilot import Autopilot, AutopilotConfig
from sim.firmware import profile
from sim.items import Firmware, Outgoing, VehicleType
from sim.params import HASH_PARAM, FrozenParams

M = mavlink
FLAVOURS = [("ardupilot", "copter"), ("ardupilot", "plane"), ("px4", "copter"), ("px4", "plane")]


def autopilot(firmware: str = "ardupilot", vehicle_type: str = "copter", **kw: Any) -> Autopilot:
    return Autopilot(AutopilotConfig(firmware=Firmware(firmware), vehicle_type=VehicleType(vehicle_type), home=HOME, **kw))


def read(ap: Autopilot, name: str = "", index: int = -1) -> list[Outgoing]:
    return ap.handle(M.MAVLink_param_request_read_message(1, 1, name.encode(), index), GCS, 0.0)


def param_set(ap: Autopilot, name: str, value: float, mav_type: int = M.MAV_PARAM_TYPE_REAL32) -> list[Outgoing]:
    return ap.handle(M.MAVLink_param_set_message(1, 1, name.encode(), value, mav_type), GCS, 0.0)


def int_bits(value: float) -> int:
    """PX4's byte-wise encoding: the int32 whose bytes the float carries."""
    return struct.unpack("<i", struct.pack("<f", value))[0]


def arm(ap: Autopilot) -> tuple[int, list[Outgoing]]:
    out = ap.handle(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0), GCS, 0.0)
    return of_type(out, "COMMAND_ACK")[0].result, out


def upload(ap: Autopilot, items: list, mission_type: int = 0) -> None:
    ap.handle(count_msg(len(items), mission_type), GCS, 0.0)
    for it in items:
        out = ap.handle(to_msg(it), GCS, 0.0)
    assert of_type(out, "MISSION_ACK")[0].type == M.MAV_MISSION_ACCEPTED


# ---------------------------------------------------------------------- tables


@pytest.mark.parametrize("firmware, vehicle_type", FLAVOURS)
def test_every_row_is_sane_and_traceable(firmware: str, vehicle_type: str) -> None:
    specs = profile(firmware, vehicle_type).params
    assert len({s.name for s in specs}) == len(specs)
    for spec in specs:
        assert len(spec.name) <= 16 and spec.source, spec
        low, high = spec.valid
        assert low <= spec.default <= high, spec
        if firmware == "px4":  # PX4 keeps INT32 and FLOAT only
            assert spec.mav_type in (M.MAV_PARAM_TYPE_INT32, M.MAV_PARAM_TYPE_REAL32), spec


@pytest.mark.parametrize("firmware, vehicle_type", FLAVOURS)
def test_default_limits_are_the_firmware_defaults(firmware: str, vehicle_type: str) -> None:
    ap = autopilot(firmware, vehicle_type)
    lim = ap.vehicle.limits
    expected = {
        ("ardupilot", "copter"): (10.0, 2.0, 15.0),  # WP_SPD, WP_RADIUS_M, RTL_ALT_M
        ("ardupilot", "plane"): (22.0, 50.0, 100.0),  # AIRSPEED_CRUISE, WP_RADIUS, RTL_ALTITUDE
        ("px4", "copter"): (5.0, 10.0, 60.0),  # MPC_XY_CRUISE, NAV_ACC_RAD, RTL_RETURN_ALT
        ("px4", "plane"): (15.0, 10.0, 60.0),  # FW_AIRSPD_TRIM, NAV_ACC_RAD, RTL_RETURN_ALT
    }[(firmware, vehicle_type)]
    assert (lim.cruise_speed_m_s, lim.acceptance_radius_m, lim.rtl_alt_m) == expected


# ---------------------------------------------------------------------- ArduPilot's protocol


def test_ardupilot_read_by_name_and_by_index() -> None:
    ap = autopilot()
    (value,) = of_type(read(ap, "WP_SPD"), "PARAM_VALUE")
    count = len(ap.profile.params)
    assert (value.param_id, value.param_value, value.param_type) == ("WP_SPD", 10.0, M.MAV_PARAM_TYPE_REAL32)
    assert (value.param_count, value.param_index) == (count, 65535)  # SITL: the request's -1
    (by_index,) = of_type(read(ap, "", 3), "PARAM_VALUE")
    assert by_index.param_index == 3 and by_index.param_id == ap.profile.params[3].name
    # the index wins over a name given with it; -1 only means "by name"
    assert of_type(read(ap, "WP_SPD", 0), "PARAM_VALUE")[0].param_id == ap.profile.params[0].name
    # past the end, or -2 (by index even with a name): PARAM_ERROR with the index asked
    for out, index in ((read(ap, "", count), count), (read(ap, "WP_SPD", -2), -2)):
        (error,) = of_type(out, "PARAM_ERROR")
        assert (error.param_id, error.param_index, error.error) == ("", index, M.MAV_PARAM_ERROR_DOES_NOT_EXIST)
    # ArduPilot finds some names whatever their case, answering with the name as asked (SITL)
    assert of_type(read(ap, "rtl_alt_m"), "PARAM_VALUE")[0].param_id == "rtl_alt_m"
    assert of_type(read(ap, "wp_spd"), "PARAM_ERROR")[0].param_id == "wp_spd"
    assert of_type(read(ap, "MAV_SYSID"), "PARAM_VALUE")[0].param_type == M.MAV_PARAM_TYPE_INT16


def test_ardupilot_unknown_names_get_param_error() -> None:
    """SITL 4.8: PARAM_ERROR DOES_NOT_EXIST to the asker, the name as asked, index -1."""
    ap = autopilot()
    for out, name in ((read(ap, "WPNAV_SPEED"), "WPNAV_SPEED"), (param_set(ap, "NO_SUCH_PARAM", 5.0), "NO_SUCH_PARAM")):
        (error,) = of_type(out, "PARAM_ERROR")  # WPNAV_SPEED: 4.8 renamed it WP_SPD
        assert (error.param_id, error.param_index, error.error) == (name, -1, M.MAV_PARAM_ERROR_DOES_NOT_EXIST)
        assert (error.target_system, error.target_component) == (GCS.sysid, GCS.compid)
        assert [o.to for o in out] == [GCS.peer]


def test_ardupilot_list_streams_every_parameter() -> None:
    ap = autopilot("ardupilot", "plane")
    values = of_type(ap.handle(M.MAVLink_param_request_list_message(1, 1), GCS, 0.0), "PARAM_VALUE")
    assert [v.param_index for v in values] == list(range(len(values)))
    assert {v.param_count for v in values} == {len(values)}
    assert {v.param_id: v.param_value for v in values} == ap.profile.param_defaults()


def test_ardupilot_set_stores_as_the_firmware_and_echoes_to_every_link() -> None:
    ap = autopilot("ardupilot", "plane")
    out = param_set(ap, "ROLL_LIMIT_DEG", 45.0)
    assert [o.to for o in out] == [None]  # send_to_active_channels
    echo = out[0].msg
    assert (echo.param_id, echo.param_value, echo.param_type, echo.param_index) == (
        "ROLL_LIMIT_DEG",
        45.0,
        M.MAV_PARAM_TYPE_REAL32,
        65535,
    )
    assert ap.params["ROLL_LIMIT_DEG"] == 45.0
    # what SITL kept: INT8 300 -> 127, -2.6 -> -2, 1.995 sent as REAL32 -> 2; NaN refused
    for sent, kept in ((300.0, 127.0), (-2.6, -2.0), (1.995, 2.0)):
        assert of_type(param_set(ap, "RTL_AUTOLAND", sent), "PARAM_VALUE")[0].param_value == kept
    (error,) = of_type(param_set(ap, "RTL_AUTOLAND", math.nan), "PARAM_ERROR")
    assert error.error == M.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE and ap.params["RTL_AUTOLAND"] == 2.0
    assert of_type(param_set(ap, "WP_RADIUS", 40000.0, M.MAV_PARAM_TYPE_INT16), "PARAM_VALUE")[0].param_value == 32767.0
    assert of_type(read(ap, "WP_RADIUS"), "PARAM_VALUE")[0].param_value == 32767.0


def test_ardupilot_echoes_a_never_saved_grouped_default_as_real32() -> None:
    """SITL: MAV_SYSID (INT16) set to its default 1 before it was ever saved: echo type REAL32;
    once a set has changed it, the echo has its own type."""
    ap = autopilot("ardupilot", "plane")
    assert of_type(param_set(ap, "MAV_SYSID", 1.0), "PARAM_VALUE")[0].param_type == M.MAV_PARAM_TYPE_REAL32
    assert of_type(param_set(ap, "WP_RADIUS", 50.0), "PARAM_VALUE")[0].param_type == M.MAV_PARAM_TYPE_INT16  # not grouped
    assert of_type(param_set(ap, "TKOFF_ALT", 60.0), "PARAM_VALUE")[0].param_type == M.MAV_PARAM_TYPE_INT16
    assert of_type(param_set(ap, "TKOFF_ALT", 50.0), "PARAM_VALUE")[0].param_type == M.MAV_PARAM_TYPE_INT16  # saved now


def test_the_sysid_parameter_is_the_vehicles_sysid() -> None:
    assert of_type(read(autopilot(sysid=7), "MAV_SYSID"), "PARAM_VALUE")[0].param_value == 7.0
    assert int_bits(of_type(read(autopilot("px4", sysid=7), "MAV_SYS_ID"), "PARAM_VALUE")[0].param_value) == 7


# ---------------------------------------------------------------------- PX4's protocol


def test_px4_encodes_integers_bytewise() -> None:
    ap = autopilot("px4")
    (value,) = of_type(read(ap, "GF_ACTION"), "PARAM_VALUE")
    assert value.param_type == M.MAV_PARAM_TYPE_INT32 and int_bits(value.param_value) == 2
    assert value.param_index == [s.name for s in ap.profile.params].index("GF_ACTION")  # its own index
    wire = struct.unpack("<f", struct.pack("<i", 4))[0]
    (echo,) = of_type(param_set(ap, "GF_ACTION", wire, M.MAV_PARAM_TYPE_INT32), "PARAM_VALUE")
    assert int_bits(echo.param_value) == 4 and ap.params["GF_ACTION"] == 4.0
    # a PARAM_SET whose type is not the parameter's is ignored ("param types mismatch")
    assert param_set(ap, "GF_ACTION", 1.0, M.MAV_PARAM_TYPE_REAL32) == [] and ap.params["GF_ACTION"] == 4.0
    (floaty,) = of_type(param_set(ap, "MPC_XY_CRUISE", 7.5), "PARAM_VALUE")
    assert floaty.param_value == 7.5 and floaty.param_type == M.MAV_PARAM_TYPE_REAL32


def test_px4_answers_unknown_parameters_with_param_error() -> None:
    ap = autopilot("px4")
    for out, name, index in (
        (read(ap, "WP_SPD"), "WP_SPD", -1),
        (read(ap, "", 999), "", 999),
        (param_set(ap, "NO_SUCH_PARAM", 1.0), "NO_SUCH_PARAM", -1),
    ):
        (error,) = of_type(out, "PARAM_ERROR")
        assert (error.param_id, error.param_index, error.error) == (name, index, M.MAV_PARAM_ERROR_DOES_NOT_EXIST)
        assert (error.target_system, error.target_component) == (GCS.sysid, GCS.compid)
    assert of_type(read(ap, "mpc_xy_cruise"), "PARAM_ERROR")  # PX4 compares names exactly


def test_px4_list_starts_with_the_hash_check() -> None:
    ap = autopilot("px4")
    values = of_type(ap.handle(M.MAVLink_param_request_list_message(1, 1), GCS, 0.0), "PARAM_VALUE")
    assert values[0].param_id == HASH_PARAM and values[0].param_type == M.MAV_PARAM_TYPE_UINT32
    assert [v.param_index for v in values[1:]] == list(range(len(values) - 1))
    assert {v.param_count for v in values} == {len(values) - 1}


@pytest.mark.parametrize("firmware, bytewise", [("ardupilot", False), ("px4", True)])
def test_autopilot_version_says_how_parameters_are_encoded(firmware: str, bytewise: bool) -> None:
    version = autopilot(firmware).autopilot_version()
    assert version.capabilities & M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    assert bool(version.capabilities & M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE) is bytewise
    assert not version.capabilities & M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST  # SITL sets neither


# ---------------------------------------------------------------------- configuration


def test_config_params_are_checked_and_frozen() -> None:
    assert SimulatorConfig().params == {}
    cfg = SimulatorConfig(vehicle_type="plane", params={"AIRSPEED_CRUISE": 30, "ROLL_LIMIT_DEG": 25.0})
    assert isinstance(cfg.params, FrozenParams) and cfg.params == {"AIRSPEED_CRUISE": 30.0, "ROLL_LIMIT_DEG": 25.0}
    hash(cfg)
    with pytest.raises(TypeError):
        cfg.params["AIRSPEED_CRUISE"] = 1.0  # type: ignore[index]


@pytest.mark.parametrize(
    "kw, words",
    [
        ({"params": {"WPNAV_SPEED": 500}}, ["'WPNAV_SPEED'", "WP_SPD"]),
        ({"params": {"WP_SPD": 50}}, ["0.2 <= WP_SPD <= 20 m/s", "50"]),
        ({"params": {"WP_SPD": "fast"}}, ["WP_SPD is a number"]),
        ({"params": {"FENCE_ENABLE": 0.5}}, ["FENCE_ENABLE is a whole number"]),
        ({"params": {"WP_SPD": math.nan}}, ["WP_SPD"]),
        ({"params": {"MAV_SYSID": 3}}, ["MAV_SYSID is set by sysid"]),
        ({"params": {"AIRSPEED_CRUISE": 30}}, ["'AIRSPEED_CRUISE'", "ardupilot copter"]),
        ({"firmware": "px4", "params": {"GF_ACTION": 9}}, ["0 <= GF_ACTION <= 5"]),
        ({"params": ["WP_SPD"]}, ["params is a mapping"]),
    ],
)
def test_config_refuses_bad_params_saying_what_is_valid(kw: dict, words: list[str]) -> None:
    with pytest.raises(ValueError) as err:
        SimulatorConfig(**kw)
    for word in words:
        assert word in str(err.value)


def test_cli_param_flag_is_repeatable() -> None:
    args = build_parser().parse_args(["--type", "plane", "--param", "AIRSPEED_CRUISE=30", "--param", "ROLL_LIMIT_DEG=25"])
    assert config_from_args(args).params == {"AIRSPEED_CRUISE": 30.0, "ROLL_LIMIT_DEG": 25.0}


# ---------------------------------------------------------------------- flying with them


def _fly(ap: Autopilot, seconds: float, dt: float = 0.05) -> list[tuple[float, float, float]]:
    """(north, east, ground speed) every step."""
    samples = []
    for _ in range(round(seconds / dt)):
        ap.step(dt)
        v = ap.vehicle
        samples.append((v.north_m, v.east_m, v.ground_speed_m_s))
    return samples


def _start(ap: Autopilot, items: list) -> None:
    upload(ap, items)
    assert arm(ap)[0] == M.MAV_RESULT_ACCEPTED
    out = ap.handle(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0, 0, 0), GCS, 0.0)
    assert of_type(out, "COMMAND_ACK")[0].result == M.MAV_RESULT_ACCEPTED


def _north_leg(north_m: float, alt_m: float = 20.0) -> list:
    lat = HOME[0] + north_m / 111_000.0
    return [
        item(0, *HOME[:2], 0.0, frame=M.MAV_FRAME_GLOBAL),
        item(1, 0, 0, alt_m, command=M.MAV_CMD_NAV_TAKEOFF),
        item(2, lat, HOME[1], alt_m),
    ]


@pytest.mark.parametrize("how", ["config", "param_set"])
def test_a_copter_at_wp_spd_5_flies_slower(how: str) -> None:
    default = autopilot()
    slow = autopilot(params=FrozenParams({"WP_SPD": 5.0})) if how == "config" else autopilot()
    if how == "param_set":
        assert of_type(param_set(slow, "WP_SPD", 5.0), "PARAM_VALUE")  # before takeoff
    fastest = {}
    for name, ap in (("default", default), ("slow", slow)):
        _start(ap, _north_leg(400.0))
        fastest[name] = max(s[2] for s in _fly(ap, 60.0))
    assert fastest["default"] == pytest.approx(10.0, abs=0.3)
    assert fastest["slow"] == pytest.approx(5.0, abs=0.3)


def test_a_plane_at_cruise_30_and_bank_25_turns_wider() -> None:
    """A 90 degree corner: the wide plane (AIRSPEED_CRUISE 30, ROLL_LIMIT_DEG 25: a 197 m
    radius against 23 m) swings out much farther past the corner."""
    lat_n = HOME[0] + 1500.0 / 111_000.0
    lon_e = HOME[1] + 1500.0 / (111_000.0 * math.cos(math.radians(HOME[0])))
    items = [
        item(0, *HOME[:2], 0.0, frame=M.MAV_FRAME_GLOBAL),
        item(1, 0, 0, 50.0, command=M.MAV_CMD_NAV_TAKEOFF),
        item(2, lat_n, HOME[1], 50.0),
        item(3, lat_n, lon_e, 50.0),
    ]
    overshoot = {}
    for name, params in (("default", {}), ("wide", {"AIRSPEED_CRUISE": 30.0, "ROLL_LIMIT_DEG": 25.0})):
        ap = autopilot("ardupilot", "plane", params=FrozenParams(params))
        _start(ap, items)
        samples = _fly(ap, 150.0, dt=0.1)
        overshoot[name] = max(s[0] for s in samples) - 1500.0
        if name == "wide":
            assert max(s[2] for s in samples) == pytest.approx(30.0, abs=0.5)
    assert ap.vehicle.limits.min_turn_radius_m == pytest.approx(30.0**2 / (9.80665 * math.tan(math.radians(25.0))))
    assert overshoot["wide"] > overshoot["default"] + 60.0, overshoot


def test_limits_pinned_by_a_test_stay_when_a_parameter_changes() -> None:
    ap = Autopilot(
        AutopilotConfig(home=HOME),
        limits=profile("ardupilot", "copter").limits_from_params(
            {**profile("ardupilot", "copter").param_defaults(), "WP_SPD": 3.0}
        ),
    )
    param_set(ap, "WP_SPD", 12.0)
    assert ap.vehicle.limits.cruise_speed_m_s == 3.0 and ap.params["WP_SPD"] == 12.0


def test_a_wild_value_on_the_wire_is_stored_but_flown_within_the_documented_range() -> None:
    ap = autopilot("ardupilot", "plane")
    assert of_type(param_set(ap, "ROLL_LIMIT_DEG", 500.0), "PARAM_VALUE")[0].param_value == 500.0  # as SITL
    assert ap.params["ROLL_LIMIT_DEG"] == 500.0 and ap.vehicle.limits.bank_limit_deg == 85.0


# ---------------------------------------------------------------------- arming checks


def _with_land_start(firmware: str = "ardupilot") -> list:
    return [
        *_north_leg(300.0, 50.0),
        item(3, 0, 0, 0.0, command=M.MAV_CMD_DO_LAND_START, frame=M.MAV_FRAME_GLOBAL),
        item(4, *HOME[:2], 0.0, command=M.MAV_CMD_NAV_LAND),
    ]


def test_arduplane_refuses_a_do_land_start_while_rtl_autoland_is_0() -> None:
    ap = autopilot("ardupilot", "plane")
    upload(ap, _with_land_start())
    result, out = arm(ap)
    (text,) = of_type(out, "STATUSTEXT")
    assert result == M.MAV_RESULT_FAILED and not ap.armed
    assert (text.severity, text.text) == (M.MAV_SEVERITY_CRITICAL, "Arm: DO_LAND_START set and RTL_AUTOLAND disabled")
    assert arm(ap)[0] == M.MAV_RESULT_FAILED  # every attempt
    param_set(ap, "RTL_AUTOLAND", 2.0, M.MAV_PARAM_TYPE_INT8)
    assert arm(ap)[0] == M.MAV_RESULT_ACCEPTED


def test_a_plane_configured_with_rtl_autoland_arms_and_arducopter_never_checks() -> None:
    plane = autopilot("ardupilot", "plane", params=FrozenParams({"RTL_AUTOLAND": 2}))
    copter = autopilot()
    for ap in (plane, copter):
        upload(ap, _with_land_start())
        assert arm(ap)[0] == M.MAV_RESULT_ACCEPTED


def test_a_return_path_start_trips_the_same_check() -> None:
    ap = autopilot("ardupilot", "plane")
    items = _north_leg(300.0, 50.0) + [item(3, 0, 0, 0.0, command=M.MAV_CMD_DO_RETURN_PATH_START, frame=M.MAV_FRAME_GLOBAL)]
    upload(ap, items)
    result, out = arm(ap)
    assert result == M.MAV_RESULT_FAILED
    assert of_type(out, "STATUSTEXT")[0].text == "Arm: DO_RETURN_PATH_START set and RTL_AUTOLAND dis"  # 50 characters


@pytest.mark.parametrize("vehicle_type", ["copter", "plane"])
def test_an_enabled_fence_needs_a_fence_it_selects(vehicle_type: str) -> None:
    ap = autopilot("ardupilot", vehicle_type, params=FrozenParams({"FENCE_ENABLE": 1, "FENCE_TYPE": 4}))
    result, out = arm(ap)
    assert result == M.MAV_RESULT_FAILED
    assert of_type(out, "STATUSTEXT")[0].text == "Arm: Fences enabled, but none selected"
    param_set(ap, "FENCE_TYPE", 7.0)  # altitude and circle need no upload (ArduCopter's default)
    assert arm(ap)[0] == M.MAV_RESULT_ACCEPTED


# ---------------------------------------------------------------------- over the link


def test_params_over_a_socket_and_the_vehicle_handle() -> None:
    """--param's values answer a read on the wire; a PARAM_SET's echo reaches the station,
    and the vehicle handle shows the value."""
    cfg = SimulatorConfig(listen="udpin:127.0.0.1:0", vehicle_type="plane", params={"AIRSPEED_CRUISE": 25.0}, speedup=20)
    with Simulator(cfg) as s, Station(s.connect_url) as gcs:
        gcs.hello()
        gcs.send(M.MAVLink_param_request_read_message(1, 1, b"AIRSPEED_CRUISE", -1))
        assert gcs.recv("PARAM_VALUE", cond=lambda m: m.param_id == "AIRSPEED_CRUISE").param_value == 25.0
        gcs.send(M.MAVLink_param_set_message(1, 1, b"RTL_AUTOLAND", 2.0, M.MAV_PARAM_TYPE_INT8))
        echo = gcs.recv("PARAM_VALUE", cond=lambda m: m.param_id == "RTL_AUTOLAND")
        assert (echo.param_value, echo.param_type, echo.param_index) == (2.0, M.MAV_PARAM_TYPE_INT8, 65535)
        assert s.vehicle().params["RTL_AUTOLAND"] == 2.0
        assert s.vehicle().params["AIRSPEED_CRUISE"] == 25.0


def test_a_failing_check_is_told_every_30_s_while_disarmed() -> None:
    ap = autopilot("ardupilot", "plane")
    upload(ap, _with_land_start())
    texts = []
    for _ in range(int(65 / 0.5)):
        texts += [m.text for m in of_type(ap.step(0.5), "STATUSTEXT")]
    assert texts == ["PreArm: DO_LAND_START set and RTL_AUTOLAND disable"] * 3  # at 0, 30 and 60 s
    param_set(ap, "RTL_AUTOLAND", 2.0)
    assert not any(of_type(ap.step(0.5), "STATUSTEXT") for _ in range(int(65 / 0.5)))


def test_a_param_set_in_flight_changes_the_speed_from_then_on() -> None:
    ap = autopilot()
    _start(ap, _north_leg(800.0))
    before = _fly(ap, 40.0)
    assert before[-1][2] == pytest.approx(10.0, abs=0.3)
    param_set(ap, "WP_SPD", 4.0)
    after = _fly(ap, 20.0)
    assert after[-1][2] == pytest.approx(4.0, abs=0.3)
