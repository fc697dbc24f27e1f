"""The transport: a pymavlink connection speaking MAVLink 2 through our codec,
our HEARTBEAT from a thread, and the wait for the vehicle's first HEARTBEAT.

Every pymavlink ``mavutil`` connection call of the package lives here.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import logging
import os
import socket
import threading
import time
from collections import deque

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from bcaca_mav.errors import ConfigError, LinkError
from bcaca_mav.link.signing import SigningCounters, load_signing_key
from bcaca_mav.link.url import LinkUrl, is_loopback, parse_link_url

log = logging.getLogger(__name__)

LOOPBACK = "127.0.0.1"


class Codec(mavlink.MAVLink):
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
        self._refused = {"unsigned": 0, "bad_signature": 0, "replayed": 0}
        self._accepted = 0

    def signing_counters(self) -> SigningCounters:
        return SigningCounters(accepted=self._accepted, **self._refused)

    def decode(self, msgbuf: bytearray):
        if self.signing.secret_key is not None:
            signed = msgbuf[0] == mavlink.PROTOCOL_MARKER_V2 and bool(msgbuf[2] & mavlink.MAVLINK_IFLAG_SIGNED)
            try:
                msg = super().decode(msgbuf)
            except mavlink.MAVError:
                if not signed and self.signing.allow_unsigned_callback is None:
                    self._refused["unsigned"] += 1
                raise
            self._accepted += 1
            return msg
        return super().decode(msgbuf)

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
            self._refused["bad_signature"] += 1
            return False
        if not super().check_signature(msgbuf, srcSystem, srcComponent):
            self._refused["replayed"] += 1
            return False
        return True


def local_address_for(host: str, port: int, url: str) -> str:
    """The address of the local interface that traffic to ``host`` leaves from (a UDP
    socket's connect() picks the route and sends nothing). A host name that does
    not resolve is bad input; no route to the host is a link error."""
    try:
        infos = socket.getaddrinfo(host, port, socket.AF_INET, socket.SOCK_DGRAM)
    except (socket.gaierror, UnicodeError) as exc:
        raise ConfigError(f"{url}: cannot resolve the host {host!r} ({exc})") from None
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        try:
            probe.connect(infos[0][4])
        except OSError as exc:
            raise LinkError(f"{url}: no route to {host} ({exc})") from None
        return probe.getsockname()[0]


def open_checked(
    url: str,
    baud: int,
    source_system: int,
    source_component: int,
    *,
    signing_key: str | os.PathLike | bytes | None = None,
    allow_remote: bool = False,
):
    """``url`` opened as open_connection does, after the checks every link gets: one
    that other machines could reach needs ``allow_remote``, and a signing key (a key
    file's path, or 32 raw bytes) turns on MAVLink 2 signing both ways."""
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
    conn = open_connection(link, url, source_system, source_component)
    if key is not None:
        conn.setup_signing(key, sign_outgoing=True)
    return conn


def open_connection(link: LinkUrl, url: str, source_system: int, source_component: int):
    if link.scheme in ("udpout", "tcp"):
        # Before any socket or heartbeat: a name that does not resolve is a typo, not a silent vehicle.
        local = local_address_for(link.host, link.port, url)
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
    if link.scheme == "udpout":
        # Otherwise the OS binds our end to every interface at the first send, and
        # anyone on any network could talk to the bridge through it: bind the one
        # interface the vehicle is reached through (loopback for a local vehicle).
        conn.port.bind((LOOPBACK if is_loopback(link.host) else local, 0))
    # MAVLink 2 from the first byte, whatever the environment said when
    # pymavlink was imported: our own codec instance, no auto-switching.
    conn.mav = Codec(conn, srcSystem=source_system, srcComponent=source_component)
    conn.mav.datagrams = link.scheme.startswith("udp")
    conn.mav.robust_parsing = True
    conn.WIRE_PROTOCOL_VERSION = "2.0"
    conn.first_byte = False
    return conn


class Beater:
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


def wait_vehicle_heartbeat(conn, target_system: int | None, timeout_s: float, url: str):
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
