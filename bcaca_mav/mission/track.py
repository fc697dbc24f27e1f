"""The track a vehicle will fly along a waypoint polyline, predicted before
anything is exported or uploaded, and its check against the map.

All positions are map metres (bcaca_mav.mission.obstacles). The prediction
follows how ArduPilot flies (bcaca_mav.vehicle):

- Copter: straight up at the start; at each waypoint it blends into the next
  leg ``waypoint_radius_m`` before it, an arc tangent to both legs; LAND
  straight down at the goal, RTL straight home.
- Plane: ArduPlane's own guidance flown on the map (bcaca_mav.mission.l1):
  the takeoff run along the runway; then, as ArduPlane does once takeoff
  completes, the L1 law toward the first waypoint from where it is, and along
  each leg after it, switching within the waypoint's acceptance radius (the
  builder's param2: R tan(theta / 2), where an arc of radius R would begin) or
  once past the waypoint. LAND: the approach waypoint on the final leg down the
  glide slope, NAV_LAND, the rollout beyond the landing point; where that does
  not fit, a loiter-down (NAV_LOITER_TO_ALT on a circle of WP_LOITER_RAD
  tangent to the final leg, then NAV_LAND). RTL: home and the loiter circle
  there; LOITER: the loiter circle at the goal.

A leg must hold the room of the turns at both its ends (plus the takeoff run
on the first leg and the final approach on the last): where it does not, the
mission is refused with :class:`UnflyableError` naming the waypoint and the
metres missing. The whole track must keep the clearance margin from every
obstacle and from the map's edge.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import LineString

from bcaca_mav.errors import UnflyableError
from bcaca_mav.mission.l1 import L1Flight
from bcaca_mav.mission.obstacles import MapObstacles
from bcaca_mav.vehicle import Kinematics, PlaneKinematics

log = logging.getLogger(__name__)

#: Arcs are drawn with a vertex every this many degrees.
ARC_STEP_DEG = 3.0


@dataclass(frozen=True)
class PredictedTrack:
    """points_xy: (n, 2) map metres in flying order. toward: (n,) the waypoint
    (polyline index) the vehicle is flying toward at each point, for messages.
    switch_m: per polyline point, how far before it the turn onto the next leg
    begins (0 at the start and the goal). approach_xy: a plane's landing
    approach waypoint, or None; loiter: a loiter-down's circle, or None."""

    points_xy: np.ndarray
    toward: np.ndarray
    switch_m: tuple[float, ...]
    approach_xy: tuple[float, float] | None = None
    # A loiter-down landing's circle: (centre x, centre y, radius m, direction +1 or -1:
    # +1 turns the map's positive way, clockwise seen from above, as ArduPilot's positive radius).
    loiter: tuple[float, float, float, int] | None = None
    takeoff_end_xy: tuple[float, float] | None = None
    # points_xy[:flown_to] is the mission proper; after it comes the autopilot's own
    # return home (RTL), predicted and drawn but not held to the margin: the
    # autopilot climbs to its RTL altitude and flies straight home whatever lies below.
    flown_to: int | None = None

    @property
    def mission_xy(self) -> np.ndarray:
        return self.points_xy if self.flown_to is None else self.points_xy[: self.flown_to]

    @property
    def length_m(self) -> float:
        d = np.diff(self.points_xy, axis=0)
        return float(np.hypot(d[:, 0], d[:, 1]).sum())

    def line(self, mission_only: bool = False) -> LineString:
        pts = self.mission_xy if mission_only else self.points_xy
        if len(pts) == 1:
            pts = np.vstack([pts, pts + 1e-9])
        return LineString(pts)


def _rot(v: np.ndarray, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def _signed_angle(u: np.ndarray, w: np.ndarray) -> float:
    return math.atan2(u[0] * w[1] - u[1] * w[0], u[0] * w[0] + u[1] * w[1])


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.hypot(*v))
    return v / n if n > 0 else v


