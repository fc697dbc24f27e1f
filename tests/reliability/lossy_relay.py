"""A lossy UDP relay between a ground station and a vehicle, both on 127.0.0.1.

    relay = LossyRelay(("127.0.0.1", 14550), up=Faults(drop=0.1), down=Faults(drop=0.1), seed=1)
    with relay:
        Bridge.connect(relay.url)      # the ground station talks to the relay

The relay listens on one socket for the ground station and forwards from a
second socket to the vehicle, so the vehicle sees it as one client. Each
direction runs the simulator's own fault model (sim.faults: drop, duplicate,
reorder, delay, optionally a baud rate) with its own seeded
``numpy.random.Generator``: the bridge's traffic is mangled independently of
the vehicle's, and the fault draws repeat per seed (thread timing still
varies). Datagrams are forwarded whole (pymavlink and the simulator send one
MAVLink frame a datagram); at most MAX_HELD are in flight, more are dropped,
as a radio's full buffer would.

Mission-protocol messages are parsed as they come in, before any fault, so
that resends can be counted: a MISSION_COUNT, MISSION_REQUEST(_INT),
MISSION_ITEM(_INT) or MISSION_REQUEST_LIST with the same (type, mission_type,
seq) as one already seen since the last ``mark()`` was sent again by its
sender, not copied by the relay.
"""

from __future__ import annotations

import select
import socket
import threading
import time
from collections import Counter

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sim.faults import ChannelStats, FaultProfile, FaultyChannel

Faults = FaultProfile  # drop, duplicate, reorder (probabilities), delay_ms, baud, reorder_hold_ms
LOOPBACK = "127.0.0.1"
MAX_HELD = 4096
_COUNTED = frozenset(
    {"MISSION_COUNT", "MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ITEM", "MISSION_ITEM_INT", "MISSION_REQUEST_LIST"}
)


def _held(stats: ChannelStats) -> int:
    return stats.sent - stats.dropped - stats.overflowed + stats.duplicated - stats.delivered


class _Direction:
    """One way through the relay: the fault model, plus resend counting."""

    def __init__(self, faults: Faults, rng: np.random.Generator) -> None:
        self.channel = FaultyChannel(faults, rng)
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True
        self.seen: Counter = Counter()
        self.resent = 0  # mission-protocol messages sent again by their sender (see mark())
        self.refused = 0  # dropped because MAX_HELD packets were in flight

    @property
    def stats(self) -> ChannelStats:
        return self.channel.stats

    def count(self, data: bytes) -> None:
        try:
            msgs = self.parser.parse_buffer(data) or []
        except mavlink.MAVError:
            return
        for msg in msgs:
            kind = msg.get_type()
            if kind in _COUNTED:
                key = (kind, getattr(msg, "mission_type", 0), getattr(msg, "seq", None))
                self.resent += bool(self.seen[key])
                self.seen[key] += 1


class LossyRelay:
    """A threaded UDP forwarder with faults each way; ``url`` is what the ground station connects to."""

    def __init__(self, vehicle: tuple[str, int] | None, *, up: Faults | None = None, down: Faults | None = None,
                 seed: int | None = None, vehicle_port: int = 0) -> None:
        """``vehicle``: where the vehicle listens; None for a vehicle that sends first
        (ArduPilot SITL's ``--serial1 udpclient:127.0.0.1:PORT``): the relay then listens
        on ``vehicle_port`` and answers whoever sent to it last."""
        if vehicle is not None and vehicle[0] != LOOPBACK:
            raise ValueError(f"the relay only forwards to {LOOPBACK}, got {vehicle[0]}")
        self.vehicle = None if vehicle is None else (vehicle[0], int(vehicle[1]))
        self._learn_vehicle = vehicle is None
        rng_up, rng_down = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2))
        self._up = _Direction(up or Faults(), rng_up)  # ground station -> vehicle
        self._down = _Direction(down or Faults(), rng_down)  # vehicle -> ground station
        self._gcs_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._veh_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._gcs_sock.bind((LOOPBACK, 0))
        self._veh_sock.bind((LOOPBACK, vehicle_port))
        for s in (self._gcs_sock, self._veh_sock):
            s.setblocking(False)
        self._gcs_addr: tuple[str, int] | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._wake_r, self._wake_w = socket.socketpair()
        self._thread = threading.Thread(target=self._run, name="lossy-relay", daemon=True)

    @property
    def url(self) -> str:
        return f"udpout:{LOOPBACK}:{self._gcs_sock.getsockname()[1]}"

    @property
    def up(self) -> ChannelStats:
        return self._up.stats

    @property
    def down(self) -> ChannelStats:
        return self._down.stats

    def mark(self) -> int:
        """Start counting resends afresh (call before each transfer); the resends since the last mark."""
        with self._lock:
            total = self._up.resent + self._down.resent
            for d in (self._up, self._down):
                d.seen.clear()
                d.resent = 0
        return total

    def drain(self, timeout_s: float = 2.0) -> bool:
        """Wait until no packet is in flight; True if that happened in time."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            with self._lock:
                if not (_held(self._up.stats) or _held(self._down.stats)):
                    return True
            time.sleep(0.005)
        return False

    def start(self) -> LossyRelay:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._wake_w.send(b"x")
        self._thread.join(timeout=5.0)
        for s in (self._gcs_sock, self._veh_sock, self._wake_r, self._wake_w):
            s.close()

    def __enter__(self) -> LossyRelay:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # -- the loop ----------------------------------------------------------------

    def _run(self) -> None:
        socks = [self._gcs_sock, self._veh_sock, self._wake_r]
        while not self._stop.is_set():
            with self._lock:
                dues = [d for d in (self._up.channel.next_due(), self._down.channel.next_due()) if d is not None]
            wait_s = min(0.05, max(0.0, min(dues) - time.monotonic())) if dues else 0.05
            ready, _, _ = select.select(socks, [], [], wait_s)
            for sock in ready:
                if sock is self._wake_r:
                    self._wake_r.recv(64)
                else:
                    self._read(sock, time.monotonic())
            self._deliver(time.monotonic())

    def _read(self, sock: socket.socket, now: float) -> None:
        for _ in range(256):
            try:
                data, addr = sock.recvfrom(65536)
            except BlockingIOError:
                return
            except OSError:
                continue  # ICMP port unreachable from an earlier send: says nothing about this one
            if sock is self._gcs_sock:
                self._gcs_addr = addr
                direction = self._up
            elif addr == self.vehicle or self._learn_vehicle:
                self.vehicle = addr
                direction = self._down
            else:
                continue  # only the vehicle may answer on the vehicle side
            with self._lock:
                direction.count(data)
                if _held(direction.stats) >= MAX_HELD:
                    direction.refused += 1
                else:
                    direction.channel.send(data, now)

    def _deliver(self, now: float) -> None:
        with self._lock:
            up, down = self._up.channel.deliver(now), self._down.channel.deliver(now)
        sends = [(self._veh_sock, data, self.vehicle) for data in up] if self.vehicle is not None else []
        if self._gcs_addr is not None:
            sends += [(self._gcs_sock, data, self._gcs_addr) for data in down]
        for sock, data, addr in sends:
            try:
                sock.sendto(data, addr)
            except OSError:
                pass  # a full buffer or a vanished peer: this datagram is lost, as on any UDP link
