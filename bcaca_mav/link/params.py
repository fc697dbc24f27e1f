"""The MAVLink parameter protocol, ground-station side, as state machines without sockets or clock.

As MAVSDK's Param plugin and QGroundControl's parameter manager do it
(mavlink.io, "Parameter Protocol"):

- :class:`ParamReader` reads named parameters with PARAM_REQUEST_READ, a few
  requests in flight at once, each resent after ``timeout_s`` up to
  ``retries`` times. A name the vehicle does not have is *missing*, not an
  error: ArduPilot 4.8 (SITL) and PX4 main answer it with PARAM_ERROR
  DOES_NOT_EXIST; older firmware stays silent, and a name never answered for
  is missing too.
- :class:`ParamLister` asks for every parameter with PARAM_REQUEST_LIST, then
  asks by index for those the link lost, until each index is in or out of
  retries.
- :class:`ParamSetter` sends PARAM_SET and waits for the vehicle's PARAM_VALUE
  echo of that name; an echo with another value after every retry means the
  vehicle kept its own (read-only, or out of its range).

Same interface as the mission transfers and CommandSender: ``start(now)``,
``receive(msg, now)``, ``poll(now)``, ``heard(now)``, ``deadline``,
``finished``; what they found is on the object (``values``, ``missing``,
``error``). A vehicle that sends nothing at all for ``LOST_AFTER_S`` ends the
exchange early with an error.

Values: ArduPilot sends every parameter as a float (integers cast,
MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT); PX4 packs an integer's bytes into the
float field (PARAM_ENCODE_BYTEWISE). ``bytewise`` picks the decoding.
"""

from __future__ import annotations

import enum
import struct
from collections.abc import Iterable
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from bcaca_mav.errors import LinkError
from bcaca_mav.link.transfer import LOST_AFTER_S, LocalProtocolError

#: A parameter read's wait for its PARAM_VALUE (MAVSDK: 0.5 s; a radio link needs more).
DEFAULT_PARAM_TIMEOUT_S = 1.0
DEFAULT_PARAM_RETRIES = 5
#: Requests in flight at once: enough to hide the round trip, few enough for a 57600 radio.
READ_WINDOW = 8
#: Once answers have come, a request is taken as lost after this many times the slowest
#: round trip seen (plus MIN_WAIT_S), not after the full timeout: a name the vehicle does
#: not have (it stays silent) then costs its retries in a fraction of a second on a fast link.
RTT_FACTOR = 3.0
MIN_WAIT_S = 0.05
#: How long a PARAM_REQUEST_LIST's stream may pause before the lost indices are asked for.
LIST_GAP_S = 1.0
PARAM_ID_LEN = 16

_INT_TYPES = {
    mavlink.MAV_PARAM_TYPE_UINT8: "<B",
    mavlink.MAV_PARAM_TYPE_INT8: "<b",
    mavlink.MAV_PARAM_TYPE_UINT16: "<H",
    mavlink.MAV_PARAM_TYPE_INT16: "<h",
    mavlink.MAV_PARAM_TYPE_UINT32: "<I",
    mavlink.MAV_PARAM_TYPE_INT32: "<i",
}


class ParamError(LinkError):
    """A parameter exchange failed: the vehicle went silent, or kept another value."""


@dataclass(frozen=True)
class ParamValue:
    """One parameter as the vehicle reported it."""

    name: str
    value: float
    param_type: int  # MAV_PARAM_TYPE_*
    index: int = -1
    count: int = 0

    @property
    def is_integer(self) -> bool:
        return self.param_type in _INT_TYPES

    def shown(self) -> str:
        return f"{int(self.value)}" if self.is_integer else f"{self.value:.7g}"


def decode_value(raw: float, param_type: int, bytewise: bool) -> float:
    """The number a PARAM_VALUE carries, by the firmware's encoding."""
    if bytewise and param_type in _INT_TYPES:
        packed = struct.pack("<f", raw)
        fmt = _INT_TYPES[param_type]
        return float(struct.unpack(fmt, packed[: struct.calcsize(fmt)])[0])
    return float(raw)


def encode_value(value: float, param_type: int, bytewise: bool) -> float:
    """The float field of a PARAM_SET for ``value``, by the firmware's encoding."""
    if bytewise and param_type in _INT_TYPES:
        fmt = _INT_TYPES[param_type]
        packed = struct.pack(fmt, int(value)).ljust(4, b"\0")
        return struct.unpack("<f", packed)[0]
    return float(value)


