"""Differential tests: the bundled simulator's ArduPilot flavour against ArduPilot SITL.

Each test runs one scripted exchange in raw pymavlink (no bcaca_mav) against both
vehicles and compares the replies field by field. What must differ is
normalised before the comparison:

- positions: home and the vehicle's own position (the two start at the same home,
  but SITL's EKF settles a few centimetres away), times and sequence numbers;
- the source system/component (both are 1/1 here, but SITL's replies to a second
  ground station are compared by type only);
- messages the simulator does not build (AHRS, RAW_IMU, ... and SITL-only
  STATUSTEXT such as "EKF3 IMU0 ..." or "SIM Hit ground"), which are dropped.

``KNOWN`` lists the differences kept on purpose; the README's "Known differences
from ArduPilot SITL" gives their reasons. Both vehicles run at SPEEDUP 10; one
SITL and one simulator serve the whole module.
"""

# Slow by nature, 10-25 s a test: ArduPilot SITL boots, settles its EKF and flies in
# its own time (SPEEDUP 10); the simulator-only tests cover the same ground in seconds.

from __future__ import annotations

import importlib.util
import math
import sys
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sim import Simulator, SimulatorConfig


def _conftest() -> Any:
    """conftest, for start_sitl and its paths (the test folders are not packages, so load it by path)."""
    spec = importlib.util.spec_from_file_location("sitl_conftest_for_differential", Path(__file__).with_name("conftest.py"))
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


_CONFTEST = _conftest()
start_sitl = _CONFTEST.start_sitl

# The tests share one pair of vehicles per module and run in file order: the first
# arms them before they are ready, and the uploads after it rely on the boot window it
# waits out (both answer NO_SPACE before). Under pytest-xdist they stay on one worker.
pytestmark = pytest.mark.xdist_group("differential")

M = mavlink
SPEEDUP = 10.0
HOME = (-35.363261, 149.165230, 584.0)  # start.sh's default home
LAT, LON = round(HOME[0] * 1e7), round(HOME[1] * 1e7)
# Replies that are not part of any exchange: the link's own chatter.
NOISE = {"HEARTBEAT", "TIMESYNC", "PARAM_VALUE", "BAD_DATA", "TERRAIN_REQUEST", "GPS_GLOBAL_ORIGIN"}
# Messages the simulator builds; SITL's others (AHRS, RAW_IMU, ...) are dropped before comparing.
SIMULATED = {
    "SYS_STATUS",
    "GPS_RAW_INT",
    "GLOBAL_POSITION_INT",
    "ATTITUDE",
    "VFR_HUD",
    "EXTENDED_SYS_STATE",
    "HOME_POSITION",
    "MISSION_CURRENT",
    "AUTOPILOT_VERSION",
    "MESSAGE_INTERVAL",
}
# STATUSTEXT only SITL's simulated sensors produce.
SITL_ONLY_TEXT = (
    "EKF3",
    "SIM Hit ground",
    "AHRS:",
    "GPS 1:",
    "Barometer",
    "Field Elevation",
    "RC7:",
    "ArduPilot Ready",
    "Frame:",
    "u-blox",
)


class Peer:
    """A raw pymavlink ground station on one vehicle link."""

    def __init__(self, url: str, sysid: int = 255, compid: int = 190) -> None:
        conn = mavutil.mavlink_connection(
            url, source_system=sysid, source_component=compid, dialect="ardupilotmega", autoreconnect=False
        )
        conn.mav = M.MAVLink(conn, srcSystem=sysid, srcComponent=compid)
        conn.mav.robust_parsing = True
        conn.WIRE_PROTOCOL_VERSION = "2.0"
        self.conn = conn
        msg = self.wait("HEARTBEAT", 30.0)
        assert msg is not None, f"no HEARTBEAT from {url}"

    def close(self) -> None:
        self.conn.close()

    def send(self, msg: Any) -> None:
        self.conn.mav.send(msg)

    def wait(self, types: str | list[str], timeout_s: float, cond: Callable[[Any], bool] | None = None) -> Any:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            msg = self.conn.recv_match(type=types, blocking=True, timeout=0.05)
            if msg is not None and (cond is None or cond(msg)):
                return msg
        return None

    def collect(
        self,
        window_s: float,
        keep: Iterable[str] | None = None,
        until: Callable[[Any], bool] | None = None,
        then_s: float = 0.2,
        noise: bool = False,
    ) -> list[Any]:
        """What arrives within the window; with ``until``, the window ends ``then_s`` after
        the first message it accepts."""
        end = time.monotonic() + window_s
        out = []
        keep = set(keep) if keep is not None else None
        while time.monotonic() < end:
            msg = self.conn.recv_match(blocking=True, timeout=0.02)
            if msg is None or (msg.get_type() in NOISE and not noise):
                continue
            if keep is None or msg.get_type() in keep:
                out.append(msg)
                if until is not None and until(msg):
                    end = min(end, time.monotonic() + then_s)
        return out

    def drain(self) -> None:
        """Read away what has arrived so far (without waiting: a 50 ms window here cost 0.1 s
        a transfer pair, most of the storage table's time)."""
        while self.conn.recv_match(blocking=False) is not None:
            pass

    def exchange(self, msg: Any, window_s: float = 0.3, keep: Iterable[str] | None = None) -> list[Any]:
        """Send one message and return the replies within the window (noise dropped)."""
        self.drain()
        self.send(msg)
        return self.collect(window_s, keep)

    # the mission protocol, driven by hand
    def upload(self, items: list[Any], mission_type: int = 0, stop_after: int | None = None) -> Any:
        """Answer each request; returns the final MISSION_ACK (or None once stop_after items went out)."""
        self.drain()
        self.send(M.MAVLink_mission_count_message(1, 1, len(items), mission_type))
        sent = 0
        while True:
            msg = self.wait(
                ["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"], 3.0, cond=lambda m: m.mission_type == mission_type
            )
            if msg is None:
                raise AssertionError("the vehicle went quiet during an upload")
            if msg.get_type() == "MISSION_ACK":
                if msg.type == M.MAV_MISSION_INVALID_SEQUENCE:
                    continue  # ArduPilot's answer to a duplicate (a request it sent again): goes on
                return msg
            if stop_after is not None and sent >= stop_after:
                return None
            self.send(items[msg.seq])
            sent += 1

    def download(self, mission_type: int = 0) -> list[Any]:
        self.drain()
        self.send(M.MAVLink_mission_request_list_message(1, 1, mission_type))
        count = self.wait("MISSION_COUNT", 3.0)
        assert count is not None, "no MISSION_COUNT"
        items = []
        for seq in range(count.count):
            self.send(M.MAVLink_mission_request_int_message(1, 1, seq, mission_type))
            msg = self.wait("MISSION_ITEM_INT", 3.0, cond=lambda m, s=seq: m.seq == s)
            assert msg is not None, f"no item {seq}"
            items.append(msg)
        self.send(M.MAVLink_mission_ack_message(1, 1, 0, mission_type))
        return items

    def command(self, command: int, *params: float, window_s: float = 0.3) -> list[Any]:
        """Send a COMMAND_LONG; the replies until window_s after its COMMAND_ACK (at most 5 s:
        a loaded machine may delay SITL's answer)."""
        p = list(params) + [0.0] * (7 - len(params))
        self.drain()
        self.send(M.MAVLink_command_long_message(1, 1, command, 0, *p))

        def acked(msg: Any) -> bool:
            return msg.get_type() == "COMMAND_ACK" and msg.command == command

        return self.collect(5.0, until=acked, then_s=window_s)

    def clear(self, mission_type: int = 0) -> Any:
        self.drain()
        self.send(M.MAVLink_mission_clear_all_message(1, 1, mission_type))
        return self.wait("MISSION_ACK", 3.0)


