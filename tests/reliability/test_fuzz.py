"""Fuzzing every parser and the MAVLink receive path: no exception escapes, no state is corrupted.

Parsers (mission YAML, maps, .plan, .waypoints, GeoJSON, cells, headings, link
URLs, key files, command lines) get random text and mutations of valid
documents: each either returns a value or raises ConfigError (FormatError is
one), and what a mission-file reader accepts, the writer writes and the reader
reads back the same.

The bridge's receive path gets wild messages (every field random, in range for
its type) in every state of every transfer, and, over a real UDP link, random
bytes, mutated frames and other systems' messages before and during transfers,
which must still end with exactly the vehicle's items. The simulator's receive
path is fuzzed in tests/sim/test_sim_fuzz.py (no exception escapes); here:
valid frames from ground stations that abuse the mission protocol leave its
stored plans untouched.
"""

from __future__ import annotations

import functools
import io
import json
import math
import socket
import struct
import tempfile
import time
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from scripted_vehicle import ScriptedVehicle

from bcaca_mav.cli import build_parser, one_line
from bcaca_mav.config import check_turn_limit, heading_index, load_mission, parse_cell_text
from bcaca_mav.errors import ConfigError
from bcaca_mav.grid import from_rows, load_map_file
from bcaca_mav.link.bridge import Bridge, load_signing_key, parse_link_url
from bcaca_mav.link.transfer import Done, Failed, MissionClearer, MissionDownloader, MissionUploader, SetCurrent
from bcaca_mav.link.verify import mission_differences
from bcaca_mav.mission.formats.geojson import loads_geojson
from bcaca_mav.mission.formats.plan import dumps_plan, loads_plan
from bcaca_mav.mission.formats.wpl import dumps_wpl, loads_wpl
from bcaca_mav.mission.items import MissionItem, MissionType

M = mavlink
DATA = Path(__file__).resolve().parents[1] / "data"
FUZZ = settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
FEW = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
TEXT = st.one_of(st.text(max_size=300), st.binary(max_size=300).map(lambda b: b.decode("latin-1")))


def _clean(call, *args):
    """The call's value, or None when it raised ConfigError; any other exception fails."""
    try:
        return call(*args)
    except ConfigError as e:
        assert str(e) and "\n" not in one_line(str(e))
        return None


# -- documents and their mutations ------------------------------------------------------

JSON_VALUES = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(-(2**70), 2**70), st.floats(allow_nan=True),
              st.text(max_size=20)),
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=8), inner, max_size=4)),
    max_leaves=12,
)


