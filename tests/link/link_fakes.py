"""A small vehicle side of the mission protocol and a scripted link, for sans-IO tests.

The vehicle is deliberately simple and independent of bcaca_mav.link: it keeps
one list of items per mission type, asks for items one at a time, re-asks after
``retry_s`` and gives up after ``retries``, like the vehicles in PEERS.md.
Knobs make it behave like ArduPilot (legacy MISSION_REQUEST, INVALID_SEQUENCE
NACKs) or like PX4 before #28738 (ACCEPTED for a late item while idle).
"""

from __future__ import annotations

import heapq
import itertools
from collections.abc import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from bcaca_mav.mission.items import MissionItem

ACCEPTED = mavlink.MAV_MISSION_ACCEPTED


def wp(i: int, alt_m: float = 50.0) -> MissionItem:
    return MissionItem(command=16, frame=6, x=473977000 + i, y=85455000 + 2 * i, z=alt_m)


def mission(n: int) -> tuple[MissionItem, ...]:
    return tuple(wp(i) for i in range(n))


class FakeVehicle:
    def __init__(
        self,
        *,
        legacy_requests: bool = False,
        nack_out_of_sequence: bool = False,
        ack_late_items_when_idle: bool = False,
        retry_s: float = 0.25,
        retries: int = 5,
        capacity: int = 1000,
        write_through: bool = False,
        reject: Callable[[object], int | None] | None = None,
    ) -> None:
        """``write_through``: store each item as it arrives, over the old list (ArduPilot's
        AP_Mission), instead of replacing the list once complete; ``reject(msg)``: a
        MAV_MISSION_RESULT ending the upload at that item, or None to take it."""
        self.write_through = write_through
        self.reject = reject
        self.legacy_requests = legacy_requests
        self.nack_out_of_sequence = nack_out_of_sequence
        self.ack_late_items_when_idle = ack_late_items_when_idle
        self.retry_s = retry_s
        self.retries = retries
        self.capacity = capacity
        self.stored: dict[int, list] = {0: [], 1: [], 2: []}
        self.current = 0
        self.requests_sent = 0
        self._rx: list | None = None  # items of an upload in progress
        self._rx_type = 0
        self._rx_count = 0
        self._last_rx_seq: int | None = None
        self._deadline: float | None = None
        self._tries = 0
        self._completed: tuple[int, int] | None = None  # (mission_type, count) last stored

    @property
    def deadline(self) -> float | None:
        return self._deadline

    def receive(self, msg, now: float) -> list:
        kind = msg.get_type()
        mt = getattr(msg, "mission_type", 0)
        if kind in ("PARAM_REQUEST_READ", "PARAM_SET"):
            # A vehicle with no parameters, as ArduPilot 4.8 answers a name it does not have.
            name = msg.param_id.encode() if isinstance(msg.param_id, str) else msg.param_id
            return [mavlink.MAVLink_param_error_message(msg.get_srcSystem(), msg.get_srcComponent(), name,
                                                        getattr(msg, "param_index", -1),
                                                        mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST)]
        if kind == "MISSION_COUNT":
            if msg.count > self.capacity:
                return [self._ack(mavlink.MAV_MISSION_NO_SPACE, mt)]
            if msg.count == 0:
                self.stored[mt] = []
                return [self._ack(ACCEPTED, mt)]
            self._rx, self._rx_type, self._rx_count = [], mt, msg.count
            self._completed = None
            if self.write_through:
                self.stored[mt] = self.stored[mt][: msg.count]  # AP_Mission::truncate
            return self._request(now)
        if kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            return self._on_item(msg, now)
        if kind == "MISSION_ACK" and self._rx is not None and mt == self._rx_type:
            self._rx = None  # cancelled by the ground station
            self._deadline = None
            return []
        if kind == "MISSION_REQUEST_LIST":
            return [mavlink.MAVLink_mission_count_message(255, 190, len(self.stored[mt]), mt)]
        if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            items = self.stored[mt]
            if msg.seq >= len(items):
                return [self._ack(mavlink.MAV_MISSION_INVALID_SEQUENCE, mt)]
            it = items[msg.seq]
            return [
                mavlink.MAVLink_mission_item_int_message(
                    255,
                    190,
                    msg.seq,
                    it.frame,
                    it.command,
                    int(it.current),
                    int(it.autocontinue),
                    it.param1,
                    it.param2,
                    it.param3,
                    it.param4,
                    it.x,
                    it.y,
                    it.z,
                    mt,
                )
            ]
        if kind == "MISSION_CLEAR_ALL":
            self.stored[mt] = []
            return [self._ack(ACCEPTED, mt)]
        if kind == "MISSION_SET_CURRENT":
            if msg.seq < len(self.stored[0]):
                self.current = msg.seq
            return [mavlink.MAVLink_mission_current_message(self.current)]
        return []

    def poll(self, now: float) -> list:
        if self._deadline is None or now < self._deadline:
            return []
        if self._tries >= self.retries:
            mt, self._rx, self._deadline = self._rx_type, None, None
            return [self._ack(mavlink.MAV_MISSION_OPERATION_CANCELLED, mt)]
        self._tries += 1
        return self._send_request(now)

    def _on_item(self, msg, now: float) -> list:
        mt = getattr(msg, "mission_type", 0)
        if self._rx is None:
            if self.ack_late_items_when_idle:  # PX4 before #28738
                return [self._ack(ACCEPTED, mt)]
            if self._completed == (mt, msg.seq + 1):  # our ACK was lost: say it again
                return [self._ack(ACCEPTED, mt)]
            return []
        if msg.seq != len(self._rx) or mt != self._rx_type:
            out = []
            if self.nack_out_of_sequence:  # ArduPilot
                out.append(self._ack(mavlink.MAV_MISSION_INVALID_SEQUENCE, self._rx_type))
            return out + self._send_request(now)
        refused = self.reject(msg) if self.reject is not None else None
        if refused is not None:
            self._rx, self._deadline = None, None
            return [self._ack(refused, mt)]
        self._rx.append(
            MissionItem(
                command=msg.command,
                frame=msg.frame,
                param1=msg.param1,
                param2=msg.param2,
                param3=msg.param3,
                param4=msg.param4,
                x=msg.x,
                y=msg.y,
                z=msg.z,
                autocontinue=bool(msg.autocontinue),
                current=bool(msg.current),
            )
        )
        if self.write_through:
            held = list(self.stored[mt])
            if msg.seq < len(held):
                held[msg.seq] = self._rx[-1]
            else:
                held.append(self._rx[-1])
            self.stored[mt] = held
        if len(self._rx) == self._rx_count:
            self.stored[mt], self._rx, self._deadline = self._rx, None, None
            self._completed = (mt, self._rx_count)
            return [self._ack(ACCEPTED, mt)]
        return self._request(now)

    def _request(self, now: float) -> list:
        self._tries = 0
        return self._send_request(now)

    def _send_request(self, now: float) -> list:
        self._deadline = now + self.retry_s
        self.requests_sent += 1
        cls = mavlink.MAVLink_mission_request_message if self.legacy_requests else mavlink.MAVLink_mission_request_int_message
        return [cls(255, 190, len(self._rx), self._rx_type)]

    @staticmethod
    def _ack(result: int, mt: int):
        return mavlink.MAVLink_mission_ack_message(255, 190, result, mt)