def check_name(name: str) -> str:
    """A parameter name as MAVLink carries it (at most 16 characters, ASCII), or ValueError."""
    if not name or len(name) > PARAM_ID_LEN or not name.isascii() or not name.isprintable() or " " in name:
        raise ValueError(f"parameter name {name!r}: 1 to {PARAM_ID_LEN} ASCII characters without spaces")
    return name


def param_name(msg) -> str:
    raw = msg.param_id
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return raw.split("\0", 1)[0]


def error_name(msg) -> str:
    """A PARAM_ERROR's MAV_PARAM_ERROR, as a word."""
    entry = mavlink.enums.get("MAV_PARAM_ERROR", {}).get(msg.error)
    return entry.name.removeprefix("MAV_PARAM_ERROR_") if entry is not None else str(msg.error)


def _value_of(msg, bytewise: bool) -> ParamValue:
    return ParamValue(
        name=param_name(msg),
        value=decode_value(msg.param_value, msg.param_type, bytewise),
        param_type=msg.param_type,
        index=msg.param_index,
        count=msg.param_count,
    )


class _State(enum.Enum):
    IDLE = "idle"
    RUNNING = "running"
    DONE = "done"
    FAILED = "failed"


class _Exchange:
    """What the three machines share: state, the lost-vehicle timer, the deadline."""

    def __init__(self, target_system: int, target_component: int, timeout_s: float, retries: int, bytewise: bool) -> None:
        if timeout_s <= 0 or retries < 0:
            raise ValueError("timeout_s > 0 and retries >= 0")
        self.target_system = target_system
        self.target_component = target_component
        self.timeout_s = timeout_s
        self.retries = retries
        self.bytewise = bytewise
        self.state = _State.IDLE
        self.error: ParamError | None = None
        self._last_heard: float | None = None

    @property
    def finished(self) -> bool:
        return self.state in (_State.DONE, _State.FAILED)

    def heard(self, now: float) -> None:
        self._last_heard = now

    def _begin(self, now: float) -> None:
        if self.state is not _State.IDLE:
            raise LocalProtocolError(f"{type(self).__name__}: start() in state {self.state.name}")
        self.state = _State.RUNNING
        self._last_heard = now

    def _check_running(self, what: str) -> bool:
        if self.state is _State.IDLE:
            raise LocalProtocolError(f"{type(self).__name__}: {what}() before start()")
        return self.state is _State.RUNNING

    def _fail(self, message: str) -> list:
        self.state = _State.FAILED
        self.error = ParamError(message)
        return []

    def _lost(self, now: float) -> bool:
        return self._last_heard is not None and now - self._last_heard > max(LOST_AFTER_S, self.timeout_s * 2)

    def _read(self, name: str = "", index: int = -1):
        return mavlink.MAVLink_param_request_read_message(
            self.target_system, self.target_component, name.encode("ascii"), index
        )


