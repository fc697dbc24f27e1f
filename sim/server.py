"""The simulator: vehicles, clients and the loop that ties them to a socket.

``SimulatorCore`` is the whole simulator without sockets or threads: bytes from
a peer go in (``receive``), time goes in (``tick``), and bytes for each peer
come out. It keeps one codec per client (its own sequence numbers and signing
state) and, when the config asks for faults, one lossy channel each way.

``Simulator`` runs a core on a background thread against a UDP or TCP server
bound to loopback, and gives tests and the bridge a small Python API.

Two clocks: the link and the mission protocol's timeouts live in wall time;
the flight lives in simulated time, advanced in fixed physics steps, as many
per wall tick as the speed-up asks (bounded, so the loop stays responsive; if
the machine cannot keep up, simulated time falls behind rather than the step
growing).
"""

from __future__ import annotations

import logging
import socket
import threading
import time
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .autopilot import Autopilot, AutopilotConfig
from .codec import Decoder, Encoder, Framer
from .config import SimulatorConfig
from .faults import ChannelStats, FaultyChannel
from .items import (
    FenceBreach,
    Firmware,
    MissionItem,
    MissionType,
    Outgoing,
    Source,
    TrackPoint,
    VehicleType,
)
from .link import TcpServer, UdpServer, open_server, wait
from .signing import SigningStats, SigningVerifier

log = logging.getLogger(__name__)

MAX_STEPS_PER_TICK = 2500
TICK_S = 0.02


@dataclass
class _Client:
    peer: Hashable
    framer: Framer
    decoder: Decoder
    datagram: bool
    last_heard_s: float
    heard: bool = False  # has sent at least one accepted message (or connected by TCP)
    permanent: bool = False
    encoders: dict[int, Encoder] = field(default_factory=dict)
    inbound: FaultyChannel | None = None
    outbound: FaultyChannel | None = None


@dataclass
class CoreStats:
    datagrams: int = 0
    frames: int = 0
    messages: int = 0
    sent: int = 0
    handler_errors: int = 0
    framer_errors: int = 0  # the framer itself raised: a bug, like handler_errors


