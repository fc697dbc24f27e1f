"""Vehicle side of the MAVLink mission protocol, for mission, fence and rally plans.

Theory of operation
-------------------
``MissionServer`` never touches a socket or a clock. The caller hands it each
decoded message with its ``Source`` and the current wall time (``receive``),
and asks it now and then for what time alone produces (``poll``); both return
the messages to send as ``Outgoing`` values.

Each plan type is stored separately, as an immutable tuple. An upload collects
items into a new list and only replaces the stored tuple on the final ACCEPTED,
so a failed, cancelled or timed-out upload leaves the previous plan exactly as
it was (the mission page's "mission update must be robust").

Upload, per plan type (one at a time, from one ground station):

    IDLE --MISSION_COUNT n>0--> RECEIVING: request seq 0
    RECEIVING --item seq==expected, valid--> request expected+1, or commit + ACCEPTED
    RECEIVING --item seq<expected--> nothing (a duplicate; the next request is out)
    RECEIVING --expected<seq<count--> drop it, request the expected one again
    RECEIVING --invalid item / seq>=count--> error ACK, IDLE (plan untouched)
    RECEIVING --no item before the timeout--> request again, at most `retries`
              times, then OPERATION_CANCELLED + STATUSTEXT, IDLE
    RECEIVING --MISSION_ACK (error) from the uploader--> IDLE (it cancelled)
    any other station's MISSION_COUNT or item while RECEIVING --> DENIED to it

Timeouts follow mavlink.io: 1500 ms for the first item, 250 ms once items flow,
5 retries. Downloads are stateless on our side apart from a snapshot taken at
MISSION_REQUEST_LIST, so that a concurrent upload from another station cannot
change the list under a download in progress.

ArduPilot flavour: seq 0 of the mission is home. An upload's seq 0 is
acknowledged and discarded, a download returns the current home there, and the
count includes it. PX4 flavour: seq 0 is an ordinary item.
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
from .items import MISSION_TYPE_ALL, Firmware, MissionItem, MissionType, Outgoing, Source, opaque_id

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


@dataclass(frozen=True)
class TransferTimeouts:
    """The vehicle's side of the mission page's timeouts (wall time)."""

    first_item_s: float = 1.5
    item_s: float = 0.25
    retries: int = 5
    # How long a download snapshot outlives the last request for it.
    download_idle_s: float = 10.0
    # How long a finished upload's final ACK is kept to answer a repeated last item
    # (the ground station re-sends it when that ACK was lost).
    final_ack_memory_s: float = 5.0


class UploadPhase(enum.Enum):
    IDLE = "idle"
    RECEIVING = "receiving"


@dataclass
class _Upload:
    source: Source
    mission_type: MissionType
    count: int
    deadline: float
    retries_left: int
    items: list[MissionItem] = field(default_factory=list)

    @property
    def expected(self) -> int:
        return len(self.items)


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


def item_from_legacy(msg: Any) -> MissionItem:
    """A float MISSION_ITEM as the MISSION_ITEM_INT it stands for."""
    frame = int(msg.frame)
    scale = 1e7 if frame in GLOBAL_FRAMES else 1.0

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


def statustext(severity: int, text: str) -> Any:
    return mavlink.MAVLink_statustext_message(severity, text.encode("ascii", "replace")[:50])


class MissionServer:
    """Stores mission, fence and rally plans and runs their transfers (sans-IO)."""

    def __init__(
        self,
        firmware: Firmware = Firmware.ARDUPILOT,
        max_items: int = 650,
        home: Callable[[], MissionItem] | None = None,
        timeouts: TransferTimeouts = TransferTimeouts(),
    ) -> None:
        self.firmware = Firmware(firmware)
        self.max_items = max_items
        self.timeouts = timeouts
        self._home = home or _zero_home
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
        return self.firmware is Firmware.ARDUPILOT and mission_type is MissionType.MISSION

    def stored(self, mission_type: MissionType) -> tuple[MissionItem, ...]:
        """The stored plan without the ArduPilot home item."""
        return self._stored[MissionType(mission_type)]

    def items(self, mission_type: MissionType) -> tuple[MissionItem, ...]:
        """The plan as a download returns it (ArduPilot: home at seq 0)."""
        mission_type = MissionType(mission_type)
        if self.has_home(mission_type):
            return (self._home().renumbered(0), *self._stored[mission_type])
        return self._stored[mission_type]

    def opaque_id(self, mission_type: MissionType) -> int:
        return self._ids[MissionType(mission_type)]

    def revision(self, mission_type: MissionType) -> int:
        """Increases each time the stored plan is replaced or cleared."""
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
        return min(deadlines) if deadlines else None

    # ------------------------------------------------------------------ events

    def receive(self, msg: Any, src: Source, now: float) -> list[Outgoing]:
        handler = self._handlers.get(msg.get_msgId())
        if handler is None:
            return []
        return handler(msg, src, now)

    def poll(self, now: float) -> list[Outgoing]:
        out: list[Outgoing] = []
        for mission_type, upload in list(self._uploads.items()):
            if now < upload.deadline:
                continue
            if upload.retries_left > 0:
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
            del self._uploads[mission_type]
            out.append(self._ack(upload.source, mavlink.MAV_MISSION_OPERATION_CANCELLED, mission_type))
            out.append(
                Outgoing(
                    statustext(
                        mavlink.MAV_SEVERITY_WARNING,
                        f"{_plan_name(mission_type)} upload timed out: cancelled",
                    )
                )
            )
        for key, snap in list(self._snapshots.items()):
            if now >= snap.until:
                del self._snapshots[key]
        for mission_type, done in list(self._finished.items()):
            if now >= done.until:
                del self._finished[mission_type]
        return out

    def abort_transfers(self) -> None:
        """Forget every transfer in progress, without an answer (a reboot)."""
        self._uploads.clear()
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
        if current is not None and current.count == count and current.expected > 0:
            # A late or duplicated copy of the COUNT that started this upload: items
            # are already flowing, so restarting would only throw them away.
            current.source = src
            return [self._request(current)]
        # The same station may start again; its half-finished upload is dropped.
        self._uploads.pop(mission_type, None)
        self._finished.pop(mission_type, None)
        if count > self.max_items:
            return [
                self._ack(src, mavlink.MAV_MISSION_NO_SPACE, mission_type),
                Outgoing(statustext(mavlink.MAV_SEVERITY_WARNING, f"Only {self.max_items} items are supported"), src.peer),
            ]
        if count == 0:
            # An empty upload is a clear (ArduPilot keeps its home at seq 0).
            self._commit(mission_type, ())
            return [self._ack(src, ACCEPTED, mission_type)]
        upload = _Upload(src, mission_type, count, now + self.timeouts.first_item_s, self.timeouts.retries)
        self._uploads[mission_type] = upload
        return [self._request(upload)]

    def _on_item_int(self, msg: Any, src: Source, now: float) -> list[Outgoing]:
        return self._on_item(MissionItem.from_message(msg), src, now)

    def _on_item_legacy(self, msg: Any, src: Source, now: float) -> list[Outgoing]:
        return self._on_item(item_from_legacy(msg), src, now)

    def _on_item(self, item: MissionItem, src: Source, now: float) -> list[Outgoing]:
        mission_type = mission_type_of(item.mission_type)
        if mission_type is None:
            return [self._ack(src, mavlink.MAV_MISSION_UNSUPPORTED, item.mission_type)]
        upload = self._uploads.get(mission_type)
        if upload is None:
            return self._late_item(item, mission_type, src)
        if upload.source.station != src.station:
            return [self._ack(src, mavlink.MAV_MISSION_DENIED, mission_type)]
        if item.seq < upload.expected:
            return []  # a duplicate; harmless
        if item.seq >= upload.count:
            del self._uploads[mission_type]
            return [self._ack(src, mavlink.MAV_MISSION_INVALID_SEQUENCE, mission_type)]
        if item.seq > upload.expected:
            # Out of sequence: drop it and ask again for the one we need.
            upload.deadline = now + self._item_timeout(upload)
            return [self._request(upload)]
        if self.has_home(mission_type) and item.seq == 0:
            item = self._home().renumbered(0)  # whatever comes as seq 0 is replaced by home
        else:
            first_seq = 1 if self.has_home(mission_type) else 0
            result = check_item(item, mission_type, upload.count, first_seq)
            if result != ACCEPTED:
                del self._uploads[mission_type]
                log.info("%s item %d refused: %s", mission_type.name, item.seq, _result_name(result))
                return [self._ack(src, result, mission_type)]
        upload.items.append(item)
        upload.retries_left = self.timeouts.retries
        upload.source = src  # replies follow the station if its address changed
        if upload.expected < upload.count:
            upload.deadline = now + self._item_timeout(upload)
            return [self._request(upload)]
        return self._finish(upload, now)

    def _finish(self, upload: _Upload, now: float) -> list[Outgoing]:
        mission_type = upload.mission_type
        del self._uploads[mission_type]
        items = tuple(upload.items)
        if self.has_home(mission_type):
            items = items[1:]
        result = check_plan(items, mission_type)
        if result != ACCEPTED:
            log.info("%s upload refused: %s", mission_type.name, _result_name(result))
            return [self._ack(upload.source, result, mission_type)]
        self._commit(mission_type, items)
        ack = self._ack(upload.source, ACCEPTED, mission_type, self._ids[mission_type])
        self._finished[mission_type] = _FinishedUpload(
            upload.source.station, upload.count, ack.msg, now + self.timeouts.final_ack_memory_s
        )
        log.info("%s of %d items accepted", mission_type.name, upload.count)
        return [ack]

    def _late_item(self, item: MissionItem, mission_type: MissionType, src: Source) -> list[Outgoing]:
        done = self._finished.get(mission_type)
        if done is not None and done.station == src.station and item.seq == done.count - 1:
            # The station did not get our final ACK and sent its last item again.
            return [Outgoing(done.ack, src.peer)]
        log.debug("item %d of %s outside an upload, ignored", item.seq, mission_type.name)
        return []

    def _commit(self, mission_type: MissionType, items: tuple[MissionItem, ...]) -> None:
        self._stored[mission_type] = items
        self._ids[mission_type] = opaque_id(items)
        self._revision[mission_type] += 1

    def _item_timeout(self, upload: _Upload) -> float:
        return self.timeouts.first_item_s if upload.expected == 0 else self.timeouts.item_s

    def _request(self, upload: _Upload) -> Outgoing:
        src = upload.source
        msg = mavlink.MAVLink_mission_request_int_message(src.sysid, src.compid, upload.expected, upload.mission_type)
        return Outgoing(msg, src.peer)

    def _ack(self, src: Source, result: int, mission_type: int, plan_id: int = 0) -> Outgoing:
        return Outgoing(MissionAckMessage(src.sysid, src.compid, result, int(mission_type), plan_id), src.peer)

    # ------------------------------------------------------------------ download

    def _on_request_list(self, msg: Any, src: Source, now: float) -> list[Outgoing]:
        mission_type = mission_type_of(msg.mission_type)
        if mission_type is None:
            return [self._ack(src, mavlink.MAV_MISSION_UNSUPPORTED, msg.mission_type)]
        items = self.items(mission_type)
        self._snapshots[(src.station, mission_type)] = _Snapshot(items, now + self.timeouts.download_idle_s)
        count = MissionCountMessage(src.sysid, src.compid, len(items), mission_type, self._ids[mission_type])
        return [Outgoing(count, src.peer)]

    def _on_request(self, msg: Any, src: Source, now: float) -> list[Outgoing]:
        # MISSION_REQUEST (deprecated) is answered like MISSION_REQUEST_INT, with
        # MISSION_ITEM_INT, as the mission page says.
        mission_type = mission_type_of(msg.mission_type)
        if mission_type is None:
            return [self._ack(src, mavlink.MAV_MISSION_UNSUPPORTED, msg.mission_type)]
        key = (src.station, mission_type)
        snap = self._snapshots.get(key)
        if snap is not None:
            items = snap.items
            self._snapshots[key] = _Snapshot(items, now + self.timeouts.download_idle_s)
        else:
            items = self.items(mission_type)
        seq = int(msg.seq)
        if not 0 <= seq < len(items):
            return [self._ack(src, mavlink.MAV_MISSION_INVALID_SEQUENCE, mission_type)]
        return [Outgoing(item_message(items[seq], src.sysid, src.compid), src.peer)]

    def _on_ack(self, msg: Any, src: Source, now: float) -> list[Outgoing]:
        mission_type = mission_type_of(msg.mission_type)
        if mission_type is None:
            return []
        self._snapshots.pop((src.station, mission_type), None)
        upload = self._uploads.get(mission_type)
        if upload is not None and upload.source.station == src.station and msg.type != ACCEPTED:
            log.info("%s upload cancelled by the ground station (%s)", mission_type.name, _result_name(msg.type))
            del self._uploads[mission_type]
        return []

    # ------------------------------------------------------------------ clear

    def _on_clear_all(self, msg: Any, src: Source, now: float) -> list[Outgoing]:
        if msg.mission_type == MISSION_TYPE_ALL:
            types = list(MissionType)
        else:
            mission_type = mission_type_of(msg.mission_type)
            if mission_type is None:
                return [self._ack(src, mavlink.MAV_MISSION_UNSUPPORTED, msg.mission_type)]
            types = [mission_type]
        for mission_type in types:
            upload = self._uploads.get(mission_type)
            if upload is not None and upload.source.station != src.station:
                return [self._ack(src, mavlink.MAV_MISSION_DENIED, msg.mission_type)]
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