class ParamReader(_Exchange):
    """Read ``names``; ``values`` (name -> ParamValue) and ``missing`` once finished."""

    def __init__(
        self,
        names: Iterable[str],
        target_system: int = 1,
        target_component: int = 1,
        *,
        timeout_s: float = DEFAULT_PARAM_TIMEOUT_S,
        retries: int = DEFAULT_PARAM_RETRIES,
        window: int = READ_WINDOW,
        bytewise: bool = False,
    ) -> None:
        super().__init__(target_system, target_component, timeout_s, retries, bytewise)
        self.names = tuple(dict.fromkeys(check_name(n) for n in names))
        self.window = max(1, window)
        self.values: dict[str, ParamValue] = {}
        self.missing: tuple[str, ...] = ()
        self._queue = list(self.names)
        self._sent: dict[str, tuple[float, int]] = {}  # name -> (resend at, tries so far)
        self._sent_at: dict[str, float] = {}
        self._given_up: list[str] = []
        self.slowest_rtt_s: float | None = None

    @property
    def wait_s(self) -> float:
        """How long one request is given: the timeout until an answer has shown the round trip."""
        if self.slowest_rtt_s is None:
            return self.timeout_s
        return min(self.timeout_s, RTT_FACTOR * self.slowest_rtt_s + MIN_WAIT_S)

    @property
    def deadline(self) -> float | None:
        if self.state is not _State.RUNNING or not self._sent:
            return None
        return min(at for at, _ in self._sent.values())

    def start(self, now: float) -> list:
        self._begin(now)
        return self._fill(now)

    def receive(self, msg, now: float) -> list:
        if not self._check_running("receive"):
            return []
        self.heard(now)
        if msg.get_type() == "PARAM_ERROR":
            name = param_name(msg)
            if name in self._sent:  # the vehicle says it has no such parameter
                del self._sent[name]
                self._given_up.append(name)
            return self._fill(now)
        if msg.get_type() != "PARAM_VALUE":
            return []
        name = param_name(msg)
        if name in self._sent or (name in self._queue and name not in self.values):
            self.values[name] = _value_of(msg, self.bytewise)
            if name in self._sent and self._sent[name][1] == 1:
                rtt = now - self._sent_at[name]  # a first try's answer: no doubt whose it is
                first = self.slowest_rtt_s is None
                self.slowest_rtt_s = rtt if first else max(self.slowest_rtt_s, rtt)
                if first:  # the requests still out were given the full timeout: now the round trip is known
                    self._sent = {n: (min(at, self._sent_at[n] + self.wait_s), t) for n, (at, t) in self._sent.items()}
            self._sent.pop(name, None)
            if name in self._queue:
                self._queue.remove(name)
        return self._fill(now)

    def poll(self, now: float) -> list:
        if not self._check_running("poll"):
            return []
        if self._lost(now):
            return self._fail(f"the vehicle went silent while its parameters were read ({len(self.values)} of "
                              f"{len(self.names)} read)")
        out = []
        for name, (at, tries) in list(self._sent.items()):
            if now < at:
                continue
            if tries > self.retries:
                del self._sent[name]
                self._given_up.append(name)
            else:
                self._sent[name] = (now + self.wait_s, tries + 1)
                out.append(self._read(name))
        return out + self._fill(now)

    def _fill(self, now: float) -> list:
        out = []
        while self._queue and len(self._sent) < self.window:
            name = self._queue.pop(0)
            if name in self.values:
                continue
            self._sent[name] = (now + self.wait_s, 1)
            self._sent_at[name] = now
            out.append(self._read(name))
        if not self._queue and not self._sent:
            self.missing = tuple(n for n in self.names if n not in self.values)
            self.state = _State.DONE
        return out


class ParamLister(_Exchange):
    """Every parameter: PARAM_REQUEST_LIST, then the lost indices one by one."""

    def __init__(
        self,
        target_system: int = 1,
        target_component: int = 1,
        *,
        timeout_s: float = DEFAULT_PARAM_TIMEOUT_S,
        retries: int = DEFAULT_PARAM_RETRIES,
        window: int = READ_WINDOW,
        gap_s: float = LIST_GAP_S,
        bytewise: bool = False,
    ) -> None:
        super().__init__(target_system, target_component, timeout_s, retries, bytewise)
        self.window = max(1, window)
        self.gap_s = gap_s
        self.count: int | None = None
        self.values: dict[str, ParamValue] = {}
        self._by_index: dict[int, ParamValue] = {}
        self._list_at = 0.0  # when the list request, or the last of its stream, was seen
        self._list_tries = 0
        self._sent: dict[int, tuple[float, int]] = {}  # index -> (resend at, tries)
        self._tried: set[int] = set()

    @property
    def missing(self) -> tuple[int, ...]:
        if self.count is None:
            return ()
        return tuple(i for i in range(self.count) if i not in self._by_index)

    @property
    def deadline(self) -> float | None:
        if self.state is not _State.RUNNING:
            return None
        if not self._sent:
            return self._list_at + (self.gap_s if self.count is not None else self.timeout_s)
        return min(at for at, _ in self._sent.values())

    def start(self, now: float) -> list:
        self._begin(now)
        return self._request_list(now)

    def _request_list(self, now: float) -> list:
        self._list_at = now
        self._list_tries += 1
        return [mavlink.MAVLink_param_request_list_message(self.target_system, self.target_component)]

    def receive(self, msg, now: float) -> list:
        if not self._check_running("receive"):
            return []
        self.heard(now)
        if msg.get_type() != "PARAM_VALUE":
            return []
        value = _value_of(msg, self.bytewise)
        if self.count is None and value.count > 0:
            self.count = value.count
        if 0 <= value.index < (self.count or 0):
            self._by_index[value.index] = value
            self.values[value.name] = value
            self._sent.pop(value.index, None)
        if not self._sent:
            self._list_at = now  # the stream is still coming
        return self._finish_or_fill(now)

    def poll(self, now: float) -> list:
        if not self._check_running("poll"):
            return []
        if self._lost(now):
            have = len(self._by_index)
            return self._fail(f"the vehicle went silent while its parameters were listed ({have} of "
                              f"{self.count if self.count is not None else '?'} in)")
        if self.count is None:
            if now < self._list_at + self.timeout_s:
                return []
            if self._list_tries > self.retries:
                return self._fail(f"the vehicle did not answer PARAM_REQUEST_LIST ({self._list_tries} requests)")
            return self._request_list(now)
        out = []
        for index, (at, tries) in list(self._sent.items()):
            if now < at:
                continue
            if tries > self.retries:
                return self._fail(f"parameter index {index} of {self.count} never came ({tries} requests)")
            self._sent[index] = (now + self.timeout_s, tries + 1)
            out.append(self._read(index=index))
        if not self._sent and now < self._list_at + self.gap_s:
            return out
        return out + self._finish_or_fill(now, stream_over=True)

    def _finish_or_fill(self, now: float, stream_over: bool = False) -> list:
        if self.count is None:
            return []
        missing = [i for i in self.missing if i not in self._sent]
        if not missing and not self._sent:
            self.state = _State.DONE
            return []
        if not stream_over and not self._sent:
            return []  # the list's own stream is still running: let it
        out = []
        for index in missing:
            if len(self._sent) >= self.window:
                break
            self._sent[index] = (now + self.timeout_s, 1)
            out.append(self._read(index=index))
        return out