def item(
    seq: int,
    command: int,
    frame: int = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    params: tuple[float, float, float, float] = (3.5, 30.25, 7.75, 45.5),
    x: int = LAT,
    y: int = LON,
    z: float = 12.3456,
    mission_type: int = 0,
) -> Any:
    return M.MAVLink_mission_item_int_message(1, 1, seq, frame, command, 0, 1, *params, x, y, z, mission_type)


def home_item() -> Any:
    return item(0, M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_GLOBAL, (0, 0, 0, 0), 0, 0, 0.0)


def waypoint(seq: int, k: float, mission_type: int = 0) -> Any:
    """A waypoint told apart by k: its hold time, and k * 1e-5 degrees north of home."""
    return item(
        seq,
        M.MAV_CMD_NAV_WAYPOINT,
        M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        (k, 0, 0, 0),
        LAT + int(k) * 100,
        LON,
        10.0,
        mission_type,
    )


def mission(n: int, base: int) -> list[Any]:
    """Home and n - 1 waypoints numbered base + seq."""
    return [home_item()] + [waypoint(i, base + i) for i in range(1, n)]


# ---------------------------------------------------------------------- normalising

_DROP_FIELDS = {"mavpackettype", "target_system", "target_component", "time_boot_ms", "time_usec", "id", "chunk_seq"}


def fields(msg: Any) -> tuple[str, tuple[tuple[str, Any], ...]]:
    d = {k: v for k, v in msg.to_dict().items() if k not in _DROP_FIELDS}
    for k, v in d.items():
        if isinstance(v, float) and math.isnan(v):
            d[k] = "nan"
    return msg.get_type(), tuple(sorted(d.items()))


def replies(msgs: Iterable[Any], keep_types: set[str] | None = None) -> list[tuple[str, Any]]:
    """The replies to compare: types both vehicles send, in order, SITL's sensor texts dropped;
    telemetry once per type (how many arrive in a window depends on the rates)."""
    out: list[tuple[str, Any]] = []
    for msg in msgs:
        kind = msg.get_type()
        if kind == "STATUSTEXT":
            if msg.text.startswith(SITL_ONLY_TEXT):
                continue
            out.append((kind, msg.text))
        elif kind == "COMMAND_ACK":
            out.append((kind, (msg.command, msg.result)))
        elif kind == "MISSION_ACK":
            out.append((kind, (msg.type, msg.mission_type)))
        elif kind in ("MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_COUNT", "MESSAGE_INTERVAL", "MISSION_ITEM_REACHED"):
            out.append(fields(msg))
        elif kind == "MISSION_CURRENT":
            out.append((kind, (msg.seq, msg.total, msg.mission_state, msg.mission_mode)))
        elif kind in SIMULATED or (keep_types and kind in keep_types):
            if (kind, None) not in out:
                out.append((kind, None))  # its values are the vehicle's state: compared where a test says
    return out


def as_set(pairs: Iterable[tuple[str, Any]]) -> set[tuple[str, Any]]:
    return set(pairs)


# ---------------------------------------------------------------------- vehicles


@dataclass
class Vehicles:
    sitl: Peer
    sim: Peer
    sitl_url: str
    sim_url: str
    sitl_url2: str
    sim_url2: str

    def both(self) -> list[tuple[str, Peer]]:
        return [("sitl", self.sitl), ("sim", self.sim)]


def _pair(folder: Path, vehicle_type: str = "copter") -> Iterator[Vehicles]:
    """A SITL and a simulator of one airframe at the same home, a ground station on each."""
    with pytest.MonkeyPatch.context() as env:
        env.setenv("VEHICLE", vehicle_type)  # start.sh's choice of binary and defaults
        instance = start_sitl(folder, speedup=SPEEDUP)
    # ready after 23 s of vehicle time, as SITL was at SPEEDUP=1
    config = SimulatorConfig(
        listen="tcpin:127.0.0.1:0",
        vehicle_type=vehicle_type,
        speedup=SPEEDUP,
        home=HOME,
        telemetry_max_hz=100.0,
        ready_after_s=23.0,
    )
    simulator = Simulator(config).start()
    try:
        sitl = Peer(instance.url)
        sim = Peer(simulator.connect_url)
        yield Vehicles(sitl, sim, instance.url, simulator.connect_url, instance.serial1_url, simulator.connect_url)
        sitl.close()
        sim.close()
    finally:
        simulator.stop()
        instance.stop()


