"""A kinematic vehicle and the flying of NAV items.

Theory of operation
-------------------
``Vehicle`` is a point with a velocity in a local north/east/up frame at home
(metres; up is height above home, the ground is flat at home's altitude). Each
``step(dt_s)`` moves it toward what its current ``Task`` asks: the copter
steers its velocity vector within an acceleration limit and slows down to stop
where it must; the plane keeps its airspeed and turns no tighter than its
minimum turn radius. Climb and sink rates bound the vertical speed.

Tasks (take off, go to, loiter, land, return) are small state machines that
report when they are done. ``MissionRunner`` walks a mission list: it turns
the NAV item at the current sequence number into a task, executes DO items
(speed change, jump) on the way, and reports what happened as events
(current item changed, item reached, mission complete) for the autopilot to
put on the wire. Everything here runs in simulated time: the caller decides
how many fixed steps make up a wall-clock tick.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .geo import LocalFrame
from .items import MissionItem, VehicleType, as_int, finite

GRAVITY_M_S2 = 9.80665
_TWO_PI = 2.0 * math.pi
# The altitude gain of the vertical controller (1/s): the climb rate asked for
# is this times the altitude error, within the climb and sink limits.
_ALT_GAIN_1_S = 1.0
_HIGH_LAND_ALT_M = 10.0  # copters descend fast down to here, then at land speed
# Copters plan to brake with this share of their acceleration limit, keeping the rest
# for the turn they may be making at the same time.
BRAKING = 0.8

AMSL_FRAMES = frozenset({mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT})
WAYPOINT_COMMANDS = frozenset(
    {
        mavlink.MAV_CMD_NAV_WAYPOINT,
        mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT,
        mavlink.MAV_CMD_NAV_LOITER_TO_ALT,
        mavlink.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT,
    }
)
NAV_COMMANDS = WAYPOINT_COMMANDS | frozenset(
    {
        mavlink.MAV_CMD_NAV_TAKEOFF,
        mavlink.MAV_CMD_NAV_VTOL_TAKEOFF,
        mavlink.MAV_CMD_NAV_LAND,
        mavlink.MAV_CMD_NAV_VTOL_LAND,
        mavlink.MAV_CMD_NAV_LOITER_UNLIM,
        mavlink.MAV_CMD_NAV_LOITER_TURNS,
        mavlink.MAV_CMD_NAV_LOITER_TIME,
        mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH,
        mavlink.MAV_CMD_NAV_DELAY,
        mavlink.MAV_CMD_CONDITION_DELAY,
    }
)


@dataclass(frozen=True)
class VehicleLimits:
    """Performance of the simulated airframe."""

    cruise_speed_m_s: float
    min_speed_m_s: float
    max_speed_m_s: float
    accel_m_s2: float
    yaw_rate_deg_s: float
    min_turn_radius_m: float
    climb_rate_m_s: float
    sink_rate_m_s: float
    land_speed_m_s: float
    acceptance_radius_m: float
    loiter_radius_m: float
    takeoff_alt_m: float
    rtl_alt_m: float
    # ArduPlane navigation (AP_L1_Control, verify_nav_wp, AP_Landing); unused by copters.
    bank_limit_deg: float = 65.0  # ROLL_LIMIT_DEG
    l1_period_s: float = 15.0  # NAVL1_PERIOD
    l1_damping: float = 0.75  # NAVL1_DAMPING
    takeoff_pitch_deg: float = 15.0  # NAV_TAKEOFF param1 when the item gives none
    flare_alt_m: float = 3.0  # LAND_FLARE_ALT
    flare_sec_s: float = 3.0  # LAND_FLARE_SEC (plane.parm)
    flare_sink_m_s: float = 0.25  # TECS_LAND_SINK: the sink rate held after the flare
    vert_accel_m_s2: float = 7.0  # TECS_VERT_ACC: how hard the takeoff climb levels off

    # The firmware profiles derive the limits from their parameter tables (sim/firmware);
    # these are the airframes' values where no parameter says otherwise, and ArduPilot
    # SITL's defaults where one does.

    @classmethod
    def copter(cls) -> VehicleLimits:
        # ArduCopter 4.8's WP_SPD 10 m/s, WP_ACC 2.5, WP_SPD_UP 2.5, WP_SPD_DN 1.5,
        # LAND_SPD_MS 0.5, WP_RADIUS_M 2, RTL_ALT_M 15.
        return cls(
            cruise_speed_m_s=10.0,
            min_speed_m_s=0.0,
            max_speed_m_s=20.0,
            accel_m_s2=2.5,
            yaw_rate_deg_s=90.0,
            min_turn_radius_m=0.0,
            climb_rate_m_s=2.5,
            sink_rate_m_s=1.5,
            land_speed_m_s=0.5,
            acceptance_radius_m=2.0,
            loiter_radius_m=10.0,
            takeoff_alt_m=10.0,
            rtl_alt_m=15.0,
        )

    @classmethod
    def plane(cls) -> VehicleLimits:
        # ArduPlane SITL's defaults (plane.parm): AIRSPEED_CRUISE 22 m/s, AIRSPEED_MIN 10,
        # AIRSPEED_MAX 30, ROLL_LIMIT_DEG 65 (the radius below is
        # v^2 / (g tan 65 deg) at cruise), TECS_CLMB_MAX 5 m/s, TECS_SINK_MAX 5 m/s,
        # WP_RADIUS 50 m, WP_LOITER_RAD 80 m, TKOFF_ALT 50 m, RTL_ALTITUDE 100 m.
        return cls(
            cruise_speed_m_s=22.0,
            min_speed_m_s=10.0,
            max_speed_m_s=30.0,
            accel_m_s2=2.0,
            yaw_rate_deg_s=0.0,
            min_turn_radius_m=22.0**2 / (GRAVITY_M_S2 * math.tan(math.radians(65.0))),
            climb_rate_m_s=5.0,
            sink_rate_m_s=5.0,
            land_speed_m_s=1.0,
            acceptance_radius_m=50.0,
            loiter_radius_m=80.0,
            takeoff_alt_m=50.0,
            rtl_alt_m=100.0,
        )

    @classmethod
    def for_type(cls, vehicle_type: VehicleType) -> VehicleLimits:
        return cls.plane() if vehicle_type is VehicleType.PLANE else cls.copter()


def _wrap_pi(angle: float) -> float:
    return (angle + math.pi) % _TWO_PI - math.pi


def _clamp(value: float, low: float, high: float) -> float:
    return low if value < low else high if value > high else value


class Vehicle:
    """Kinematic state and one-step motion primitives (all in SI units)."""

    def __init__(self, vehicle_type: VehicleType, home: LocalFrame, limits: VehicleLimits | None = None) -> None:
        self.vehicle_type = VehicleType(vehicle_type)
        self.home = home
        self.limits = limits or VehicleLimits.for_type(self.vehicle_type)
        self.is_plane = self.vehicle_type is VehicleType.PLANE
        self.cruise_speed_m_s = self.limits.cruise_speed_m_s
        self.climb_rate_m_s = self.limits.climb_rate_m_s
        self.sink_rate_m_s = self.limits.sink_rate_m_s
        self.north_m = 0.0
        self.east_m = 0.0
        self.up_m = 0.0
        self.vn_m_s = 0.0
        self.ve_m_s = 0.0
        self.vu_m_s = 0.0
        self.heading_rad = 0.0
        self.roll_rad = 0.0
        self.landed = True
        self._turn_rate_rad_s = 0.0

    # ------------------------------------------------------------------ state

    @property
    def ground_speed_m_s(self) -> float:
        return math.hypot(self.vn_m_s, self.ve_m_s)

    @property
    def position_deg(self) -> tuple[float, float]:
        return self.home.ne2geodetic(self.north_m, self.east_m)

    @property
    def alt_amsl_m(self) -> float:
        return self.home.alt0_m + self.up_m

    def local_target(self, item: MissionItem) -> tuple[float, float, float]:
        """Where an item points, in the local frame; lat/lon 0,0 means "here"."""
        if item.x == 0 and item.y == 0:
            n, e = self.north_m, self.east_m
        else:
            n, e = self.home.geodetic2ne(item.x / 1e7, item.y / 1e7)
        up = item.z - self.home.alt0_m if item.frame in AMSL_FRAMES else item.z
        return n, e, up

    def set_speed(self, speed_m_s: float) -> None:
        self.cruise_speed_m_s = _clamp(speed_m_s, max(self.limits.min_speed_m_s, 0.5), self.limits.max_speed_m_s)

    def stop_on_ground(self) -> None:
        self.up_m = 0.0
        self.vn_m_s = self.ve_m_s = self.vu_m_s = 0.0
        self.roll_rad = 0.0
        self._turn_rate_rad_s = 0.0
        self.landed = True

    # ------------------------------------------------------------------ primitives

    def fly_to(
        self, n: float, e: float, up: float, dt: float, exit_speed_m_s: float = 0.0, speed_m_s: float | None = None
    ) -> None:
        """One step toward a point; copters arrive at exit_speed (0: stop there)."""
        speed = self.cruise_speed_m_s if speed_m_s is None else speed_m_s
        dn = n - self.north_m
        de = e - self.east_m
        if self.is_plane:
            self._steer_plane(math.atan2(de, dn), speed, dt)
        else:
            dist = math.hypot(dn, de)
            if dist > 1e-6:
                v = min(speed, math.sqrt(exit_speed_m_s * exit_speed_m_s + 2.0 * self.limits.accel_m_s2 * dist))
                self._steer_copter(dn / dist * v, de / dist * v, dt)
            else:
                self._steer_copter(0.0, 0.0, dt)
        self._climb_toward(up, dt)
        self._advance(dt)

    def track_to(
        self,
        n0: float,
        e0: float,
        n: float,
        e: float,
        up: float,
        dt: float,
        exit_speed_m_s: float = 0.0,
        switch_radius_m: float = 0.0,
    ) -> None:
        """One step along the leg (n0, e0) -> (n, e), steering for a point on it a little
        ahead, so that the vehicle returns to the line rather than cutting across.

        A copter brakes to exit_speed by the time it is switch_radius_m from the end
        (where the next leg takes over), less a quarter metre so that it gets there."""
        if self.is_plane:
            self.l1_track(n0, e0, n, e, dt)
            self._climb_toward(up, dt)
            self._advance(dt)
            return
        ln, le = n - n0, e - e0
        length = math.hypot(ln, le)
        if length < 1.0:
            self.fly_to(n, e, up, dt, exit_speed_m_s)
            return
        un, ue = ln / length, le / length
        along = (self.north_m - n0) * un + (self.east_m - e0) * ue
        v = self.ground_speed_m_s
        lookahead = max(2.5 * v, 0.5 * self.limits.min_turn_radius_m) if self.is_plane else max(1.0 * v, 3.0)
        carrot = min(length, max(along, 0.0) + lookahead)
        cn, ce = n0 + un * carrot, e0 + ue * carrot
        if self.is_plane:
            self._steer_plane(math.atan2(ce - self.east_m, cn - self.north_m), self.cruise_speed_m_s, dt)
        else:
            dn, de = cn - self.north_m, ce - self.east_m
            to_carrot = math.hypot(dn, de)
            remaining = max(0.0, math.hypot(n - self.north_m, e - self.east_m) - max(0.0, switch_radius_m - 0.25))
            braking_m_s2 = BRAKING * self.limits.accel_m_s2
            speed = min(self.cruise_speed_m_s, math.sqrt(exit_speed_m_s**2 + 2.0 * braking_m_s2 * remaining))
            if to_carrot > 1e-6:
                self._steer_copter(dn / to_carrot * speed, de / to_carrot * speed, dt)
            else:
                self._steer_copter(0.0, 0.0, dt)
        self._climb_toward(up, dt)
        self._advance(dt)

    def orbit(self, n: float, e: float, up: float, radius_m: float, clockwise: bool, dt: float) -> None:
        """One step along a circle around (n, e); converges onto it from anywhere."""
        radius = max(radius_m, self.limits.min_turn_radius_m if self.is_plane else 1.0)
        rn = self.north_m - n
        re = self.east_m - e
        d = math.hypot(rn, re)
        bearing = math.atan2(re, rn)
        # Tangent, bent inward when outside the circle and outward when inside.
        correction = math.atan2(d - radius, 0.5 * radius)
        sign = 1.0 if clockwise else -1.0
        course = bearing + sign * (0.5 * math.pi + correction)
        if self.is_plane:
            self._steer_plane(course, self.cruise_speed_m_s, dt)
        else:
            speed = min(self.cruise_speed_m_s, math.sqrt(self.limits.accel_m_s2 * radius))  # v^2/r within accel
            self._steer_copter(math.cos(course) * speed, math.sin(course) * speed, dt)
        self._climb_toward(up, dt)
        self._advance(dt)

    def hold(self, n: float, e: float, up: float, dt: float) -> None:
        """Copters hover on the point; planes circle it."""
        if self.is_plane:
            self.orbit(n, e, up, self.limits.loiter_radius_m, True, dt)
        else:
            self.fly_to(n, e, up, dt)

    def descend(self, dt: float, n: float | None = None, e: float | None = None) -> None:
        """Copter landing: stay over the point, descend fast then at land speed."""
        n = self.north_m if n is None else n
        e = self.east_m if e is None else e
        dn = n - self.north_m
        de = e - self.east_m
        dist = math.hypot(dn, de)
        v = min(self.cruise_speed_m_s, math.sqrt(2.0 * self.limits.accel_m_s2 * dist))
        if dist > 1e-6:
            self._steer_copter(dn / dist * v, de / dist * v, dt)
        else:
            self._steer_copter(0.0, 0.0, dt)
        rate = self.sink_rate_m_s if self.up_m > _HIGH_LAND_ALT_M else self.limits.land_speed_m_s
        self.vu_m_s = -rate
        self._advance(dt)

    def roll_out(self, dt: float) -> bool:
        """Plane on the runway: brake along its heading; True once stopped."""
        v = max(0.0, self.ground_speed_m_s - self.limits.accel_m_s2 * 2.0 * dt)
        self.vn_m_s = math.cos(self.heading_rad) * v
        self.ve_m_s = math.sin(self.heading_rad) * v
        self.vu_m_s = 0.0
        self.roll_rad = 0.0
        self.north_m += self.vn_m_s * dt
        self.east_m += self.ve_m_s * dt
        return v == 0.0

    def ground_run(self, dt: float) -> None:
        """Plane take-off roll: accelerate straight ahead on the ground."""
        v = min(self.cruise_speed_m_s, self.ground_speed_m_s + self.limits.accel_m_s2 * 2.0 * dt)
        self.vn_m_s = math.cos(self.heading_rad) * v
        self.ve_m_s = math.sin(self.heading_rad) * v
        self.north_m += self.vn_m_s * dt
        self.east_m += self.ve_m_s * dt

    # ------------------------------------------------------------------ plane navigation

    @property
    def l1_distance_m(self) -> float:
        """AP_L1_Control's L1 distance: damping * period * ground speed / pi."""
        return self.limits.l1_damping * self.limits.l1_period_s * max(self.ground_speed_m_s, 0.1) / math.pi

    def l1_track(self, n0: float, e0: float, n: float, e: float, dt: float) -> None:
        """One step of ArduPlane's L1 waypoint guidance along A (n0, e0) -> B (n, e)
        (AP_L1_Control::update_waypoint): back to A when more than L1 behind it,
        straight at B once 3 s past it, else the L1 point on the line with a capture
        angle of at most 45 degrees; the lateral acceleration K v^2 / L1 sin(Nu),
        K = 4 damping^2, within the bank limit."""
        v_n, v_e = self.vn_m_s, self.ve_m_s
        speed = math.hypot(v_n, v_e)
        if speed < 0.1:
            speed = 0.1
            v_n, v_e = math.cos(self.heading_rad) * speed, math.sin(self.heading_rad) * speed
        l1 = self.limits.l1_damping * self.limits.l1_period_s * speed / math.pi
        ab_n, ab_e = n - n0, e - e0
        ab_len = math.hypot(ab_n, ab_e)
        if ab_len < 1e-6:
            ab_n, ab_e = n - self.north_m, e - self.east_m
            if math.hypot(ab_n, ab_e) < 1e-6:
                ab_n, ab_e = math.cos(self.heading_rad), math.sin(self.heading_rad)
        norm = math.hypot(ab_n, ab_e)
        ab_n, ab_e = ab_n / norm, ab_e / norm
        a_n, a_e = self.north_m - n0, self.east_m - e0
        a_dist = math.hypot(a_n, a_e)
        along = a_n * ab_n + a_e * ab_e

        def toward(p_n: float, p_e: float) -> float:
            # Nu to fly straight at a point: the angle of the velocity to the line of sight.
            d = math.hypot(p_n, p_e)
            u_n, u_e = (-p_n / d, -p_e / d) if d > 1e-9 else (ab_n, ab_e)
            return math.atan2(v_n * u_e - v_e * u_n, v_n * u_n + v_e * u_e)

        if a_dist > l1 and along / max(a_dist, 1.0) < -0.7071:
            nu = toward(a_n, a_e)
        elif along > ab_len + speed * 3.0:
            nu = toward(self.north_m - n, self.east_m - e)
        else:
            nu2 = math.atan2(v_n * ab_e - v_e * ab_n, v_n * ab_n + v_e * ab_e)
            crosstrack = a_n * ab_e - a_e * ab_n
            nu1 = math.asin(_clamp(crosstrack / max(l1, 0.1), -0.7071, 0.7071))
            nu = nu1 + nu2
        # North/east as ArduPilot's x/y: a positive Nu asks for a right turn (positive roll).
        nu = _clamp(nu, -0.5 * math.pi, 0.5 * math.pi)
        k_l1 = 4.0 * self.limits.l1_damping**2
        lat_acc = k_l1 * speed * speed / l1 * math.sin(nu)
        self._steer_plane_accel(lat_acc, self.cruise_speed_m_s, dt)

    def l1_loiter(self, n: float, e: float, radius_m: float, direction: int, dt: float) -> bool:
        """One step of ArduPlane's L1 loiter (AP_L1_Control::update_loiter) round
        (n, e), clockwise seen from above for ``direction`` 1: the capture toward
        the centre, or the circle's PD law plus its centripetal term, whichever
        turns harder toward the circle. True while on the circle (its
        reached_loiter_target)."""
        v_n, v_e = self.vn_m_s, self.ve_m_s
        speed = math.hypot(v_n, v_e)
        if speed < 0.1:
            speed = 0.1
            v_n, v_e = math.cos(self.heading_rad) * speed, math.sin(self.heading_rad) * speed
        lim = self.limits
        l1 = lim.l1_damping * lim.l1_period_s * speed / math.pi
        omega = 2.0 * math.pi / lim.l1_period_s
        a_n, a_e = self.north_m - n, self.east_m - e
        d = max(math.hypot(a_n, a_e), 1e-6)
        u_n, u_e = a_n / d, a_e / d
        xtrack_vel_cap = u_n * v_e - u_e * v_n
        ltrack_vel_cap = -(v_n * u_n + v_e * u_e)
        nu = _clamp(math.atan2(xtrack_vel_cap, ltrack_vel_cap), -0.5 * math.pi, 0.5 * math.pi)
        acc_cap = 4.0 * lim.l1_damping**2 * speed * speed / l1 * math.sin(nu)
        err = d - radius_m
        pd = err * omega * omega - ltrack_vel_cap * 2.0 * lim.l1_damping * omega
        vel_tangent = xtrack_vel_cap * direction
        if ltrack_vel_cap < 0.0 and vel_tangent < 0.0:
            pd = max(pd, 0.0)
        acc_circ = direction * (pd + vel_tangent * vel_tangent / max(0.5 * radius_m, radius_m + err))
        capture = err > 0.0 and direction * acc_cap < direction * acc_circ
        self._steer_plane_accel(acc_cap if capture else acc_circ, self.cruise_speed_m_s, dt)
        return not capture

    def _steer_plane_accel(self, lat_acc_m_s2: float, speed: float, dt: float) -> None:
        """Fly at ``speed`` (airspeed, no wind) turning with a lateral acceleration
        (positive: to the right) within the bank limit."""
        lim = self.limits
        v = self.ground_speed_m_s
        speed = _clamp(speed, lim.min_speed_m_s, lim.max_speed_m_s)
        v += _clamp(speed - v, -lim.accel_m_s2 * dt, lim.accel_m_s2 * dt)
        v = max(v, lim.min_speed_m_s)
        max_acc = GRAVITY_M_S2 * math.tan(math.radians(lim.bank_limit_deg))
        acc = _clamp(lat_acc_m_s2, -max_acc, max_acc)
        rate = acc / v
        self.heading_rad = _wrap_pi(self.heading_rad + rate * dt)
        self._turn_rate_rad_s = rate
        self.roll_rad = math.atan2(acc, GRAVITY_M_S2)
        self.vn_m_s = math.cos(self.heading_rad) * v
        self.ve_m_s = math.sin(self.heading_rad) * v

    # ------------------------------------------------------------------ internals

    def _steer_copter(self, want_vn: float, want_ve: float, dt: float) -> None:
        dvn = want_vn - self.vn_m_s
        dve = want_ve - self.ve_m_s
        dv = math.hypot(dvn, dve)
        max_dv = self.limits.accel_m_s2 * dt
        if dv > max_dv:
            k = max_dv / dv
            dvn *= k
            dve *= k
        self.vn_m_s += dvn
        self.ve_m_s += dve
        speed = math.hypot(self.vn_m_s, self.ve_m_s)
        if speed > self.limits.max_speed_m_s:
            k = self.limits.max_speed_m_s / speed
            self.vn_m_s *= k
            self.ve_m_s *= k
        if speed > 0.5:
            # The nose follows the track at the yaw rate limit.
            err = _wrap_pi(math.atan2(self.ve_m_s, self.vn_m_s) - self.heading_rad)
            max_turn = math.radians(self.limits.yaw_rate_deg_s) * dt
            self.heading_rad = _wrap_pi(self.heading_rad + _clamp(err, -max_turn, max_turn))
        # Bank as a multirotor would lean into its acceleration (cosmetic).
        self.roll_rad = _clamp(math.atan2(dv / dt if dt > 0 else 0.0, GRAVITY_M_S2), 0.0, 0.6)

    def _steer_plane(self, course: float, speed: float, dt: float) -> None:
        v = self.ground_speed_m_s
        lim = self.limits
        speed = _clamp(speed, lim.min_speed_m_s, lim.max_speed_m_s)
        v += _clamp(speed - v, -lim.accel_m_s2 * dt, lim.accel_m_s2 * dt)
        v = max(v, lim.min_speed_m_s)
        max_rate = v / lim.min_turn_radius_m
        err = _wrap_pi(course - self.heading_rad)
        # Turn rate proportional to the heading error (1/s), saturated at v / r_min.
        rate = _clamp(2.0 * err, -max_rate, max_rate)
        self.heading_rad = _wrap_pi(self.heading_rad + rate * dt)
        self._turn_rate_rad_s = rate
        self.roll_rad = math.atan2(v * rate, GRAVITY_M_S2)
        self.vn_m_s = math.cos(self.heading_rad) * v
        self.ve_m_s = math.sin(self.heading_rad) * v

    def _climb_toward(self, up: float, dt: float) -> None:
        want = _clamp(_ALT_GAIN_1_S * (up - self.up_m), -self.sink_rate_m_s, self.climb_rate_m_s)
        dv = self.limits.accel_m_s2 * dt
        self.vu_m_s += _clamp(want - self.vu_m_s, -dv, dv)

    def _advance(self, dt: float) -> None:
        self.north_m += self.vn_m_s * dt
        self.east_m += self.ve_m_s * dt
        self.up_m += self.vu_m_s * dt
        if self.up_m > 0.05:
            self.landed = False
        elif self.up_m < 0.0:
            self.up_m = 0.0
            self.vu_m_s = max(self.vu_m_s, 0.0)


