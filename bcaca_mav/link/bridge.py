"""A vehicle over MAVLink: the connection, the one message loop, and the plugins
that drive the protocols on it.

``Bridge.connect(url)`` opens the link (``udpin:``, ``udpout:``, ``tcp:``,
``tcpin:``, or a serial device ``/dev/ttyUSB0`` with ``baud``), speaks MAVLink 2
as system 255 / component 190 (MAV_COMP_ID_MISSIONPLANNER) unless told
otherwise, sends a GCS HEARTBEAT every second, and waits for the vehicle's
HEARTBEAT: that picks the target (system, component) and the firmware
(ArduPilot keeps home at mission seq 0; PX4 and others do not).

As MAVSDK splits a System into plugins, the protocols live in
bcaca_mav.link.plugins, one object each on the Bridge: ``mission_raw``
(uploads, downloads, clear, set current), ``action`` (commands, arm, modes,
the mission started), ``telemetry_plugin`` (the monitor's telemetry, the flight
followed, where the vehicle is) and ``param``. The Bridge keeps the identity of
its target, the state its HEARTBEAT says (armed, mode), and the loop they all
run on, and has one method per operation that hands it to its plugin, so that
``bridge.upload(...)`` is ``bridge.mission_raw.upload(...)``.

The pieces live beside it: URL checks in ``url``, the transport in
``connection``, signing keys in ``signing``, the flight monitor in ``monitor``.
The loop that drives a state machine is short: block on the socket until a
message arrives or the machine's deadline passes, feed it, send what it returns.
Units: degrees, metres, seconds, as the names say.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from bcaca_mav.errors import LinkError
from bcaca_mav.link.connection import Beater, Codec, open_checked, wait_vehicle_heartbeat
from bcaca_mav.link.firmware import profile_for
from bcaca_mav.link.monitor import (
    FenceBreach,
    FlightEvent,
    FlightReport,
    ItemReached,
    LandedState,
    MissionCurrent,
    Position,
    StatusText,
)
from bcaca_mav.link.params import DEFAULT_PARAM_RETRIES, DEFAULT_PARAM_TIMEOUT_S
from bcaca_mav.link.plan_cache import PlanCache
from bcaca_mav.link.plugins.action import Action
from bcaca_mav.link.plugins.mission_raw import (
    READBACK_PATIENCE,
    UPLOAD_ATTEMPTS,
    MissionRaw,
    TransferProgress,
    UploadFailed,
    UploadReport,
)
from bcaca_mav.link.plugins.param import Param
from bcaca_mav.link.plugins.telemetry import Telemetry, TelemetryRequest, VehicleWhere
from bcaca_mav.link.recovery import OnFailure
from bcaca_mav.link.signing import SigningCounters, load_signing_key
from bcaca_mav.link.telemetry import TelemetryProfile, telemetry_profile_for
from bcaca_mav.link.transfer import DEFAULT_ITEM_TIMEOUT_S, DEFAULT_RETRIES, DEFAULT_TIMEOUT_S
from bcaca_mav.link.url import LinkUrl, parse_link_url
from bcaca_mav.link.verify import Comparison
from bcaca_mav.mission.items import Firmware, Mission, MissionItem, MissionType

__all__ = [
    "READBACK_PATIENCE",
    "UPLOAD_ATTEMPTS",
    "Bridge",
    "Codec",
    "FenceBreach",
    "FlightEvent",
    "FlightReport",
    "ItemReached",
    "LandedState",
    "LinkUrl",
    "MissionCurrent",
    "OnFailure",
    "Position",
    "SigningCounters",
    "StatusText",
    "TelemetryRequest",
    "TransferProgress",
    "UploadFailed",
    "UploadReport",
    "VehicleWhere",
    "load_signing_key",
    "parse_link_url",
]

log = logging.getLogger(__name__)

MAV_COMP_ID_MISSIONPLANNER = 190
#: During a transfer, how long to poll for the vehicle's answer before sleeping.
TRANSFER_SPIN_S = 0.002
_SAFETY_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
_MISSION_MESSAGES = frozenset(
    {
        "MISSION_REQUEST",
        "MISSION_REQUEST_INT",
        "MISSION_ACK",
        "MISSION_COUNT",
        "MISSION_ITEM",
        "MISSION_ITEM_INT",
        "MISSION_CURRENT",
    }
)


class Bridge:
    """One vehicle, one link. Use ``Bridge.connect(...)``; close it (or use ``with``)."""

    def __init__(
        self,
        conn,
        heartbeat,
        *,
        url: str,
        source_system: int,
        source_component: int,
        timeout_s: float = DEFAULT_TIMEOUT_S,
        item_timeout_s: float = DEFAULT_ITEM_TIMEOUT_S,
        retries: int = DEFAULT_RETRIES,
        fast_recovery: bool | None = None,
        plan_cache: PlanCache | None = None,
    ) -> None:
        self._conn = conn
        self.url = url
        self.source_system = source_system
        self.source_component = source_component
        self.target_system = heartbeat.get_srcSystem()
        self.target_component = heartbeat.get_srcComponent()
        self.autopilot = heartbeat.autopilot
        self.vehicle_type = heartbeat.type
        self.firmware = Firmware.ARDUPILOT if heartbeat.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA else Firmware.PX4
        # What the vehicle keeps of each item, and whether seq 0 is its home.
        self.profile = profile_for(heartbeat.autopilot, heartbeat.type)
        self.home_at_seq0 = self.profile.home_at_seq0
        self._heartbeat = heartbeat
        self.telemetry_profile: TelemetryProfile = telemetry_profile_for(self.firmware)
        self._boot_s: float | None = None  # the vehicle's clock, from the last message that carried it
        self._send_lock = threading.Lock()
        self._stop = threading.Event()
        self._beater: threading.Thread | None = None
        self.texts: deque = deque(maxlen=200)  # the vehicle's STATUSTEXTs, newest last
        self.mission_raw = MissionRaw(self, timeout_s=timeout_s, item_timeout_s=item_timeout_s, retries=retries,
                                      fast_recovery=fast_recovery, plan_cache=plan_cache)
        self.action = Action(self)
        self.telemetry_plugin = Telemetry(self)
        self.param = Param(self, timeout_s=max(DEFAULT_PARAM_TIMEOUT_S, timeout_s * 2 / 3),
                           retries=max(DEFAULT_PARAM_RETRIES, retries))

    # -- connection ----------------------------------------------------------

    @classmethod
    def connect(
        cls,
        url: str,
        *,
        timeout_s: float = 10.0,
        source_system: int = 255,
        source_component: int = MAV_COMP_ID_MISSIONPLANNER,
        target_system: int | None = None,
        target_component: int | None = None,
        signing_key: str | os.PathLike | bytes | None = None,
        baud: int = 57600,
        transfer_timeout_s: float = DEFAULT_TIMEOUT_S,
        item_timeout_s: float = DEFAULT_ITEM_TIMEOUT_S,
        retries: int = DEFAULT_RETRIES,
        fast_recovery: bool | None = None,
        allow_remote: bool = False,
        plan_cache: PlanCache | None = None,
    ) -> Bridge:
        """Open ``url`` and wait up to ``timeout_s`` for a vehicle's HEARTBEAT.

        ``target_system`` (and ``target_component``) pick one vehicle when several
        share the link: every message goes to it, and only its answers are taken.
        ``signing_key`` (a key file's path, or 32 raw bytes) turns on MAVLink 2
        signing both ways: unsigned messages are then dropped. The transfer
        options are the mission protocol's timeouts and retries (spec defaults).
        ``fast_recovery``: None (the default) times transfers as the vehicle's firmware
        tolerates (FirmwareProfile.transfer: waits from the measured round trip, items
        sent ahead of the vehicle's requests on ArduPilot and PX4), falling back to the
        spec's timing if the vehicle rejects uploads under it; True forces that on any
        vehicle; False keeps the spec's fixed timeouts (see bcaca_mav.link.transfer).
        ``plan_cache``: what the bridge knows the vehicle holds, by opaque plan id (see
        bcaca_mav.link.plan_cache; default: in memory, for this session). Listening anywhere but
        loopback (udpin:0.0.0.0:14550) or broadcasting needs ``allow_remote``.
        """
        conn = open_checked(
            url, baud, source_system, source_component, signing_key=signing_key, allow_remote=allow_remote
        )
        probe = Beater(conn, threading.Lock())
        probe.start()
        try:
            heartbeat = _wait_target(conn, target_system, target_component, timeout_s, url)
        except BaseException:
            probe.stop()
            conn.close()
            raise
        probe.stop()
        bridge = cls(
            conn,
            heartbeat,
            url=url,
            source_system=source_system,
            source_component=source_component,
            timeout_s=transfer_timeout_s,
            item_timeout_s=item_timeout_s,
            retries=retries,
            fast_recovery=fast_recovery,
            plan_cache=plan_cache,
        )
        bridge._beater = Beater(conn, bridge._send_lock)
        bridge._beater.start()
        log.info(
            "connected to system %d component %d (%s) on %s",
            bridge.target_system,
            bridge.target_component,
            bridge.firmware.value,
            url,
        )
        return bridge

    def close(self) -> None:
        if self._beater is not None:
            self._beater.stop()
            self._beater = None
        self._conn.close()

    def __enter__(self) -> Bridge:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- vehicle state seen on the link --------------------------------------

    @property
    def armed(self) -> bool:
        return bool(self._heartbeat.base_mode & _SAFETY_ARMED)

    @property
    def mode(self) -> str:
        hb = self._heartbeat
        if self.autopilot == mavlink.MAV_AUTOPILOT_PX4:
            return mavutil.interpret_px4_mode(hb.base_mode, hb.custom_mode)
        names = mavutil.mode_mapping_bynumber(self.vehicle_type) or {}
        return names.get(hb.custom_mode, str(hb.custom_mode))

    @property
    def param_bytewise(self) -> bool:
        """PX4 packs integer parameters' bytes into PARAM_VALUE's float; ArduPilot casts them."""
        return self.autopilot == mavlink.MAV_AUTOPILOT_PX4

    def run_machine(self, machine) -> None:
        """Drive a state machine with the CommandSender interface until it finishes."""
        self._send_all(machine.start(time.monotonic()))
        while not machine.finished:
            self._step(machine)

    @property
    def telemetry(self) -> TelemetryRequest | None:
        """What request_telemetry() asked the vehicle for and how it answered (None before)."""
        return self.telemetry_plugin.requested

    @telemetry.setter
    def telemetry(self, request: TelemetryRequest | None) -> None:
        self.telemetry_plugin.requested = request

    @property
    def transfer_options(self) -> dict:
        """The mission protocol's timeouts and retries (MissionRaw.transfer_options)."""
        return self.mission_raw.transfer_options

    @transfer_options.setter
    def transfer_options(self, options: dict) -> None:
        self.mission_raw.transfer_options = options

    @property
    def fast_recovery(self) -> bool | None:
        """How transfers are timed: None as the firmware tolerates, True round-trip
        timing with send-ahead, False the spec's (MissionRaw)."""
        return self.mission_raw.fast_recovery

    @fast_recovery.setter
    def fast_recovery(self, on: bool | None) -> None:
        self.mission_raw.fast_recovery = on

    # -- missions (MissionRaw) -----------------------------------------------

    def upload(
        self,
        mission: Mission,
        *,
        verify: bool = True,
        on_progress: Callable[[TransferProgress], None] | None = None,
        on_failure: OnFailure | str = OnFailure.RESTORE,
    ) -> UploadReport:
        """MissionRaw.upload: the mission, fence and rally uploaded and read back."""
        return self.mission_raw.upload(mission, verify=verify, on_progress=on_progress, on_failure=on_failure)

    def upload_items(
        self,
        mission_type: MissionType,
        items: Sequence[MissionItem],
        *,
        verify: bool = True,
        on_progress: Callable[[TransferProgress], None] | None = None,
        on_failure: OnFailure | str = OnFailure.RESTORE,
    ) -> int:
        """MissionRaw.upload_items: one type's items as they are; the vehicle's plan id."""
        return self.mission_raw.upload_items(mission_type, items, verify=verify, on_progress=on_progress,
                                             on_failure=on_failure)

    def verify(self, mission: Mission) -> dict[MissionType, Comparison]:
        """MissionRaw.verify: each type read back and compared with what the firmware keeps."""
        return self.mission_raw.verify(mission)

    def download_items(
        self,
        mission_type: MissionType = MissionType.MISSION,
        *,
        on_progress: Callable[[TransferProgress], None] | None = None,
        patience: int = 1,
    ) -> tuple[MissionItem, ...]:
        """MissionRaw.download_items: the vehicle's items of one type."""
        return self.mission_raw.download_items(mission_type, on_progress=on_progress, patience=patience)

    def download(
        self,
        mission_types: Sequence[MissionType] = tuple(MissionType),
        *,
        on_progress: Callable[[TransferProgress], None] | None = None,
    ) -> Mission:
        """MissionRaw.download: the vehicle's mission, fence and rally points."""
        return self.mission_raw.download(mission_types, on_progress=on_progress)

    def clear(self, mission_type: MissionType | None = None, *, verify: bool = True) -> None:
        """MissionRaw.clear: one mission type, or all three (None)."""
        self.mission_raw.clear(mission_type, verify=verify)

    def set_current(self, seq: int) -> None:
        """MissionRaw.set_current: mission item ``seq`` made the current one."""
        self.mission_raw.set_current(seq)

    # -- commands (Action) ---------------------------------------------------

    def command(self, command: int, params: Sequence[float] = (), *, timeout_s: float = 1.0, retries: int = 3) -> None:
        """Action.command: COMMAND_LONG until ACCEPTED, else LinkError."""
        self.action.command(command, params, timeout_s=timeout_s, retries=retries)

    def command_result(
        self, command: int, params: Sequence[float] = (), *, timeout_s: float = 1.0, retries: int = 3
    ) -> str:
        """Action.command_result: the COMMAND_ACK's MAV_RESULT name, or "TIMEOUT"."""
        return self.action.command_result(command, params, timeout_s=timeout_s, retries=retries)

    def wait_until_booted(self, timeout_s: float = 30.0, *, no_clock_s: float = 3.0) -> None:
        """Action.wait_until_booted: once the vehicle's clock says it takes uploads."""
        self.action.wait_until_booted(timeout_s, no_clock_s=no_clock_s)

    def arm(
        self,
        *,
        timeout_s: float = 5.0,
        armable_timeout_s: float = 0.0,
        on_event: Callable[[FlightEvent], None] | None = None,
    ) -> None:
        """Action.arm: armed, confirmed by HEARTBEAT; the flight followed from here on."""
        self.action.arm(timeout_s=timeout_s, armable_timeout_s=armable_timeout_s, on_event=on_event)

    def disarm(self, *, force: bool = False, timeout_s: float = 5.0) -> None:
        """Action.disarm: disarmed, confirmed by HEARTBEAT."""
        self.action.disarm(force=force, timeout_s=timeout_s)

    def set_mode(self, name: str, *, timeout_s: float = 5.0) -> None:
        """Action.set_mode: the flight mode by name, confirmed by HEARTBEAT."""
        self.action.set_mode(name, timeout_s=timeout_s)

    def start_mission(self) -> None:
        """Action.start_mission: the uploaded mission flown from its first item."""
        self.action.start_mission()

    # -- telemetry (Telemetry) -----------------------------------------------

    def request_telemetry(self) -> TelemetryRequest:
        """Telemetry.request_telemetry: what the flight monitor reads, asked for."""
        return self.telemetry_plugin.request_telemetry()

    def monitor(
        self,
        *,
        timeout_s: float = 600.0,
        on_event: Callable[[FlightEvent], None] | None = None,
        mission: Mission | None = None,
    ) -> FlightReport:
        """Telemetry.monitor: the flight followed until the vehicle disarms after flying."""
        return self.telemetry_plugin.monitor(timeout_s=timeout_s, on_event=on_event, mission=mission)

    def where(self, timeout_s: float = 30.0) -> VehicleWhere:
        """Telemetry.where: where the vehicle stands and where its home is."""
        return self.telemetry_plugin.where(timeout_s)

    def prearm_reasons(self, listen_s: float = 1.5) -> tuple[bool | None, tuple[str, ...]]:
        """Telemetry.prearm_reasons: whether the vehicle's pre-arm checks pass, and its reasons."""
        return self.telemetry_plugin.prearm_reasons(listen_s)

    def latest(self, msg_type: str):
        """The last message of that type from the target system, or None."""
        return self.telemetry_plugin.latest(msg_type)

    # -- the loop ----------------------------------------------------------------

    def _pump(self, duration_s: float) -> None:
        """Read and follow the link's messages for ``duration_s``."""
        end = time.monotonic() + duration_s
        while (left := end - time.monotonic()) > 0:
            self._pump_once(min(0.2, left))

    def _pump_once(self, timeout_s: float) -> None:
        msg = self._recv(timeout_s)
        if msg is not None:
            self._observe(msg)

    @property
    def signing_counters(self) -> SigningCounters:
        """Frames refused by MAVLink 2 signing since connect (all zero when unsigned)."""
        return self._conn.mav.signing_counters()

    def _step(self, machine) -> None:
        deadline = machine.deadline
        wait = 0.1 if deadline is None else max(0.0, deadline - time.monotonic())
        # Polling pays only while answers come sooner than the poll lasts (loopback);
        # over a radio it would burn the processor the other end may need.
        rtt = getattr(machine, "rtt", None)  # a command has none
        spin_s = TRANSFER_SPIN_S if rtt is None or rtt[0] < TRANSFER_SPIN_S else 0.0
        msg = self._recv(min(wait, 0.5), spin_s=spin_s)
        now = time.monotonic()
        if msg is not None:
            self._observe(msg)
            if not machine.finished and self._addressed_to_us(msg):
                self._send_all(machine.receive(msg, now))
            elif msg.get_srcSystem() == self.target_system and hasattr(machine, "heard"):
                machine.heard(now)  # the vehicle is still there: a silence is the link's losses
        if not machine.finished:
            self._send_all(machine.poll(now))

    def _recv(self, timeout_s: float, spin_s: float = 0.0):
        """The next message, waiting up to ``timeout_s``. ``spin_s``: poll for
        that long before sleeping; during a transfer the vehicle answers within
        a fraction of a millisecond, less than it costs to wake a sleeping
        process on loopback."""
        msg = self._conn.recv_msg()
        if msg is None and spin_s > 0 and timeout_s > 0:
            spin_start = time.perf_counter()
            spin_end = spin_start + min(spin_s, timeout_s)
            while msg is None and time.perf_counter() < spin_end:
                msg = self._conn.recv_msg()
            timeout_s -= time.perf_counter() - spin_start  # so that a resend timer fires on time
        if msg is None and timeout_s > 0:
            self._conn.select(timeout_s)
            msg = self._conn.recv_msg()
        if msg is not None and msg.get_type() == "BAD_DATA":
            return None
        return msg

    def _send_all(self, msgs) -> None:
        if msgs:
            with self._send_lock:
                for msg in msgs:
                    self._conn.mav.send(msg)

    def _observe(self, msg) -> None:
        if msg.get_srcSystem() != self.target_system:
            return
        kind = msg.get_type()
        if (boot_ms := getattr(msg, "time_boot_ms", None)) is not None:
            self._boot_s = boot_ms / 1000.0  # the vehicle's clock
        if kind == "HEARTBEAT" and msg.get_srcComponent() == self.target_component:
            self._heartbeat = msg
        elif kind == "STATUSTEXT":
            self.texts.append(StatusText(msg.severity, str(msg.text)))
        self.telemetry_plugin.observe(msg, kind)

    def _addressed_to_us(self, msg) -> bool:
        if msg.get_type() not in _MISSION_MESSAGES and msg.get_type() not in ("COMMAND_ACK", "PARAM_VALUE", "PARAM_ERROR"):
            return False
        if (msg.get_srcSystem(), msg.get_srcComponent()) != (
            self.target_system,
            self.target_component,
        ):
            return False
        system = getattr(msg, "target_system", 0)
        component = getattr(msg, "target_component", 0)
        return system in (0, self.source_system) and component in (0, self.source_component)

    def _wait_for(self, condition: Callable[[], bool], timeout_s: float, failure: str) -> None:
        deadline = time.monotonic() + timeout_s
        while not condition():
            left = deadline - time.monotonic()
            if left <= 0:
                raise LinkError(failure)
            self._pump_once(min(left, 0.2))


def _wait_target(conn, target_system: int | None, target_component: int | None, timeout_s: float, url: str):
    """The first vehicle HEARTBEAT from the chosen system and component."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            heartbeat = wait_vehicle_heartbeat(conn, target_system, max(0.0, deadline - time.monotonic()), url)
        except LinkError:
            if target_component is None:
                raise
            who = f"system {target_system} " if target_system is not None else ""
            raise LinkError(f"{url}: no HEARTBEAT from {who}component {target_component} within {timeout_s:g} s") from None
        if target_component is None or heartbeat.get_srcComponent() == target_component:
            return heartbeat