@pytest.fixture(scope="module")
def vehicles(tmp_path_factory):
    yield from _pair(tmp_path_factory.mktemp("diff"))


def run_both(vehicles: Vehicles, script: Callable[[Peer], Any]) -> dict[str, Any]:
    return {name: script(peer) for name, peer in vehicles.both()}


def assert_same(results: dict[str, Any], what: str) -> None:
    assert results["sim"] == results["sitl"], f"{what}: the simulator differs from SITL"


# ---------------------------------------------------------------------- boot and arming


def test_arm_before_ready_is_refused_then_accepted(vehicles):
    """Arming right after boot: FAILED with an "Arm: ..." STATUSTEXT, until the EKF is ready."""
    first = {}
    for name, peer in vehicles.both():  # both at once, before either is ready
        got = replies(peer.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, window_s=0.5))
        texts = [r[1] for r in got if r[0] == "STATUSTEXT"]
        first[name] = ([r for r in got if r[0] == "COMMAND_ACK"], bool(texts) and all(t.startswith("Arm: ") for t in texts))

    def script(peer: Peer) -> Any:
        accepted = None
        for _ in range(200):
            out = replies(peer.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, window_s=0.2))
            if ("COMMAND_ACK", (M.MAV_CMD_COMPONENT_ARM_DISARM, M.MAV_RESULT_ACCEPTED)) in out:
                accepted = out
                break
        assert accepted is not None, "never armable"
        return as_set(accepted), as_set(replies(peer.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0)))

    assert first["sitl"] == ([("COMMAND_ACK", (M.MAV_CMD_COMPONENT_ARM_DISARM, M.MAV_RESULT_FAILED))], True)
    assert first["sim"] == first["sitl"]
    assert_same(run_both(vehicles, script), "arming once ready")


# ---------------------------------------------------------------------- storage

# Every command the simulator's ArduPilot table knows, a few it refuses, and the
# builder's and the readers' commands (waypoint, takeoff, change speed, RTL, land, loiter).
from sim.firmware.ardupilot import MISSION_RULES  # noqa: E402

COMMANDS = sorted(set(MISSION_RULES) | {M.MAV_CMD_CONDITION_CHANGE_ALT, 159, 9999, M.MAV_CMD_DO_SET_CAM_TRIGG_INTERVAL})


def test_every_command_is_stored_as_ardupilot_stores_it(vehicles):
    def script(peer: Peer) -> Any:
        out = {}
        for command in COMMANDS:
            for frame in (M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_FRAME_MISSION):
                ack = peer.upload([home_item(), item(1, command, frame)])
                stored = fields(peer.download()[1]) if ack.type == M.MAV_MISSION_ACCEPTED else None
                out[(command, frame)] = (ack.type, stored)
        return out

    results = run_both(vehicles, script)
    diffs = {k: (results["sitl"][k], results["sim"][k]) for k in results["sitl"] if results["sitl"][k] != results["sim"][k]}
    assert not diffs, f"stored differently (sitl, sim): {diffs}"


@pytest.mark.parametrize(
    "name, bad",
    [
        ("latitude 91", item(1, M.MAV_CMD_NAV_WAYPOINT, x=910_000_000)),
        ("longitude 181", item(1, M.MAV_CMD_NAV_WAYPOINT, y=1_810_000_000)),
        ("NaN altitude", item(1, M.MAV_CMD_NAV_WAYPOINT, z=math.nan)),
        ("NaN param1", item(1, M.MAV_CMD_NAV_WAYPOINT, params=(math.nan, 0, 0, 0))),
        ("NaN param4 (allowed)", item(1, M.MAV_CMD_NAV_WAYPOINT, params=(0, 0, 0, math.nan))),
        ("infinite param2", item(1, M.MAV_CMD_NAV_WAYPOINT, params=(0, math.inf, 0, 0))),
        ("unknown command", item(1, 31999)),
        ("body frame", item(1, M.MAV_CMD_NAV_WAYPOINT, frame=M.MAV_FRAME_BODY_NED)),
        ("jump to home", item(1, M.MAV_CMD_DO_JUMP, M.MAV_FRAME_MISSION, (0, 1, 0, 0))),
        ("jump past the end", item(1, M.MAV_CMD_DO_JUMP, M.MAV_FRAME_MISSION, (5, 1, 0, 0))),
        ("bad seq 0", item(0, M.MAV_CMD_NAV_WAYPOINT, x=910_000_000)),
    ],
)
def test_bad_item_gets_the_same_ack_and_leaves_the_same_mission(vehicles, name, bad):
    """A refused item ends the upload with its ACK; what was written before it stays (write-through)."""

    def script(peer: Peer) -> Any:
        assert peer.upload(mission(6, 0)).type == M.MAV_MISSION_ACCEPTED
        items = mission(6, 50)
        items[bad.seq if bad.seq == 0 else 3] = bad
        bad.seq = 0 if bad.seq == 0 else 3
        ack = peer.upload(items)
        kept = [(m.seq, m.param1, m.x - LAT) for m in peer.download()[1:]]
        return ack.type, kept

    assert_same(run_both(vehicles, script), name)


def test_abandoned_upload_leaves_the_same_mix(vehicles):
    """10 items, then 20 abandoned after 5: 10 items, 1-4 new and 5-9 old (the issue's case).
    About 18 s: an abandoned upload ends on each vehicle's own timeout (ArduPilot's 8 s)."""

    def script(peer: Peer) -> Any:
        assert peer.upload(mission(10, 0)).type == M.MAV_MISSION_ACCEPTED
        assert peer.upload(mission(20, 100), stop_after=5) is None
        # the vehicle asks again until it gives up
        end = peer.collect(12.0, keep={"MISSION_ACK", "STATUSTEXT"}, until=lambda m: m.get_type() == "MISSION_ACK")
        outcome = replies(end)
        after = [(m.seq, m.param1) for m in peer.download()]
        assert peer.upload(mission(5, 0)).type == M.MAV_MISSION_ACCEPTED
        assert peer.upload(mission(3, 200), stop_after=2) is None
        peer.collect(12.0, keep={"MISSION_ACK"}, until=lambda m: m.get_type() == "MISSION_ACK", then_s=0.0)
        shorter = [(m.seq, m.param1) for m in peer.download()]
        return outcome[-2:], after[1:], shorter[1:]

    results = run_both(vehicles, script)
    assert results["sitl"][1] == [(i, 100.0 + i) for i in range(1, 5)] + [(i, float(i)) for i in range(5, 10)]
    assert_same(results, "abandoned upload")


