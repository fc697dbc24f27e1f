"""PX4 (v1.15-era) as the simulator imitates it.

Sources: PEERS.md (PX4 SITL with the SIH quadcopter, observed with bcaca-mav), the
mavlink.io mission and command pages (which PX4 follows closely), and PX4's
mavlink_mission.cpp (atomic uploads: items go to a second storage slot that
becomes current on the final ACK). What PX4 does not pack, it keeps: items come
back as sent.

Parameters: names, types and defaults from PX4's parameter metadata (the
PARAM_DEFINE_* of src/modules/*/..._params.c, as the parameter reference at
docs.px4.io lists them); the protocol from src/modules/mavlink/mavlink_parameters.cpp
(PX4 main): integers travel byte-wise in the float field, an unknown name gets
PARAM_ERROR DOES_NOT_EXIST, a PARAM_SET whose type is not the parameter's is
ignored, every reply carries the parameter's own index, and PARAM_REQUEST_LIST
starts with _HASH_CHECK. AUTOPILOT_VERSION capabilities per mavlink_main.cpp
send_autopilot_capabilities (PARAM_FLOAT and PARAM_ENCODE_BYTEWISE both set).
"""

from __future__ import annotations

from collections.abc import Mapping

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from ..items import Firmware, MissionType, VehicleType
from ..vehicle import VehicleLimits
from . import (
    Behaviour,
    FirmwareProfile,
    FlightMode,
    ParamPolicy,
    ParamSpec,
    PlanPolicy,
    Readiness,
    Reporting,
    StreamPolicy,
    TransferPolicy,
    limits_from,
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


# ---------------------------------------------------------------------- parameters

REAL32, INT32 = M.MAV_PARAM_TYPE_REAL32, M.MAV_PARAM_TYPE_INT32
_MD = "[PX4] metadata default, @min/@max"
# the default read in PX4's metadata; its range not (a range the simulator flies)
_SIM = "[PX4] metadata default; range: what the simulator flies"


def _p(name: str, mav_type: int, default: float, unit: str, valid: tuple[float, float], source: str = _MD) -> ParamSpec:
    return ParamSpec(name, mav_type, float(default), unit, valid, source)


# PX4 builds every module into its SITL, so one table serves both airframes.
PARAMS: tuple[ParamSpec, ...] = (
    _p("MAV_SYS_ID", INT32, 1, "", (1, 250), _SIM),
    # multicopter position control (mc_pos_control)
    _p("MPC_XY_CRUISE", REAL32, 5, "m/s", (3, 20), _SIM),
    _p("MPC_XY_VEL_MAX", REAL32, 12, "m/s", (0, 20), _SIM),
    _p("MPC_ACC_HOR", REAL32, 3, "m/s/s", (2, 15), _SIM),
    _p("MPC_Z_VEL_MAX_UP", REAL32, 3, "m/s", (0.5, 8), _SIM),
    _p("MPC_Z_VEL_MAX_DN", REAL32, 1.5, "m/s", (0.5, 4)),
    _p("MPC_LAND_SPEED", REAL32, 0.7, "m/s", (0.6, 4), _SIM),
    # navigator
    _p("NAV_ACC_RAD", REAL32, 10, "m", (0.05, 200)),
    _p("NAV_LOITER_RAD", REAL32, 80, "m", (25, 1000)),
    _p("NAV_FW_ALT_RAD", REAL32, 10, "m", (0.05, 200)),
    _p("MIS_TAKEOFF_ALT", REAL32, 2.5, "m", (0, 80), _SIM),
    _p("RTL_RETURN_ALT", REAL32, 60, "m", (0, 150), _SIM),
    _p("NAV_DLL_ACT", INT32, 0, "", (0, 6), _SIM),  # data link loss: 0 disabled
    _p("GF_ACTION", INT32, 2, "", (0, 5)),  # geofence breach: 2 hold
    # fixed-wing TECS and path control
    _p("FW_AIRSPD_TRIM", REAL32, 15, "m/s", (0.5, 40), _SIM),
    _p("FW_AIRSPD_MIN", REAL32, 10, "m/s", (0.5, 40), _SIM),
    _p("FW_AIRSPD_MAX", REAL32, 20, "m/s", (0.5, 40), _SIM),
    _p("FW_R_LIM", REAL32, 50, "deg", (35, 65)),
    _p("FW_T_CLMB_MAX", REAL32, 5, "m/s", (1, 15), _SIM),
    _p("FW_T_SINK_MAX", REAL32, 5, "m/s", (2, 15), _SIM),
)

PARAM_POLICY = ParamPolicy(
    bytewise=True,
    capabilities=M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE,
    case_insensitive=False,  # param_find_no_notification compares exactly
    by_name_if_negative=True,  # "when no index is given" (param_index < 0)
    echo_request_index=False,  # send_param: param_get_used_index
    echo_to_all=False,  # answered on the link the request came in on
    set_type_must_match=True,  # "param types mismatch": no reply
    unknown_param_error=True,
    hash_check=True,
)

COPTER_LIMITS = {
    "cruise_speed_m_s": "MPC_XY_CRUISE",
    "max_speed_m_s": "MPC_XY_VEL_MAX",
    "accel_m_s2": "MPC_ACC_HOR",
    "climb_rate_m_s": "MPC_Z_VEL_MAX_UP",
    "sink_rate_m_s": "MPC_Z_VEL_MAX_DN",
    "land_speed_m_s": "MPC_LAND_SPEED",
    "acceptance_radius_m": "NAV_ACC_RAD",
    "rtl_alt_m": "RTL_RETURN_ALT",
    "takeoff_alt_m": "MIS_TAKEOFF_ALT",
}
PLANE_LIMITS = {
    "cruise_speed_m_s": "FW_AIRSPD_TRIM",
    "min_speed_m_s": "FW_AIRSPD_MIN",
    "max_speed_m_s": "FW_AIRSPD_MAX",
    "bank_limit_deg": "FW_R_LIM",
    "acceptance_radius_m": "NAV_ACC_RAD",
    "loiter_radius_m": "NAV_LOITER_RAD",
    "rtl_alt_m": "RTL_RETURN_ALT",
    "climb_rate_m_s": "FW_T_CLMB_MAX",
    "sink_rate_m_s": "FW_T_SINK_MAX",
}


def _copter_limits(params: Mapping[str, float]) -> VehicleLimits:
    return limits_from(VehicleLimits.copter(), COPTER_LIMITS, PARAMS, params)


def _plane_limits(params: Mapping[str, float]) -> VehicleLimits:
    return limits_from(VehicleLimits.plane(), PLANE_LIMITS, PARAMS, params)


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
        params=PARAMS,
        param_policy=PARAM_POLICY,
        sysid_param="MAV_SYS_ID",
        limits_from_params=_plane_limits if vehicle_type is VehicleType.PLANE else _copter_limits,
    )
