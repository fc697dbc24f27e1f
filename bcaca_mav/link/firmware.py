"""What each autopilot keeps of a mission item: one profile per firmware, for read-back.

An autopilot does not store MISSION_ITEM_INT as it arrives. ArduPilot converts
each item into its own packed command (AP_Mission::mavlink_int_to_mission_cmd)
and gives back what that holds (AP_Mission::mission_cmd_to_mavlink_int):
whole numbers where it keeps a uint16 or a byte, a sign where it keeps a
direction, nothing where it keeps nothing. A read-back that compared the item
as sent would call every ArduPilot upload corrupt; one that skipped what it
could not predict would miss a corrupted field the vehicle does keep.

So a profile predicts, for every field of every command, what the vehicle will
give back (:meth:`FirmwareProfile.stored`); the read-back must equal that
exactly, and a field the firmware drops or rounds is not an error but a note
the user reads once ("ArduCopter ignores the acceptance radius of
NAV_WAYPOINT; WPNAV_RADIUS applies").

The tables below are the data. Each row says where it comes from: "AP_Mission"
(the two functions named above, libraries/AP_Mission/AP_Mission.cpp),
"AP fence" / "AP rally" (libraries/GCS_MAVLink/MissionItemProtocol_Fence.cpp,
MissionItemProtocol_Rally.cpp), "SITL" (ArduCopter 4.8.0-dev, every copter row
uploaded and read back, tests/sitl/test_sitl_missions.py), "PEERS" (observations
in shared/PEERS.md: PX4 SITL, ArduPlane). ArduPlane differs from ArduCopter in
one row, NAV_WAYPOINT, by an APM_BUILD_TYPE(ArduPlane) branch in AP_Mission.

Commands a profile does not list are compared field by field as sent (frames
up to their *_INT twin): an ArduPilot vehicle rejects them anyway (UNSUPPORTED),
and another firmware is assumed to keep what it accepts.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace

import numpy as np

from bcaca_mav.mission.items import MissionItem, MissionType

# -- how a firmware packs one number ------------------------------------------


def f32(value: float) -> float:
    """The float32 the wire carries."""
    try:
        return struct.unpack("<f", struct.pack("<f", value))[0]
    except OverflowError:
        return math.copysign(math.inf, value)


def _int(value: float) -> int:
    """C's float -> int conversion (toward zero); NaN and infinities as 0 (ArduPilot
    refuses those where they matter: INVALID_PARAMn)."""
    value = f32(value)
    return math.trunc(value) if math.isfinite(value) else 0


def _wrap(value: int, bits: int, signed: bool) -> int:
    value &= (1 << bits) - 1
    return value - (1 << bits) if signed and value >= 1 << (bits - 1) else value


@dataclass(frozen=True)
class Keep:
    """A field the firmware keeps: ``store`` maps the value sent to the value read back;
    ``what`` names the packing when it loses something ("whole numbers");
    ``tolerance`` allows the float error of a unit conversion on the vehicle."""

    store: Callable[[float], float]
    what: str = ""
    tolerance: float = 0.0
    # A value as read back, as it must be sent again to be kept the same (None: as it is).
    resend: Callable[[float], float] | None = None


#: Kept as the float32 it was sent as.
F32 = Keep(f32)
#: uint16 (AP_Mission's p1): whole numbers, toward zero.
WHOLE = Keep(lambda v: float(_wrap(_int(v), 16, False)), "whole numbers")
#: uint8 / int8 fields of a packed command.
U8 = Keep(lambda v: float(_wrap(_int(v), 8, False)), "whole numbers 0-255")
I8 = Keep(lambda v: float(_wrap(_int(v), 8, True)), "whole numbers -128..127")
U16 = Keep(lambda v: float(_wrap(_int(v), 16, False)), "whole numbers 0-65535")
I16 = Keep(lambda v: float(_wrap(_int(v), 16, True)), "whole numbers -32768..32767")
#: p1's low byte (LOITER_TURNS' turns).
LOW_BYTE = Keep(lambda v: float(_int(v) & 0xFF), "whole numbers 0-255")
#: A radius kept as its whole absolute value and a direction flag (loiter_ccw).
SIGNED_RADIUS = Keep(
    lambda v: math.copysign(float(_wrap(_int(abs(v)), 16, False)), -1.0 if f32(v) < 0 else 1.0) + 0.0,
    "a whole number of metres with a direction",
)
#: LOITER_TURNS: the radius in p1's high byte.
SIGNED_BYTE_RADIUS = Keep(
    lambda v: (-1.0 if f32(v) < 0 else 1.0) * float(_int(abs(v)) & 0xFF) + 0.0, "a whole number of metres 0-255 with a direction"
)
#: A direction flag: negative -> -1, anything else (0 too) -> 1.
DIRECTION = Keep(lambda v: -1.0 if f32(v) < 0 else 1.0, "a direction (-1 or 1)")
#: A flag: > 0 -> 1, else 0.
FLAG = Keep(lambda v: 1.0 if f32(v) > 0 else 0.0, "a flag (0 or 1)")
#: ArduPlane's NAV_WAYPOINT radii: a byte each, values above 255 held at 255.
U8_CLAMP = Keep(lambda v: float(min(0xFF, _wrap(_int(v), 16, False))), "whole metres 0-255")
#: PX4 keeps yaw in radians: the degrees come back within float error.
YAW_RAD = Keep(f32, tolerance=1e-3)
#: A field the firmware does not keep: it reads back as 0.
DROP = None

Packing = Keep | None


@dataclass(frozen=True)
class Command:
    """One row: how a firmware stores one MAV_CMD."""

    name: str
    params: tuple[Packing, Packing, Packing, Packing]
    location: bool = True  # x, y, z (and the frame) are kept
    # The params' names, "|"-separated (blank: "paramN"), and for a dropped one what
    # the vehicle uses instead.
    names: str = "|||"
    instead: Mapping[int, str] = field(default_factory=dict)
    source: str = ""

    def param_name(self, k: int) -> str:
        return self.names.split("|")[k - 1] or f"param{k}"


@dataclass(frozen=True)
class TypeRules:
    """What one mission type keeps besides the per-command rows."""

    frames: Mapping[int, int]  # frame sent -> frame read back (unlisted: as sent)
    z: Keep | None  # altitude of a positional item; None: dropped (reads 0)
    autocontinue: bool | None  # what it always reads back; None: as sent
    commands: Mapping[int, Command]
    fixed_frame: int | None = None  # every item reads back in this frame
    atomic: bool = False  # a failed upload leaves the previous items whole


@dataclass(frozen=True)
class Note:
    """A field the firmware drops or packs, said once per (command, field)."""

    command: int
    field: str
    text: str


@dataclass(frozen=True)
class Stored:
    """What a firmware makes of one item: ``item`` as it reads back, ``dropped`` the
    fields it does not keep (not compared), ``notes`` what it drops or packs."""

    item: MissionItem
    dropped: frozenset[str] = frozenset()
    notes: tuple[Note, ...] = ()


@dataclass(frozen=True)
class TransferTiming:
    """What a firmware's side of the mission protocol tolerates, for the bridge's default
    timing (bcaca_mav.link.transfer, "fast recovery"):

    ``adaptive``: resends after the measured round trip instead of the spec's fixed
    waits (an early resend of MISSION_COUNT, MISSION_REQUEST_LIST or an item is harmless:
    the vehicle asks for item 0 again, counts again, drops or NACKs the copy).
    ``send_ahead``: a resend may carry the items behind the one asked for; the vehicle
    takes them in order and drops or NACKs (non-terminally) what it did not expect.
    ``fills_opaque_id``: MISSION_COUNT / MISSION_ACK carry a non-zero plan id, so that a
    plan read or uploaded before is known without reading it again.
    A vehicle that rejects uploads under send-ahead is detected and given the spec's
    timing for the rest of the session (MissionRaw)."""

    adaptive: bool = False
    send_ahead: bool = False
    fills_opaque_id: bool = False
    source: str = ""


#: The spec's fixed timeouts, items only as asked for: a vehicle nothing is known about.
SPEC_TIMING = TransferTiming(source="mavlink.io mission protocol")


@dataclass(frozen=True)
class FirmwareProfile:
    """What one firmware keeps, per mission type. ``home_at_seq0``: mission item 0 is
    the vehicle's home, whatever was uploaded there. ``transfer``: how the firmware
    takes the bridge's default timing (TransferTiming)."""

    name: str
    home_at_seq0: bool
    types: Mapping[MissionType, TypeRules]
    transfer: TransferTiming = SPEC_TIMING

    def atomic(self, mission_type: MissionType) -> bool:
        return self.types[MissionType(mission_type)].atomic

    def stored(self, mission_type: MissionType, item: MissionItem) -> Stored:
        """The item as this firmware will give it back, the fields it drops (they read
        back as 0, or as its own constant), and notes on what it drops or packs."""
        rules = self.types[MissionType(mission_type)]
        row = rules.commands.get(item.command)
        frame = rules.frames.get(item.frame, item.frame)
        if rules.fixed_frame is not None:
            frame = rules.fixed_frame
        if row is None:  # not in the table: kept as sent
            return Stored(replace(item, frame=frame, current=False))
        notes: list[Note] = []
        dropped: set[str] = set()
        params = []
        for k, (packing, sent) in enumerate(zip(row.params, (item.param1, item.param2, item.param3, item.param4)), start=1):
            got = 0.0 if packing is DROP else packing.store(sent)
            params.append(got)
            if packing is DROP:
                dropped.add(f"param{k}")
            if _same(got, sent, 0.0 if packing is None else packing.tolerance):
                continue
            if packing is DROP:
                instead = row.instead.get(k)
                text = f"{self.name} ignores the {row.param_name(k)} of {row.name}" + (f"; {instead} applies" if instead else "")
            else:
                text = f"{self.name} keeps the {row.param_name(k)} of {row.name} as {packing.what}"
            notes.append(Note(item.command, f"param{k}", text))
        x, y, z = item.x, item.y, item.z
        if not row.location:
            frame = 0
            dropped |= {"frame", "x", "y", "z"}
            if (x, y, z) != (0, 0, 0.0):
                notes.append(Note(item.command, "x/y/z", f"{self.name} ignores the position of {row.name}"))
            x, y, z = 0, 0, 0.0
        elif rules.z is None:
            dropped.add("z")
            if z != 0:
                notes.append(Note(item.command, "z", f"{self.name} ignores the altitude of {row.name}"))
            z = 0.0
        else:
            packed = rules.z.store(z)
            if math.isfinite(z) and abs(packed - f32(z)) > 1e-4:  # more than float error: a sub-unit part lost
                notes.append(Note(item.command, "z", f"{self.name} keeps altitudes as {rules.z.what}"))
            z = packed
        autocontinue = item.autocontinue
        if rules.autocontinue is not None:
            dropped.add("autocontinue")
            if mission_type is MissionType.MISSION and bool(item.autocontinue) != rules.autocontinue:
                notes.append(
                    Note(item.command, "autocontinue", f"{self.name} ignores autocontinue; every mission item continues")
                )
            autocontinue = rules.autocontinue
        out = MissionItem(
            command=item.command,
            frame=frame,
            param1=params[0],
            param2=params[1],
            param3=params[2],
            param4=params[3],
            x=x,
            y=y,
            z=z,
            autocontinue=autocontinue,
            current=False,
        )
        return Stored(out, frozenset(dropped), tuple(notes))

    def sendable(self, mission_type: MissionType, item: MissionItem) -> MissionItem:
        """The item with every field this firmware keeps as it keeps it, in a form that
        it keeps unchanged when sent again (to restore a plan read back from it, or to
        make a plan whose read-back is predictable); dropped fields as they are."""
        stored = self.stored(mission_type, item)
        kept = {f"param{k}": getattr(stored.item, f"param{k}") for k in (1, 2, 3, 4) if f"param{k}" not in stored.dropped}
        z_rule = self.types[MissionType(mission_type)].z
        if "z" not in stored.dropped and z_rule is not None and z_rule.resend is not None:
            kept["z"] = z_rule.resend(item.z)
        return replace(item, **kept)

    def z_tolerance(self, mission_type: MissionType) -> float:
        """How far a read-back altitude may be from the prediction (within what is kept)."""
        z = self.types[MissionType(mission_type)].z
        return 0.0 if z is None else z.tolerance

    def tolerance(self, mission_type: MissionType, command: int, k: int) -> float:
        """The float error allowed on param ``k`` (1-4) of a kept field."""
        row = self.types[MissionType(mission_type)].commands.get(command)
        packing = None if row is None else row.params[k - 1]
        return 0.0 if packing is None else packing.tolerance


