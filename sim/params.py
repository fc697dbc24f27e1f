"""The vehicle's parameters: the store, and the MAVLink parameter protocol (sans-IO).

Theory of operation
-------------------
A firmware profile lists its parameters (``ParamSpec``: name, MAV_PARAM_TYPE,
unit, default, documented range) and how it answers the protocol
(``ParamPolicy``). ``ParamServer`` holds one vehicle's values, starting from the
defaults with the configured overrides on top, and answers PARAM_REQUEST_READ
(by name, or by index), PARAM_REQUEST_LIST (every PARAM_VALUE, with
param_count and param_index) and PARAM_SET (stored as the firmware stores it,
echoed with PARAM_VALUE) the way that firmware does: see sim/firmware for the
differences and where each comes from. ``on_change`` tells the autopilot which
parameter changed, so that the flight follows it.

Values cross the wire as the firmware encodes them: ArduPilot casts integers to
the float field, PX4 copies their bytes into it (PARAM_ENCODE_BYTEWISE).

``checked_params`` is the configuration side: names and values a test or the
command line gives, refused with a ValueError that names the parameter and what
is valid.
"""

from __future__ import annotations

import math
import numbers
import struct
import zlib
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .firmware import ParamPolicy, ParamSpec, int_range
from .items import Outgoing, Source

M = mavlink
_UINT16_MAX = 0xFFFF
HASH_PARAM = "_HASH_CHECK"  # PX4's first PARAM_VALUE of a list: a hash of all values
PARAM_MESSAGES = frozenset({M.MAVLINK_MSG_ID_PARAM_REQUEST_READ, M.MAVLINK_MSG_ID_PARAM_REQUEST_LIST, M.MAVLINK_MSG_ID_PARAM_SET})


class FrozenParams(Mapping[str, float]):
    """An immutable, hashable NAME -> value mapping (SimulatorConfig.params)."""

    __slots__ = ("_items",)

    def __init__(self, items: Mapping[str, float] | Sequence[tuple[str, float]] = ()) -> None:
        pairs = items.items() if isinstance(items, Mapping) else items
        self._items = dict(sorted((str(k), float(v)) for k, v in pairs))

    def __getitem__(self, name: str) -> float:
        return self._items[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __hash__(self) -> int:
        return hash(tuple(self._items.items()))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Mapping) and dict(self._items) == dict(other)

    def __repr__(self) -> str:
        return f"FrozenParams({self._items!r})"


def checked_params(
    specs: Sequence[ParamSpec], given: Mapping[str, Any], flavour: str, reserved: Mapping[str, str]
) -> FrozenParams:
    """The overrides, each checked against its row: a known name (exactly as the firmware
    spells it), a number, whole for an integer type, within the documented range.
    ``reserved``: names set by another option (name -> that option)."""
    by_name = {spec.name: spec for spec in specs}
    out: dict[str, float] = {}
    for name, value in given.items():
        spec = by_name.get(name)
        if spec is None:
            known = ", ".join(sorted(by_name))
            raise ValueError(f"params: {name!r} is not a parameter the {flavour} simulator knows; known: {known}")
        if name in reserved:
            raise ValueError(f"params: {name} is set by {reserved[name]}, not as a parameter")
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise ValueError(f"params: {name} is a number, got {value!r}")
        number = float(value)
        low, high = spec.valid or (-math.inf, math.inf)
        if spec.integer:
            low, high = max(low, int_range(spec.mav_type)[0]), min(high, int_range(spec.mav_type)[1])
            if not (math.isfinite(number) and number == int(number)):
                raise ValueError(f"params: {name} is a whole number ({_type_name(spec)}), got {value!r}")
        if not (math.isfinite(number) and low <= number <= high):
            unit = f" {spec.unit}" if spec.unit else ""
            raise ValueError(f"params: {_fmt(low)} <= {name} <= {_fmt(high)}{unit}, got {value!r}")
        out[name] = number
    return FrozenParams(out)


def _fmt(value: float) -> str:
    return str(int(value)) if value == int(value) else str(value)


def _type_name(spec: ParamSpec) -> str:
    return {v: k for k, v in vars(M).items() if k.startswith("MAV_PARAM_TYPE_") and isinstance(v, int)}.get(
        spec.mav_type, str(spec.mav_type)
    )


def encode(policy: ParamPolicy, spec: ParamSpec, value: float) -> float:
    """The float that carries ``value`` in PARAM_VALUE."""
    if policy.bytewise and spec.integer:
        fmt = "<i" if int_range(spec.mav_type)[0] < 0 else "<I"
        return struct.unpack("<f", struct.pack(fmt, int(value)))[0]
    return value


def decode(policy: ParamPolicy, spec: ParamSpec, wire: float) -> float:
    """The value a PARAM_SET's float carries for this parameter."""
    if policy.bytewise and spec.integer:
        fmt = "<i" if int_range(spec.mav_type)[0] < 0 else "<I"
        return float(struct.unpack(fmt, struct.pack("<f", wire))[0])
    return wire


