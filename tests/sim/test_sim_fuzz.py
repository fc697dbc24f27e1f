"""Fuzzing the receive path: random bytes, mutated packets, well-formed packets with wild fields.

Whatever arrives, no exception may escape the core, and none may even reach its
last-resort handlers (``handler_errors`` counts those of the message handlers,
``framer_errors`` those of the framer).
"""

from __future__ import annotations

import math
import struct
from typing import Any

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from sim_helpers import count_msg, square_mission, to_msg

from sim import MissionItem, SimulatorConfig, SimulatorCore
from sim.__main__ import UsageError, build_parser, config_from_args
from sim.autopilot import Autopilot, AutopilotConfig
from sim.codec import Framer
from sim.items import Source
from sim.missions import MISSION_COMMANDS
from sim.signing import SigningKeyError, parse_key

M = mavlink
FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
PEER = ("udp", ("127.0.0.1", 40000))

# The messages a vehicle acts on, plus a few it should shrug off.
TYPES = [
    M.MAVLink_heartbeat_message,
    M.MAVLink_set_mode_message,
    M.MAVLink_mission_request_message,
    M.MAVLink_mission_set_current_message,
    M.MAVLink_mission_request_list_message,
    M.MAVLink_mission_count_message,
    M.MAVLink_mission_clear_all_message,
    M.MAVLink_mission_ack_message,
    M.MAVLink_mission_item_message,
    M.MAVLink_mission_item_int_message,
    M.MAVLink_mission_request_int_message,
    M.MAVLink_command_int_message,
    M.MAVLink_command_long_message,
    M.MAVLink_request_data_stream_message,
    M.MAVLink_statustext_message,
    M.MAVLink_param_request_list_message,
]
_INT_RANGES = {
    "uint8_t": (0, 2**8 - 1),
    "int8_t": (-(2**7), 2**7 - 1),
    "uint16_t": (0, 2**16 - 1),
    "int16_t": (-(2**15), 2**15 - 1),
    "uint32_t": (0, 2**32 - 1),
    "int32_t": (-(2**31), 2**31 - 1),
    "uint64_t": (0, 2**64 - 1),
    "int64_t": (-(2**63), 2**63 - 1),
}
_CORPUS = [to_msg(it) for it in square_mission(3)] + [
    count_msg(5),
    count_msg(2, mission_type=1),
    M.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0),
    M.MAVLink_command_long_message(1, 1, 176, 0, 1, 3, 0, 0, 0, 0, 0),
    M.MAVLink_command_long_message(1, 1, 300, 0, 0, 0, 0, 0, 0, 0, 0),
    M.MAVLink_mission_request_list_message(1, 1, 0),
    M.MAVLink_mission_request_int_message(1, 1, 0, 0),
]


def core() -> SimulatorCore:
    # Real time: the messages are what is fuzzed, and the final tick lets every transfer time out
    # (wall time); at a speed-up each tick also flew hundreds of physics steps of an idle vehicle.
    return SimulatorCore(SimulatorConfig(listen="udpin:127.0.0.1:0"))


def pack(msg: Any, sysid: int = 255) -> bytes:
    return msg.pack(M.MAVLink(None, sysid, 190))


WILD_FLOATS = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, 0.0, 1.0, -1.0, -2.0, 2.0, 21196.0, 1e7, 3.0, 4.0, 3.4e38, -3.4e38]),
    st.floats(width=32),
)

# Values that steer a message into the code paths that act on it.
_COMMANDS = [16, 20, 21, 22, 17, 176, 178, 192, 193, 224, 300, 400, 410, 510, 511, 512, 519, 520]
_SPECIAL: dict[str, st.SearchStrategy[Any]] = {
    "command": st.one_of(
        st.sampled_from(_COMMANDS), st.sampled_from([177, 19, 18, 5001, 5002, 5003, 5004, 5100]), st.integers(0, 2**16 - 1)
    ),
    "mission_type": st.sampled_from([0, 0, 1, 2, 255, 7]),
    "frame": st.sampled_from([0, 2, 3, 5, 6, 1, 10, 11, 40]),
    "seq": st.integers(0, 12),
    "count": st.integers(0, 12),
    "base_mode": st.sampled_from([0, 1, 129, 217]),
    "custom_mode": st.sampled_from([0, 3, 4, 5, 6, 9, 262144, 67371008, 2**32 - 1]),
}


def field_value(name: str, kind: str, length: int) -> st.SearchStrategy[Any]:
    if name in _SPECIAL:
        return st.one_of(_SPECIAL[name], st.integers(*_INT_RANGES[kind])) if kind in _INT_RANGES else _SPECIAL[name]
    if name == "target_system":
        return st.sampled_from([0, 1, 1, 1, 2])
    if name == "target_component":
        return st.sampled_from([0, 1, 1, 190])
    if kind == "char":
        return st.binary(max_size=length)
    if kind in ("float", "double"):
        return WILD_FLOATS
    low, high = _INT_RANGES[kind]
    value = st.one_of(st.integers(low, high), st.integers(max(low, -3), min(high, 30)))
    if length:
        return st.lists(value, min_size=length, max_size=length)
    return value