# ---------------------------------------------------------------------- tasks


class Task:
    """Something the vehicle is doing; ``update`` returns True when it is done."""

    def update(self, v: Vehicle, dt: float) -> bool:
        raise NotImplementedError


@dataclass
class Idle(Task):
    """On the ground, motors idle (or disarmed)."""

    def update(self, v: Vehicle, dt: float) -> bool:
        if v.landed:
            v.stop_on_ground()
        return False


@dataclass
class Takeoff(Task):
    up_m: float
    n: float | None = None
    e: float | None = None
    pitch_deg: float | None = None  # a plane's minimum climb pitch (NAV_TAKEOFF param1)

    def update(self, v: Vehicle, dt: float) -> bool:
        if v.is_plane:
            # ArduPlane: roll along the runway, rotate, then climb holding the course it
            # had on the ground, at the takeoff pitch within the climb rate limit, until
            # above the takeoff altitude (verify_takeoff).
            if v.landed and v.ground_speed_m_s < 0.8 * v.cruise_speed_m_s:
                v.ground_run(dt)
                return False
            pitch = self.pitch_deg if self.pitch_deg is not None and self.pitch_deg > 0 else v.limits.takeoff_pitch_deg
            v._steer_plane_accel(0.0, v.cruise_speed_m_s, dt)
            # Levelling off at TECS_VERT_ACC as it nears the altitude.
            level_off = math.sqrt(2.0 * v.limits.vert_accel_m_s2 * max(self.up_m - v.up_m, 0.0))
            v.vu_m_s = min(v.ground_speed_m_s * math.tan(math.radians(pitch)), v.climb_rate_m_s, level_off)
            v._advance(dt)
            # Done at the takeoff altitude, as ArduPlane's verify_takeoff is.
            return v.up_m >= self.up_m - 0.5
        if self.n is None or self.e is None:
            self.n, self.e = v.north_m, v.east_m
        v.fly_to(self.n, self.e, self.up_m, dt)
        return v.up_m >= self.up_m - 0.5


