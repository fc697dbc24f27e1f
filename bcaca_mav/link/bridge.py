"""A vehicle over MAVLink: pymavlink's connection wired to the transfer state machines.

``Bridge.connect(url)`` opens the link (``udpin:``, ``udpout:``, ``tcp:``,
``tcpin:``, or a serial device ``/dev/ttyUSB0`` with ``baud``), speaks MAVLink 2
as system 255 / component 190 (MAV_COMP_ID_MISSIONPLANNER) unless told
otherwise, sends a GCS HEARTBEAT every second, and waits for the vehicle's
HEARTBEAT: that picks the target (system, component) and the firmware
(ArduPilot keeps home at mission seq 0; PX4 and others do not).

Every pymavlink ``mavutil`` call of the package lives in this module. The loop
that drives a state machine is short: block on the socket until a message
arrives or the machine's deadline passes, feed it, send what it returns.
Units: degrees, metres, seconds, as the names say.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import ipaddress
import logging
import math
import os
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from bcaca_mav.errors import ConfigError, LinkError, MissionTransferError
from bcaca_mav.link.command import CommandSender
from bcaca_mav.link.results import MissionResult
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
from bcaca_mav.link.verify import mission_differences
from bcaca_mav.mission.items import Firmware, Mission, MissionItem, MissionType

log = logging.getLogger(__name__)

MAV_COMP_ID_MISSIONPLANNER = 190
LOOPBACK = "127.0.0.1"
#: During a transfer, how long to poll for the vehicle's answer before sleeping.
TRANSFER_SPIN_S = 0.002
# The read-back after an upload the vehicle has just answered gets this many times
# the retries: a silence then is the link's losses, not a vehicle gone, and giving
# up early would leave the user not knowing what the vehicle holds.
READBACK_PATIENCE = 4
_SAFETY_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
_NETWORK_SCHEMES = ("udpin:", "udpout:", "udp:", "udpbcast:", "tcp:", "tcpin:")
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
    distance_m: float  # flown since monitor() started
    elapsed_s: float


@dataclass(frozen=True)
class UploadReport:
    counts: dict[MissionType, int]  # items uploaded per type
    verified: bool  # read back and compared item by item
    elapsed_s: float
    opaque_ids: dict[MissionType, int] = field(default_factory=dict)


@dataclass(frozen=True)
class FlightReport:
    waypoints_reached: tuple[int, ...]
    flight_time_s: float
    track: tuple[tuple[float, float, float], ...]  # (lat_deg, lon_deg, relative_alt_m)
    distance_m: float
    mission_completed: bool  # the last item was reached
    landed: bool
    disarmed: bool
    timed_out: bool


FlightEvent = MissionCurrent | ItemReached | Position


def load_signing_key(path: str | os.PathLike) -> bytes:
    """The 32-byte key in a text file of exactly 64 hex characters (whitespace allowed)."""
    try:
        text = Path(path).read_text(encoding="ascii")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read the signing key ({exc})") from exc
    hexdigits = "".join(text.split())
    if len(hexdigits) != 64:
        raise ConfigError(f"{path}: a signing key is 64 hex characters (32 bytes), found {len(hexdigits)}")
    try:
        return bytes.fromhex(hexdigits)
    except ValueError as exc:
        raise ConfigError(f"{path}: the signing key is not hexadecimal") from exc


class _Codec(mavlink.MAVLink):
    """pymavlink's MAVLink 2 codec with two fixes.

    The signature is checked before its timestamp is remembered: pymavlink records
    a stream's timestamp first, so that one forged packet with a far-future
    timestamp, made without the key, had every genuine packet of that stream
    refused as a replay from then on.

    On a datagram link (``datagrams``), a frame torn at the end of a datagram is
    dropped when the next datagram arrives: UDP never splits a frame, and pymavlink
    would wait for the rest of it, swallowing the genuine frames that follow (30
    bytes of 0xFD, a frame of 253 announced bytes, stalled an upload for 2 s).
    """

    datagrams = False

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._ready: deque = deque()  # complete frames of an earlier datagram, not yet handed out

    def parse_char(self, c):
        if not self.datagrams:
            return super().parse_char(c)
        if len(c):
            while (msg := super().parse_char(b"")) is not None:
                self._ready.append(msg)
            self.buf, self.buf_index = bytearray(), 0
            self.expected_length, self.have_prefix_error = mavlink.HEADER_LEN_V1 + 2, False
        if not self._ready:
            return super().parse_char(c)
        if len(c) and (msg := super().parse_char(c)) is not None:
            self._ready.append(msg)
        return self._ready.popleft()

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:
        digest = hashlib.sha256(self.signing.secret_key + bytes(msgbuf[:-6])).digest()[:6]
        if digest != bytes(msgbuf[-6:]):
            return False
        return super().check_signature(msgbuf, srcSystem, srcComponent)


@dataclass(frozen=True)
class LinkUrl:
    """A link as ``Bridge.connect`` takes it: scheme (udpin, udpout, udp, udpbcast, tcp,
    tcpin, or serial), host and port (network), device and baud (serial)."""

    scheme: str
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 57600

    @property
    def listens(self) -> bool:
        """Whether we bind a socket that others send to (pymavlink's udp: is udpin:)."""
        return self.scheme in ("udpin", "udp", "tcpin")

    @property
    def reaches_other_machines(self) -> bool:
        """Listening on, or broadcasting to, an address other than this machine's loopback."""
        if self.scheme == "udpbcast":
            return True
        return self.listens and not _is_loopback(self.host)

    @property
    def pymavlink_device(self) -> str:
        if self.scheme == "serial":
            return self.device
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{self.scheme}:{host}:{self.port}"


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def parse_link_url(url: str, baud: int = 57600) -> LinkUrl:
    """Check a link's URL before pymavlink sees it (it raises bare ValueErrors, or
    OverflowError for a port past 65535); ConfigError says what is valid."""
    usage = ("use udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT "
             "or a serial device such as /dev/ttyUSB0 (optionally :BAUD)")
    device = url.removeprefix("serial:")
    if not device.startswith(_NETWORK_SCHEMES):
        if not device.startswith(("/", "COM")):
            raise ConfigError(f"{url}: unknown link; {usage}")
        head, _, tail = device.rpartition(":")
        if head and head.startswith(("/", "COM")):
            if not tail.isdigit() or int(tail) <= 0:
                raise ConfigError(f"{url}: the baud rate after the device must be a whole number > 0, got {tail!r}")
            device, baud = head, int(tail)  # /dev/ttyUSB0:57600
        return LinkUrl("serial", device=device, baud=baud)
    scheme, _, rest = device.partition(":")
    host, sep, port_text = rest.rpartition(":")
    host = host.removeprefix("[").removesuffix("]")
    if not sep or not host:
        raise ConfigError(f"{url}: expected {scheme}:HOST:PORT, e.g. {scheme}:127.0.0.1:14550")
    if ":" in host:
        raise ConfigError(f"{url}: pymavlink's network links take IPv4 addresses or host names, not IPv6")
    lowest = 0 if scheme in ("udpin", "udp", "tcpin") else 1
    if not (port_text.isascii() and port_text.isdigit()) or not lowest <= int(port_text) <= 65535:
        raise ConfigError(f"{url}: the port must be a whole number in {lowest}..65535, got {port_text!r}")
    if scheme in ("udpin", "udp", "tcpin") and not _is_ip(host) and host != "localhost":
        raise ConfigError(f"{url}: a listening address must be an IP address or localhost, got {host!r}")
    return LinkUrl(scheme, host=host, port=int(port_text), baud=baud)


def _is_ip(host: str) -> bool:
    try:
        ipaddress.ip_address(host)
    except ValueError:
        return False
    return True


def _open(link: LinkUrl, url: str, source_system: int, source_component: int):
    # pymavlink prints its connection attempts ("... sleeping"); the library does not.
    chatter = io.StringIO()
    try:
        with contextlib.redirect_stdout(chatter):
            conn = mavutil.mavlink_connection(
                link.pymavlink_device,
                baud=link.baud,
                source_system=source_system,
                source_component=source_component,
                dialect="ardupilotmega",
                autoreconnect=False,
            )
    except (OSError, ValueError, OverflowError) as exc:
        raise LinkError(f"{url}: cannot open the link ({exc})") from exc
    finally:
        if chatter.getvalue().strip():
            log.debug("pymavlink: %s", chatter.getvalue().strip())
    if link.scheme == "udpout" and _is_loopback(link.host):
        # Otherwise the OS binds our end to every interface at the first send, and
        # anyone on the network could talk to the bridge through it.
        conn.port.bind((LOOPBACK, 0))
    # MAVLink 2 from the first byte, whatever the environment said when
    # pymavlink was imported: our own codec instance, no auto-switching.
    conn.mav = _Codec(conn, srcSystem=source_system, srcComponent=source_component)
    conn.mav.datagrams = link.scheme.startswith("udp")
    conn.mav.robust_parsing = True
    conn.WIRE_PROTOCOL_VERSION = "2.0"
    conn.first_byte = False
    return conn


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
        self.home_at_seq0 = self.firmware is Firmware.ARDUPILOT
        self.transfer_options = {
            "timeout_s": timeout_s,
            "item_timeout_s": item_timeout_s,
            "retries": retries,
        }
        self._heartbeat = heartbeat
        self._rtt: tuple[float, float] | None = None  # measured by each transfer, reused by the next
        self._latest: dict[str, object] = {}
        self._flight_log: deque | None = None  # flight messages kept for monitor()
        self._send_lock = threading.Lock()
        self._stop = threading.Event()
        self._beater: threading.Thread | None = None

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
        signing_key: str | os.PathLike | bytes | None = None,
        baud: int = 57600,
        transfer_timeout_s: float = DEFAULT_TIMEOUT_S,
        item_timeout_s: float = DEFAULT_ITEM_TIMEOUT_S,
        retries: int = DEFAULT_RETRIES,
        fast_recovery: bool = False,
        allow_remote: bool = False,
    ) -> Bridge:
        """Open ``url`` and wait up to ``timeout_s`` for a vehicle's HEARTBEAT.

        ``target_system`` picks one vehicle when several share the link.
        ``signing_key`` (a key file's path, or 32 raw bytes) turns on MAVLink 2
        signing both ways: unsigned messages are then dropped. The transfer
        options are the mission protocol's timeouts and retries (spec defaults);
        ``fast_recovery`` lets uploads adapt them to the measured round trip (see
        bcaca_mav.link.transfer), for slow lossy radios. Listening anywhere but
        loopback (udpin:0.0.0.0:14550) or broadcasting needs ``allow_remote``.
        """
        link = parse_link_url(url, baud)
        if link.reaches_other_machines:
            if not allow_remote:
                raise ConfigError(
                    f"{url}: listens on {link.host or 'the network'}, reachable from other machines; "
                    "pass --allow-remote (allow_remote=True) to do so, or listen on 127.0.0.1"
                )
            log.warning("%s: listening where other machines can reach the bridge", url)
        key = None
        if signing_key is not None:
            key = signing_key if isinstance(signing_key, bytes) else load_signing_key(signing_key)
            if len(key) != 32:
                raise ConfigError("a signing key is 32 bytes")
        conn = _open(link, url, source_system, source_component)
        if key is not None:
            conn.setup_signing(key, sign_outgoing=True)
        probe = _Beater(conn, threading.Lock())
        probe.start()
        try:
            heartbeat = _wait_vehicle_heartbeat(conn, target_system, timeout_s, url)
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
        bridge._beater = _Beater(conn, bridge._send_lock)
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
    ) -> UploadReport:
        """Upload the mission (and its fence and rally points when it has them), then
        read each back and compare item by item. Any failure or mismatch raises
        MissionTransferError; it never passes silently."""
        started = time.monotonic()
        plan = self._items_for_vehicle(mission)
        opaque_ids = {mt: self._upload_type(mt, items, on_progress) for mt, items in plan.items()}
        if verify:
            self.verify(mission)
        return UploadReport(
            counts={mt: len(items) for mt, items in plan.items()},
            verified=verify,
            elapsed_s=time.monotonic() - started,
            opaque_ids=opaque_ids,
        )

    def upload_items(
        self,
        mission_type: MissionType,
        items: Sequence[MissionItem],
        *,
        verify: bool = True,
        on_progress: Callable[[TransferProgress], None] | None = None,
    ) -> int:
        """Upload one mission type's items as they are (seq 0 included: on ArduPilot it
        is home), then read them back and compare; the vehicle's opaque plan id (0 when
        it has none). The other types on the vehicle are left alone."""
        mission_type = MissionType(mission_type)
        items = tuple(items)
        opaque_id = self._upload_type(mission_type, items, on_progress)
        if verify:
            self._verify(mission_type, items)
        return opaque_id

    def _upload_type(self, mission_type: MissionType, items: tuple[MissionItem, ...], on_progress) -> int:
        uploader = MissionUploader(
            items,
            mission_type,
            self.target_system,
            self.target_component,
            fast_recovery=self.fast_recovery,
            rtt=self._rtt,
            **self.transfer_options,
        )
        try:
            return self._run(uploader, on_progress).opaque_id
        except MissionTransferError as err:
            if not (uploader.sent_all and self._upload_landed_anyway(err, items)):
                raise self._explain_upload_failure(err) from None
            return 0

    def verify(self, mission: Mission) -> None:
        """Read back each type the mission has and compare item by item; a difference
        raises MissionTransferError (result MISMATCH, phase "verify")."""
        for mt, items in self._items_for_vehicle(mission).items():
            self._verify(mt, items)

    def download_items(
        self,
        mission_type: MissionType = MissionType.MISSION,
        *,
        on_progress: Callable[[TransferProgress], None] | None = None,
        patience: int = 1,
    ) -> tuple[MissionItem, ...]:
        """The vehicle's items of one type. ``patience`` multiplies the retries."""
        options = {**self.transfer_options, "retries": self.transfer_options["retries"] * patience}
        downloader = MissionDownloader(
            mission_type, self.target_system, self.target_component, fast_recovery=self.fast_recovery, rtt=self._rtt, **options
        )
        return self._run(downloader, on_progress).items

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

    def clear(self, mission_type: MissionType | None = None) -> None:
        """Clear one mission type, or all three (None); a fence or rally type the
        vehicle does not support counts as clear."""
        for mt in MissionType if mission_type is None else (MissionType(mission_type),):
            clearer = MissionClearer(
                mt,
                self.target_system,
                self.target_component,
                timeout_s=self.transfer_options["timeout_s"],
                retries=self.transfer_options["retries"],
            )
            try:
                self._run(clearer)
            except MissionTransferError as err:
                unsupported = err.result is MissionResult.UNSUPPORTED
                if mission_type is not None or mt is MissionType.MISSION or not unsupported:
                    raise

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
        sender = CommandSender(
            command,
            params,
            self.target_system,
            self.target_component,
            timeout_s=timeout_s,
            retries=retries,
        )
        self._send_all(sender.start(time.monotonic()))
        while not sender.finished:
            self._step(sender)
        if sender.result != "ACCEPTED":
            name = mavlink.enums["MAV_CMD"].get(command)
            label = name.name if name is not None else str(command)
            raise LinkError(f"{label} refused: {sender.result}")

    def arm(self, *, timeout_s: float = 5.0) -> None:
        """Arm, confirmed by HEARTBEAT; from here on monitor() sees the whole flight."""
        self._flight_log = deque()
        self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1,))
        self._wait_for(lambda: self.armed, timeout_s, "the vehicle did not report armed")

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

    def monitor(
        self,
        *,
        timeout_s: float = 600.0,
        on_event: Callable[[FlightEvent], None] | None = None,
    ) -> FlightReport:
        """Follow MISSION_CURRENT, MISSION_ITEM_REACHED and GLOBAL_POSITION_INT until the
        vehicle has landed and disarmed after flying, or ``timeout_s`` passes.

        Messages are recorded from arm() on, so a flight that went on (or even ended)
        while arm(), set_mode() or start_mission() waited is reported in full."""
        if self._flight_log is None:
            self._flight_log = deque()
        log_, flight = self._flight_log, _FlightTracker(self.target_component, self.armed)
        deadline = time.monotonic() + timeout_s
        timed_out = False
        try:
            while not flight.ended:
                if not log_:
                    left = deadline - time.monotonic()
                    if left <= 0:
                        timed_out = True
                        break
                    msg = self._recv(min(0.2, left))
                    if msg is not None:
                        self._observe(msg)
                    continue
                event = flight.feed(log_.popleft())
                if event is not None and on_event is not None:
                    on_event(event)
        finally:
            self._flight_log = None
        return flight.report(timed_out)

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
        if kind == "HEARTBEAT" and msg.get_srcComponent() == self.target_component:
            self._heartbeat = msg
        if self._flight_log is not None and kind in _FlightTracker.KINDS:
            self._flight_log.append(msg)

    def _addressed_to_us(self, msg) -> bool:
        if msg.get_type() not in _MISSION_MESSAGES and msg.get_type() != "COMMAND_ACK":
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
            msg = self._recv(min(left, 0.2))
            if msg is not None:
                self._observe(msg)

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

    def _verify(self, mission_type: MissionType, items: Sequence[MissionItem]) -> None:
        got = self.download_items(mission_type, patience=READBACK_PATIENCE)
        diffs = mission_differences(items, got, ardupilot=self.home_at_seq0)
        if diffs:
            raise MissionTransferError(
                f"{mission_type.name.lower()} read back differs from the upload ({len(diffs)} differences; first: {diffs[0]})",
                result=MissionResult.MISMATCH,
                mission_type=mission_type,
                phase="verify",
                stopped_at=_first_seq(diffs[0]),
            )

    def _upload_landed_anyway(self, err: MissionTransferError, items) -> bool:
        """True when only the final ACK went missing and the vehicle holds the items
        (the last ones may have gone out ahead of any request, with fast recovery)."""
        if err.result is not MissionResult.TIMEOUT:
            return False
        try:
            got = self.download_items(err.mission_type, patience=READBACK_PATIENCE)
        except MissionTransferError:
            return False
        if mission_differences(items, got, ardupilot=self.home_at_seq0):
            return False
        log.warning("%s; the read-back matches the upload, so it did land", err)
        return True

    def _explain_upload_failure(self, err: MissionTransferError) -> MissionTransferError:
        mt = err.mission_type
        rejected = err.result.on_wire
        if err.result is MissionResult.CANCELLED:
            note = ""
        elif rejected and not self.home_at_seq0:
            note = "; per the protocol the vehicle keeps its previous items"
        else:
            note = self._what_the_vehicle_holds(mt)
        return MissionTransferError(
            f"{err}{note}",
            result=err.result,
            mission_type=mt,
            phase=err.phase,
            stopped_at=err.stopped_at,
        )

    def _what_the_vehicle_holds(self, mission_type: MissionType) -> str:
        try:
            got = self.download_items(mission_type)
        except MissionTransferError as exc:
            return f"; what the vehicle holds now is unknown ({exc.result.name} reading it back)"
        atomic = "" if not self.home_at_seq0 else " (ArduPilot does not replace it atomically)"
        return f"; the vehicle now holds {len(got)} {mission_type.name.lower()} items{atomic}"