def _same(a: float, b: float, tolerance: float = 0.0) -> bool:
    a, b = f32(a), f32(b)
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return a == b or abs(a - b) <= tolerance


# -- ArduPilot -------------------------------------------------------------------

#: Altitude: AP_Mission keeps Location.alt, int32 centimetres (packet.z * 100.0f, truncated), and
#: gives back alt * 0.01f (SITL: 15.345 -> 15.339999, not 15.340000, the quotient by 100).
CENTIMETRES = Keep(
    lambda z: float(np.float32(_int(f32(z) * f32(100.0))) * np.float32(0.01)) if math.isfinite(z) else z,
    "whole centimetres",
    # Anything within the kept centimetre is the same altitude: older builds give back
    # alt / 100.0f, and a vehicle that keeps the float is not wrong.
    tolerance=0.0099,
    # Sent again as read back, 15.34 (1534 * 0.01f = 15.339999) would be kept as 15.33:
    # the middle of its centimetre truncates back to it.
    resend=lambda z: (round(z * 100) + math.copysign(0.5, z)) / 100 if math.isfinite(z) else z,
)
#: Rally points keep RallyLocation.alt, int16 metres (AP rally; SITL: 15.75 -> 15, -3.5 -> -3).
WHOLE_METRES = Keep(
    lambda z: float(_int(z)),
    "whole metres",
    tolerance=0.99,
    resend=lambda z: round(z) + math.copysign(0.5, z) if math.isfinite(z) else z,
)