@dataclass
class GoTo(Task):
    n: float
    e: float
    up: float
    radius_m: float
    hold_s: float = 0.0
    exit_speed_m_s: float = 0.0
    # Where the leg starts (the previous waypoint); None: where the vehicle is.
    line_from: tuple[float, float] | None = None
    _held_s: float = -1.0

    def update(self, v: Vehicle, dt: float) -> bool:
        if self.line_from is None:
            self.line_from = (v.north_m, v.east_m)
        if self._held_s >= 0.0:
            v.hold(self.n, self.e, self.up, dt)
            self._held_s += dt
            return self._held_s >= self.hold_s
        if self.hold_s > 0.0:  # stop on the point itself
            v.track_to(*self.line_from, self.n, self.e, self.up, dt)
        else:
            v.track_to(*self.line_from, self.n, self.e, self.up, dt, self.exit_speed_m_s, self.radius_m)
        if self._reached(v):
            if self.hold_s <= 0.0:
                return True
            self._held_s = 0.0
        return False

    def _reached(self, v: Vehicle) -> bool:
        dn = self.n - v.north_m
        de = self.e - v.east_m
        dist = math.hypot(dn, de)
        if v.is_plane:
            # ArduPlane's verify_nav_wp: within the acceptance distance, or past the
            # line through the waypoint square to the leg ("passed waypoint").
            if dist <= self.radius_m:
                return True
            assert self.line_from is not None
            ln = self.n - self.line_from[0]
            le = self.e - self.line_from[1]
            return ln * dn + le * de < 0.0
        return dist <= self.radius_m and abs(self.up - v.up_m) <= 1.0