class ParamServer:
    """One vehicle's parameters and the protocol that reads and sets them (sans-IO)."""

    def __init__(
        self,
        specs: Sequence[ParamSpec],
        policy: ParamPolicy,
        overrides: Mapping[str, float] | None = None,
        on_change: Callable[[str], None] | None = None,
    ) -> None:
        self.specs = tuple(specs)
        self.policy = policy
        self._index = {spec.name: i for i, spec in enumerate(self.specs)}
        self._folded = {spec.name.upper(): spec.name for spec in self.specs if spec.any_case}
        self.values: dict[str, float] = {spec.name: spec.default for spec in self.specs}
        for name, value in (overrides or {}).items():
            self.values[name] = float(value)
        # names whose value a set has changed (ArduPilot: saved to its eeprom)
        self._saved: set[str] = set()
        self._on_change = on_change

    # ------------------------------------------------------------------ queries

    def __getitem__(self, name: str) -> float:
        return self.values[name]

    def spec(self, name: str) -> ParamSpec | None:
        i = self._index.get(self._lookup(name) or "")
        return None if i is None else self.specs[i]

    def _lookup(self, name: str) -> str | None:
        if name in self._index:
            return name
        return self._folded.get(name.upper()) if self.policy.case_insensitive else None

    # ------------------------------------------------------------------ local API

    def set(self, name: str, value: float) -> float | None:
        """Store a value as the firmware would (a test's or PARAM_SET's); returns what was kept."""
        spec = self.spec(name)
        if spec is None:
            return None
        kept = self.policy.stored(spec, value)
        if kept is None:
            return None
        changed = kept != self.values[spec.name]
        self.values[spec.name] = kept
        if changed:
            self._saved.add(spec.name)
            if self._on_change is not None:
                self._on_change(spec.name)
        return kept

    # ------------------------------------------------------------------ protocol

    @staticmethod
    def handles(msg: Any) -> bool:
        return msg.get_msgId() in PARAM_MESSAGES

    def receive(self, msg: Any, src: Source) -> list[Outgoing]:
        mid = msg.get_msgId()
        if mid == M.MAVLINK_MSG_ID_PARAM_REQUEST_LIST:
            return self._list(src)
        if mid == M.MAVLINK_MSG_ID_PARAM_REQUEST_READ:
            return self._read(msg, src)
        if mid == M.MAVLINK_MSG_ID_PARAM_SET:
            return self._set(msg, src)
        return []

    def _value_message(self, spec: ParamSpec, index: int, name: str | None = None, mav_type: int | None = None) -> Any:
        value = encode(self.policy, spec, self.values[spec.name])
        shown = (name or spec.name).encode("ascii", "replace")[:16]
        kind = spec.mav_type if mav_type is None else mav_type
        return M.MAVLink_param_value_message(shown, value, kind, len(self.specs), index & _UINT16_MAX)

    def _list(self, src: Source) -> list[Outgoing]:
        out = []
        if self.policy.hash_check:
            out.append(Outgoing(self._hash_message(), src.peer))
        for i, spec in enumerate(self.specs):
            out.append(Outgoing(self._value_message(spec, i), src.peer))
        return out

    def _hash_message(self) -> Any:
        # PX4: a CRC-32 over every used parameter's name and value bytes, sent as its UINT32 bits
        # (the same idea; not PX4's exact number, which depends on its whole parameter set)
        crc = 0
        for spec in self.specs:
            raw = struct.pack("<f", encode(self.policy, spec, self.values[spec.name]))
            crc = zlib.crc32(raw, zlib.crc32(spec.name.encode(), crc))
        carried = struct.unpack("<f", struct.pack("<I", crc))[0]
        return M.MAVLink_param_value_message(HASH_PARAM.encode(), carried, M.MAV_PARAM_TYPE_UINT32, len(self.specs), _UINT16_MAX)

    def _read(self, msg: Any, src: Source) -> list[Outgoing]:
        index = int(msg.param_index)
        by_name = index < 0 if self.policy.by_name_if_negative else index == -1
        if by_name:
            asked = _name(msg.param_id)
            found = self._lookup(asked)
            if found is None:
                return self._unknown(src, asked, -1)
            spec = self.specs[self._index[found]]
            reply_index = -1 if self.policy.echo_request_index else self._index[found]
            # ArduPilot answers with the name as asked (GCS_Param: the request's name is copied)
            shown = asked if self.policy.case_insensitive else None
            return [Outgoing(self._value_message(spec, reply_index, shown), src.peer)]
        if not 0 <= index < len(self.specs):
            return self._unknown(src, "", index)
        return [Outgoing(self._value_message(self.specs[index], index), src.peer)]

    def _unknown(self, src: Source, name: str, index: int) -> list[Outgoing]:
        return self._error(src, name, index, M.MAV_PARAM_ERROR_DOES_NOT_EXIST) if self.policy.unknown_param_error else []

    @staticmethod
    def _error(src: Source, name: str, index: int, error: int) -> list[Outgoing]:
        msg = M.MAVLink_param_error_message(src.sysid, src.compid, name.encode("ascii", "replace")[:16], index, error)
        return [Outgoing(msg, src.peer)]

    def _set(self, msg: Any, src: Source) -> list[Outgoing]:
        asked = _name(msg.param_id)
        found = self._lookup(asked)
        if found is None:
            return self._unknown(src, asked, -1)
        spec = self.specs[self._index[found]]
        if self.policy.set_type_must_match and msg.param_type != spec.mav_type:
            return []  # PX4: "param types mismatch", no reply
        unsaved = found not in self._saved
        if self.set(found, decode(self.policy, spec, msg.param_value)) is None:
            if self.policy.nonfinite_error:
                return self._error(src, asked, -1, M.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE)
            return []
        index = -1 if self.policy.echo_request_index else self._index[found]
        # ArduPilot: setting a never-saved value to its default saves nothing, and the echo
        # then carries the type of the parameter's group
        quirk = unsaved and found not in self._saved and self.values[found] == spec.default
        echo = self._value_message(spec, index, mav_type=spec.unsaved_echo_type if quirk else None)
        return [Outgoing(echo, None if self.policy.echo_to_all else src.peer)]


def _name(param_id: Any) -> str:
    text = param_id.decode("ascii", "replace") if isinstance(param_id, bytes) else str(param_id)
    return text.split("\x00", 1)[0]
