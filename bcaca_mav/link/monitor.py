"""Following a flight: the vehicle's messages, in the order received, become
events and a FlightReport. No socket and no clock: time is the vehicle's own
(``time_boot_ms``), so a simulator running faster than real time reports the
flight's time, not the wall's.

What ArduCopter 4.8.0-dev SITL sends during a mission that ends in LAND (seen on
the wire; the bundled simulator says the same things in places):

- EXTENDED_SYS_STATE.landed_state: ON_GROUND, then TAKEOFF / IN_AIR / LANDING,
  then ON_GROUND once it has touched down (only when asked for: it is in no
  ArduCopter stream). HEARTBEAT.system_status is STANDBY while on the ground,
  armed or not, and ACTIVE in the air (Copter::send_heartbeat: land_complete).
- MISSION_CURRENT seq/total, total leaving out home (the last item has
  seq == total), mission_state ACTIVE all along: it does not say COMPLETE after a
  LAND item. After the disarm the mission is reset to item 1.
- MISSION_ITEM_REACHED for each item but the last: a LAND item ends by landing
  and disarming. 65535 means "none yet".
- STATUSTEXT "Mission: N Land", "Reached command #N", "Disarming motors".

So a mission counts as completed when its last item was reached, or the vehicle
said mission_state COMPLETE, or it landed (by its own landed state) with the
last item current and still in the mission's flight mode. Landed comes from
EXTENDED_SYS_STATE, else from HEARTBEAT.system_status where the firmware's
profile says STANDBY means on the ground; being disarmed is not being landed.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from bcaca_mav.link.telemetry import TelemetryProfile

_SAFETY_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
_NO_ITEM = 0xFFFF
_STATUSTEXT_CHUNK = 50
_FENCE_BREACH_TEXT = re.compile(r"fence\s+breach(?!.*\bclear)", re.IGNORECASE)
_LANDED_STATE_NAMES = {
    mavlink.MAV_LANDED_STATE_ON_GROUND: "on the ground",
    mavlink.MAV_LANDED_STATE_IN_AIR: "in the air",
    mavlink.MAV_LANDED_STATE_TAKEOFF: "taking off",
    mavlink.MAV_LANDED_STATE_LANDING: "landing",
}
#: Kept at most, so that a chatty vehicle cannot grow a report without bound.
MAX_STATUS_TEXTS = 500


@dataclass(frozen=True)
class MissionCurrent:
    seq: int
    total: int


@dataclass(frozen=True)
class ItemReached:
    seq: int


@dataclass(frozen=True)
class Position:
    lat_deg: float
    lon_deg: float
    relative_alt_m: float
    distance_m: float  # flown since monitoring started
    elapsed_s: float  # vehicle clock, since take-off (or arming, before it)


@dataclass(frozen=True)
class StatusText:
    """A STATUSTEXT from the vehicle ("PreArm: ...", "Mission: 3 WP", ...)."""

    severity: int
    text: str

    @property
    def severity_name(self) -> str:
        entry = mavlink.enums["MAV_SEVERITY"].get(self.severity)
        return entry.name.removeprefix("MAV_SEVERITY_").lower() if entry is not None else str(self.severity)

    @property
    def is_arming_check(self) -> bool:
        """A reason the vehicle gives for refusing to arm or to change mode (ArduPilot:
        "PreArm: ...", "Arm: ...", "Mode change ..."; PX4: "Preflight Fail: ...")."""
        return self.text.startswith(("PreArm:", "Arm:", "Mode change", "Preflight Fail", "Preflight fail"))


@dataclass(frozen=True)
class FenceBreach:
    description: str


@dataclass(frozen=True)
class LandedState:
    state: str  # "on the ground", "taking off", "in the air", "landing"
    source: str  # the message that said so


FlightEvent = MissionCurrent | ItemReached | Position | StatusText | FenceBreach | LandedState


@dataclass(frozen=True)
class FlightReport:
    """A followed flight. Times are the vehicle's clock (seconds since its boot)."""

    waypoints_reached: tuple[int, ...]
    flight_time_s: float | None  # airborne time, vehicle clock; None when the vehicle sent no clock
    track: tuple[tuple[float, float, float], ...]  # (lat_deg, lon_deg, relative_alt_m)
    distance_m: float
    mission_completed: bool
    landed: bool  # the vehicle's own landed state said so, after it had been in the air
    disarmed: bool
    timed_out: bool
    track_times_s: tuple[float, ...] = ()  # vehicle clock of each track point
    completed_by: str = ""  # what showed completion ("" when not completed)
    landed_by: str = ""  # the message that showed the landing ("" when not landed)
    takeoff_s: float | None = None
    landing_s: float | None = None
    status_texts: tuple[StatusText, ...] = ()
    fence_breaches: tuple[str, ...] = ()

    @property
    def largest_track_gap_s(self) -> float | None:
        """The longest stretch of the flight (vehicle clock) with no position sample,
        counting from take-off to the first sample and from the last one to the
        landing; None with no position at all."""
        times = self.track_times_s
        if not times:
            return None
        start = self.takeoff_s if self.takeoff_s is not None else times[0]
        end = self.landing_s if self.landing_s is not None else times[-1]
        inside = [t for t in times if start <= t <= end]
        edges = [start, *inside, end]
        return max((b - a for a, b in zip(edges, edges[1:])), default=0.0)