# The *_INT frames come back as their float twins, MAV_FRAME_MISSION as GLOBAL:
# mission_cmd_to_mavlink_int writes GLOBAL or GLOBAL_RELATIVE_ALT from
# Location.relative_alt (and TERRAIN from terrain_alt); SITL: 6 -> 3, 5 -> 0, 11 -> 10, 2 -> 0.
_AP_FRAMES = {5: 0, 6: 3, 11: 10, 2: 0}

_WP = "hold time|acceptance radius|pass radius|yaw"
_SRC_M = "AP_Mission; SITL"


def _ap_cmd(
    name: str,
    params,
    *,
    location: bool = True,
    names="|||",
    instead=None,
    source: str = _SRC_M,
) -> Command:
    return Command(name, params, location, names, instead or {}, source)


_NONE4 = (DROP, DROP, DROP, DROP)
_WP_INSTEAD = {2: "WPNAV_RADIUS", 3: "WPNAV_RADIUS", 4: "WP_YAW_BEHAVIOR"}

#: ArduCopter (and Rover, Sub: the non-plane branch of AP_Mission), MAV_MISSION_TYPE_MISSION.
ARDUCOPTER_MISSION: dict[int, Command] = {
    16: _ap_cmd("NAV_WAYPOINT", (WHOLE, DROP, DROP, DROP), names=_WP, instead=_WP_INSTEAD),
    17: _ap_cmd("NAV_LOITER_UNLIM", (DROP, DROP, SIGNED_RADIUS, DROP), names="||loiter radius|yaw"),
    18: _ap_cmd(
        "NAV_LOITER_TURNS",
        (LOW_BYTE, DROP, SIGNED_BYTE_RADIUS, FLAG),
        names="turns|heading required|loiter radius|exit crosstrack",
    ),
    19: _ap_cmd("NAV_LOITER_TIME", (WHOLE, DROP, DIRECTION, FLAG), names="time|heading required|loiter radius|exit crosstrack"),
    20: _ap_cmd("NAV_RETURN_TO_LAUNCH", _NONE4, location=False),
    21: _ap_cmd("NAV_LAND", (WHOLE, DROP, DROP, DIRECTION), names="abort altitude|land mode||yaw"),
    22: _ap_cmd("NAV_TAKEOFF", (WHOLE, DROP, DROP, DROP), names="minimum pitch|||yaw"),
    30: _ap_cmd("NAV_CONTINUE_AND_CHANGE_ALT", (WHOLE, DROP, DROP, DROP), names="climb or descend|||"),
    31: _ap_cmd("NAV_LOITER_TO_ALT", (DROP, SIGNED_RADIUS, DROP, FLAG), names="heading required|radius||exit crosstrack"),
    82: _ap_cmd("NAV_SPLINE_WAYPOINT", (WHOLE, DROP, DROP, DROP), names=_WP),
    84: _ap_cmd("NAV_VTOL_TAKEOFF", _NONE4, names="|transition heading||yaw"),
    85: _ap_cmd("NAV_VTOL_LAND", (WHOLE, DROP, DROP, DROP), names="land options||approach altitude|yaw"),
    92: _ap_cmd("NAV_GUIDED_ENABLE", (WHOLE, DROP, DROP, DROP), names="enable|||"),
    93: _ap_cmd("NAV_DELAY", (F32, I8, I8, I8), location=False, names="delay|hour|minute|second"),
    112: _ap_cmd("CONDITION_DELAY", (F32, DROP, DROP, DROP), location=False, names="delay|||"),
    114: _ap_cmd("CONDITION_DISTANCE", (F32, DROP, DROP, DROP), location=False, names="distance|||"),
    115: _ap_cmd("CONDITION_YAW", (F32, F32, I8, U8), location=False, names="angle|angular speed|direction|relative"),
    177: _ap_cmd("DO_JUMP", (U16, I16, DROP, DROP), location=False, names="target|repeat count||", source="AP_Mission"),
    178: _ap_cmd("DO_CHANGE_SPEED", (U8, F32, F32, DROP), location=False, names="speed type|speed|throttle|"),
    179: _ap_cmd("DO_SET_HOME", (WHOLE, DROP, DROP, DROP), names="use current|||yaw"),
    181: _ap_cmd("DO_SET_RELAY", (U8, U8, DROP, DROP), location=False, names="instance|setting||"),
    183: _ap_cmd("DO_SET_SERVO", (U8, U16, DROP, DROP), location=False, names="instance|PWM||"),
    189: _ap_cmd("DO_LAND_START", _NONE4),
    195: _ap_cmd("DO_SET_ROI_LOCATION", (WHOLE, DROP, DROP, DROP), names="gimbal device|||"),
    197: _ap_cmd("DO_SET_ROI_NONE", (WHOLE, DROP, DROP, DROP), location=False, names="gimbal device|||"),
    201: _ap_cmd("DO_SET_ROI", (WHOLE, DROP, DROP, DROP), names="ROI mode|WP index|ROI index|"),
    206: _ap_cmd("DO_SET_CAM_TRIGG_DIST", (F32, DROP, U8, DROP), location=False, names="distance|shutter|trigger|"),
    207: _ap_cmd("DO_FENCE_ENABLE", (WHOLE, DROP, DROP, DROP), location=False, names="enable|||"),
    211: _ap_cmd("DO_GRIPPER", (U8, U8, DROP, DROP), location=False, names="instance|action||"),
    2000: _ap_cmd(
        "IMAGE_START_CAPTURE",
        (U8, F32, U16, U16),
        location=False,
        names="instance|interval|total images|sequence number",
        source="SITL",
    ),
    42600: _ap_cmd("DO_WINCH", (U8, U8, F32, F32), location=False, names="instance|action|length|rate"),
}

