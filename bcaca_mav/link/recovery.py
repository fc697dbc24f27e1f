"""What a vehicle holds after a failed upload: the previous plan, the new one, or a mix.

ArduPilot writes a mission through as its items arrive (firmware profile:
``atomic`` False), so an upload that stops half way leaves the new items in
front and the previous ones behind: a mission nobody planned. The bridge reads
the vehicle's items before an upload and again after a failure, and
:func:`classify` says which items came from which plan. Pure functions: the
bridge does the reading, restoring or clearing.
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from dataclasses import dataclass, replace

from bcaca_mav.link.firmware import GENERIC, FirmwareProfile, Stored
from bcaca_mav.link.verify import compare, field_differences
from bcaca_mav.mission.items import MissionItem, MissionType


class Holding(enum.Enum):
    """What the vehicle holds of one mission type after a failed upload."""

    PREVIOUS = "previous"  # the plan it held before, intact
    NEW = "new"  # the new plan, whole (only an ACK went missing)
    MIX = "mix"  # items of both, or of neither
    UNKNOWN = "unknown"  # it could not be read back


class OnFailure(enum.Enum):
    """What to do when a failed upload left a mix."""

    RESTORE = "restore"  # upload the previous plan again (default)
    CLEAR = "clear"  # clear the mission type
    LEAVE = "leave"  # leave it as it is (and say so)


@dataclass(frozen=True)
class Classification:
    holding: Holding
    held: int = 0  # items on the vehicle (home included)
    detail: str = ""  # for a mix: which items came from which plan
    first: int = 0  # the first item that is a plan's (1 where seq 0 is home)

    @property
    def items(self) -> int:
        """The plan's items (home aside)."""
        return max(0, self.held - self.first)

    def describe(self, what: str) -> str:
        if self.holding is Holding.PREVIOUS:
            return f"the vehicle still holds its previous {what} ({self.items} items)"
        if self.holding is Holding.NEW:
            return f"the vehicle holds the new {what} ({self.items} items)"
        if self.holding is Holding.UNKNOWN:
            return f"what {what} the vehicle holds is unknown ({self.detail})"
        if self.held <= self.first:
            return f"the vehicle holds no {what} items"
        return f"the vehicle holds a mixed {what} of {self.items} items: {self.detail}"


def _items(seqs: Sequence[int]) -> str:
    return ("item " if len(seqs) == 1 else "items ") + _ranges(seqs)


def _ranges(seqs: Sequence[int]) -> str:
    out: list[str] = []
    start = prev = None
    for s in seqs:
        if prev is not None and s == prev + 1:
            prev = s
            continue
        if start is not None:
            out.append(f"{start}" if start == prev else f"{start}-{prev}")
        start = prev = s
    if start is not None:
        out.append(f"{start}" if start == prev else f"{start}-{prev}")
    return ", ".join(out)


def classify(
    previous: Sequence[MissionItem] | None,
    sent: Sequence[MissionItem],
    got: Sequence[MissionItem],
    profile: FirmwareProfile,
    mission_type: MissionType,
) -> Classification:
    """``previous``: the vehicle's items read before the upload (None: unknown);
    ``sent``: the upload; ``got``: the vehicle's items read after it failed."""
    mission_type = MissionType(mission_type)
    held = len(got)
    first = 1 if profile.home_at_seq0 and mission_type is MissionType.MISSION else 0
    if previous is not None and _same_plan(previous, got, profile, mission_type):
        return Classification(Holding.PREVIOUS, held, first=first)
    if compare(sent, got, profile, mission_type).matches:
        return Classification(Holding.NEW, held, first=first)
    new, old, neither = [], [], []
    for seq in range(first, held):
        item = got[seq]
        if seq < len(sent) and not field_differences(profile.stored(mission_type, sent[seq]), item, profile, mission_type):
            new.append(seq)
        elif previous is not None and seq < len(previous) and _same_item(previous[seq], item, profile, mission_type):
            old.append(seq)
        else:
            neither.append(seq)
    parts = [
        f"{_items(seqs)} from {plan}"
        for seqs, plan in ((new, "the new one"), (old, "the previous one"), (neither, "neither"))
        if seqs
    ]
    return Classification(Holding.MIX, held, ", ".join(parts) or "no items", first=first)


def _same_plan(a: Sequence[MissionItem], b: Sequence[MissionItem], profile: FirmwareProfile, mission_type: MissionType) -> bool:
    """Two read-backs of one vehicle hold the same items (its home aside)."""
    if len(a) != len(b):
        return False
    first = 1 if profile.home_at_seq0 and mission_type is MissionType.MISSION else 0
    return all(_same_item(x, y, profile, mission_type) for x, y in list(zip(a, b))[first:])


@dataclass(frozen=True)
class FailureOutcome:
    """How a failed upload of one mission type ended on the vehicle.

    ``after_failure``: what the vehicle held right after the failure; ``action``:
    "restored" or "cleared" when the bridge put that right ("" when it did
    nothing); ``now``: what it holds at the end, read back after the action."""

    mission_type: MissionType
    after_failure: Classification
    now: Classification
    action: str = ""

    @property
    def previous_intact(self) -> bool:
        """The failure left the previous plan as it was; nothing was done."""
        return not self.action and self.now.holding is Holding.PREVIOUS

    @property
    def recovered(self) -> bool:
        """A mix was put right, and the read-back says so."""
        if self.action == "restored":
            return self.now.holding is Holding.PREVIOUS
        return self.action == "cleared" and self.now.held <= self.now.first

    @property
    def corrupt(self) -> bool:
        """A mix (or what the vehicle holds is unknown) is left behind."""
        return not (self.previous_intact or self.recovered or self.now.holding is Holding.NEW)

    def line(self) -> str:
        what = self.mission_type.name.lower()
        if not self.action:
            return self.now.describe(what)
        first = self.after_failure.describe(what)
        if self.recovered:
            done = "restored the previous one" if self.action == "restored" else "cleared it"
            return f"{first}; {done}, read back: {self.now.describe(what)}"
        verb = "restoring" if self.action == "restored" else "clearing"
        return f"{first}; {verb} it failed: {self.now.describe(what)}"


def _same_item(a: MissionItem, b: MissionItem, profile: FirmwareProfile, mission_type: MissionType) -> bool:
    """``b`` is the item ``a`` read back earlier (and sent again, to restore it): every
    field the same, altitudes within what the firmware keeps."""
    return not field_differences(Stored(a), b, replace(GENERIC, types=profile.types), mission_type)