class _FlightTracker:
    """Turns flight messages, in the order received, into events and a FlightReport."""

    KINDS = frozenset({"MISSION_CURRENT", "MISSION_ITEM_REACHED", "GLOBAL_POSITION_INT", "HEARTBEAT"})

    def __init__(self, component: int, armed: bool) -> None:
        self.component = component
        self.armed = armed
        self.flew = armed
        self.ended = False
        self.reached: list[int] = []
        self.track: list[tuple[float, float, float]] = []
        self.distance_m = 0.0
        self.total = 0
        self.current: int | None = None
        self.t_first: float | None = None
        self.t_armed: float | None = time.time() if armed else None
        self.t_end: float | None = None
        # The vehicle's own clock (GLOBAL_POSITION_INT.time_boot_ms): flight time
        # is the vehicle's, which is not the wall clock's on a simulator that
        # runs faster than real time.
        self.boot_s: float | None = None
        self.boot_armed_s: float | None = None
        self.boot_end_s: float | None = None
        # Flight time is airborne time: from the first to the last position
        # sample that was off the ground or moving (HEARTBEAT, which says when
        # the vehicle disarmed, comes only once a wall second).
        self.airborne_first_s: float | None = None
        self.airborne_last_s: float | None = None

    def feed(self, msg) -> FlightEvent | None:
        stamp = getattr(msg, "_timestamp", None) or time.time()
        if self.t_first is None:
            self.t_first = stamp
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            if msg.get_srcComponent() == self.component:
                self.armed = bool(msg.base_mode & _SAFETY_ARMED)
                if self.armed and not self.flew:
                    self.flew, self.t_armed = True, stamp
                    self.boot_armed_s = self.boot_s
                if self.flew and not self.armed:
                    self.ended, self.t_end = True, stamp
                    self.boot_end_s = self.boot_s
            return None
        if kind == "MISSION_CURRENT":
            self.total = max(self.total, getattr(msg, "total", 0))
            if msg.seq == self.current:
                return None
            self.current = msg.seq
            return MissionCurrent(msg.seq, self.total)
        if kind == "MISSION_ITEM_REACHED":
            if self.reached and self.reached[-1] == msg.seq:
                return None
            self.reached.append(msg.seq)
            return ItemReached(msg.seq)
        point = (msg.lat / 1e7, msg.lon / 1e7, msg.relative_alt / 1000.0)
        self.boot_s = msg.time_boot_ms / 1000.0
        if self.flew and self.boot_armed_s is None:
            self.boot_armed_s = self.boot_s
        moving = math.hypot(msg.vx, msg.vy, msg.vz) > 10  # cm/s
        if self.flew and (point[2] > 0.2 or moving):
            if self.airborne_first_s is None:
                self.airborne_first_s = self.boot_s
            self.airborne_last_s = self.boot_s
        if self.track:
            self.distance_m += _distance_m(self.track[-1], point)
        self.track.append(point)
        start = self.boot_armed_s if self.boot_armed_s is not None else self.boot_s
        return Position(*point, self.distance_m, self.boot_s - start)

    def report(self, timed_out: bool) -> FlightReport:
        last = self.total - 1
        if self.airborne_first_s is not None and self.airborne_last_s is not None:
            flight_time_s = self.airborne_last_s - self.airborne_first_s
        elif self.boot_armed_s is not None and self.boot_s is not None:
            end_boot = self.boot_end_s if self.boot_end_s is not None else self.boot_s
            flight_time_s = max(0.0, end_boot - self.boot_armed_s)
        else:
            end = self.t_end if self.t_end is not None else time.time()
            flight_time_s = 0.0 if self.t_armed is None else end - self.t_armed
        return FlightReport(
            waypoints_reached=tuple(self.reached),
            flight_time_s=flight_time_s,
            track=tuple(self.track),
            distance_m=self.distance_m,
            mission_completed=self.total > 0 and (last in self.reached or self.current == self.total),
            landed=not self.armed and (not self.track or self.track[-1][2] < 1.0),
            disarmed=not self.armed,
            timed_out=timed_out,
        )