#: ArduPlane: NAV_WAYPOINT keeps the acceptance and pass radii (a byte each) instead of
#: the hold time (AP_Mission's APM_BUILD_TYPE(ArduPlane) branch; PEERS: [3, 30, 0, 45] -> [0, 30, 0, 0]).
ARDUPLANE_MISSION: dict[int, Command] = {
    **ARDUCOPTER_MISSION,
    16: _ap_cmd(
        "NAV_WAYPOINT",
        (DROP, U8_CLAMP, U8_CLAMP, DROP),
        names=_WP,
        instead={4: "the course to the next waypoint"},
        source="AP_Mission; PEERS",
    ),
}

_FENCE_NAMES = "vertex count|||"
_CIRCLE_NAMES = "radius|||"
#: AC_PolyFence items: lat/lng and param1 (vertex count as a byte, or radius as a float);
#: read back in frame 0 with z 0 and autocontinue 0 (AP fence; SITL).
ARDUPILOT_FENCE: dict[int, Command] = {
    5000: _ap_cmd("NAV_FENCE_RETURN_POINT", _NONE4, source="AP fence; SITL"),
    5001: _ap_cmd("NAV_FENCE_POLYGON_VERTEX_INCLUSION", (U8, DROP, DROP, DROP), names=_FENCE_NAMES, source="AP fence; SITL"),
    5002: _ap_cmd("NAV_FENCE_POLYGON_VERTEX_EXCLUSION", (U8, DROP, DROP, DROP), names=_FENCE_NAMES, source="AP fence; SITL"),
    5003: _ap_cmd("NAV_FENCE_CIRCLE_INCLUSION", (F32, DROP, DROP, DROP), names=_CIRCLE_NAMES, source="AP fence; SITL"),
    5004: _ap_cmd("NAV_FENCE_CIRCLE_EXCLUSION", (F32, DROP, DROP, DROP), names=_CIRCLE_NAMES, source="AP fence; SITL"),
}
#: RallyLocation: lat/lng and whole metres; no params; autocontinue 0 (AP rally; SITL).
ARDUPILOT_RALLY: dict[int, Command] = {
    5100: _ap_cmd("NAV_RALLY_POINT", _NONE4, source="AP rally; SITL"),
}


