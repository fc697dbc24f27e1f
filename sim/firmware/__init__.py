"""Firmware profiles: what makes the simulator's ArduPilot flavour ArduPilot and its PX4 flavour PX4.

Theory of operation
-------------------
Everything that differs between the autopilots the simulator imitates lives in
one ``FirmwareProfile`` per firmware and airframe (``profile(firmware,
vehicle_type)``), built from the tables in ``ardupilot.py`` and ``px4.py``. The
protocol code (missions.py, autopilot.py) asks the profile and never tests
which firmware it is. Each table row names where it comes from: the
autopilot's source (file and function) or a SITL observation (what was sent,
what came back).

A profile says:

- how an item is stored (``store``): which fields survive, how they are
  packed, which frame comes back, or which MISSION_ACK refuses it;
- how uploads are written: atomically (the new plan replaces the old one on
  the final ACCEPTED) or through (each item overwrites its slot as it
  arrives, the stored list cut to the new count at MISSION_COUNT);
- the transfer's wire details: request message, resend and cancel times,
  capacities, what an item outside an upload or a second station gets;
- the stream policy: what goes out before anyone asks, which messages each
  REQUEST_DATA_STREAM id carries, what SET_MESSAGE_INTERVAL answers;
- arming readiness: how long after boot the vehicle refuses to arm, with
  which COMMAND_ACK result and STATUSTEXT;
- modes, and how the mission, landing and arming are reported;
- parameters: the table of names, MAV_PARAM_TYPEs, units and defaults
  (``params``), how the parameter protocol answers (``param_policy``), the
  pre-arm checks a mission or a parameter can trip (``arm_checks``), and how
  the parameters make the airframe's limits (``limits_from_params``).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from ..items import Firmware, MissionItem, MissionType, VehicleType, to_float32
from ..vehicle import GRAVITY_M_S2, VehicleLimits

M = mavlink
ACCEPTED = M.MAV_MISSION_ACCEPTED


# ---------------------------------------------------------------------- modes


class Behaviour(enum.Enum):
    """What a flight mode makes the vehicle do (modes of both firmwares map onto these)."""

    MANUAL = "manual"  # a pilot would fly; we hold position in the air
    AUTO = "auto"
    GUIDED = "guided"
    LOITER = "loiter"
    RTL = "rtl"
    LAND = "land"
    TAKEOFF = "takeoff"


@dataclass(frozen=True)
class FlightMode:
    name: str
    custom_mode: int
    behaviour: Behaviour


# ---------------------------------------------------------------------- storage

# How one parameter (or x/y/z) is kept. Integer kinds truncate toward zero and
# wrap to their width, as a C conversion of the float into the storage field does.
Kind = str | float  # a float is a constant the firmware puts there whatever was sent

DROP = "drop"
F32 = "f32"


def _trunc(value: float) -> int:
    return int(value) if math.isfinite(value) else 0


def _wrap(value: int, bits: int, signed: bool) -> int:
    value &= (1 << bits) - 1
    if signed and value >= 1 << (bits - 1):
        value -= 1 << bits
    return value


_KINDS: dict[str, Callable[[float], float]] = {
    DROP: lambda v: 0.0,
    F32: to_float32,
    "u8": lambda v: float(_wrap(_trunc(v), 8, False)),
    "i8": lambda v: float(_wrap(_trunc(v), 8, True)),
    "u16": lambda v: float(_wrap(_trunc(v), 16, False)),
    "i16": lambda v: float(_wrap(_trunc(v), 16, True)),
    # uint16 limited to 255 (ArduPlane packs two of them into one uint16)
    "u8sat": lambda v: float(min(255, _wrap(_trunc(v), 16, False))),
    # a 1/0 flag: > 0
    "flag": lambda v: 1.0 if v > 0 else 0.0,
    # only the sign survives: -1 counter-clockwise, else 1
    "dir": lambda v: -1.0 if v < 0 else 1.0,
    # a radius kept as uint16 metres, its sign as a separate direction flag
    "radius16": lambda v: math.copysign(float(_wrap(_trunc(abs(v)), 16, False)), -1.0 if v < 0 else 1.0),
    # a radius kept in the high byte of a uint16, its sign as a direction flag
    "radius8": lambda v: math.copysign(float(_wrap(_trunc(abs(v)), 8, False)), -1.0 if v < 0 else 1.0),
    # centimetres in a uint16, given back in metres
    "cm16": lambda v: to_float32(_wrap(_trunc(v * 100.0), 16, False) / 100.0),
}


def keep(kind: Kind, value: float) -> float:
    if isinstance(kind, float):
        return kind
    return _KINDS[kind](value)


@dataclass(frozen=True)
class StorageRule:
    """How a firmware stores one command.

    ``params``: the kind of each of param1-4. ``location``: x/y/z are a position
    (the frame comes back as the firmware's plain frame for it); otherwise the
    frame comes back as ``plain_frame`` and x/y/z as ``xyz`` says. ``nan_ok``:
    the params (1-4) that may be NaN; any other NaN or infinity is refused.
    ``source``: where the row comes from.
    """

    params: tuple[Kind, Kind, Kind, Kind] = (DROP, DROP, DROP, DROP)
    location: bool = False
    xyz: tuple[Kind, Kind, Kind] = (DROP, DROP, DROP)
    nan_ok: frozenset[int] = frozenset()
    source: str = ""


@dataclass(frozen=True)
class Stored:
    """What storing an item gave: the MISSION_ACK result, and the item as it is kept."""

    result: int
    item: MissionItem | None = None


@dataclass(frozen=True)
class Storage:
    """A firmware's storage rules for one plan type (see ``store``)."""

    # command -> rule; a command without a rule is refused with UNSUPPORTED
    rules: Mapping[int, StorageRule]
    # sent frame -> frame it comes back with, for items with a location; others UNSUPPORTED_FRAME
    frames: Mapping[int, int]
    # frame non-location items come back with (None: as sent)
    plain_frame: int | None = M.MAV_FRAME_GLOBAL
    # sanity limits: altitude (absolute, m) and the altitude's storage resolution
    max_abs_alt_m: float = 83_000.0
    alt: Kind = "cm32"
    check_nan_params: bool = True
    # per item, lat/lon range checks give INVALID_PARAM5_X / INVALID_PARAM6_Y
    check_position: bool = True
    # every stored field kept as sent (PX4: no packing at all)
    verbatim: bool = False
    # the autocontinue a download gives back
    autocontinue: int = 1

    def store(self, item: MissionItem) -> Stored:
        """Check one item as the firmware does on arrival and return it as stored."""
        rule = self.rules.get(item.command)
        if rule is None:
            return Stored(M.MAV_MISSION_UNSUPPORTED)
        sent = (item.param1, item.param2, item.param3, item.param4)
        if self.check_nan_params:
            for i, value in enumerate(sent, start=1):
                if math.isinf(value) or (math.isnan(value) and i not in rule.nan_ok):
                    return Stored(M.MAV_MISSION_INVALID_PARAM1 + i - 1)
        if rule.location:
            if self.check_position:
                if not -90 * 10**7 <= item.x <= 90 * 10**7:
                    return Stored(M.MAV_MISSION_INVALID_PARAM5_X)
                if not -180 * 10**7 <= item.y <= 180 * 10**7:
                    return Stored(M.MAV_MISSION_INVALID_PARAM6_Y)
            if math.isnan(item.z) or abs(item.z) >= self.max_abs_alt_m:
                return Stored(M.MAV_MISSION_INVALID_PARAM7)
            frame = self.frames.get(item.frame)
            if frame is None:
                return Stored(M.MAV_MISSION_UNSUPPORTED_FRAME)
        if self.verbatim:
            return Stored(ACCEPTED, item)
        params = tuple(keep(k, v) for k, v in zip(rule.params, sent, strict=True))
        if rule.location:
            x, y, z = item.x, item.y, _altitude(self.alt, item.z)
        else:
            frame = item.frame if self.plain_frame is None else self.plain_frame
            kx, ky, kz = rule.xyz
            x = int(keep(kx, float(item.x)))
            y = int(keep(ky, float(item.y)))
            z = keep(kz, item.z)
        return Stored(
            ACCEPTED,
            MissionItem(item.seq, frame, item.command, 0, self.autocontinue, *params, x, y, z, item.mission_type),
        )


def _altitude(kind: Kind, z: float) -> float:
    if kind == "cm32":
        # int32 centimetres, as AP_Mission computes them: packet.z * 100.0f in float32
        # (20.74 gives 2074.0, where double precision would give 2073.99997), truncated
        # toward zero; given back as alt * 0.01f (SITL: 15.345 -> 15.339999).
        cm = _trunc(to_float32(to_float32(z) * 100.0))
        return to_float32(to_float32(float(cm)) * to_float32(0.01))
    if kind == "m16":
        return float(_wrap(int(z), 16, True))
    return keep(kind, z)


# ---------------------------------------------------------------------- transfers


@dataclass(frozen=True)
class PlanPolicy:
    """How one plan type is uploaded and kept."""

    # None: checked by the mission page's rules and kept exactly as sent
    storage: Storage | None
    capacity: int
    # True: each item overwrites its slot as it arrives (the list cut to the new
    # count at MISSION_COUNT); False: the new plan replaces the old on the final ACK.
    write_through: bool
    # STATUSTEXT on a completed upload, and on an upload that timed out
    received_text: str | None = None
    timeout_text: str = "upload timed out: cancelled"


@dataclass(frozen=True)
class TransferPolicy:
    """The wire side of the mission protocol."""

    # the message the vehicle asks for items with
    request_msg: str = "MISSION_REQUEST_INT"
    # ask again for an item after this long without it (wall s; first item, then the rest)
    first_item_s: float = 1.5
    item_s: float = 0.25
    # give up after this many requests again (None: never, only the cancel time counts)
    retries: int | None = 5
    # give up this long after the last item arrived (None: only the retries count)
    cancel_after_s: float | None = None
    # the upload's seq 0 is home: discarded, and a download returns home there
    home_at_seq0: bool = False
    # a MISSION_ACK with an error from the uploader cancels its upload
    gcs_ack_cancels: bool = True
    # an item whose seq is not the expected one: INVALID_SEQUENCE and the upload
    # goes on (True), or silently dropped / requested again (False)
    nack_wrong_seq: bool = False
    # an item when no upload runs: MISSION_ACK ERROR (True) or ignored (False)
    nack_stray_item: bool = False
    # downloads and clears while an upload runs
    download_during_upload: bool = True
    clear_all_types: bool = True
    # commands whose x/y in a float MISSION_ITEM are not degrees (passed through, not * 1e7)
    unscaled_legacy_commands: frozenset[int] = frozenset()
    # a legacy MISSION_REQUEST during download is answered with MISSION_ITEM (True) or MISSION_ITEM_INT
    legacy_download_items: bool = False
    # a download past the end: MISSION_COUNT with the real count, then this MISSION_ACK
    past_end_count: bool = False
    past_end_result: int = M.MAV_MISSION_INVALID_SEQUENCE
    # the uploads refused with NO_SPACE ("Only 0 items") during the first seconds of boot
    boot_no_space_s: float = 0.0


# ---------------------------------------------------------------------- streams


@dataclass(frozen=True)
class StreamPolicy:
    """Which telemetry goes out, and how requests for it are answered."""

    # message id -> interval (simulated s) sent without anyone asking
    defaults_s: Mapping[int, float]
    # REQUEST_DATA_STREAM id -> the message ids it carries (None: the request is ignored)
    data_streams: Mapping[int, tuple[int, ...]] | None
    # SET_MESSAGE_INTERVAL also answers with MESSAGE_INTERVAL
    interval_reply: bool
    # SET_MESSAGE_INTERVAL for a message the vehicle cannot stream: result, STATUSTEXT ({mid})
    unknown_interval_result: int
    unknown_interval_text: str | None
    # REQUEST_MESSAGE for a message the vehicle does not know
    unknown_request_result: int
    # MISSION_CURRENT once a second (wall) whatever was asked (PX4 sends it by default)
    mission_current_always: bool
    # streams slow down this many times while the vehicle requests plan items
    slowdown_receiving: int = 1


# ---------------------------------------------------------------------- arming


@dataclass(frozen=True)
class Readiness:
    """Why arming is refused until the simulated EKF and GPS are ready.

    ``stages``: (until this share of the ready delay, reason), in order; the last
    reason holds until the delay has passed. ``init_s``/``init_text``: the boot
    itself, however short the delay (0 turns readiness off altogether)."""

    stages: tuple[tuple[float, str], ...]
    refused_result: int
    refused_severity: int
    init_s: float = 0.0
    init_text: str = ""
    # HEARTBEAT says BOOT until this long after start (then STANDBY)
    boot_s: float = 0.0

    def reason(self, time_s: float, delay_s: float) -> str | None:
        if delay_s <= 0.0 or time_s >= delay_s:
            return None
        if time_s < self.init_s and self.init_text:
            return self.init_text
        for share, text in self.stages:
            if time_s < share * delay_s:
                return text
        return self.stages[-1][1]


@dataclass(frozen=True)
class Reporting:
    """How arming, the mission and the landing show on the wire."""

    arm_text: str | None
    disarm_text: str | None
    landed_text: str | None
    # STATUSTEXT as each mission item starts, e.g. "Mission: 3 WP" (None: none)
    item_start_text: bool
    # STATUSTEXT when a NAV_WAYPOINT is reached, e.g. "Reached command #3"
    reached_text: bool
    # MISSION_ITEM_REACHED for items completed in one step: only the last goes out
    coalesce_reached: bool
    # HEARTBEAT system_status ACTIVE only while airborne (True) or while armed (False)
    active_when_airborne: bool
    # base_mode flags per behaviour
    base_mode: Mapping[Behaviour, int]
    # MISSION_CURRENT.total counts the plan without home; 0 (True) or UINT16_MAX when empty
    empty_total_zero: bool
    # the mission runs in AUTO whether armed or not (AP_Mission MISSION_RUNNING); disarming
    # after landing in AUTO starts it again at the first item
    restart_after_landing: bool
    # a refused arm in these behaviours: (result, text with {mode})
    unarmable: Mapping[Behaviour, str] = field(default_factory=dict)
    unarmable_result: int = M.MAV_RESULT_DENIED
    mission_complete_text: str | None = "Mission complete"
    item_names: Mapping[int, str] = field(default_factory=dict)
    # MISSION_CURRENT goes out as soon as the current item changes (besides any stream)
    current_on_change: bool = True
    # MISSION_START without a mission: (COMMAND_ACK result, STATUSTEXT)
    mission_start_empty: tuple[int, str | None] = (M.MAV_RESULT_FAILED, "Mission start failed: no mission")
    mission_start_keeps_running: bool = False
    # MISSION_START with first item 0 resumes at the current item (ArduPilot MIS_RESTART 0)
    mission_start_resumes: bool = False
    # HOME_POSITION goes out when arming sets home
    home_on_arm: bool = False
    # MISSION_CURRENT: a started mission outside AUTO is PAUSED (True) or NOT_STARTED;
    # mission_mode outside AUTO (1 in AUTO)
    mission_state_paused: bool = True
    mission_mode_other: int = 2
    # simulated seconds from touchdown to the disarm (the landing detector's time)
    landed_disarm_delay_s: float = 0.0
    # MISSION_ITEM_REACHED for a NAV_LAND that ended the flight
    land_reached: bool = True


# ---------------------------------------------------------------------- parameters

# MAV_PARAM_TYPE -> (bits, signed) of the integer the firmware stores
INT_TYPES: Mapping[int, tuple[int, bool]] = {
    M.MAV_PARAM_TYPE_UINT8: (8, False),
    M.MAV_PARAM_TYPE_INT8: (8, True),
    M.MAV_PARAM_TYPE_UINT16: (16, False),
    M.MAV_PARAM_TYPE_INT16: (16, True),
    M.MAV_PARAM_TYPE_UINT32: (32, False),
    M.MAV_PARAM_TYPE_INT32: (32, True),
}


def int_range(mav_type: int) -> tuple[int, int]:
    """The values an integer parameter type can hold."""
    bits, signed = INT_TYPES[mav_type]
    return (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if signed else (0, (1 << bits) - 1)


@dataclass(frozen=True)
class ParamSpec:
    """One parameter as a firmware keeps it.

    ``default``: the value the firmware boots with (ArduPilot: as SITL boots, its
    .parm files applied). ``valid``: the documented range, inclusive; a
    SimulatorConfig outside it is refused (the wire does what the firmware does,
    see ``ParamPolicy``). ``source``: where the row comes from.
    """

    name: str
    mav_type: int
    default: float
    unit: str = ""
    valid: tuple[float, float] | None = None
    source: str = ""
    # ArduPilot: a PARAM_SET to the default of a value never saved is echoed with this type
    # (AP_Param::save_sync sends the type of the parameter's group: REAL32 on the wire)
    unsaved_echo_type: int | None = None
    # found by a name in any case, where the policy allows it (ArduPilot: some are, some not)
    any_case: bool = False

    @property
    def integer(self) -> bool:
        return self.mav_type in INT_TYPES


@dataclass(frozen=True)
class ParamPolicy:
    """How a firmware answers the parameter protocol (mavlink.io's parameter service)."""

    # integers travel byte-wise in the float field (PX4) or cast to float (ArduPilot)
    bytewise: bool
    # AUTOPILOT_VERSION capability bits that announce the encoding
    capabilities: int
    # the rows marked any_case are found by a name in any case, and a by-name reply
    # carries the name as asked
    case_insensitive: bool
    # PARAM_REQUEST_READ reads by name for every negative index (PX4) or for -1 only
    by_name_if_negative: bool
    # a by-name reply, and a PARAM_SET echo, carry the request's index -1 (65535 on the
    # wire) rather than the parameter's own index
    echo_request_index: bool
    # the PARAM_SET echo goes to every link (ArduPilot: send_to_active_channels) or back
    # on the requesting one
    echo_to_all: bool
    # PARAM_SET is ignored unless its param_type is the parameter's (PX4)
    set_type_must_match: bool
    # an unknown name or index: PARAM_ERROR DOES_NOT_EXIST, else no reply at all
    unknown_param_error: bool
    # PARAM_REQUEST_LIST starts with the _HASH_CHECK value (PX4)
    hash_check: bool
    # a NaN or infinite PARAM_SET: PARAM_ERROR VALUE_OUT_OF_RANGE (ArduPilot 4.8), else ignored
    nonfinite_error: bool = False

    def stored(self, spec: ParamSpec, value: float) -> float | None:
        """What the firmware keeps when told ``value`` (decoded); None: the set is ignored."""
        if not math.isfinite(value):
            return None  # ArduPilot refuses NaN and infinities (set_float ignores them)
        if not spec.integer:
            return to_float32(value)
        if self.bytewise:
            return float(int(value))
        # ArduPilot AP_Param::set_float: 0.01 toward the sign, truncated, clamped to the type
        # ([SITL] INT8 300 -> 127, -2.6 -> -2, 1.995 -> 2)
        low, high = int_range(spec.mav_type)
        nudged = value + (0.01 if value >= 0 else -0.01)
        return float(min(high, max(low, int(nudged))))


def limits_from(
    base: VehicleLimits, fields: Mapping[str, str], specs: Sequence[ParamSpec], params: Mapping[str, float]
) -> VehicleLimits:
    """``base`` with each field (a VehicleLimits name) taken from its parameter. A value outside
    the parameter's documented range flies as the nearest end of it: the wire stores what the
    firmware stores, but the kinematics need a sane number (a 500 degree bank has no radius)."""
    bounds = {spec.name: spec.valid for spec in specs}

    def value(name: str) -> float:
        low, high = bounds.get(name) or (-math.inf, math.inf)
        return min(high, max(low, params[name]))

    limits = replace(base, **{f: value(name) for f, name in fields.items()})
    if base.min_turn_radius_m > 0.0:  # a fixed wing: its bank limit makes its turn radius at cruise
        cruise = limits.cruise_speed_m_s
        limits = replace(
            limits,
            min_speed_m_s=min(limits.min_speed_m_s, cruise),
            max_speed_m_s=max(limits.max_speed_m_s, cruise),
            min_turn_radius_m=cruise**2 / (GRAVITY_M_S2 * math.tan(math.radians(limits.bank_limit_deg))),
        )
    else:
        limits = replace(limits, max_speed_m_s=max(limits.max_speed_m_s, limits.cruise_speed_m_s))
    return limits


# a firmware without a parameter table: nothing to encode, nothing announced
_NO_POLICY = ParamPolicy(False, 0, False, False, True, False, False, True, False)


class ArmCheck(Protocol):
    """A pre-arm check a mission or a parameter can trip."""

    def refusal(self, params: Mapping[str, float], plans: Mapping[MissionType, Sequence[MissionItem]]) -> str | None:
        """The reason arming is refused (without the firmware's prefix), or None."""
        ...


@dataclass(frozen=True)
class MissionArmCheck:
    """Refused while the mission holds ``command`` and parameter ``param`` is ``refused_value``."""

    command: int
    param: str
    refused_value: float
    text: str
    source: str = ""

    def refusal(self, params: Mapping[str, float], plans: Mapping[MissionType, Sequence[MissionItem]]) -> str | None:
        if params.get(self.param) != self.refused_value:
            return None
        mission = plans.get(MissionType.MISSION, ())
        return self.text if any(item.command == self.command for item in mission) else None


@dataclass(frozen=True)
class FirmwareProfile:
    firmware: Firmware
    vehicle_type: VehicleType
    autopilot: int
    sw_version: tuple[int, int, int]
    modes: tuple[FlightMode, ...]
    initial_mode: str
    mode_for: Mapping[Behaviour, str]
    plans: Mapping[MissionType, PlanPolicy]
    transfer: TransferPolicy
    streams: StreamPolicy
    readiness: Readiness
    reporting: Reporting
    # COMMAND_ACK results
    takeoff_disarmed_result: int = M.MAV_RESULT_DENIED
    takeoff_disarmed_text: str | None = "Takeoff: vehicle not armed"
    unknown_mode_result: int = M.MAV_RESULT_UNSUPPORTED
    unknown_mode_text: str = "Unknown mode {mode}"
    set_current_bad_result: int = M.MAV_RESULT_FAILED
    # command params of DO_SET_MODE: ArduPilot's custom mode in param2; PX4 main/sub in param2/3
    px4_mode_params: bool = False
    # NAV_TAKEOFF's altitude (param7) is above sea level (PX4) or above home
    takeoff_alt_amsl: bool = False
    # command frames: COMMAND_LONG positions are AMSL (PX4)
    long_position_amsl: bool = False
    # custom modes that mean another mode of the table (PX4: AUTO without a sub mode loiters)
    mode_aliases: Mapping[int, str] = field(default_factory=dict)
    # the first flyable mission seq (1 when seq 0 is home)
    first_seq: int = 0
    # the parameter table, in the order PARAM_REQUEST_LIST sends it
    params: tuple[ParamSpec, ...] = ()
    param_policy: ParamPolicy = field(default_factory=lambda: _NO_POLICY)
    # the parameter that holds the system id (its value is the vehicle's sysid)
    sysid_param: str | None = None
    # checks before arming that the mission, the fence or a parameter can trip; the
    # refusal is arm_refused_prefix + the check's text, with readiness' result and severity
    arm_checks: tuple[ArmCheck, ...] = ()
    arm_refused_prefix: str = "Arm: "
    # a failing check told unasked while disarmed, this often (simulated s; None: never)
    prearm_report_s: float | None = None
    prearm_prefix: str = "PreArm: "
    # the airframe's limits from the parameter values (name -> value)
    limits_from_params: Callable[[Mapping[str, float]], VehicleLimits] | None = None

    def param_defaults(self) -> dict[str, float]:
        return {spec.name: spec.default for spec in self.params}


def profile(firmware: Firmware | str, vehicle_type: VehicleType | str) -> FirmwareProfile:
    """The profile of a firmware flying an airframe."""
    from . import ardupilot, px4

    firmware = Firmware(firmware)
    vehicle_type = VehicleType(vehicle_type)
    module = ardupilot if firmware is Firmware.ARDUPILOT else px4
    return module.profile(vehicle_type)


__all__ = [
    "ArmCheck",
    "Behaviour",
    "FirmwareProfile",
    "FlightMode",
    "MissionArmCheck",
    "ParamPolicy",
    "ParamSpec",
    "PlanPolicy",
    "Readiness",
    "Reporting",
    "Storage",
    "StorageRule",
    "Stored",
    "StreamPolicy",
    "TransferPolicy",
    "limits_from",
    "profile",
]