def test_protocol_edges(vehicles):
    """Wrong seq, the uploader's own cancel ACK, a second station, downloads and clears during an upload."""

    def script(peer: Peer) -> Any:
        other = Peer(vehicles.sitl_url2 if peer is vehicles.sitl else vehicles.sim_url2, sysid=254)
        try:
            other.drain()
            out = []
            assert peer.upload(mission(4, 0)).type == M.MAV_MISSION_ACCEPTED
            assert peer.upload(mission(6, 10), stop_after=2) is None
            # (SITL gives up 8 s of its time = 0.8 s after the last item: short windows, replies
            # on loopback take milliseconds)
            req = {"MISSION_ACK", "MISSION_COUNT", "MISSION_ITEM_INT"}
            out.append(replies(peer.exchange(waypoint(4, 14), 0.05, keep=req)))  # wrong seq: INVALID_SEQUENCE
            out.append(replies(peer.exchange(M.MAVLink_mission_ack_message(1, 1, 15, 0), 0.05, keep=req)))  # ignored
            out.append(replies(peer.exchange(M.MAVLink_mission_request_list_message(1, 1, 0), 0.05, keep=req)))
            other.send(M.MAVLink_mission_count_message(1, 1, 3, 0))
            out.append(replies(other.collect(0.05, keep=req)))  # DENIED
            other.send(M.MAVLink_mission_clear_all_message(1, 1, 0))
            out.append(replies(other.collect(0.05, keep=req)))  # DENIED, ERROR
            out.append(replies(peer.exchange(waypoint(2, 12), 0.05, keep={"MISSION_ACK"})))  # the upload goes on
            out.append(replies([peer.clear()]))  # the uploader's clear ends it
            out.append(replies(peer.exchange(waypoint(3, 13), 0.1)))  # stray item: ERROR
            out.append(len(peer.download()))
            return out
        finally:
            other.close()

    assert_same(run_both(vehicles, script), "protocol edges")


def test_downloads_clear_and_capacity(vehicles):
    def script(peer: Peer) -> Any:
        out = []
        assert peer.upload(mission(3, 0)).type == M.MAV_MISSION_ACCEPTED
        home = peer.download()[0]
        out.append((home.frame, home.command, home.z != 0.0))
        out.append(replies(peer.exchange(M.MAVLink_mission_request_int_message(1, 1, 7, 0))))
        legacy = peer.exchange(M.MAVLink_mission_request_message(1, 1, 1, 0), keep={"MISSION_ITEM"})
        out.append([(m.get_type(), m.command, round(m.x, 5), round(m.y, 5), round(m.z, 2)) for m in legacy])
        out.append(replies([peer.clear(255)]))
        out.append(replies([peer.clear(0)]))
        out.append(len(peer.download()))
        out.append(replies(peer.exchange(M.MAVLink_mission_request_int_message(1, 1, 0, 0)))[0][0])
        out.append(replies(peer.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_MISSION_CURRENT)))
        for mission_type in (0, 1, 2):
            peer.send(M.MAVLink_mission_count_message(1, 1, 2000, mission_type))
            out.append(replies(peer.collect(0.2, keep={"MISSION_ACK", "STATUSTEXT"})))
        assert replies([peer.upload([])]) == [("MISSION_ACK", (0, 0))]
        return out

    assert_same(run_both(vehicles, script), "downloads, clear, capacity")


def test_fence_and_rally(vehicles):
    def script(peer: Peer) -> Any:
        fence = [
            item(
                i,
                M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
                M.MAV_FRAME_GLOBAL,
                (4, 2.5, 3.5, 4.5),
                LAT + dx,
                LON + dy,
                7.5,
                1,
            )
            for i, (dx, dy) in enumerate([(0, 0), (1000, 0), (1000, 1000), (0, 1000)])
        ]
        fence += [
            item(4, M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, (25.7, 1, 2, 3), mission_type=1),
            item(5, M.MAV_CMD_NAV_FENCE_RETURN_POINT, M.MAV_FRAME_GLOBAL, (1, 2, 3, 4), mission_type=1),
        ]
        rally = [
            item(0, M.MAV_CMD_NAV_RALLY_POINT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, mission_type=2),
            item(1, M.MAV_CMD_NAV_RALLY_POINT, M.MAV_FRAME_GLOBAL, z=-5.7, mission_type=2),
        ]
        out = [
            peer.upload(fence, 1).type,
            [fields(m) for m in peer.download(1)],
            peer.upload(rally, 2).type,
            [fields(m) for m in peer.download(2)],
        ]
        for bad in (
            item(0, M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, M.MAV_FRAME_MISSION, mission_type=1),
            item(0, M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, M.MAV_FRAME_GLOBAL, x=910_000_000, mission_type=1),
            item(0, M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_GLOBAL, mission_type=1),
        ):
            out.append(peer.upload([bad], 1).type)
        for bad in (
            item(0, M.MAV_CMD_NAV_RALLY_POINT, z=40000.0, mission_type=2),
            item(0, M.MAV_CMD_NAV_RALLY_POINT, x=910_000_000, mission_type=2),
            item(0, M.MAV_CMD_NAV_WAYPOINT, mission_type=2),
        ):
            out.append(peer.upload([bad], 2).type)
        out.append(peer.upload(fence[:2], 1).type)  # a polygon short of its vertices
        out.append(len(peer.download(1)))  # the fence is atomic: unchanged
        out.append(replies([peer.clear(1)]))
        out.append(replies([peer.clear(2)]))
        return out

    results = run_both(vehicles, script)
    diffs = [(i, a, b) for i, (a, b) in enumerate(zip(results["sitl"], results["sim"], strict=True)) if a != b]
    assert not diffs, f"fence and rally (index, sitl, sim): {diffs}"


