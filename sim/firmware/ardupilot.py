"""ArduPilot (ArduCopter / ArduPlane 4.x) as the simulator imitates it.

Sources, cited per row:
  [AP_Mission]   libraries/AP_Mission/AP_Mission.cpp: mavlink_int_to_mission_cmd (what is
                 checked and kept), mission_cmd_to_mavlink_int (what comes back),
                 sanity_check_params (NaN/inf), stored_in_location.
  [MIP]          libraries/GCS_MAVLink/MissionItemProtocol.cpp (+ _Waypoints, _Rally, _Fence):
                 the upload state machine, truncate at MISSION_COUNT, replace/append per item.
  [SITL]         ArduCopter SITL 4.8.0-dev (../shared/ardupilot), observed on the wire with
                 raw pymavlink: the item sent with params (3.5, 30.25, 7.75, 45.5), x/y a
                 position, z 12.3456, frame 6, and what a download gave back. Parameters:
                 PARAM_REQUEST_LIST of ArduCopter (1363 parameters, copter.parm applied) and
                 ArduPlane (1413, plane.parm applied) as start.sh boots them.
  [GCS_Param]    libraries/GCS_MAVLink/GCS_Param.cpp: handle_param_request_read/_set,
                 param_io_timer; libraries/AP_Param/AP_Param.cpp: set_float, save_sync.
  [Arming]       ArduPlane/AP_Arming_Plane.cpp mission_checks; AC_Fence::pre_arm_check.
  [docs]         ardupilot.org parameter lists (ranges; 4.8 renamed WPNAV_SPEED (cm/s) to
                 WP_SPD (m/s) and the like: the ranges are the old ones in the new units).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from ..items import Firmware, MissionItem, MissionType, VehicleType
from ..vehicle import VehicleLimits
from . import (
    DROP,
    F32,
    Behaviour,
    FirmwareProfile,
    FlightMode,
    MissionArmCheck,
    ParamPolicy,
    ParamSpec,
    PlanPolicy,
    Readiness,
    Reporting,
    Storage,
    StorageRule,
    StreamPolicy,
    TransferPolicy,
    limits_from,
)

M = mavlink
_B = Behaviour
U16, U8, I8, I16 = "u16", "u8", "i8", "i16"


def _r(
    *params: object,
    location: bool = False,
    xyz: tuple = (DROP, DROP, DROP),
    nan_ok: tuple[int, ...] = (),
    source: str = "[AP_Mission] [SITL]",
) -> StorageRule:
    padded = tuple(params) + (DROP,) * (4 - len(params))
    return StorageRule(padded, location, xyz, frozenset(nan_ok), source)  # type: ignore[arg-type]


_LOC = {"location": True}

# command -> how it is stored. [SITL] rows: observed values in the comment (sent 3.5, 30.25, 7.75, 45.5).
MISSION_RULES: dict[int, StorageRule] = {
    M.MAV_CMD_NAV_WAYPOINT: _r(U16, **_LOC, nan_ok=(4,)),  # copter: hold time only -> [3, 0, 0, 0]
    M.MAV_CMD_NAV_LOITER_UNLIM: _r(DROP, DROP, "radius16", **_LOC),  # [0, 0, 7, 0]
    M.MAV_CMD_NAV_LOITER_TURNS: _r(U8, DROP, "radius8", "flag", **_LOC),  # [3, 0, 7, 1]
    M.MAV_CMD_NAV_LOITER_TIME: _r(U16, DROP, "dir", "flag", **_LOC),  # [3, 0, 1, 1]
    M.MAV_CMD_NAV_RETURN_TO_LAUNCH: _r(),  # frame 0, x/y/z 0
    M.MAV_CMD_NAV_LAND: _r(U16, DROP, DROP, "dir", **_LOC, nan_ok=(4,)),  # [3, 0, 0, 1]; sent p4 0 -> 1
    M.MAV_CMD_NAV_TAKEOFF: _r(U16, **_LOC, nan_ok=(4,)),  # [3, 0, 0, 0]
    M.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT: _r(U16, **_LOC),  # [3, 0, 0, 0]
    M.MAV_CMD_NAV_LOITER_TO_ALT: _r(DROP, "radius16", DROP, "flag", **_LOC),  # [0, 30, 0, 1]
    M.MAV_CMD_NAV_SPLINE_WAYPOINT: _r(U16, **_LOC),  # [3, 0, 0, 0]
    M.MAV_CMD_NAV_ALTITUDE_WAIT: _r(F32, F32, U8),  # [3.5, 30.25, 7, 0], frame 0
    M.MAV_CMD_NAV_VTOL_TAKEOFF: _r(**_LOC, nan_ok=(4,)),  # [0, 0, 0, 0]
    M.MAV_CMD_NAV_VTOL_LAND: _r(U16, **_LOC, nan_ok=(3, 4)),  # [3, 0, 0, 0] (4.8 keeps the options)
    M.MAV_CMD_NAV_GUIDED_ENABLE: _r(U16, **_LOC),  # [3, 0, 0, 0]
    M.MAV_CMD_NAV_DELAY: _r(F32, I8, I8, I8),  # [3.5, 30, 7, 45]
    M.MAV_CMD_NAV_PAYLOAD_PLACE: _r("cm16", **_LOC),  # [3.5, 0, 0, 0] (kept in cm)
    M.MAV_CMD_CONDITION_DELAY: _r(F32),  # [3.5, 0, 0, 0]
    M.MAV_CMD_CONDITION_DISTANCE: _r(F32),  # [3.5, 0, 0, 0]
    M.MAV_CMD_CONDITION_YAW: _r(F32, F32, I8, U8),  # [3.5, 30.25, 7, 45]
    M.MAV_CMD_DO_JUMP: _r(U16, I16),  # target must be an item of the mission (MissionItemProtocol_Waypoints)
    M.MAV_CMD_DO_CHANGE_SPEED: _r(U8, F32, F32),  # [3, 30.25, 7.75, 0], frame 0 (sent 2)
    M.MAV_CMD_DO_SET_HOME: _r(U16, **_LOC),  # [3, 0, 0, 0]
    M.MAV_CMD_DO_SET_RELAY: _r(U8, I8),  # [3, 30, 0, 0]
    M.MAV_CMD_DO_REPEAT_RELAY: _r(U8, I16, F32),  # [3, 30, 7.75, 0]
    M.MAV_CMD_DO_SET_SERVO: _r(U8, U16),  # [3, 30, 0, 0]
    M.MAV_CMD_DO_REPEAT_SERVO: _r(U8, U16, U16, F32),  # [3, 30, 7, 45.5]
    M.MAV_CMD_DO_RETURN_PATH_START: _r(**_LOC, source="[SITL]"),  # [0, 0, 0, 0]
    M.MAV_CMD_DO_LAND_START: _r(**_LOC),  # [0, 0, 0, 0]
    M.MAV_CMD_DO_GO_AROUND: _r(**_LOC),  # [0, 0, 0, 0]
    M.MAV_CMD_DO_PAUSE_CONTINUE: _r(U16, source="[SITL]"),  # [3, 0, 0, 0]
    M.MAV_CMD_DO_SET_REVERSE: _r(U16),  # [3, 0, 0, 0]
    M.MAV_CMD_DO_SET_ROI_LOCATION: _r(U16, **_LOC, source="[SITL]"),  # [3, 0, 0, 0]
    M.MAV_CMD_DO_SET_ROI_NONE: _r(U16, source="[SITL]"),  # [3, 0, 0, 0]
    M.MAV_CMD_DO_SET_ROI: _r(U16, **_LOC),  # [3, 0, 0, 0]
    # x/y carry settings, not a position: low bytes of what was sent (158, 204 for our x/y)
    M.MAV_CMD_DO_DIGICAM_CONFIGURE: _r(U8, U16, U8, U16, xyz=(U8, U8, F32)),  # [3, 30, 7, 45]
    M.MAV_CMD_DO_DIGICAM_CONTROL: _r(U8, I8, I8, U8, xyz=(U8, U8, DROP)),  # [3, 30, 7, 45]
    M.MAV_CMD_DO_MOUNT_CONTROL: _r(F32, F32, F32, xyz=(DROP, DROP, 2.0)),  # [3.5, 30.25, 7.75, 0], z 2
    M.MAV_CMD_DO_SET_CAM_TRIGG_DIST: _r(F32, DROP, U8),  # [3.5, 0, 7, 0]
    M.MAV_CMD_DO_FENCE_ENABLE: _r(U16),  # [3, 0, 0, 0]
    M.MAV_CMD_DO_PARACHUTE: _r(U16),  # [3, 0, 0, 0]
    M.MAV_CMD_DO_INVERTED_FLIGHT: _r(U16),  # [3, 0, 0, 0]
    M.MAV_CMD_DO_GRIPPER: _r(U8, U8),  # [3, 30, 0, 0]
    M.MAV_CMD_DO_AUTOTUNE_ENABLE: _r(U16),  # [3, 0, 0, 0]
    M.MAV_CMD_NAV_SET_YAW_SPEED: _r(F32, F32, U8),  # [3.5, 30.25, 7, 0]
    M.MAV_CMD_DO_SET_RESUME_REPEAT_DIST: _r(U16),  # [3, 0, 0, 0]
    M.MAV_CMD_DO_SPRAYER: _r(U16, source="[SITL]"),  # [3, 0, 0, 0]
    M.MAV_CMD_DO_SEND_SCRIPT_MESSAGE: _r(U16, F32, F32, F32, source="[SITL]"),  # [3, 30.25, 7.75, 45.5]
    M.MAV_CMD_DO_AUX_FUNCTION: _r(U16, U8, source="[SITL]"),  # [3, 30, 0, 0]
    M.MAV_CMD_DO_GUIDED_LIMITS: _r(U16, F32, F32, F32),  # [3, 30.25, 7.75, 45.5]
    M.MAV_CMD_DO_ENGINE_CONTROL: _r("flag", "flag", "cm16", "flag"),  # [1, 1, 7.75, 1]
    M.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW: _r(I16, I16, I16, I16, xyz=(U8, DROP, I16), source="[SITL]"),  # x 158, z 12
    M.MAV_CMD_IMAGE_START_CAPTURE: _r(U8, F32, U16, U16, source="[SITL]"),  # [3, 30.25, 7, 45]
    M.MAV_CMD_IMAGE_STOP_CAPTURE: _r(U8, source="[SITL]"),  # [3, 0, 0, 0]
    M.MAV_CMD_VIDEO_START_CAPTURE: _r(U8, source="[SITL]"),  # [3, 0, 0, 0]
    M.MAV_CMD_VIDEO_STOP_CAPTURE: _r(U8, source="[SITL]"),  # [3, 0, 0, 0]
    M.MAV_CMD_DO_VTOL_TRANSITION: _r(U8),  # [3, 0, 0, 0]
    M.MAV_CMD_JUMP_TAG: _r(U16, source="[SITL]"),  # [3, 0, 0, 0]
    M.MAV_CMD_DO_WINCH: _r(U8, U8, F32, F32),  # [3, 30, 7.75, 45.5]
}
# [SITL] refused with UNSUPPORTED, so not in the table: CONDITION_CHANGE_ALT (113), DO_SET_MODE (176),
# NAV_LAST (95), DO_SET_CAM_TRIGG_INTERVAL (214), DO_FOLLOW (32), fence and rally commands.

# ArduPlane keeps the acceptance radius and pass-by distance of a waypoint, not the hold time
# ([AP_Mission] APM_BUILD_ArduPlane; PEERS.md: [3, 30, 0, 45] -> [0, 30, 0, 0]).
PLANE_RULES = {M.MAV_CMD_NAV_WAYPOINT: _r(DROP, "u8sat", "u8sat", **_LOC, nan_ok=(4,))}

# [AP_Mission] location frames: MISSION/GLOBAL(_INT) -> GLOBAL (relative_alt 0), RELATIVE_ALT(_INT)
# -> RELATIVE_ALT, TERRAIN_ALT(_INT) -> TERRAIN_ALT; [SITL] 6 -> 3, 5 -> 0.
LOCATION_FRAMES = {
    M.MAV_FRAME_MISSION: M.MAV_FRAME_GLOBAL,
    M.MAV_FRAME_GLOBAL: M.MAV_FRAME_GLOBAL,
    M.MAV_FRAME_GLOBAL_INT: M.MAV_FRAME_GLOBAL,
    M.MAV_FRAME_GLOBAL_RELATIVE_ALT: M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    M.MAV_FRAME_GLOBAL_TERRAIN_ALT: M.MAV_FRAME_GLOBAL_TERRAIN_ALT,
    M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: M.MAV_FRAME_GLOBAL_TERRAIN_ALT,
}
_GLOBAL_FRAMES = {f: M.MAV_FRAME_GLOBAL for f in LOCATION_FRAMES if f != M.MAV_FRAME_MISSION}

# [MissionItemProtocol_Fence] convert_MISSION_ITEM_INT_to_AC_PolyFenceItem: global frames only,
# param1 the vertex count (uint8) or the radius (float); [SITL] every item comes back with frame 0,
# params 2-4 and z dropped; the return point's param1 dropped.
FENCE_RULES: dict[int, StorageRule] = {
    M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION: _r(U8, location=True, source="[MIP] [SITL]"),
    M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION: _r(U8, location=True, source="[MIP] [SITL]"),
    M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION: _r(F32, location=True, source="[MIP] [SITL]"),
    M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION: _r(F32, location=True, source="[MIP] [SITL]"),
    M.MAV_CMD_NAV_FENCE_RETURN_POINT: _r(location=True, source="[MIP] [SITL]"),
}

# [MissionItemProtocol_Rally]: NAV_RALLY_POINT only, altitude an int16 of metres;
# [SITL] 4.8 keeps the frame (0 stays 0, 3 stays 3), 12.3456 -> 12, -5.7 -> -5.
RALLY_RULES = {M.MAV_CMD_NAV_RALLY_POINT: _r(location=True, source="[MIP] [SITL]")}
_RALLY_FRAMES = {f: plain for f, plain in LOCATION_FRAMES.items() if f != M.MAV_FRAME_MISSION}


def _plans(vehicle_type: VehicleType) -> dict[MissionType, PlanPolicy]:
    rules = dict(MISSION_RULES)
    if vehicle_type is VehicleType.PLANE:
        rules.update(PLANE_RULES)
    return {
        # [SITL] "Only 650 items are supported"; [MIP] write-through; [SITL] "Flight plan received",
        # "Mission upload timeout"
        MissionType.MISSION: PlanPolicy(
            Storage(rules, LOCATION_FRAMES), 650, True, "Flight plan received", "Mission upload timeout"
        ),
        # [SITL] "Only 70 items"; [MIP] _Fence keeps the new items apart until complete(): atomic;
        # out-of-range positions are refused there with ERROR, not per item
        MissionType.FENCE: PlanPolicy(
            # [SITL] fence and rally items come back with autocontinue 0
            Storage(FENCE_RULES, _GLOBAL_FRAMES, alt=0.0, check_nan_params=False, check_position=False, autocontinue=0),
            70,
            False,
            None,
            "Fence upload timeout",
        ),
        # [SITL] "Only 46 items"; [MIP] _Rally truncates and replaces as items arrive
        MissionType.RALLY: PlanPolicy(
            Storage(RALLY_RULES, _RALLY_FRAMES, max_abs_alt_m=32768.0, alt="m16", check_nan_params=False, autocontinue=0),
            46,
            True,
            None,
            "Rally upload timeout",
        ),
    }


TRANSFER = TransferPolicy(
    request_msg="MISSION_REQUEST",  # [MIP] queued_request_send: mavlink_msg_mission_request_send
    first_item_s=1.0,  # [MIP] update(): wp_recv_timeout_ms = 1000 (+ stream slowdown)
    item_s=1.0,  # [SITL] requests repeated every ~1 s of vehicle time
    retries=None,
    cancel_after_s=8.0,  # [MIP] upload_timeout_ms; [SITL] OPERATION_CANCELLED 8 s after the last item
    home_at_seq0=True,
    gcs_ack_cancels=False,  # [SITL] an OPERATION_CANCELLED ACK from the uploader changes nothing
    nack_wrong_seq=True,  # [MIP] handle_mission_item: INVALID_SEQUENCE, the upload goes on
    nack_stray_item=True,  # [SITL] an item outside an upload gets MISSION_ACK ERROR
    download_during_upload=False,  # [MIP] handle_mission_request_list/_int: DENIED while receiving
    clear_all_types=False,  # [SITL] MISSION_CLEAR_ALL with mission_type ALL: UNSUPPORTED
    legacy_download_items=True,  # [MIP] handle_mission_request answers with MISSION_ITEM
    # [AP_Mission] convert_MISSION_ITEM_to_MISSION_ITEM_INT: x/y of the DIGICAM commands pass through
    unscaled_legacy_commands=frozenset({M.MAV_CMD_DO_DIGICAM_CONTROL, M.MAV_CMD_DO_DIGICAM_CONFIGURE}),
    past_end_count=True,  # [MIP] _Waypoints::get_item "educates" the GCS with MISSION_COUNT
    past_end_result=M.MAV_MISSION_INVALID_SEQUENCE,  # [SITL] 4.8 (older sources: ERROR)
    boot_no_space_s=2.0,  # [SITL] "Only 0 items are supported" for the first ~2 s
)

_EXTENDED_STATUS = (M.MAVLINK_MSG_ID_SYS_STATUS, M.MAVLINK_MSG_ID_GPS_RAW_INT, M.MAVLINK_MSG_ID_MISSION_CURRENT)
# [SITL] REQUEST_DATA_STREAM: which of the messages the simulator builds each stream id carries
# (found by starting and stopping each id; ArduCopter's GCS_Mavlink.cpp STREAM_* tables).
# EXTENDED_SYS_STATE belongs to none: only SET_MESSAGE_INTERVAL starts it.
DATA_STREAMS = {
    M.MAV_DATA_STREAM_RAW_SENSORS: (),
    M.MAV_DATA_STREAM_EXTENDED_STATUS: _EXTENDED_STATUS,
    M.MAV_DATA_STREAM_RC_CHANNELS: (),
    M.MAV_DATA_STREAM_POSITION: (M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,),
    M.MAV_DATA_STREAM_EXTRA1: (M.MAVLINK_MSG_ID_ATTITUDE,),
    M.MAV_DATA_STREAM_EXTRA2: (M.MAVLINK_MSG_ID_VFR_HUD,),
    M.MAV_DATA_STREAM_EXTRA3: (),
}

STREAMS = StreamPolicy(
    defaults_s={},  # [SITL] a fresh link gets HEARTBEAT (and TIMESYNC) only
    data_streams=DATA_STREAMS,
    interval_reply=False,  # [SITL] SET_MESSAGE_INTERVAL: COMMAND_ACK only
    unknown_interval_result=M.MAV_RESULT_DENIED,  # [SITL] id 9999, or an interval of -5
    unknown_interval_text="No ap_message for mavlink id ({mid})",  # [SITL] for id 9999
    unknown_request_result=M.MAV_RESULT_FAILED,  # [SITL] REQUEST_MESSAGE 9999
    mission_current_always=False,
    slowdown_receiving=4,  # GCS_MAVLINK::get_reschedule_interval_ms while receiving plan items
)

# [SITL] SPEEDUP=1, arming tried every 2 s from boot: COMMAND_ACK FAILED with STATUSTEXT
# CRITICAL "Arm: System not initialised" (first 2 s), "Arm: AHRS: EKF3 still initialising",
# then sensor checks until the EKF origin is set (~19 s); the first accepted arm at 22.4 s.
READINESS = Readiness(
    stages=((0.4, "Arm: AHRS: EKF3 still initialising"), (1.0, "Arm: Need Position Estimate")),
    refused_result=M.MAV_RESULT_FAILED,
    refused_severity=M.MAV_SEVERITY_CRITICAL,
    init_s=2.0,
    init_text="Arm: System not initialised",
    boot_s=2.4,  # [SITL] HEARTBEAT system_status BOOT, then STANDBY at 2.4 s
)

_COPTER_MODES = tuple(
    FlightMode(*m)
    for m in (
        ("STABILIZE", 0, _B.MANUAL),
        ("ACRO", 1, _B.MANUAL),
        ("ALT_HOLD", 2, _B.MANUAL),
        ("AUTO", 3, _B.AUTO),
        ("GUIDED", 4, _B.GUIDED),
        ("LOITER", 5, _B.LOITER),
        ("RTL", 6, _B.RTL),
        ("CIRCLE", 7, _B.LOITER),
        ("LAND", 9, _B.LAND),
        ("POSHOLD", 16, _B.LOITER),
        ("BRAKE", 17, _B.LOITER),
        ("SMART_RTL", 21, _B.RTL),
    )
)
_PLANE_MODES = tuple(
    FlightMode(*m)
    for m in (
        ("MANUAL", 0, _B.MANUAL),
        ("CIRCLE", 1, _B.LOITER),
        ("STABILIZE", 2, _B.MANUAL),
        ("FBWA", 5, _B.MANUAL),
        ("FBWB", 6, _B.MANUAL),
        ("CRUISE", 7, _B.MANUAL),
        ("AUTO", 10, _B.AUTO),
        ("RTL", 11, _B.RTL),
        ("LOITER", 12, _B.LOITER),
        ("TAKEOFF", 13, _B.TAKEOFF),
        ("GUIDED", 15, _B.GUIDED),
        ("AUTOLAND", 26, _B.LAND),
    )
)

# [SITL] copter HEARTBEAT base_mode: 81 (CUSTOM | STABILIZE | MANUAL_INPUT) in STABILIZE,
# 89 (+ GUIDED) in AUTO; SAFETY_ARMED added when armed. Never AUTO_ENABLED.
_MANUAL_FLAGS = M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
_AUTOPILOT_FLAGS = _MANUAL_FLAGS | M.MAV_MODE_FLAG_GUIDED_ENABLED
BASE_MODE = {
    _B.MANUAL: _MANUAL_FLAGS,
    _B.LOITER: _MANUAL_FLAGS,
    _B.AUTO: _AUTOPILOT_FLAGS,
    _B.GUIDED: _AUTOPILOT_FLAGS,
    _B.RTL: _AUTOPILOT_FLAGS,
    _B.LAND: _AUTOPILOT_FLAGS,
    _B.TAKEOFF: _AUTOPILOT_FLAGS,
}

# [AP_Mission] Mission_Command::type(): the names in "Mission: 3 WP"; others are "?"
ITEM_NAMES = {
    M.MAV_CMD_NAV_WAYPOINT: "WP",
    M.MAV_CMD_NAV_SPLINE_WAYPOINT: "SplineWP",
    M.MAV_CMD_NAV_RETURN_TO_LAUNCH: "RTL",
    M.MAV_CMD_NAV_LOITER_UNLIM: "LoitUnlim",
    M.MAV_CMD_NAV_LOITER_TIME: "LoitTime",
    M.MAV_CMD_NAV_GUIDED_ENABLE: "GuidedEnable",
    M.MAV_CMD_NAV_LOITER_TURNS: "LoitTurns",
    M.MAV_CMD_NAV_LOITER_TO_ALT: "LoitAltitude",
    M.MAV_CMD_NAV_SET_YAW_SPEED: "SetYawSpd",
    M.MAV_CMD_CONDITION_DELAY: "CondDelay",
    M.MAV_CMD_CONDITION_DISTANCE: "CondDist",
    M.MAV_CMD_DO_CHANGE_SPEED: "ChangeSpeed",
    M.MAV_CMD_DO_SET_HOME: "SetHome",
    M.MAV_CMD_DO_SET_SERVO: "SetServo",
    M.MAV_CMD_DO_SET_RELAY: "SetRelay",
    M.MAV_CMD_DO_REPEAT_SERVO: "RepeatServo",
    M.MAV_CMD_DO_REPEAT_RELAY: "RepeatRelay",
    M.MAV_CMD_DO_DIGICAM_CONFIGURE: "DigiCamCfg",
    M.MAV_CMD_DO_DIGICAM_CONTROL: "DigiCamCtrl",
    M.MAV_CMD_DO_SET_CAM_TRIGG_DIST: "SetCamTrigDst",
    M.MAV_CMD_DO_SET_ROI: "SetROI",
    M.MAV_CMD_DO_SET_REVERSE: "SetReverse",
    M.MAV_CMD_DO_SET_RESUME_REPEAT_DIST: "SetRepeatDist",
    M.MAV_CMD_DO_GUIDED_LIMITS: "GuidedLimits",
    M.MAV_CMD_NAV_TAKEOFF: "Takeoff",
    M.MAV_CMD_NAV_LAND: "Land",
}

REPORTING = Reporting(
    arm_text="Arming motors",  # [SITL]
    disarm_text="Disarming motors",  # [SITL], also after the landing detector disarms
    landed_text=None,  # [SITL] nothing but "Disarming motors"
    item_names=ITEM_NAMES,
    item_start_text=True,  # [AP_Mission] start_command: "Mission: %u %s"; [SITL] "Mission: 3 WP"
    reached_text=True,  # [SITL] "Reached command #3" (ArduCopter verify_nav_wp)
    coalesce_reached=True,  # [SITL] takeoff then DO_CHANGE_SPEED in one cycle: MISSION_ITEM_REACHED 2 only
    active_when_airborne=True,  # [SITL] STANDBY when armed on the ground, ACTIVE once in the air
    base_mode=BASE_MODE,
    empty_total_zero=True,  # [SITL] MISSION_CURRENT seq 0, total 0, NO_MISSION after a clear
    restart_after_landing=True,  # [SITL] after "Disarming motors" in AUTO: "Mission: 1 Takeoff", ACTIVE
    unarmable={
        _B.AUTO: "Arm: Auto mode not armable",
        _B.LAND: "Arm: Land mode not armable",
        _B.RTL: "Arm: RTL mode not armable",
    },  # [SITL] (RTL by the same check)
    unarmable_result=M.MAV_RESULT_FAILED,
    mission_complete_text=None,
    current_on_change=False,  # [SITL] no MISSION_CURRENT as items advance unless streamed
    mission_start_empty=(M.MAV_RESULT_ACCEPTED, "PreArm: Mode requires mission"),  # [SITL], AUTO not entered
    mission_state_paused=False,  # [SITL] AUTO left: NOT_STARTED (AP_Mission MISSION_STOPPED)
    mission_mode_other=0,  # [SITL] MISSION_CURRENT.mission_mode 0 outside AUTO, 1 in it
    mission_start_keeps_running=True,  # ArduCopter start_or_resume: a second MISSION_START changes nothing
    mission_start_resumes=True,  # [SITL] MISSION_SET_CURRENT 2, then MISSION_START: "Mission: 2 WP"
    home_on_arm=True,  # [SITL] arming: HOME_POSITION, then "Arming motors"
    # [SITL] touchdown at 58.1 s, landed (STANDBY, ON_GROUND) at 60.6 s, "Disarming motors" at 61.1 s
    landed_disarm_delay_s=3.0,
    land_reached=False,  # [SITL] "Mission: 5 Land", then only "Disarming motors"
)


# ---------------------------------------------------------------------- parameters

REAL32, INT8, INT16, INT32 = M.MAV_PARAM_TYPE_REAL32, M.MAV_PARAM_TYPE_INT8, M.MAV_PARAM_TYPE_INT16, M.MAV_PARAM_TYPE_INT32
# ranges: the parameter docs' as recalled (4.8's new names in the old ones' units), not
# re-read row by row; the values and types are measured
_S = "[SITL] value and type; [docs] range"
_BOUNDS_32 = (-(2.0**31), 2.0**31 - 1)


def _p(
    name: str, mav_type: int, default: float, unit: str, valid: tuple[float, float], source: str = _S, grouped: bool = False
) -> ParamSpec:
    # grouped: [SITL] set to its default before it was ever saved, the echo says REAL32
    return ParamSpec(name, mav_type, float(default), unit, valid, source, REAL32 if grouped else None)


# Both airframes: what a ground station reads before it plans (identity, fence, arming).
_COMMON = (
    # the link's system id; changing it takes a reboot on the real vehicle (and here, never)
    _p("MAV_SYSID", INT16, 1, "", (1, 255), "[SITL] 4.8 name of SYSID_THISMAV", grouped=True),
    _p("FENCE_ENABLE", INT8, 0, "", (0, 1), grouped=True),
    _p("FENCE_ACTION", INT8, 1, "", (0, 8), grouped=True),
    _p("FENCE_ALT_MAX", REAL32, 100, "m", (10, 1000)),
    _p("FENCE_MARGIN", REAL32, 2, "m", (1, 10)),
    # a bitmask of the checks skipped (4.8 replaced ARMING_CHECK, a mask of checks done)
    _p("ARMING_SKIPCHK", INT32, 0, "", _BOUNDS_32, "[SITL] 4.8 name"),
)

COPTER_PARAMS: tuple[ParamSpec, ...] = (
    # ArduCopter 4.8 names (AC_WPNav, mode RTL/LAND): the WPNAV_* cm and cm/s parameters became
    # WP_* in m and m/s; the old names are unknown to it ([SITL] no reply to WPNAV_SPEED)
    _p("WP_SPD", REAL32, 10, "m/s", (0.2, 20)),
    _p("WP_RADIUS_M", REAL32, 2, "m", (0.05, 10)),
    _p("WP_ACC", REAL32, 2.5, "m/s/s", (0.5, 5)),
    _p("WP_SPD_UP", REAL32, 2.5, "m/s", (0.1, 10)),
    _p("WP_SPD_DN", REAL32, 1.5, "m/s", (0.1, 5)),
    _p("RTL_ALT_M", REAL32, 15, "m", (0, 3000)),
    _p("LAND_SPD_MS", REAL32, 0.5, "m/s", (0.3, 2)),
    _p("RTL_LOIT_TIME", INT32, 5000, "ms", (0, 60000)),
    _p("WP_YAW_BEHAVIOR", INT8, 2, "", (0, 3)),
    *_COMMON,
    _p("FENCE_TYPE", INT8, 7, "", (0, 15), grouped=True),  # alt max, circle, polygon
    _p("FENCE_RADIUS", REAL32, 150, "m", (30, 10000), "[SITL] copter.parm; [docs] range"),
)

PLANE_PARAMS: tuple[ParamSpec, ...] = (
    _p("AIRSPEED_CRUISE", REAL32, 22, "m/s", (5, 100), "[SITL] plane.parm; [docs] range"),
    _p("AIRSPEED_MIN", INT16, 10, "m/s", (5, 100), "[SITL] plane.parm; [docs] range"),
    _p("AIRSPEED_MAX", INT16, 30, "m/s", (5, 100), "[SITL] plane.parm; [docs] range"),
    _p("ROLL_LIMIT_DEG", REAL32, 65, "deg", (5, 85), "[SITL] plane.parm; [docs] 0-90, the simulator turns within 5-85"),
    _p("NAVL1_PERIOD", REAL32, 15, "s", (1, 60), "[SITL] plane.parm; [docs] range"),
    _p("NAVL1_DAMPING", REAL32, 0.75, "", (0.6, 1)),
    _p("WP_RADIUS", INT16, 50, "m", (1, 32767), "[SITL] plane.parm; [docs] range"),
    _p("WP_LOITER_RAD", INT16, 80, "m", (-32767, 32767), "[SITL] plane.parm; negative: counter-clockwise"),
    _p("TKOFF_ALT", INT16, 50, "m", (0, 200), grouped=True),
    _p("TKOFF_DIST", INT16, 200, "m", (0, 500), grouped=True),
    _p("LAND_FLARE_ALT", REAL32, 3, "m", (0, 30)),
    _p("LAND_FLARE_SEC", REAL32, 3, "s", (0, 10), "[SITL] plane.parm; [docs] range"),
    _p("RTL_AUTOLAND", INT8, 0, "", (0, 4)),
    # -1 (return at the present altitude) is not simulated
    _p("RTL_ALTITUDE", REAL32, 100, "m", (0, 32767)),
    _p("TECS_CLMB_MAX", REAL32, 5, "m/s", (0.1, 20)),
    _p("TECS_SINK_MIN", REAL32, 2, "m/s", (0.1, 10)),
    _p("TECS_SINK_MAX", REAL32, 5, "m/s", (0.1, 20)),
    _p("TECS_LAND_SINK", REAL32, 0.25, "m/s", (0, 2)),
    _p("TECS_VERT_ACC", REAL32, 7, "m/s/s", (1, 10)),
    *_COMMON,
    # ArduCopter answers a read of it but lists it not (hidden): a plane row only
    _p("ARMING_REQUIRE", INT8, 1, "", (0, 2), grouped=True),
    _p("FENCE_TYPE", INT8, 4, "", (0, 15)),  # polygon only
    _p("FENCE_RADIUS", REAL32, 300, "m", (30, 10000)),
)


def _any_case(specs: tuple[ParamSpec, ...], names: set[str]) -> tuple[ParamSpec, ...]:
    return tuple(replace(spec, any_case=spec.name in names) for spec in specs)


# [SITL] a PARAM_REQUEST_READ of each name in lower case: these answered with PARAM_VALUE, the
# others with PARAM_ERROR DOES_NOT_EXIST (AP_Param::find: not every part of a name compares
# ignoring case)
_FENCE_ANY_CASE = {"FENCE_ENABLE", "FENCE_ACTION", "FENCE_ALT_MAX", "FENCE_MARGIN", "FENCE_TYPE", "FENCE_RADIUS"}
COPTER_PARAMS = _any_case(COPTER_PARAMS, {"RTL_ALT_M", "LAND_SPD_MS", "RTL_LOIT_TIME", "WP_YAW_BEHAVIOR", *_FENCE_ANY_CASE})
PLANE_PARAMS = _any_case(
    PLANE_PARAMS,
    {
        "AIRSPEED_CRUISE",
        "AIRSPEED_MIN",
        "AIRSPEED_MAX",
        "ROLL_LIMIT_DEG",
        "WP_RADIUS",
        "WP_LOITER_RAD",
        "RTL_AUTOLAND",
        "RTL_ALTITUDE",
        *_FENCE_ANY_CASE,
    },
)

# [GCS_Param] [SITL]: an unknown name or index gets PARAM_ERROR DOES_NOT_EXIST (4.8; the older
# GCS_Param.cpp said nothing), the name as asked and index -1, or no name and the index asked;
# a NaN set PARAM_ERROR VALUE_OUT_OF_RANGE; a by-name reply and the set's echo carry
# param_index 65535 (the request's -1); the echo goes to every link; the PARAM_SET's type is
# ignored (60.4 sent as REAL32 to the INT16 WP_RADIUS: 60).
PARAM_POLICY = ParamPolicy(
    bytewise=False,
    capabilities=M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT,  # [SITL] AUTOPILOT_VERSION: no ENCODE_C_CAST bit
    case_insensitive=True,  # [SITL] "wp_radius" is found (not "wp_spd"); the reply says "wp_radius"
    by_name_if_negative=False,  # [GCS_Param] index -1 only; [SITL] -2: no reply
    echo_request_index=True,
    echo_to_all=True,
    set_type_must_match=False,
    unknown_param_error=True,
    hash_check=False,
    nonfinite_error=True,
)

# VehicleLimits field -> the parameter it comes from
COPTER_LIMITS = {
    "cruise_speed_m_s": "WP_SPD",
    "accel_m_s2": "WP_ACC",
    "climb_rate_m_s": "WP_SPD_UP",
    "sink_rate_m_s": "WP_SPD_DN",
    "land_speed_m_s": "LAND_SPD_MS",
    "acceptance_radius_m": "WP_RADIUS_M",
    "rtl_alt_m": "RTL_ALT_M",
}
PLANE_LIMITS = {
    "cruise_speed_m_s": "AIRSPEED_CRUISE",
    "min_speed_m_s": "AIRSPEED_MIN",
    "max_speed_m_s": "AIRSPEED_MAX",
    "bank_limit_deg": "ROLL_LIMIT_DEG",
    "l1_period_s": "NAVL1_PERIOD",
    "l1_damping": "NAVL1_DAMPING",
    "acceptance_radius_m": "WP_RADIUS",
    "takeoff_alt_m": "TKOFF_ALT",
    "rtl_alt_m": "RTL_ALTITUDE",
    "climb_rate_m_s": "TECS_CLMB_MAX",
    "sink_rate_m_s": "TECS_SINK_MAX",
    "flare_alt_m": "LAND_FLARE_ALT",
    "flare_sec_s": "LAND_FLARE_SEC",
    "flare_sink_m_s": "TECS_LAND_SINK",
    "vert_accel_m_s2": "TECS_VERT_ACC",
}


def _copter_limits(params: Mapping[str, float]) -> VehicleLimits:
    return limits_from(VehicleLimits.copter(), COPTER_LIMITS, COPTER_PARAMS, params)


def _plane_limits(params: Mapping[str, float]) -> VehicleLimits:
    limits = limits_from(VehicleLimits.plane(), PLANE_LIMITS, PLANE_PARAMS, params)
    # the loiter's direction is the sign of WP_LOITER_RAD; the simulator orbits by its size
    return replace(limits, loiter_radius_m=max(1.0, abs(params["WP_LOITER_RAD"])))


# ---------------------------------------------------------------------- arming


@dataclass(frozen=True)
class FenceArmCheck:
    """AC_Fence::pre_arm_check: FENCE_ENABLE 1 while none of the fences FENCE_TYPE selects is
    present (altitude limits and the circle always are; the polygon needs uploaded fence items).
    [SITL] FENCE_TYPE 4, no fence: "Arm: Fences enabled, but none selected"; 7: arms."""

    text: str = "Fences enabled, but none selected"

    def refusal(self, params: Mapping[str, float], plans: Mapping[MissionType, Sequence[MissionItem]]) -> str | None:
        if params.get("FENCE_ENABLE", 0) < 1:
            return None
        kinds = int(params.get("FENCE_TYPE", 0))
        alt_or_circle = kinds & (_FENCE_ALT_MAX | _FENCE_ALT_MIN) or (kinds & _FENCE_CIRCLE and params.get("FENCE_RADIUS", 0) > 0)
        polygon = kinds & _FENCE_POLYGON and len(plans.get(MissionType.FENCE, ())) > 0
        return None if alt_or_circle or polygon else self.text


_FENCE_ALT_MAX, _FENCE_CIRCLE, _FENCE_POLYGON, _FENCE_ALT_MIN = 1, 2, 4, 8

# [Arming] AP_Arming_Plane::mission_checks; [SITL] ArduPlane with a mission holding the command:
# COMMAND_ACK FAILED, STATUSTEXT CRITICAL "Arm: DO_LAND_START set and RTL_AUTOLAND disabled"
# ("... DO_RETURN_PATH_START set and RTL_AUTOLAND dis", cut to STATUSTEXT's 50 characters).
PLANE_ARM_CHECKS = (
    MissionArmCheck(
        M.MAV_CMD_DO_LAND_START, "RTL_AUTOLAND", 0.0, "DO_LAND_START set and RTL_AUTOLAND disabled", "[Arming] [SITL]"
    ),
    MissionArmCheck(
        M.MAV_CMD_DO_RETURN_PATH_START,
        "RTL_AUTOLAND",
        0.0,
        "DO_RETURN_PATH_START set and RTL_AUTOLAND disabled",
        "[Arming] [SITL]",
    ),
    FenceArmCheck(),
)
COPTER_ARM_CHECKS = (FenceArmCheck(),)  # [SITL] ArduCopter arms a mission with DO_LAND_START


def profile(vehicle_type: VehicleType) -> FirmwareProfile:
    plane = vehicle_type is VehicleType.PLANE
    return FirmwareProfile(
        firmware=Firmware.ARDUPILOT,
        vehicle_type=vehicle_type,
        autopilot=M.MAV_AUTOPILOT_ARDUPILOTMEGA,
        sw_version=(4, 8, 0),  # [SITL] AUTOPILOT_VERSION flight_sw_version 0x04080000
        modes=_PLANE_MODES if plane else _COPTER_MODES,
        initial_mode="MANUAL" if plane else "STABILIZE",
        mode_for={
            _B.AUTO: "AUTO",
            _B.GUIDED: "GUIDED",
            _B.LOITER: "LOITER",
            _B.RTL: "RTL",
            _B.LAND: "AUTOLAND" if plane else "LAND",
            _B.TAKEOFF: "TAKEOFF" if plane else "GUIDED",
        },
        plans=_plans(vehicle_type),
        transfer=TRANSFER,
        streams=STREAMS,
        readiness=READINESS,
        reporting=REPORTING,
        takeoff_disarmed_result=M.MAV_RESULT_FAILED,  # [SITL] and no STATUSTEXT
        takeoff_disarmed_text=None,
        unknown_mode_result=M.MAV_RESULT_FAILED,  # [SITL] DO_SET_MODE 99: FAILED
        unknown_mode_text="No such mode {mode}",  # [SITL]
        set_current_bad_result=M.MAV_RESULT_DENIED,  # [SITL] DO_SET_MISSION_CURRENT past the end
        first_seq=1,
        params=PLANE_PARAMS if plane else COPTER_PARAMS,
        param_policy=PARAM_POLICY,
        sysid_param="MAV_SYSID",
        arm_checks=PLANE_ARM_CHECKS if plane else COPTER_ARM_CHECKS,
        prearm_report_s=30.0,  # [Arming] AP_Arming::update, PREARM_DISPLAY_PERIOD
        limits_from_params=_plane_limits if plane else _copter_limits,
    )