class ParamSetter(_Exchange):
    """PARAM_SET of one parameter until its echo; ``value`` is the echo once done."""

    def __init__(
        self,
        name: str,
        value: float,
        param_type: int,
        target_system: int = 1,
        target_component: int = 1,
        *,
        timeout_s: float = DEFAULT_PARAM_TIMEOUT_S,
        retries: int = DEFAULT_PARAM_RETRIES,
        bytewise: bool = False,
    ) -> None:
        super().__init__(target_system, target_component, timeout_s, retries, bytewise)
        self.name = check_name(name)
        self.wanted = float(value)
        self.param_type = param_type
        self.value: ParamValue | None = None  # the last echo
        self._tries = 0
        self._resend_at: float | None = None

    @property
    def deadline(self) -> float | None:
        return self._resend_at if self.state is _State.RUNNING else None

    def start(self, now: float) -> list:
        self._begin(now)
        return self._send(now)

    def _send(self, now: float) -> list:
        self._tries += 1
        self._resend_at = now + self.timeout_s
        raw = encode_value(self.wanted, self.param_type, self.bytewise)
        return [mavlink.MAVLink_param_set_message(self.target_system, self.target_component,
                                                  self.name.encode("ascii"), raw, self.param_type)]

    def matches(self, got: float) -> bool:
        if self.param_type in _INT_TYPES:
            return int(got) == int(self.wanted)
        # The vehicle stores a float32: compare at that precision.
        return struct.unpack("<f", struct.pack("<f", self.wanted))[0] == struct.unpack("<f", struct.pack("<f", got))[0]

    def receive(self, msg, now: float) -> list:
        if not self._check_running("receive"):
            return []
        self.heard(now)
        if msg.get_type() == "PARAM_ERROR" and param_name(msg) == self.name:
            return self._fail(f"the vehicle refused {self.name} = {self.wanted:g}: {error_name(msg)}")
        if msg.get_type() != "PARAM_VALUE" or param_name(msg) != self.name:
            return []
        self.value = _value_of(msg, self.bytewise)
        if self.matches(self.value.value):
            self.state = _State.DONE
            self._resend_at = None
        return []

    def poll(self, now: float) -> list:
        if not self._check_running("poll"):
            return []
        if self._lost(now):
            return self._fail(f"the vehicle went silent while {self.name} was set")
        if self._resend_at is None or now < self._resend_at:
            return []
        if self._tries > self.retries:
            if self.value is not None:
                return self._fail(f"the vehicle kept {self.name} at {self.value.shown()} (asked for {self.wanted:g}; "
                                  "it may be read-only or out of the vehicle's range)")
            return self._fail(f"the vehicle did not echo {self.name} after {self._tries} PARAM_SETs")
        return self._send(now)