class SimulatorCore:
    """The simulator without sockets or threads (see the module docstring)."""

    def __init__(self, config: SimulatorConfig, unix_time: Callable[[], float] = time.time) -> None:
        self.config = config
        self._unix_time = unix_time
        self.autopilots: dict[int, Autopilot] = {}
        # sysid -> wall time until which that vehicle is rebooting: silent and deaf.
        self.down_until: dict[int, float] = {}
        headings = config.vehicle_headings_deg()
        for sysid, home in config.vehicle_homes().items():
            self.autopilots[sysid] = Autopilot(
                AutopilotConfig(
                    sysid=sysid,
                    vehicle_type=config.vehicle_type,
                    firmware=config.firmware,
                    home=home,
                    home_heading_deg=headings[sysid],
                    max_items=config.max_items,
                    ready_after_s=config.ready_after_s,
                    max_stream_rate_hz=config.telemetry_max_hz,
                    params=config.params,
                )
            )
        key = config.signing_key
        self.verifier = SigningVerifier(key) if key is not None else None
        self._faults = config.faults
        self._seeds = np.random.SeedSequence(config.seed)
        self._clients: dict[Hashable, _Client] = {}
        self._outbox: list[tuple[Hashable, bytes]] = []
        self.sim_time_s = 0.0
        self._budget_s = 0.0
        self._last_wall_s: float | None = None
        self.behind = False  # the last tick could not run all the steps it owed
        self.stats = CoreStats()

    # ------------------------------------------------------------------ clients

    @property
    def signing_stats(self) -> SigningStats:
        return self.verifier.stats if self.verifier is not None else SigningStats()

    def clients(self) -> list[Hashable]:
        return [c.peer for c in self._clients.values() if c.heard]

    def link_stats(self) -> dict[Hashable, tuple[ChannelStats, ChannelStats]]:
        """Per client, what the fault model did (inbound, outbound); empty without faults."""
        return {
            c.peer: (c.inbound.stats, c.outbound.stats)
            for c in self._clients.values()
            if c.inbound is not None and c.outbound is not None
        }

    def add_client(self, peer: Hashable, now: float, datagram: bool, heard: bool = False, permanent: bool = False) -> None:
        if peer in self._clients:
            return
        client = _Client(peer, Framer(), Decoder(self.verifier), datagram, now, heard, permanent)
        if self._faults.active:
            rng_in, rng_out = (np.random.default_rng(s) for s in self._seeds.spawn(2))
            client.inbound = FaultyChannel(self._faults, rng_in)
            client.outbound = FaultyChannel(self._faults, rng_out)
        self._clients[peer] = client
        log.info("client %s added", peer)

    def remove_client(self, peer: Hashable) -> None:
        if self._clients.pop(peer, None) is not None:
            log.info("client %s removed", peer)

    # ------------------------------------------------------------------ input

    def receive(self, peer: Hashable, data: bytes, now: float, datagram: bool = True) -> None:
        """Bytes from a peer: a whole datagram, or the next chunk of a stream."""
        client = self._clients.get(peer)
        if client is None:
            self.add_client(peer, now, datagram)
            client = self._clients[peer]
        self.stats.datagrams += 1
        try:
            frames = client.framer.feed_datagram(data) if datagram else client.framer.feed(data)
        except Exception:  # the receive path must survive anything a peer sends
            self.stats.framer_errors += 1
            log.exception("framing failed for %s", peer)
            client.framer = Framer()
            return
        self.stats.frames += len(frames)
        for frame in frames:
            if client.inbound is not None:
                client.inbound.send(frame, now)
            else:
                self._dispatch(client, frame, now)

    def _dispatch(self, client: _Client, frame: bytes, now: float) -> None:
        try:
            msg = client.decoder.decode(frame, self._unix_time())
            if msg is None:
                return
            self.stats.messages += 1
            client.heard = True
            client.last_heard_s = now
            src = Source(client.peer, msg.get_srcSystem(), msg.get_srcComponent())
            if src.sysid in self.autopilots and src.compid == 1:
                return  # our own voice, echoed back by a router
            for ap in self.autopilots.values():
                if ap.accepts(msg) and not self._is_down(ap.sysid, now):
                    for out in ap.handle(msg, src, now):
                        self._route(ap, out, now)
        except Exception:
            # A bug or a message no handler expected: log it and keep flying.
            self.stats.handler_errors += 1
            log.exception("handling a message from %s failed", client.peer)

    # ------------------------------------------------------------------ time

    def tick(self, now: float) -> list[tuple[Hashable, bytes]]:
        """Run everything due by wall time ``now``; returns (peer, bytes) to send."""
        for client in list(self._clients.values()):
            if client.inbound is not None:
                for frame in client.inbound.deliver(now):
                    self._dispatch(client, frame, now)
        self._advance_physics(now)
        for ap in self.autopilots.values():
            if self._is_down(ap.sysid, now):
                continue
            for out in ap.poll(now):
                self._route(ap, out, now)
        self._expire_clients(now)
        for client in self._clients.values():
            if client.outbound is not None:
                for packet in client.outbound.deliver(now):
                    self._outbox.append((client.peer, packet))
        out, self._outbox = self._outbox, []
        self.stats.sent += len(out)
        return out

    def reboot(self, sysid: int, now: float, downtime_s: float) -> None:
        """Reboot one vehicle: transfers in progress are lost, it disarms, and for
        ``downtime_s`` wall seconds it sends nothing and hears nothing; its
        stored plans survive (they live in its flash)."""
        self.autopilots[sysid].reboot()
        self.down_until[sysid] = now + downtime_s
        log.info("sysid %d: rebooting for %.1f s", sysid, downtime_s)

    def _is_down(self, sysid: int, now: float) -> bool:
        until = self.down_until.get(sysid)
        if until is None:
            return False
        if now < until:
            return True
        del self.down_until[sysid]
        return False

    def next_wakeup_s(self, now: float) -> float:
        """How long the caller may sleep before ``tick`` has work again."""
        if self.behind:
            return 0.0  # the clock asks for more steps than one tick could run: no sleeping
        due = now + TICK_S
        for client in self._clients.values():
            for channel in (client.inbound, client.outbound):
                if channel is not None:
                    d = channel.next_due()
                    if d is not None and d < due:
                        due = d
        for ap in self.autopilots.values():
            d = ap.next_deadline()
            if d is not None and d < due:
                due = d
        return max(0.0, due - now)

    def _advance_physics(self, now: float) -> None:
        if self._last_wall_s is None:
            self._last_wall_s = now
        self._budget_s += max(0.0, now - self._last_wall_s) * self.config.speedup
        self._last_wall_s = now
        dt = self.config.physics_step_s
        steps = 0
        while self._budget_s >= dt and steps < MAX_STEPS_PER_TICK:
            for ap in self.autopilots.values():
                for out in ap.step(dt):
                    self._route(ap, out, now)
            self._budget_s -= dt
            self.sim_time_s += dt
            steps += 1
        self.behind = self._budget_s >= dt
        if self.behind:
            self._budget_s = dt  # drop the backlog: simulated time falls behind wall time

    def _expire_clients(self, now: float) -> None:
        timeout = self.config.client_timeout_s
        for peer, client in list(self._clients.items()):
            if client.datagram and not client.permanent and now - client.last_heard_s > timeout:
                self.remove_client(peer)

    def _route(self, ap: Autopilot, out: Outgoing, now: float) -> None:
        if out.to is None:
            targets = [c for c in self._clients.values() if c.heard]
        else:
            client = self._clients.get(out.to)
            targets = [client] if client is not None else []
        if not targets:
            return
        ticks = self.verifier.now_ticks(self._unix_time()) if self.verifier is not None else 0
        for client in targets:
            encoder = client.encoders.get(ap.sysid)
            if encoder is None:
                encoder = client.encoders[ap.sysid] = Encoder(ap.sysid, ap.compid, self.config.signing_key)
            data = encoder.encode(out.msg, ticks)
            if client.outbound is not None:
                client.outbound.send(data, now)
            else:
                self._outbox.append((client.peer, data))


