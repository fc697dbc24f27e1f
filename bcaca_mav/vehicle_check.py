"""The vehicle on the link decides: its parameters, where it stands and the pre-arm
rules its mission can trip, applied before anything is uploaded.

``fit_to_vehicle`` is the step between connecting and uploading that `fly`,
`upload` and `check` share: set what the user asked to set (read back), read the
parameters that shape the flight, re-run the flyability check and the predicted
track with the vehicle's values (what the mission file pins stays pinned),
re-plan where the planned path no longer fits, apply the mission's pre-arm
rules (bcaca_mav.preflight), and check that the vehicle stands on the start
cell (or plan from where it stands). Nothing here prints.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from bcaca_mav.config import MissionConfig, flight_rules
from bcaca_mav.errors import ConfigError, LinkError, NoPathError, TurnLimitError, UnflyableError
from bcaca_mav.geo import cell2enu, geodetic2cell, geodetic2enu_plane
from bcaca_mav.link.bridge import Bridge, VehicleWhere
from bcaca_mav.link.params import ParamValue
from bcaca_mav.link.plugins.param import ParamChange
from bcaca_mav.mission.build import build_mission
from bcaca_mav.mission.items import Mission
from bcaca_mav.planning import plan
from bcaca_mav.planning.moves import HEADING_NAMES
from bcaca_mav.planning.result import PlanResult
from bcaca_mav.preflight import Finding, check_mission
from bcaca_mav.vehicle import PlaneKinematics
from bcaca_mav.vehicle_params import ParamUse, culprit_names, names_to_read, param_uses, vehicle_config_for

log = logging.getLogger(__name__)

_COMPASS = ("N", "NE", "E", "SE", "S", "SW", "W", "NW")
#: A home this far above or below the map's origin is worth saying: the mission's altitudes are relative to it.
HOME_ALT_NOTE_M = 1.0


class VehiclePositionError(LinkError):
    """The vehicle does not stand where the mission starts (exit 4, before arming)."""


@dataclass(frozen=True)
class VehicleFit:
    """What the vehicle on the link made of the mission.

    config, result, mission: what is flown (the vehicle's values, re-planned
    where the path no longer fitted, adapted by the pre-arm rules). uses: each
    flight parameter, the vehicle's value beside the file's. changes: the
    parameters set on the user's word. where: where the vehicle stood, and its
    start offset (metres east and north of the start cell's centre)."""

    config: MissionConfig
    result: PlanResult
    mission: Mission
    params: dict[str, ParamValue]
    uses: tuple[ParamUse, ...]
    changes: tuple[ParamChange, ...]
    findings: tuple[Finding, ...]
    replanned: str = ""  # why the path was planned again ("" when the planned one fits)
    where: VehicleWhere | None = None
    offset_en_m: tuple[float, float] | None = None
    notes: tuple[str, ...] = ()

    def lines(self) -> list[str]:
        """The report: which values were used, where they differ, what was adapted."""
        out = []
        if self.changes:
            out.append("set: " + "; ".join(c.line() for c in self.changes))
        out.append("vehicle parameters: " + "; ".join(u.line() for u in self.uses))
        differ = [u for u in self.uses if u.differs]
        if differ:
            used = [u.shown_name for u in differ if not u.pinned]
            kept = [u.row.key for u in differ if u.pinned]
            parts = []
            if used:
                parts.append("planned and checked with the vehicle's " + ", ".join(used))
            if kept:
                parts.append("the mission file pins " + ", ".join(kept))
            out.append("; ".join(parts))
        else:
            out.append("the vehicle's values are the mission file's")
        if self.replanned:
            out.append(f"re-planned for this vehicle: {self.replanned}")
        if self.where is not None:
            out.append(self.position_line())
        out.extend(f"pre-arm rule: {f.message}" for f in self.findings if not f.refused)
        out.extend(self.notes)
        return out

    def position_line(self) -> str:
        assert self.where is not None
        w = self.where
        text = f"vehicle at {w.lat_deg:.7f}, {w.lon_deg:.7f}"
        if self.offset_en_m is not None:
            words = offset_words(*self.offset_en_m)
            text += ", on the start cell's centre" if words == "0.0 m" else f", {words} of the start cell's centre"
        return text


def offset_words(east_m: float, north_m: float) -> str:
    distance = math.hypot(east_m, north_m)
    if distance < 0.05:
        return "0.0 m"
    bearing = math.degrees(math.atan2(east_m, north_m)) % 360.0
    return f"{distance:.1f} m {_COMPASS[int((bearing + 22.5) // 45) % 8]}"


def vehicle_kind(bridge: Bridge) -> str:
    """copter or plane, from the HEARTBEAT's MAV_TYPE."""
    planes = {mavlink.MAV_TYPE_FIXED_WING, mavlink.MAV_TYPE_FLAPPING_WING}
    return "plane" if bridge.vehicle_type in planes else "copter"


def fit_to_vehicle(bridge: Bridge, config: MissionConfig, result: PlanResult, mission: Mission, *,
                   set_params: Sequence[tuple[str, float]] = (), from_vehicle: bool = False,
                   fence: bool = False, position_timeout_s: float = 30.0,
                   check_position: bool = True, from_ground: bool = True) -> VehicleFit:
    """Fit the planned mission to the vehicle on ``bridge`` (see the module docstring).
    UnflyableError (exit 3) for a mission this vehicle cannot fly, naming the turn or
    leg and the parameter; VehiclePositionError (exit 4) for a vehicle that stands
    off the start cell; ConfigError for a mission file of another vehicle type.
    ``from_ground``: the mission will be started on the ground (fly, check), so the
    rules that hold only there refuse; else they are notes."""
    kind = vehicle_kind(bridge)
    if kind != config.vehicle.vehicle_type:
        raise ConfigError(f"{config.source}: vehicle.type is {config.vehicle.vehicle_type}, but the vehicle on "
                          f"{bridge.url} is a {kind} (MAV_TYPE {bridge.vehicle_type})")
    changes = tuple(bridge.param.set(name, value) for name, value in set_params)
    vehicle = replace(config.vehicle, firmware=bridge.firmware.value)
    read = bridge.param.get(names_to_read(vehicle.firmware, kind))
    raw = {name: v.value for name, v in read.values.items()}
    uses = param_uses(vehicle, raw)
    fitted = vehicle_config_for(vehicle, uses)
    where = offset = None
    start = config.start
    rules = config.rules
    notes: list[str] = []
    if check_position or from_vehicle:
        where = bridge.where(position_timeout_s)
        if from_vehicle:
            start, rules = _start_from(config, where)
    new_config = replace(config, vehicle=fitted, start=start,
                         rules=flight_rules(rules, fitted, config.geo.cell_size_m, config.grid, config.goal)
                         if config.geo is not None else rules)
    if where is not None:
        offset = _offset_en(new_config, where)
        if check_position:
            _check_standing(new_config, where, offset, from_vehicle)
        notes.extend(_home_notes(new_config, where))
    changed = (new_config.vehicle.kinematics != config.vehicle.kinematics or start != config.start
               or new_config.vehicle.takeoff_alt_m != config.vehicle.takeoff_alt_m
               or new_config.vehicle.cruise_speed_m_s != config.vehicle.cruise_speed_m_s)
    replanned = ""
    if changed:
        result, mission, replanned = _build_for(new_config, config, result, uses, fence, from_vehicle)
    if where is not None:
        mission = replace(mission, home=(where.home_lat_deg, where.home_lon_deg, where.home_alt_m))
    preflight = check_mission(mission.items, raw, firmware=vehicle.firmware, vehicle_type=kind,
                              home_at_seq0=mission.firmware.value == "ardupilot", from_ground=from_ground,
                              has_fence=bool(mission.fence))
    for refusal in preflight.refusals:
        raise UnflyableError(f"{config.source}: this vehicle would refuse the mission: {refusal.message}")
    mission = replace(mission, items=preflight.items)
    return VehicleFit(config=new_config, result=result, mission=mission, params=dict(read.values), uses=uses,
                      changes=changes, findings=preflight.findings, replanned=replanned, where=where,
                      offset_en_m=offset, notes=tuple(notes))


def _build_for(new_config: MissionConfig, config: MissionConfig, result: PlanResult, uses, fence: bool,
               from_vehicle: bool) -> tuple[PlanResult, Mission, str]:
    """The planned path's mission checked with the vehicle's values; where it no longer
    fits, a path planned for them. UnflyableError naming why when neither fits."""
    first_error: Exception | None = None
    if not from_vehicle:
        try:
            return result, build_mission(new_config, result, fence=fence), ""
        except (UnflyableError, TurnLimitError) as e:
            first_error = e
    try:
        replanned = replace(plan(new_config.planner, new_config.grid, new_config.start, new_config.goal,
                                 new_config.rules, new_config.params, np.random.default_rng(new_config.seed)),
                            seed=new_config.seed)
        if not replanned.success:
            raise NoPathError("no path")
        mission = build_mission(new_config, replanned, fence=fence)
    except (NoPathError, UnflyableError, TurnLimitError) as e:
        why = first_error if first_error is not None else e
        raise UnflyableError(f"{config.source}: this vehicle cannot fly it: {_first_clause(why, config)}, with the "
                             f"vehicle's {_culprits(new_config, config, uses)}; no path planned for these values "
                             f"fits the map either ({_first_clause(e, config)})") from None
    if first_error is not None:
        reason = (f"the planned path does not fit it ({_first_clause(first_error, config)}, with the vehicle's "
                  f"{_culprits(new_config, config, uses)})")
    else:
        reason = f"from the cell it stands in, {list(new_config.start)}"
    return replanned, mission, reason


def _first_clause(error: Exception, config: MissionConfig) -> str:
    """The failed check's own words: which turn or leg, and what it lacks (no hint, no repeat)."""
    text = str(error).removeprefix(f"{config.source}: ")
    for cut in ("; no loiter-down fits either", ": cell_size_m ", ": vehicle.waypoint_radius_m "):
        text = text.split(cut, 1)[0]
    return text


def _culprits(new_config: MissionConfig, config: MissionConfig, uses) -> str:
    names = culprit_names(uses)
    new_k, old_k = new_config.vehicle.kinematics, config.vehicle.kinematics
    radius_keys = {"cruise_speed_m_s", "bank_limit_deg", "l1_period_s", "l1_damping"}
    if isinstance(new_k, PlaneKinematics) and isinstance(old_k, PlaneKinematics) \
            and abs(new_k.turn_radius_m - old_k.turn_radius_m) > 0.5:
        names = tuple(n for n in names if next(u for u in uses if u.shown_name == n).row.key in radius_keys) or names
    by_name = {u.shown_name: u for u in uses}
    shown = ", ".join(f"{n} {by_name[n].vehicle:g}{(' ' + by_name[n].row.unit) if by_name[n].row.unit else ''}"
                      for n in names) or "values"
    if isinstance(new_k, PlaneKinematics) and isinstance(old_k, PlaneKinematics) \
            and abs(new_k.turn_radius_m - old_k.turn_radius_m) > 0.5:
        shown += f" (turn radius {new_k.turn_radius_m:.0f} m; the mission file's values give {old_k.turn_radius_m:.0f} m)"
    return shown


def _offset_en(config: MissionConfig, where: VehicleWhere) -> tuple[float, float] | None:
    if config.geo is None:
        return None
    e0, n0 = cell2enu(config.start[0], config.start[1], config.geo, config.grid.shape)
    e, n = geodetic2enu_plane(where.lat_deg, where.lon_deg, config.geo)
    return float(e - e0), float(n - n0)


def _check_standing(config: MissionConfig, where: VehicleWhere, offset, from_vehicle: bool) -> None:
    if offset is None:
        return
    distance = math.hypot(*offset)
    margin = config.vehicle.clearance_margin_m
    if from_vehicle:
        return  # planned from the cell it stands in: the start is where it is
    if distance <= margin:
        return
    raise VehiclePositionError(
        f"{config.source}: the vehicle stands {offset_words(*offset)} of the start cell {list(config.start)}'s centre, "
        f"farther than vehicle.clearance_margin_m {margin:g}: it would take off outside the planned track; "
        "move it to the start cell, or plan from where it stands with --from-vehicle")


def _start_from(config: MissionConfig, where: VehicleWhere):
    """The cell the vehicle stands in (and, for a plane, its heading as the start heading)."""
    if config.geo is None:
        raise ConfigError(f"{config.source}: --from-vehicle needs a geo section to place the vehicle on the map")
    row, col = geodetic2cell(np.array([where.lat_deg]), np.array([where.lon_deg]), config.geo, config.grid.shape)
    cell = (int(np.asarray(row).ravel()[0]), int(np.asarray(col).ravel()[0]))
    if not config.grid.in_bounds(cell):
        raise VehiclePositionError(f"{config.source}: --from-vehicle: the vehicle stands at {where.lat_deg:.7f}, "
                                   f"{where.lon_deg:.7f}, outside the map (cell {list(cell)})")
    if not config.grid.free[cell]:
        raise VehiclePositionError(f"{config.source}: --from-vehicle: the vehicle stands in cell {list(cell)}, "
                                   "an obstacle on the map")
    rules = config.rules
    if config.vehicle.vehicle_type == "plane" and where.heading_deg is not None:
        grid_heading = (where.heading_deg - config.geo.rotation_deg) % 360.0
        index = int(round((90.0 - grid_heading) / 45.0)) % 8
        rules = replace(rules, start_heading=index)
        log.info("--from-vehicle: the plane faces %.0f deg: start heading %s", where.heading_deg, HEADING_NAMES[index])
    return cell, rules


def _home_notes(config: MissionConfig, where: VehicleWhere) -> list[str]:
    if config.geo is None:
        return []
    diff = where.home_alt_m - config.geo.origin_alt_m
    if abs(diff) < HOME_ALT_NOTE_M:
        return []
    return [f"the vehicle's home is at {where.home_alt_m:.1f} m above sea level, {abs(diff):.1f} m "
            f"{'above' if diff > 0 else 'below'} the map's origin ({config.geo.origin_alt_m:g} m): the mission's "
            "altitudes are relative to the vehicle's home"]