class FlightTracker:
    """Turns flight messages, in the order received, into events and a FlightReport.

    ``last_seq``: the seq of the mission's last item, when the caller knows what
    it uploaded; else MISSION_CURRENT.total says (read as the profile says).
    ``mission_mode``: HEARTBEAT.custom_mode of the mission's flight mode, once known.
    """

    KINDS = frozenset(
        {
            "MISSION_CURRENT",
            "MISSION_ITEM_REACHED",
            "GLOBAL_POSITION_INT",
            "HEARTBEAT",
            "EXTENDED_SYS_STATE",
            "STATUSTEXT",
            "FENCE_STATUS",
        }
    )

    def __init__(self, component: int, armed: bool, profile: TelemetryProfile) -> None:
        self.component = component
        self.profile = profile
        self.armed = armed
        self.flew = armed
        self.ended = False
        self.heartbeats_after_end = 0  # the vehicle's last words come before the next one
        self.last_seq: int | None = None
        self.mission_mode: int | None = None
        self.reached: list[int] = []
        self.track: list[tuple[float, float, float]] = []
        self.track_times: list[float] = []
        self.distance_m = 0.0
        self.total = 0
        self.current: int | None = None
        self.mode: int | None = None
        self.boot_s: float | None = None  # the vehicle's clock, from the last message that carried it
        self.armed_s: float | None = None
        self.takeoff_s: float | None = None
        self.landing_s: float | None = None
        self.airborne = False
        self.landed_by = ""
        self._landed_state_known = False  # EXTENDED_SYS_STATE seen: it outranks the heartbeat
        self._mission_active = False
        self._complete_state = False
        self._at_landing: tuple[int | None, int | None] | None = None  # (current seq, mode) at touch-down
        # Position-only estimate, for a vehicle that says nothing about landing.
        self._moving_first_s: float | None = None
        self._moving_last_s: float | None = None
        self._chunks: dict[int, list[str]] = {}
        self.status_texts: list[StatusText] = []
        self.fence_breaches: list[str] = []
        self._fence_count: int | None = None

    # -- input -------------------------------------------------------------------

    def feed(self, msg) -> list[FlightEvent]:
        handler = getattr(self, "_on_" + msg.get_type().lower(), None)
        return [] if handler is None else handler(msg)

    def _on_heartbeat(self, msg) -> list[FlightEvent]:
        if msg.get_srcComponent() != self.component:
            return []
        events: list[FlightEvent] = []
        self.mode = msg.custom_mode
        armed = bool(msg.base_mode & _SAFETY_ARMED)
        if armed and not self.flew:
            self.flew, self.armed_s = True, self.boot_s
        if self.profile.standby_means_on_ground and not self._landed_state_known and self.flew:
            if msg.system_status in (mavlink.MAV_STATE_STANDBY, mavlink.MAV_STATE_ACTIVE):
                on_ground = msg.system_status == mavlink.MAV_STATE_STANDBY
                events += self._ground(on_ground, "on the ground" if on_ground else "in the air", "HEARTBEAT system_status")
        self.armed = armed
        if self.ended:
            self.heartbeats_after_end += 1
        elif self.flew and not armed:
            self.ended = True
        return events

    def _on_extended_sys_state(self, msg) -> list[FlightEvent]:
        name = _LANDED_STATE_NAMES.get(msg.landed_state)
        if name is None:
            return []
        on_ground = msg.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND
        if not self._landed_state_known and self.airborne and not self.landed_by and on_ground:
            # The heartbeat's guess (armed on the ground looks ACTIVE on some
            # vehicles) is overruled by the first real landed state.
            self.airborne, self.takeoff_s = False, None
        self._landed_state_known = True
        if not self.flew:
            return []
        return self._ground(on_ground, name, "EXTENDED_SYS_STATE")

    def _ground(self, on_ground: bool, name: str, source: str) -> list[FlightEvent]:
        if not on_ground and not self.airborne:
            self.airborne = True
            if self.takeoff_s is None:
                self.takeoff_s = self.boot_s
            self.landing_s, self.landed_by, self._at_landing = None, "", None
            return [LandedState(name, source)]
        if on_ground and self.airborne:
            self.airborne = False
            self.landing_s, self.landed_by = self.boot_s, source
            self._at_landing = (self.current, self.mode)
            return [LandedState(name, source)]
        return []

    def _on_global_position_int(self, msg) -> list[FlightEvent]:
        point = (msg.lat / 1e7, msg.lon / 1e7, msg.relative_alt / 1000.0)
        self.boot_s = msg.time_boot_ms / 1000.0
        # The track is the flight's: from the arming on, and only real positions
        # (ArduPilot sends latitude = longitude = 0 until its EKF has an origin).
        if not self.flew or (msg.lat == 0 and msg.lon == 0):
            return []
        if self.flew and self.armed_s is None:
            self.armed_s = self.boot_s
        if self.airborne and self.takeoff_s is None:
            self.takeoff_s = self.boot_s  # took off before the first message with a clock
        if self.flew and (point[2] > 0.5 or math.hypot(msg.vx, msg.vy, msg.vz) > 10):  # cm/s
            if self._moving_first_s is None:
                self._moving_first_s = self.boot_s
            self._moving_last_s = self.boot_s
        if self.track:
            self.distance_m += _distance_m(self.track[-1], point)
        self.track.append(point)
        self.track_times.append(self.boot_s)
        since = next((t for t in (self.takeoff_s, self.armed_s) if t is not None), self.boot_s)
        return [Position(*point, self.distance_m, self.boot_s - since)]

    def _on_mission_current(self, msg) -> list[FlightEvent]:
        self.total = msg.total
        state = getattr(msg, "mission_state", mavlink.MISSION_STATE_UNKNOWN)
        if state == mavlink.MISSION_STATE_ACTIVE and self.flew:
            self._mission_active = True
        if state == mavlink.MISSION_STATE_COMPLETE and self._mission_active:
            self._complete_state = True
        if msg.seq == self.current:
            return []
        self.current = msg.seq
        return [MissionCurrent(msg.seq, msg.total)]

    def _on_mission_item_reached(self, msg) -> list[FlightEvent]:
        if msg.seq == _NO_ITEM or msg.seq in self.reached:
            return []  # PX4 repeats each one for some ten seconds
        self.reached.append(msg.seq)
        return [ItemReached(msg.seq)]

    def _on_statustext(self, msg) -> list[FlightEvent]:
        text = _text(msg.text)
        chunk_id = getattr(msg, "id", 0)
        if chunk_id:
            parts = self._chunks.setdefault(chunk_id, [])
            parts.append(text)
            if len(text) >= _STATUSTEXT_CHUNK and len(parts) < 20:
                return []  # more chunks follow
            text = "".join(self._chunks.pop(chunk_id))
        status = StatusText(msg.severity, text)
        if len(self.status_texts) < MAX_STATUS_TEXTS:
            self.status_texts.append(status)
        events: list[FlightEvent] = [status]
        if self.flew and _FENCE_BREACH_TEXT.search(text):
            self.fence_breaches.append(text)
            events.append(FenceBreach(text))
        return events

    def _on_fence_status(self, msg) -> list[FlightEvent]:
        before, self._fence_count = self._fence_count, msg.breach_count
        # breach_count counts from boot: only a rise during this flight is a breach
        # of it (or a breach under way when the first FENCE_STATUS comes).
        new = msg.breach_count > before if before is not None else bool(msg.breach_status)
        if not (self.flew and new):
            return []
        what = f"FENCE_STATUS: breach {msg.breach_count} (type {msg.breach_type})"
        self.fence_breaches.append(what)
        return [FenceBreach(what)]

    # -- output ------------------------------------------------------------------

    @property
    def landed(self) -> bool:
        return bool(self.landed_by) and not self.airborne

    def completed_by(self) -> str:
        last = self.last_seq
        if last is None and 0 < self.total < _NO_ITEM:
            last = self.total if self.profile.total_excludes_home else self.total - 1
        if last is not None and last in self.reached:
            return "MISSION_ITEM_REACHED of the last item"
        if self._complete_state:
            return "MISSION_CURRENT mission_state COMPLETE"
        if self.landed and last is not None and self._at_landing is not None:
            seq, mode = self._at_landing
            if seq == last and (self.mission_mode is None or mode == self.mission_mode):
                return "landed with the last item current"
        return ""

    def report(self, timed_out: bool) -> FlightReport:
        if self.takeoff_s is not None:
            end = self.landing_s if self.landed else self.boot_s
            flight_time_s = None if end is None else max(0.0, end - self.takeoff_s)
        elif self._moving_first_s is not None and self._moving_last_s is not None:
            flight_time_s = self._moving_last_s - self._moving_first_s
        else:
            flight_time_s = None if self.boot_s is None else 0.0
        completed_by = self.completed_by()
        return FlightReport(
            waypoints_reached=tuple(self.reached),
            flight_time_s=flight_time_s,
            track=tuple(self.track),
            distance_m=self.distance_m,
            mission_completed=bool(completed_by),
            landed=self.landed,
            disarmed=not self.armed,
            timed_out=timed_out,
            track_times_s=tuple(self.track_times),
            completed_by=completed_by,
            landed_by=self.landed_by if self.landed else "",
            takeoff_s=self.takeoff_s,
            landing_s=self.landing_s if self.landed else None,
            status_texts=tuple(self.status_texts),
            fence_breaches=tuple(self.fence_breaches),
        )


def _text(raw) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return raw.split("\x00", 1)[0]


def _distance_m(a: tuple[float, float, float], b: tuple[float, float, float]) -> float:
    """Equirectangular distance: plenty for consecutive positions a second apart."""
    lat = math.radians((a[0] + b[0]) / 2)
    dx = math.radians(b[1] - a[1]) * math.cos(lat) * 6371008.8
    dy = math.radians(b[0] - a[0]) * 6371008.8
    return math.hypot(dx, dy, b[2] - a[2])


__all__ = [
    "FenceBreach",
    "FlightEvent",
    "FlightReport",
    "FlightTracker",
    "ItemReached",
    "LandedState",
    "MissionCurrent",
    "Position",
    "StatusText",
]
