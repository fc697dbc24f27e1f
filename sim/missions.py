"""Vehicle side of the MAVLink mission protocol, for mission, fence and rally plans.

Theory of operation
-------------------
``MissionServer`` never touches a socket or a clock. The caller hands it each
decoded message with its ``Source`` and the current wall time (``receive``),
and asks it now and then for what time alone produces (``poll``); both return
the messages to send as ``Outgoing`` values.

Each plan type is stored separately, as an immutable tuple. How an upload
writes it is the firmware profile's choice (sim/firmware), per plan type:

- atomic (PX4; ArduPilot's fence): items collect in a new list that replaces
  the stored tuple only on the final ACCEPTED, so a failed, cancelled or
  timed-out upload leaves the previous plan exactly as it was;
- write-through (ArduPilot's mission and rally, MissionItemProtocol): at
  MISSION_COUNT n the stored plan is cut to n items, and each item overwrites
  its slot (or is appended) as it arrives. An upload abandoned after k items
  leaves items 0..k-1 new and k..min(n, old)-1 old.

Upload, per plan type (one at a time, from one ground station):

    IDLE --MISSION_COUNT n>0--> RECEIVING: request seq 0
    RECEIVING --item seq==expected, valid--> store it; request expected+1, or ACCEPTED
    RECEIVING --invalid item--> its error ACK, IDLE (atomic: plan untouched)
    RECEIVING --item with another seq--> mavlink.io: a duplicate is dropped, one
              ahead makes us ask again; ArduPilot: INVALID_SEQUENCE, the upload goes on
    RECEIVING --no item for a while--> request again; after the retries (mavlink.io)
              or 8 s after the last item (ArduPilot): OPERATION_CANCELLED + STATUSTEXT
    RECEIVING --MISSION_ACK (error) from the uploader--> IDLE, where the firmware does so
    any other station's MISSION_COUNT or item while RECEIVING --> DENIED to it

The timeouts are wall time (SITL counts them on its simulated clock).
Downloads keep a snapshot taken at MISSION_REQUEST_LIST, so that a concurrent
upload from another station cannot change the list under a download in
progress (ArduPilot refuses downloads during an upload instead).

ArduPilot flavour: seq 0 of the mission is home. An upload's seq 0 is checked
and discarded, a download returns the current home there (0, 0, 0 before home
is set), and the count includes it; a cleared mission has count 0. PX4
flavour: seq 0 is an ordinary item.
"""

from __future__ import annotations

import enum
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .codec import MissionAckMessage, MissionCountMessage
from .firmware import FirmwareProfile, PlanPolicy, TransferPolicy
from .firmware import profile as firmware_profile
from .items import MISSION_TYPE_ALL, Firmware, MissionItem, MissionType, Outgoing, Source, VehicleType, opaque_id

log = logging.getLogger(__name__)

ACCEPTED = mavlink.MAV_MISSION_ACCEPTED

GLOBAL_FRAMES = frozenset(
    {
        mavlink.MAV_FRAME_GLOBAL,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        mavlink.MAV_FRAME_GLOBAL_INT,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
    }
)

# Mission items that carry a position in x/y/z: these get the frame and range checks.
POSITION_COMMANDS = frozenset(
    {
        mavlink.MAV_CMD_NAV_WAYPOINT,
        mavlink.MAV_CMD_NAV_LOITER_UNLIM,
        mavlink.MAV_CMD_NAV_LOITER_TURNS,
        mavlink.MAV_CMD_NAV_LOITER_TIME,
        mavlink.MAV_CMD_NAV_LAND,
        mavlink.MAV_CMD_NAV_TAKEOFF,
        mavlink.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT,
        mavlink.MAV_CMD_NAV_LOITER_TO_ALT,
        mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT,
        mavlink.MAV_CMD_NAV_VTOL_TAKEOFF,
        mavlink.MAV_CMD_NAV_VTOL_LAND,
    }
)