# ---------------------------------------------------------------------- streams and commands


# SITL sends HOME_POSITION once, when home gets set (some 2 s of wall time after boot at
# SPEEDUP 10): not a stream, and whether it falls in a window depends on when the test runs.
STREAMED = SIMULATED - {"HOME_POSITION"}


def test_streams_only_when_asked(vehicles):
    # About 25 s: each stream request is watched for a second of wall time on both vehicles
    # (telemetry rates cannot be seen faster than they are sent).
    def script(peer: Peer) -> Any:
        out = []
        fresh = {m.get_type() for m in peer.collect(1.0)} & STREAMED
        out.append(sorted(fresh))
        peer.send(M.MAVLink_request_data_stream_message(1, 1, M.MAV_DATA_STREAM_POSITION, 2, 1))
        out.append(sorted({m.get_type() for m in peer.collect(1.0)} & STREAMED))
        peer.send(M.MAVLink_request_data_stream_message(1, 1, M.MAV_DATA_STREAM_ALL, 0, 0))
        peer.collect(0.5)
        out.append(sorted({m.get_type() for m in peer.collect(0.5)} & STREAMED))
        for stream_id in (M.MAV_DATA_STREAM_EXTENDED_STATUS, M.MAV_DATA_STREAM_EXTRA1, M.MAV_DATA_STREAM_EXTRA2):
            peer.send(M.MAVLink_request_data_stream_message(1, 1, stream_id, 2, 1))
            out.append(sorted({m.get_type() for m in peer.collect(1.0)} & STREAMED))
            peer.send(M.MAVLink_request_data_stream_message(1, 1, stream_id, 0, 0))
            peer.collect(0.5)
        mid = M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE
        out.append(replies(peer.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, mid, 1e6, window_s=1.0), None))
        # Its own answers only: EXTENDED_SYS_STATE streams at 1 Hz of vehicle time now, so whether
        # one falls in the window depends on how well SITL keeps up (under load it did not).
        answer = {"MESSAGE_INTERVAL", "COMMAND_ACK"}
        out.append([r for r in replies(peer.command(M.MAV_CMD_GET_MESSAGE_INTERVAL, mid), None) if r[0] in answer])
        out.append(
            replies(
                peer.exchange(
                    M.MAVLink_command_long_message(1, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, mid, -1, 0, 0, 0, 0, 0),
                    keep={"COMMAND_ACK"},
                )
            )
        )
        out.append(replies(peer.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 1e6)))
        out.append(replies(peer.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, -5)))
        for requested in (
            M.MAVLINK_MSG_ID_HOME_POSITION,
            M.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
            9999,
            M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
            M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
        ):
            out.append(as_set(replies(peer.command(M.MAV_CMD_REQUEST_MESSAGE, requested))))
        out.append(
            as_set(
                replies(
                    peer.command(
                        M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
                    )
                )
            )
        )
        peer.collect(0.5)
        return out

    results = run_both(vehicles, script)
    assert results["sitl"][0] == [], "SITL streamed before it was asked"
    assert_same(results, "stream requests")


def test_commands_and_set_current(vehicles):
    def script(peer: Peer) -> Any:
        out = []
        items = [
            home_item(),
            item(1, M.MAV_CMD_NAV_TAKEOFF, params=(0, 0, 0, 0), z=10.0),
            waypoint(2, 30),
            item(3, M.MAV_CMD_NAV_RETURN_TO_LAUNCH, M.MAV_FRAME_MISSION, (0, 0, 0, 0), 0, 0, 0.0),
        ]
        assert peer.upload(items).type == M.MAV_MISSION_ACCEPTED
        set_mode = M.MAV_CMD_DO_SET_MODE
        out.append(as_set(replies(peer.command(set_mode, 1, 3))))  # AUTO
        out.append(as_set(replies(peer.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1))))  # not armable in AUTO
        out.append(as_set(replies(peer.command(set_mode, 1, 0))))  # STABILIZE
        out.append(as_set(replies(peer.exchange(M.MAVLink_mission_set_current_message(1, 1, 2)))))
        out.append(as_set(replies(peer.exchange(M.MAVLink_mission_set_current_message(1, 1, 9)))))
        out.append(as_set(replies(peer.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 9))))
        out.append(as_set(replies(peer.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10))))  # disarmed
        out.append(as_set(replies(peer.command(set_mode, 1, 99))))
        out.append(as_set(replies(peer.command(31999))))
        out.append(as_set(replies(peer.command(set_mode, 1, 9))))  # LAND
        out.append(as_set(replies(peer.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1))))  # not armable in LAND
        out.append(as_set(replies(peer.command(set_mode, 1, 0))))
        out.append(as_set(replies(peer.command(M.MAV_CMD_MISSION_START, 0, 0))))  # disarmed: AUTO, mission runs
        out.append(as_set(replies(peer.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 3))))
        out.append(replies([peer.clear()]))  # the mission runs: ERROR
        out.append(as_set(replies(peer.command(set_mode, 1, 0))))
        out.append(replies([peer.clear()]))
        out.append(as_set(replies(peer.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_MISSION_CURRENT))))
        out.append(as_set(replies(peer.command(M.MAV_CMD_MISSION_START, 0, 0, window_s=0.6))))  # no mission
        return out

    assert_same(run_both(vehicles, script), "commands and set-current")


# ---------------------------------------------------------------------- flight


