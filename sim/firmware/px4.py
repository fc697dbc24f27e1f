"""PX4 (v1.15-era) as the simulator imitates it.

Sources: PEERS.md (PX4 SITL with the SIH quadcopter, observed with bcaca-mav), the
mavlink.io mission and command pages (which PX4 follows closely), and PX4's
mavlink_mission.cpp (atomic uploads: items go to a second storage slot that
becomes current on the final ACK). What PX4 does not pack, it keeps: items come
back as sent.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from ..items import Firmware, MissionType, VehicleType
from . import (
    Behaviour,
    FirmwareProfile,
    FlightMode,
    PlanPolicy,
    Readiness,
    Reporting,
    StreamPolicy,
    TransferPolicy,
)

M = mavlink
_B = Behaviour


def _px4(main: int, sub: int = 0) -> int:
    """PX4's custom_mode: main mode in bits 16-23, sub mode in bits 24-31."""
    return (main << 16) | (sub << 24)


MODES = tuple(
    FlightMode(*m)
    for m in (
        ("MANUAL", _px4(1), _B.MANUAL),
        ("ALTCTL", _px4(2), _B.MANUAL),
        ("POSCTL", _px4(3), _B.MANUAL),
        ("AUTO.TAKEOFF", _px4(4, 2), _B.TAKEOFF),
        ("AUTO.LOITER", _px4(4, 3), _B.LOITER),
        ("AUTO.MISSION", _px4(4, 4), _B.AUTO),
        ("AUTO.RTL", _px4(4, 5), _B.RTL),
        ("AUTO.LAND", _px4(4, 6), _B.LAND),
        ("OFFBOARD", _px4(6), _B.GUIDED),
        ("STABILIZED", _px4(7), _B.MANUAL),
    )
)
AUTO_WITHOUT_SUBMODE = _px4(4)  # "AUTO" alone: PX4 loiters

# Storage None: items are checked by the mission page's rules (sim/missions.py check_item)
# and kept exactly as sent; uploads are atomic (mavlink_mission.cpp's dataman double buffer).
PLANS = {t: PlanPolicy(None, 650, False) for t in MissionType}  # type: ignore[arg-type]

TRANSFER = TransferPolicy()  # mavlink.io timeouts: 1500 ms first item, 250 ms then, 5 retries

# Default streams of PX4's "normal" MAVLink mode, simulated seconds.
STREAMS = StreamPolicy(
    defaults_s={
        M.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
        M.MAVLINK_MSG_ID_GPS_RAW_INT: 0.5,
        M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 0.25,
        M.MAVLINK_MSG_ID_ATTITUDE: 0.25,
        M.MAVLINK_MSG_ID_VFR_HUD: 0.5,
        M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
    },
    data_streams=None,  # PX4 does not implement REQUEST_DATA_STREAM
    interval_reply=True,
    unknown_interval_result=M.MAV_RESULT_UNSUPPORTED,
    unknown_interval_text=None,
    unknown_request_result=M.MAV_RESULT_UNSUPPORTED,
    mission_current_always=True,
)

READINESS = Readiness(
    stages=((1.0, "Preflight Fail: No valid global position"),),
    refused_result=M.MAV_RESULT_DENIED,
    refused_severity=M.MAV_SEVERITY_CRITICAL,
)

_ALL_AUTO = M.MAV_MODE_FLAG_AUTO_ENABLED | M.MAV_MODE_FLAG_GUIDED_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
BASE_MODE = {
    _B.MANUAL: M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED,
    _B.AUTO: _ALL_AUTO,
    _B.GUIDED: M.MAV_MODE_FLAG_GUIDED_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED,
    _B.LOITER: M.MAV_MODE_FLAG_GUIDED_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED,
    _B.RTL: _ALL_AUTO,
    _B.LAND: _ALL_AUTO,
    _B.TAKEOFF: _ALL_AUTO,
}

REPORTING = Reporting(
    arm_text=None,
    disarm_text=None,
    landed_text="Landed: disarmed",
    item_start_text=False,
    reached_text=False,
    coalesce_reached=False,
    active_when_airborne=False,
    base_mode=BASE_MODE,
    empty_total_zero=False,
    restart_after_landing=False,
    unarmable={_B.RTL: "Arm: Mode {mode} not armable", _B.LAND: "Arm: Mode {mode} not armable"},
)


def profile(vehicle_type: VehicleType) -> FirmwareProfile:
    return FirmwareProfile(
        firmware=Firmware.PX4,
        vehicle_type=vehicle_type,
        autopilot=M.MAV_AUTOPILOT_PX4,
        sw_version=(1, 15, 0),
        modes=MODES,
        initial_mode="POSCTL",
        mode_for={
            _B.AUTO: "AUTO.MISSION",
            _B.GUIDED: "OFFBOARD",
            _B.LOITER: "AUTO.LOITER",
            _B.RTL: "AUTO.RTL",
            _B.LAND: "AUTO.LAND",
            _B.TAKEOFF: "AUTO.TAKEOFF",
        },
        plans=PLANS,
        transfer=TRANSFER,
        streams=STREAMS,
        readiness=READINESS,
        reporting=REPORTING,
        px4_mode_params=True,
        takeoff_alt_amsl=True,  # PX4 takes NAV_TAKEOFF's param7 above sea level
        long_position_amsl=True,
        mode_aliases={AUTO_WITHOUT_SUBMODE: "AUTO.LOITER"},
        first_seq=0,
    )