# What a mission may hold: the NAV items above, and DO/CONDITION items that the
# vehicle either acts on (speed, jump, delay) or accepts as no-ops, so that
# plans from ordinary ground stations are not refused.
MISSION_COMMANDS = POSITION_COMMANDS | frozenset(
    {
        mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH,
        mavlink.MAV_CMD_NAV_DELAY,
        mavlink.MAV_CMD_CONDITION_DELAY,
        mavlink.MAV_CMD_CONDITION_CHANGE_ALT,
        mavlink.MAV_CMD_CONDITION_DISTANCE,
        mavlink.MAV_CMD_CONDITION_YAW,
        mavlink.MAV_CMD_DO_JUMP,
        mavlink.MAV_CMD_DO_CHANGE_SPEED,
        mavlink.MAV_CMD_DO_SET_HOME,
        mavlink.MAV_CMD_DO_SET_SERVO,
        mavlink.MAV_CMD_DO_REPEAT_SERVO,
        mavlink.MAV_CMD_DO_SET_RELAY,
        mavlink.MAV_CMD_DO_REPEAT_RELAY,
        mavlink.MAV_CMD_DO_LAND_START,
        mavlink.MAV_CMD_DO_SET_ROI,
        mavlink.MAV_CMD_DO_SET_ROI_LOCATION,
        mavlink.MAV_CMD_DO_SET_ROI_NONE,
        mavlink.MAV_CMD_DO_DIGICAM_CONTROL,
        mavlink.MAV_CMD_DO_DIGICAM_CONFIGURE,
        mavlink.MAV_CMD_DO_SET_CAM_TRIGG_DIST,
        mavlink.MAV_CMD_DO_MOUNT_CONTROL,
        mavlink.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
        mavlink.MAV_CMD_DO_FENCE_ENABLE,
        mavlink.MAV_CMD_DO_AUTOTUNE_ENABLE,
        mavlink.MAV_CMD_IMAGE_START_CAPTURE,
        mavlink.MAV_CMD_IMAGE_STOP_CAPTURE,
        mavlink.MAV_CMD_VIDEO_START_CAPTURE,
        mavlink.MAV_CMD_VIDEO_STOP_CAPTURE,
    }
)

POLYGON_COMMANDS = frozenset(
    {
        mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
        mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
    }
)
CIRCLE_COMMANDS = frozenset(
    {
        mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
        mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
    }
)
FENCE_COMMANDS = POLYGON_COMMANDS | CIRCLE_COMMANDS | {mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT}
RALLY_COMMANDS = frozenset({mavlink.MAV_CMD_NAV_RALLY_POINT})

_COMMANDS_BY_TYPE = {
    MissionType.MISSION: MISSION_COMMANDS,
    MissionType.FENCE: FENCE_COMMANDS,
    MissionType.RALLY: RALLY_COMMANDS,
}

# Altitudes outside this band are not a mistake of units but of data.
MIN_ALT_M = -1000.0
MAX_ALT_M = 50000.0
_LAT_LIMIT_E7 = 90 * 10**7
_LON_LIMIT_E7 = 180 * 10**7
_INT32_MAX = 2**31 - 1


# How long a download snapshot outlives the last request for it (wall s).
DOWNLOAD_IDLE_S = 10.0
# How long a finished upload's final ACK is kept to answer a repeated last item
# (the ground station re-sends it when that ACK was lost), where the firmware does that.
FINAL_ACK_MEMORY_S = 5.0


class UploadPhase(enum.Enum):
    IDLE = "idle"
    RECEIVING = "receiving"


@dataclass
class _Upload:
    source: Source
    mission_type: MissionType
    count: int
    deadline: float  # when to ask again
    last_item_s: float  # when the last item (or the COUNT) arrived
    retries_left: int | None
    items: list[MissionItem] = field(default_factory=list)  # atomic uploads only
    expected: int = 0
    written: bool = False  # write-through: the stored plan was touched


@dataclass(frozen=True)
class _FinishedUpload:
    station: tuple[int, int]
    count: int
    ack: Any
    until: float


@dataclass(frozen=True)
class _Snapshot:
    items: tuple[MissionItem, ...]
    until: float


def mission_type_of(value: int) -> MissionType | None:
    try:
        return MissionType(value)
    except ValueError:
        return None