def test_a_short_mission_is_reported_alike(vehicles):
    """Takeoff, change speed, two waypoints, land: texts, reached items, states, landing.
    About 16 s: a real flight on both vehicles, SITL at SPEEDUP 10."""

    def script(peer: Peer) -> Any:
        items = [
            home_item(),
            item(1, M.MAV_CMD_NAV_TAKEOFF, params=(0, 0, 0, 0), z=10.0),
            item(2, M.MAV_CMD_DO_CHANGE_SPEED, M.MAV_FRAME_MISSION, (1, 8, -1, 0), 0, 0, 0.0),
            item(3, M.MAV_CMD_NAV_WAYPOINT, params=(0, 2, 0, 0), x=LAT + 3000, z=10.0),
            item(4, M.MAV_CMD_NAV_WAYPOINT, params=(0, 2, 0, 0), x=LAT + 3000, y=LON + 3000, z=10.0),
            item(5, M.MAV_CMD_NAV_LAND, params=(0, 0, 0, 0), x=LAT + 3000, y=LON + 3000, z=0.0),
        ]
        assert peer.upload(items).type == M.MAV_MISSION_ACCEPTED
        peer.command(M.MAV_CMD_DO_SET_MODE, 1, 0)
        peer.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 2.5e5)
        peer.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_HEARTBEAT, 1e5)  # sim: 1 Hz of wall time
        peer.send(M.MAVLink_request_data_stream_message(1, 1, M.MAV_DATA_STREAM_EXTENDED_STATUS, 1, 1))
        for _ in range(60):
            # SITL accepts arming a little before AUTO has the position it needs: try again then
            for _ in range(100):
                if ("COMMAND_ACK", (400, 0)) in replies(peer.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, window_s=0.2)):
                    break
            # armed on the ground, before the start; not for long: ArduCopter disarms a copter left
            # on the ground for 10 s of its time (1 s here)
            events: list[Any] = []
            end = time.monotonic() + 0.4
            while time.monotonic() < end:
                msg = peer.conn.recv_match(type=["HEARTBEAT", "EXTENDED_SYS_STATE"], blocking=True, timeout=0.05)
                if msg is not None and msg.get_type() == "HEARTBEAT":
                    events.append(("HEARTBEAT", (msg.base_mode, msg.custom_mode, msg.system_status)))
                elif msg is not None:
                    events.append(("EXTENDED_SYS_STATE", msg.landed_state))
            peer.send(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0, 0, 0))
            keep = {"STATUSTEXT", "COMMAND_ACK", "MISSION_CURRENT", "EXTENDED_SYS_STATE", "HEARTBEAT"}
            started = peer.collect(0.3, keep=keep, noise=True)
            for msg in started:
                if msg.get_type() == "HEARTBEAT":
                    events.append(("HEARTBEAT", (msg.base_mode, msg.custom_mode, msg.system_status)))
                elif msg.get_type() == "EXTENDED_SYS_STATE":
                    events.append(("EXTENDED_SYS_STATE", msg.landed_state))
                else:
                    events += replies([msg])
            if not any(m.get_type() == "STATUSTEXT" and "requires position" in m.text for m in started):
                break
            peer.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0)
            time.sleep(0.5)
        end = time.monotonic() + 30.0
        while time.monotonic() < end:
            msg = peer.conn.recv_match(blocking=True, timeout=0.05)
            if msg is None:
                continue
            kind = msg.get_type()
            if kind == "HEARTBEAT":
                events.append(("HEARTBEAT", (msg.base_mode, msg.custom_mode, msg.system_status)))
            elif kind == "EXTENDED_SYS_STATE":
                events.append((kind, msg.landed_state))
            elif kind in ("STATUSTEXT", "MISSION_ITEM_REACHED", "MISSION_CURRENT", "COMMAND_ACK"):
                events += replies([msg])
            if ("STATUSTEXT", "Disarming motors") in events:
                break
        peer.collect(1.0)
        events += replies(peer.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_MISSION_CURRENT))
        peer.send(M.MAVLink_request_data_stream_message(1, 1, M.MAV_DATA_STREAM_ALL, 0, 0))
        peer.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, -1)
        peer.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_HEARTBEAT, 0)
        peer.command(M.MAV_CMD_DO_SET_MODE, 1, 0)
        return events

    results = run_both(vehicles, script)
    # compare the order of what each kind of report says, kind by kind
    for kind in ("STATUSTEXT", "MISSION_ITEM_REACHED", "MISSION_CURRENT", "EXTENDED_SYS_STATE", "HEARTBEAT"):
        sitl, sim = (
            [e for i, e in enumerate(events) if e[0] == kind and e not in events[max(0, i - 1) : i]]
            for events in (results["sitl"], results["sim"])
        )
        sitl, sim = (_changes(x) for x in (sitl, sim))
        if kind == "HEARTBEAT":
            sitl = KNOWN["spool-up"](sitl)
        if kind == "MISSION_CURRENT":
            # The 1 Hz stream from before the start may or may not fall in the window read
            # after MISSION_START (on either vehicle): the flight's own reports begin at ACTIVE.
            sitl, sim = (_from_active(x) for x in (sitl, sim))
        assert sim == sitl, f"{kind} during the flight: sim {sim}, sitl {sitl}"


def _from_active(reports: list[Any]) -> list[Any]:
    """MISSION_CURRENT reports from the first with mission_state ACTIVE on."""
    for i, (_, fields) in enumerate(reports):
        if fields[2] == M.MISSION_STATE_ACTIVE:
            return reports[i:]
    return reports


def _without_spool_up(heartbeats: list[Any]) -> list[Any]:
    """ArduCopter spools its motors up for a few seconds in AUTO before it leaves the ground
    (HEARTBEAT STANDBY in AUTO, then ACTIVE); the simulated copter climbs in its first step."""
    out = []
    for i, hb in enumerate(heartbeats):
        nxt = heartbeats[i + 1] if i + 1 < len(heartbeats) else None
        spooling = (
            nxt is not None and hb[1][2] == M.MAV_STATE_STANDBY and nxt[1][2] == M.MAV_STATE_ACTIVE and hb[1][:2] == nxt[1][:2]
        )
        if not spooling:
            out.append(hb)
    return _changes(out)


# Differences kept on purpose (the README's "Known differences from ArduPilot SITL"), as
# normalisations applied to SITL's side before comparing.
KNOWN: dict[str, Callable[[list[Any]], list[Any]]] = {"spool-up": _without_spool_up}


def _changes(events: list[Any]) -> list[Any]:
    """Consecutive repeats dropped: the sequence of what a report said."""
    return [e for i, e in enumerate(events) if i == 0 or events[i - 1] != e]


# ---------------------------------------------------------------------- parameters

from sim.firmware.ardupilot import COPTER_PARAMS, PLANE_PARAMS  # noqa: E402

ARDUPLANE = _CONFTEST.ARDUPILOT_DIR / "arduplane"