def arc_points(start: np.ndarray, direction: np.ndarray, radius_m: float, turn_rad: float) -> np.ndarray:
    """Points of the arc that leaves ``start`` along ``direction`` (a unit vector)
    and turns by ``turn_rad`` (signed, as _signed_angle measures) on a circle of
    ``radius_m``; the first point is ``start``."""
    side = 1.0 if turn_rad >= 0 else -1.0
    centre = start + radius_m * _rot(direction, side * math.pi / 2)
    n = max(2, int(math.ceil(abs(math.degrees(turn_rad)) / ARC_STEP_DEG)) + 1)
    radial = start - centre
    return np.array([centre + _rot(radial, a) for a in np.linspace(0.0, turn_rad, n)])


def turn_toward(start: np.ndarray, direction: np.ndarray, target: np.ndarray, radius_m: float) -> np.ndarray | None:
    """The arc of ``radius_m`` from ``start`` heading ``direction`` until the
    vehicle points at ``target`` (how a plane flies straight at a point from
    where it is); None when the target lies inside the turning circle."""
    to = target - start
    angle = _signed_angle(direction, to)
    if abs(angle) < 1e-9:
        return start[None, :]
    side = 1.0 if angle > 0 else -1.0
    centre = start + radius_m * _rot(direction, side * math.pi / 2)
    d = float(np.hypot(*(target - centre)))
    if d < radius_m - 1e-9:
        return None
    # The tangent from the target touches the circle where the radius is square to it.
    alpha = math.atan2(target[1] - centre[1], target[0] - centre[0])
    beta = math.acos(min(1.0, radius_m / d))
    touch_angle = alpha - side * beta
    start_angle = math.atan2(start[1] - centre[1], start[0] - centre[0])
    sweep = (touch_angle - start_angle) * side % (2 * math.pi) * side
    return arc_points(start, direction, radius_m, sweep)


def turn_angles(points_xy: np.ndarray) -> np.ndarray:
    """Turn (degrees, unsigned) at each inner point of a polyline."""
    out = []
    for a, b, c in zip(points_xy, points_xy[1:], points_xy[2:]):
        out.append(abs(math.degrees(_signed_angle(_unit(b - a), _unit(c - b)))))
    return np.array(out)