@dataclass
class Loiter(Task):
    """Circle (plane, or copter with a radius) or hover over a point, for a while."""

    n: float
    e: float
    up: float
    radius_m: float = 0.0
    clockwise: bool = True
    duration_s: float | None = None
    turns: float | None = None
    _timer_s: float = -1.0
    _angle_rad: float = 0.0
    _last_bearing: float | None = None

    def update(self, v: Vehicle, dt: float) -> bool:
        circling = v.is_plane or self.radius_m > 0.0 or self.turns is not None
        radius = self.radius_m or v.limits.loiter_radius_m
        if circling:
            v.orbit(self.n, self.e, self.up, radius, self.clockwise, dt)
        else:
            v.fly_to(self.n, self.e, self.up, dt)
        dist = math.hypot(v.north_m - self.n, v.east_m - self.e)
        on_station = abs(dist - radius) < max(10.0, 0.25 * radius) if circling else dist <= v.limits.acceptance_radius_m
        if self._timer_s < 0.0:
            if not (on_station and abs(v.up_m - self.up) < 2.0):
                return False
            self._timer_s = 0.0
        self._timer_s += dt
        if self.turns is not None:
            bearing = math.atan2(v.east_m - self.e, v.north_m - self.n)
            if self._last_bearing is not None:
                self._angle_rad += abs(_wrap_pi(bearing - self._last_bearing))
            self._last_bearing = bearing
            return self._angle_rad >= self.turns * _TWO_PI
        if self.duration_s is not None:
            return self._timer_s >= self.duration_s
        return False


