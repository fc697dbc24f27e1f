"""Compare what was uploaded with what the vehicle gives back, as its firmware stores it.

The firmware profile (:mod:`bcaca_mav.link.firmware`) says what the vehicle keeps
of each item; the read-back must equal that prediction in every field it keeps:

- command, x/y (integers on the wire) exactly; params at float32 precision
  (NaN == NaN), a profile's tolerance only where the vehicle converts units;
  z within the unit the firmware keeps (ArduPilot: the same whole centimetre);
- frames up to their *_INT twin (6 and 3 mean the same);
- ``current`` is the vehicle's to set and is not compared;
- on a vehicle with home at seq 0 that item is its own, and is skipped.

A field the firmware drops is not compared (what it reads back is the
firmware's constant, not ours); what it drops or packs is a :class:`Note`,
collected once per (command, field) for the user to read.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field

from bcaca_mav.link.codec import canonical_frame
from bcaca_mav.link.firmware import ARDUCOPTER, GENERIC, FirmwareProfile, Note, Stored, f32
from bcaca_mav.mission.items import MissionItem, MissionType


@dataclass(frozen=True)
class Comparison:
    """One mission type's read-back against the upload."""

    mission_type: MissionType
    compared: Counter = field(default_factory=Counter)  # MAV_CMD -> items compared
    differences: tuple[str, ...] = ()  # "item N: field: expected -> got"
    notes: tuple[Note, ...] = ()  # fields the firmware drops or packs, once each

    @property
    def matches(self) -> bool:
        return not self.differences


def _same(a: float, b: float, tolerance: float) -> bool:
    a, b = f32(a), f32(b)
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return a == b or abs(a - b) <= tolerance


def item_differences(
    sent: MissionItem,
    got: MissionItem,
    *,
    profile: FirmwareProfile | None = None,
    mission_type: MissionType = MissionType.MISSION,
    ardupilot: bool = False,
) -> list[str]:
    """What differs from what the firmware would keep of ``sent``, as 'field: expected
    -> got' strings; [] when the item matches. ``ardupilot`` stands for ``profile=ARDUCOPTER``."""
    profile = profile or (ARDUCOPTER if ardupilot else GENERIC)
    return field_differences(profile.stored(mission_type, sent), got, profile, mission_type)


def field_differences(expected: Stored, got: MissionItem, profile: FirmwareProfile, mission_type) -> list[str]:
    """The kept fields of ``got`` that differ from the prediction."""
    want, dropped = expected.item, expected.dropped
    if want.command != got.command:
        return [f"command: {want.command} -> {got.command}"]
    diffs = []
    if "frame" not in dropped and canonical_frame(want.frame) != canonical_frame(got.frame):
        diffs.append(f"frame: {want.frame} -> {got.frame}")
    for name in ("x", "y"):
        if name not in dropped and getattr(want, name) != getattr(got, name):
            diffs.append(f"{name}: {getattr(want, name)} -> {getattr(got, name)}")
    if "z" not in dropped and not _same(want.z, got.z, profile.z_tolerance(mission_type)):
        diffs.append(f"z: {want.z} -> {got.z}")
    if "autocontinue" not in dropped and bool(want.autocontinue) != bool(got.autocontinue):
        diffs.append(f"autocontinue: {want.autocontinue} -> {got.autocontinue}")
    for k in (1, 2, 3, 4):
        if f"param{k}" in dropped:
            continue
        a, b = getattr(want, f"param{k}"), getattr(got, f"param{k}")
        if not _same(a, b, profile.tolerance(mission_type, want.command, k)):
            diffs.append(f"param{k}: {a} -> {b}")
    return diffs


def compare(
    sent: Sequence[MissionItem],
    got: Sequence[MissionItem],
    profile: FirmwareProfile = GENERIC,
    mission_type: MissionType = MissionType.MISSION,
) -> Comparison:
    """The read-back of one mission type against the upload, item by item."""
    mission_type = MissionType(mission_type)
    if len(sent) != len(got):
        return Comparison(mission_type, differences=(f"{len(sent)} items sent, {len(got)} on the vehicle",))
    skip_home = profile.home_at_seq0 and mission_type is MissionType.MISSION
    compared: Counter = Counter()
    diffs: list[str] = []
    notes: dict[tuple[int, str], Note] = {}
    for seq, (a, b) in enumerate(zip(sent, got)):
        if skip_home and seq == 0:
            continue  # home: the vehicle's own
        expected = profile.stored(mission_type, a)
        for note in expected.notes:
            notes.setdefault((note.command, note.field), note)
        compared[a.command] += 1
        diffs += [f"item {seq}: {d}" for d in field_differences(expected, b, profile, mission_type)]
    return Comparison(mission_type, compared, tuple(diffs), tuple(notes.values()))


def mission_differences(
    sent: Sequence[MissionItem],
    got: Sequence[MissionItem],
    *,
    profile: FirmwareProfile | None = None,
    mission_type: MissionType = MissionType.MISSION,
    ardupilot: bool = False,
) -> list[str]:
    """Every difference, as 'item N: ...' strings; [] when the lists match."""
    profile = profile or (ARDUCOPTER if ardupilot else GENERIC)
    return list(compare(sent, got, profile, mission_type).differences)
