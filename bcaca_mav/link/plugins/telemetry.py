"""What the vehicle on the link says: the telemetry the flight monitor reads (asked
for per message, then per data stream), the flight followed from arm() to the
landing, where the vehicle and its home are, its pre-arm reasons, and the last
message of each type.

Not to be confused with bcaca_mav.link.telemetry, which holds what to ask each
firmware for (TelemetryProfile); this plugin asks for it and follows the answers.
"""

from __future__ import annotations

import logging
import math
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from bcaca_mav.errors import LinkError
from bcaca_mav.link.monitor import FlightEvent, FlightReport, FlightTracker, StatusText
from bcaca_mav.link.plugins.action import ARM_RETRY_S
from bcaca_mav.link.telemetry import TelemetryProfile
from bcaca_mav.mission.items import Mission, MissionItem, MissionType

log = logging.getLogger(__name__)

#: After the disarm, how long monitor() still listens for the vehicle's landed state
#: and its last words ("Disarming motors" can come after the disarmed heartbeat).
LANDED_SETTLE_S = 1.5
# A stream request the vehicle does not answer is not worth the full command
# timeout: the monitor then falls back to REQUEST_DATA_STREAM.
_STREAM_COMMAND = {"timeout_s": 0.5, "retries": 1}


@dataclass(frozen=True)
class TelemetryRequest:
    """What the vehicle was asked to stream for the flight monitor, and how it answered."""

    accepted: tuple[str, ...]  # SET_MESSAGE_INTERVAL accepted for these messages
    refused: tuple[str, ...]  # refused or not answered
    data_streams: tuple[int, ...]  # MAV_DATA_STREAM ids then asked for with REQUEST_DATA_STREAM


@dataclass(frozen=True)
class VehicleWhere:
    """Where the vehicle stands (GLOBAL_POSITION_INT: alt_m above mean sea level) and
    its home (HOME_POSITION), the point its relative altitudes refer to."""

    lat_deg: float
    lon_deg: float
    alt_m: float
    heading_deg: float | None
    home_lat_deg: float
    home_lon_deg: float
    home_alt_m: float


class _Reasons(Protocol):
    def note_reason(self, text: str) -> None: ...


class _Items(Protocol):
    def items_for_vehicle(self, mission: Mission) -> dict[MissionType, tuple[MissionItem, ...]]: ...


class _Loop(Protocol):
    target_system: int
    target_component: int
    telemetry_profile: TelemetryProfile
    texts: deque
    action: _Reasons
    mission_raw: _Items

    @property
    def armed(self) -> bool: ...

    def command_result(self, command: int, params: Sequence[float] = (), *, timeout_s: float = 1.0,
                       retries: int = 3) -> str: ...

    def _send_all(self, msgs) -> None: ...

    def _pump(self, duration_s: float) -> None: ...

    def _pump_once(self, timeout_s: float) -> None: ...