@dataclass
class LoiterToAlt(Task):
    """A plane's NAV_LOITER_TO_ALT as ArduPlane flies it (verify_loiter_to_alt,
    update_loiter, ModeLoiter::isHeadingLinedUp): along the leg toward the centre
    while more than 3 radii away and not yet circling, then the L1 loiter;
    descend (or climb) to the altitude; once within 5 m of it, leave when the
    circle's course where the vehicle projects onto it points at the next
    waypoint within 10 degrees (10 more per full circle flown since).
    ``exit_to`` is that next waypoint (None: leave at the altitude). ``xtrack``
    (param4 > 0): the next leg starts where it leaves, else at the centre."""

    n: float
    e: float
    up: float
    radius_m: float
    direction: int
    exit_to: tuple[float, float] | None
    xtrack: bool
    line_from: tuple[float, float] | None = None
    left_at: tuple[float, float] | None = None
    _circling: bool = False
    _reached_alt: bool = False
    _swept_rad: float = 0.0
    _last_bearing: float | None = None

    def update(self, v: Vehicle, dt: float) -> bool:
        if self.line_from is None:
            self.line_from = (v.north_m, v.east_m)
        far = math.hypot(v.north_m - self.n, v.east_m - self.e) > 3.0 * self.radius_m
        if not self._circling and far:
            v.l1_track(*self.line_from, self.n, self.e, dt)
        else:
            self._circling = v.l1_loiter(self.n, self.e, self.radius_m, self.direction, dt) or self._circling
        v._climb_toward(self.up, dt)
        v._advance(dt)
        if not self._circling:
            return False
        bearing = math.atan2(v.east_m - self.e, v.north_m - self.n)
        if self._last_bearing is not None:
            self._swept_rad += abs(_wrap_pi(bearing - self._last_bearing))
        self._last_bearing = bearing
        if not self._reached_alt:
            if abs(v.up_m - self.up) >= 5.0:
                return False
            self._reached_alt = True
            self._swept_rad = 0.0  # the laps that widen the exit count from here
        if self.exit_to is None or math.hypot(self.exit_to[0] - self.n, self.exit_to[1] - self.e) < 1.05 * self.radius_m:
            return self._leave(v)
        # ArduPlane 4.x isHeadingLinedUp: the course the circle has where the vehicle
        # projects onto it, against the bearing from there to the next waypoint.
        pn, pe = self.n + self.radius_m * math.cos(bearing), self.e + self.radius_m * math.sin(bearing)
        want = math.atan2(self.exit_to[1] - pe, self.exit_to[0] - pn)
        course = bearing + self.direction * 0.5 * math.pi
        if abs(_wrap_pi(want - course)) <= math.radians(10.0 + 10.0 * int(self._swept_rad / _TWO_PI)):
            return self._leave(v)
        return False

    def _leave(self, v: Vehicle) -> bool:
        self.left_at = (v.north_m, v.east_m) if self.xtrack else (self.n, self.e)
        return True


