"""A vehicle over MAVLink: the connection wired to the transfer state machines.

``Bridge.connect(url)`` opens the link (``udpin:``, ``udpout:``, ``tcp:``,
``tcpin:``, or a serial device ``/dev/ttyUSB0`` with ``baud``), speaks MAVLink 2
as system 255 / component 190 (MAV_COMP_ID_MISSIONPLANNER) unless told
otherwise, sends a GCS HEARTBEAT every second, and waits for the vehicle's
HEARTBEAT: that picks the target (system, component) and the firmware
(ArduPilot keeps home at mission seq 0; PX4 and others do not).

The pieces live beside it: URL checks in ``url``, the transport in
``connection``, signing keys in ``signing``, the flight monitor in ``monitor``.
The loop that drives a state machine is short: block on the socket until a
message arrives or the machine's deadline passes, feed it, send what it returns.
Units: degrees, metres, seconds, as the names say.
"""

from __future__ import annotations

import logging
import math
import os
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from bcaca_mav.errors import ConfigError, LinkError, MissionTransferError
from bcaca_mav.link.command import CommandSender
from bcaca_mav.link.connection import Beater, Codec, open_checked, wait_vehicle_heartbeat
from bcaca_mav.link.firmware import Note, profile_for
from bcaca_mav.link.monitor import (
    FenceBreach,
    FlightEvent,
    FlightReport,
    FlightTracker,
    ItemReached,
    LandedState,
    MissionCurrent,
    Position,
    StatusText,
)
from bcaca_mav.link.params import DEFAULT_PARAM_RETRIES, DEFAULT_PARAM_TIMEOUT_S
from bcaca_mav.link.plugins.param import Param
from bcaca_mav.link.recovery import Classification, FailureOutcome, Holding, OnFailure, classify
from bcaca_mav.link.results import MissionResult
from bcaca_mav.link.signing import SigningCounters, load_signing_key
from bcaca_mav.link.telemetry import TelemetryProfile, telemetry_profile_for
from bcaca_mav.link.transfer import (
    DEFAULT_ITEM_TIMEOUT_S,
    DEFAULT_RETRIES,
    DEFAULT_TIMEOUT_S,
    Done,
    Failed,
    MissionClearer,
    MissionDownloader,
    MissionUploader,
    Progress,
    SetCurrent,
)
from bcaca_mav.link.url import LinkUrl, parse_link_url
from bcaca_mav.link.verify import Comparison, compare
from bcaca_mav.mission.items import Firmware, Mission, MissionItem, MissionType

