"""The simulator over real UDP and TCP sockets on 127.0.0.1, driven by pymavlink."""

from __future__ import annotations

import dataclasses
import math
import os
import socket
from collections.abc import Iterator

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from sim_helpers import HOME, Station, fence_items, item, square_mission, to_msg

from sim import MissionType, Simulator, SimulatorConfig, SimulatorCore
from sim.codec import extension_fields
from sim.server import TICK_S

M = mavlink
KEY = bytes(range(100, 132))


def config(listen: str = "udpin:127.0.0.1:0", **kw: object) -> SimulatorConfig:
    kw.setdefault("ready_after_s", 0.0)  # booted and ready: these tests arm at once
    return SimulatorConfig(listen=listen, home=HOME, **kw)  # type: ignore[arg-type]


@pytest.fixture(params=["udpin", "tcpin"])
def transport(request: pytest.FixtureRequest) -> str:
    return f"{request.param}:127.0.0.1:0"


@pytest.fixture
def sim(transport: str) -> Iterator[Simulator]:
    with Simulator(config(transport, speedup=20)) as s:
        yield s


@pytest.fixture
def gcs(sim: Simulator) -> Iterator[Station]:
    with Station(sim.connect_url) as st:
        st.hello()
        yield st


def test_binds_loopback_and_reports_the_actual_port(sim: Simulator) -> None:
    host, port = sim.address
    assert host == "127.0.0.1" and port > 0
    assert sim.connect_url.endswith(f"127.0.0.1:{port}")


def test_heartbeat_and_telemetry(gcs: Station) -> None:
    gcs.request_streams()
    hb = gcs.recv("HEARTBEAT", sysid=1)
    assert hb.type == M.MAV_TYPE_QUADROTOR and hb.autopilot == M.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.system_status == M.MAV_STATE_STANDBY
    assert hb.get_msgbuf()[0] == 0xFD  # MAVLink 2
    pos = gcs.recv("GLOBAL_POSITION_INT")
    assert pos.lat == pytest.approx(HOME[0] * 1e7, abs=10)
    assert pos.alt == pytest.approx(HOME[2] * 1000, abs=10)
    for name in ("SYS_STATUS", "GPS_RAW_INT", "ATTITUDE", "VFR_HUD", "MISSION_CURRENT"):
        gcs.recv(name)


def test_autopilot_version_on_request(gcs: Station) -> None:
    ack = gcs.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    version = gcs.recv("AUTOPILOT_VERSION")
    assert version.capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_INT


def test_upload_download_all_three_types_and_clear(sim: Simulator, gcs: Station) -> None:
    plans = {
        MissionType.MISSION: square_mission(8),
        MissionType.FENCE: fence_items(
            [[(HOME[0] + 0.001, HOME[1]), (HOME[0] + 0.002, HOME[1]), (HOME[0] + 0.002, HOME[1] + 0.001)]]
        ),
        MissionType.RALLY: [item(0, HOME[0] + 0.001, HOME[1], 40.0, command=M.MAV_CMD_NAV_RALLY_POINT, mission_type=2)],
    }
    v = sim.vehicle(1)
    for mission_type, items in plans.items():
        ack = gcs.upload(items, mission_type)
        assert ack.type == M.MAV_MISSION_ACCEPTED
        assert extension_fields(ack)["opaque_id"] == v.opaque_id(mission_type) != 0
    for mission_type, items in plans.items():
        back = gcs.download(mission_type)
        # ArduPilot gives *_INT frames back as the plain ones, MISSION_FRAME items with frame 0
        # and no position, and fence and rally items with autocontinue 0 (SITL)
        plain = {M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_MISSION: 0}
        expected = [
            dataclasses.replace(it, frame=plain.get(it.frame, it.frame), autocontinue=int(mission_type == 0)) for it in items
        ]
        if mission_type is MissionType.MISSION:
            assert back[1:] == expected[1:] and back[0].x == round(HOME[0] * 1e7)
        else:
            assert back == expected
        assert v.mission(mission_type) == back
    gcs.send(M.MAVLink_mission_clear_all_message(1, 1, MissionType.FENCE))
    assert gcs.recv("MISSION_ACK", cond=lambda m: m.mission_type == 1).type == 0
    assert v.mission(MissionType.FENCE) == []
    assert len(v.mission(MissionType.MISSION)) == len(plans[MissionType.MISSION])