@dataclass
class Land(Task):
    """Land on a point (or straight ahead / right here when none is given).

    Copters get over the point, then descend. Planes land as ArduPlane's
    AP_Landing slope does: along the line from the previous waypoint
    (``line_from``) to the landing point, descending on the slope from the
    height they start at to the point; at LAND_FLARE_ALT (or LAND_FLARE_SEC of
    sink) they lock their heading and sink slowly to touchdown, then roll out.
    """

    n: float | None = None
    e: float | None = None
    line_from: tuple[float, float] | None = None
    _phase: str = "start"
    _from_up_m: float = 0.0
    _flare_sink_m_s: float = 0.0
    _approach: GoTo | None = None

    # Without a previous waypoint (a landing after RTL) the plane first flies out to
    # an approach point on this slope (rise over run), as a pilot would set one up.
    APPROACH_SLOPE = math.tan(math.radians(5.0))

    def update(self, v: Vehicle, dt: float) -> bool:
        if v.is_plane:
            return self._plane(v, dt)
        if (
            self.n is not None
            and self.e is not None
            and math.hypot(self.n - v.north_m, self.e - v.east_m) > v.limits.acceptance_radius_m
            and v.up_m > 1.0
        ):
            v.fly_to(self.n, self.e, v.up_m, dt)  # get over the spot first
            return False
        v.descend(dt, self.n, self.e)
        if v.up_m <= 0.0:
            v.stop_on_ground()
            return True
        return False

    def _plane(self, v: Vehicle, dt: float) -> bool:
        if self._phase == "start":
            self._phase = "rollout" if v.landed else "approach"
            if self.line_from is None and not v.landed and self.n is not None and self.e is not None:
                self._set_up_approach(v)
            if self.line_from is None:
                self.line_from = (v.north_m, v.east_m)
            self._from_up_m = v.up_m
        if self._phase == "out":
            assert self._approach is not None
            if self._approach.update(v, dt):
                self.line_from = (self._approach.n, self._approach.e)
                self._from_up_m = v.up_m
                self._phase = "approach"
            return False
        if self._phase == "approach":
            lim = v.limits
            if v.up_m <= lim.flare_alt_m or v.up_m <= -v.vu_m_s * lim.flare_sec_s:
                self._phase = "flare"
                # The flare takes about LAND_FLARE_SEC, at no less than the landing sink rate.
                self._flare_sink_m_s = max(lim.flare_sink_m_s, v.up_m / max(lim.flare_sec_s, 0.1))
            elif self.n is None or self.e is None:
                v._steer_plane_accel(0.0, v.cruise_speed_m_s, dt)
                v._climb_toward(-1.0, dt)
                v._advance(dt)
                return False
            else:
                n0, e0 = self.line_from  # type: ignore[misc]
                ln, le = self.n - n0, self.e - e0
                length = math.hypot(ln, le)
                along = ((v.north_m - n0) * ln + (v.east_m - e0) * le) / length if length > 1.0 else 1.0
                target = self._from_up_m * (1.0 - _clamp(along / max(length, 1.0), 0.0, 1.0))
                v.l1_track(n0, e0, self.n, self.e, dt)
                v._climb_toward(target - 1.0 if along >= length else target, dt)
                v._advance(dt)
                return False
        if self._phase == "flare":
            v._steer_plane_accel(0.0, v.cruise_speed_m_s, dt)  # heading locked
            v.vu_m_s = -self._flare_sink_m_s
            v._advance(dt)
            if v.up_m <= 0.05:
                v.up_m = 0.0
                v.vu_m_s = 0.0
                v.landed = True
                self._phase = "rollout"
            return False
        if v.roll_out(dt):
            v.stop_on_ground()
            return True
        return False

    def _set_up_approach(self, v: Vehicle) -> None:
        assert self.n is not None and self.e is not None
        need_m = v.up_m / self.APPROACH_SLOPE
        rn, re = v.north_m - self.n, v.east_m - self.e
        dist = math.hypot(rn, re)
        ahead = abs(_wrap_pi(math.atan2(-re, -rn) - v.heading_rad)) < math.radians(60)
        if dist >= need_m and ahead:
            return
        out_m = max(need_m, 3.0 * v.limits.min_turn_radius_m)
        if dist < 1.0:
            rn, re, dist = -math.cos(v.heading_rad), -math.sin(v.heading_rad), 1.0
        self._approach = GoTo(self.n + rn / dist * out_m, self.e + re / dist * out_m, v.up_m, v.limits.acceptance_radius_m)
        self._phase = "out"


@dataclass
class ReturnToLaunch(Task):
    """Climb to the return altitude if lower, fly home at it, land there."""

    rtl_alt_m: float
    _alt_m: float | None = None
    _phase: str = "climb"
    _leg_from: tuple[float, float] | None = None
    _land: Land = field(default_factory=lambda: Land(0.0, 0.0))

    def update(self, v: Vehicle, dt: float) -> bool:
        if self._alt_m is None:
            if v.landed:
                return True  # nothing to return from
            self._alt_m = max(self.rtl_alt_m, v.up_m)
        if self._phase == "climb":
            if v.is_plane or v.up_m >= self._alt_m - 1.0:
                # Planes start their approach from wherever they are.
                self._phase = "land" if v.is_plane else "home"
            else:
                v.fly_to(v.north_m, v.east_m, self._alt_m, dt)
                return False
        if self._phase == "home":
            if self._leg_from is None:
                self._leg_from = (v.north_m, v.east_m)
            v.track_to(*self._leg_from, 0.0, 0.0, self._alt_m, dt)
            if math.hypot(v.north_m, v.east_m) <= v.limits.acceptance_radius_m:
                self._phase = "land"
            return False
        return self._land.update(v, dt)