def check_item(item: MissionItem, mission_type: MissionType, count: int, first_seq: int = 0) -> int:
    """The MAV_MISSION_RESULT for one item on its own (ACCEPTED if it may be stored)."""
    if item.command not in _COMMANDS_BY_TYPE[mission_type]:
        return mavlink.MAV_MISSION_UNSUPPORTED
    positional = (mission_type is not MissionType.MISSION) or item.command in POSITION_COMMANDS
    if positional:
        if item.frame not in GLOBAL_FRAMES:
            return mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    elif not 0 <= item.frame < mavlink.MAV_FRAME_ENUM_END:
        return mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    if positional:
        if not -_LAT_LIMIT_E7 <= item.x <= _LAT_LIMIT_E7:
            return mavlink.MAV_MISSION_INVALID_PARAM5_X
        if not -_LON_LIMIT_E7 <= item.y <= _LON_LIMIT_E7:
            return mavlink.MAV_MISSION_INVALID_PARAM6_Y
    # Fence items do not use z; every other positional item holds an altitude there.
    if positional and mission_type is not MissionType.FENCE:
        if not (math.isfinite(item.z) and MIN_ALT_M <= item.z <= MAX_ALT_M):
            return mavlink.MAV_MISSION_INVALID_PARAM7
    if item.command in CIRCLE_COMMANDS and not (math.isfinite(item.param1) and item.param1 > 0):
        return mavlink.MAV_MISSION_INVALID_PARAM1
    if item.command == mavlink.MAV_CMD_DO_JUMP:
        target = item.param1
        if not (math.isfinite(target) and first_seq <= int(target) < count):
            return mavlink.MAV_MISSION_ERROR
    return ACCEPTED


def check_plan(items: tuple[MissionItem, ...], mission_type: MissionType) -> int:
    """Checks that need the whole list: fence polygons must have their stated vertex count."""
    if mission_type is not MissionType.FENCE:
        return ACCEPTED
    i = 0
    while i < len(items):
        item = items[i]
        if item.command not in POLYGON_COMMANDS:
            i += 1
            continue
        stated = item.param1
        if not (math.isfinite(stated) and stated == int(stated) and stated >= 3):
            return mavlink.MAV_MISSION_ERROR
        n = int(stated)
        group = items[i : i + n]
        if len(group) != n or any(g.command != item.command or g.param1 != stated for g in group):
            return mavlink.MAV_MISSION_ERROR
        i += n
    return ACCEPTED


def item_from_legacy(msg: Any, unscaled: frozenset[int] = frozenset()) -> MissionItem:
    """A float MISSION_ITEM as the MISSION_ITEM_INT it stands for (``unscaled``: commands
    whose x/y are not a position, passed through as they are)."""
    frame = int(msg.frame)
    scale = 1e7 if frame in GLOBAL_FRAMES and int(msg.command) not in unscaled else 1.0

    def to_int(value: float) -> int:
        if not math.isfinite(value):
            # Non-finite coordinates become out of range, so the range check rejects them.
            return _INT32_MAX
        return max(-_INT32_MAX - 1, min(_INT32_MAX, round(value * scale)))

    return MissionItem(
        seq=int(msg.seq),
        frame=frame,
        command=int(msg.command),
        current=int(msg.current),
        autocontinue=int(msg.autocontinue),
        param1=float(msg.param1),
        param2=float(msg.param2),
        param3=float(msg.param3),
        param4=float(msg.param4),
        x=to_int(float(msg.x)),
        y=to_int(float(msg.y)),
        z=float(msg.z),
        mission_type=int(getattr(msg, "mission_type", 0)),
    )


def item_message(item: MissionItem, target_system: int, target_component: int) -> Any:
    """The MISSION_ITEM_INT carrying an item."""
    return mavlink.MAVLink_mission_item_int_message(target_system, target_component, item.seq, *item.content, item.mission_type)


def legacy_item_message(
    item: MissionItem, target_system: int, target_component: int, unscaled: frozenset[int] = frozenset()
) -> Any:
    """The float MISSION_ITEM carrying an item (x/y in degrees, except for ``unscaled`` commands)."""
    scale = 1.0 if item.command in unscaled else 1e-7
    return mavlink.MAVLink_mission_item_message(
        target_system,
        target_component,
        item.seq,
        item.frame,
        item.command,
        item.current,
        item.autocontinue,
        item.param1,
        item.param2,
        item.param3,
        item.param4,
        item.x * scale,
        item.y * scale,
        item.z,
        item.mission_type,
    )


