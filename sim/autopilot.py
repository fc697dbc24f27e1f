"""One simulated autopilot: heartbeat, modes, arming, commands, telemetry.

Theory of operation
-------------------
``Autopilot`` wraps a ``Vehicle`` (the airframe), a ``MissionServer`` (the
mission protocol) and what an autopilot adds on top: the flight mode, arming,
the command protocol and the telemetry streams. Like the mission server it
owns no socket and reads no clock:

- ``handle(msg, src, now)`` takes a decoded message addressed to it and
  returns the replies (``Outgoing``);
- ``step(dt_s)`` advances the flight by one fixed step of simulated time and
  returns what the flight produced (MISSION_ITEM_REACHED, MISSION_CURRENT,
  fence breaches as STATUSTEXT);
- ``poll(now)`` returns what wall time makes due: the 1 Hz HEARTBEAT, the
  telemetry streams, mission-transfer retries.

The vehicle flies with its parameters (``params``, a ``ParamServer``): the
airframe's limits come from the firmware's parameter table (unless a test pins
``limits``), and a PARAM_SET that changes one of them changes the flight from
then on.

Telemetry intervals are simulated time (as in SITL), capped at a wall rate so
that a fast clock does not flood the link; the heartbeat and MISSION_CURRENT
run at 1 Hz wall time, the rates ground stations use to judge a link.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .codec import MissionCurrentMessage
from .firmware import Behaviour, FirmwareProfile, FlightMode, TransferPolicy
from .firmware import profile as firmware_profile
from .geo import LocalFrame
from .items import (
    FenceBreach,
    Firmware,
    MissionItem,
    MissionType,
    Outgoing,
    Source,
    TrackPoint,
    VehicleType,
    as_int,
    to_float32,
)
from .missions import (
    CIRCLE_COMMANDS,
    MAX_ALT_M,
    MIN_ALT_M,
    POLYGON_COMMANDS,
    MissionServer,
    statustext,
)
from .params import FrozenParams, ParamServer
from .vehicle import (
    EventKind,
    Hold,
    Idle,
    Land,
    MissionRunner,
    ReturnToLaunch,
    Takeoff,
    Task,
    Vehicle,
    VehicleLimits,
    apply_speed_change,
)

log = logging.getLogger(__name__)

M = mavlink
FORCE_ARM_MAGIC = 21196
# A command repeated with a higher confirmation within this long is a retransmission.
_REPEAT_WINDOW_S = 10.0
_UINT16_MAX = 0xFFFF
_INT32_MAX = 2**31 - 1


_B = Behaviour

# what both firmwares announce; the parameter encoding bits come from the firmware's ParamPolicy
CAPABILITIES = (
    M.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
)
_SENSORS = (
    M.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | M.MAV_SYS_STATUS_SENSOR_3D_MAG
    | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | M.MAV_SYS_STATUS_SENSOR_GPS
    | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
)

_WALL_STREAMS_S = {M.MAVLINK_MSG_ID_HEARTBEAT: 1.0, M.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0}


@dataclass(frozen=True)
class AutopilotConfig:
    sysid: int = 1
    compid: int = M.MAV_COMP_ID_AUTOPILOT1
    vehicle_type: VehicleType = VehicleType.COPTER
    firmware: Firmware = Firmware.ARDUPILOT
    home: tuple[float, float, float] = (-35.363262, 149.165237, 584.0)  # lat, lon deg, alt m
    home_heading_deg: float = 0.0  # which way the vehicle faces at home (a plane's runway)
    max_items: int = 650
    # Simulated seconds after boot before the EKF and GPS are ready: arming is refused
    # until then (with the firmware's reasons), and ArduPilot has no home before it.
    ready_after_s: float = 0.0
    max_stream_rate_hz: float = 10.0
    track_interval_s: float = 0.5
    fence_check_interval_s: float = 0.1
    max_track_points: int = 200_000
    # the firmware's mission-transfer policy, unless a test wants other timeouts
    transfer: TransferPolicy | None = None
    # parameter values over the firmware's defaults (NAME -> value, checked by SimulatorConfig)
    params: Mapping[str, float] = FrozenParams()


@dataclass
class _Stream:
    interval_s: float  # simulated (wall for the wall streams); 0 = off
    next_sim_s: float = 0.0
    last_wall_s: float = -math.inf


@dataclass(frozen=True)
class _Zone:
    index: int
    inclusion: bool
    polygon: tuple[tuple[float, float], ...] = ()
    center: tuple[float, float] = (0.0, 0.0)
    radius_m: float = 0.0

    def contains(self, n: float, e: float) -> bool:
        if self.radius_m > 0.0:
            return math.hypot(n - self.center[0], e - self.center[1]) <= self.radius_m
        inside = False
        pts = self.polygon
        j = len(pts) - 1
        for i in range(len(pts)):
            ni, ei = pts[i]
            nj, ej = pts[j]
            if (ei > e) != (ej > e) and n < (nj - ni) * (e - ei) / (ej - ei) + ni:
                inside = not inside
            j = i
        return inside


@dataclass(frozen=True)
class _CommandRecord:
    confirmation: int
    result: int
    wall_s: float


class Autopilot:
    """One vehicle's autopilot (sans-IO): see the module docstring."""

    def __init__(self, config: AutopilotConfig, limits: VehicleLimits | None = None) -> None:
        self.config = config
        self.sysid = config.sysid
        self.compid = config.compid
        self.firmware = Firmware(config.firmware)
        self.vehicle_type = VehicleType(config.vehicle_type)
        self.profile: FirmwareProfile = firmware_profile(self.firmware, self.vehicle_type)
        lat, lon, alt = config.home
        self.frame = LocalFrame(lat, lon, alt)
        overrides = dict(config.params)
        if self.profile.sysid_param is not None:
            overrides.setdefault(self.profile.sysid_param, float(self.sysid))
        self.params = ParamServer(self.profile.params, self.profile.param_policy, overrides, self._param_changed)
        # limits a test pins stay; otherwise they follow the parameters
        self._pinned_limits = limits is not None
        self.vehicle = Vehicle(self.vehicle_type, self.frame, limits or self._limits_from_params())
        self.vehicle.heading_rad = math.radians(config.home_heading_deg)
        self.missions = MissionServer(
            self.profile, config.max_items, self._home_item, config.transfer, self.booting, self._mission_running
        )
        self._modes = self.profile.modes
        self.mode = self._mode_named(self.profile.initial_mode)
        self.armed = False
        self.time_s = 0.0
        self.track: list[TrackPoint] = []
        self.fence_breaches: list[FenceBreach] = []
        self.mission_started = False
        self.mission_complete = False
        self._first_seq = self.profile.first_seq
        self.current_seq = self._first_seq
        self._runner: MissionRunner | None = None
        self._task: Task = Idle()
        self._mission_revision = self.missions.revision(MissionType.MISSION)
        self._fence_revision = self.missions.revision(MissionType.FENCE)
        self._zones: tuple[_Zone, ...] = ()
        self._inside: dict[int, bool] = {}
        self._next_track_s = 0.0
        self._next_fence_s = 0.0
        self._next_prearm_s = 0.0
        # Every message the vehicle can build can be streamed; the firmware says which run by default.
        defaults = self.profile.streams.defaults_s
        self._streams = {mid: _Stream(defaults.get(mid, 0.0)) for mid in _STREAMABLE}
        if not self.profile.streams.mission_current_always:
            self._streams[M.MAVLINK_MSG_ID_MISSION_CURRENT] = _Stream(0.0)
        self._wall_streams = {M.MAVLINK_MSG_ID_HEARTBEAT: _Stream(1.0)}
        if self.profile.streams.mission_current_always:
            self._wall_streams[M.MAVLINK_MSG_ID_MISSION_CURRENT] = _Stream(1.0)
        # what mode changes produce besides their command's answer
        self._pending: list[Outgoing] = []
        # when the vehicle touched down, armed; the landing detector disarms it a little later
        self._touchdown_s: float | None = None
        self._commands: dict[tuple[int, int, int, tuple[str, ...]], _CommandRecord] = {}
        self._handlers = {
            M.MAVLINK_MSG_ID_COMMAND_LONG: self._on_command_long,
            M.MAVLINK_MSG_ID_COMMAND_INT: self._on_command_int,
            M.MAVLINK_MSG_ID_SET_MODE: self._on_set_mode,
            M.MAVLINK_MSG_ID_MISSION_SET_CURRENT: self._on_mission_set_current,
            M.MAVLINK_MSG_ID_REQUEST_DATA_STREAM: self._on_request_data_stream,
        }
        self._commands_table = {
            M.MAV_CMD_COMPONENT_ARM_DISARM: self._cmd_arm_disarm,
            M.MAV_CMD_DO_SET_MODE: self._cmd_set_mode,
            M.MAV_CMD_NAV_TAKEOFF: self._cmd_takeoff,
            M.MAV_CMD_MISSION_START: self._cmd_mission_start,
            M.MAV_CMD_DO_SET_MISSION_CURRENT: self._cmd_set_mission_current,
            M.MAV_CMD_DO_CHANGE_SPEED: self._cmd_change_speed,
            M.MAV_CMD_REQUEST_MESSAGE: self._cmd_request_message,
            M.MAV_CMD_SET_MESSAGE_INTERVAL: self._cmd_set_message_interval,
            M.MAV_CMD_GET_MESSAGE_INTERVAL: self._cmd_get_message_interval,
            M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self._cmd_request_capabilities,
            M.MAV_CMD_GET_HOME_POSITION: self._cmd_get_home,
            M.MAV_CMD_NAV_RETURN_TO_LAUNCH: self._cmd_behaviour(_B.RTL),
            M.MAV_CMD_NAV_LAND: self._cmd_behaviour(_B.LAND),
            M.MAV_CMD_NAV_LOITER_UNLIM: self._cmd_behaviour(_B.LOITER),
            M.MAV_CMD_DO_PAUSE_CONTINUE: self._cmd_pause_continue,
            M.MAV_CMD_DO_REPOSITION: self._cmd_reposition,
        }

    # ------------------------------------------------------------------ queries

    @property
    def has_position(self) -> bool:
        """Whether the simulated EKF and GPS are ready (a fix, a position estimate, home)."""
        return self.time_s >= self.config.ready_after_s

    def booting(self, window_s: float) -> bool:
        """Within window_s of boot; a vehicle configured ready at once (ready_after_s 0) has booted."""
        return self.config.ready_after_s > 0.0 and self.time_s < window_s

    def not_ready_reason(self) -> str | None:
        """Why arming is refused right now by readiness, or None when it is not."""
        return self.profile.readiness.reason(self.time_s, self.config.ready_after_s)

    def _mission_running(self) -> bool:
        """The mission is being flown: AP_Mission::clear refuses then ([SITL] in AUTO but
        disarmed, the clear is accepted)."""
        return self.mode.behaviour is _B.AUTO and self.armed and self.mission_started and not self.mission_complete

    @property
    def flying(self) -> bool:
        return not self.vehicle.landed

    def mission_items(self) -> tuple[MissionItem, ...]:
        return self.missions.items(MissionType.MISSION)

    def position(self) -> TrackPoint:
        lat, lon = self.vehicle.position_deg
        return TrackPoint(self.time_s, lat, lon, self.vehicle.up_m)

    def modes(self) -> tuple[FlightMode, ...]:
        return self._modes

    def next_deadline(self) -> float | None:
        return self.missions.next_deadline()

    # ------------------------------------------------------------------ input

    def reboot(self) -> None:
        """What a reboot loses: transfers in progress, arming, the running mission.
        The stored plans stay. A vehicle in the air comes down where it is."""
        self.missions.abort_transfers()
        self.armed = False
        self.mode = self._mode_named(self.profile.initial_mode)
        self.mission_started = False
        self.mission_complete = False
        self.current_seq = self._first_seq
        self._start_behaviour()

    def accepts(self, msg: Any) -> bool:
        """Is a message for this vehicle? (others' system ids are ignored)."""
        target = getattr(msg, "target_system", None)
        if target is None:
            return False
        if target not in (0, self.sysid):
            return False
        comp = getattr(msg, "target_component", 0)
        return comp in (0, self.compid)

    def handle(self, msg: Any, src: Source, now: float) -> list[Outgoing]:
        if self.params.handles(msg):
            return self.params.receive(msg, src)
        if self.missions.handles(msg):
            out = self.missions.receive(msg, src, now)
            return out + self._after_mission_change()
        handler = self._handlers.get(msg.get_msgId())
        if handler is None:
            return []
        return handler(msg, src, now) + self._take_pending()

    def _limits_from_params(self) -> VehicleLimits | None:
        derive = self.profile.limits_from_params
        return None if derive is None else derive(self.params.values)

    def _param_changed(self, name: str) -> None:
        """A parameter changed: the airframe flies with the new limits from now on. A speed,
        climb or sink rate that a DO_CHANGE_SPEED (or the like) set stays as it is."""
        limits = None if self._pinned_limits else self._limits_from_params()
        if limits is None or limits == self.vehicle.limits:
            return
        v = self.vehicle
        old = v.limits
        v.limits = limits
        if v.cruise_speed_m_s == old.cruise_speed_m_s:
            v.cruise_speed_m_s = limits.cruise_speed_m_s
        if v.climb_rate_m_s == old.climb_rate_m_s:
            v.climb_rate_m_s = limits.climb_rate_m_s
        if v.sink_rate_m_s == old.sink_rate_m_s:
            v.sink_rate_m_s = limits.sink_rate_m_s
        log.info("sysid %d: %s changed; limits now %s", self.sysid, name, limits)

    def arm_refusal(self, prefix: str | None = None) -> str | None:
        """Why a check the mission, the fence or a parameter can trip refuses arming, or None."""
        plans = {t: self.missions.stored(t) for t in MissionType}
        for check in self.profile.arm_checks:
            why = check.refusal(self.params.values, plans)
            if why is not None:
                return (self.profile.arm_refused_prefix if prefix is None else prefix) + why
        return None

    def _prearm_report(self) -> list[Outgoing]:
        """ArduPilot tells a disarmed vehicle's failing pre-arm check every 30 s, unasked
        (AP_Arming::update; [SITL] "PreArm: DO_LAND_START set and RTL_AUTOLAND disable")."""
        why = self.arm_refusal(self.profile.prearm_prefix)
        if why is None:
            return []
        return [Outgoing(statustext(self.profile.readiness.refused_severity, why))]

    def _take_pending(self) -> list[Outgoing]:
        out, self._pending = self._pending, []
        return out

    def _on_request_data_stream(self, msg: Any, src: Source, now: float) -> list[Outgoing]:
        groups = self.profile.streams.data_streams
        if groups is None:
            return []  # this firmware does not implement the request
        if msg.req_stream_id == M.MAV_DATA_STREAM_ALL:
            mids = {mid for group in groups.values() for mid in group}
        else:
            mids = set(groups.get(msg.req_stream_id, ()))
        # ArduPilot: a rate of 0 or start_stop 0 stops the stream; the rate is in Hz of vehicle time
        interval_s = 1.0 / msg.req_message_rate if msg.start_stop and msg.req_message_rate > 0 else 0.0
        for mid in mids:
            stream = self._streams[mid]
            stream.interval_s = interval_s
            stream.next_sim_s = self.time_s
        return []

    # ------------------------------------------------------------------ time

    def step(self, dt_s: float) -> list[Outgoing]:
        """Advance the flight by dt_s of simulated time."""
        self.time_s += dt_s
        out: list[Outgoing] = []
        if self._runner is not None and self.mode.behaviour is _B.AUTO and self.armed:
            out += self._mission_events(self._runner.step(dt_s))
            self.current_seq = self._runner.current
            if self._runner.complete and self._runner.task is None and self.vehicle.landed:
                self._touched_down()
        else:
            was_flying = self.flying
            if self._task.update(self.vehicle, dt_s) and isinstance(self._task, Takeoff):
                out += self._takeoff_done()
            if was_flying and self.vehicle.landed and self.armed:
                self._touched_down()
        if self._touchdown_s is not None:
            if not (self.armed and self.vehicle.landed):
                self._touchdown_s = None  # took off again, or disarmed meanwhile
            elif self.time_s - self._touchdown_s >= self.profile.reporting.landed_disarm_delay_s:
                self._touchdown_s = None
                out += self._landed()
        if self.armed and self.time_s >= self._next_track_s:
            self._record_track()
        period = self.profile.prearm_report_s
        if period is not None and not self.armed and self.has_position and self.time_s >= self._next_prearm_s:
            self._next_prearm_s = self.time_s + period
            out += self._prearm_report()
        if self._zones and self.armed and self.time_s >= self._next_fence_s:
            self._next_fence_s = self.time_s + self.config.fence_check_interval_s
            out += self._check_fence()
        return out + self._take_pending()

    def poll(self, now: float) -> list[Outgoing]:
        """What wall time has made due (heartbeat, streams, transfer retries)."""
        out = self.missions.poll(now) + self._after_mission_change() + self._take_pending()
        min_wall = 1.0 / self.config.max_stream_rate_hz
        # ArduPilot sends its streams four times slower while it requests plan items
        # (GCS_MAVLINK::get_reschedule_interval_ms), leaving the radio to the transfer.
        slow = self.profile.streams.slowdown_receiving if self.missions.receiving else 1
        for mid, stream in self._wall_streams.items():
            interval_s = stream.interval_s if mid == M.MAVLINK_MSG_ID_HEARTBEAT else stream.interval_s * slow
            if stream.interval_s > 0 and now - stream.last_wall_s >= interval_s:
                stream.last_wall_s = now
                out.append(Outgoing(self._message(mid)))
        for mid, stream in self._streams.items():
            # (a microsecond of slack absorbs the rounding of summed physics steps)
            if stream.interval_s <= 0 or self.time_s + 1e-6 < stream.next_sim_s:
                continue
            if now - stream.last_wall_s < min_wall:
                continue
            stream.last_wall_s = now
            interval_s = stream.interval_s * slow
            stream.next_sim_s += interval_s  # keep the cadence, not the poll's jitter
            if stream.next_sim_s <= self.time_s:  # fell behind (the wall cap): start afresh
                stream.next_sim_s = self.time_s + interval_s
            out.append(Outgoing(self._message(mid)))
        return out

    # ------------------------------------------------------------------ missions

    def _after_mission_change(self) -> list[Outgoing]:
        out: list[Outgoing] = []
        rev = self.missions.revision(MissionType.MISSION)
        if rev != self._mission_revision:
            self._mission_revision = rev
            self.mission_started = False
            self.mission_complete = False
            self.current_seq = self._first_seq
            if self._runner is not None:
                self._runner = MissionRunner(self.vehicle, self.mission_items(), self.current_seq, self._first_seq)
                self.mission_started = True
                if not self._flyable():
                    self._enter(self._mode_for(_B.LOITER))
            if self.profile.reporting.current_on_change:
                out.append(Outgoing(self._message(M.MAVLINK_MSG_ID_MISSION_CURRENT)))
        rev = self.missions.revision(MissionType.FENCE)
        if rev != self._fence_revision:
            self._fence_revision = rev
            self._zones = self._build_zones()
            self._inside = {}
        return out

    def _flyable(self) -> bool:
        return len(self.mission_items()) > self._first_seq

    def _mission_events(self, events: list[Any]) -> list[Outgoing]:
        report = self.profile.reporting
        if not report.land_reached:
            # ArduCopter disarms on touchdown before NAV_LAND is verified: no MISSION_ITEM_REACHED,
            # and the mission never completes (it stays ACTIVE at the landing until the disarm)
            ends = (EventKind.ITEM_REACHED, EventKind.MISSION_COMPLETE)
            events = [e for e in events if not (e.kind in ends and self._is_land(e.seq))]
        reached = [e for e in events if e.kind is EventKind.ITEM_REACHED]
        if report.coalesce_reached and len(reached) > 1:
            # ArduPilot keeps one pending MISSION_ITEM_REACHED: items completed in the
            # same cycle overwrite it, so only the last goes out.
            last = reached[-1]
            events = [e for e in events if e.kind is not EventKind.ITEM_REACHED or e is last]
        out: list[Outgoing] = []
        for event in events:
            out += self._mission_event(event)
        return out

    def _mission_event(self, event: Any) -> list[Outgoing]:
        report = self.profile.reporting
        if event.kind is EventKind.ITEM_REACHED:
            self._record_track()
            out = [Outgoing(M.MAVLink_mission_item_reached_message(event.seq))]
            item = self._item(event.seq)
            if report.reached_text and item is not None and item.command == M.MAV_CMD_NAV_WAYPOINT:
                out.append(Outgoing(statustext(M.MAV_SEVERITY_INFO, f"Reached command #{event.seq}")))
            return out
        if event.kind is EventKind.CURRENT_CHANGED:
            self.current_seq = event.seq
            out = self._item_started(event.seq)
            if report.current_on_change:
                out.append(Outgoing(self._message(M.MAVLINK_MSG_ID_MISSION_CURRENT)))
            return out
        self.mission_complete = True
        self.current_seq = event.seq
        out = [Outgoing(self._message(M.MAVLINK_MSG_ID_MISSION_CURRENT))] if report.current_on_change else []
        if report.mission_complete_text:
            out.append(Outgoing(statustext(M.MAV_SEVERITY_INFO, report.mission_complete_text)))
        return out

    def _is_land(self, seq: int) -> bool:
        item = self._item(seq)
        return item is not None and item.command in (M.MAV_CMD_NAV_LAND, M.MAV_CMD_NAV_VTOL_LAND)

    def _item(self, seq: int) -> MissionItem | None:
        items = self.mission_items()
        return items[seq] if 0 <= seq < len(items) else None

    def _item_started(self, seq: int) -> list[Outgoing]:
        """ArduPilot's "Mission: 3 WP" as an item starts (AP_Mission::start_command)."""
        report = self.profile.reporting
        item = self._item(seq)
        if not report.item_start_text or item is None:
            return []
        name = report.item_names.get(item.command, "?")
        return [Outgoing(statustext(M.MAV_SEVERITY_INFO, f"Mission: {seq} {name}"))]

    def _set_current(self, seq: int) -> tuple[bool, list[Outgoing]]:
        if self._first_seq == 1 and seq == 0:
            seq = 1  # seq 0 is home: ArduPilot starts at 1
        if not self._first_seq <= seq < len(self.mission_items()):
            return False, []
        self.current_seq = seq
        self.mission_complete = False
        if self._runner is not None:
            self._runner.set_current(seq)
        out = [Outgoing(self._message(M.MAVLINK_MSG_ID_MISSION_CURRENT))]
        if self.mode.behaviour is _B.AUTO:
            out += self._item_started(seq)
        return True, out

    def _on_mission_set_current(self, msg: Any, src: Source, now: float) -> list[Outgoing]:
        return self._set_current(int(msg.seq))[1]

    # ------------------------------------------------------------------ modes

    def _mode_named(self, name: str) -> FlightMode:
        for mode in self._modes:
            if mode.name == name:
                return mode
        raise KeyError(name)

    def _mode_for(self, behaviour: Behaviour) -> FlightMode:
        return self._mode_named(self.profile.mode_for[behaviour])

    def mode_by_custom(self, custom_mode: int) -> FlightMode | None:
        for mode in self._modes:
            if mode.custom_mode == custom_mode:
                return mode
        alias = self.profile.mode_aliases.get(custom_mode)
        return None if alias is None else self._mode_named(alias)

    def set_mode(self, mode: FlightMode) -> tuple[int, str]:
        """Try to enter a mode; returns a MAV_RESULT and, when refused, why."""
        if mode.behaviour is _B.AUTO and not self._flyable():
            return M.MAV_RESULT_FAILED, "Mode change to AUTO failed: no mission"
        if mode.behaviour is _B.TAKEOFF and not self.armed:
            return M.MAV_RESULT_FAILED, "Takeoff mode needs the vehicle armed"
        self._enter(mode)
        return M.MAV_RESULT_ACCEPTED, ""

    def _enter(self, mode: FlightMode) -> None:
        if mode != self.mode:
            log.info("sysid %d: mode %s -> %s", self.sysid, self.mode.name, mode.name)
        self.mode = mode
        self._start_behaviour()
        if mode.behaviour is _B.AUTO:
            self._pending += self._item_started(self.current_seq)

    def _start_behaviour(self) -> None:
        v = self.vehicle
        behaviour = self.mode.behaviour
        self._runner = None
        if behaviour is _B.AUTO:
            if self.mission_complete:
                self.current_seq = self._first_seq
                self.mission_complete = False
            self._runner = MissionRunner(v, self.mission_items(), self.current_seq, self._first_seq)
            self.mission_started = True
            self._task = Idle()
            return
        if not self.armed:
            self._task = Idle() if v.landed else Land()
        elif behaviour is _B.RTL:
            self._task = ReturnToLaunch(v.limits.rtl_alt_m)
        elif behaviour is _B.LAND:
            self._task = Land()
        elif behaviour is _B.TAKEOFF:
            self._task = Takeoff(v.limits.takeoff_alt_m)
        elif v.landed:
            self._task = Idle()
        else:
            self._task = Hold(v.north_m, v.east_m, v.up_m)

    def _takeoff_done(self) -> list[Outgoing]:
        v = self.vehicle
        if self.mode.behaviour is _B.TAKEOFF:
            # PX4 and ArduPlane loiter once the take-off is done.
            self._enter(self._mode_for(_B.LOITER))
        else:
            self._task = Hold(v.north_m, v.east_m, v.up_m)
        return []

    def _touched_down(self) -> None:
        if self._touchdown_s is None:
            self._touchdown_s = self.time_s

    def _landed(self) -> list[Outgoing]:
        report = self.profile.reporting
        self.armed = False
        self._task = Idle()
        self._runner = None
        self._record_track()
        log.info("sysid %d landed and disarmed", self.sysid)
        out = []
        for text in (report.landed_text, report.disarm_text):
            if text:
                out.append(Outgoing(statustext(M.MAV_SEVERITY_INFO, text)))
        if report.restart_after_landing and self.mode.behaviour is _B.AUTO and not self.mission_complete:
            # ArduCopter still in AUTO after the landing disarm: the mission starts over,
            # waiting at its first item ("Mission: 1 Takeoff", MISSION_CURRENT seq 1 ACTIVE).
            self.current_seq = self._first_seq
            self.mission_complete = False
            self.mission_started = True
            out += self._item_started(self.current_seq)
        return out

    # ------------------------------------------------------------------ commands

    def _on_command_long(self, msg: Any, src: Source, now: float) -> list[Outgoing]:
        params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        return self._command(msg.command, params, msg.confirmation, src, now, None)

    def _on_command_int(self, msg: Any, src: Source, now: float) -> list[Outgoing]:
        # x/y carry degrees * 1e7 in the global frames this simulator flies in.
        params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.x / 1e7, msg.y / 1e7, msg.z)
        return self._command(msg.command, params, 0, src, now, msg.frame)

    def _command(
        self, command: int, params: tuple[float, ...], confirmation: int, src: Source, now: float, frame: int | None
    ) -> list[Outgoing]:
        # Compared by repr so that NaN ("unused") parameters compare equal.
        key = (src.sysid, src.compid, command, tuple(map(repr, params)))
        last = self._commands.get(key)
        if last is not None and confirmation > last.confirmation and now - last.wall_s < _REPEAT_WINDOW_S:
            # A retransmission (our ACK was lost): acknowledge again, do not act twice.
            self._commands[key] = _CommandRecord(confirmation, last.result, now)
            return [self._command_ack(command, last.result, src)]
        handler = self._commands_table.get(command)
        if handler is None:
            result, out = M.MAV_RESULT_UNSUPPORTED, []
        else:
            result, out = handler(params, src, frame)
        if len(self._commands) > 64:
            self._commands = {k: r for k, r in self._commands.items() if now - r.wall_s < _REPEAT_WINDOW_S}
        self._commands[key] = _CommandRecord(confirmation, result, now)
        # MESSAGE_INTERVAL is sent while the command is handled, before its ACK; the rest after it
        first = [o for o in out if o.msg.get_msgId() == M.MAVLINK_MSG_ID_MESSAGE_INTERVAL]
        rest = [o for o in out if o.msg.get_msgId() != M.MAVLINK_MSG_ID_MESSAGE_INTERVAL]
        return [*first, self._command_ack(command, result, src), *rest]

    def _command_ack(self, command: int, result: int, src: Source) -> Outgoing:
        return Outgoing(M.MAVLink_command_ack_message(command, result, 0, 0, src.sysid, src.compid), src.peer)

    def _refuse(self, result: int, text: str, severity: int = M.MAV_SEVERITY_WARNING) -> tuple[int, list[Outgoing]]:
        log.info("sysid %d: %s", self.sysid, text)
        return result, [Outgoing(statustext(severity, text))]

    def _info(self, text: str | None) -> list[Outgoing]:
        return [Outgoing(statustext(M.MAV_SEVERITY_INFO, text))] if text else []

    def _cmd_arm_disarm(self, p: tuple[float, ...], src: Source, frame: int | None) -> tuple[int, list[Outgoing]]:
        force = as_int(p[1]) == FORCE_ARM_MAGIC
        report = self.profile.reporting
        if p[0] >= 0.5:
            if self.armed:
                return M.MAV_RESULT_ACCEPTED, []
            why = self.not_ready_reason()
            if why is not None and not force:
                readiness = self.profile.readiness
                return self._refuse(readiness.refused_result, why, readiness.refused_severity)
            unarmable = report.unarmable.get(self.mode.behaviour)
            if unarmable is not None and not force:
                readiness = self.profile.readiness
                text = unarmable.format(mode=self.mode.name)
                return self._refuse(report.unarmable_result, text, readiness.refused_severity)
            refusal = None if force else self.arm_refusal()
            if refusal is not None:
                readiness = self.profile.readiness
                return self._refuse(readiness.refused_result, refusal, readiness.refused_severity)
            self.armed = True
            self._record_track()  # the track starts where the vehicle stood when armed
            self._start_behaviour()
            log.info("sysid %d armed", self.sysid)
            out = self._info(report.arm_text)
            if report.home_on_arm:
                out.insert(0, Outgoing(self._message(M.MAVLINK_MSG_ID_HOME_POSITION)))
            return M.MAV_RESULT_ACCEPTED, out
        if not self.armed:
            return M.MAV_RESULT_ACCEPTED, []
        if self.flying and not force:
            return self._refuse(M.MAV_RESULT_DENIED, "Disarm: vehicle is flying")
        self.armed = False
        self._runner = None
        self._task = Idle() if self.vehicle.landed else Land()
        return M.MAV_RESULT_ACCEPTED, self._info(report.disarm_text)

    def _cmd_set_mode(self, p: tuple[float, ...], src: Source, frame: int | None) -> tuple[int, list[Outgoing]]:
        if not as_int(p[0]) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return M.MAV_RESULT_UNSUPPORTED, []
        if self.profile.px4_mode_params:
            custom = (as_int(p[1]) & 0xFF) << 16 | (as_int(p[2]) & 0xFF) << 24
        else:
            custom = as_int(p[1], -1)
        return self._apply_custom_mode(custom)

    def _apply_custom_mode(self, custom: int) -> tuple[int, list[Outgoing]]:
        mode = self.mode_by_custom(custom)
        if mode is None:
            return self._refuse(self.profile.unknown_mode_result, self.profile.unknown_mode_text.format(mode=custom))
        result, why = self.set_mode(mode)
        if result != M.MAV_RESULT_ACCEPTED:
            return self._refuse(result, why)
        return result, []

    def _on_set_mode(self, msg: Any, src: Source, now: float) -> list[Outgoing]:
        # The SET_MODE message (MAVProxy's "mode" command); ArduPilot acknowledges it
        # with a COMMAND_ACK carrying the message id.
        if msg.target_system != self.sysid:
            return []
        if not msg.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return [self._command_ack(M.MAVLINK_MSG_ID_SET_MODE, M.MAV_RESULT_UNSUPPORTED, src)]
        result, out = self._apply_custom_mode(int(msg.custom_mode))
        return [self._command_ack(M.MAVLINK_MSG_ID_SET_MODE, result, src), *out]

    def _cmd_takeoff(self, p: tuple[float, ...], src: Source, frame: int | None) -> tuple[int, list[Outgoing]]:
        v = self.vehicle
        if not self.armed:
            if self.profile.takeoff_disarmed_text is None:
                return self.profile.takeoff_disarmed_result, []
            return self._refuse(self.profile.takeoff_disarmed_result, self.profile.takeoff_disarmed_text)
        if not v.landed:
            return self._refuse(M.MAV_RESULT_DENIED, "Takeoff: already flying")
        alt = p[6]
        if not math.isfinite(alt) or alt <= 0:
            up = v.limits.takeoff_alt_m
        elif self.profile.takeoff_alt_amsl:
            up = alt - self.frame.alt0_m  # PX4 takes an AMSL altitude
        else:
            up = alt
        if up < 1.0:
            return self._refuse(M.MAV_RESULT_DENIED, f"Takeoff: altitude {alt} too low")
        if up > MAX_ALT_M:
            return self._refuse(M.MAV_RESULT_DENIED, f"Takeoff: altitude {alt} out of range")
        self.mode = self._mode_for(_B.TAKEOFF)
        self._runner = None
        self._task = Takeoff(up)
        return M.MAV_RESULT_ACCEPTED, []

    def _cmd_mission_start(self, p: tuple[float, ...], src: Source, frame: int | None) -> tuple[int, list[Outgoing]]:
        report = self.profile.reporting
        if not self._flyable():
            result, text = report.mission_start_empty
            return (result, []) if text is None else self._refuse(result, text)
        current = [Outgoing(self._message(M.MAVLINK_MSG_ID_MISSION_CURRENT))] if report.current_on_change else []
        running = (
            report.mission_start_keeps_running
            and self._runner is not None
            and self.mode.behaviour is _B.AUTO
            and not self.mission_complete
        )
        if running:
            # ArduPilot starts or resumes the mission only when it is not running
            # already (start_or_resume); a second MISSION_START changes nothing.
            return M.MAV_RESULT_ACCEPTED, current
        first = as_int(p[0])
        if first == 0 and report.mission_start_resumes and not self.mission_complete:
            first = self.current_seq  # MIS_RESTART 0: resume where the mission was set
        self.mission_complete = False
        self.current_seq = first if first >= self._first_seq else self._first_seq
        if self.current_seq >= len(self.mission_items()):
            self.current_seq = self._first_seq
        self._enter(self._mode_for(_B.AUTO))
        return M.MAV_RESULT_ACCEPTED, current

    def _cmd_set_mission_current(self, p: tuple[float, ...], src: Source, frame: int | None) -> tuple[int, list[Outgoing]]:
        if not math.isfinite(p[0]):
            return M.MAV_RESULT_DENIED, []
        ok, out = self._set_current(as_int(p[0]))
        return (M.MAV_RESULT_ACCEPTED if ok else self.profile.set_current_bad_result), out

    def _cmd_change_speed(self, p: tuple[float, ...], src: Source, frame: int | None) -> tuple[int, list[Outgoing]]:
        ok = apply_speed_change(self.vehicle, p[0], p[1])
        return (M.MAV_RESULT_ACCEPTED if ok else M.MAV_RESULT_DENIED), []

    def _cmd_behaviour(self, behaviour: Behaviour) -> Callable[..., tuple[int, list[Outgoing]]]:
        def run(p: tuple[float, ...], src: Source, frame: int | None) -> tuple[int, list[Outgoing]]:
            if behaviour is _B.LAND and self.vehicle.landed:
                return M.MAV_RESULT_ACCEPTED, []
            result, why = self.set_mode(self._mode_for(behaviour))
            return (result, []) if not why else self._refuse(result, why)

        return run

    def _cmd_pause_continue(self, p: tuple[float, ...], src: Source, frame: int | None) -> tuple[int, list[Outgoing]]:
        behaviour = _B.AUTO if p[0] >= 0.5 else _B.LOITER
        result, why = self.set_mode(self._mode_for(behaviour))
        return (result, []) if not why else self._refuse(result, why)

    def _cmd_reposition(self, p: tuple[float, ...], src: Source, frame: int | None) -> tuple[int, list[Outgoing]]:
        v = self.vehicle
        if not self.armed or v.landed:
            return self._refuse(M.MAV_RESULT_DENIED, "Reposition: not flying")
        lat, lon, alt = p[4], p[5], p[6]
        if not (math.isfinite(lat) and math.isfinite(lon)):
            n, e = v.north_m, v.east_m
        elif abs(lat) > 90.0 or abs(lon) > 180.0:
            return self._refuse(M.MAV_RESULT_DENIED, f"Reposition: {lat}, {lon} is not a position")
        else:
            n, e = self.frame.geodetic2ne(lat, lon)
        up = v.up_m
        if math.isfinite(alt):
            amsl_long = frame is None and self.profile.long_position_amsl
            absolute = frame in (M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT) or amsl_long
            up = alt - self.frame.alt0_m if absolute else alt
            if not MIN_ALT_M <= up <= MAX_ALT_M:
                return self._refuse(M.MAV_RESULT_DENIED, f"Reposition: altitude {alt} out of range")
        self.mode = self._mode_for(_B.GUIDED)
        self._runner = None
        self._task = Hold(n, e, up)
        return M.MAV_RESULT_ACCEPTED, []

    def _cmd_request_message(self, p: tuple[float, ...], src: Source, frame: int | None) -> tuple[int, list[Outgoing]]:
        mid = as_int(p[0], -1)
        if mid == M.MAVLINK_MSG_ID_MESSAGE_INTERVAL:
            return self._cmd_get_message_interval((p[1],), src, frame)
        msg = self._message(mid)
        if msg is None:
            return self.profile.streams.unknown_request_result, []
        return M.MAV_RESULT_ACCEPTED, [Outgoing(msg, src.peer)]

    def _cmd_request_capabilities(self, p: tuple[float, ...], src: Source, frame: int | None) -> tuple[int, list[Outgoing]]:
        msg = self._message(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        return M.MAV_RESULT_ACCEPTED, [Outgoing(msg, src.peer)]

    def _cmd_get_home(self, p: tuple[float, ...], src: Source, frame: int | None) -> tuple[int, list[Outgoing]]:
        return M.MAV_RESULT_ACCEPTED, [Outgoing(self._message(M.MAVLINK_MSG_ID_HOME_POSITION), src.peer)]

    def _stream_for(self, mid: int) -> _Stream | None:
        return self._streams.get(mid) or self._wall_streams.get(mid)

    def _cmd_set_message_interval(self, p: tuple[float, ...], src: Source, frame: int | None) -> tuple[int, list[Outgoing]]:
        policy = self.profile.streams
        mid = as_int(p[0], -1)
        stream = self._stream_for(mid)
        if stream is None:
            text = policy.unknown_interval_text
            out = [Outgoing(statustext(M.MAV_SEVERITY_INFO, text.format(mid=mid)), src.peer)] if text else []
            return policy.unknown_interval_result, out
        interval_us = p[1]
        # MESSAGE_INTERVAL reports the interval as an int32 of microseconds.
        if not (math.isfinite(interval_us) and interval_us <= _INT32_MAX):
            return M.MAV_RESULT_DENIED, []
        if interval_us == -1:
            stream.interval_s = 0.0
        elif interval_us == 0:
            defaults = {**policy.defaults_s, **({M.MAVLINK_MSG_ID_HEARTBEAT: 1.0} | self._default_wall_streams())}
            stream.interval_s = defaults.get(mid, 0.0)
        elif interval_us > 0:
            stream.interval_s = interval_us / 1e6
        else:
            return policy.unknown_interval_result, []
        stream.next_sim_s = self.time_s
        return M.MAV_RESULT_ACCEPTED, [self._interval_message(mid, src)] if policy.interval_reply else []

    def _default_wall_streams(self) -> dict[int, float]:
        if self.profile.streams.mission_current_always:
            return {M.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0}
        return {}

    def _cmd_get_message_interval(self, p: tuple[float, ...], src: Source, frame: int | None) -> tuple[int, list[Outgoing]]:
        mid = as_int(p[0], -1)
        if self._stream_for(mid) is None and self._message(mid) is None:
            return M.MAV_RESULT_UNSUPPORTED, []
        return M.MAV_RESULT_ACCEPTED, [self._interval_message(mid, src)]

    def _interval_message(self, mid: int, src: Source) -> Outgoing:
        stream = self._stream_for(mid)
        interval_us = -1 if stream is None or stream.interval_s <= 0 else round(stream.interval_s * 1e6)
        return Outgoing(M.MAVLink_message_interval_message(mid, interval_us), src.peer)

    # ------------------------------------------------------------------ telemetry

    def _message(self, mid: int) -> Any | None:
        builder = _BUILDERS.get(mid)
        return None if builder is None else builder(self)

    def heartbeat(self) -> Any:
        report = self.profile.reporting
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | report.base_mode[self.mode.behaviour]
        if self.armed:
            base |= M.MAV_MODE_FLAG_SAFETY_ARMED
        if self.booting(self.profile.readiness.boot_s):
            status = M.MAV_STATE_BOOT
        elif self.armed and (self.flying or not report.active_when_airborne):
            status = M.MAV_STATE_ACTIVE
        elif self.armed or self.has_position or report.active_when_airborne:
            status = M.MAV_STATE_STANDBY
        else:
            status = M.MAV_STATE_BOOT
        mav_type = M.MAV_TYPE_FIXED_WING if self.vehicle.is_plane else M.MAV_TYPE_QUADROTOR
        return M.MAVLink_heartbeat_message(mav_type, self.profile.autopilot, base, self.mode.custom_mode, status, 3)

    def mission_current(self) -> Any:
        report = self.profile.reporting
        stored = self.missions.stored(MissionType.MISSION)
        total = len(stored) if stored else (0 if report.empty_total_zero else _UINT16_MAX)
        seq = self.current_seq if stored or not report.empty_total_zero else 0
        # AP_Mission runs in AUTO whether the vehicle is armed or not
        runs_disarmed = report.restart_after_landing
        if not stored:
            state = M.MISSION_STATE_NO_MISSION
        elif self.mission_complete:
            state = M.MISSION_STATE_COMPLETE
        elif not self.mission_started or (not report.mission_state_paused and self.mode.behaviour is not _B.AUTO):
            state = M.MISSION_STATE_NOT_STARTED
        elif self.mode.behaviour is _B.AUTO and (self.armed or runs_disarmed):
            state = M.MISSION_STATE_ACTIVE
        else:
            state = M.MISSION_STATE_PAUSED
        mission_mode = 1 if self.mode.behaviour is _B.AUTO else report.mission_mode_other
        ids = self.missions.opaque_id
        return MissionCurrentMessage(
            seq, total, state, mission_mode, ids(MissionType.MISSION), ids(MissionType.FENCE), ids(MissionType.RALLY)
        )

    def _time_boot_ms(self) -> int:
        return int(self.time_s * 1000) & 0xFFFFFFFF

    def global_position_int(self) -> Any:
        v = self.vehicle
        lat, lon = v.position_deg
        hdg = round(math.degrees(v.heading_rad) * 100) % 36000
        return M.MAVLink_global_position_int_message(
            self._time_boot_ms(),
            round(lat * 1e7),
            round(lon * 1e7),
            round(v.alt_amsl_m * 1000),
            round(v.up_m * 1000),
            round(v.vn_m_s * 100),
            round(v.ve_m_s * 100),
            round(-v.vu_m_s * 100),
            hdg,
        )

    def gps_raw_int(self) -> Any:
        v = self.vehicle
        lat, lon = v.position_deg
        fix = M.GPS_FIX_TYPE_3D_FIX if self.has_position else M.GPS_FIX_TYPE_NO_FIX
        cog = round(math.degrees(math.atan2(v.ve_m_s, v.vn_m_s)) * 100) % 36000
        return M.MAVLink_gps_raw_int_message(
            int(self.time_s * 1e6),
            fix,
            round(lat * 1e7),
            round(lon * 1e7),
            round(v.alt_amsl_m * 1000),
            70,
            120,
            round(v.ground_speed_m_s * 100),
            cog,
            12 if self.has_position else 0,
        )

    def attitude(self) -> Any:
        v = self.vehicle
        pitch = math.atan2(v.vu_m_s, max(v.ground_speed_m_s, 1.0)) if v.is_plane else 0.0
        return M.MAVLink_attitude_message(self._time_boot_ms(), v.roll_rad, pitch, v.heading_rad, 0.0, 0.0, 0.0)

    def vfr_hud(self) -> Any:
        v = self.vehicle
        throttle = 0 if not self.armed else (50 if self.flying else 10)
        return M.MAVLink_vfr_hud_message(
            v.ground_speed_m_s, v.ground_speed_m_s, round(math.degrees(v.heading_rad)) % 360, throttle, v.alt_amsl_m, v.vu_m_s
        )

    def sys_status(self) -> Any:
        # A battery that drains with flight time keeps ground stations' displays honest.
        remaining = max(5, 100 - int(self.time_s / 60))
        voltage_mv = 12600 - 20 * (100 - remaining)
        return M.MAVLink_sys_status_message(
            _SENSORS, _SENSORS, _SENSORS, 150, voltage_mv, 1500 if self.flying else 100, remaining, 0, 0, 0, 0, 0, 0
        )

    def _taking_off(self) -> bool:
        """A takeoff is being flown: AUTO's NAV_TAKEOFF, or a TAKEOFF command's climb."""
        if self._runner is not None and self.mode.behaviour is _B.AUTO:
            return isinstance(self._runner.task, Takeoff)
        return isinstance(self._task, Takeoff)

    def extended_sys_state(self) -> Any:
        v = self.vehicle
        if v.landed:
            landed = M.MAV_LANDED_STATE_ON_GROUND
        elif (not v.is_plane and self._taking_off()) or (v.vu_m_s > 0.5 and v.up_m < 5):
            # ArduCopter's landed_state: TAKEOFF while its mode is taking off (is_taking_off),
            # from the moment it leaves the ground, however slowly it climbs then.
            landed = M.MAV_LANDED_STATE_TAKEOFF
        elif self.mode.behaviour is _B.LAND or (v.vu_m_s < -0.3 and v.up_m < 5):
            landed = M.MAV_LANDED_STATE_LANDING
        else:
            landed = M.MAV_LANDED_STATE_IN_AIR
        vtol = M.MAV_VTOL_STATE_FW if v.is_plane else M.MAV_VTOL_STATE_MC
        return M.MAVLink_extended_sys_state_message(vtol, landed)

    def home_position(self) -> Any:
        lat, lon, alt = self.config.home
        return M.MAVLink_home_position_message(
            round(lat * 1e7),
            round(lon * 1e7),
            round(alt * 1000),
            0.0,
            0.0,
            0.0,
            [1.0, 0.0, 0.0, 0.0],
            0.0,
            0.0,
            0.0,
            int(self.time_s * 1e6),
        )

    def autopilot_version(self) -> Any:
        major, minor, patch = self.profile.sw_version
        version = (major << 24) | (minor << 16) | (patch << 8) | 255  # 255: official release
        capabilities = CAPABILITIES | self.profile.param_policy.capabilities
        return M.MAVLink_autopilot_version_message(capabilities, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, self.sysid)

    def _home_item(self) -> MissionItem | None:
        """Home as seq 0 of a download; None (0, 0, 0 on the wire) until the EKF is ready."""
        if not self.has_position:
            return None
        lat, lon, alt = self.config.home
        return MissionItem(
            0,
            M.MAV_FRAME_GLOBAL,
            M.MAV_CMD_NAV_WAYPOINT,
            0,
            1,
            0.0,
            0.0,
            0.0,
            0.0,
            round(lat * 1e7),
            round(lon * 1e7),
            to_float32(alt),
        )

    # ------------------------------------------------------------------ records

    def _record_track(self) -> None:
        self._next_track_s = self.time_s + self.config.track_interval_s
        if len(self.track) < self.config.max_track_points:
            self.track.append(self.position())

    def _build_zones(self) -> tuple[_Zone, ...]:
        items = self.missions.stored(MissionType.FENCE)
        zones: list[_Zone] = []
        i = 0
        while i < len(items):
            item = items[i]
            if item.command in POLYGON_COMMANDS:
                n = as_int(item.param1)
                poly = tuple(self.frame.geodetic2ne(it.x / 1e7, it.y / 1e7) for it in items[i : i + n])
                inclusion = item.command == M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
                zones.append(_Zone(len(zones), inclusion, polygon=poly))
                i += n
                continue
            if item.command in CIRCLE_COMMANDS:
                center = self.frame.geodetic2ne(item.x / 1e7, item.y / 1e7)
                inclusion = item.command == M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
                zones.append(_Zone(len(zones), inclusion, center=center, radius_m=item.param1))
            i += 1
        return tuple(zones)

    def _check_fence(self) -> list[Outgoing]:
        v = self.vehicle
        out: list[Outgoing] = []
        for zone in self._zones:
            inside = zone.contains(v.north_m, v.east_m)
            was_inside = self._inside.get(zone.index, not zone.inclusion)
            self._inside[zone.index] = inside
            breach = (inside and not was_inside) if not zone.inclusion else (was_inside and not inside)
            if not breach:
                continue
            kind = "inclusion" if zone.inclusion else "exclusion"
            what = "left" if zone.inclusion else "entered"
            lat, lon = v.position_deg
            desc = f"Fence breach: {what} {kind} zone {zone.index}"
            self.fence_breaches.append(FenceBreach(self.time_s, lat, lon, v.up_m, zone.index, desc))
            self._record_track()
            log.warning("sysid %d: %s", self.sysid, desc)
            out.append(Outgoing(statustext(M.MAV_SEVERITY_CRITICAL, desc)))
        return out


_BUILDERS = {
    M.MAVLINK_MSG_ID_HEARTBEAT: Autopilot.heartbeat,
    M.MAVLINK_MSG_ID_MISSION_CURRENT: Autopilot.mission_current,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: Autopilot.global_position_int,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: Autopilot.gps_raw_int,
    M.MAVLINK_MSG_ID_ATTITUDE: Autopilot.attitude,
    M.MAVLINK_MSG_ID_VFR_HUD: Autopilot.vfr_hud,
    M.MAVLINK_MSG_ID_SYS_STATUS: Autopilot.sys_status,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: Autopilot.extended_sys_state,
    M.MAVLINK_MSG_ID_HOME_POSITION: Autopilot.home_position,
    M.MAVLINK_MSG_ID_AUTOPILOT_VERSION: Autopilot.autopilot_version,
}
# what SET_MESSAGE_INTERVAL / REQUEST_DATA_STREAM can start (the heartbeat has its own clock)
_STREAMABLE = tuple(mid for mid in _BUILDERS if mid not in (M.MAVLINK_MSG_ID_HEARTBEAT, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION))