# A fault decides, for the n-th message in one direction, the delays of the
# copies delivered: [] drops it, [0, 0] duplicates it, [0.3] delays it.
Fault = Callable[[str, int, object], list]


def no_faults(direction: str, n: int, msg) -> list:
    return [0.0]


class Link:
    """Carries messages both ways through the real codec, with latency and faults.

    ``run()`` pumps between a ground-station machine and a FakeVehicle on a fake
    clock until the ground-station machine finishes (or ``until_s``).
    """

    def __init__(self, gcs, vehicle, *, latency_s: float = 0.002, fault: Fault = no_faults, heartbeat_s: float | None = None):
        self.gcs = gcs
        self.vehicle = vehicle
        self.latency_s = latency_s
        self.fault = fault
        # The vehicle's HEARTBEAT period (None: none); the ground station is told it
        # heard the vehicle (gcs.heard), as the bridge does for any of its messages.
        self.heartbeat_s = heartbeat_s
        self._next_heartbeat = heartbeat_s
        self.now = 0.0
        self.sent = {"up": 0, "down": 0}
        self.log: list[tuple[float, str, str]] = []
        self._heap: list = []
        self._order = itertools.count()
        self._codec = {
            "up": mavlink.MAVLink(None, srcSystem=255, srcComponent=190),
            "down": mavlink.MAVLink(None, srcSystem=1, srcComponent=1),
        }
        self._parser = {"up": mavlink.MAVLink(None), "down": mavlink.MAVLink(None)}

    def send(self, direction: str, msgs: list) -> None:
        for msg in msgs:
            n = self.sent[direction]
            self.sent[direction] += 1
            data = msg.pack(self._codec[direction])
            self.log.append((self.now, direction, msg.get_type()))
            for delay in self.fault(direction, n, msg):
                at = self.now + self.latency_s + delay
                heapq.heappush(self._heap, (at, next(self._order), direction, data))

    def run(self, until_s: float = 60.0):
        self.send("up", self.gcs.start(self.now))
        while not self.gcs.finished and self.now < until_s:
            times = [t for t in (self.gcs.deadline, self.vehicle.deadline, self._next_heartbeat) if t is not None]
            if self._heap:
                times.append(self._heap[0][0])
            if not times:
                break
            self.now = max(self.now, min(times))
            if self._next_heartbeat is not None and self.now >= self._next_heartbeat:
                self._next_heartbeat += self.heartbeat_s
                self.send("down", [mavlink.MAVLink_heartbeat_message(2, 3, 0, 0, 4, 3)])
            while self._heap and self._heap[0][0] <= self.now and not self.gcs.finished:
                _, _, direction, data = heapq.heappop(self._heap)
                for msg in self._parser[direction].parse_buffer(data) or []:
                    if direction == "up":
                        self.send("down", self.vehicle.receive(msg, self.now))
                    elif msg.get_type() == "HEARTBEAT":
                        self.gcs.heard(self.now)
                    elif not self.gcs.finished:
                        self.send("up", self.gcs.receive(msg, self.now))
            if not self.gcs.finished:
                self.send("up", self.gcs.poll(self.now))
            self.send("down", self.vehicle.poll(self.now))
        return self.gcs
