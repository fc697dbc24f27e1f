"""The track a vehicle will fly along a waypoint polyline, predicted before
anything is exported or uploaded, and its check against the map.

All positions are map metres (bcaca_mav.mission.obstacles). The prediction
follows how ArduPilot flies (bcaca_mav.vehicle):

- Copter: straight up at the start; at each waypoint it blends into the next
  leg ``waypoint_radius_m`` before it, an arc tangent to both legs; LAND
  straight down at the goal, RTL straight home.
- Plane: the takeoff run along the runway for ``takeoff_dist_m``; then, as
  ArduPlane does once takeoff completes, straight at the first waypoint from
  where it is (turning toward it at radius R first when the runway does not
  point there). At each waypoint an arc of radius R tangent to both legs: it
  begins R tan(theta / 2) before the waypoint, which is where the builder's
  acceptance radius makes the autopilot switch. LAND: the final approach, a
  straight line down the glide slope along the final leg, and the rollout
  beyond the landing point; RTL: straight home and the loiter circle there;
  LOITER: the loiter circle at the goal.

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
from bcaca_mav.mission.obstacles import MapObstacles
from bcaca_mav.vehicle import Kinematics

log = logging.getLogger(__name__)

#: Arcs are drawn with a vertex every this many degrees.
ARC_STEP_DEG = 3.0


@dataclass(frozen=True)
class PredictedTrack:
    """points_xy: (n, 2) map metres in flying order. toward: (n,) the waypoint
    (polyline index) the vehicle is flying toward at each point, for messages.
    switch_m: per polyline point, how far before it the turn onto the next leg
    begins (0 at the start and the goal). approach_xy: a plane's landing
    approach waypoint, or None."""

    points_xy: np.ndarray
    toward: np.ndarray
    switch_m: tuple[float, ...]
    approach_xy: tuple[float, float] | None = None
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


def predict_track(points_xy: Sequence[Sequence[float]], kinematics: Kinematics, *, end_action: str,
                  cruise_alt_m: float, runway_dir_xy: Sequence[float] | None = None,
                  names: Sequence[str] | None = None, hint: str = "") -> PredictedTrack:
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
    approach = kinematics.landing_approach_m(cruise_alt_m) if plane and land else 0.0

    flown_to = None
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
                raise UnflyableError(f"{names[1]} is inside the plane's turning circle (radius "
                                     f"{kinematics.turn_radius_m:.0f} m) where its takeoff ends{tail}")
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
                what = f"the landing approach at {names[i + 1]} needs {after:.0f} m of straight final leg"
            if i == 0 and plane and used_at_start > 0:
                what += f" after the {used_at_start:.0f} m takeoff run"
            elif i > 0 and before > 0:
                what += f" after the turn at {names[i]}"
            raise UnflyableError(f"{what}, has {max(have, 0.0):.0f} m{tail}")
    switch = [0.0] + [room[i] for i in range(1, n - 1)] + [0.0]
    if any(not math.isfinite(v) for v in switch):
        i = next(i for i, v in enumerate(switch) if not math.isfinite(v))
        raise UnflyableError(f"turn of {turns[i]:.0f} deg at {names[i]} cannot be flown by a plane{tail}")
    for i in range(1, n - 1):
        start = pts[i] - units[i - 1] * switch[i]
        out.append(start[None, :])
        toward.append(i)
        if switch[i] > 0:
            radius = kinematics.arc_radius_m(turns[i])
            arc = arc_points(start, units[i - 1], radius, _signed_angle(units[i - 1], units[i]))
            out.append(arc[1:])
            toward.extend([i + 1] * (len(arc) - 1))
    approach_xy = None
    if plane and land:
        a = pts[-1] - units[-1] * approach
        approach_xy = (float(a[0]), float(a[1]))
        out.append(a[None, :])
        toward.append(n - 1)
    out.append(pts[-1][None, :])
    toward.append(n - 1)
    end = pts[-1]
    if plane and land and kinematics.rollout_m > 0:
        out.append((end + units[-1] * kinematics.rollout_m)[None, :])
        toward.append(n - 1)
    elif end_action == "RTL" and n > 1:
        flown_to = sum(len(p) for p in out)
        if plane:
            arc = turn_toward(end, units[-1], pts[0], kinematics.turn_radius_m)
            if arc is not None:
                out.append(arc[1:])
                toward.extend([0] * (len(arc) - 1))
        out.append(pts[0][None, :])
        toward.append(0)
        if plane:
            out.append(_circle(pts[0], kinematics.loiter_radius_m))
            toward.extend([0] * (len(out[-1])))
    elif end_action == "LOITER" and plane:
        out.append(_circle(end, kinematics.loiter_radius_m))
        toward.extend([n - 1] * len(out[-1]))
    points = np.vstack(out)
    keep = np.concatenate(([True], np.hypot(*np.diff(points, axis=0).T) > 1e-9))
    if flown_to is not None:
        flown_to = int(keep[:flown_to].sum())
    return PredictedTrack(points_xy=points[keep], toward=np.asarray(toward, dtype=int)[keep], flown_to=flown_to,
                          switch_m=tuple(float(v) for v in switch), approach_xy=approach_xy,
                          takeoff_end_xy=None if takeoff_end is None else (float(takeoff_end[0]), float(takeoff_end[1])))


def _circle(centre: np.ndarray, radius_m: float) -> np.ndarray:
    """The loiter circle around ``centre``, entered from the point toward the track's end."""
    a = np.radians(np.arange(0.0, 360.0 + ARC_STEP_DEG, ARC_STEP_DEG))
    return np.column_stack([centre[0] + radius_m * np.cos(a), centre[1] + radius_m * np.sin(a)])


def check_track(track: PredictedTrack, obstacles: MapObstacles, names: Sequence[str]) -> None:
    """UnflyableError when the track comes closer than the margin to an obstacle or the map's edge."""
    line = track.line(mission_only=True)
    along = obstacles.first_conflict_m(line)
    if along is None:
        if track.flown_to is not None and not obstacles.clear(track.line()):
            log.warning("the autopilot's return home (RTL) flies straight over obstacles or off the map, "
                        "at its RTL altitude")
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
    raise UnflyableError(f"the predicted track {what} near cell ({row:.0f}, {col:.0f}) on the way to {names[wp]}; "
                         f"the clearance margin is {obstacles.margin_m:g} m (vehicle.clearance_margin_m)")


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
    return TrackComparison(max_deviation_m=float(deviation.max(initial=0.0)),
                           closest_approach_m=obstacles.clearance_m(points),
                           flown_length_m=float(np.hypot(d[:, 0], d[:, 1]).sum()),
                           predicted_length_m=predicted.length_m)