class VehicleHandle:
    """A read-only view of one simulated vehicle, safe to use from any thread."""

    def __init__(self, sim: Simulator, sysid: int) -> None:
        self._sim = sim
        self.sysid = sysid

    def _ap(self) -> Autopilot:
        return self._sim._core_or_fail().autopilots[self.sysid]

    def mission(self, mission_type: MissionType | int = MissionType.MISSION) -> list[MissionItem]:
        """The stored plan as a download returns it (ArduPilot: home at seq 0)."""
        with self._sim._lock:
            return list(self._ap().missions.items(MissionType(mission_type)))

    def opaque_id(self, mission_type: MissionType | int = MissionType.MISSION) -> int:
        with self._sim._lock:
            return self._ap().missions.opaque_id(MissionType(mission_type))

    @property
    def armed(self) -> bool:
        with self._sim._lock:
            return self._ap().armed

    @property
    def mode(self) -> str:
        """The firmware's name for the flight mode (ArduPilot "AUTO", PX4 "AUTO.MISSION")."""
        with self._sim._lock:
            return self._ap().mode.name

    @property
    def landed(self) -> bool:
        with self._sim._lock:
            return self._ap().vehicle.landed

    @property
    def current_seq(self) -> int:
        with self._sim._lock:
            return self._ap().current_seq

    @property
    def booting(self) -> bool:
        """Still in the first seconds after boot, when an ArduPilot vehicle answers
        every upload with NO_SPACE ("Only 0 items")."""
        with self._sim._lock:
            ap = self._ap()
            return ap.booting(ap.profile.readiness.boot_s)

    @property
    def mission_complete(self) -> bool:
        with self._sim._lock:
            return self._ap().mission_complete

    @property
    def position(self) -> TrackPoint:
        with self._sim._lock:
            return self._ap().position()

    @property
    def track(self) -> list[TrackPoint]:
        with self._sim._lock:
            return list(self._ap().track)

    @property
    def params(self) -> dict[str, float]:
        """The parameter values as the vehicle holds them now (NAME -> value)."""
        with self._sim._lock:
            return dict(self._ap().params.values)

    @property
    def fence_breaches(self) -> list[FenceBreach]:
        with self._sim._lock:
            return list(self._ap().fence_breaches)

    @property
    def signing_stats(self) -> SigningStats:
        return self._sim.signing_stats

    @property
    def sim_time_s(self) -> float:
        with self._sim._lock:
            return self._ap().time_s