def predict_track(
    points_xy: Sequence[Sequence[float]],
    kinematics: Kinematics,
    *,
    end_action: str,
    cruise_alt_m: float,
    runway_dir_xy: Sequence[float] | None = None,
    names: Sequence[str] | None = None,
    hint: str = "",
    landing: str = "straight",
    loiter_side: int = 1,
) -> PredictedTrack:
    """The track flown along ``points_xy`` (start, waypoints, goal), or
    UnflyableError naming the waypoint (``names``, one per point) whose room
    does not fit; ``hint`` ends that message (what to change)."""
    pts = np.asarray(points_xy, dtype=float).reshape(-1, 2)
    n = len(pts)
    names = list(names) if names is not None else [f"waypoint {i}" for i in range(n)]
    tail = f": {hint}" if hint else ""
    if n == 1:
        return PredictedTrack(points_xy=pts.copy(), toward=np.zeros(1, dtype=int), switch_m=(0.0,))
    legs = np.diff(pts, axis=0)
    lengths = np.hypot(legs[:, 0], legs[:, 1])
    if np.any(lengths <= 0):
        raise UnflyableError(f"{names[int(np.argmin(lengths)) + 1]} is where the previous waypoint is")
    units = legs / lengths[:, None]
    turns = np.concatenate(([0.0], turn_angles(pts), [0.0]))
    room = [kinematics.turn_room_m(t) for t in turns]
    plane = kinematics.is_plane
    land = end_action == "LAND"
    loiter = plane and land and landing == "loiter"
    if not plane or not land:
        approach = 0.0
    elif loiter:
        assert isinstance(kinematics, PlaneKinematics)
        approach = kinematics.loiter_approach_m
    else:
        approach = kinematics.landing_approach_m(cruise_alt_m)

    out: list[np.ndarray] = [pts[0][None, :]]
    toward: list[int] = [1]
    takeoff_end = None
    leg0_from = pts[0]
    used_at_start = 0.0
    if plane:
        runway = _unit(np.asarray(runway_dir_xy, dtype=float)) if runway_dir_xy is not None else units[0]
        takeoff_end = pts[0] + runway * kinematics.takeoff_run_m
        aligned = abs(_signed_angle(runway, units[0])) < 1e-6
        if aligned:
            used_at_start = kinematics.takeoff_run_m
        else:
            out.append(takeoff_end[None, :])
            toward.append(1)
            arc = turn_toward(takeoff_end, runway, pts[1], kinematics.turn_radius_m)
            if arc is None:
                raise UnflyableError(
                    f"{names[1]} is inside the plane's turning circle (radius "
                    f"{kinematics.turn_radius_m:.0f} m) where its takeoff ends{tail}"
                )
            out.append(arc[1:])
            toward.extend([1] * (len(arc) - 1))
            leg0_from = arc[-1]
            first = pts[1] - leg0_from
            # The leg flown into waypoint 1 is the one from the end of that turn.
            units = units.copy()
            units[0] = _unit(first)
            lengths = lengths.copy()
            lengths[0] = float(np.hypot(*first))
            turns[1] = abs(math.degrees(_signed_angle(units[0], units[1]))) if n > 2 else 0.0
            room[1] = kinematics.turn_room_m(turns[1]) if n > 2 else 0.0
    # Room on each leg: the turn at its start, the turn at its end.
    for i in range(n - 1):
        before = used_at_start if i == 0 else room[i]
        after = room[i + 1] if i + 1 < n - 1 else approach
        if before + after > lengths[i] + 1e-6:
            have = lengths[i] - before
            if i + 1 < n - 1:
                what = f"turn of {turns[i + 1]:.0f} deg at {names[i + 1]} needs {after:.0f} m of leg before it"
            else:
                kind = "loiter-down's final approach" if loiter else "landing approach"
                what = f"the {kind} at {names[i + 1]} needs {after:.0f} m of straight final leg"
            if i == 0 and plane and used_at_start > 0:
                what += f" after the {used_at_start:.0f} m takeoff run"
            elif i > 0 and before > 0:
                what += f" after the turn at {names[i]}"
            raise UnflyableError(f"{what}, has {max(have, 0.0):.0f} m{tail}")
    switch = [0.0] + [room[i] for i in range(1, n - 1)] + [0.0]
    if any(not math.isfinite(v) for v in switch):
        i = next(i for i, v in enumerate(switch) if not math.isfinite(v))
        raise UnflyableError(f"turn of {turns[i]:.0f} deg at {names[i]} cannot be flown by a plane{tail}")
    if plane:
        assert isinstance(kinematics, PlaneKinematics)
        return _fly_plane(
            pts,
            kinematics,
            switch,
            runway,
            units[-1],
            end_action=end_action,
            approach_m=approach,
            names=names,
            cruise_alt_m=cruise_alt_m,
            loiter_side=loiter_side if loiter else 0,
        )
    # A copter: straight up, the corners blended, LAND straight down, RTL straight home.
    for i in range(1, n - 1):
        start = pts[i] - units[i - 1] * switch[i]
        out.append(start[None, :])
        toward.append(i)
        if switch[i] > 0:
            radius = kinematics.arc_radius_m(turns[i])
            arc = arc_points(start, units[i - 1], radius, _signed_angle(units[i - 1], units[i]))
            out.append(arc[1:])
            toward.extend([i + 1] * (len(arc) - 1))
    out.append(pts[-1][None, :])
    toward.append(n - 1)
    return _end_action(out, toward, pts, kinematics, units[-1], end_action=end_action, switch=switch)


def _end_action(
    out: list[np.ndarray],
    toward: list[int],
    pts: np.ndarray,
    k: Kinematics,
    heading: np.ndarray,
    *,
    end_action: str,
    switch: Sequence[float],
    **track: object,
) -> PredictedTrack:
    """The track so far (``out``, ending where the mission's last NAV item leaves
    the vehicle, flying along ``heading``) with the end action's own flight: RTL
    home (a plane turns toward it and circles there; not held to the margin),
    a plane's LOITER circle at the goal; the track's other fields in ``track``."""
    flown_to = None
    if end_action == "RTL" and len(pts) > 1:
        flown_to = sum(len(p) for p in out)
        here = out[-1][-1]
        if k.is_plane:
            arc = turn_toward(here, heading, pts[0], k.turn_radius_m)
            if arc is not None:
                out.append(arc[1:])
                toward.extend([0] * (len(arc) - 1))
        out.append(pts[0][None, :])
        toward.append(0)
        if k.is_plane:
            out.append(_circle(pts[0], k.loiter_flown_radius_m))
            toward.extend([0] * len(out[-1]))
    elif end_action == "LOITER" and k.is_plane:
        out.append(_circle(pts[-1], k.loiter_flown_radius_m))
        toward.extend([len(pts) - 1] * len(out[-1]))
    points = np.vstack(out)
    keep = np.concatenate(([True], np.hypot(*np.diff(points, axis=0).T) > 1e-9))
    if flown_to is not None:
        flown_to = int(keep[:flown_to].sum())
    return PredictedTrack(
        points_xy=points[keep],
        toward=np.asarray(toward, dtype=int)[keep],
        flown_to=flown_to,
        switch_m=tuple(float(v) for v in switch),
        **track,  # type: ignore[arg-type]
    )