#: ArduPilot (MissionItemProtocol::handle_mission_item): an item with another seq than
#: the one it asked for gets MISSION_ACK INVALID_SEQUENCE and the upload goes on; a
#: repeated MISSION_COUNT restarts the upload from item 0. Fast timing and send-ahead
#: verified through the lossy relay on ArduCopter and ArduPlane SITL 4.8.0-dev
#: (bench/soak.py --sitl). No opaque id: MISSION_COUNT, MISSION_ACK and MISSION_CURRENT
#: arrive trimmed before it (SITL 4.8.0-dev, both vehicles).
ARDUPILOT_TIMING = TransferTiming(
    adaptive=True, send_ahead=True, fills_opaque_id=False, source="MissionItemProtocol; SITL through the relay"
)


def _ardupilot(name: str, mission: Mapping[int, Command]) -> FirmwareProfile:
    return FirmwareProfile(
        name=name,
        transfer=ARDUPILOT_TIMING,
        home_at_seq0=True,
        types={
            # Written through as items arrive (AP_Mission::replace_cmd/add_cmd after
            # truncate to the new count): a failed upload leaves a mix (PEERS, SITL).
            MissionType.MISSION: TypeRules(_AP_FRAMES, CENTIMETRES, True, mission),
            # Collected in _new_items and written on completion (MissionItemProtocol_Fence::complete).
            MissionType.FENCE: TypeRules({}, None, False, ARDUPILOT_FENCE, fixed_frame=0, atomic=True),
            # Truncated to the new count, then replaced item by item (MissionItemProtocol_Rally).
            MissionType.RALLY: TypeRules({5: 0, 6: 3}, WHOLE_METRES, False, ARDUPILOT_RALLY),
        },
    )


