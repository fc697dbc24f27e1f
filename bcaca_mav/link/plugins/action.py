"""Commands to the vehicle on the link: COMMAND_LONG until its COMMAND_ACK, and
what is built on them: arm (asked again while the vehicle is not ready), disarm,
a mode by name, the mission started, and the wait for a vehicle just booted."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from typing import Protocol

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from bcaca_mav.errors import ConfigError, LinkError
from bcaca_mav.link.command import CommandSender
from bcaca_mav.link.monitor import FlightEvent, FlightTracker
from bcaca_mav.link.telemetry import TelemetryProfile

log = logging.getLogger(__name__)

#: How often arm() asks again while the vehicle is not ready (its PreArm checks fail).
ARM_RETRY_S = 1.0
# Refusals that mean "not now": arming is asked again until the armable timeout.
_NOT_YET = frozenset({"TEMPORARILY_REJECTED", "FAILED", "DENIED"})


class _Tracking(Protocol):
    tracker: FlightTracker | None

    def track(self, on_event: Callable[[FlightEvent], None] | None) -> FlightTracker: ...


class _Loop(Protocol):
    target_system: int
    target_component: int
    autopilot: int
    vehicle_type: int
    telemetry_profile: TelemetryProfile
    telemetry_plugin: _Tracking
    _boot_s: float | None
    _heartbeat: object

    @property
    def armed(self) -> bool: ...

    @property
    def mode(self) -> str: ...

    @property
    def telemetry(self) -> object | None: ...

    def request_telemetry(self) -> object: ...

    def run_machine(self, machine) -> None: ...

    def _wait_for(self, condition: Callable[[], bool], timeout_s: float, failure: str) -> None: ...

    def _pump(self, duration_s: float) -> None: ...

    def _pump_once(self, timeout_s: float) -> None: ...


class Action:
    """Commands over one Bridge's link, and the vehicle's reasons for refusing them."""

    def __init__(self, loop: _Loop) -> None:
        self._loop = loop
        self.booted = False  # waited once for the vehicle to take uploads (wait_until_booted)
        # The vehicle's reasons ("PreArm: ...") for refusing the last command, and the one before.
        self._reasons: list[str] = []
        self._last_reasons: list[str] = []

    def note_reason(self, text: str) -> None:
        """One of the vehicle's reasons (an arming check's STATUSTEXT) for refusing the last command."""
        self._reasons.append(text)

    def command(
        self,
        command: int,
        params: Sequence[float] = (),
        *,
        timeout_s: float = 1.0,
        retries: int = 3,
    ) -> None:
        """COMMAND_LONG until COMMAND_ACK ACCEPTED; anything else raises LinkError."""
        result = self.command_result(command, params, timeout_s=timeout_s, retries=retries)
        if result != "ACCEPTED":
            raise LinkError(f"{_command_name(command)} refused: {result}")

    def command_result(
        self,
        command: int,
        params: Sequence[float] = (),
        *,
        timeout_s: float = 1.0,
        retries: int = 3,
    ) -> str:
        """COMMAND_LONG until its COMMAND_ACK: the MAV_RESULT name, or "TIMEOUT"."""
        sender = CommandSender(
            command,
            params,
            self._loop.target_system,
            self._loop.target_component,
            timeout_s=timeout_s,
            retries=retries,
        )
        self._loop.run_machine(sender)
        assert sender.result is not None
        return sender.result

    def wait_until_booted(self, timeout_s: float = 30.0, *, no_clock_s: float = 3.0) -> None:
        """Return once the vehicle's clock (time_boot_ms) is past the time its profile
        says it needs after boot to take uploads; asks for telemetry to see that
        clock. A vehicle that sends no clock within ``no_clock_s`` is taken as booted."""
        ready_s = self._loop.telemetry_profile.ready_after_boot_s
        self.booted = True
        if ready_s <= 0:
            return
        if self._loop.telemetry is None:
            self._loop.request_telemetry()
        started = time.monotonic()
        while self._loop._boot_s is None or self._loop._boot_s < ready_s:
            waited_s = time.monotonic() - started
            if self._loop._boot_s is None and waited_s >= no_clock_s:
                log.info("the vehicle sent no clock; taking it as booted")
                return
            if waited_s >= timeout_s:
                raise LinkError(f"the vehicle's clock is at {self._loop._boot_s:.1f} s after {timeout_s:g} s; "
                                "is it still booting?")
            self._loop._pump_once(0.2)

    def arm(
        self,
        *,
        timeout_s: float = 5.0,
        armable_timeout_s: float = 0.0,
        on_event: Callable[[FlightEvent], None] | None = None,
    ) -> None:
        """Arm, confirmed by HEARTBEAT; from here on monitor() sees the whole flight.

        Where the firmware's profile names a mode to arm in (ArduCopter: GUIDED,
        whose arming checks wait for a position, so that AUTO is possible once
        armed), the vehicle is switched to it first. A vehicle that is not ready
        yet (ArduPilot refuses with STATUSTEXT "PreArm: ..." / "Arm: ..." until its
        EKF and GPS are) is asked again every ARM_RETRY_S for up to
        ``armable_timeout_s``; then LinkError carries the vehicle's reasons. The vehicle's STATUSTEXT and the flight's other
        events go to ``on_event`` as they come (and to monitor()'s listener later).
        Asks for the monitor's telemetry first, unless request_telemetry() was called."""
        if self._loop.telemetry is None:
            self._loop.request_telemetry()
        self._loop.telemetry_plugin.track(on_event)
        started = time.monotonic()
        arm_mode = self._loop.telemetry_profile.arm_mode
        modes = mavutil.mode_mapping_byname(self._loop.vehicle_type) or {}
        if arm_mode not in modes or self._loop.autopilot == mavlink.MAV_AUTOPILOT_PX4:
            arm_mode = None

        def attempt() -> str:
            # Each time: SITL, still booting, went back to STABILIZE after it had
            # accepted GUIDED, and then armed without a position.
            if arm_mode is not None and self._loop.mode != arm_mode:
                setting = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, modes[arm_mode])
                result = self.command_result(mavlink.MAV_CMD_DO_SET_MODE, setting)
                if result != "ACCEPTED":
                    return result
                try:
                    self._loop._wait_for(lambda: self._loop.mode == arm_mode, timeout_s, "")
                except LinkError:
                    return "TEMPORARILY_REJECTED"
            return self.command_result(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1,))

        self._until_accepted(attempt, started, armable_timeout_s, "arm", f"in {arm_mode}" if arm_mode else "")
        self._loop._wait_for(lambda: self._loop.armed, timeout_s, "the vehicle did not report armed")

    def _until_accepted(self, attempt: Callable[[], str], started: float, patience_s: float, action: str, how: str) -> None:
        """Try again every ARM_RETRY_S while the vehicle refuses for now, until
        ``patience_s`` from ``started``; then LinkError with the vehicle's reasons."""
        while True:
            self._reasons, self._last_reasons = [], self._reasons or self._last_reasons
            result = attempt()
            if result == "ACCEPTED":
                return
            waited_s = time.monotonic() - started
            if result not in _NOT_YET or waited_s + ARM_RETRY_S > patience_s:
                self._loop._pump(0.3)  # the reasons follow the COMMAND_ACK
                reasons = self._reasons or self._last_reasons
                waited = f" for {waited_s:.0f} s" if waited_s >= 1.0 else ""
                why = f"; its last reason: {'; '.join(dict.fromkeys(reasons))}" if reasons else "; it gave no reason"
                raise LinkError(f"the vehicle refused to {action}{' ' + how if how else ''}{waited} ({result}){why}")
            self._loop._pump(ARM_RETRY_S)

    def disarm(self, *, force: bool = False, timeout_s: float = 5.0) -> None:
        self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0, 21196 if force else 0))
        self._loop._wait_for(lambda: not self._loop.armed, timeout_s, "the vehicle did not report disarmed")

    def set_mode(self, name: str, *, timeout_s: float = 5.0) -> None:
        """Switch flight mode by name (ArduPilot's "AUTO", "GUIDED"...; PX4's "MISSION"...)."""
        wanted = name.upper()
        if self._loop.autopilot == mavlink.MAV_AUTOPILOT_PX4:
            if wanted not in mavutil.px4_map:
                raise ConfigError(f"mode {name!r}: PX4 modes are {', '.join(mavutil.px4_map)}")
            self.command(mavlink.MAV_CMD_DO_SET_MODE, mavutil.px4_map[wanted])
        else:
            modes = mavutil.mode_mapping_byname(self._loop.vehicle_type) or {}
            if wanted not in modes:
                raise ConfigError(f"mode {name!r}: this vehicle's modes are {', '.join(modes)}")
            self.command(
                mavlink.MAV_CMD_DO_SET_MODE,
                (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, modes[wanted]),
            )
        self._loop._wait_for(lambda: self._loop.mode == wanted, timeout_s, f"the vehicle did not enter {wanted}")

    def start_mission(self) -> None:
        """Fly the uploaded mission from its first item (AUTO / MISSION mode).

        MISSION_START alone switches both ArduPilot and PX4 into their mission
        mode and starts it; switching the mode first would start the mission
        once by the mode change and then again (PX4 restarts at first_item)."""
        auto = "MISSION" if self._loop.autopilot == mavlink.MAV_AUTOPILOT_PX4 else "AUTO"
        self.command(mavlink.MAV_CMD_MISSION_START, (0, 0))
        self._loop._wait_for(lambda: self._loop.mode == auto, 5.0, f"the vehicle did not enter {auto}")
        if self._loop.telemetry_plugin.tracker is not None:
            self._loop.telemetry_plugin.tracker.mission_mode = self._loop._heartbeat.custom_mode


def _command_name(command: int) -> str:
    entry = mavlink.enums["MAV_CMD"].get(command)
    return entry.name if entry is not None else str(command)