@st.composite
def wild_message(draw: st.DrawFn) -> bytes:
    cls = draw(st.sampled_from(TYPES))
    values = [draw(field_value(n, t, a)) for n, t, a in zip(cls.fieldnames, cls.fieldtypes, cls.array_lengths, strict=True)]
    try:
        msg = cls(*values)
        return pack(msg, draw(st.sampled_from([255, 254, 1])))
    except (struct.error, TypeError, ValueError, OverflowError):
        return b""


@st.composite
def mutated(draw: st.DrawFn) -> bytes:
    data = bytearray(pack(draw(st.sampled_from(_CORPUS))))
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["flip", "cut", "insert", "length"]))
        if not data:
            break
        at = draw(st.integers(0, len(data) - 1))
        if op == "flip":
            data[at] ^= 1 << draw(st.integers(0, 7))
        elif op == "cut":
            del data[at:]
        elif op == "insert":
            data[at:at] = draw(st.binary(min_size=1, max_size=8))
        else:
            data[1 % len(data)] = draw(st.integers(0, 255))
    return bytes(data)


def feed(c: SimulatorCore, chunks: list[bytes], datagram: bool) -> None:
    now = 0.0
    for chunk in chunks:
        c.receive(PEER, chunk, now, datagram)
        now += 0.05
        c.tick(now)
    c.tick(now + 10.0)  # let every transfer time out
    assert no_errors(c)


def no_errors(c: SimulatorCore) -> bool:
    return (c.stats.handler_errors, c.stats.framer_errors) == (0, 0)


def test_a_framer_exception_is_counted_and_the_peer_starts_afresh(monkeypatch: Any) -> None:
    c = core()
    request = pack(M.MAVLink_mission_request_list_message(1, 1, 0))

    def broken(self: Framer, data: bytes, final: bool = False) -> list[bytes]:
        raise RuntimeError("a framer bug")

    with monkeypatch.context() as patched:
        patched.setattr(Framer, "feed", broken)
        c.receive(PEER, request, 0.0, datagram=False)
    assert (c.stats.framer_errors, c.stats.handler_errors) == (1, 0)
    assert not no_errors(c)
    c.receive(PEER, request, 0.1, datagram=False)  # a fresh framer takes the next bytes
    assert any(M.MAVLink(None).decode(bytearray(b)).get_type() == "MISSION_COUNT" for _, b in c.tick(0.1))
    assert c.stats.framer_errors == 1


@FUZZ
@given(st.lists(st.binary(max_size=400), max_size=6), st.booleans())
def test_random_bytes(chunks: list[bytes], datagram: bool) -> None:
    feed(core(), chunks, datagram)


@FUZZ
@given(st.lists(mutated(), min_size=1, max_size=8), st.booleans())
def test_mutated_packets(chunks: list[bytes], datagram: bool) -> None:
    feed(core(), chunks, datagram)


@settings(FUZZ, max_examples=400)
@given(st.lists(wild_message(), min_size=1, max_size=12))
def test_well_formed_packets_with_wild_fields(chunks: list[bytes]) -> None:
    c = core()
    feed(c, chunks, datagram=True)
    # Still a working vehicle afterwards.
    c.receive(PEER, pack(M.MAVLink_mission_request_list_message(1, 1, 0)), 20.0)
    assert any(M.MAVLink(None).decode(bytearray(b)).get_type() == "MISSION_COUNT" for _, b in c.tick(20.0))


