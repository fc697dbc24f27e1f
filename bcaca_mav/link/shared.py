"""Several vehicles on one link: one reader, one session per target system.

A telemetry radio or a router carries many vehicles on one connection, each
with its own system id. Two Bridges cannot share a pymavlink connection as it
is: each would read the socket and take (and drop) the other's answers. Here
one thread reads the connection and hands every message to the queue of the
vehicle that sent it (its source system); each vehicle gets a ``Bridge`` whose
connection is that queue, so its transfers, commands and flight monitor run as
they do on a link of their own, and several run at once from threads. Sending
goes through one lock, so that MAVLink's sequence numbers and signing stay one
stream, and one GCS HEARTBEAT a second serves every vehicle.

Vehicles are found by their HEARTBEAT (``discover``); a message from a system
no session was opened for is dropped after its heartbeat is noted.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections import deque
from collections.abc import Iterable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from bcaca_mav.errors import LinkError
from bcaca_mav.link.bridge import MAV_COMP_ID_MISSIONPLANNER, Bridge
from bcaca_mav.link.connection import Beater, open_checked
from bcaca_mav.link.plan_cache import PlanCache
from bcaca_mav.link.signing import SigningCounters
from bcaca_mav.link.transfer import DEFAULT_ITEM_TIMEOUT_S, DEFAULT_RETRIES, DEFAULT_TIMEOUT_S

log = logging.getLogger(__name__)

#: How long the reader blocks on the socket before looking at its stop flag.
READER_POLL_S = 0.1
#: Messages kept for a session that is not reading (a vehicle's telemetry while the
#: others upload); the oldest go first, as a socket buffer would drop them.
SESSION_QUEUE = 20_000
#: After the vehicles asked for are heard, how long discovery still listens for
#: others when it was not told which system ids to expect (a heartbeat is 1 Hz).
EXTRA_VEHICLES_WAIT_S = 1.5


def _is_vehicle_heartbeat(msg) -> bool:
    return msg.get_type() == "HEARTBEAT" and msg.type != mavlink.MAV_TYPE_GCS and msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID


class _Sender:
    """What a session's Bridge sees as ``conn.mav``: sends under the link's lock."""

    def __init__(self, link: SharedLink) -> None:
        self._link = link

    def send(self, msg) -> None:
        self._link.send(msg)

    def signing_counters(self) -> SigningCounters:
        return self._link.signing_counters()


class VehicleChannel:
    """One vehicle's messages, queued by the reader; duck-types the parts of a
    pymavlink connection a Bridge uses (recv_msg, select, mav.send, close)."""

    def __init__(self, link: SharedLink, sysid: int) -> None:
        self.sysid = sysid
        self.mav = _Sender(link)
        self._link = link
        self._queue: deque = deque(maxlen=SESSION_QUEUE)
        self._ready = threading.Condition()

    def put(self, msg) -> None:
        with self._ready:
            self._queue.append(msg)
            self._ready.notify_all()

    def recv_msg(self):
        try:
            return self._queue.popleft()
        except IndexError:
            return None

    def select(self, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` for a message; True when one is there."""
        with self._ready:
            if not self._queue:
                self._ready.wait(timeout_s)
            return bool(self._queue)

    def wake(self) -> None:
        with self._ready:
            self._ready.notify_all()

    def close(self) -> None:
        self._link.release(self.sysid)