__all__ = [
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
# The read-back after an upload the vehicle has just answered gets this many times
# the retries: a silence then is the link's losses, not a vehicle gone, and giving
# up early would leave the user not knowing what the vehicle holds.
READBACK_PATIENCE = 4
#: How long a NO_SPACE waits for the STATUSTEXT that says the vehicle is still booting.
BOOT_TEXT_WAIT_S = 0.2
#: Uploads in all when the vehicle cancels one for its own timeouts (see _upload_attempts).
UPLOAD_ATTEMPTS = 3
#: Between read-backs a busy vehicle denied (its own timer runs; nothing to wait on but time).
DENIED_WAIT_S = 0.2
_RESTARTABLE = frozenset({MissionResult.OPERATION_CANCELLED, MissionResult.ERROR})
_SAFETY_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
#: How often arm() asks again while the vehicle is not ready (its PreArm checks fail).
ARM_RETRY_S = 1.0
#: After the disarm, how long monitor() still listens for the vehicle's landed state
#: and its last words ("Disarming motors" can come after the disarmed heartbeat).
LANDED_SETTLE_S = 1.5
# A stream request the vehicle does not answer is not worth the full command
# timeout: the monitor then falls back to REQUEST_DATA_STREAM.
_STREAM_COMMAND = {"timeout_s": 0.5, "retries": 1}
# Refusals that mean "not now": arming is asked again until the armable timeout.
_NOT_YET = frozenset({"TEMPORARILY_REJECTED", "FAILED", "DENIED"})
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


# -- what the bridge reports ---------------------------------------------------


@dataclass(frozen=True)
class TransferProgress:
    mission_type: MissionType
    done: int
    total: int


@dataclass(frozen=True)
class TelemetryRequest:
    """What the vehicle was asked to stream for the flight monitor, and how it answered."""

    accepted: tuple[str, ...]  # SET_MESSAGE_INTERVAL accepted for these messages
    refused: tuple[str, ...]  # refused or not answered
    data_streams: tuple[int, ...]  # MAV_DATA_STREAM ids then asked for with REQUEST_DATA_STREAM


@dataclass(frozen=True)
class UploadReport:
    """What an upload did and what its read-back found.

    ``verified`` is True only when every type was read back and matched what the
    firmware keeps; ``compared`` counts the items compared per type and MAV_CMD
    (home aside); ``notes`` are the fields the firmware drops or packs, once each."""

    counts: dict[MissionType, int]  # items uploaded per type
    verified: bool
    elapsed_s: float
    opaque_ids: dict[MissionType, int] = field(default_factory=dict)
    compared: dict[MissionType, dict[int, int]] = field(default_factory=dict)
    differences: dict[MissionType, tuple[str, ...]] = field(default_factory=dict)
    notes: tuple[Note, ...] = ()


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


class UploadFailed(MissionTransferError):
    """An upload failed; ``outcome`` says what the vehicle holds now and what the
    bridge did about it (restored, cleared, or nothing)."""

    def __init__(self, message, *, outcome: FailureOutcome, **kwargs) -> None:
        super().__init__(message, **kwargs)
        self.outcome = outcome


def _unique_notes(groups) -> tuple[Note, ...]:
    seen: dict[tuple[int, str], Note] = {}
    for notes in groups:
        for note in notes:
            seen.setdefault((note.command, note.field), note)
    return tuple(seen.values())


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
        fast_recovery: bool = False,
    ) -> None:
        self._conn = conn
        self.fast_recovery = fast_recovery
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
        self.transfer_options = {
            "timeout_s": timeout_s,
            "item_timeout_s": item_timeout_s,
            "retries": retries,
        }
        self._heartbeat = heartbeat
        self._rtt: tuple[float, float] | None = None  # measured by each transfer, reused by the next
        self._latest: dict[str, object] = {}
        self.telemetry_profile: TelemetryProfile = telemetry_profile_for(self.firmware)
        self._booted = False  # waited once for the vehicle to take uploads (wait_until_booted)
        self.telemetry: TelemetryRequest | None = None  # set by request_telemetry()
        self._boot_s: float | None = None  # the vehicle's clock, from the last message that carried it
        # From arm() to the end of monitor(): the flight's messages become events,
        # handed to the listener, or kept until monitor() has one.
        self._tracker: FlightTracker | None = None
        self._listener: Callable[[FlightEvent], None] | None = None
        self._pending: deque = deque(maxlen=10_000)  # arm() without monitor() must not grow forever
        # The vehicle's reasons ("PreArm: ...") for refusing the last command, and the one before.
        self._reasons: list[str] = []
        self._last_reasons: list[str] = []
        self._send_lock = threading.Lock()
        self._stop = threading.Event()
        self._beater: threading.Thread | None = None
        self.texts: deque = deque(maxlen=200)  # the vehicle's STATUSTEXTs, newest last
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
        fast_recovery: bool = False,
        allow_remote: bool = False,
    ) -> Bridge:
        """Open ``url`` and wait up to ``timeout_s`` for a vehicle's HEARTBEAT.

        ``target_system`` (and ``target_component``) pick one vehicle when several
        share the link: every message goes to it, and only its answers are taken.
        ``signing_key`` (a key file's path, or 32 raw bytes) turns on MAVLink 2
        signing both ways: unsigned messages are then dropped. The transfer
        options are the mission protocol's timeouts and retries (spec defaults);
        ``fast_recovery`` lets uploads adapt them to the measured round trip (see
        bcaca_mav.link.transfer), for slow lossy radios. Listening anywhere but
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

    def latest(self, msg_type: str):
        """The last message of that type from the target system, or None."""
        return self._latest.get(msg_type)

    # -- missions ------------------------------------------------------------

    def upload(
        self,
        mission: Mission,
        *,
        verify: bool = True,
        on_progress: Callable[[TransferProgress], None] | None = None,
        on_failure: OnFailure | str = OnFailure.RESTORE,
    ) -> UploadReport:
        """Upload the mission (and its fence and rally points when it has them), then
        read each back and compare it with what the firmware keeps (see
        bcaca_mav.link.firmware). Any failure or mismatch raises UploadFailed; it
        never passes silently.

        Before writing a type the bridge reads what the vehicle holds of it; after a
        failure it reads again and says what the vehicle holds: the previous plan,
        the new one, or a mix. A mix is restored to the previous plan
        (``on_failure="restore"``), cleared (``"clear"``) or left (``"leave"``), and
        that step is read back too (UploadFailed.outcome)."""
        started = time.monotonic()
        on_failure = OnFailure(on_failure)
        plan = self._items_for_vehicle(mission)
        opaque_ids: dict[MissionType, int] = {}
        comparisons: dict[MissionType, Comparison] = {}
        for mt, items in plan.items():
            opaque_ids[mt], comparison = self._upload_guarded(mt, items, on_progress, on_failure, verify)
            if comparison is not None:
                comparisons[mt] = comparison
        return UploadReport(
            counts={mt: len(items) for mt, items in plan.items()},
            verified=len(comparisons) == len(plan) and all(c.matches for c in comparisons.values()),
            elapsed_s=time.monotonic() - started,
            opaque_ids=opaque_ids,
            compared={mt: dict(c.compared) for mt, c in comparisons.items()},
            differences={mt: c.differences for mt, c in comparisons.items() if c.differences},
            notes=_unique_notes(c.notes for c in comparisons.values()),
        )

    def upload_items(
        self,
        mission_type: MissionType,
        items: Sequence[MissionItem],
        *,
        verify: bool = True,
        on_progress: Callable[[TransferProgress], None] | None = None,
        on_failure: OnFailure | str = OnFailure.RESTORE,
    ) -> int:
        """Upload one mission type's items as they are (seq 0 included: on ArduPilot it
        is home), then read them back and compare; the vehicle's opaque plan id (0 when
        it has none). The other types on the vehicle are left alone. Failures as for
        upload()."""
        mission_type = MissionType(mission_type)
        return self._upload_guarded(mission_type, tuple(items), on_progress, OnFailure(on_failure), verify)[0]

    def _upload_guarded(
        self, mission_type: MissionType, items: tuple[MissionItem, ...], on_progress, on_failure: OnFailure, verify: bool
    ) -> tuple[int, Comparison | None]:
        """One type's upload between two read-backs: what the vehicle held before, and
        (after a failure) what it holds now."""
        previous = self._read_quietly(mission_type)
        uploader, outcome = self._upload_attempts(mission_type, items, on_progress)
        if isinstance(outcome, MissionTransferError):
            err = outcome
            got = self._read_quietly(mission_type)
            if got is not None and uploader.sent_all:
                # Every item went out: only the final ACK may have gone missing (items sent
                # ahead with fast recovery can complete an upload unasked; ArduPilot answers
                # the resent last item with ERROR once it has stored them all): the
                # read-back decides.
                comparison = compare(items, got, self.profile, mission_type)
                if comparison.matches:
                    log.warning("%s; the read-back matches the upload, so it did land", err)
                    return 0, comparison
            raise self._recover(err, mission_type, previous, items, got, on_failure) from None
        opaque_id = outcome
        if not verify:
            return opaque_id, None
        try:
            got = self.download_items(mission_type, patience=READBACK_PATIENCE)
        except MissionTransferError as err:
            raise self._recover(err, mission_type, previous, items, None, on_failure) from None
        comparison = compare(items, got, self.profile, mission_type)
        if not comparison.matches:
            raise self._recover(_mismatch(comparison), mission_type, previous, items, got, on_failure) from None
        return opaque_id, comparison

    def _upload_attempts(
        self, mission_type: MissionType, items: tuple[MissionItem, ...], on_progress
    ) -> tuple[MissionUploader, int | MissionTransferError]:
        """The upload, started again when the vehicle cancelled it for its own timeouts or
        answered ERROR: on a lossy link a vehicle that gives up after a few re-requests of
        its own (the spec's 5 at 250 ms) ends one large upload in several at 20 % loss,
        and ArduPilot answers ERROR to a duplicated item that arrives once an upload is
        over, which the next upload takes for its own end (SITL soak). The vehicle is still
        there and lets the same ground station start again. At most UPLOAD_ATTEMPTS in
        all. The last uploader, and the vehicle's plan id or the last error."""
        attempt = 1
        while True:
            uploader = self._uploader(mission_type, items)
            try:
                return uploader, self._run(uploader, on_progress).opaque_id
            except MissionTransferError as err:
                if self._still_booting(err) and attempt < UPLOAD_ATTEMPTS:
                    # ArduPilot answers NO_SPACE ("Only 0 items are supported") to every
                    # upload in its first seconds: a vehicle just started is waited for.
                    log.info("the vehicle is still booting (%s); waiting for it", err.result.name)
                    self.wait_until_booted()
                elif err.result not in _RESTARTABLE or attempt == UPLOAD_ATTEMPTS:
                    return uploader, err
            attempt += 1
            log.info(
                "%s upload cancelled by the vehicle; starting it again (%d of %d)",
                mission_type.name.lower(),
                attempt,
                UPLOAD_ATTEMPTS,
            )

    def _still_booting(self, err: MissionTransferError) -> bool:
        """NO_SPACE that the vehicle explained as having room for no items at all
        (its STATUSTEXT may come just after the MISSION_ACK: a moment is given to it)."""
        if err.result is not MissionResult.NO_SPACE or self._booted:
            return False
        deadline = time.monotonic() + BOOT_TEXT_WAIT_S
        while True:
            text = self.latest("STATUSTEXT")
            if text is not None and "Only 0 items" in str(getattr(text, "text", "")):
                return True
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            self._pump_once(left)

    def verify(self, mission: Mission) -> dict[MissionType, Comparison]:
        """Read back each type the mission has and compare it with what the firmware
        keeps; a difference raises MissionTransferError (result MISMATCH, phase "verify")."""
        return {mt: self._verify(mt, items) for mt, items in self._items_for_vehicle(mission).items()}

    def download_items(
        self,
        mission_type: MissionType = MissionType.MISSION,
        *,
        on_progress: Callable[[TransferProgress], None] | None = None,
        patience: int = 1,
    ) -> tuple[MissionItem, ...]:
        """The vehicle's items of one type. ``patience`` multiplies the retries; above 1
        a DENIED (the vehicle busy with an upload: ArduPilot restarts one for a duplicated
        MISSION_COUNT that arrives late, and cancels it after its own timeout) is waited
        out for as long as the spec's retries would last."""
        options = {**self.transfer_options, "retries": self.transfer_options["retries"] * patience}
        deadline = time.monotonic() + self.transfer_options["timeout_s"] * self.transfer_options["retries"]
        while True:
            downloader = MissionDownloader(
                mission_type,
                self.target_system,
                self.target_component,
                fast_recovery=self.fast_recovery,
                rtt=self._rtt,
                **options,
            )
            try:
                return self._run(downloader, on_progress).items
            except MissionTransferError as err:
                if patience <= 1 or err.result is not MissionResult.DENIED or time.monotonic() > deadline:
                    raise
            log.info("%s read-back denied: the vehicle is busy; asking again", mission_type.name.lower())
            time.sleep(DENIED_WAIT_S)

    def download(
        self,
        mission_types: Sequence[MissionType] = tuple(MissionType),
        *,
        on_progress: Callable[[TransferProgress], None] | None = None,
    ) -> Mission:
        """The vehicle's mission, fence and rally points (a fence or rally type the
        vehicle does not support comes back empty)."""
        got: dict[MissionType, tuple[MissionItem, ...]] = {}
        for mt in mission_types:
            try:
                got[mt] = self.download_items(mt, on_progress=on_progress)
            except MissionTransferError as err:
                if mt is MissionType.MISSION or err.result is not MissionResult.UNSUPPORTED:
                    raise
                got[mt] = ()
        items = got.get(MissionType.MISSION, ())
        home = None
        if self.home_at_seq0 and items:
            home = (items[0].lat_deg, items[0].lon_deg, items[0].z)
        return Mission(
            items=items,
            fence=got.get(MissionType.FENCE, ()),
            rally=got.get(MissionType.RALLY, ()),
            firmware=self.firmware,
            home=home,
        )

    def clear(self, mission_type: MissionType | None = None, *, verify: bool = True) -> None:
        """Clear one mission type, or all three (None); a fence or rally type the
        vehicle does not support counts as clear. With ``verify`` each type is read
        back: items left (home aside) raise MissionTransferError (phase "verify")."""
        for mt in MissionType if mission_type is None else (MissionType(mission_type),):
            try:
                self._clear_type(mt, verify=verify)
            except MissionTransferError as err:
                unsupported = err.result is MissionResult.UNSUPPORTED
                if mission_type is not None or mt is MissionType.MISSION or not unsupported:
                    raise

    def _clear_type(self, mission_type: MissionType, *, verify: bool = False) -> None:
        clearer = MissionClearer(
            mission_type,
            self.target_system,
            self.target_component,
            timeout_s=self.transfer_options["timeout_s"],
            retries=self.transfer_options["retries"],
        )
        self._run(clearer)
        if not verify:
            return
        left = len(self.download_items(mission_type, patience=READBACK_PATIENCE))
        home = int(self.home_at_seq0 and mission_type is MissionType.MISSION)
        if left > home:
            raise MissionTransferError(
                f"{mission_type.name.lower()} clear accepted, but the vehicle still holds {left - home} items",
                result=MissionResult.MISMATCH,
                mission_type=mission_type,
                phase="verify",
            )

    def set_current(self, seq: int) -> None:
        """Make mission item ``seq`` the current one (confirmed by MISSION_CURRENT)."""
        self._run(
            SetCurrent(
                seq,
                self.target_system,
                self.target_component,
                timeout_s=self.transfer_options["timeout_s"],
                retries=self.transfer_options["retries"],
            )
        )

    # -- commands --------------------------------------------------------------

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
            self.target_system,
            self.target_component,
            timeout_s=timeout_s,
            retries=retries,
        )
        self.run_machine(sender)
        assert sender.result is not None
        return sender.result

    def request_telemetry(self) -> TelemetryRequest:
        """Ask the vehicle for what the flight monitor reads (see bcaca_mav.link.telemetry):
        SET_MESSAGE_INTERVAL per message, then REQUEST_DATA_STREAM for the streams that
        hold a refused one, where the firmware has them. arm() does this unless done."""
        profile = self.telemetry_profile
        accepted: list[str] = []
        refused: set[int] = set()
        answered = False
        for row in profile.intervals:
            result = self.command_result(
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
            self._send_all(
                [
                    mavlink.MAVLink_request_data_stream_message(
                        self.target_system, self.target_component, stream_id, max(1, math.ceil(rate_hz)), 1
                    )
                ]
            )
        self.telemetry = TelemetryRequest(
            accepted=tuple(accepted),
            refused=tuple(r.name for r in profile.intervals if r.message_id in refused),
            data_streams=tuple(streams),
        )
        log.info(
            "telemetry: intervals accepted for %s; refused for %s; data streams %s",
            ", ".join(self.telemetry.accepted) or "none",
            ", ".join(self.telemetry.refused) or "none",
            ", ".join(map(str, self.telemetry.data_streams)) or "none",
        )
        return self.telemetry

    def wait_until_booted(self, timeout_s: float = 30.0, *, no_clock_s: float = 3.0) -> None:
        """Return once the vehicle's clock (time_boot_ms) is past the time its profile
        says it needs after boot to take uploads; asks for telemetry to see that
        clock. A vehicle that sends no clock within ``no_clock_s`` is taken as booted."""
        ready_s = self.telemetry_profile.ready_after_boot_s
        self._booted = True
        if ready_s <= 0:
            return
        if self.telemetry is None:
            self.request_telemetry()
        started = time.monotonic()
        while self._boot_s is None or self._boot_s < ready_s:
            waited_s = time.monotonic() - started
            if self._boot_s is None and waited_s >= no_clock_s:
                log.info("the vehicle sent no clock; taking it as booted")
                return
            if waited_s >= timeout_s:
                raise LinkError(f"the vehicle's clock is at {self._boot_s:.1f} s after {timeout_s:g} s; is it still booting?")
            self._pump_once(0.2)

    def where(self, timeout_s: float = 30.0) -> VehicleWhere:
        """Where the vehicle stands and where its home is, once it knows (ArduPilot has
        neither before its EKF has a position): GLOBAL_POSITION_INT and HOME_POSITION
        (asked for with MAV_CMD_REQUEST_MESSAGE), waited for up to ``timeout_s``."""
        if self.telemetry is None:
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
                self._send_all([mavlink.MAVLink_command_long_message(
                    self.target_system, self.target_component, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                    mavlink.MAVLINK_MSG_ID_HOME_POSITION, 0, 0, 0, 0, 0, 0)])
            self._pump_once(min(0.2, max(0.0, deadline - now)))

    def prearm_reasons(self, listen_s: float = 1.5) -> tuple[bool | None, tuple[str, ...]]:
        """Whether the vehicle's own pre-arm checks pass (SYS_STATUS's PREARM_CHECK
        health bit, None where it does not say) and its reasons: MAV_CMD_RUN_PREARM_CHECKS
        makes ArduPilot report them as "PreArm: ..." STATUSTEXTs."""
        first = len(self.texts)
        self.command_result(mavlink.MAV_CMD_RUN_PREARM_CHECKS, (), timeout_s=0.5, retries=2)
        self._pump(listen_s)
        reasons = tuple(dict.fromkeys(t.text for t in list(self.texts)[first:] if t.is_arming_check))
        status = self.latest("SYS_STATUS")
        bit = mavlink.MAV_SYS_STATUS_PREARM_CHECK
        passing = None
        if status is not None and status.onboard_control_sensors_present & bit:
            passing = bool(status.onboard_control_sensors_health & bit)
        return passing, reasons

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
        if self.telemetry is None:
            self.request_telemetry()
        self._track(on_event)
        started = time.monotonic()
        arm_mode = self.telemetry_profile.arm_mode
        modes = mavutil.mode_mapping_byname(self.vehicle_type) or {}
        if arm_mode not in modes or self.autopilot == mavlink.MAV_AUTOPILOT_PX4:
            arm_mode = None

        def attempt() -> str:
            # Each time: SITL, still booting, went back to STABILIZE after it had
            # accepted GUIDED, and then armed without a position.
            if arm_mode is not None and self.mode != arm_mode:
                setting = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, modes[arm_mode])
                result = self.command_result(mavlink.MAV_CMD_DO_SET_MODE, setting)
                if result != "ACCEPTED":
                    return result
                try:
                    self._wait_for(lambda: self.mode == arm_mode, timeout_s, "")
                except LinkError:
                    return "TEMPORARILY_REJECTED"
            return self.command_result(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1,))

        self._until_accepted(attempt, started, armable_timeout_s, "arm", f"in {arm_mode}" if arm_mode else "")
        self._wait_for(lambda: self.armed, timeout_s, "the vehicle did not report armed")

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
                self._pump(0.3)  # the reasons follow the COMMAND_ACK
                reasons = self._reasons or self._last_reasons
                waited = f" for {waited_s:.0f} s" if waited_s >= 1.0 else ""
                why = f"; its last reason: {'; '.join(dict.fromkeys(reasons))}" if reasons else "; it gave no reason"
                raise LinkError(f"the vehicle refused to {action}{' ' + how if how else ''}{waited} ({result}){why}")
            self._pump(ARM_RETRY_S)

    def disarm(self, *, force: bool = False, timeout_s: float = 5.0) -> None:
        self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0, 21196 if force else 0))
        self._wait_for(lambda: not self.armed, timeout_s, "the vehicle did not report disarmed")

    def set_mode(self, name: str, *, timeout_s: float = 5.0) -> None:
        """Switch flight mode by name (ArduPilot's "AUTO", "GUIDED"...; PX4's "MISSION"...)."""
        wanted = name.upper()
        if self.autopilot == mavlink.MAV_AUTOPILOT_PX4:
            if wanted not in mavutil.px4_map:
                raise ConfigError(f"mode {name!r}: PX4 modes are {', '.join(mavutil.px4_map)}")
            self.command(mavlink.MAV_CMD_DO_SET_MODE, mavutil.px4_map[wanted])
        else:
            modes = mavutil.mode_mapping_byname(self.vehicle_type) or {}
            if wanted not in modes:
                raise ConfigError(f"mode {name!r}: this vehicle's modes are {', '.join(modes)}")
            self.command(
                mavlink.MAV_CMD_DO_SET_MODE,
                (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, modes[wanted]),
            )
        self._wait_for(lambda: self.mode == wanted, timeout_s, f"the vehicle did not enter {wanted}")

    def start_mission(self) -> None:
        """Fly the uploaded mission from its first item (AUTO / MISSION mode).

        MISSION_START alone switches both ArduPilot and PX4 into their mission
        mode and starts it; switching the mode first would start the mission
        once by the mode change and then again (PX4 restarts at first_item)."""
        auto = "MISSION" if self.autopilot == mavlink.MAV_AUTOPILOT_PX4 else "AUTO"
        self.command(mavlink.MAV_CMD_MISSION_START, (0, 0))
        self._wait_for(lambda: self.mode == auto, 5.0, f"the vehicle did not enter {auto}")
        if self._tracker is not None:
            self._tracker.mission_mode = self._heartbeat.custom_mode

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
        tracker = self._tracker if self._tracker is not None else self._track(on_event)
        self._listener = on_event
        if mission is not None:
            tracker.last_seq = len(self._items_for_vehicle(mission)[MissionType.MISSION]) - 1
        deadline = time.monotonic() + timeout_s
        timed_out = False
        try:
            self._deliver_pending()
            while not tracker.ended:
                left = deadline - time.monotonic()
                if left <= 0:
                    timed_out = True
                    break
                self._pump_once(min(0.2, left))
            # The disarm can come a moment before the vehicle says it is on the ground,
            # and its STATUSTEXT about it a moment after: listen until the next heartbeat.
            settle_end = min(deadline, time.monotonic() + LANDED_SETTLE_S)
            while (
                tracker.ended
                and (not tracker.landed or tracker.heartbeats_after_end == 0)
                and time.monotonic() < settle_end
            ):
                self._pump_once(min(0.2, settle_end - time.monotonic()))
        finally:
            self._tracker, self._listener = None, None
            self._pending.clear()
        return tracker.report(timed_out)

    def _track(self, on_event: Callable[[FlightEvent], None] | None) -> FlightTracker:
        self._tracker = FlightTracker(self.target_component, self.armed, self.telemetry_profile)
        self._listener = on_event
        self._pending.clear()
        state = self.latest("EXTENDED_SYS_STATE")
        if state is not None:
            self._tracker.feed(state)  # where the vehicle stands before it arms
        return self._tracker

    def _deliver_pending(self) -> None:
        while self._pending and self._listener is not None:
            self._listener(self._pending.popleft())

    def _dispatch(self, events: list[FlightEvent]) -> None:
        for event in events:
            if isinstance(event, StatusText):
                log.info("vehicle: %s", event.text)
                if event.is_arming_check:
                    self._reasons.append(event.text)
            if self._listener is not None:
                self._listener(event)
            else:
                self._pending.append(event)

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

    # -- the loop ----------------------------------------------------------------

    def _run(self, machine, on_progress=None) -> Done:
        try:
            return self._drive(machine, on_progress)
        finally:
            self._rtt = getattr(machine, "rtt", None) or self._rtt

    def _drive(self, machine, on_progress) -> Done:
        self._send_all(machine.start(time.monotonic()))
        while True:
            while (event := machine.next_event()) is not None:
                if isinstance(event, Failed):
                    raise event.error
                if isinstance(event, Done):
                    return event
                if isinstance(event, Progress) and on_progress is not None:
                    on_progress(TransferProgress(machine.mission_type, event.done, event.total))
            self._step(machine)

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
        self._latest[kind] = msg
        if (boot_ms := getattr(msg, "time_boot_ms", None)) is not None:
            self._boot_s = boot_ms / 1000.0  # the vehicle's clock
        if kind == "HEARTBEAT" and msg.get_srcComponent() == self.target_component:
            self._heartbeat = msg
        elif kind == "STATUSTEXT":
            self.texts.append(StatusText(msg.severity, str(msg.text)))
        if self._tracker is not None and kind in FlightTracker.KINDS:
            self._dispatch(self._tracker.feed(msg))

    def _addressed_to_us(self, msg) -> bool:
        if msg.get_type() not in _MISSION_MESSAGES and msg.get_type() not in ("COMMAND_ACK", "PARAM_VALUE"):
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

    # -- upload details ---------------------------------------------------------

    def _items_for_vehicle(self, mission: Mission) -> dict[MissionType, tuple[MissionItem, ...]]:
        """The items to send per type: seq 0 is home on ArduPilot and only there."""
        items = tuple(mission.items)
        if self.home_at_seq0 and mission.firmware is not Firmware.ARDUPILOT:
            items = (_home_item(mission),) + items
        elif not self.home_at_seq0 and mission.firmware is Firmware.ARDUPILOT and items:
            items = items[1:]
        plan = {MissionType.MISSION: items}
        if mission.fence:
            plan[MissionType.FENCE] = tuple(mission.fence)
        if mission.rally:
            plan[MissionType.RALLY] = tuple(mission.rally)
        return plan

    def _verify(self, mission_type: MissionType, items: Sequence[MissionItem]) -> Comparison:
        got = self.download_items(mission_type, patience=READBACK_PATIENCE)
        comparison = compare(items, got, self.profile, mission_type)
        if not comparison.matches:
            raise _mismatch(comparison)
        return comparison

    def _read_quietly(self, mission_type: MissionType) -> tuple[MissionItem, ...] | None:
        """The vehicle's items of one type, () for a type it does not support, None
        when they cannot be read."""
        try:
            return self.download_items(mission_type, patience=READBACK_PATIENCE)
        except MissionTransferError as err:
            if err.result is MissionResult.UNSUPPORTED and mission_type is not MissionType.MISSION:
                return ()
            log.info("reading the vehicle's %s failed: %s", mission_type.name.lower(), err)
            return None

    def _recover(
        self,
        err: MissionTransferError,
        mission_type: MissionType,
        previous: tuple[MissionItem, ...] | None,
        sent: tuple[MissionItem, ...],
        got: tuple[MissionItem, ...] | None,
        on_failure: OnFailure,
    ) -> UploadFailed:
        """Say what the vehicle holds after a failed upload and, for a mix, restore the
        previous plan or clear it as asked, reading the result back."""
        if got is None:
            got = self._read_quietly(mission_type)
        after = self._classify(previous, sent, got, mission_type)
        now, action = after, ""
        if after.holding is Holding.MIX and on_failure is not OnFailure.LEAVE:
            restore = on_failure is OnFailure.RESTORE and previous is not None and len(previous) > after.first
            action = "restored" if restore else "cleared"
            try:
                if restore:
                    items = tuple(self.profile.sendable(mission_type, item) for item in previous)
                    self._run(self._uploader(mission_type, items))
                else:
                    self._clear_type(mission_type)
            except MissionTransferError as exc:
                verb = "restoring" if restore else "clearing"
                log.warning("%s the %s after a failed upload: %s", verb, mission_type.name.lower(), exc)
            now = self._classify(previous, sent, self._read_quietly(mission_type), mission_type)
        outcome = FailureOutcome(mission_type, after, now, action)
        return UploadFailed(
            f"{err}; {outcome.line()}",
            result=err.result,
            mission_type=mission_type,
            phase=err.phase,
            stopped_at=err.stopped_at,
            outcome=outcome,
        )

    def _classify(self, previous, sent, got, mission_type: MissionType) -> Classification:
        if got is None:
            return Classification(Holding.UNKNOWN, detail="it could not be read back")
        return classify(previous, sent, got, self.profile, mission_type)

    def _uploader(self, mission_type: MissionType, items: Sequence[MissionItem]) -> MissionUploader:
        return MissionUploader(
            items,
            mission_type,
            self.target_system,
            self.target_component,
            fast_recovery=self.fast_recovery,
            rtt=self._rtt,
            **self.transfer_options,
        )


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


def _command_name(command: int) -> str:
    entry = mavlink.enums["MAV_CMD"].get(command)
    return entry.name if entry is not None else str(command)


def _home_item(mission: Mission) -> MissionItem:
    if mission.home is not None:
        lat, lon, alt = mission.home
    else:
        lat = lon = alt = 0.0
    return MissionItem(command=16, frame=0, x=round(lat * 1e7), y=round(lon * 1e7), z=alt)


def _mismatch(comparison: Comparison) -> MissionTransferError:
    diffs = comparison.differences
    return MissionTransferError(
        f"{comparison.mission_type.name.lower()} read back differs from the upload ({len(diffs)} differences; first: {diffs[0]})",
        result=MissionResult.MISMATCH,
        mission_type=comparison.mission_type,
        phase="verify",
        stopped_at=_first_seq(diffs[0]),
    )


def _first_seq(diff: str) -> int | None:
    head = diff.split(":", 1)[0]
    return int(head.removeprefix("item ")) if head.startswith("item ") else None