@dataclass
class Hold(Task):
    """Stay where asked (hover, or circle for a plane) until told otherwise."""

    n: float
    e: float
    up: float

    def update(self, v: Vehicle, dt: float) -> bool:
        if v.landed and self.up <= 0.0:
            v.stop_on_ground()
            return False
        v.hold(self.n, self.e, self.up, dt)
        return False


@dataclass
class Delay(Task):
    seconds: float
    n: float
    e: float
    up: float
    _elapsed_s: float = 0.0

    def update(self, v: Vehicle, dt: float) -> bool:
        if v.landed:
            v.stop_on_ground()
        else:
            v.hold(self.n, self.e, self.up, dt)
        self._elapsed_s += dt
        return self._elapsed_s >= self.seconds


# ---------------------------------------------------------------------- missions


class EventKind(enum.Enum):
    CURRENT_CHANGED = "current_changed"
    ITEM_REACHED = "item_reached"
    MISSION_COMPLETE = "mission_complete"


@dataclass(frozen=True)
class MissionEvent:
    kind: EventKind
    seq: int = 0


class MissionRunner:
    """Flies a mission list from a sequence number on; yields MissionEvents.

    ``first_seq`` is the first item that can be flown (1 for ArduPilot, whose
    seq 0 is home). When the last item is done the vehicle returns and lands
    if it is still in the air.
    """

    _MAX_DO_ITEMS_PER_STEP = 64  # a DO_JUMP loop without a NAV item must not hang us

    def __init__(self, vehicle: Vehicle, items: Sequence[MissionItem], current: int, first_seq: int = 0) -> None:
        self.v = vehicle
        self.items = tuple(items)
        self.first_seq = first_seq
        self.current = max(current, first_seq)
        self.task: Task | None = None
        self.complete = False
        self._jumps_done: dict[int, int] = {}
        # The waypoint just reached, where the next leg starts (None: no leg, use "here").
        self._leg_start: tuple[float, float] | None = None
        self._events: list[MissionEvent] = []

    def set_current(self, seq: int) -> None:
        """Jump to an item (the caller announces the change)."""
        self.current = max(seq, self.first_seq)
        self.task = None
        self.complete = False
        self._leg_start = None

    def step(self, dt: float) -> list[MissionEvent]:
        if self.task is None and not self.complete:
            self._load()
        if self.task is not None and self.task.update(self.v, dt):
            done, self.task = self.task, None
            if isinstance(done, GoTo):
                self._leg_start = (done.n, done.e)
            else:
                self._leg_start = done.left_at if isinstance(done, LoiterToAlt) else None
            if self.complete:
                pass  # the closing return has landed
            else:
                self._events.append(MissionEvent(EventKind.ITEM_REACHED, self.current))
                self._advance()
                # DO items after a reached NAV item run in the same cycle, as AP_Mission's
                # update() does, so their events come with the NAV item's.
                self._load()
        events, self._events = self._events, []
        return events

    def _advance(self) -> None:
        self.current += 1
        if self.current < len(self.items):
            self._events.append(MissionEvent(EventKind.CURRENT_CHANGED, self.current))

    def _load(self) -> None:
        for _ in range(self._MAX_DO_ITEMS_PER_STEP):
            if self.current >= len(self.items):
                self._finish()
                return
            item = self.items[self.current]
            if item.command in NAV_COMMANDS:
                self.task = self._nav_task(item)
                return
            jumped = self._do(item)
            if not jumped:
                self._events.append(MissionEvent(EventKind.ITEM_REACHED, self.current))
                self._advance()

    def _finish(self) -> None:
        self.complete = True
        self.current = max(len(self.items) - 1, self.first_seq)
        self._events.append(MissionEvent(EventKind.MISSION_COMPLETE, self.current))
        if not self.v.landed:
            self.task = ReturnToLaunch(self.v.limits.rtl_alt_m)

    def _do(self, item: MissionItem) -> bool:
        """Execute a DO/CONDITION item; True if it moved the current item itself."""
        if item.command == mavlink.MAV_CMD_DO_CHANGE_SPEED:
            apply_speed_change(self.v, item.param1, item.param2)
        elif item.command == mavlink.MAV_CMD_DO_JUMP:
            target, repeat = as_int(item.param1), as_int(item.param2)
            done = self._jumps_done.get(self.current, 0)
            if repeat < 0 or done < repeat:
                self._jumps_done[self.current] = done + 1
                self._events.append(MissionEvent(EventKind.ITEM_REACHED, self.current))
                self.current = max(target, self.first_seq)
                self._events.append(MissionEvent(EventKind.CURRENT_CHANGED, self.current))
                return True
        return False

    def _nav_task(self, item: MissionItem) -> Task:
        v = self.v
        cmd = item.command
        n, e, up = v.local_target(item)
        if cmd in (mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_CMD_NAV_VTOL_TAKEOFF):
            return Takeoff(up if up > 0.5 else v.limits.takeoff_alt_m, pitch_deg=finite(item.param1))
        if v.landed and cmd in WAYPOINT_COMMANDS | {
            mavlink.MAV_CMD_NAV_LOITER_TIME,
            mavlink.MAV_CMD_NAV_LOITER_TURNS,
            mavlink.MAV_CMD_NAV_LOITER_UNLIM,
        }:
            # Started on the ground without a takeoff item: go up first, then do it.
            return _Sequence([Takeoff(max(up, v.limits.takeoff_alt_m)), self._nav_task_air(item)])
        return self._nav_task_air(item)

    def _nav_task_air(self, item: MissionItem) -> Task:
        v = self.v
        cmd = item.command
        n, e, up = v.local_target(item)
        if cmd == mavlink.MAV_CMD_NAV_LOITER_TO_ALT and v.is_plane:
            radius = abs(finite(item.param2)) or v.limits.loiter_radius_m
            return LoiterToAlt(
                n,
                e,
                up,
                radius,
                -1 if finite(item.param2) < 0 else 1,
                self._next_position(),
                finite(item.param4) > 0,
                self._leg_start,
            )
        if cmd in WAYPOINT_COMMANDS:
            is_wp = cmd == mavlink.MAV_CMD_NAV_WAYPOINT
            hold = finite(item.param1) if is_wp and not v.is_plane else 0.0
            radius = finite(item.param2) if is_wp else 0.0
            if radius <= 0 and v.is_plane:
                radius = self._plane_turn_distance(n, e)
            radius = radius if radius > 0 else (0.0 if v.is_plane else v.limits.acceptance_radius_m)
            return GoTo(n, e, up, radius, max(hold, 0.0), self._exit_speed(n, e, radius), self._leg_start)
        radius = finite(item.param3)  # its sign gives the direction: >= 0 clockwise
        if cmd == mavlink.MAV_CMD_NAV_LOITER_TIME:
            return Loiter(n, e, up, abs(radius) if v.is_plane else 0.0, radius >= 0, duration_s=max(finite(item.param1), 0.0))
        if cmd == mavlink.MAV_CMD_NAV_LOITER_TURNS:
            return Loiter(n, e, up, abs(radius), radius >= 0, turns=max(finite(item.param1), 0.0))
        if cmd == mavlink.MAV_CMD_NAV_LOITER_UNLIM:
            return Loiter(n, e, up, abs(radius), radius >= 0)
        if cmd in (mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_NAV_VTOL_LAND):
            if item.x == 0 and item.y == 0:
                return Land()
            return Land(n, e, line_from=self._leg_start)
        if cmd == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return ReturnToLaunch(v.limits.rtl_alt_m)
        # NAV_DELAY, CONDITION_DELAY: wait where we are.
        return Delay(max(finite(item.param1), 0.0), v.north_m, v.east_m, v.up_m)

    def _next_position(self) -> tuple[float, float] | None:
        """Where the next NAV item with a position is (north, east), or None."""
        for later in self.items[self.current + 1 :]:
            if later.command in NAV_COMMANDS:
                if later.x == 0 and later.y == 0:
                    return None
                n, e, _ = self.v.local_target(later)
                return n, e
        return None

    def _plane_turn_distance(self, n: float, e: float) -> float:
        """ArduPlane's acceptance distance without param2 (AP_L1_Control::turn_distance):
        min(WP_RADIUS, L1) scaled by the turn onto the next leg up to 90 degrees;
        90 degrees when there is no next leg (setup_turn_angle)."""
        v = self.v
        n0, e0 = self._leg_start or (v.north_m, v.east_m)
        turn_deg = 90.0
        for later in self.items[self.current + 1 :]:
            if later.command not in NAV_COMMANDS:
                continue
            if later.command in WAYPOINT_COMMANDS | {mavlink.MAV_CMD_NAV_LAND} and not (later.x == 0 and later.y == 0):
                n2, e2, _ = v.local_target(later)
                if math.hypot(n2 - n, e2 - e) > 1e-6 and math.hypot(n - n0, e - e0) > 1e-6:
                    turn_deg = abs(math.degrees(_wrap_pi(math.atan2(e2 - e, n2 - n) - math.atan2(e - e0, n - n0))))
            break
        l1 = v.limits.l1_damping * v.limits.l1_period_s * v.cruise_speed_m_s / math.pi
        return min(v.limits.acceptance_radius_m, l1) * min(turn_deg, 90.0) / 90.0

    _LOOKAHEAD_WAYPOINTS = 8

    def _exit_speed(self, n: float, e: float, radius_m: float) -> float:
        """How fast a copter may pass a waypoint.

        At each corner ahead it may go so fast that, turning onto the next leg within
        its acceleration limit, it swings out no farther than the acceptance radius
        (turn radius v^2/a times 1 - cos(turn)); it must stop where the chain of
        waypoints ends; and it must be able to brake along each leg from one corner's
        speed to the next's. A backward pass over the next few waypoints gives all three.
        """
        v = self.v
        if v.is_plane:
            return 0.0
        n0, e0 = self._leg_start or (v.north_m, v.east_m)
        points = [(n0, e0, 0.0), (n, e, radius_m)]
        for later in self.items[self.current + 1 :]:
            if later.command not in NAV_COMMANDS:
                continue
            if later.command not in WAYPOINT_COMMANDS or (later.x == 0 and later.y == 0):
                break
            n2, e2, _ = v.local_target(later)
            r2 = finite(later.param2) if later.command == mavlink.MAV_CMD_NAV_WAYPOINT else 0.0
            points.append((n2, e2, r2 if r2 > 0 else v.limits.acceptance_radius_m))
            if len(points) > self._LOOKAHEAD_WAYPOINTS + 1:
                break
        accel, cruise = v.limits.accel_m_s2, v.cruise_speed_m_s
        speed = 0.0  # at the last point of the chain: stop
        for i in range(len(points) - 2, 0, -1):
            (n0, e0, _), (n1, e1, r1), (n2, e2, _) = points[i - 1], points[i], points[i + 1]
            out_m = math.hypot(n2 - n1, e2 - e1)
            if out_m <= max(r1, 1.0):
                speed = 0.0  # no leg to speak of: its direction says nothing
                continue
            bend = 1.0 - math.cos(_wrap_pi(math.atan2(e2 - e1, n2 - n1) - math.atan2(e1 - e0, n1 - n0)))
            # (three quarters of the radius: the steering needs some of it)
            corner = cruise if bend < 1e-9 else min(cruise, math.sqrt(accel * 0.75 * r1 / bend))
            speed = min(corner, math.sqrt(speed * speed + 2.0 * BRAKING * accel * max(0.0, out_m - r1)))
        return speed


@dataclass
class _Sequence(Task):
    tasks: list[Task]

    def update(self, v: Vehicle, dt: float) -> bool:
        if self.tasks[0].update(v, dt):
            self.tasks.pop(0)
        return not self.tasks


def apply_speed_change(v: Vehicle, speed_type: float, speed_m_s: float) -> bool:
    """DO_CHANGE_SPEED: type 0/1 horizontal, 2 climb, 3 descent; -1 (or 0) keeps it."""
    if not math.isfinite(speed_m_s):
        return False
    kind = as_int(speed_type, 1)
    if speed_m_s == -2:
        if kind in (0, 1):
            v.set_speed(v.limits.cruise_speed_m_s)
        return True
    if speed_m_s <= 0:
        return True  # "no change"
    if kind in (0, 1):
        v.set_speed(speed_m_s)
    elif kind == 2:
        v.climb_rate_m_s = min(speed_m_s, 10.0)
    elif kind == 3:
        v.sink_rate_m_s = min(speed_m_s, 10.0)
    else:
        return False
    return True
