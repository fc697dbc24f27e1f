"""Pre-arm rules a mission itself can trip, checked before upload instead of at arming.

Each rule reads the mission's items and the vehicle's parameters and gives a
Finding: a change the mission needs for this vehicle (``adapted``, with the
items as they go up), or a refusal with what would fix it. Rows, with where
they come from:

- ArduPlane 4.6 and later, AP_Arming_Plane: a mission holding DO_LAND_START
  while RTL_AUTOLAND is 0 fails arming ("Arm: DO_LAND_START set and
  RTL_AUTOLAND disabled", seen on ArduPlane SITL 4.8.0-dev). The mission goes
  up without its DO_LAND_START: the landing itself (the approach and NAV_LAND)
  needs none; only an RTL would have jumped to it.
- ArduPilot (ArduCopter ModeAuto::init, ArduPlane's auto takeoff): a vehicle on
  the ground enters AUTO only for a mission whose first navigation item is a
  takeoff ("Auto: Missing Takeoff Cmd").
- ArduPilot, AC_Fence's pre-arm check: FENCE_ENABLE 1 with none of the
  FENCE_TYPE kinds present fails arming ("Arm: Fences enabled, but none
  selected", seen on SITL 4.8.0-dev). An altitude or circle fence is always
  present; a polygon only when the vehicle holds one, so a polygon-only
  FENCE_TYPE (ArduPlane's default 4) needs the mission's fence (--fence).
- PX4, MIS_TKO_LAND_REQ (navigator's mission feasibility checks): 1 a takeoff
  is required, 2 a landing, 3 both, 4 both or neither, 5 a landing if there
  is a takeoff; the mission is rejected otherwise.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from bcaca_mav.mission.items import MissionItem

_TAKEOFFS = frozenset({mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_CMD_NAV_VTOL_TAKEOFF})
_LANDINGS = frozenset({mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_NAV_VTOL_LAND})
#: Commands that are navigation items (the MAV_CMD_NAV_* range).
_NAV_MAX = 95


@dataclass(frozen=True)
class Finding:
    """One rule's word: ``refused`` stops the flight before upload; otherwise it is a note."""

    rule: str
    message: str
    refused: bool = False


@dataclass(frozen=True)
class Preflight:
    """The items to upload (adapted where a rule needed it) and what the rules said."""

    items: tuple[MissionItem, ...]
    findings: tuple[Finding, ...]

    @property
    def refusals(self) -> tuple[Finding, ...]:
        return tuple(f for f in self.findings if f.refused)


def _nav_items(items: Sequence[MissionItem], home_at_seq0: bool) -> list[MissionItem]:
    body = items[1:] if home_at_seq0 else items
    return [i for i in body if i.command <= _NAV_MAX]


def check_mission(items: Sequence[MissionItem], params: Mapping[str, float], *, firmware: str,
                  vehicle_type: str, home_at_seq0: bool, from_ground: bool = True,
                  has_fence: bool = False) -> Preflight:
    """The pre-arm rules for this firmware and vehicle type over ``items`` (as the
    mission is built for the firmware: seq 0 is home where ``home_at_seq0``).
    ``from_ground``: the mission is to be started on the ground (fly); an upload
    alone may be for a vehicle in the air, where a mission without a takeoff is
    fine, so there the takeoff rule is a note. ``has_fence``: the upload carries a
    polygon fence."""
    items = tuple(items)
    findings: list[Finding] = []
    if firmware == "ardupilot":
        if vehicle_type == "plane":
            items, finding = _land_start_rule(items, params)
            if finding is not None:
                findings.append(finding)
        finding = _fence_rule(params, has_fence, from_ground)
        if finding is not None:
            findings.append(finding)
        nav = _nav_items(items, home_at_seq0)
        if nav and nav[0].command not in _TAKEOFFS:
            findings.append(Finding(
                "takeoff", f"the mission's first navigation item is MAV_CMD {nav[0].command}, not a takeoff: "
                "ArduPilot on the ground does not start such a mission in AUTO (\"Auto: Missing Takeoff Cmd\"); "
                "add a NAV_TAKEOFF first" + ("" if from_ground else " (in the air it starts as it is)"),
                refused=from_ground))
    elif firmware == "px4":
        finding = _px4_takeoff_land_rule(_nav_items(items, home_at_seq0), params)
        if finding is not None:
            findings.append(finding)
    return Preflight(items=items, findings=tuple(findings))


def _land_start_rule(items: tuple[MissionItem, ...], params: Mapping[str, float]):
    if not any(i.command == mavlink.MAV_CMD_DO_LAND_START for i in items):
        return items, None
    autoland = params.get("RTL_AUTOLAND")
    if autoland is None or int(autoland) != 0:
        return items, None
    kept = tuple(i for i in items if i.command != mavlink.MAV_CMD_DO_LAND_START)
    rtl_alt = params.get("RTL_ALTITUDE")
    circles = f" at RTL_ALTITUDE {rtl_alt:g} m" if rtl_alt is not None else ""
    return kept, Finding(
        "land_start", "RTL_AUTOLAND is 0, with which ArduPlane refuses to arm a mission holding DO_LAND_START: "
        f"the mission goes up without it. It still lands at its end; an RTL (commanded or a failsafe) flies "
        f"home and circles there{circles} instead of landing by the mission's approach "
        "(--set-param RTL_AUTOLAND=2 keeps DO_LAND_START)")


_FENCE_ALT_MAX, _FENCE_CIRCLE, _FENCE_POLYGON = 1, 2, 4


def _fence_rule(params: Mapping[str, float], has_fence: bool, from_ground: bool) -> Finding | None:
    enabled, kinds = params.get("FENCE_ENABLE"), params.get("FENCE_TYPE")
    if enabled is None or kinds is None or int(enabled) == 0:
        return None
    kinds = int(kinds)
    if kinds & (_FENCE_ALT_MAX | _FENCE_CIRCLE) or has_fence:
        return None
    what = "a polygon fence" if kinds & _FENCE_POLYGON else "a fence of the kinds selected"
    return Finding("fence", f"FENCE_ENABLE is 1 and FENCE_TYPE {kinds} selects only {what}: ArduPilot refuses to arm "
                   "unless the vehicle holds one (\"Arm: Fences enabled, but none selected\"), and this upload "
                   "carries none; give --fence to upload the map's fence, or set FENCE_ENABLE=0",
                   refused=from_ground)


_PX4_TKO_LAND = {
    1: ("a takeoff", lambda t, land: t),
    2: ("a landing", lambda t, land: land),
    3: ("a takeoff and a landing", lambda t, land: t and land),
    4: ("both a takeoff and a landing, or neither", lambda t, land: t == land),
    5: ("a landing when it has a takeoff", lambda t, land: land or not t),
}


def _px4_takeoff_land_rule(nav: list[MissionItem], params: Mapping[str, float]) -> Finding | None:
    req = params.get("MIS_TKO_LAND_REQ")
    if req is None or int(req) not in _PX4_TKO_LAND:
        return None
    needs, ok = _PX4_TKO_LAND[int(req)]
    has_takeoff = any(i.command in _TAKEOFFS for i in nav)
    has_landing = any(i.command in _LANDINGS for i in nav)
    if ok(has_takeoff, has_landing):
        return None
    return Finding("takeoff_landing", f"MIS_TKO_LAND_REQ is {int(req)}: PX4 rejects a mission without {needs}; "
                   "this one has " + ("a takeoff" if has_takeoff else "no takeoff") + " and " +
                   ("a landing" if has_landing else "no landing") + " (vehicle.end_action: LAND adds one)",
                   refused=True)
