"""Mission, fence and rally transfers with the vehicle on the link: upload (read back
and compared, recovered on failure), download, clear, set the current item.

The transfers are sans-IO state machines (bcaca_mav.link.transfer); here they are
driven on the Bridge's loop, with what the vehicle held of a type read before an
upload and read again after a failure (bcaca_mav.link.recovery).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

from bcaca_mav.errors import MissionTransferError
from bcaca_mav.link.firmware import FirmwareProfile, Note
from bcaca_mav.link.plan_cache import PlanCache
from bcaca_mav.link.recovery import Classification, FailureOutcome, Holding, OnFailure, classify
from bcaca_mav.link.results import MissionResult
from bcaca_mav.link.transfer import (
    DEFAULT_ITEM_TIMEOUT_S,
    DEFAULT_RETRIES,
    DEFAULT_TIMEOUT_S,
    Done,
    Failed,
    MissionClearer,
    MissionDownloader,
    MissionUploader,
    Progress,
    SetCurrent,
)
from bcaca_mav.link.verify import Comparison, compare
from bcaca_mav.mission.items import Firmware, Mission, MissionItem, MissionType

log = logging.getLogger(__name__)

# The read-back after an upload the vehicle has just answered gets this many times
# the retries: a silence then is the link's losses, not a vehicle gone, and giving
# up early would leave the user not knowing what the vehicle holds.
READBACK_PATIENCE = 4
#: How long a NO_SPACE waits for the STATUSTEXT that says the vehicle is still booting.
BOOT_TEXT_WAIT_S = 0.2
#: Uploads in all when the vehicle cancels one for its own timeouts (see _upload_attempts).
UPLOAD_ATTEMPTS = 3
#: Between read-backs a busy vehicle denied (its own timer runs; nothing to wait on but time).
DENIED_WAIT_S = 0.2
#: The least time a patient transfer waits out DENIED (ArduPilot cancels a stale upload after 8 s).
DENIED_PATIENCE_S = 12.0
_RESTARTABLE = frozenset({MissionResult.OPERATION_CANCELLED, MissionResult.ERROR})
#: Endings of an upload that items sent ahead of the vehicle's requests may have caused.
#: When every attempt of one upload ends so (UPLOAD_ATTEMPTS of them), the session falls
#: back to the spec's timing and tries once more: a vehicle that works with send-ahead
#: never loses anything by this rule, one that does not is not given up on.
_AHEAD_SUSPECT = frozenset(
    {MissionResult.OPERATION_CANCELLED, MissionResult.ERROR, MissionResult.INVALID, MissionResult.PROTOCOL_ERROR}
)


class _Booting(Protocol):
    booted: bool


class _Loop(Protocol):
    target_system: int
    target_component: int
    firmware: Firmware
    profile: FirmwareProfile
    home_at_seq0: bool
    action: _Booting

    def latest(self, msg_type: str): ...

    def wait_until_booted(self) -> None: ...

    def _send_all(self, msgs) -> None: ...

    def _step(self, machine) -> None: ...

    def _pump_once(self, timeout_s: float) -> None: ...


# -- what the transfers report -------------------------------------------------


@dataclass(frozen=True)
class TransferProgress:
    mission_type: MissionType
    done: int
    total: int


@dataclass(frozen=True)
class UploadReport:
    """What an upload did and what its read-back found.

    ``verified`` is True only when every type was read back and matched what the
    firmware keeps; ``compared`` counts the items compared per type and MAV_CMD
    (home aside); ``notes`` are the fields the firmware drops or packs, once each."""

    counts: dict[MissionType, int]  # items uploaded per type
    verified: bool
    elapsed_s: float
    opaque_ids: dict[MissionType, int] = field(default_factory=dict)
    compared: dict[MissionType, dict[int, int]] = field(default_factory=dict)
    differences: dict[MissionType, tuple[str, ...]] = field(default_factory=dict)
    notes: tuple[Note, ...] = ()
    # How the transfers were timed ("round-trip timing, items sent ahead", "the spec's
    # timing", with why when the bridge fell back to it).
    timing: str = ""
    # Types whose previous plan was known by its opaque id and not read again.
    previous_known: tuple[MissionType, ...] = ()


class UploadFailed(MissionTransferError):
    """An upload failed; ``outcome`` says what the vehicle holds now and what the
    bridge did about it (restored, cleared, or nothing)."""

    def __init__(self, message, *, outcome: FailureOutcome, **kwargs) -> None:
        super().__init__(message, **kwargs)
        self.outcome = outcome


def _unique_notes(groups) -> tuple[Note, ...]:
    seen: dict[tuple[int, str], Note] = {}
    for notes in groups:
        for note in notes:
            seen.setdefault((note.command, note.field), note)
    return tuple(seen.values())


class MissionRaw:
    """The mission protocol over one Bridge's link: its transfer options (the spec's
    timeouts and retries), how transfers are timed, the round trip each transfer
    measures and the next reuses, and the plans known on the vehicle (PlanCache).

    ``fast_recovery``: None (Bridge.connect's default) times transfers as the vehicle's
    firmware tolerates (FirmwareProfile.transfer: round-trip timeouts, items sent ahead
    of the vehicle's requests), and falls back to the spec's timing for the session if
    the vehicle rejects uploads under it; True forces round-trip timing with send-ahead
    on any vehicle; False keeps the spec's fixed timeouts, items only as asked for."""

    def __init__(
        self,
        loop: _Loop,
        *,
        timeout_s: float = DEFAULT_TIMEOUT_S,
        item_timeout_s: float = DEFAULT_ITEM_TIMEOUT_S,
        retries: int = DEFAULT_RETRIES,
        fast_recovery: bool | None = None,
        plan_cache: PlanCache | None = None,
    ) -> None:
        self._loop = loop
        self.fast_recovery = fast_recovery
        self.transfer_options = {
            "timeout_s": timeout_s,
            "item_timeout_s": item_timeout_s,
            "retries": retries,
        }
        self._rtt: tuple[float, float] | None = None  # measured by each transfer, reused by the next
        self.plan_cache = plan_cache if plan_cache is not None else PlanCache()
        self.fallback = ""  # why this session went back to the spec's timing ("" while it has not)

    # -- timing --------------------------------------------------------------------

    @property
    def timing(self) -> tuple[bool, bool]:
        """(round-trip timing, items sent ahead) for the next transfer."""
        if self.fast_recovery is None:
            if self.fallback:
                return False, False
            tolerance = self._loop.profile.transfer
            return tolerance.adaptive, tolerance.adaptive and tolerance.send_ahead
        return bool(self.fast_recovery), bool(self.fast_recovery)

    def timing_text(self) -> str:
        adaptive, ahead = self.timing
        if self.fallback:
            return f"the spec's timing (fell back: {self.fallback})"
        if not adaptive:
            return "the spec's timing"
        return "round-trip timing" + (", items sent ahead" if ahead else "")

    def _fall_back(self, reason: str) -> bool:
        """Go back to the spec's timing for the session; False when it is in use already."""
        if self.fast_recovery is not None or self.fallback or not any(self.timing):
            return False
        self.fallback = reason
        log.warning(
            "%s: %s; using the spec's timing (items only as asked for) from now on",
            self._loop.profile.name,
            reason,
        )
        return True

    # -- what the vehicle is known to hold ---------------------------------------

    def vehicle_key(self) -> str:
        """Who the vehicle is, for the plan cache: the autopilot's UID when an
        AUTOPILOT_VERSION carried one, else firmware, system and component."""
        loop = self._loop
        version = loop.latest("AUTOPILOT_VERSION") if hasattr(loop, "latest") else None
        uid = getattr(version, "uid", 0) or 0
        if uid:
            return f"uid-{uid:016x}"
        return f"{loop.profile.name}-sys{loop.target_system}-comp{loop.target_component}"

    def upload(
        self,
        mission: Mission,
        *,
        verify: bool = True,
        on_progress: Callable[[TransferProgress], None] | None = None,
        on_failure: OnFailure | str = OnFailure.RESTORE,
    ) -> UploadReport:
        """Upload the mission (and its fence and rally points when it has them), then
        read each back and compare it with what the firmware keeps (see
        bcaca_mav.link.firmware). Any failure or mismatch raises UploadFailed; it
        never passes silently.

        Before writing a type the bridge reads what the vehicle holds of it; after a
        failure it reads again and says what the vehicle holds: the previous plan,
        the new one, or a mix. A mix is restored to the previous plan
        (``on_failure="restore"``), cleared (``"clear"``) or left (``"leave"``), and
        that step is read back too (UploadFailed.outcome)."""
        started = time.monotonic()
        on_failure = OnFailure(on_failure)
        plan = self.items_for_vehicle(mission)
        opaque_ids: dict[MissionType, int] = {}
        comparisons: dict[MissionType, Comparison] = {}
        known: list[MissionType] = []
        for mt, items in plan.items():
            opaque_ids[mt], comparison = self._upload_guarded(mt, items, on_progress, on_failure, verify, known)
            if comparison is not None:
                comparisons[mt] = comparison
        return UploadReport(
            counts={mt: len(items) for mt, items in plan.items()},
            verified=len(comparisons) == len(plan) and all(c.matches for c in comparisons.values()),
            elapsed_s=time.monotonic() - started,
            opaque_ids=opaque_ids,
            compared={mt: dict(c.compared) for mt, c in comparisons.items()},
            differences={mt: c.differences for mt, c in comparisons.items() if c.differences},
            notes=_unique_notes(c.notes for c in comparisons.values()),
            timing=self.timing_text(),
            previous_known=tuple(known),
        )

    def upload_items(
        self,
        mission_type: MissionType,
        items: Sequence[MissionItem],
        *,
        verify: bool = True,
        on_progress: Callable[[TransferProgress], None] | None = None,
        on_failure: OnFailure | str = OnFailure.RESTORE,
    ) -> int:
        """Upload one mission type's items as they are (seq 0 included: on ArduPilot it
        is home), then read them back and compare; the vehicle's opaque plan id (0 when
        it has none). The other types on the vehicle are left alone. Failures as for
        upload()."""
        mission_type = MissionType(mission_type)
        return self._upload_guarded(mission_type, tuple(items), on_progress, OnFailure(on_failure), verify)[0]

    def _upload_guarded(
        self,
        mission_type: MissionType,
        items: tuple[MissionItem, ...],
        on_progress,
        on_failure: OnFailure,
        verify: bool,
        known: list[MissionType] | None = None,
    ) -> tuple[int, Comparison | None]:
        """One type's upload between two read-backs: what the vehicle held before (from
        the plan cache when the vehicle's opaque id says it is unchanged), and (after a
        failure) what it holds now."""
        previous = self._read_quietly(mission_type, cached=True, known=known)
        key = self.vehicle_key()
        self.plan_cache.forget(key, mission_type)  # whatever happens now, the vehicle's plan changes
        uploader, outcome = self._upload_attempts(mission_type, items, on_progress)
        if isinstance(outcome, MissionTransferError):
            err = outcome
            # A read that fails on a lossy link is tried again before the vehicle's plan is
            # taken for unknown (soak at 20 %: a rally in 100 that had landed was read only
            # at the third try, the vehicle still answering the upload's late copies).
            got = None
            for _ in range(READS_AFTER_FAILURE):
                got = self._read_quietly(mission_type)
                if got is not None:
                    break
            if got is not None:
                # Only the final ACK may have gone missing, of this attempt or of an earlier
                # one (items sent ahead can complete an upload unasked; ArduPilot answers the
                # resent last item with ERROR once it has stored them all, and a late item
                # of an attempt that did land with ERROR to the next one's MISSION_COUNT:
                # soak): the read-back decides.
                comparison = compare(items, got, self._loop.profile, mission_type)
                if comparison.matches:
                    log.warning("%s; the read-back matches the upload, so it did land", err)
                    return 0, comparison
            raise self._recover(err, mission_type, previous, items, got, on_failure) from None
        opaque_id = outcome
        if not verify:
            # Not read back: what the vehicle holds under the id its ACK carried is what the
            # firmware profile says it makes of the items (the model every read-back is
            # checked against), so that the next upload need not read it either.
            stored = tuple(self._loop.profile.stored(mission_type, item).item for item in items)
            self.plan_cache.put(key, mission_type, opaque_id, stored)
            return opaque_id, None
        try:
            got = self.download_items(mission_type, patience=READBACK_PATIENCE)
        except MissionTransferError as err:
            # The vehicle accepted the upload; a read-back that failed (ArduPilot answers
            # ERROR to items of the upload that the link delivered late, which a burst of
            # items sent ahead makes likelier: soak) is read once more, and a whole
            # read-back that matches is the verification.
            got = self._read_quietly(mission_type)
            if got is None or not compare(items, got, self._loop.profile, mission_type).matches:
                raise self._recover(err, mission_type, previous, items, got, on_failure) from None
            log.warning("%s; read again, the vehicle holds the upload", err)
        comparison = compare(items, got, self._loop.profile, mission_type)
        if not comparison.matches:
            raise self._recover(_mismatch(comparison), mission_type, previous, items, got, on_failure) from None
        return opaque_id, comparison

    def _upload_attempts(
        self, mission_type: MissionType, items: tuple[MissionItem, ...], on_progress
    ) -> tuple[MissionUploader, int | MissionTransferError]:
        """The upload, started again when the vehicle cancelled it for its own timeouts or
        answered ERROR: on a lossy link a vehicle that gives up after a few re-requests of
        its own (the spec's 5 at 250 ms) ends one large upload in several at 20 % loss,
        and ArduPilot answers ERROR to a duplicated item that arrives once an upload is
        over, which the next upload takes for its own end (SITL soak). The vehicle is still
        there and lets the same ground station start again. At most UPLOAD_ATTEMPTS in
        all. The last uploader, and the vehicle's plan id or the last error."""
        attempt = 1
        attempts = UPLOAD_ATTEMPTS
        ahead_failures = 0
        stops: set[int | None] = set()  # where the attempts that sent items ahead stopped
        # The spec's timing keeps its answer to DENIED: at once for an upload.
        denied_until = time.monotonic() + (_denied_patience_s(self.transfer_options, READBACK_PATIENCE, True)
                                           if self.timing[0] else 0.0)
        while True:
            uploader = self._uploader(mission_type, items)
            try:
                return uploader, self._run(uploader, on_progress).opaque_id
            except MissionTransferError as err:
                restartable = err.result in _RESTARTABLE
                judged_whole = uploader.all_requested or (uploader.sent_all and err.stopped_at == len(items) - 1)
                if uploader.sent_ahead and err.result in _AHEAD_SUSPECT and not judged_whole:
                    # Maybe the items sent ahead: tried again, and after UPLOAD_ATTEMPTS
                    # such endings in a row once more with the spec's timing. Not when the
                    # vehicle had the whole plan, asked for item by item or the rest sent
                    # ahead, and answered at its last item (it judged the plan: ArduPilot's
                    # fence check answers ERROR there; soak: a 70-item fence had turned
                    # send-ahead off), nor when every attempt stopped at the same item (that
                    # item is refused, however it is sent).
                    restartable = True
                    ahead_failures += 1
                    stops.add(err.stopped_at)
                    if ahead_failures >= UPLOAD_ATTEMPTS and attempt == attempts and len(stops) > 1:
                        attempts += self._fall_back(
                            f"{ahead_failures} uploads in a row ended {err.result.name} with items sent ahead "
                            "of the vehicle's requests"
                        )
                else:
                    ahead_failures = 0
                    stops.clear()
                if err.result is MissionResult.DENIED and time.monotonic() < denied_until:
                    # Busy in another transfer (a stale upload of ours, restarted by a late
                    # MISSION_COUNT copy; the refusal may come at the count or at item 0):
                    # waited out, as a read is; what a restart leaves is read back anyway.
                    log.info("%s upload denied: the vehicle is busy; asking again", mission_type.name.lower())
                    time.sleep(DENIED_WAIT_S)
                    continue
                if self._still_booting(err) and attempt < attempts:
                    # ArduPilot answers NO_SPACE ("Only 0 items are supported") to every
                    # upload in its first seconds: a vehicle just started is waited for.
                    log.info("the vehicle is still booting (%s); waiting for it", err.result.name)
                    self._loop.wait_until_booted()
                elif not restartable or attempt >= attempts:
                    return uploader, err
            attempt += 1
            log.info(
                "%s upload cancelled by the vehicle; starting it again (%d of %d)",
                mission_type.name.lower(),
                attempt,
                attempts,
            )

    def _still_booting(self, err: MissionTransferError) -> bool:
        """NO_SPACE that the vehicle explained as having room for no items at all
        (its STATUSTEXT may come just after the MISSION_ACK: a moment is given to it)."""
        if err.result is not MissionResult.NO_SPACE or self._loop.action.booted:
            return False
        deadline = time.monotonic() + BOOT_TEXT_WAIT_S
        while True:
            text = self._loop.latest("STATUSTEXT")
            if text is not None and "Only 0 items" in str(getattr(text, "text", "")):
                return True
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            self._loop._pump_once(left)

    def verify(self, mission: Mission) -> dict[MissionType, Comparison]:
        """Read back each type the mission has and compare it with what the firmware
        keeps; a difference raises MissionTransferError (result MISMATCH, phase "verify")."""
        return {mt: self._verify(mt, items) for mt, items in self.items_for_vehicle(mission).items()}

    def download_items(
        self,
        mission_type: MissionType = MissionType.MISSION,
        *,
        on_progress: Callable[[TransferProgress], None] | None = None,
        patience: int = 1,
    ) -> tuple[MissionItem, ...]:
        """The vehicle's items of one type. ``patience`` multiplies the retries; above 1
        a DENIED (the vehicle busy with an upload: ArduPilot restarts one for a duplicated
        MISSION_COUNT that arrives late, and cancels it after its own timeout) is waited
        out for as long as the spec's retries would last."""
        return self._fetch(MissionType(mission_type), on_progress=on_progress, patience=patience)

    def _fetch(
        self,
        mission_type: MissionType,
        *,
        on_progress=None,
        patience: int = 1,
        cached: bool = False,
        known: list[MissionType] | None = None,
    ) -> tuple[MissionItem, ...]:
        """A download whose items (and opaque id) go into the plan cache. ``cached``: when
        the cache holds the type under the id the vehicle's MISSION_COUNT carries, those
        items are the answer and the download stops at the count (its type is added to
        ``known``)."""
        key = self.vehicle_key()
        entry = self.plan_cache.get(key, mission_type) if cached else None
        try:
            done = self._download(mission_type, on_progress, patience, entry[0] if entry else 0)
        except MissionTransferError:
            self.plan_cache.forget(key, mission_type)
            raise
        if done.unchanged and entry is not None:
            log.info(
                "the vehicle still holds the %s the bridge knows (opaque id %#x, %d items): not read again",
                mission_type.name.lower(),
                done.opaque_id,
                len(entry[1]),
            )
            if known is not None:
                known.append(mission_type)
            return entry[1]
        self.plan_cache.put(key, mission_type, done.opaque_id, done.items)
        return done.items

    def _download(self, mission_type: MissionType, on_progress, patience: int, known_opaque_id: int) -> Done:
        options = {**self.transfer_options, "retries": self.transfer_options["retries"] * patience}
        deadline = time.monotonic() + _denied_patience_s(self.transfer_options, patience, self.timing[0])
        while True:
            downloader = MissionDownloader(
                mission_type,
                self._loop.target_system,
                self._loop.target_component,
                fast_recovery=self.timing[0],
                rtt=self._rtt,
                **options,
            )
            downloader.known_opaque_id = known_opaque_id
            try:
                return self._run(downloader, on_progress)
            except MissionTransferError as err:
                if patience <= 1 or err.result is not MissionResult.DENIED or time.monotonic() > deadline:
                    raise
            log.info("%s read-back denied: the vehicle is busy; asking again", mission_type.name.lower())
            time.sleep(DENIED_WAIT_S)

    def download(
        self,
        mission_types: Sequence[MissionType] = tuple(MissionType),
        *,
        on_progress: Callable[[TransferProgress], None] | None = None,
    ) -> Mission:
        """The vehicle's mission, fence and rally points (a fence or rally type the
        vehicle does not support comes back empty)."""
        got: dict[MissionType, tuple[MissionItem, ...]] = {}
        for mt in mission_types:
            try:
                got[mt] = self.download_items(mt, on_progress=on_progress)
            except MissionTransferError as err:
                if mt is MissionType.MISSION or err.result is not MissionResult.UNSUPPORTED:
                    raise
                got[mt] = ()
        items = got.get(MissionType.MISSION, ())
        home = None
        if self._loop.home_at_seq0 and items:
            home = (items[0].lat_deg, items[0].lon_deg, items[0].z)
        return Mission(
            items=items,
            fence=got.get(MissionType.FENCE, ()),
            rally=got.get(MissionType.RALLY, ()),
            firmware=self._loop.firmware,
            home=home,
        )

    def clear(self, mission_type: MissionType | None = None, *, verify: bool = True) -> None:
        """Clear one mission type, or all three (None); a fence or rally type the
        vehicle does not support counts as clear. With ``verify`` each type is read
        back: items left (home aside) raise MissionTransferError (phase "verify")."""
        for mt in MissionType if mission_type is None else (MissionType(mission_type),):
            try:
                self._clear_type(mt, verify=verify)
            except MissionTransferError as err:
                unsupported = err.result is MissionResult.UNSUPPORTED
                if mission_type is not None or mt is MissionType.MISSION or not unsupported:
                    raise

    def _clear_type(self, mission_type: MissionType, *, verify: bool = False) -> None:
        self.plan_cache.forget(self.vehicle_key(), mission_type)
        clearer = MissionClearer(
            mission_type,
            self._loop.target_system,
            self._loop.target_component,
            timeout_s=self.transfer_options["timeout_s"],
            retries=self.transfer_options["retries"],
        )
        self._run(clearer)
        if not verify:
            return
        left = len(self.download_items(mission_type, patience=READBACK_PATIENCE))
        home = int(self._loop.home_at_seq0 and mission_type is MissionType.MISSION)
        if left > home:
            raise MissionTransferError(
                f"{mission_type.name.lower()} clear accepted, but the vehicle still holds {left - home} items",
                result=MissionResult.MISMATCH,
                mission_type=mission_type,
                phase="verify",
            )

    def set_current(self, seq: int) -> None:
        """Make mission item ``seq`` the current one (confirmed by MISSION_CURRENT)."""
        self._run(
            SetCurrent(
                seq,
                self._loop.target_system,
                self._loop.target_component,
                timeout_s=self.transfer_options["timeout_s"],
                retries=self.transfer_options["retries"],
            )
        )

    def _run(self, machine, on_progress=None) -> Done:
        try:
            return self._drive(machine, on_progress)
        finally:
            self._rtt = getattr(machine, "rtt", None) or self._rtt

    def _drive(self, machine, on_progress) -> Done:
        self._loop._send_all(machine.start(time.monotonic()))
        while True:
            while (event := machine.next_event()) is not None:
                if isinstance(event, Failed):
                    raise event.error
                if isinstance(event, Done):
                    return event
                if isinstance(event, Progress) and on_progress is not None:
                    on_progress(TransferProgress(machine.mission_type, event.done, event.total))
            self._loop._step(machine)

    def items_for_vehicle(self, mission: Mission) -> dict[MissionType, tuple[MissionItem, ...]]:
        """The items to send per type: seq 0 is home on ArduPilot and only there."""
        items = tuple(mission.items)
        if self._loop.home_at_seq0 and mission.firmware is not Firmware.ARDUPILOT:
            items = (_home_item(mission),) + items
        elif not self._loop.home_at_seq0 and mission.firmware is Firmware.ARDUPILOT and items:
            items = items[1:]
        plan = {MissionType.MISSION: items}
        if mission.fence:
            plan[MissionType.FENCE] = tuple(mission.fence)
        if mission.rally:
            plan[MissionType.RALLY] = tuple(mission.rally)
        return plan

    def _verify(self, mission_type: MissionType, items: Sequence[MissionItem]) -> Comparison:
        got = self.download_items(mission_type, patience=READBACK_PATIENCE)
        comparison = compare(items, got, self._loop.profile, mission_type)
        if not comparison.matches:
            raise _mismatch(comparison)
        return comparison

    def _read_quietly(
        self, mission_type: MissionType, *, cached: bool = False, known: list[MissionType] | None = None
    ) -> tuple[MissionItem, ...] | None:
        """The vehicle's items of one type, () for a type it does not support, None
        when they cannot be read. ``cached``: from the plan cache when the vehicle's
        opaque id says it still holds that plan (see _fetch)."""
        try:
            return self._fetch(mission_type, patience=READBACK_PATIENCE, cached=cached, known=known)
        except MissionTransferError as err:
            if err.result is MissionResult.UNSUPPORTED and mission_type is not MissionType.MISSION:
                return ()
            log.info("reading the vehicle's %s failed: %s", mission_type.name.lower(), err)
            return None

    def _recover(
        self,
        err: MissionTransferError,
        mission_type: MissionType,
        previous: tuple[MissionItem, ...] | None,
        sent: tuple[MissionItem, ...],
        got: tuple[MissionItem, ...] | None,
        on_failure: OnFailure,
    ) -> UploadFailed:
        """Say what the vehicle holds after a failed upload and, for a mix, restore the
        previous plan or clear it as asked, reading the result back."""
        if got is None:
            got = self._read_quietly(mission_type)
        after = self._classify(previous, sent, got, mission_type)
        now, action = after, ""
        if after.holding is Holding.MIX and on_failure is not OnFailure.LEAVE:
            restore = on_failure is OnFailure.RESTORE and previous is not None and len(previous) > after.first
            action = "restored" if restore else "cleared"
            try:
                if restore:
                    items = tuple(self._loop.profile.sendable(mission_type, item) for item in previous)
                    self._run(self._uploader(mission_type, items))
                else:
                    self._clear_type(mission_type)
            except MissionTransferError as exc:
                verb = "restoring" if restore else "clearing"
                log.warning("%s the %s after a failed upload: %s", verb, mission_type.name.lower(), exc)
            now = self._classify(previous, sent, self._read_quietly(mission_type), mission_type)
        outcome = FailureOutcome(mission_type, after, now, action)
        return UploadFailed(
            f"{err}; {outcome.line()}",
            result=err.result,
            mission_type=mission_type,
            phase=err.phase,
            stopped_at=err.stopped_at,
            outcome=outcome,
        )

    def _classify(self, previous, sent, got, mission_type: MissionType) -> Classification:
        if got is None:
            return Classification(Holding.UNKNOWN, detail="it could not be read back")
        return classify(previous, sent, got, self._loop.profile, mission_type)

    def _uploader(self, mission_type: MissionType, items: Sequence[MissionItem]) -> MissionUploader:
        adaptive, ahead = self.timing
        return MissionUploader(
            items,
            mission_type,
            self._loop.target_system,
            self._loop.target_component,
            fast_recovery=adaptive,
            send_ahead=ahead,
            rtt=self._rtt,
            **self.transfer_options,
        )


#: Reads of the vehicle's plan after a failed upload before it is taken for unknown.
READS_AFTER_FAILURE = 3


def _denied_patience_s(options: dict, patience: int, adaptive: bool) -> float:
    """How long a DENIED (the vehicle busy in another transfer) is waited out: the spec's
    retries, and with patience and the default timing at least ArduPilot's own 8 s upload
    timeout and a margin (a stale upload, restarted by a late copy of MISSION_COUNT, ends
    only then)."""
    spec_s = options["timeout_s"] * options["retries"]
    return spec_s if patience <= 1 or not adaptive else max(spec_s, DENIED_PATIENCE_S)


def _home_item(mission: Mission) -> MissionItem:
    if mission.home is not None:
        lat, lon, alt = mission.home
    else:
        lat = lon = alt = 0.0
    return MissionItem(command=16, frame=0, x=round(lat * 1e7), y=round(lon * 1e7), z=alt)


def _mismatch(comparison: Comparison) -> MissionTransferError:
    diffs = comparison.differences
    return MissionTransferError(
        f"{comparison.mission_type.name.lower()} read back differs from the upload ({len(diffs)} differences; first: {diffs[0]})",
        result=MissionResult.MISMATCH,
        mission_type=comparison.mission_type,
        phase="verify",
        stopped_at=_first_seq(diffs[0]),
    )


def _first_seq(diff: str) -> int | None:
    head = diff.split(":", 1)[0]
    return int(head.removeprefix("item ")) if head.startswith("item ") else None