def statustext(severity: int, text: str) -> Any:
    return mavlink.MAVLink_statustext_message(severity, text.encode("ascii", "replace")[:50])


class MissionServer:
    """Stores mission, fence and rally plans and runs their transfers (sans-IO).

    ``profile`` says how (see sim/firmware). ``home`` gives the home item, or
    None while home is not set; ``booting(window_s)`` whether the vehicle is
    still within that many seconds of its boot (uploads are refused then);
    ``mission_running`` whether the mission runs (ArduPilot refuses to clear it then).
    """

    def __init__(
        self,
        profile: FirmwareProfile | Firmware | str = Firmware.ARDUPILOT,
        max_items: int = 650,
        home: Callable[[], MissionItem | None] | None = None,
        transfer: TransferPolicy | None = None,
        booting: Callable[[float], bool] | None = None,
        mission_running: Callable[[], bool] | None = None,
    ) -> None:
        if not isinstance(profile, FirmwareProfile):
            profile = firmware_profile(profile, VehicleType.COPTER)
        self.profile = profile
        self.firmware = profile.firmware
        self.transfer = transfer or profile.transfer
        self.max_items = max_items
        self._home = home or (lambda: None)
        self._booting = booting or (lambda window_s: False)
        self._mission_running = mission_running or (lambda: False)
        self._stored: dict[MissionType, tuple[MissionItem, ...]] = dict.fromkeys(MissionType, ())
        self._ids: dict[MissionType, int] = dict.fromkeys(MissionType, 0)
        self._revision: dict[MissionType, int] = dict.fromkeys(MissionType, 0)
        self._uploads: dict[MissionType, _Upload] = {}
        self._finished: dict[MissionType, _FinishedUpload] = {}
        self._snapshots: dict[tuple[tuple[int, int], MissionType], _Snapshot] = {}
        self._handlers: dict[int, Callable[[Any, Source, float], list[Outgoing]]] = {
            mavlink.MAVLINK_MSG_ID_MISSION_COUNT: self._on_count,
            mavlink.MAVLINK_MSG_ID_MISSION_ITEM_INT: self._on_item_int,
            mavlink.MAVLINK_MSG_ID_MISSION_ITEM: self._on_item_legacy,
            mavlink.MAVLINK_MSG_ID_MISSION_REQUEST_LIST: self._on_request_list,
            mavlink.MAVLINK_MSG_ID_MISSION_REQUEST_INT: self._on_request,
            mavlink.MAVLINK_MSG_ID_MISSION_REQUEST: self._on_request,
            mavlink.MAVLINK_MSG_ID_MISSION_ACK: self._on_ack,
            mavlink.MAVLINK_MSG_ID_MISSION_CLEAR_ALL: self._on_clear_all,
        }

    # ------------------------------------------------------------------ queries

    def has_home(self, mission_type: MissionType) -> bool:
        return self.transfer.home_at_seq0 and mission_type is MissionType.MISSION

    def stored(self, mission_type: MissionType) -> tuple[MissionItem, ...]:
        """The stored plan without the home item."""
        mission_type = MissionType(mission_type)
        slots = self._stored[mission_type]
        return slots[1:] if self.has_home(mission_type) else slots

    def items(self, mission_type: MissionType) -> tuple[MissionItem, ...]:
        """The plan as a download returns it (ArduPilot: home at seq 0, nothing after a clear)."""
        mission_type = MissionType(mission_type)
        slots = self._stored[mission_type]
        if self.has_home(mission_type) and slots:
            return (self.home_item(), *slots[1:])
        return slots

    def home_item(self) -> MissionItem:
        home = self._home()
        return (home or _zero_home()).renumbered(0)

    def capacity(self, mission_type: MissionType) -> int:
        if self._booting(self.transfer.boot_no_space_s):
            return 0  # storage not ready yet: "Only 0 items are supported"
        if mission_type is MissionType.MISSION:
            return self.max_items
        return min(self.max_items, self.profile.plans[mission_type].capacity)

    def opaque_id(self, mission_type: MissionType) -> int:
        return self._ids[MissionType(mission_type)]

    def revision(self, mission_type: MissionType) -> int:
        """Increases each time the stored plan changes (once per transfer)."""
        return self._revision[MissionType(mission_type)]

    def upload_phase(self, mission_type: MissionType) -> UploadPhase:
        if MissionType(mission_type) in self._uploads:
            return UploadPhase.RECEIVING
        return UploadPhase.IDLE

    @property
    def receiving(self) -> bool:
        """Whether any upload is in progress."""
        return bool(self._uploads)

    def handles(self, msg: Any) -> bool:
        return msg.get_msgId() in self._handlers

    def next_deadline(self) -> float | None:
        deadlines = [u.deadline for u in self._uploads.values()]
        cancel = self.transfer.cancel_after_s
        if cancel is not None:
            deadlines += [u.last_item_s + cancel for u in self._uploads.values()]
        return min(deadlines) if deadlines else None

    def _plan(self, mission_type: MissionType) -> PlanPolicy:
        return self.profile.plans[mission_type]

    # ------------------------------------------------------------------ events

    def receive(self, msg: Any, src: Source, now: float) -> list[Outgoing]:
        handler = self._handlers.get(msg.get_msgId())
        if handler is None:
            return []
        return handler(msg, src, now)

    def poll(self, now: float) -> list[Outgoing]:
        out: list[Outgoing] = []
        cancel = self.transfer.cancel_after_s
        for mission_type, upload in list(self._uploads.items()):
            timed_out = cancel is not None and now >= upload.last_item_s + cancel
            if not timed_out and now < upload.deadline:
                continue
            if not timed_out and (upload.retries_left is None or upload.retries_left > 0):
                if upload.retries_left is not None:
                    upload.retries_left -= 1
                upload.deadline = now + self._item_timeout(upload)
                out.append(self._request(upload))
                continue
            log.info(
                "%s upload from %s timed out at item %d of %d",
                mission_type.name,
                upload.source.station,
                upload.expected,
                upload.count,
            )
            self._end_upload(upload)
            text = self._plan(mission_type).timeout_text
            if not text[0].isupper():
                text = f"{_plan_name(mission_type)} {text}"
            # the ACK goes out at once, the text after it (ArduPilot queues its texts)
            out.append(self._ack(upload.source, mavlink.MAV_MISSION_OPERATION_CANCELLED, mission_type))
            out.append(Outgoing(statustext(mavlink.MAV_SEVERITY_WARNING, text), upload.source.peer))
        for key, snap in list(self._snapshots.items()):
            if now >= snap.until:
                del self._snapshots[key]
        for mission_type, done in list(self._finished.items()):
            if now >= done.until:
                del self._finished[mission_type]
        return out

    def abort_transfers(self) -> None:
        """Forget every transfer in progress, without an answer (a reboot)."""
        for upload in list(self._uploads.values()):
            self._end_upload(upload)
        self._finished.clear()
        self._snapshots.clear()

    def clear(self, mission_type: MissionType) -> None:
        """Clear a plan directly (not through the protocol)."""
        self._commit(MissionType(mission_type), ())

    # ------------------------------------------------------------------ upload

    def _on_count(self, msg: Any, src: Source, now: float) -> list[Outgoing]:
        mission_type = mission_type_of(msg.mission_type)
        if mission_type is None:
            return [self._ack(src, mavlink.MAV_MISSION_UNSUPPORTED, msg.mission_type)]
        current = self._uploads.get(mission_type)
        if current is not None and current.source.station != src.station:
            return [self._ack(src, mavlink.MAV_MISSION_DENIED, mission_type)]
        count = int(msg.count)
        write_through = self._plan(mission_type).write_through
        if current is not None and current.count == count and current.expected > 0 and not write_through:
            # A late or duplicated copy of the COUNT that started this upload: items
            # are already flowing, so restarting would only throw them away.
            current.source = src
            return [self._request(current)]
        # The same station may start again; its half-finished upload is dropped.
        if current is not None:
            self._end_upload(current)
        self._finished.pop(mission_type, None)
        capacity = self.capacity(mission_type)
        if count > capacity:
            return [
                self._ack(src, mavlink.MAV_MISSION_NO_SPACE, mission_type),
                Outgoing(statustext(mavlink.MAV_SEVERITY_WARNING, f"Only {capacity} items are supported"), src.peer),
            ]
        upload = _Upload(src, mission_type, count, now + self.transfer.first_item_s, now, self.transfer.retries)
        if write_through:
            # MissionItemProtocol::truncate: the stored plan is cut to the new count at once.
            slots = self._stored[mission_type]
            if len(slots) > count:
                self._stored[mission_type] = slots[:count]
                upload.written = True
        if count == 0:
            if not write_through:
                self._commit(mission_type, ())
            self._uploads[mission_type] = upload
            return self._finish(upload, now)
        self._uploads[mission_type] = upload
        return [self._request(upload)]

    def _on_item_int(self, msg: Any, src: Source, now: float) -> list[Outgoing]:
        return self._on_item(MissionItem.from_message(msg), src, now)

    def _on_item_legacy(self, msg: Any, src: Source, now: float) -> list[Outgoing]:
        return self._on_item(item_from_legacy(msg, self.transfer.unscaled_legacy_commands), src, now)

    def _on_item(self, item: MissionItem, src: Source, now: float) -> list[Outgoing]:
        mission_type = mission_type_of(item.mission_type)
        if mission_type is None:
            return [self._ack(src, mavlink.MAV_MISSION_UNSUPPORTED, item.mission_type)]
        upload = self._uploads.get(mission_type)
        if upload is None:
            return self._late_item(item, mission_type, src)
        transfer = self.transfer
        if transfer.nack_wrong_seq:
            # MissionItemProtocol::handle_mission_item: the seq is checked before the sender, and
            # either refusal goes out on the uploader's link; the upload goes on.
            if item.seq != upload.expected:
                return [self._ack(src, mavlink.MAV_MISSION_INVALID_SEQUENCE, mission_type, peer=upload.source.peer)]
            if upload.source.station != src.station:
                return [self._ack(src, mavlink.MAV_MISSION_DENIED, mission_type, peer=upload.source.peer)]
        else:
            if upload.source.station != src.station:
                return [self._ack(src, mavlink.MAV_MISSION_DENIED, mission_type)]
            if item.seq < upload.expected:
                return []  # a duplicate; harmless
            if item.seq >= upload.count:
                self._end_upload(upload)
                return [self._ack(src, mavlink.MAV_MISSION_INVALID_SEQUENCE, mission_type)]
            if item.seq > upload.expected:
                # Out of sequence: drop it and ask again for the one we need.
                upload.deadline = now + self._item_timeout(upload)
                return [self._request(upload)]
        first_seq = self.profile.first_seq if mission_type is MissionType.MISSION else 0
        result, stored = self._check(item, mission_type, upload.count, first_seq)
        if result != ACCEPTED:
            self._end_upload(upload)
            log.info("%s item %d refused: %s", mission_type.name, item.seq, _result_name(result))
            return [self._ack(src, result, mission_type)]
        assert stored is not None
        if self._plan(mission_type).write_through:
            slots = self._stored[mission_type]
            self._stored[mission_type] = slots[: item.seq] + (stored,) + slots[item.seq + 1 :]
            upload.written = True
        else:
            upload.items.append(stored)
        upload.expected += 1
        upload.retries_left = transfer.retries
        upload.last_item_s = now
        upload.source = src  # replies follow the station if its address changed
        if upload.expected < upload.count:
            upload.deadline = now + self._item_timeout(upload)
            return [self._request(upload)]
        return self._finish(upload, now)

    def _check(self, item: MissionItem, mission_type: MissionType, count: int, first_seq: int) -> tuple[int, MissionItem | None]:
        storage = self._plan(mission_type).storage
        if storage is None:
            if self.has_home(mission_type) and item.seq == 0:
                return ACCEPTED, item
            result = check_item(item, mission_type, count, first_seq)
            return result, item if result == ACCEPTED else None
        stored = storage.store(item)
        if stored.result == ACCEPTED and item.command == mavlink.MAV_CMD_DO_JUMP:
            # MissionItemProtocol_Waypoints: the target must be an item of the new mission, not home
            target = int(item.param1) if math.isfinite(item.param1) else -1
            if not first_seq <= target < count:
                return mavlink.MAV_MISSION_ERROR, None
        return stored.result, stored.item

    def _finish(self, upload: _Upload, now: float) -> list[Outgoing]:
        mission_type = upload.mission_type
        del self._uploads[mission_type]
        plan = self._plan(mission_type)
        if plan.write_through:
            self._commit(mission_type, self._stored[mission_type])
        else:
            items = tuple(upload.items)
            result = check_plan(items[1:] if self.has_home(mission_type) else items, mission_type)
            if result == ACCEPTED and plan.storage is not None and not plan.storage.check_position:
                # AC_PolyFence::write_fence checks the positions of the whole plan: ERROR
                if any(not (-_LAT_LIMIT_E7 <= it.x <= _LAT_LIMIT_E7 and -_LON_LIMIT_E7 <= it.y <= _LON_LIMIT_E7) for it in items):
                    result = mavlink.MAV_MISSION_ERROR
            if result != ACCEPTED:
                log.info("%s upload refused: %s", mission_type.name, _result_name(result))
                return [self._ack(upload.source, result, mission_type)]
            self._commit(mission_type, items)
        ack = self._ack(upload.source, ACCEPTED, mission_type, self._ids[mission_type])
        if not self.transfer.nack_stray_item:
            self._finished[mission_type] = _FinishedUpload(upload.source.station, upload.count, ack.msg, now + FINAL_ACK_MEMORY_S)
        log.info("%s of %d items accepted", mission_type.name, upload.count)
        out = [ack]
        if plan.received_text:
            out.insert(0, Outgoing(statustext(mavlink.MAV_SEVERITY_INFO, plan.received_text), upload.source.peer))
        return out

    def _end_upload(self, upload: _Upload) -> None:
        """An upload that will not finish: what it wrote through stays (ArduPilot)."""
        self._uploads.pop(upload.mission_type, None)
        if upload.written:
            self._commit(upload.mission_type, self._stored[upload.mission_type])

    def _late_item(self, item: MissionItem, mission_type: MissionType, src: Source) -> list[Outgoing]:
        if self.transfer.nack_stray_item:
            return [self._ack(src, mavlink.MAV_MISSION_ERROR, mission_type)]
        done = self._finished.get(mission_type)
        if done is not None and done.station == src.station and item.seq == done.count - 1:
            # The station did not get our final ACK and sent its last item again.
            return [Outgoing(done.ack, src.peer)]
        log.debug("item %d of %s outside an upload, ignored", item.seq, mission_type.name)
        return []

    def _commit(self, mission_type: MissionType, items: tuple[MissionItem, ...]) -> None:
        self._stored[mission_type] = items
        self._ids[mission_type] = opaque_id(self.stored(mission_type)) if items else 0
        self._revision[mission_type] += 1

    def _item_timeout(self, upload: _Upload) -> float:
        return self.transfer.first_item_s if upload.expected == 0 else self.transfer.item_s

    def _request(self, upload: _Upload) -> Outgoing:
        src = upload.source
        cls = (
            mavlink.MAVLink_mission_request_message
            if self.transfer.request_msg == "MISSION_REQUEST"
            else mavlink.MAVLink_mission_request_int_message
        )
        return Outgoing(cls(src.sysid, src.compid, upload.expected, upload.mission_type), src.peer)

    def _ack(self, src: Source, result: int, mission_type: int, plan_id: int = 0, peer: Any = None) -> Outgoing:
        msg = MissionAckMessage(src.sysid, src.compid, result, int(mission_type), plan_id)
        return Outgoing(msg, src.peer if peer is None else peer)

    # ------------------------------------------------------------------ download

    def _denied_while_receiving(self, mission_type: MissionType, src: Source) -> list[Outgoing] | None:
        if not self.transfer.download_during_upload and mission_type in self._uploads:
            return [self._ack(src, mavlink.MAV_MISSION_DENIED, mission_type)]
        return None

    def _on_request_list(self, msg: Any, src: Source, now: float) -> list[Outgoing]:
        mission_type = mission_type_of(msg.mission_type)
        if mission_type is None:
            return [self._ack(src, mavlink.MAV_MISSION_UNSUPPORTED, msg.mission_type)]
        denied = self._denied_while_receiving(mission_type, src)
        if denied is not None:
            return denied
        items = self.items(mission_type)
        self._snapshots[(src.station, mission_type)] = _Snapshot(items, now + DOWNLOAD_IDLE_S)
        count = MissionCountMessage(src.sysid, src.compid, len(items), mission_type, self._ids[mission_type])
        return [Outgoing(count, src.peer)]

    def _on_request(self, msg: Any, src: Source, now: float) -> list[Outgoing]:
        mission_type = mission_type_of(msg.mission_type)
        if mission_type is None:
            return [self._ack(src, mavlink.MAV_MISSION_UNSUPPORTED, msg.mission_type)]
        denied = self._denied_while_receiving(mission_type, src)
        if denied is not None:
            return denied
        key = (src.station, mission_type)
        snap = self._snapshots.get(key)
        if snap is not None:
            items = snap.items
            self._snapshots[key] = _Snapshot(items, now + DOWNLOAD_IDLE_S)
        else:
            items = self.items(mission_type)
        seq = int(msg.seq)
        if self.has_home(mission_type) and seq == 0:
            item = self.home_item()  # home can always be read, even with no mission
        elif 0 <= seq < len(items):
            item = items[seq]
        else:
            out = []
            if self.transfer.past_end_count:
                count = MissionCountMessage(src.sysid, src.compid, len(items), mission_type, self._ids[mission_type])
                out.append(Outgoing(count, src.peer))
            return [*out, self._ack(src, self.transfer.past_end_result, mission_type)]
        legacy = msg.get_msgId() == mavlink.MAVLINK_MSG_ID_MISSION_REQUEST and self.transfer.legacy_download_items
        if legacy:
            return [Outgoing(legacy_item_message(item, src.sysid, src.compid, self.transfer.unscaled_legacy_commands), src.peer)]
        return [Outgoing(item_message(item, src.sysid, src.compid), src.peer)]

    def _on_ack(self, msg: Any, src: Source, now: float) -> list[Outgoing]:
        mission_type = mission_type_of(msg.mission_type)
        if mission_type is None:
            return []
        self._snapshots.pop((src.station, mission_type), None)
        upload = self._uploads.get(mission_type)
        if self.transfer.gcs_ack_cancels and upload is not None and upload.source.station == src.station and msg.type != ACCEPTED:
            log.info("%s upload cancelled by the ground station (%s)", mission_type.name, _result_name(msg.type))
            self._end_upload(upload)
        return []

    # ------------------------------------------------------------------ clear

    def _on_clear_all(self, msg: Any, src: Source, now: float) -> list[Outgoing]:
        if msg.mission_type == MISSION_TYPE_ALL and self.transfer.clear_all_types:
            types = list(MissionType)
        else:
            mission_type = mission_type_of(msg.mission_type)
            if mission_type is None:
                return [self._ack(src, mavlink.MAV_MISSION_UNSUPPORTED, msg.mission_type)]
            types = [mission_type]
        for mission_type in types:
            upload = self._uploads.get(mission_type)
            if upload is not None and upload.source.station != src.station:
                denied = self._ack(src, mavlink.MAV_MISSION_DENIED, msg.mission_type)
                if self.transfer.nack_wrong_seq:
                    # [SITL] ArduPilot 4.8 answers a second station with DENIED, then ERROR
                    return [denied, self._ack(src, mavlink.MAV_MISSION_ERROR, msg.mission_type)]
                return [denied]
        if MissionType.MISSION in types and self.has_home(MissionType.MISSION) and self._mission_running():
            # AP_Mission::clear refuses while the mission runs
            return [self._ack(src, mavlink.MAV_MISSION_ERROR, msg.mission_type)]
        for mission_type in types:
            self._uploads.pop(mission_type, None)
            self._commit(mission_type, ())
        return [self._ack(src, ACCEPTED, msg.mission_type)]


def _zero_home() -> MissionItem:
    # ArduPilot reports 0, 0, 0 before home is set.
    return MissionItem(0, mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 1, 0.0, 0.0, 0.0, 0.0, 0, 0, 0.0)


def _plan_name(mission_type: MissionType) -> str:
    return {MissionType.MISSION: "Mission", MissionType.FENCE: "Fence", MissionType.RALLY: "Rally"}[mission_type]


def _result_name(result: int) -> str:
    entry = mavlink.enums["MAV_MISSION_RESULT"].get(result)
    return entry.name if entry is not None else str(result)