#: How long the loop polls for a ground station's next packet after hearing one.
SPIN_AFTER_TRAFFIC_S = 0.002


class Simulator:
    """Runs the simulator on a background thread; also a context manager.

    ``start()`` returns once the socket is bound, so ``address`` is known (the
    actual port when port 0 was asked for). ``stop()`` joins the thread and
    closes the sockets.
    """

    def __init__(
        self, config: SimulatorConfig, clock: Callable[[], float] = time.monotonic, unix_time: Callable[[], float] = time.time
    ) -> None:
        self.config = config
        self._clock = clock
        self._unix_time = unix_time
        self._lock = threading.RLock()
        self._core: SimulatorCore | None = None
        self._server: UdpServer | TcpServer | None = None
        self._thread: threading.Thread | None = None
        self._stopping = threading.Event()
        self._wake_r: socket.socket | None = None
        self._wake_w: socket.socket | None = None
        self.error: BaseException | None = None

    # ------------------------------------------------------------------ lifecycle

    def start(self) -> Simulator:
        """Bind and start the loop; a second call on a running simulator does nothing."""
        if self._thread is not None:
            return self
        self._server = open_server(self.config.endpoint)
        self._core = SimulatorCore(self.config, self._unix_time)
        if self._server.fixed_peer is not None:
            self._core.add_client(self._server.fixed_peer, self._clock(), datagram=True, heard=True, permanent=True)
        self._wake_r, self._wake_w = socket.socketpair()
        self._wake_r.setblocking(False)
        self._stopping.clear()
        self._thread = threading.Thread(target=self._run, name="bcaca-sim", daemon=True)
        self._thread.start()
        log.info("simulator listening on %s", self.describe())
        return self

    def stop(self, timeout_s: float = 5.0) -> None:
        thread = self._thread
        if thread is None:
            return
        self._stopping.set()
        if self._wake_w is not None:
            try:
                self._wake_w.send(b"x")
            except OSError:
                pass
        thread.join(timeout_s)
        self._thread = None
        for s in (self._wake_r, self._wake_w):
            if s is not None:
                s.close()
        self._wake_r = self._wake_w = None
        if self._server is not None:
            self._server.close()

    def __enter__(self) -> Simulator:
        return self.start() if self._thread is None else self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def wait(self, timeout_s: float | None = None) -> bool:
        """Block until the simulator stops (or the timeout passes); True if it stopped."""
        thread = self._thread
        if thread is None:
            return True
        thread.join(timeout_s)
        return not thread.is_alive()

    # ------------------------------------------------------------------ API

    @property
    def address(self) -> tuple[str, int]:
        if self._server is None:
            raise RuntimeError("simulator not started")
        return self._server.address

    @property
    def connect_url(self) -> str:
        """What a ground station passes to pymavlink's mavlink_connection."""
        host, port = self.address
        scheme = self.config.endpoint.scheme
        if scheme == "tcpin":
            return f"tcp:{host}:{port}"
        if scheme == "udpout":
            ep = self.config.endpoint
            return f"udpin:{ep.host}:{ep.port}"
        return f"udpout:{host}:{port}"

    def describe(self) -> str:
        cfg = self.config
        host, port = self.address
        ids = f"sysid {cfg.sysid}" if cfg.vehicles == 1 else f"sysids {cfg.sysid}-{cfg.sysid + cfg.vehicles - 1}"
        kind = VehicleType(cfg.vehicle_type).value + ("s" if cfg.vehicles > 1 else "")
        homes = ", each at its own home" if cfg.vehicles > 1 and cfg.homes else ""
        return (
            f"{cfg.vehicles} {kind} ({Firmware(cfg.firmware).value}, {ids}{homes}, "
            f"speed-up {cfg.speedup:g}) on {cfg.endpoint.scheme}:{host}:{port}; "
            f"connect with {self.connect_url}"
        )

    def vehicle(self, sysid: int | None = None) -> VehicleHandle:
        core = self._core_or_fail()
        sysid = self.config.sysid if sysid is None else sysid
        if sysid not in core.autopilots:
            raise KeyError(f"no vehicle with sysid {sysid}; have {sorted(core.autopilots)}")
        return VehicleHandle(self, sysid)

    def vehicles(self) -> list[VehicleHandle]:
        return [self.vehicle(s) for s in self.config.sysids]

    @property
    def signing_stats(self) -> SigningStats:
        with self._lock:
            return self._core_or_fail().signing_stats

    @property
    def sim_time_s(self) -> float:
        with self._lock:
            return self._core_or_fail().sim_time_s

    def reboot(self, downtime_s: float = 2.0, sysid: int | None = None) -> None:
        """Reboot a vehicle (see SimulatorCore.reboot): its heartbeat stops for
        ``downtime_s`` and a transfer in progress is lost."""
        if not 0.0 <= downtime_s <= 600.0:
            raise ValueError(f"0 <= downtime_s <= 600, got {downtime_s}")
        with self._lock:
            core = self._core_or_fail()
            core.reboot(self.config.sysid if sysid is None else sysid, self._clock(), downtime_s)

    def call(self, fn: Callable[[SimulatorCore], Any]) -> Any:
        """Run fn on the core under the simulator's lock (for tests and tools)."""
        with self._lock:
            return fn(self._core_or_fail())

    def _core_or_fail(self) -> SimulatorCore:
        if self._core is None:
            raise RuntimeError("simulator not started")
        return self._core

    # ------------------------------------------------------------------ loop

    def _run(self) -> None:
        server, core, wake = self._server, self._core, self._wake_r
        assert server is not None and core is not None and wake is not None
        datagram = isinstance(server, UdpServer)
        try:
            heard = False
            while not self._stopping.is_set():
                with self._lock:
                    timeout = core.next_wakeup_s(self._clock())
                readers = [*server.sockets(), wake]
                readable: list = []
                if heard:
                    # A ground station that just sent something is usually mid-exchange
                    # (a mission transfer is one request per item): poll for its next
                    # packet for a moment before sleeping, since waking a sleeping
                    # process on loopback costs more than the exchange itself.
                    # The spin counts against the sleep: a packet due from a lossy
                    # channel must not wait for the spin's length on top.
                    spin_start = time.perf_counter()
                    spin_end = spin_start + min(SPIN_AFTER_TRAFFIC_S, timeout)
                    while not readable and time.perf_counter() < spin_end:
                        readable, _ = wait(readers, [], 0.0)
                    timeout -= time.perf_counter() - spin_start
                if not readable:
                    readable, _ = wait(readers, server.wants_write(), timeout)
                heard = any(sock is not wake for sock in readable)
                if wake in readable:
                    try:
                        wake.recv(64)
                    except OSError:
                        pass
                with self._lock:
                    now = self._clock()
                    for peer, data in server.read(readable):
                        core.receive(peer, data, now, datagram)
                    for peer in server.joined:
                        core.add_client(peer, now, datagram=False, heard=True)
                    server.joined.clear()
                    for peer in server.gone:
                        core.remove_client(peer)
                    server.gone.clear()
                    for peer, data in core.tick(now):
                        server.send(peer, data)
                    server.flush()
        except Exception as exc:  # noqa: BLE001 - reported through .error and the log
            self.error = exc
            log.exception("simulator loop stopped")