class SharedLink:
    """One connection to many vehicles. Use ``SharedLink.open(url)``, then
    ``discover()`` and ``bridge(sysid)`` per vehicle; close it (or use ``with``)."""

    def __init__(self, conn, *, url: str, source_system: int, source_component: int) -> None:
        self._conn = conn
        self.url = url
        self.source_system = source_system
        self.source_component = source_component
        self._send_lock = threading.Lock()
        self._state = threading.Condition()  # guards the heartbeats and sessions below
        self._heartbeats: dict[int, object] = {}  # sysid -> its autopilot's first HEARTBEAT
        self._channels: dict[int, VehicleChannel] = {}
        self.closed = False
        self.error: BaseException | None = None  # why the reader stopped, if not by close()
        self._stop = threading.Event()
        self._reader = threading.Thread(target=self._read, name="mavlink-shared-reader", daemon=True)
        self._beater = Beater(conn, self._send_lock)

    @classmethod
    def open(
        cls,
        url: str,
        *,
        source_system: int = 255,
        source_component: int = MAV_COMP_ID_MISSIONPLANNER,
        signing_key: str | os.PathLike | bytes | None = None,
        baud: int = 57600,
        allow_remote: bool = False,
    ) -> SharedLink:
        """Open ``url`` (the forms Bridge.connect takes, with the same checks) and
        start reading it and sending our HEARTBEAT."""
        conn = open_checked(url, baud, source_system, source_component, signing_key=signing_key, allow_remote=allow_remote)
        shared = cls(conn, url=url, source_system=source_system, source_component=source_component)
        shared._reader.start()
        shared._beater.start()
        return shared

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        self._stop.set()
        self._beater.stop()
        self._reader.join(timeout=2.0)
        with self._state:
            channels = list(self._channels.values())
            self._state.notify_all()
        for channel in channels:
            channel.wake()
        self._conn.close()

    def __enter__(self) -> SharedLink:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- vehicles ----------------------------------------------------------------

    def heard(self) -> dict[int, object]:
        """sysid -> first autopilot HEARTBEAT, of every vehicle heard so far."""
        with self._state:
            return dict(self._heartbeats)

    def discover(self, timeout_s: float, *, sysids: Iterable[int] | None = None, count: int | None = None) -> dict[int, object]:
        """Listen for vehicles: until every one of ``sysids`` is heard, or (without
        them) until ``count`` are heard and then EXTRA_VEHICLES_WAIT_S more for any
        others, or at the latest ``timeout_s``. Returns what was heard (which may
        fall short: the caller says what is missing)."""
        wanted = set(sysids) if sysids is not None else None
        deadline = time.monotonic() + timeout_s
        extra_until: float | None = None
        with self._state:
            while True:
                heard = set(self._heartbeats)
                now = time.monotonic()
                if wanted is not None and wanted <= heard:
                    break
                if wanted is None and count is not None and len(heard) >= count:
                    extra_until = extra_until or min(deadline, now + EXTRA_VEHICLES_WAIT_S)
                    if now >= extra_until:
                        break
                if now >= deadline or self.closed:
                    break
                self._state.wait(min(deadline, extra_until or deadline) - now)
            return dict(self._heartbeats)

    def bridge(
        self,
        sysid: int,
        *,
        transfer_timeout_s: float = DEFAULT_TIMEOUT_S,
        item_timeout_s: float = DEFAULT_ITEM_TIMEOUT_S,
        retries: int = DEFAULT_RETRIES,
        fast_recovery: bool | None = None,
        plan_cache: PlanCache | None = None,
    ) -> Bridge:
        """A Bridge to the vehicle ``sysid`` (already heard: see discover) over this
        link; closing it ends its session, not the link."""
        with self._state:
            heartbeat = self._heartbeats.get(sysid)
            if heartbeat is None:
                raise LinkError(f"{self.url}: no HEARTBEAT heard from system {sysid}")
            if sysid in self._channels:
                raise LinkError(f"{self.url}: system {sysid} already has a session on this link")
            channel = self._channels[sysid] = VehicleChannel(self, sysid)
        return Bridge(
            channel,
            heartbeat,
            url=f"{self.url} system {sysid}",
            source_system=self.source_system,
            source_component=self.source_component,
            timeout_s=transfer_timeout_s,
            item_timeout_s=item_timeout_s,
            retries=retries,
            fast_recovery=fast_recovery,
            plan_cache=plan_cache,
        )

    def release(self, sysid: int) -> None:
        with self._state:
            self._channels.pop(sysid, None)

    # -- the wire ----------------------------------------------------------------

    def send(self, msg) -> None:
        if self.closed:
            raise LinkError(f"{self.url}: the link is closed")
        with self._send_lock:
            self._conn.mav.send(msg)

    def signing_counters(self) -> SigningCounters:
        return self._conn.mav.signing_counters()

    def _read(self) -> None:
        try:
            while not self._stop.is_set():
                msg = self._conn.recv_msg()
                if msg is None:
                    self._conn.select(READER_POLL_S)
                    continue
                if msg.get_type() == "BAD_DATA":
                    continue
                self._deliver(msg)
        except (OSError, ValueError) as exc:  # the socket went away under us
            if not self._stop.is_set():
                self.error = exc
                log.warning("%s: reading the link failed: %s", self.url, exc)
        finally:
            self.closed = self.closed or self.error is not None
            with self._state:
                channels = list(self._channels.values())
                self._state.notify_all()
            for channel in channels:
                channel.wake()

    def _deliver(self, msg) -> None:
        sysid = msg.get_srcSystem()
        if sysid == self.source_system:
            return  # our own voice, echoed back by a router
        with self._state:
            if _is_vehicle_heartbeat(msg) and sysid not in self._heartbeats:
                self._heartbeats[sysid] = msg
                log.info("%s: vehicle system %d heard", self.url, sysid)
                self._state.notify_all()
            channel = self._channels.get(sysid)
        if channel is not None:
            channel.put(msg)