@FUZZ
@given(st.lists(st.one_of(mutated(), wild_message(), st.binary(max_size=64)), max_size=10))
def test_a_stream_of_everything_then_a_clean_packet(chunks: list[bytes]) -> None:
    c = core()
    feed(c, chunks, datagram=False)
    # A stream may hold a torn frame; a lone magic byte's worth of bytes flushes it.
    request = pack(
        M.MAVLink_command_long_message(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
    )
    c.receive(PEER, b"\0" * 300 + request * 2, 30.0, datagram=False)
    replies = [M.MAVLink(None).decode(bytearray(b)).get_type() for _, b in c.tick(30.0)]
    assert "AUTOPILOT_VERSION" in replies


def packable(out: list[Any]) -> None:
    """Everything the autopilot says must fit its message's fields."""
    mav = M.MAVLink(None, 1, 1)
    for o in out:
        o.msg.pack(mav)


HANDLED_COMMANDS = sorted(Autopilot(AutopilotConfig())._commands_table)
GCS = Source("gcs", 255, 190)


@settings(FUZZ, max_examples=300)
@given(
    st.sampled_from(HANDLED_COMMANDS),
    st.lists(WILD_FLOATS, min_size=7, max_size=7),
    st.booleans(),
    st.booleans(),
    st.sampled_from(["ardupilot", "px4"]),
)
def test_every_command_with_wild_parameters(
    command: int, params: list[float], as_int: bool, armed_first: bool, firmware: str
) -> None:
    ap = Autopilot(AutopilotConfig(firmware=firmware))
    if armed_first:
        ap.handle(M.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0), GCS, 0.0)
    if as_int:
        x, y = (int(v) if math.isfinite(v) and abs(v) < 2**31 else 0 for v in params[4:6])
        msg = M.MAVLink_command_int_message(1, 1, 6, command, 0, 0, *params[:4], x, y, params[6])
    else:
        msg = M.MAVLink_command_long_message(1, 1, command, 0, *params)
    out = ap.handle(msg, GCS, 0.0)
    # (MESSAGE_INTERVAL goes out while the command is handled, before its ACK)
    acks = [o.msg for o in out if o.msg.get_type() == "COMMAND_ACK"]
    assert len(acks) == 1 and acks[0].command == command
    assert all(o.msg.get_type() == "MESSAGE_INTERVAL" for o in out[: out.index(next(o for o in out if o.msg is acks[0]))])
    for k in range(50):
        out += ap.step(0.1) + ap.poll(k * 0.1)
    packable(out)


@settings(FUZZ, max_examples=300)
@given(
    st.sampled_from(sorted(MISSION_COMMANDS)), st.lists(WILD_FLOATS, min_size=5, max_size=5), st.sampled_from(["copter", "plane"])
)
def test_every_mission_item_with_wild_parameters_flies(command: int, params: list[float], vehicle_type: str) -> None:
    """Whatever the upload accepts, the vehicle flies without an exception."""
    ap = Autopilot(AutopilotConfig(firmware="px4", vehicle_type=vehicle_type))
    takeoff = MissionItem(0, 6, 22, 0, 1, 0, 0, 0, 0, 0, 0, 20.0)
    wild = MissionItem(1, 6, command, 0, 1, *params[:4], -353632620 + 500, 1491652370, params[4])
    ap.handle(M.MAVLink_mission_count_message(1, 1, 2, 0), GCS, 0.0)
    for it in (takeoff, wild):
        out = ap.handle(to_msg(it), GCS, 0.0)
    accepted = any(o.msg.get_type() == "MISSION_ACK" and o.msg.type == 0 for o in out)
    if not accepted:
        return
    ap.handle(M.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0), GCS, 0.0)
    ap.handle(M.MAVLink_command_long_message(1, 1, 300, 0, 0, 0, 0, 0, 0, 0, 0), GCS, 0.0)
    out = []
    for k in range(600):
        out += ap.step(0.2) + ap.poll(k * 0.02)
    packable(out)


SIM_ARGS = st.lists(
    st.one_of(
        st.sampled_from(
            ["--listen", "udpin:127.0.0.1:0", "tcpin:localhost:99999", "udpout:256.0.0.1:5", "serial:/dev/x", "udp:", "--home",
             "-35,149,584", "91,0,0", "nan,1,2", "1,2", "--speedup", "0", "20000", "1e400", "nan", "--sysid", "0", "256",
             "--vehicles", "300", "--drop", "1.5", "-0.1", "--baud", "-1", "--max-items", "70000", "--gps-delay", "-1",
             "--telemetry-max-hz", "0", "--firmware", "px4", "apm", "--type", "plane", "--signing-key", "/nonexistent",
             "--seed", "x", "--allow-remote", "-x", "--"]
        ),
        # No control characters: bcaca-sim echoes a bad argument as it came, so one
        # with a newline in it spreads its error over two lines (left to the simulator).
        st.text(st.characters(blacklist_categories=("Cc", "Cs")), max_size=12),
    ),
    max_size=8,
)  # fmt: skip


@settings(FUZZ, max_examples=60)
@given(SIM_ARGS)
def test_the_simulators_command_line(argv: list[str]) -> None:
    """bcaca-sim's arguments become a config or one of the errors its main turns into one line."""
    try:
        config_from_args(build_parser().parse_args(argv))
    except (UsageError, ValueError, SigningKeyError) as exc:
        assert str(exc) and "\n" not in str(exc)


@FUZZ
@given(st.one_of(st.text(max_size=80), st.text(alphabet="0123456789abcdefABCDEF \n", min_size=60, max_size=70)))
def test_the_simulators_key_parser(text: str) -> None:
    try:
        key = parse_key(text)
    except SigningKeyError as exc:
        assert "\n" not in str(exc)
    else:
        assert len(key) == 32
