"""A plane's track predicted by flying ArduPlane's L1 guidance on the map.

ArduPlane does not fly arcs of its turn radius: AP_L1_Control asks for a
lateral acceleration K v^2 / L1 sin(Nu) (K = 4 damping^2, L1 = damping
period v / pi), where Nu is the angle between the velocity and the line to a
point L1 ahead on the leg. A 45 degree turn starts at Nu near 45 degrees, so
its radius is about L1 / (K sin 45) = 50 m at the defaults, not 35 m, and the
plane overshoots the new leg and comes back to it with the controller's
damping. Predicting with arcs put the track up to 16 m from where the plane
flies; integrating the same guidance law puts it within the step's error.

This module integrates, in map metres (any right- or left-handed plane: the
law only uses signed angles, and a positive lateral acceleration turns the
velocity in the positive sense of the frame, as positive roll does in
ArduPilot's north/east frame):

- update_waypoint (AP_L1_Control): toward A when more than L1 behind it,
  straight at B once 3 s past it, else the L1 point on AB with the capture
  angle at most 45 degrees;
- update_loiter: the capture toward the centre, or the circle's PD law with
  its centripetal term, whichever turns harder toward the circle;
- verify_nav_wp's switch: within the acceptance distance, or past the line
  through B square to AB.

The airspeed is constant (the cruise speed) and the bank limit caps the
lateral acceleration at g tan(bank).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from bcaca_mav.errors import UnflyableError
from bcaca_mav.vehicle import GRAVITY_M_S2, PlaneKinematics

#: Integration step (s): at 22 m/s a sample every 1.1 m.
STEP_S = 0.05
#: One track point is kept every this many steps.
KEEP_EVERY = 4


def _cross(ax: float, ay: float, bx: float, by: float) -> float:
    return ax * by - ay * bx


@dataclass
class L1Flight:
    """The state of the predicted plane: position, heading (radians, in the
    map's sense) and altitude; ``points`` and ``toward`` collect the track."""

    k: PlaneKinematics
    x: float
    y: float
    heading_rad: float
    alt_m: float = 0.0
    points: list[tuple[float, float]] = field(default_factory=list)
    toward: list[int] = field(default_factory=list)

    @property
    def speed_m_s(self) -> float:
        return self.k.cruise_speed_m_s

    @property
    def l1_m(self) -> float:
        return self.k.l1_damping * self.k.l1_period_s * self.speed_m_s / math.pi

    def _advance(self, lat_acc_m_s2: float, dt: float) -> None:
        limit = GRAVITY_M_S2 * math.tan(math.radians(self.k.bank_limit_deg))
        acc = min(max(lat_acc_m_s2, -limit), limit)
        self.heading_rad += acc / self.speed_m_s * dt
        self.x += math.cos(self.heading_rad) * self.speed_m_s * dt
        self.y += math.sin(self.heading_rad) * self.speed_m_s * dt

    def _keep(self, step: int, toward: int, force: bool = False) -> None:
        if force or step % KEEP_EVERY == 0:
            self.points.append((self.x, self.y))
            self.toward.append(toward)

    def _waypoint_acc(self, ax: float, ay: float, bx: float, by: float) -> float:
        v = self.speed_m_s
        vx, vy = math.cos(self.heading_rad) * v, math.sin(self.heading_rad) * v
        l1 = self.l1_m
        abx, aby = bx - ax, by - ay
        ab = math.hypot(abx, aby)
        if ab < 1e-6:
            abx, aby, ab = math.cos(self.heading_rad), math.sin(self.heading_rad), 1.0
        ux, uy = abx / ab, aby / ab
        px, py = self.x - ax, self.y - ay
        a_dist = math.hypot(px, py)
        along = px * ux + py * uy
        if a_dist > l1 and along / max(a_dist, 1.0) < -0.7071:
            nu = math.atan2(_cross(vx, vy, -px, -py), vx * -px + vy * -py)
        elif along > ab + 3.0 * v:
            qx, qy = bx - self.x, by - self.y
            nu = math.atan2(_cross(vx, vy, qx, qy), vx * qx + vy * qy)
        else:
            nu2 = math.atan2(_cross(vx, vy, ux, uy), vx * ux + vy * uy)
            crosstrack = _cross(px, py, ux, uy)
            nu1 = math.asin(min(max(crosstrack / max(l1, 0.1), -0.7071), 0.7071))
            nu = nu1 + nu2
        nu = min(max(nu, -0.5 * math.pi), 0.5 * math.pi)
        return 4.0 * self.k.l1_damping**2 * v * v / l1 * math.sin(nu)

    def _loiter_acc(self, cx: float, cy: float, radius_m: float, direction: int) -> tuple[float, bool]:
        """AP_L1_Control::update_loiter: (lateral acceleration, on the circle)."""
        v = self.speed_m_s
        vx, vy = math.cos(self.heading_rad) * v, math.sin(self.heading_rad) * v
        omega = 2.0 * math.pi / self.k.l1_period_s
        kx, kv = omega * omega, 2.0 * self.k.l1_damping * omega
        px, py = self.x - cx, self.y - cy
        d = max(math.hypot(px, py), 1e-6)
        ux, uy = px / d, py / d
        xtrack_vel_cap = _cross(ux, uy, vx, vy)
        ltrack_vel_cap = -(vx * ux + vy * uy)
        nu = min(max(math.atan2(xtrack_vel_cap, ltrack_vel_cap), -0.5 * math.pi), 0.5 * math.pi)
        acc_cap = 4.0 * self.k.l1_damping**2 * v * v / self.l1_m * math.sin(nu)
        err = d - radius_m
        pd = err * kx + (-ltrack_vel_cap) * kv
        vel_tangent = xtrack_vel_cap * direction
        if ltrack_vel_cap < 0.0 and vel_tangent < 0.0:
            pd = max(pd, 0.0)
        centripetal = vel_tangent * vel_tangent / max(0.5 * radius_m, radius_m + err)
        acc_circ = direction * (pd + centripetal)
        if err > 0.0 and direction * acc_cap < direction * acc_circ:
            return acc_cap, False
        return acc_circ, True

    def _budget(self, distance_m: float) -> int:
        # Generous: the leg, ten turning circles, a minute.
        return int((distance_m + 20.0 * math.pi * self.k.turn_radius_m) / self.speed_m_s / STEP_S + 60.0 / STEP_S)

    def straight(self, distance_m: float, toward: int) -> None:
        steps = max(1, int(math.ceil(distance_m / (self.speed_m_s * STEP_S))))
        dt = distance_m / self.speed_m_s / steps
        for s in range(1, steps + 1):
            self._advance(0.0, dt)
            self._keep(s, toward, force=s == steps)

    def waypoint(self, a: tuple[float, float], b: tuple[float, float], switch_m: float, toward: int, name: str) -> None:
        """Fly the leg a -> b until verify_nav_wp switches: within ``switch_m`` of b or past b."""
        ax, ay = a
        bx, by = b
        abx, aby = bx - ax, by - ay
        budget = self._budget(math.hypot(bx - self.x, by - self.y))
        for s in range(1, budget + 1):
            dx, dy = bx - self.x, by - self.y
            if math.hypot(dx, dy) <= switch_m or abx * dx + aby * dy < 0.0:
                self._keep(s, toward, force=True)
                return
            self._advance(self._waypoint_acc(ax, ay, bx, by), STEP_S)
            self._keep(s, toward)
        raise UnflyableError(f"the plane never reaches {name}: it lies inside the circles its L1 guidance flies")

    def loiter_to_alt(
        self,
        a: tuple[float, float],
        centre: tuple[float, float],
        radius_m: float,
        direction: int,
        alt_m: float,
        sink_m_s: float,
        exit_to: tuple[float, float],
        toward: int,
        name: str,
    ) -> None:
        """NAV_LOITER_TO_ALT: along a -> centre until within 3 radii (ArduPlane's
        crosstrack approach), then the loiter law; descend at ``sink_m_s`` from the
        start of the item; once circling and at the altitude (within 5 m) leave where the circle's course
        points at ``exit_to`` within 10 degrees, 10 more per lap flown since
        (verify_loiter_to_alt, ModeLoiter::isHeadingLinedUp)."""
        cx, cy = centre
        started = at_alt = False
        swept = 0.0
        last_bearing = None
        budget = self._budget(math.hypot(cx - self.x, cy - self.y) + 2.0 * math.pi * radius_m * 4)
        budget += int(abs(self.alt_m - alt_m) / max(sink_m_s, 0.1) / STEP_S)
        for s in range(1, budget + 1):
            far = math.hypot(cx - self.x, cy - self.y) > 3.0 * radius_m
            if not started and far:
                acc = self._waypoint_acc(a[0], a[1], cx, cy)
            else:
                acc, on_circle = self._loiter_acc(cx, cy, radius_m, direction)
                started = started or on_circle
            # TECS aims at the item's altitude from the moment the item starts,
            # so the plane sinks on the way to the circle too (the simulator does
            # the same); a long approach can reach the altitude before circling.
            step = sink_m_s * STEP_S
            self.alt_m = max(alt_m, self.alt_m - step) if self.alt_m > alt_m else min(alt_m, self.alt_m + step)
            if started:
                bearing = math.atan2(self.y - cy, self.x - cx)
                if last_bearing is not None:
                    swept += abs((bearing - last_bearing + math.pi) % (2.0 * math.pi) - math.pi)
                last_bearing = bearing
                if not at_alt and abs(self.alt_m - alt_m) < 5.0:
                    at_alt, swept = True, 0.0
                if at_alt and math.hypot(exit_to[0] - cx, exit_to[1] - cy) < 1.05 * radius_m:
                    self._keep(s, toward, force=True)
                    return
                if at_alt:
                    # The circle's course where the plane projects onto it, against the
                    # bearing from there to the landing point (isHeadingLinedUp).
                    px, py = cx + radius_m * math.cos(bearing), cy + radius_m * math.sin(bearing)
                    want = math.atan2(exit_to[1] - py, exit_to[0] - px)
                    course = bearing + direction * 0.5 * math.pi
                    err = abs((want - course + math.pi) % (2.0 * math.pi) - math.pi)
                    if err <= math.radians(10.0 + 10.0 * int(swept / (2.0 * math.pi))):
                        self._keep(s, toward, force=True)
                        return
            self._advance(acc, STEP_S)
            self._keep(s, toward)
        raise UnflyableError(f"the plane never leaves the loiter at {name} toward the landing point")

    def array(self) -> np.ndarray:
        return np.asarray(self.points, dtype=float).reshape(-1, 2)