def _fly_plane(
    pts: np.ndarray,
    k: PlaneKinematics,
    switch: list[float],
    runway: np.ndarray,
    final_unit: np.ndarray,
    *,
    end_action: str,
    approach_m: float,
    names: Sequence[str],
    cruise_alt_m: float,
    loiter_side: int = 0,
) -> PredictedTrack:
    """The plane's track flown with ArduPlane's L1 guidance (bcaca_mav.mission.l1):
    the takeoff run along the runway; each leg from the previous waypoint (from
    where the takeoff ends for the first: ArduPlane does not cross-track after
    a takeoff), switching where the builder's param2 says; the landing approach
    waypoint and NAV_LAND on the final leg, then the rollout straight on. With
    ``loiter_side`` (+1 or -1) the landing is a loiter-down instead: the circle of
    WP_LOITER_RAD tangent to the final leg ``approach_m`` before the landing
    point, on that side of it, flown down to ``loiter_land_alt_m``."""
    n = len(pts)
    f = L1Flight(k, float(pts[0][0]), float(pts[0][1]), math.atan2(runway[1], runway[0]))
    f.points.append((f.x, f.y))
    f.toward.append(1)
    f.straight(k.takeoff_run_m, 1)
    takeoff_end = (f.x, f.y)
    prev = takeoff_end
    land = end_action == "LAND"
    switch = list(switch)
    if not land:
        # The goal is a NAV_WAYPOINT with no param2: ArduPlane switches at its turn distance
        # for 90 degrees (no next leg with a position).
        switch[-1] = k.autopilot_switch_m(90.0)
    last = n - 1 if land else n
    for i in range(1, last):
        f.waypoint(prev, (float(pts[i][0]), float(pts[i][1])), switch[i], i, names[i])
        prev = (float(pts[i][0]), float(pts[i][1]))
    approach_xy = None
    end = pts[-1]
    loiter = None
    goal = (float(end[0]), float(end[1]))
    if land and loiter_side:
        exit_xy = end - final_unit * approach_m
        centre = exit_xy + k.loiter_flown_radius_m * _rot(final_unit, loiter_side * math.pi / 2)
        loiter = (float(centre[0]), float(centre[1]), float(k.loiter_flown_radius_m), int(loiter_side))
        f.alt_m = cruise_alt_m
        f.loiter_to_alt(
            prev, loiter[:2], k.loiter_flown_radius_m, loiter_side, k.loiter_land_alt_m, k.climb_rate_m_s, goal, n - 1, names[-1]
        )
        f.waypoint((f.x, f.y), goal, 0.0, n - 1, names[-1])
        f.straight(k.rollout_m, n - 1)
    elif land:
        a = end - final_unit * approach_m
        approach_xy = (float(a[0]), float(a[1]))
        f.waypoint(prev, approach_xy, 0.0, n - 1, names[-1])
        f.waypoint(approach_xy, goal, 0.0, n - 1, names[-1])
        f.straight(k.rollout_m, n - 1)
    heading = np.array([math.cos(f.heading_rad), math.sin(f.heading_rad)])
    return _end_action(
        [f.array()],
        list(f.toward),
        pts,
        k,
        heading,
        end_action=end_action,
        switch=switch,
        approach_xy=approach_xy,
        loiter=loiter,
        takeoff_end_xy=(float(takeoff_end[0]), float(takeoff_end[1])),
    )


def _circle(centre: np.ndarray, radius_m: float) -> np.ndarray:
    """The loiter circle around ``centre``, entered from the point toward the track's end."""
    a = np.radians(np.arange(0.0, 360.0 + ARC_STEP_DEG, ARC_STEP_DEG))
    return np.column_stack([centre[0] + radius_m * np.cos(a), centre[1] + radius_m * np.sin(a)])


