"""Vehicle kinematics: what a copter or a plane can fly, in metres and seconds.

The numbers are the autopilots' own defaults, named after the parameter they
stand for, so that a mission planned with them predicts what ArduPilot flies:

Copter (ArduCopter): WPNAV_SPEED (cruise), WPNAV_ACCEL, WPNAV_RADIUS (the
corner a copter cuts: it starts blending into the next leg that far before a
waypoint).

Plane (ArduPlane): AIRSPEED_CRUISE 22 m/s, ROLL_LIMIT_DEG 65, WP_RADIUS 50 m,
WP_LOITER_RAD 80 m, NAVL1_PERIOD 15 s and NAVL1_DAMPING 0.75, TKOFF_ALT 50 m,
TKOFF_DIST 200 m, TECS_CLMB_MAX 5 m/s (also the sink rate, TECS_SINK_MAX), LAND_FLARE_ALT 3 m
and LAND_FLARE_SEC 2 s. How ArduPlane uses
them (libraries/AP_L1_Control, ArduPlane/commands_logic.cpp, AP_Landing):

- The L1 controller asks for a lateral acceleration K v^2 / L1 sin(Nu) with
  K = 4 damping^2, L1 = damping period v / pi and |Nu| <= 90 deg, so the
  tightest turn it commands has radius L1 / K = period v / (4 pi damping)
  (35 m at 22 m/s, period 15); the bank limit gives v^2 / (g tan(bank))
  (23 m at 65 deg). The turn radius is the larger of the two.
- verify_nav_wp switches to the next waypoint within the acceptance distance
  (the item's param2 when > 0, else min(WP_RADIUS, L1) scaled by the turn
  angle up to 90 deg), or once past the line through the waypoint square to
  the leg ("passed waypoint"). The builder sets param2 to where the predicted
  turn begins, so the autopilot switches there.
- NAV_TAKEOFF climbs along the runway at the item's minimum pitch (param1)
  until TKOFF_ALT; then it flies straight at the next waypoint from where it is.
- NAV_LAND descends on the slope from the previous waypoint's height to the
  landing point, flares at LAND_FLARE_ALT (or LAND_FLARE_SEC of sink) and holds
  its heading until it stops.
- Where no straight approach fits, the landing is a loiter-down (the
  sequence ArduPlane's landing docs recommend): DO_LAND_START,
  NAV_LOITER_TO_ALT on a circle of WP_LOITER_RAD tangent to the final leg,
  descending to ``loiter_land_alt_m``, then NAV_LAND. verify_loiter_to_alt
  leaves the circle once within 5 m of the altitude and heading for the
  landing point (within 10 degrees, 10 more per full circle); with param4 = 1
  (exit cross-track) the final leg starts where it leaves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True)
class CopterKinematics:
    """A multirotor: it can stop and turn anywhere; at a waypoint it cuts the
    corner by starting into the next leg ``waypoint_radius_m`` before it."""

    cruise_speed_m_s: float = 10.0
    accel_m_s2: float = 2.5
    waypoint_radius_m: float = 2.0

    @property
    def is_plane(self) -> bool:
        return False

    def turn_room_m(self, turn_deg: float) -> float:
        """Straight leg the turn uses on each side of its waypoint (its tangent length)."""
        return self.waypoint_radius_m if turn_deg > 1e-6 else 0.0

    def arc_radius_m(self, turn_deg: float) -> float:
        """The radius of the blend from leg to leg: tangent to both, ``waypoint_radius_m`` from the corner."""
        half = math.radians(turn_deg) / 2.0
        return self.waypoint_radius_m / math.tan(half) if half > 1e-9 else math.inf

    @property
    def track_error_m(self) -> float:
        """How far the flown track may stray from the predicted one: at a corner the
        copter brakes and swings out by up to its waypoint radius where the prediction
        blends inside it (bench/flyability.py measured at most 1.3 times the radius).
        Planning and the track check keep the clearance margin plus this."""
        return 1.5 * self.waypoint_radius_m

    @property
    def track_error_zone_m(self) -> float | None:
        """The copter strays only near its corners (it flies straight legs on the line
        and climbs and lands straight up and down): the error is kept within this
        distance of each turn waypoint. None: along the whole track."""
        return 3.0 * (self.waypoint_radius_m + self.track_error_m)

    @property
    def takeoff_run_m(self) -> float:
        return 0.0  # climbs straight up

    def landing_approach_m(self, from_alt_m: float) -> float:
        return 0.0  # descends straight down

    @property
    def rollout_m(self) -> float:
        return 0.0


@dataclass(frozen=True)
class PlaneKinematics:
    """A fixed-wing aircraft flown by ArduPlane (see the module docstring).

    ``turn_radius_given_m`` replaces the radius computed from the speed, the
    bank limit and the L1 period when it is set. ``glide_slope_deg``,
    ``takeoff_ground_m`` (the ground roll) and ``rollout_m`` (from the landing
    point to where it stops: the float in the flare and the braking) describe
    the airframe and the field, not ArduPlane parameters: ArduPlane descends from the approach waypoint's height, so the
    builder places that waypoint on this slope.
    """

    cruise_speed_m_s: float = 22.0
    bank_limit_deg: float = 65.0
    turn_radius_given_m: float | None = None
    wp_radius_m: float = 50.0
    loiter_radius_m: float = 80.0
    l1_period_s: float = 15.0
    l1_damping: float = 0.75
    takeoff_pitch_deg: float = 15.0
    takeoff_alt_m: float = 50.0
    takeoff_dist_m: float = 200.0
    takeoff_ground_m: float = 40.0
    climb_rate_m_s: float = 5.0
    glide_slope_deg: float = 5.0
    landing_approach_given_m: float | None = None
    flare_alt_m: float = 3.0
    flare_sec_s: float = 2.0
    rollout_m: float = 100.0
    loiter_land_alt_m: float = 10.0

    @property
    def is_plane(self) -> bool:
        return True

    @property
    def bank_radius_m(self) -> float:
        return self.cruise_speed_m_s**2 / (GRAVITY_M_S2 * math.tan(math.radians(self.bank_limit_deg)))

    @property
    def loiter_flown_radius_m(self) -> float:
        """The circle a loiter flies: WP_LOITER_RAD, or wider where the bank limit does
        not allow it at cruise speed (AP_L1_Control::loiter_radius)."""
        return max(self.loiter_radius_m, self.bank_radius_m)

    @property
    def l1_radius_m(self) -> float:
        """The tightest turn the L1 controller commands (|Nu| = 90 deg): L1 / K."""
        return self.l1_period_s * self.cruise_speed_m_s / (4.0 * math.pi * self.l1_damping)

    @property
    def l1_distance_m(self) -> float:
        return self.l1_damping * self.l1_period_s * self.cruise_speed_m_s / math.pi

    @property
    def turn_radius_m(self) -> float:
        if self.turn_radius_given_m is not None:
            return self.turn_radius_given_m
        return max(self.bank_radius_m, self.l1_radius_m)

    def turn_room_m(self, turn_deg: float) -> float:
        """Straight leg an arc of ``turn_radius_m`` through ``turn_deg`` needs on each side: R tan(theta / 2)."""
        if turn_deg <= 1e-6:
            return 0.0
        if turn_deg >= 180.0 - 1e-6:
            return math.inf
        return self.turn_radius_m * math.tan(math.radians(turn_deg) / 2.0)

    def arc_radius_m(self, turn_deg: float) -> float:
        return self.turn_radius_m

    @property
    def track_error_m(self) -> float:
        """How far the flown track may stray from the predicted one, which flies the
        L1 law itself (bcaca_mav.mission.l1): the takeoff run's length (ground roll
        and climb), the speed changes the prediction leaves out and the integration
        step; bench/flyability.py measured at most 2 m against the simulator. A tenth
        of the turn radius (3.5 m at the defaults) is kept on top of the clearance
        margin when planning and checking the track.

        Where the bank limit, not the L1 law, sets the turn radius, ArduPlane turns
        wider than the prediction: on ArduPlane SITL at AIRSPEED_CRUISE 30 and
        ROLL_LIMIT_DEG 25 (bank radius 197 m, L1's 48 m) the flown track strayed
        196 m from it at every turn. That excess of the bank radius over the L1
        radius is kept on top, so that such a plane is planned wide or refused
        rather than flown into what the prediction misses."""
        excess = 0.0 if self.turn_radius_given_m is not None else max(0.0, self.bank_radius_m - self.l1_radius_m)
        return 0.1 * self.turn_radius_m + excess

    @property
    def track_error_zone_m(self) -> float | None:
        return None  # the takeoff run and the L1 turns: anywhere

    def autopilot_switch_m(self, turn_deg: float) -> float:
        """Where ArduPlane switches with param2 = 0: min(WP_RADIUS, L1) times min(turn, 90) / 90."""
        return min(self.wp_radius_m, self.l1_distance_m) * min(abs(turn_deg), 90.0) / 90.0

    @property
    def takeoff_run_m(self) -> float:
        """How far along the runway the takeoff goes before the plane turns: the
        ground roll, then the climb to the takeoff altitude at the takeoff pitch or
        the climb rate limit (TECS_CLMB_MAX), whichever is shallower; at least
        TKOFF_DIST (where ArduPlane's TAKEOFF mode levels off). The level-off at
        TECS_VERT_ACC and the speed still building up in the first seconds of the
        climb move the end by a few metres (track_error_m)."""
        gradient = min(math.tan(math.radians(self.takeoff_pitch_deg)), self.climb_rate_m_s / self.cruise_speed_m_s)
        return max(self.takeoff_dist_m, self.takeoff_ground_m + self.takeoff_alt_m / gradient)

    def landing_approach_m(self, from_alt_m: float) -> float:
        """The straight final approach: from the approach waypoint at ``from_alt_m``
        down the glide slope to the landing point."""
        if self.landing_approach_given_m is not None:
            return self.landing_approach_given_m
        return from_alt_m / math.tan(math.radians(self.glide_slope_deg))

    @property
    def loiter_approach_m(self) -> float:
        """A loiter-down's final approach: from where the plane leaves the loiter
        circle at ``loiter_land_alt_m`` down the glide slope to the landing point."""
        return self.loiter_land_alt_m / math.tan(math.radians(self.glide_slope_deg))


Kinematics = CopterKinematics | PlaneKinematics
