"""The autopilot without sockets: commands and their results, modes, arming, telemetry."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from sim_helpers import GCS, HOME, count_msg, of_type, square_mission, to_msg

from sim.autopilot import Autopilot, AutopilotConfig, Behaviour
from sim.codec import extension_fields
from sim.firmware import profile as firmware_profile
from sim.items import Firmware, MissionType, Outgoing, VehicleType

M = mavlink


def autopilot(firmware: str = "ardupilot", vehicle_type: str = "copter", **kw: Any) -> Autopilot:
    return Autopilot(AutopilotConfig(firmware=Firmware(firmware), vehicle_type=VehicleType(vehicle_type), home=HOME, **kw))


def command(ap: Autopilot, cmd: int, *params: float, confirmation: int = 0, now: float = 0.0) -> tuple[int, list[Outgoing]]:
    p = list(params) + [0.0] * (7 - len(params))
    out = ap.handle(M.MAVLink_command_long_message(1, 1, cmd, confirmation, *p), GCS, now)
    (ack,) = of_type(out, "COMMAND_ACK")
    assert ack.command == cmd and ack.target_system == GCS.sysid
    return ack.result, out


def upload(ap: Autopilot, items: list) -> None:
    ap.handle(count_msg(len(items)), GCS, 0.0)
    for it in items:
        out = ap.handle(to_msg(it), GCS, 0.0)
    assert of_type(out, "MISSION_ACK")[0].type == M.MAV_MISSION_ACCEPTED


def started(ap: Autopilot, items: list) -> list[Outgoing]:
    """Upload, arm, MISSION_START; returns what the start sent."""
    upload(ap, items)
    command(ap, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    result, out = command(ap, M.MAV_CMD_MISSION_START)
    assert result == M.MAV_RESULT_ACCEPTED
    return out


def flying_a_square() -> Autopilot:
    ap = autopilot()
    started(ap, square_mission(4, side_m=80))
    return ap


def fly(ap: Autopilot, seconds: float, dt: float = 0.05) -> list[Outgoing]:
    out = []
    for _ in range(round(seconds / dt)):
        out += ap.step(dt)
    return out


def test_messages_for_other_systems_are_not_accepted() -> None:
    ap = autopilot()
    assert ap.accepts(M.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    assert ap.accepts(M.MAVLink_command_long_message(0, 0, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    assert not ap.accepts(M.MAVLink_command_long_message(2, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    assert not ap.accepts(M.MAVLink_command_long_message(1, 100, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    assert not ap.accepts(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))


def test_arming_waits_for_the_ekf_and_gps_as_on_ardupilot() -> None:
    ap = autopilot(ready_after_s=10.0)
    assert ap.heartbeat().system_status == M.MAV_STATE_BOOT
    seen = []
    for _ in range(12):
        result, out = command(ap, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        if result == M.MAV_RESULT_ACCEPTED:
            break
        (text,) = of_type(out, "STATUSTEXT")
        assert result == M.MAV_RESULT_FAILED and not ap.armed  # SITL: FAILED, CRITICAL "Arm: ..."
        assert text.severity == M.MAV_SEVERITY_CRITICAL and text.text.startswith("Arm: ")
        seen.append(text.text)
        fly(ap, 1.0)
    assert ap.armed and ap.time_s == pytest.approx(10.0, abs=0.1)
    assert seen[:3] == ["Arm: System not initialised"] * 2 + ["Arm: AHRS: EKF3 still initialising"]
    assert seen[-1] == "Arm: Need Position Estimate"
    assert [t.text for t in of_type(out, "STATUSTEXT")] == ["Arming motors"] and of_type(out, "HOME_POSITION")
    hb = ap.heartbeat()
    # armed on the ground: STANDBY, ACTIVE only once airborne (SITL)
    assert hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED and hb.system_status == M.MAV_STATE_STANDBY


def test_disarm_in_flight_is_denied_unless_forced() -> None:
    ap = autopilot()
    command(ap, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert command(ap, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10)[0] == M.MAV_RESULT_ACCEPTED
    fly(ap, 8)
    assert ap.flying and ap.vehicle.up_m == pytest.approx(10, abs=0.6)
    assert command(ap, M.MAV_CMD_COMPONENT_ARM_DISARM, 0)[0] == M.MAV_RESULT_DENIED
    assert ap.armed
    assert command(ap, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196)[0] == M.MAV_RESULT_ACCEPTED
    assert not ap.armed


def test_repeated_command_with_higher_confirmation_is_not_executed_twice() -> None:
    ap = autopilot()
    assert command(ap, M.MAV_CMD_DO_SET_MODE, 1, 4)[0] == M.MAV_RESULT_ACCEPTED  # GUIDED
    command(ap, M.MAV_CMD_DO_SET_MODE, 1, 5, now=0.5)  # LOITER, by another request
    # The first request's retransmission (its ACK was lost) must not undo that.
    result, _ = command(ap, M.MAV_CMD_DO_SET_MODE, 1, 4, confirmation=1, now=1.0)
    assert result == M.MAV_RESULT_ACCEPTED
    assert ap.mode.name == "LOITER"


def test_repeat_detection_works_with_nan_parameters() -> None:
    ap = autopilot("px4")
    nan = math.nan
    command(ap, M.MAV_CMD_COMPONENT_ARM_DISARM, 1, nan, nan, nan, nan, nan, nan)
    command(ap, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, nan, nan, nan, nan, nan, nan)
    command(ap, M.MAV_CMD_COMPONENT_ARM_DISARM, 1, nan, nan, nan, nan, nan, nan)
    command(ap, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, nan, nan, nan, nan, nan, nan, confirmation=1)
    assert ap.armed  # the repeated disarm was acknowledged, not executed


@pytest.mark.parametrize(
    "firmware, vehicle_type, name, custom, behaviour",
    [
        ("ardupilot", "copter", "AUTO", 3, Behaviour.AUTO),
        ("ardupilot", "copter", "GUIDED", 4, Behaviour.GUIDED),
        ("ardupilot", "copter", "LOITER", 5, Behaviour.LOITER),
        ("ardupilot", "copter", "RTL", 6, Behaviour.RTL),
        ("ardupilot", "copter", "LAND", 9, Behaviour.LAND),
        ("ardupilot", "plane", "AUTO", 10, Behaviour.AUTO),
        ("ardupilot", "plane", "RTL", 11, Behaviour.RTL),
        ("ardupilot", "plane", "LOITER", 12, Behaviour.LOITER),
        ("ardupilot", "plane", "GUIDED", 15, Behaviour.GUIDED),
        ("px4", "copter", "AUTO.MISSION", (4 << 16) | (4 << 24), Behaviour.AUTO),
        ("px4", "copter", "AUTO.LOITER", (4 << 16) | (3 << 24), Behaviour.LOITER),
        ("px4", "copter", "AUTO.RTL", (4 << 16) | (5 << 24), Behaviour.RTL),
        ("px4", "copter", "AUTO.LAND", (4 << 16) | (6 << 24), Behaviour.LAND),
        ("px4", "copter", "OFFBOARD", 6 << 16, Behaviour.GUIDED),
    ],
)
def test_set_mode(firmware: str, vehicle_type: str, name: str, custom: int, behaviour: Behaviour) -> None:
    ap = autopilot(firmware, vehicle_type)
    first = 1 if firmware == "ardupilot" else 0
    upload(ap, square_mission(2, home_item=bool(first)))
    if firmware == "px4":
        params = (1, (custom >> 16) & 0xFF, custom >> 24)
    else:
        params = (1, custom)
    assert command(ap, M.MAV_CMD_DO_SET_MODE, *params)[0] == M.MAV_RESULT_ACCEPTED
    assert ap.mode.name == name and ap.mode.behaviour is behaviour
    hb = ap.heartbeat()
    assert hb.custom_mode == custom and hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


def test_set_mode_message_is_acknowledged_like_ardupilot() -> None:
    ap = autopilot()
    out = ap.handle(M.MAVLink_set_mode_message(1, 1, 4), GCS, 0.0)
    assert of_type(out, "COMMAND_ACK")[0].command == M.MAVLINK_MSG_ID_SET_MODE
    assert ap.mode.name == "GUIDED"


@pytest.mark.parametrize(
    "params, result",
    [
        ((1, 99), M.MAV_RESULT_FAILED),  # no such mode (SITL: FAILED, "No such mode 99")
        ((0, 4), M.MAV_RESULT_UNSUPPORTED),  # not a custom mode
        ((1, 3), M.MAV_RESULT_FAILED),  # AUTO without a mission
    ],
)
def test_set_mode_refused(params: tuple, result: int) -> None:
    ap = autopilot()
    assert command(ap, M.MAV_CMD_DO_SET_MODE, *params)[0] == result
    assert ap.mode.name == "STABILIZE"


def test_unknown_command_is_unsupported() -> None:
    assert command(autopilot(), 31000)[0] == M.MAV_RESULT_UNSUPPORTED


def test_command_int_is_answered() -> None:
    ap = autopilot()
    out = ap.handle(M.MAVLink_command_int_message(1, 1, 6, M.MAV_CMD_DO_CHANGE_SPEED, 0, 0, 1, 7, -1, 0, 0, 0, 0), GCS, 0.0)
    assert of_type(out, "COMMAND_ACK")[0].result == M.MAV_RESULT_ACCEPTED
    assert ap.vehicle.cruise_speed_m_s == 7


def test_autopilot_version_and_message_intervals() -> None:
    ap = autopilot("px4")
    result, out = command(ap, M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    (version,) = of_type(out, "AUTOPILOT_VERSION")
    assert result == M.MAV_RESULT_ACCEPTED
    assert version.capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    assert version.capabilities & M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    _, out = command(ap, M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1)
    assert of_type(out, "AUTOPILOT_VERSION")
    result, out = command(ap, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 1_000_000)
    assert result == M.MAV_RESULT_ACCEPTED
    assert of_type(out, "MESSAGE_INTERVAL")[0].interval_us == 1_000_000
    _, out = command(ap, M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT)
    assert of_type(out, "MESSAGE_INTERVAL")[0].interval_us == 1_000_000
    assert command(ap, M.MAV_CMD_REQUEST_MESSAGE, 9999)[0] == M.MAV_RESULT_UNSUPPORTED
    assert command(ap, M.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 100)[0] == M.MAV_RESULT_UNSUPPORTED


def test_ardupilot_message_interval_commands() -> None:
    """SITL: SET_MESSAGE_INTERVAL is answered with the ACK alone, GET with MESSAGE_INTERVAL
    before the ACK; an unknown message is DENIED, an unknown REQUEST_MESSAGE FAILED."""
    ap = autopilot()
    mid = M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE
    result, out = command(ap, M.MAV_CMD_SET_MESSAGE_INTERVAL, mid, 250_000)
    assert result == M.MAV_RESULT_ACCEPTED and not of_type(out, "MESSAGE_INTERVAL")
    out = ap.handle(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_GET_MESSAGE_INTERVAL, 0, mid, 0, 0, 0, 0, 0, 0), GCS, 0.0)
    assert [o.msg.get_type() for o in out] == ["MESSAGE_INTERVAL", "COMMAND_ACK"] and out[0].msg.interval_us == 250_000
    result, out = command(ap, M.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 100)
    assert result == M.MAV_RESULT_DENIED and "9999" in of_type(out, "STATUSTEXT")[0].text
    assert command(ap, M.MAV_CMD_SET_MESSAGE_INTERVAL, mid, -5)[0] == M.MAV_RESULT_DENIED
    assert command(ap, M.MAV_CMD_REQUEST_MESSAGE, 9999)[0] == M.MAV_RESULT_FAILED


def _ardupilot_streams(ap: Autopilot, seconds: float) -> set[str]:
    out: list[Outgoing] = []
    for _ in range(round(seconds * 20)):
        fly(ap, 0.05, dt=0.05)
        out += ap.poll(ap.time_s)
    return {o.msg.get_type() for o in out}


def test_ardupilot_streams_nothing_until_asked() -> None:
    ap = autopilot()
    assert _ardupilot_streams(ap, 5.0) == {"HEARTBEAT"}
    ap.handle(M.MAVLink_request_data_stream_message(1, 1, M.MAV_DATA_STREAM_POSITION, 4, 1), GCS, 0.0)
    assert _ardupilot_streams(ap, 2.0) == {"HEARTBEAT", "GLOBAL_POSITION_INT"}
    ap.handle(M.MAVLink_request_data_stream_message(1, 1, M.MAV_DATA_STREAM_ALL, 2, 1), GCS, 0.0)
    # EXTENDED_SYS_STATE is in no stream: only its interval starts it
    assert _ardupilot_streams(ap, 2.0) == {
        "HEARTBEAT",
        "GLOBAL_POSITION_INT",
        "SYS_STATUS",
        "GPS_RAW_INT",
        "MISSION_CURRENT",
        "ATTITUDE",
        "VFR_HUD",
    }
    ap.handle(M.MAVLink_request_data_stream_message(1, 1, M.MAV_DATA_STREAM_ALL, 0, 0), GCS, 0.0)
    _ardupilot_streams(ap, 1.0)
    assert _ardupilot_streams(ap, 2.0) == {"HEARTBEAT"}


def _count(out: list[Outgoing], name: str) -> int:
    return sum(1 for o in out if o.msg.get_type() == name)


def test_streams_run_in_sim_time_capped_at_a_wall_rate() -> None:
    ap = autopilot("px4")  # PX4 streams by default
    out: list[Outgoing] = []
    # 10 wall seconds at 100x: 1000 simulated seconds, polled at 50 Hz.
    for k in range(500):
        fly(ap, 2.0, dt=0.5)
        out += ap.poll(k * 0.02)
    assert _count(out, "HEARTBEAT") == 10  # 1 Hz wall
    assert _count(out, "MISSION_CURRENT") == 10
    assert 90 <= _count(out, "GLOBAL_POSITION_INT") <= 101  # capped at 10 Hz wall
    command(ap, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, -1)
    out = []
    for k in range(100):
        fly(ap, 1.0, dt=0.5)
        out += ap.poll(20 + k * 0.1)
    assert _count(out, "GLOBAL_POSITION_INT") == 0
    assert _count(out, "SYS_STATUS") > 0


def test_streams_follow_sim_time_at_real_time() -> None:
    ap = autopilot("px4")
    out: list[Outgoing] = []
    for k in range(200):  # 10 s at 1x, polled at 20 Hz
        fly(ap, 0.05, dt=0.05)
        out += ap.poll(k * 0.05)
    assert 38 <= _count(out, "GLOBAL_POSITION_INT") <= 41  # 4 Hz
    assert 9 <= _count(out, "SYS_STATUS") <= 11  # 1 Hz


@pytest.mark.parametrize("firmware, slowed", [("ardupilot", True), ("px4", False)])
def test_streams_slow_down_while_an_upload_is_received_as_on_ardupilot(firmware: str, slowed: bool) -> None:
    def ten_seconds(ap: Autopilot, start_s: float) -> list[Outgoing]:
        out: list[Outgoing] = []
        for k in range(200):  # 10 s at 1x, polled at 20 Hz
            fly(ap, 0.05, dt=0.05)
            out += ap.poll(start_s + k * 0.05)
        return out

    transfer = dataclasses.replace(firmware_profile(firmware, "copter").transfer, first_item_s=100.0, cancel_after_s=None)
    ap = autopilot(firmware, transfer=transfer)
    ap.handle(M.MAVLink_request_data_stream_message(1, 1, M.MAV_DATA_STREAM_ALL, 4, 1), GCS, 0.0)  # ArduPilot: ask
    ap.handle(count_msg(5), GCS, 0.0)  # an upload starts and waits for its first item
    receiving = ten_seconds(ap, 0.0)
    assert ap.missions.receiving
    positions = _count(receiving, "GLOBAL_POSITION_INT")
    assert (9 <= positions <= 11) if slowed else (38 <= positions <= 41)  # 4 Hz, or a quarter of it
    assert 9 <= _count(receiving, "HEARTBEAT") <= 11  # the heartbeat never slows


def _flight(firmware: str) -> tuple[Autopilot, list[Outgoing]]:
    ap = autopilot(firmware)
    out = started(ap, square_mission(3, side_m=40, home_item=firmware == "ardupilot"))
    for _ in range(4000):
        out += ap.step(0.1)
        if not ap.armed:
            break
    return ap, out


@pytest.mark.parametrize("firmware", ["ardupilot", "px4"])
def test_mission_flight_reports_progress_and_disarms(firmware: str) -> None:
    ap, out = _flight(firmware)
    first = 1 if firmware == "ardupilot" else 0
    n = len(ap.mission_items())
    assert [m.seq for m in of_type(out, "MISSION_ITEM_REACHED")] == list(range(first, n))
    current = ap.mission_current()
    assert current.mission_state == M.MISSION_STATE_COMPLETE and current.total == n - first
    ids = extension_fields(_decoded(current))
    assert ids["mission_id"] == ap.missions.opaque_id(MissionType.MISSION) != 0
    assert not ap.armed and ap.vehicle.landed and ap.mission_complete
    texts = [m.text for m in of_type(out, "STATUSTEXT")]
    if firmware == "px4":
        currents = of_type(out, "MISSION_CURRENT")
        assert [m.seq for m in currents][:2] == [first, first + 1]
        assert "Mission complete" in texts
    else:
        # SITL: no MISSION_CURRENT unless streamed; a text as each item starts and as each waypoint
        # is reached; "Disarming motors" once the landing detector has seen the ground
        assert not of_type(out, "MISSION_CURRENT")
        assert texts[:3] == ["Mission: 1 Takeoff", "Mission: 2 WP", "Reached command #2"]
        assert texts[-1] == "Disarming motors" and "Mission complete" not in texts


def test_ardupilot_land_ending_mission_never_completes_and_starts_over() -> None:
    """SITL: NAV_LAND gets no MISSION_ITEM_REACHED; after the disarm the mission restarts at 1."""
    ap = autopilot()
    items = square_mission(2, side_m=30)
    items[-1] = dataclasses.replace(items[-1], command=M.MAV_CMD_NAV_LAND, x=items[-2].x, y=items[-2].y)
    out = started(ap, items)
    states = []
    for _ in range(3000):
        out += ap.step(0.1)
        states.append((ap.vehicle.landed, ap.armed, ap.extended_sys_state().landed_state))
        if not ap.armed:
            break
    reached = [m.seq for m in of_type(out, "MISSION_ITEM_REACHED")]
    assert len(items) - 1 not in reached and not ap.mission_complete
    # the landing detector: ON_GROUND and still armed for a while before the disarm
    assert sum(1 for landed, armed, _ in states if landed and armed) >= 25
    current = ap.mission_current()
    assert (current.seq, current.mission_state) == (1, M.MISSION_STATE_ACTIVE)
    assert [m.text for m in of_type(out, "STATUSTEXT")][-2:] == ["Disarming motors", "Mission: 1 Takeoff"]


def _decoded(msg: Any) -> Any:
    return M.MAVLink(None).decode(bytearray(msg.pack(M.MAVLink(None, 1, 1))))


def test_set_current_while_flying_skips_ahead() -> None:
    ap = flying_a_square()
    fly(ap, 15)
    assert ap.current_seq == 2
    out = ap.handle(M.MAVLink_mission_set_current_message(1, 1, 5), GCS, 0.0)
    assert of_type(out, "MISSION_CURRENT")[0].seq == 5
    out = fly(ap, 120)
    reached = [m.seq for m in of_type(out, "MISSION_ITEM_REACHED")]
    assert reached[0] == 5 and 3 not in reached


def test_set_current_refused_out_of_range() -> None:
    ap = autopilot()
    upload(ap, square_mission(2))
    out = ap.handle(M.MAVLink_mission_set_current_message(1, 1, 50), GCS, 0.0)
    assert out == []  # SITL: no answer at all
    assert command(ap, M.MAV_CMD_DO_SET_MISSION_CURRENT, 50)[0] == M.MAV_RESULT_DENIED
    assert command(ap, M.MAV_CMD_DO_SET_MISSION_CURRENT, 0)[0] == M.MAV_RESULT_ACCEPTED
    assert ap.current_seq == 1  # ArduPilot: seq 0 is home


def test_rtl_and_land_commands() -> None:
    ap = autopilot()
    command(ap, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    command(ap, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 12)
    fly(ap, 10)
    ap.handle(
        M.MAVLink_command_long_message(1, 1, M.MAV_CMD_DO_REPOSITION, 0, -1, 0, 0, 0, HOME[0] + 0.0005, HOME[1], 12), GCS, 0.0
    )
    fly(ap, 30)
    assert ap.vehicle.north_m == pytest.approx(55.6, abs=2)
    assert command(ap, M.MAV_CMD_NAV_RETURN_TO_LAUNCH)[0] == M.MAV_RESULT_ACCEPTED
    assert ap.mode.name == "RTL"
    fly(ap, 60)
    assert not ap.armed and math.hypot(ap.vehicle.north_m, ap.vehicle.east_m) < 2.5
    command(ap, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)  # refused in RTL: a copter's rule
    assert not ap.armed
    command(ap, M.MAV_CMD_DO_SET_MODE, 1, 4)
    command(ap, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    command(ap, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5)
    fly(ap, 5)
    assert command(ap, M.MAV_CMD_NAV_LAND)[0] == M.MAV_RESULT_ACCEPTED
    fly(ap, 30)
    assert not ap.armed and ap.vehicle.landed


def test_takeoff_needs_arming_and_px4_takes_amsl() -> None:
    ap = autopilot("px4")
    assert command(ap, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, HOME[2] + 15)[0] == M.MAV_RESULT_DENIED
    command(ap, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert command(ap, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, math.nan, math.nan, HOME[2] + 15)[0] == M.MAV_RESULT_ACCEPTED
    fly(ap, 12)
    assert ap.vehicle.up_m == pytest.approx(15, abs=0.6)


def test_new_mission_while_flying_auto_restarts_it() -> None:
    ap = flying_a_square()
    fly(ap, 20)
    upload(ap, square_mission(2, side_m=30))
    assert ap.current_seq == 1 and ap.mode.name == "AUTO"
    out = fly(ap, 200)
    assert [m.seq for m in of_type(out, "MISSION_ITEM_REACHED")] == [1, 2, 3, 4]
    assert not ap.armed


def test_ardupilot_refuses_to_clear_the_mission_it_flies() -> None:
    ap = flying_a_square()
    fly(ap, 20)
    out = ap.handle(M.MAVLink_mission_clear_all_message(1, 1, 0), GCS, 0.0)
    assert of_type(out, "MISSION_ACK")[0].type == M.MAV_MISSION_ERROR  # AP_Mission::clear while running
    assert ap.mode.name == "AUTO" and len(ap.mission_items()) == 7


def test_clearing_the_mission_in_auto_holds_position() -> None:
    ap = autopilot("px4")
    started(ap, square_mission(4, side_m=80, home_item=False))
    fly(ap, 20)
    ap.handle(M.MAVLink_mission_clear_all_message(1, 1, 0), GCS, 0.0)
    assert ap.mode.name == "AUTO.LOITER"
    where = (ap.vehicle.north_m, ap.vehicle.east_m)
    fly(ap, 20)
    assert math.hypot(ap.vehicle.north_m - where[0], ap.vehicle.east_m - where[1]) < 20
    assert ap.armed and ap.flying


def test_track_is_recorded_while_armed() -> None:
    ap, _ = _flight("px4")
    times = [p.time_s for p in ap.track]
    assert times == sorted(times) and len(times) > 20
    assert ap.track[0].alt_m == 0.0 and max(p.alt_m for p in ap.track) > 15


def test_mission_start_while_the_mission_runs_does_not_restart_it() -> None:
    # ArduPilot's MAV_CMD_MISSION_START starts or resumes a mission that is not
    # running; a second one (a ground station retrying, or switching mode and
    # then starting) must not send the vehicle back to the first waypoint.
    ap = flying_a_square()
    fly(ap, 60.0)
    seq = ap.current_seq
    assert seq > 2
    result, _ = command(ap, M.MAV_CMD_MISSION_START, confirmation=0, now=5.0)
    assert result == M.MAV_RESULT_ACCEPTED
    assert ap.current_seq == seq