def check_track(track: PredictedTrack, obstacles: MapObstacles, names: Sequence[str], error_m: float = 0.0) -> None:
    """UnflyableError when the track comes closer than the obstacles' margin to an
    obstacle or the map's edge; ``error_m`` is the part of that margin held for
    the prediction's error (bcaca_mav.vehicle's track_error_m), named apart."""
    if track.loiter is not None:
        # The whole circle: how many times round it goes depends on the sink rate.
        cx, cy, radius, _ = track.loiter
        circle = LineString(_circle(np.array([cx, cy]), radius))
        if not obstacles.clear(circle):
            at = circle.interpolate(obstacles.first_conflict_m(circle) or 0.0)
            raise UnflyableError(
                f"the loiter-down circle (radius {radius:.0f} m, WP_LOITER_RAD) before {names[-1]} comes closer than "
                f"{obstacles.margin_m - error_m:g} m (vehicle.clearance_margin_m)"
                + (f" plus {error_m:.1f} m for the prediction's error" if error_m > 0 else "")
                + f" to an obstacle or the map's edge near cell ({at.y / obstacles.cell_size_m:.0f}, "
                f"{at.x / obstacles.cell_size_m:.0f})"
            )
    line = track.line(mission_only=True)
    along = obstacles.first_conflict_m(line)
    if along is None:
        if track.flown_to is not None and not obstacles.clear(track.line()):
            log.warning("the autopilot's return home (RTL) flies straight over obstacles or off the map, at its RTL altitude")
        return
    # The track vertex at or just before the conflict says which leg it is on.
    d = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(track.points_xy, axis=0).T))))
    k = int(np.searchsorted(d, along, side="right")) - 1
    wp = int(track.toward[max(0, min(k, len(track.toward) - 1))])
    point = line.interpolate(along)
    row, col = point.y / obstacles.cell_size_m, point.x / obstacles.cell_size_m
    if not obstacles.outline.buffer(1e-6).contains(line):
        what = "leaves the map"
    elif not obstacles.obstacles.is_empty and obstacles.obstacles.intersection(line).length > 1e-6:
        what = "crosses an obstacle"
    else:
        what = f"passes {obstacles.clearance_m(line):.1f} m from an obstacle or the map's edge"
    raise UnflyableError(
        f"the predicted track {what} near cell ({row:.0f}, {col:.0f}) on the way to {names[wp]}; "
        f"the clearance margin is {obstacles.margin_m - error_m:g} m (vehicle.clearance_margin_m)"
        + (f", kept {error_m:.1f} m wider for the prediction's error" if error_m > 0 else "")
    )


def track_distance_m(track_xy: np.ndarray, reference: PredictedTrack) -> np.ndarray:
    """Distance (m) from each point of a flown track to the predicted one."""
    pts = shapely.points(np.asarray(track_xy, dtype=float).reshape(-1, 2))
    return shapely.distance(reference.line(), pts)


@dataclass(frozen=True)
class TrackComparison:
    """A flown track against the predicted one (metres): the largest distance of
    a flown sample from the predicted track, the closest approach of a sample to
    an obstacle or the map's edge, the flown and the predicted length."""

    max_deviation_m: float
    closest_approach_m: float
    flown_length_m: float
    predicted_length_m: float


def compare_tracks(flown_xy: np.ndarray, predicted: PredictedTrack, obstacles: MapObstacles) -> TrackComparison:
    flown_xy = np.asarray(flown_xy, dtype=float).reshape(-1, 2)
    deviation = track_distance_m(flown_xy, predicted)
    d = np.diff(flown_xy, axis=0)
    # At the samples themselves: a chord between two samples of a turn cuts inside it.
    points = shapely.MultiPoint(flown_xy) if len(flown_xy) > 1 else shapely.Point(flown_xy[0])
    return TrackComparison(
        max_deviation_m=float(deviation.max(initial=0.0)),
        closest_approach_m=obstacles.clearance_m(points),
        flown_length_m=float(np.hypot(d[:, 0], d[:, 1]).sum()),
        predicted_length_m=predicted.length_m,
    )