def _paths(value, path=()):
    yield path
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _paths(v, (*path, k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _paths(v, (*path, i))


def _replace(value, path, new):
    if not path:
        return new
    head, rest = path[0], path[1:]
    if isinstance(value, dict):
        return {**value, head: _replace(value[head], rest, new)}
    return [_replace(v, rest, new) if i == head else v for i, v in enumerate(value)]


@st.composite
def mutated_json(draw, document: dict) -> str:
    doc = document
    for _ in range(draw(st.integers(1, 3))):
        paths = list(_paths(doc))
        doc = _replace(doc, draw(st.sampled_from(paths)), draw(JSON_VALUES))
    return json.dumps(doc)


PLAN = json.loads((DATA / "golden" / "paper_concave.plan").read_text())
GEOJSON = json.loads((DATA / "golden" / "paper_concave.geojson").read_text())
WPL = (DATA / "golden" / "paper_concave.waypoints").read_text()
TOKENS = st.sampled_from(["0", "1", "-1", "16", "3", "nan", "inf", "-inf", "1e400", "91", "181", "-500.1",
                          "65536", "2147483648", "", "x", "\u0661", "0x10", "1_0", "+5", ".5", "5."])


@st.composite
def mutated_wpl(draw) -> str:
    lines = WPL.splitlines()
    for _ in range(draw(st.integers(1, 3))):
        n = draw(st.integers(0, len(lines) - 1))
        fields = lines[n].split("\t")
        op = draw(st.sampled_from(["token", "drop", "cut", "dup"]))
        if op == "token":
            fields[draw(st.integers(0, len(fields) - 1))] = draw(st.one_of(TOKENS, st.text(max_size=6)))
            lines[n] = "\t".join(fields)
        elif op == "drop":
            del lines[n]
        elif op == "cut":
            lines[n] = lines[n][: draw(st.integers(0, len(lines[n])))]
        else:
            lines.insert(n, lines[n])
        if not lines:
            break
    return "\n".join(lines) + "\n"


def _same(a, b) -> bool:
    return all(not mission_differences(x, y) for x, y in ((a.items, b.items), (a.fence, b.fence), (a.rally, b.rally)))


@FUZZ
@given(st.one_of(TEXT, mutated_json(PLAN)))
def test_plan_reader(text: str) -> None:
    mission = _clean(loads_plan, text)
    if mission is not None:
        again = _clean(dumps_plan, mission)  # the writer may refuse shapes a .plan cannot hold
        if again is not None:
            assert _same(loads_plan(again), mission)


@FUZZ
@given(st.one_of(TEXT, mutated_wpl()))
def test_waypoints_reader(text: str) -> None:
    mission = _clean(loads_wpl, text)
    if mission is not None:
        again = _clean(dumps_wpl, mission)
        if again is not None:
            assert _same(loads_wpl(again), mission)


@FUZZ
@given(st.one_of(TEXT, mutated_json(GEOJSON)))
def test_geojson_reader(text: str) -> None:
    _clean(loads_geojson, text)


BASE_MISSION = {
    "map": {"rows": ["....", ".##.", "....", "...."]},
    "start": [0, 0],
    "goal": [3, 3],
    "moves": {"max_turn_deg": 90, "corner_cutting": False},
    "planner": {"name": "bcaca", "ants": 5, "rounds": 2, "alphas": [0.5, 0.25, 0.25]},
    "geo": {"origin": {"lat_deg": 47.0, "lon_deg": 8.0, "alt_m": 400.0}, "cell_size_m": 10.0},
    "vehicle": {"firmware": "px4", "type": "plane", "cruise_speed_m_s": None},
    "rally": [[3, 0]],
}
YAML_TEXT = st.one_of(TEXT, mutated_json(BASE_MISSION).map(lambda t: yaml.safe_dump(json.loads(t))),
                      mutated_json(BASE_MISSION))  # JSON is YAML too


@FUZZ
@given(YAML_TEXT)
def test_mission_file_reader(text: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "mission.yaml"
        path.write_text(text, encoding="utf-8", errors="surrogatepass")
        _clean(load_mission, path)


def _read_map(data: bytes, suffix: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"m{suffix}"
        path.write_bytes(data)
        grid = _clean(load_map_file, path)
        if grid is not None:
            assert grid.free.ndim == 2 and grid.free.size > 0


@FUZZ
@given(st.binary(max_size=300), st.sampled_from([".map", ".txt", ".pgm", ".png"]))
def test_map_readers(data: bytes, suffix: str) -> None:
    _read_map(data, suffix)


@functools.cache
def _small_png() -> bytes:
    import matplotlib.image as mpimg

    buf = io.BytesIO()
    mpimg.imsave(buf, [[0.0, 1.0, 1.0], [1.0, 0.0, 1.0]], format="png", cmap="gray")
    return buf.getvalue()


@st.composite
def mutated_png(draw) -> bytes:
    data = bytearray(_small_png())
    for _ in range(draw(st.integers(1, 4))):
        at = draw(st.integers(0, len(data) - 1))
        op = draw(st.sampled_from(["flip", "cut", "insert"]))
        if op == "flip":
            data[at] ^= 1 << draw(st.integers(0, 7))
        elif op == "cut":
            del data[at:]
        else:
            data[at:at] = draw(st.binary(min_size=1, max_size=8))
        if not data:
            break
    return bytes(data)


@FUZZ
@given(mutated_png())
def test_png_map_reader(data: bytes) -> None:
    _read_map(data, ".png")


ROWS = st.lists(st.one_of(st.text(alphabet=".#G@01 x", max_size=6),
                          st.lists(st.one_of(st.integers(-1, 2), st.booleans(), st.none()), max_size=6)), max_size=6)


@FUZZ
@given(ROWS)
def test_inline_rows(rows) -> None:
    _clean(from_rows, rows)


@FUZZ
@given(st.one_of(st.text(max_size=30), st.integers(), st.floats(), st.none(), st.booleans()))
def test_small_parsers(value) -> None:
    if isinstance(value, str):
        _clean(parse_cell_text, value, "--start")
        link = _clean(parse_link_url, value)
        if link is not None:
            assert link.scheme in ("udpin", "udpout", "udp", "udpbcast", "tcp", "tcpin", "serial")
    heading = _clean(heading_index, value, "start_heading")
    assert heading is None or 0 <= heading < 8
    limit = _clean(check_turn_limit, value, "--max-turn-deg")
    assert limit is None or limit in (45, 90, 135, 180)


@FEW
@given(st.binary(max_size=200))
def test_key_file_reader(data: bytes) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "k.key"
        path.write_bytes(data)
        key = _clean(load_signing_key, path)
        assert key is None or len(key) == 32


ARGS = st.lists(st.sampled_from(["plan", "export", "show", "upload", "download", "clear", "fly", "bench", "paper",
                                 "--map", "--start", "--goal", "--seed", "--planner", "exact", "--connect",
                                 "-o", "x.plan", "--max-turn-deg", "--runs", "0", "-1", "nan", "1,2", "--fence",
                                 "--baud", "--speedup", "--signing-key", "--json", "m.yaml", "--", "-v"]),
                max_size=8)


@FUZZ
@given(ARGS)
def test_command_line_parser(argv: list[str]) -> None:
    _clean(build_parser().parse_args, argv)


# -- the bridge's receive path, sans-IO ----------------------------------------------

_RANGES = {"uint8_t": (0, 255), "int8_t": (-128, 127), "uint16_t": (0, 65535), "int16_t": (-32768, 32767),
           "uint32_t": (0, 2**32 - 1), "int32_t": (-(2**31), 2**31 - 1), "uint64_t": (0, 2**64 - 1),
           "int64_t": (-(2**63), 2**63 - 1)}
MISSION_MESSAGES = [M.MAVLink_mission_request_int_message, M.MAVLink_mission_request_message,
                    M.MAVLink_mission_ack_message, M.MAVLink_mission_count_message, M.MAVLink_mission_item_int_message,
                    M.MAVLink_mission_item_message, M.MAVLink_mission_current_message, M.MAVLink_heartbeat_message,
                    M.MAVLink_command_ack_message, M.MAVLink_statustext_message]


def _field(kind: str, length: int):
    if kind == "char":
        return st.binary(max_size=length)
    if kind in ("float", "double"):
        return st.one_of(st.floats(width=32), st.sampled_from([math.nan, math.inf, -math.inf, 0.0, 1e38]))
    low, high = _RANGES[kind]
    value = st.one_of(st.integers(low, high), st.integers(max(low, -1), min(high, 6)))
    return st.lists(value, min_size=length, max_size=length) if length else value


@st.composite
def wild_message(draw, sysid: int = 1, compid: int = 1):
    """A well-formed message of a mission-related type, every field random, as decoded off the wire."""
    cls = draw(st.sampled_from(MISSION_MESSAGES))
    values = [draw(_field(t, n)) for t, n in zip(cls.fieldtypes, cls.array_lengths)]
    try:
        data = cls(*values).pack(M.MAVLink(None, sysid, compid))
    except (struct.error, TypeError, ValueError, OverflowError):
        assume(False)
    (msg,) = M.MAVLink(None).parse_buffer(data)
    return msg


MACHINES = {
    "upload": lambda: MissionUploader([MissionItem(command=16, frame=6, x=i, y=i, z=5.0) for i in range(3)],
                                      fast_recovery=True),
    "download": lambda: MissionDownloader(MissionType.MISSION, fast_recovery=True),
    "clear": lambda: MissionClearer(MissionType.MISSION),
    "set-current": lambda: SetCurrent(1),
}


@FUZZ
@given(st.sampled_from(sorted(MACHINES)), st.lists(wild_message(), max_size=25))
def test_transfers_survive_wild_messages(kind: str, noise: list) -> None:
    machine = MACHINES[kind]()
    machine.start(0.0)
    t = 0.0
    for msg in noise:
        if machine.finished:
            break
        t += 0.03
        machine.receive(msg, t)
        if not machine.finished:
            machine.poll(t)
    events = []
    while (e := machine.next_event()) is not None:
        events.append(e)
    endings = [e for e in events if isinstance(e, (Done, Failed))]
    assert len(endings) == machine.finished  # one ending, and only once finished
    if machine.finished and isinstance(endings[0], Done):
        if kind == "upload":
            assert machine.sent_all  # never a success for items the vehicle was not sent
        if kind == "download":
            assert len(endings[0].items) == machine.total


# -- the bridge's receive path, over UDP -----------------------------------------------


@st.composite
def mutated_frame(draw) -> bytes:
    msg = M.MAVLink_mission_request_int_message(255, 190, draw(st.integers(0, 5)), 0)
    data = bytearray(msg.pack(M.MAVLink(None, 1, 1)))
    for _ in range(draw(st.integers(1, 3))):
        at = draw(st.integers(0, len(data) - 1))
        data[at] ^= 1 << draw(st.integers(0, 7))
    return bytes(data)


NOT_FROM_THE_VEHICLE = st.one_of(
    st.binary(min_size=1, max_size=80),
    mutated_frame(),
    wild_message(sysid=2).map(lambda m: bytes(m.get_msgbuf())),  # another vehicle
    wild_message(sysid=1, compid=154).map(lambda m: bytes(m.get_msgbuf())),  # another component of this one
    st.just(b"\xfd" * 30),
)
ITEMS = [MissionItem(command=16, frame=6, x=10 * i, y=20 * i, z=15.0) for i in range(4)]


@pytest.fixture(scope="module")
def link():
    with ScriptedVehicle() as vehicle, Bridge.connect(vehicle.url, timeout_s=3.0, transfer_timeout_s=0.3,
                                                      item_timeout_s=0.1) as bridge:
        yield vehicle, bridge


@FEW
@given(st.lists(NOT_FROM_THE_VEHICLE, min_size=1, max_size=12))
def test_bridge_ignores_what_does_not_come_from_its_vehicle(link, noise: list[bytes]) -> None:
    vehicle, bridge = link
    target, armed = (bridge.target_system, bridge.target_component), bridge.armed
    for data in noise:
        vehicle.inject(data)
    bridge.upload_items(MissionType.MISSION, ITEMS)  # the read-back inside compares every item
    for data in noise:
        vehicle.inject(data)
    assert bridge.download_items(MissionType.MISSION) == tuple(ITEMS)
    assert (bridge.target_system, bridge.target_component) == target and bridge.armed == armed


# -- the simulator's stored plans under protocol abuse ----------------------------------

# Ground stations as the simulator sees them (system, component): none of them is its own voice.
STATIONS = [(255, 190), (254, 190), (1, 190), (250, 0)]
HOME_X, HOME_Y = -353632620, 1491652370
# One field of an item changed into something a vehicle must refuse.
BAD_FIELDS = [dict(x=910000000), dict(y=1810000000), dict(z=math.nan), dict(command=31999), dict(frame=1)]


def _sim_item(seq: int, mission_type: int, count: int, **change):
    """A valid item of its plan type; a fence polygon vertex states ``count`` vertices."""
    f = dict(frame=6, command=16, param1=0.0, x=HOME_X + 900 * seq, y=HOME_Y + 700 * seq, z=30.0)
    if mission_type == MissionType.FENCE:
        f.update(frame=5, command=5001, param1=float(count), z=0.0)
    elif mission_type == MissionType.RALLY:
        f.update(command=5100)
    f.update(change)
    return M.MAVLink_mission_item_int_message(1, 1, seq, f["frame"], f["command"], 0, 1, f["param1"], 0.0, 0.0, 0.0,
                                              f["x"], f["y"], f["z"], mission_type)


def _cancels() -> list:
    """A station's error ACK for each plan type: whatever it had begun is over."""
    return [M.MAVLink_mission_ack_message(1, 1, M.MAV_MISSION_OPERATION_CANCELLED, mt) for mt in MissionType]


@st.composite
def abused_upload(draw):
    """One station's upload that must not change a stored plan: (station, messages).

    It starts from the station's cancels, so that no upload it began before can be
    completed by these items; other stations' uploads may still be open (DENIED)."""
    station = draw(st.sampled_from(STATIONS))
    mt = draw(st.sampled_from(list(MissionType)))
    n = draw(st.integers(1, 5))
    kind = draw(st.sampled_from(["cut-short", "recount", "over-capacity", "other-type", "seq-out-of-range", "bad-item"]))
    count = lambda c: M.MAVLink_mission_count_message(1, 1, c, mt)  # noqa: E731
    some = lambda c: [_sim_item(seq, mt, c) for seq in range(draw(st.integers(0, c - 1)))]  # noqa: E731
    msgs = _cancels() + [count(n)]
    if kind == "cut-short":
        msgs += some(n)
    elif kind == "recount":  # a second COUNT, then again fewer items than it says
        m = draw(st.integers(1, 5))
        msgs += some(n) + [count(m)] + some(m)
    elif kind == "over-capacity":  # NO_SPACE, then items nobody asked for
        msgs = _cancels() + [count(draw(st.integers(651, 65535)))] + [_sim_item(seq, mt, n) for seq in range(n)]
    elif kind == "other-type":  # every item, but of another plan type
        other = draw(st.sampled_from([t for t in MissionType if t != mt]))
        msgs += [_sim_item(seq, other, n) for seq in range(n)]
    elif kind == "seq-out-of-range":
        msgs += some(n) + [_sim_item(draw(st.sampled_from([n, n + 1, 255, 65535])), mt, n)]
    else:  # all items, one of them refused
        bad = draw(st.integers(0, n - 1))
        # A fence vertex has no altitude: both firmwares accept any z there (ArduPilot
        # keeps 0), so a NaN z is no bad item for a fence; a wrong vertex count is.
        fence_bad = [f for f in BAD_FIELDS if "z" not in f] + [dict(param1=n + 1.0)]
        change = draw(st.sampled_from(BAD_FIELDS if mt != MissionType.FENCE else fence_bad))
        msgs += [_sim_item(seq, mt, n, **(change if seq == bad else {})) for seq in range(n)]
    return station, msgs


SIM_FENCE = [MissionItem(command=5001, frame=5, param1=3, x=HOME_X + dx, y=HOME_Y + dy)
             for dx, dy in ((0, 0), (20000, 0), (0, 20000))]
SIM_RALLY = [MissionItem(command=5100, frame=6, x=HOME_X + 5000, y=HOME_Y, z=40.0)]


@pytest.fixture(scope="module")
def sim():
    """The PX4 flavour, whose uploads are atomic (ArduPilot writes items through as they come)."""
    from sim import Simulator, SimulatorConfig

    with Simulator(SimulatorConfig(listen="udpin:127.0.0.1:0", firmware="px4")) as s:
        with Bridge.connect(s.connect_url, timeout_s=3.0) as bridge:
            bridge.upload_items(MissionType.MISSION, ITEMS)
            bridge.upload_items(MissionType.FENCE, SIM_FENCE)
            bridge.upload_items(MissionType.RALLY, SIM_RALLY)
        yield s


def _handled_everything(sock: socket.socket, address, codec) -> None:
    """A round trip behind everything sent: the simulator takes one peer's datagrams in
    order, so its answer to this request proves it has handled all that came before."""
    ask = M.MAVLink_command_long_message(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                                         0, 0, 0, 0, 0, 0)
    parser = M.MAVLink(None)
    for _ in range(5):  # a datagram lost on a crowded loopback is sent again
        sock.sendto(ask.pack(codec), address)
        end = time.monotonic() + 5.0
        while (left := end - time.monotonic()) > 0:
            sock.settimeout(left)
            try:
                data = sock.recv(65536)
            except TimeoutError:
                break
            for msg in parser.parse_buffer(data) or []:
                if msg.get_type() == "COMMAND_ACK" and msg.command == M.MAV_CMD_REQUEST_MESSAGE:
                    return
    raise AssertionError("the simulator never answered the round trip")


@FEW
@given(st.lists(abused_upload(), min_size=1, max_size=6))
def test_protocol_abuse_leaves_the_simulators_plans_alone(sim, uploads) -> None:
    """Valid frames from real ground-station ids: uploads cut short, counted again,
    over capacity, with items of another plan type, past the count, or with one bad
    item. None of them may change a stored plan."""
    v = sim.vehicle()
    before = {mt: v.mission(mt) for mt in MissionType}
    assert all(before.values())
    codecs = {st_: M.MAVLink(None, *st_) for st_ in STATIONS}
    handled = sim.call(lambda core: core.stats.messages)
    sent = 0
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        for station, msgs in [*uploads, *((st_, _cancels()) for st_ in STATIONS)]:
            for msg in msgs:
                s.sendto(msg.pack(codecs[station]), sim.address)
                codecs[station].seq = (codecs[station].seq + 1) % 256
                sent += 1
        _handled_everything(s, sim.address, codecs[STATIONS[0]])
    assert sim.call(lambda core: core.stats.messages) - handled >= sent  # every frame was decoded and handled
    assert {mt: v.mission(mt) for mt in MissionType} == before
    assert sim.running and sim.error is None
    assert sim.call(lambda core: (core.stats.handler_errors, core.stats.framer_errors)) == (0, 0)