def test_set_current(sim: Simulator, gcs: Station) -> None:
    gcs.upload(square_mission(6))
    ack = gcs.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 4)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    assert gcs.recv("MISSION_CURRENT", cond=lambda m: m.seq == 4).total == 8  # home excluded
    gcs.send(M.MAVLink_mission_set_current_message(1, 1, 2))
    gcs.recv("MISSION_CURRENT", cond=lambda m: m.seq == 2)
    assert sim.vehicle(1).current_seq == 2
    ack = gcs.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 40)
    assert ack.result == M.MAV_RESULT_DENIED  # ArduPilot: past the end, DENIED


@pytest.mark.parametrize(
    "firmware, vehicle_type, listen",
    [
        ("ardupilot", "copter", "udpin:127.0.0.1:0"),
        ("px4", "copter", "udpin:127.0.0.1:0"),
        ("ardupilot", "plane", "udpin:127.0.0.1:0"),
        ("ardupilot", "copter", "tcpin:127.0.0.1:0"),
    ],
)
def test_arm_auto_fly_land(firmware: str, vehicle_type: str, listen: str) -> None:
    side = 300.0 if vehicle_type == "plane" else 60.0
    items = square_mission(4, side_m=side, home_item=firmware == "ardupilot")
    cfg = config(listen, firmware=firmware, vehicle_type=vehicle_type, speedup=200)
    with Simulator(cfg) as s, Station(s.connect_url) as gcs:
        gcs.hello()
        assert gcs.upload(items).type == M.MAV_MISSION_ACCEPTED
        assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
        hb = gcs.recv("HEARTBEAT", cond=lambda m: m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
        # ArduPilot says ACTIVE only once airborne; PX4 as soon as it is armed
        assert hb.system_status == (M.MAV_STATE_STANDBY if firmware == "ardupilot" else M.MAV_STATE_ACTIVE)
        gcs.request_streams()
        ack = gcs.command(M.MAV_CMD_MISSION_START, 0, 0)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        first = 1 if firmware == "ardupilot" else 0
        reached = []
        while len(reached) < len(items) - first:
            reached.append(gcs.recv("MISSION_ITEM_REACHED", timeout=20).seq)
        assert reached == list(range(first, len(items)))
        gcs.recv("HEARTBEAT", timeout=10, cond=lambda m: not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
        v = s.vehicle()
        assert not v.armed and v.landed and v.mission_complete
        assert len(v.track) > 10
        end = v.track[-1]
        assert math.hypot((end.lat_deg - HOME[0]) * 111e3, (end.lon_deg - HOME[1]) * 91e3) < 150
        # the mission's 20 m, or the return altitude if higher: PX4's RTL_RETURN_ALT is 60 m
        # (ArduCopter's RTL_ALT_M 15 m is below it)
        top = 60.0 if firmware == "px4" else 20.0
        assert max(p.alt_m for p in v.track) == pytest.approx(top, abs=3.0)
        current = gcs.recv("MISSION_CURRENT", cond=lambda m: m.mission_state == 5)
        assert current.seq == len(items) - 1


class CoreStation:
    """A ground station wired straight to a SimulatorCore, on a fake wall clock."""

    PEER = ("udp", ("127.0.0.1", 45000))

    def __init__(self, core: SimulatorCore) -> None:
        self.core = core
        self.now_s = 0.0
        self._mav = M.MAVLink(None, 255, 190)
        self._parser = M.MAVLink(None)

    def send(self, msg: object) -> None:
        self.core.receive(self.PEER, msg.pack(self._mav), self.now_s)  # type: ignore[attr-defined]
        self._mav.seq = (self._mav.seq + 1) % 256

    def tick(self, wall_s: float = TICK_S) -> list:
        self.now_s += wall_s
        return [self._parser.decode(bytearray(data)) for peer, data in self.core.tick(self.now_s) if peer == self.PEER]

    def upload(self, items: list) -> int:
        self.send(M.MAVLink_mission_count_message(1, 1, len(items), 0))
        for _ in range(10 * len(items)):
            for msg in self.tick():
                if msg.get_type() == "MISSION_ACK":
                    return msg.type
                if msg.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
                    self.send(to_msg(items[msg.seq]))
        raise AssertionError("the upload did not end")

    def command(self, command: int, *params: float, patience_s: float = 60.0) -> None:
        """Send until ACCEPTED, one fake second apart (a vehicle may refuse to arm while it boots)."""
        for _ in range(int(patience_s)):
            self.send(M.MAVLink_command_long_message(1, 1, command, 0, *params, *[0] * (7 - len(params))))
            acks = [m for m in self.tick() if m.get_type() == "COMMAND_ACK" and m.command == command]
            if acks and acks[-1].result == M.MAV_RESULT_ACCEPTED:
                return
            self.tick(1.0)
        raise AssertionError(f"command {command} never accepted")


def test_speedup_flies_twenty_waypoints_at_the_asked_rate() -> None:
    """Simulated time runs at speed-up x wall time (a fake wall clock here: whether a
    real machine keeps up is a benchmark, bench/sim.py)."""
    lat0, lon0, _ = HOME
    items = [item(0, lat0, lon0, 0, frame=M.MAV_FRAME_GLOBAL), item(1, 0, 0, 30, command=M.MAV_CMD_NAV_TAKEOFF)]
    for k in range(20):  # a zig-zag, 100 m legs
        items.append(item(len(items), lat0 + 0.0009 * (k % 2), lon0 + 0.0011 * (k // 2), 30))
    items.append(item(len(items), 0, 0, 0, command=M.MAV_CMD_NAV_RETURN_TO_LAUNCH))
    core = SimulatorCore(config(speedup=100))
    gcs = CoreStation(core)
    gcs.tick()
    assert gcs.upload(items) == M.MAV_MISSION_ACCEPTED
    gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    ap = core.autopilots[1]
    wall0, sim0 = gcs.now_s, core.sim_time_s
    gcs.command(M.MAV_CMD_MISSION_START)
    while ap.armed and gcs.now_s - wall0 < 60:
        gcs.tick()
    wall, flown = gcs.now_s - wall0, core.sim_time_s - sim0
    assert ap.mission_complete and not ap.armed and ap.vehicle.landed
    assert flown > 200  # more than 2 km of legs at 10 m/s
    assert flown / wall == pytest.approx(100, rel=0.01)  # every step the clock owed, none more
    assert not core.behind


def test_several_vehicles_on_one_link() -> None:
    with Simulator(config(vehicles=3, sysid=7)) as s, Station(s.connect_url) as gcs:
        gcs.hello()
        seen = set()
        while seen != {7, 8, 9}:
            seen.add(gcs.recv("HEARTBEAT").get_srcSystem())
        assert gcs.upload(square_mission(2), target=8).type == 0
        assert [len(v.mission()) for v in s.vehicles()] == [0, 5, 0]  # no mission: count 0, no home
        assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, target=9).result == 0
        assert [v.armed for v in s.vehicles()] == [False, False, True]
        # A system id nobody has is ignored: no ACK, nothing changes.
        gcs.send(M.MAVLink_command_long_message(42, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
        assert gcs.maybe("COMMAND_ACK", 0.5) is None
        assert [v.armed for v in s.vehicles()] == [False, False, True]
        a, b = (s.vehicle(7).position, s.vehicle(8).position)
        assert (b.lon_deg - a.lon_deg) * 91e3 == pytest.approx(5.0, abs=0.5)


def test_signing_refuses_unsigned_wrong_and_replayed() -> None:
    disarm = M.MAVLink_command_long_message(1, 1, 400, 0, 0, 0, 0, 0, 0, 0, 0)
    with Simulator(config(signing_key=KEY)) as s:
        with Station(s.connect_url, key=KEY) as good:
            good.hello()
            hb = good.recv("HEARTBEAT")
            assert hb.get_msgbuf()[2] & 1  # our own messages are signed
            good.send(disarm)
            captured = bytes(disarm.get_msgbuf())  # a signed disarm, to replay below
            assert good.recv("COMMAND_ACK").result == 0
            assert good.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
        with Station(s.connect_url) as plain:
            plain.hello()
            plain.send(disarm)
            assert plain.maybe("COMMAND_ACK", 0.5) is None
        with Station(s.connect_url, key=bytes(32)) as wrong:
            wrong.send(disarm)
            assert wrong.maybe("COMMAND_ACK", 0.5) is None
        with Station(s.connect_url) as replay:
            replay.conn.write(captured)
            assert replay.maybe("COMMAND_ACK", 0.5) is None
        stats = s.vehicle().signing_stats
        assert stats.unsigned >= 2 and stats.bad_signature >= 1 and stats.replayed >= 1
        assert s.vehicle().armed  # none of the refused disarms got through


def test_garbage_does_not_crash(transport: str) -> None:
    with Simulator(config(transport)) as s:
        host, port = s.address
        packet = M.MAVLink_command_long_message(
            1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0
        ).pack(M.MAVLink(None, 255, 190))
        junk = [
            os.urandom(300),
            b"\xfd" * 40,
            packet[:9],
            packet[:-1] + b"\x00",
            bytes([0xFD, 200]) + os.urandom(30),
            b"\xfe\x05" + os.urandom(3),
        ]
        if transport.startswith("udp"):
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            for j in junk:
                sock.sendto(j, (host, port))
            sock.sendto(packet, (host, port))
            sock.settimeout(3)
            got = b""
            while b"\xfd" not in got or len(got) < 12:
                got, _ = sock.recvfrom(4096)
        else:
            sock = socket.create_connection((host, port))
            sock.sendall(b"".join(junk) + packet * 12)  # the stream resyncs after the junk
            sock.settimeout(3)
            got = sock.recv(4096)
        sock.close()
        assert got
        assert s.running and s.error is None
        assert s.call(lambda core: (core.stats.handler_errors, core.stats.framer_errors)) == (0, 0)


def test_lossy_link_upload_still_succeeds() -> None:
    faults = dict(drop=0.15, duplicate=0.1, reorder=0.1, delay_ms=10, seed=3)
    items = square_mission(10)
    with Simulator(config(**faults)) as s, Station(s.connect_url) as gcs:
        for _ in range(3):
            gcs.hello()
        ack = gcs.upload(items, timeout=30, resend_s=0.3)
        assert ack.type == M.MAV_MISSION_ACCEPTED
        stored = s.vehicle().mission()[1:]
        assert [(it.command, it.x, it.y, it.z) for it in stored] == [(it.command, it.x, it.y, it.z) for it in items[1:]]
        assert gcs.download(timeout=30)[1:] == stored
        ((inbound, outbound),) = s.call(lambda core: list(core.link_stats().values()))
        assert inbound.dropped > 0 and outbound.dropped > 0  # the link really was lossy


def test_second_station_denied_and_vanished_station_times_out() -> None:
    with Simulator(config()) as s, Station(s.connect_url) as first, Station(s.connect_url, sysid=250) as second:
        first.hello()
        second.hello()
        first.upload(square_mission(2))
        before = s.vehicle().mission()
        first.send(M.MAVLink_mission_count_message(1, 1, 5, 0))
        first.recv("MISSION_REQUEST", cond=lambda m: m.seq == 0)  # ArduPilot asks with MISSION_REQUEST
        first.send(M.MAVLink_mission_item_int_message(1, 1, 0, 0, 16, 0, 1, 0, 0, 0, 0, 0, 0, 0))
        first.recv("MISSION_REQUEST", cond=lambda m: m.seq == 1)
        second.send(M.MAVLink_mission_count_message(1, 1, 3, 0))
        assert second.recv("MISSION_ACK").type == M.MAV_MISSION_DENIED
        # The first station goes quiet: the vehicle re-requests each second, then cancels
        # 8 s after the last item.
        ack = first.recv("MISSION_ACK", timeout=15)
        assert ack.type == M.MAV_MISSION_OPERATION_CANCELLED
        # written through: seq 0 (home) was rewritten, the rest of the old mission is still there
        assert s.vehicle().mission() == before
        assert second.upload(square_mission(3)).type == M.MAV_MISSION_ACCEPTED


def test_fence_breach_is_reported_and_recorded() -> None:
    lat0, lon0, _ = HOME
    box = [
        (lat0 + 0.0003, lon0 - 0.0003),
        (lat0 + 0.0006, lon0 - 0.0003),
        (lat0 + 0.0006, lon0 + 0.0003),
        (lat0 + 0.0003, lon0 + 0.0003),
    ]
    mission = [
        item(0, lat0, lon0, 0, frame=M.MAV_FRAME_GLOBAL),
        item(1, 0, 0, 20, command=M.MAV_CMD_NAV_TAKEOFF),
        item(2, lat0 + 0.001, lon0, 20),  # straight through the box
        item(3, 0, 0, 0, command=M.MAV_CMD_NAV_RETURN_TO_LAUNCH),
    ]
    with Simulator(config(speedup=100)) as s, Station(s.connect_url) as gcs:
        gcs.hello()
        gcs.upload(fence_items([box]), MissionType.FENCE)
        gcs.upload(mission)
        gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        gcs.command(M.MAV_CMD_MISSION_START)
        text = gcs.recv("STATUSTEXT", timeout=20, cond=lambda m: "Fence" in m.text)
        assert "exclusion" in text.text
        breaches = s.vehicle().fence_breaches
        assert breaches and breaches[0].fence_index == 0
        assert lat0 + 0.00025 < breaches[0].lat_deg < lat0 + 0.00065


def test_udpout_sends_to_a_listening_station() -> None:
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()  # a free port for the station to listen on
    with Station(f"udpin:127.0.0.1:{port}") as gcs:
        with Simulator(config(f"udpout:127.0.0.1:{port}")) as s:
            assert s.connect_url == f"udpin:127.0.0.1:{port}"
            assert gcs.recv("HEARTBEAT", timeout=3).get_srcSystem() == 1  # unasked
            assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