class Telemetry:
    """The vehicle's messages over one Bridge's link, as the flight monitor and the
    checks before a flight read them."""

    def __init__(self, loop: _Loop) -> None:
        self._loop = loop
        self.requested: TelemetryRequest | None = None  # set by request_telemetry()
        self._latest: dict[str, object] = {}
        # From arm() to the end of monitor(): the flight's messages become events,
        # handed to the listener, or kept until monitor() has one.
        self.tracker: FlightTracker | None = None
        self._listener: Callable[[FlightEvent], None] | None = None
        self._pending: deque = deque(maxlen=10_000)  # arm() without monitor() must not grow forever

    def observe(self, msg, kind: str) -> None:
        """A message from the target system: the latest of its kind, and the flight's
        events while one is followed."""
        self._latest[kind] = msg
        if self.tracker is not None and kind in FlightTracker.KINDS:
            self._dispatch(self.tracker.feed(msg))

    def request_telemetry(self) -> TelemetryRequest:
        """Ask the vehicle for what the flight monitor reads (see bcaca_mav.link.telemetry):
        SET_MESSAGE_INTERVAL per message, then REQUEST_DATA_STREAM for the streams that
        hold a refused one, where the firmware has them. arm() does this unless done."""
        profile = self._loop.telemetry_profile
        accepted: list[str] = []
        refused: set[int] = set()
        answered = False
        for row in profile.intervals:
            result = self._loop.command_result(
                mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, (row.message_id, row.interval_s * 1e6), **_STREAM_COMMAND
            )
            if result == "TIMEOUT" and not answered:
                # No answer to the first request: the vehicle does not know the command.
                refused = {r.message_id for r in profile.intervals}
                accepted.clear()
                break
            answered = True
            if result == "ACCEPTED":
                accepted.append(row.name)
            else:
                refused.add(row.message_id)
        streams = profile.data_stream_rates_hz(refused) if profile.data_streams else {}
        for stream_id, rate_hz in streams.items():
            self._loop._send_all(
                [
                    mavlink.MAVLink_request_data_stream_message(
                        self._loop.target_system, self._loop.target_component, stream_id, max(1, math.ceil(rate_hz)), 1
                    )
                ]
            )
        self.requested = TelemetryRequest(
            accepted=tuple(accepted),
            refused=tuple(r.name for r in profile.intervals if r.message_id in refused),
            data_streams=tuple(streams),
        )
        log.info(
            "telemetry: intervals accepted for %s; refused for %s; data streams %s",
            ", ".join(self.requested.accepted) or "none",
            ", ".join(self.requested.refused) or "none",
            ", ".join(map(str, self.requested.data_streams)) or "none",
        )
        return self.requested

    def where(self, timeout_s: float = 30.0) -> VehicleWhere:
        """Where the vehicle stands and where its home is, once it knows (ArduPilot has
        neither before its EKF has a position): GLOBAL_POSITION_INT and HOME_POSITION
        (asked for with MAV_CMD_REQUEST_MESSAGE), waited for up to ``timeout_s``."""
        if self.requested is None:
            self.request_telemetry()
        deadline = time.monotonic() + timeout_s
        asked = 0.0
        while True:
            pos, home = self.latest("GLOBAL_POSITION_INT"), self.latest("HOME_POSITION")
            if pos is not None and home is not None and (pos.lat or pos.lon) and (home.latitude or home.longitude):
                heading = None if pos.hdg == 65535 else pos.hdg / 100.0
                return VehicleWhere(lat_deg=pos.lat / 1e7, lon_deg=pos.lon / 1e7, alt_m=pos.alt / 1000.0,
                                    heading_deg=heading, home_lat_deg=home.latitude / 1e7,
                                    home_lon_deg=home.longitude / 1e7, home_alt_m=home.altitude / 1000.0)
            now = time.monotonic()
            if now >= deadline:
                have = "a position but no home" if pos is not None and (pos.lat or pos.lon) else "no position"
                raise LinkError(f"the vehicle reported {have} within {timeout_s:g} s; is its GPS or EKF ready?")
            if now - asked >= ARM_RETRY_S and home is None:
                asked = now
                self._loop._send_all([mavlink.MAVLink_command_long_message(
                    self._loop.target_system, self._loop.target_component, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                    mavlink.MAVLINK_MSG_ID_HOME_POSITION, 0, 0, 0, 0, 0, 0)])
            self._loop._pump_once(min(0.2, max(0.0, deadline - now)))

    def prearm_reasons(self, listen_s: float = 1.5) -> tuple[bool | None, tuple[str, ...]]:
        """Whether the vehicle's own pre-arm checks pass (SYS_STATUS's PREARM_CHECK
        health bit, None where it does not say) and its reasons: MAV_CMD_RUN_PREARM_CHECKS
        makes ArduPilot report them as "PreArm: ..." STATUSTEXTs."""
        first = len(self._loop.texts)
        self._loop.command_result(mavlink.MAV_CMD_RUN_PREARM_CHECKS, (), timeout_s=0.5, retries=2)
        self._loop._pump(listen_s)
        reasons = tuple(dict.fromkeys(t.text for t in list(self._loop.texts)[first:] if t.is_arming_check))
        status = self.latest("SYS_STATUS")
        bit = mavlink.MAV_SYS_STATUS_PREARM_CHECK
        passing = None
        if status is not None and status.onboard_control_sensors_present & bit:
            passing = bool(status.onboard_control_sensors_health & bit)
        return passing, reasons

    def monitor(
        self,
        *,
        timeout_s: float = 600.0,
        on_event: Callable[[FlightEvent], None] | None = None,
        mission: Mission | None = None,
    ) -> FlightReport:
        """Follow the flight (positions, MISSION_CURRENT, MISSION_ITEM_REACHED, the
        vehicle's landed state, STATUSTEXT, fence breaches) until the vehicle
        disarms after flying, or ``timeout_s`` passes.

        Messages are followed from arm() on, so a flight that went on (or even
        ended) while arm(), set_mode() or start_mission() waited is reported in
        full. ``mission``: what was uploaded, so that completion is judged against
        its last item (else against MISSION_CURRENT.total)."""
        tracker = self.tracker if self.tracker is not None else self.track(on_event)
        self._listener = on_event
        if mission is not None:
            tracker.last_seq = len(self._loop.mission_raw.items_for_vehicle(mission)[MissionType.MISSION]) - 1
        deadline = time.monotonic() + timeout_s
        timed_out = False
        try:
            self._deliver_pending()
            while not tracker.ended:
                left = deadline - time.monotonic()
                if left <= 0:
                    timed_out = True
                    break
                self._loop._pump_once(min(0.2, left))
            # The disarm can come a moment before the vehicle says it is on the ground,
            # and its STATUSTEXT about it a moment after: listen until the next heartbeat.
            settle_end = min(deadline, time.monotonic() + LANDED_SETTLE_S)
            while (
                tracker.ended
                and (not tracker.landed or tracker.heartbeats_after_end == 0)
                and time.monotonic() < settle_end
            ):
                self._loop._pump_once(min(0.2, settle_end - time.monotonic()))
        finally:
            self.tracker, self._listener = None, None
            self._pending.clear()
        return tracker.report(timed_out)

    def track(self, on_event: Callable[[FlightEvent], None] | None) -> FlightTracker:
        """Follow a flight from now on (arm() does): its events go to ``on_event``, or
        are kept until monitor() has a listener."""
        self.tracker = FlightTracker(self._loop.target_component, self._loop.armed, self._loop.telemetry_profile)
        self._listener = on_event
        self._pending.clear()
        state = self.latest("EXTENDED_SYS_STATE")
        if state is not None:
            self.tracker.feed(state)  # where the vehicle stands before it arms
        return self.tracker

    def _deliver_pending(self) -> None:
        while self._pending and self._listener is not None:
            self._listener(self._pending.popleft())

    def _dispatch(self, events: list[FlightEvent]) -> None:
        for event in events:
            if isinstance(event, StatusText):
                log.info("vehicle: %s", event.text)
                if event.is_arming_check:
                    self._loop.action.note_reason(event.text)
            if self._listener is not None:
                self._listener(event)
            else:
                self._pending.append(event)

    def latest(self, msg_type: str):
        """The last message of that type from the target system, or None."""
        return self._latest.get(msg_type)