@pytest.fixture(scope="module")
def planes(tmp_path_factory):
    """ArduPlane SITL (its plane.parm) and the simulator's ArduPlane."""
    if not ARDUPLANE.exists():
        pytest.skip(f"ArduPlane SITL not found: {ARDUPLANE} does not exist")
    yield from _pair(tmp_path_factory.mktemp("diffplane"), "plane")


def param_exchange(peer: Peer, msg: Any, names: Iterable[str] = (), window_s: float = 0.5, until: int = 1) -> list[Any]:
    """Send one parameter message; the PARAM_VALUEs and PARAM_ERRORs that come back, ending
    ``until`` replies in or after the window. A PARAM_VALUE with index 65535 counts only when
    it names one of ``names``: SITL sends such notifications of values it changes itself
    (STAT_RUNTIME, BARO1_GND_PRESS, MIS_TOTAL, EK3_SRC1_POSXY ...) whenever it likes."""
    wanted = set(names)
    peer.drain()
    peer.send(msg)
    out: list[Any] = []
    end = time.monotonic() + window_s
    while time.monotonic() < end and len(out) < until:
        got = peer.conn.recv_match(type=["PARAM_VALUE", "PARAM_ERROR"], blocking=True, timeout=0.02)
        if got is None:
            continue
        if got.get_type() == "PARAM_VALUE" and (got.param_index == 65535) and got.param_id not in wanted:
            continue
        if got.get_type() == "PARAM_VALUE" and wanted and got.param_id not in wanted:
            continue
        out.append(got)
    return out


def value_fields(msg: Any) -> tuple[Any, ...]:
    """What a PARAM_VALUE says, the count aside (SITL holds some 1400 parameters, the simulator
    its table's); or a PARAM_ERROR."""
    if msg.get_type() == "PARAM_ERROR":
        return msg.get_type(), msg.param_id, msg.param_index, msg.error, msg.target_system, msg.target_component
    return msg.get_type(), msg.param_id, round(msg.param_value, 5), msg.param_type, msg.param_index


def read_msg(name: str = "", index: int = -1) -> Any:
    return M.MAVLink_param_request_read_message(1, 1, name.encode(), index)


def set_msg(name: str, value: float, mav_type: int) -> Any:
    return M.MAVLink_param_set_message(1, 1, name.encode(), value, mav_type)


@pytest.mark.parametrize("which, table", [("vehicles", COPTER_PARAMS), ("planes", PLANE_PARAMS)])
def test_parameters_read_by_name_are_the_same(request, which, table):
    """Every parameter of the simulator's table, read by name: name, value, type, param_index 65535."""
    vehicles = request.getfixturevalue(which)

    def script(peer: Peer) -> Any:
        out = {}
        for spec in table:
            replies = param_exchange(peer, read_msg(spec.name), [spec.name], window_s=2.0)
            out[spec.name] = [value_fields(m) for m in replies]
        return out

    results = run_both(vehicles, script)
    diffs = {k: (results["sitl"][k], results["sim"][k]) for k in results["sitl"] if results["sitl"][k] != results["sim"][k]}
    assert not diffs, f"read by name (sitl, sim): {diffs}"


@pytest.mark.parametrize("which", ["vehicles", "planes"])
def test_parameter_list_index_and_unknown_names_behave_alike(request, which):
    """The list: param_count PARAM_VALUEs, indexes 0..count-1 once each, the table's defaults
    among them; a read by index answers with that index and the listed name; an unknown
    name, an index past the end and -2 get PARAM_ERROR DOES_NOT_EXIST; the old WPNAV_SPEED is
    unknown to 4.8."""
    vehicles = request.getfixturevalue(which)
    table = {s.name: s for s in (COPTER_PARAMS if which == "vehicles" else PLANE_PARAMS)}

    def script(peer: Peer) -> Any:
        peer.drain()
        peer.send(M.MAVLink_param_request_list_message(1, 1))
        listed: dict[int, Any] = {}
        count = None
        end = time.monotonic() + 30.0
        while time.monotonic() < end and (count is None or len(listed) < count):
            msg = peer.conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.05)
            if msg is None or msg.param_index == 65535:  # a by-name echo, not the list
                continue
            count = msg.param_count
            assert msg.param_index not in listed or listed[msg.param_index].param_id == msg.param_id
            listed[msg.param_index] = msg
        out = [sorted(listed) == list(range(count or 0)), {m.param_count for m in listed.values()} == {count}]
        by_name = {m.param_id: m for m in listed.values()}
        out.append({n: (round(by_name[n].param_value, 5), by_name[n].param_type) for n in table if n in by_name})
        for index in (0, (count or 1) - 1):
            (reply,) = param_exchange(peer, read_msg("", index), window_s=2.0)
            out.append((reply.param_index == index, reply.param_id == listed[index].param_id, reply.param_count == count))
        lower = next(iter(table)).lower()  # found whatever its case, answered as asked
        out.append([value_fields(m) for m in param_exchange(peer, read_msg(lower), [lower], window_s=2.0)])
        for msg in (read_msg("NO_SUCH_PARAM"), read_msg("WPNAV_SPEED"), read_msg("", -2)):
            out.append([value_fields(m) for m in param_exchange(peer, msg, window_s=2.0)])
        past_end = param_exchange(peer, read_msg("", count or 0), window_s=2.0)
        out.append([(m.get_type(), m.param_id, m.param_index == count, m.error) for m in past_end])
        out.append([value_fields(m) for m in param_exchange(peer, set_msg("NO_SUCH_PARAM", 5.0, 9), window_s=2.0)])
        return out

    results = run_both(vehicles, script)
    expected = {n: (round(s.default, 5), s.mav_type) for n, s in table.items()}
    assert results["sitl"][2] == expected, "the simulator's table is not what SITL lists"
    assert_same(results, "parameter list, read by index, unknown names")


