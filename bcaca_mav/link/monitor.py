"""Following a flight: the vehicle's messages, in the order received, become
events (MissionCurrent, ItemReached, Position) and a FlightReport."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

_SAFETY_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED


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


class FlightTracker:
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


def _distance_m(a: tuple[float, float, float], b: tuple[float, float, float]) -> float:
    """Equirectangular distance: plenty for consecutive positions a second apart."""
    lat = math.radians((a[0] + b[0]) / 2)
    dx = math.radians(b[1] - a[1]) * math.cos(lat) * 6371008.8
    dy = math.radians(b[0] - a[0]) * 6371008.8
    return math.hypot(dx, dy, b[2] - a[2])