class _Beater:
    """Our HEARTBEAT once a second, from a thread, while the link is open."""

    def __init__(self, conn, lock: threading.Lock, period_s: float = 1.0) -> None:
        self._conn = conn
        self._lock = lock
        self._period_s = period_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="mavlink-heartbeat", daemon=True)
        self._msg = mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE, 3
        )

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)

    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                with self._lock:
                    self._conn.mav.send(self._msg)
            except OSError as exc:
                log.debug("heartbeat not sent: %s", exc)
            self._stop.wait(self._period_s)


def _wait_vehicle_heartbeat(conn, target_system: int | None, timeout_s: float, url: str):
    deadline = time.monotonic() + timeout_s
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            who = f"system {target_system}" if target_system is not None else "a vehicle"
            raise LinkError(f"{url}: no HEARTBEAT from {who} within {timeout_s:g} s")
        msg = conn.recv_msg()
        if msg is None:
            conn.select(min(left, 0.2))
            continue
        if msg.get_type() != "HEARTBEAT":
            continue
        if msg.type == mavlink.MAV_TYPE_GCS or msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID:
            continue
        if target_system is not None and msg.get_srcSystem() != target_system:
            continue
        return msg


def _home_item(mission: Mission) -> MissionItem:
    if mission.home is not None:
        lat, lon, alt = mission.home
    else:
        lat = lon = alt = 0.0
    return MissionItem(command=16, frame=0, x=round(lat * 1e7), y=round(lon * 1e7), z=alt)


def _distance_m(a: tuple[float, float, float], b: tuple[float, float, float]) -> float:
    """Equirectangular distance: plenty for consecutive positions a second apart."""
    lat = math.radians((a[0] + b[0]) / 2)
    dx = math.radians(b[1] - a[1]) * math.cos(lat) * 6371008.8
    dy = math.radians(b[0] - a[0]) * 6371008.8
    return math.hypot(dx, dy, b[2] - a[2])


def _first_seq(diff: str) -> int | None:
    head = diff.split(":", 1)[0]
    return int(head.removeprefix("item ")) if head.startswith("item ") else None