@pytest.mark.parametrize(
    "which, name, mav_type, values",
    [
        ("vehicles", "WP_SPD", M.MAV_PARAM_TYPE_REAL32, (7.5, 10.0)),
        ("vehicles", "WP_YAW_BEHAVIOR", M.MAV_PARAM_TYPE_INT8, (300.0, -2.6, 1.995, math.nan, 2.0)),
        ("planes", "ROLL_LIMIT_DEG", M.MAV_PARAM_TYPE_REAL32, (500.0, 65.0)),
        ("planes", "WP_RADIUS", M.MAV_PARAM_TYPE_INT16, (40000.0, 50.0)),
        ("planes", "WP_RADIUS", M.MAV_PARAM_TYPE_REAL32, (60.4, 50.0)),  # the type sent is ignored
    ],
)
def test_param_set_is_stored_and_echoed_alike(request, which, name, mav_type, values):
    """Each PARAM_SET: the echo (value as stored, type, index 65535; NaN: PARAM_ERROR
    VALUE_OUT_OF_RANGE), then a read back; the last value puts the default back."""
    vehicles = request.getfixturevalue(which)

    def script(peer: Peer) -> Any:
        out = []
        for value in values:
            echo = param_exchange(peer, set_msg(name, value, mav_type), [name], window_s=2.0)
            back = param_exchange(peer, read_msg(name), [name], window_s=2.0)
            out.append(([value_fields(m) for m in echo], [value_fields(m) for m in back]))
        return out

    assert_same(run_both(vehicles, script), f"PARAM_SET {name}")


# ---------------------------------------------------------------------- arming checks a mission trips


def _arm_attempt(peer: Peer) -> tuple[int | None, list[tuple[int, str]]]:
    """One arm command: its COMMAND_ACK result and the "Arm: ..." texts with it."""
    got = peer.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, window_s=0.3)
    acks = [m.result for m in got if m.get_type() == "COMMAND_ACK"]
    texts = [(m.severity, m.text) for m in got if m.get_type() == "STATUSTEXT" and m.text.startswith("Arm: ")]
    return (acks[0] if acks else None), texts


def _set_and_wait(peer: Peer, name: str, value: float, mav_type: int) -> None:
    assert param_exchange(peer, set_msg(name, value, mav_type), [name], window_s=2.0), f"no echo for {name}"


def test_arduplane_refuses_a_mission_with_do_land_start_while_rtl_autoland_is_0(planes):
    """ArduPlane 4.6+: FAILED and CRITICAL "Arm: DO_LAND_START set and RTL_AUTOLAND disabled" on
    every attempt; RTL_AUTOLAND 2 arms it. An enabled polygon fence without a polygon: "Arm:
    Fences enabled, but none selected"."""
    land_start = "Arm: DO_LAND_START set and RTL_AUTOLAND disabled"

    def script(peer: Peer) -> Any:
        items = [
            home_item(),
            item(1, M.MAV_CMD_NAV_TAKEOFF, params=(15, 0, 0, 0), z=50.0),
            waypoint(2, 30),
            item(3, M.MAV_CMD_DO_LAND_START, M.MAV_FRAME_GLOBAL, (0, 0, 0, 0), 0, 0, 0.0),
            item(4, M.MAV_CMD_NAV_LAND, params=(0, 0, 0, 0), z=0.0),
        ]
        assert peer.upload(items).type == M.MAV_MISSION_ACCEPTED
        out = []
        # until the EKF and the sensors have settled the refusals name them too (one text per
        # failed check); then the mission check is what is left
        for _ in range(120):
            result, texts = _arm_attempt(peer)
            if texts == [(M.MAV_SEVERITY_CRITICAL, land_start)]:
                break
            time.sleep(0.2)
        out.append((result, texts))
        out.append(_arm_attempt(peer))  # again
        _set_and_wait(peer, "RTL_AUTOLAND", 2, M.MAV_PARAM_TYPE_INT8)
        out.append(_arm_attempt(peer)[0])
        peer.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196)
        _set_and_wait(peer, "RTL_AUTOLAND", 0, M.MAV_PARAM_TYPE_INT8)
        _set_and_wait(peer, "FENCE_ENABLE", 1, M.MAV_PARAM_TYPE_INT8)
        assert peer.upload(items[:3]).type == M.MAV_MISSION_ACCEPTED
        out.append(_arm_attempt(peer))
        _set_and_wait(peer, "FENCE_ENABLE", 0, M.MAV_PARAM_TYPE_INT8)
        out.append(_arm_attempt(peer)[0])
        peer.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196)
        return out

    results = run_both(planes, script)
    assert results["sitl"][0] == (M.MAV_RESULT_FAILED, [(M.MAV_SEVERITY_CRITICAL, land_start)])
    assert_same(results, "arming with DO_LAND_START, and with an enabled fence")


def test_param_set_echo_reaches_every_link_and_capabilities_say_float(vehicles):
    """ArduPilot sends the echo of a PARAM_SET to every active link (send_to_active_channels),
    and its AUTOPILOT_VERSION announces PARAM_FLOAT (neither byte-wise nor C-cast)."""
    encoding = (
        M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
        | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
        | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
    )

    def script(peer: Peer) -> Any:
        other = Peer(vehicles.sitl_url2 if peer is vehicles.sitl else vehicles.sim_url2, sysid=254)
        try:
            assert param_exchange(other, read_msg("WP_SPD"), ["WP_SPD"], window_s=2.0)  # the link is active now
            other.drain()
            mine = param_exchange(peer, set_msg("WP_SPD", 8.0, M.MAV_PARAM_TYPE_REAL32), ["WP_SPD"], window_s=2.0)
            theirs = other.wait("PARAM_VALUE", 2.0, cond=lambda m: m.param_id == "WP_SPD")
            param_exchange(peer, set_msg("WP_SPD", 10.0, M.MAV_PARAM_TYPE_REAL32), ["WP_SPD"], window_s=2.0)
            version = [
                m
                for m in peer.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
                if m.get_type() == "AUTOPILOT_VERSION"
            ]
            return (
                [value_fields(m) for m in mine],
                None if theirs is None else value_fields(theirs),
                [m.capabilities & encoding for m in version],
            )
        finally:
            other.close()

    results = run_both(vehicles, script)
    assert results["sitl"][2] == [M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT]
    assert_same(results, "PARAM_SET echo on a second link, parameter encoding")