ARDUCOPTER = _ardupilot("ArduCopter", ARDUCOPTER_MISSION)
ARDUPLANE = _ardupilot("ArduPlane", ARDUPLANE_MISSION)

# -- PX4 ---------------------------------------------------------------------------

#: PX4 keeps items as sent, except the NAV_WAYPOINT yaw it stores in radians
#: (PEERS: 225.0 -> 224.99998474). Uploads are atomic (a new plan replaces the
#: old one only once complete); the bridge still reads back after a failure.
PX4_MISSION: dict[int, Command] = {
    16: Command("NAV_WAYPOINT", (F32, F32, F32, YAW_RAD), names=_WP, source="PEERS"),
}
#: PX4 (mavlink_mission.cpp) drops an item it did not ask for and asks again for the one
#: it wants; it fills opaque_id (v1.15: MISSION_COUNT, MISSION_ACK, MISSION_CURRENT's
#: mission_id/fence_id/rally_points_id). Checked here on the bundled simulator's PX4
#: flavour only (no PX4 SITL on this machine): the fallback covers a vehicle that differs.
PX4_TIMING = TransferTiming(adaptive=True, send_ahead=True, fills_opaque_id=True, source="PX4 flavour of bcaca-sim")
PX4 = FirmwareProfile(
    name="PX4",
    transfer=PX4_TIMING,
    home_at_seq0=False,
    types={mt: TypeRules({}, F32, None, PX4_MISSION if mt is MissionType.MISSION else {}, atomic=True) for mt in MissionType},
)

#: Anything else: kept as sent, nothing assumed about atomicity.
GENERIC = FirmwareProfile(name="the vehicle", home_at_seq0=False, types={mt: TypeRules({}, F32, None, {}) for mt in MissionType})

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12
#: HEARTBEAT types an ArduPlane build reports (fixed wing; QuadPlane's VTOL types).
PLANE_TYPES = frozenset({1, 19, 20, 21, 22, 23, 24, 25})


def profile_for(autopilot: int, vehicle_type: int) -> FirmwareProfile:
    """The profile for a vehicle's HEARTBEAT (autopilot, type)."""
    if autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA:
        return ARDUPLANE if vehicle_type in PLANE_TYPES else ARDUCOPTER
    if autopilot == MAV_AUTOPILOT_PX4:
        return PX4
    return GENERIC


def profile_for_vehicle(firmware: str, vehicle_type: str) -> FirmwareProfile:
    """The profile for a mission file's vehicle section (firmware "ardupilot"/"px4",
    vehicle_type "copter"/"plane"/...)."""
    if firmware == "ardupilot":
        return ARDUPLANE if vehicle_type == "plane" else ARDUCOPTER
    return PX4 if firmware == "px4" else GENERIC
