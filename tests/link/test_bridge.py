"""The bridge over real UDP sockets on 127.0.0.1, against the fake vehicle of link_fakes
served from a thread; plus the read-back comparison and the signing key file."""

from __future__ import annotations

import dataclasses
import socket
import threading
import time

import pytest
from link_fakes import FakeVehicle, mission
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from bcaca_mav.errors import ConfigError, LinkError, MissionTransferError
from bcaca_mav.link.bridge import Bridge, ItemReached, Position, StatusText, load_signing_key
from bcaca_mav.link.plugins import action as action_module
from bcaca_mav.link.results import MissionResult
from bcaca_mav.link.verify import item_differences, mission_differences
from bcaca_mav.mission.items import Firmware, Mission, MissionItem, MissionType

KEY = bytes(range(32))


class UdpVehicle:
    """FakeVehicle behind a UDP socket (the vehicle listens, the bridge connects out)."""

    def __init__(
        self,
        vehicle: FakeVehicle,
        *,
        autopilot=mavlink.MAV_AUTOPILOT_PX4,
        signing_key: bytes | None = None,
        alter=None,
        arm_refusals: int = 0,
        interval_result: int | None = 0,
        clock_speedup: float | None = None,
    ) -> None:
        self.clock_speedup = clock_speedup  # sends SYSTEM_TIME with a boot clock running this fast
        self.started = time.monotonic()
        self.vehicle = vehicle
        self.arm_refusals = arm_refusals  # arm commands refused with a PreArm STATUSTEXT first
        self.interval_result = interval_result  # COMMAND_ACK result for SET_MESSAGE_INTERVAL; None: no answer
        self.data_streams: list = []
        self.autopilot = autopilot
        self.alter = alter  # changes the stored items after each upload
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.02)
        self.url = f"udpout:127.0.0.1:{self.sock.getsockname()[1]}"
        self.mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        if signing_key is not None:
            self.mav.signing.secret_key = signing_key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = 1
            self.mav.signing.timestamp = int((time.time() - 1420070400) * 1e5)
        self.peer = None
        self.armed = False
        self.custom_mode = 0
        self.commands: list = []
        self._flight: list = []  # messages still to send, one per loop turn, when flying
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self._thread.join()
        self.sock.close()

    def _send(self, msgs) -> None:
        for msg in msgs:
            if isinstance(msg, _Disarm):
                self.armed = False
                # ArduPilot's STATUSTEXT about the disarm can trail the heartbeat that shows it.
                text = mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_INFO, b"Disarming motors")
                self._send([self._heartbeat(), text])
                continue
            if self.peer is not None:
                self.sock.sendto(msg.pack(self.mav), self.peer)
                self.mav.seq = (self.mav.seq + 1) % 256

    def _heartbeat(self):
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (128 if self.armed else 0)
        return mavlink.MAVLink_heartbeat_message(2, self.autopilot, base, self.custom_mode, 4, 3)

    def _loop(self) -> None:
        beat = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if now - beat > 0.1:
                beat = now
                self._send([self._heartbeat()])
                if self.clock_speedup is not None:
                    boot_ms = int((now - self.started) * 1000 * self.clock_speedup)
                    self._send([mavlink.MAVLink_system_time_message(0, boot_ms)])
            if self._flight:
                self._send([self._flight.pop(0)])
            try:
                data, self.peer = self.sock.recvfrom(4096)
            except TimeoutError:
                self._send(self.vehicle.poll(time.monotonic()))
                continue
            for msg in self.mav.parse_buffer(data) or []:
                self._send(self._handle(msg))
            self._send(self.vehicle.poll(time.monotonic()))

    def _fly(self, items) -> list:
        """The flight as ArduPilot reports it: MISSION_CURRENT.total leaves out home,
        the landed state comes in EXTENDED_SYS_STATE, time in time_boot_ms."""
        total = len(items) - 1 if self.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA else len(items)
        out = [mavlink.MAVLink_extended_sys_state_message(0, mavlink.MAV_LANDED_STATE_IN_AIR)]
        for seq, it in enumerate(items):
            out.append(mavlink.MAVLink_mission_current_message(seq, total))
            out.append(mavlink.MAVLink_global_position_int_message(1000 * seq, it.x, it.y, 0, int(it.z * 1000), 0, 0, 0, 0))
            out.append(mavlink.MAVLink_mission_item_reached_message(seq))
        last = items[-1]
        out.append(mavlink.MAVLink_global_position_int_message(1000 * len(items), last.x, last.y, 0, 0, 0, 0, 0, 0))
        out.append(mavlink.MAVLink_extended_sys_state_message(0, mavlink.MAV_LANDED_STATE_ON_GROUND))
        out.append(_Disarm())
        return out

    def _handle(self, msg) -> list:
        if msg.get_type() == "REQUEST_DATA_STREAM":
            self.data_streams.append((msg.req_stream_id, msg.req_message_rate, msg.start_stop))
            return []
        if msg.get_type() == "COMMAND_LONG":
            self.commands.append(msg)
            if msg.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
                return (
                    []
                    if self.interval_result is None
                    else [mavlink.MAVLink_command_ack_message(msg.command, self.interval_result)]
                )
            if msg.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM and msg.param1 == 1 and self.arm_refusals > 0:
                self.arm_refusals -= 1
                text = mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_CRITICAL, b"PreArm: Need 3D Fix")
                return [text, mavlink.MAVLink_command_ack_message(msg.command, mavlink.MAV_RESULT_FAILED)]
            if msg.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
                self.armed = msg.param1 == 1
            elif msg.command == mavlink.MAV_CMD_DO_SET_MODE:
                self.custom_mode = int(msg.param2)
            elif msg.command == mavlink.MAV_CMD_MISSION_START:
                self.custom_mode = 3  # ArduCopter AUTO: MISSION_START switches into it
                self._flight = self._fly(self.vehicle.stored[0])
            return [mavlink.MAVLink_command_ack_message(msg.command, 0), self._heartbeat()]
        before = dict(self.vehicle.stored)
        out = self.vehicle.receive(msg, time.monotonic())
        if self.alter is not None:
            for mt, items in self.vehicle.stored.items():
                if items and items is not before.get(mt):
                    self.vehicle.stored[mt] = self.alter(items)
        return out


class _Disarm:
    """A step of the scripted flight: disarm (and say so in a heartbeat)."""


@pytest.fixture
def px4():
    v = UdpVehicle(FakeVehicle())
    yield v
    v.close()


def connect(v: UdpVehicle, **kw) -> Bridge:
    return Bridge.connect(v.url, timeout_s=3.0, **kw)


def test_connect_detects_the_target_and_firmware(px4):
    with connect(px4) as b:
        assert (b.target_system, b.target_component) == (1, 1)
        assert b.firmware is Firmware.PX4 and not b.home_at_seq0


def test_connect_ardupilot_has_home_at_seq0():
    v = UdpVehicle(FakeVehicle(), autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)
    try:
        with connect(v) as b:
            assert b.firmware is Firmware.ARDUPILOT and b.home_at_seq0
    finally:
        v.close()


def test_connect_times_out_without_a_vehicle():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as quiet:
        quiet.bind(("127.0.0.1", 0))
        port = quiet.getsockname()[1]
        with pytest.raises(LinkError, match="no HEARTBEAT"):
            Bridge.connect(f"udpout:127.0.0.1:{port}", timeout_s=0.3)


def test_unknown_url_is_a_config_error():
    with pytest.raises(ConfigError, match="unknown link"):
        Bridge.connect("carrier-pigeon:1", timeout_s=0.1)


def test_upload_download_all_three_types(px4):
    plan = Mission(items=mission(30), fence=mission(5), rally=mission(2), firmware=Firmware.PX4)
    with connect(px4) as b:
        report = b.upload(plan)
        assert report.verified
        assert report.counts == {MissionType.MISSION: 30, MissionType.FENCE: 5, MissionType.RALLY: 2}
        got = b.download()
    assert (got.items, got.fence, got.rally) == (plan.items, plan.fence, plan.rally)


def test_verification_catches_a_changed_mission():
    def shift_one(items):
        items = list(items)
        items[3] = dataclasses.replace(items[3], x=items[3].x + 1)
        return items

    v = UdpVehicle(FakeVehicle(), alter=shift_one)
    try:
        with connect(v) as b, pytest.raises(MissionTransferError) as info:
            b.upload(Mission(items=mission(10), firmware=Firmware.PX4))
    finally:
        v.close()
    err = info.value
    assert (err.result, err.phase, err.stopped_at) == (MissionResult.MISMATCH, "verify", 3)
    assert "item 3: x" in str(err)


def test_verify_catches_a_mission_changed_later(px4):
    plan = Mission(items=mission(8), firmware=Firmware.PX4)
    with connect(px4) as b:
        b.upload(plan)
        px4.vehicle.stored[0][5] = dataclasses.replace(plan.items[5], z=plan.items[5].z + 1.0)
        with pytest.raises(MissionTransferError, match="item 5: z") as info:
            b.verify(plan)
    assert info.value.result is MissionResult.MISMATCH


def test_rejected_upload_says_the_previous_mission_stays(px4):
    px4.vehicle.capacity = 5
    with connect(px4) as b, pytest.raises(MissionTransferError) as info:
        b.upload(Mission(items=mission(10), firmware=Firmware.PX4))
    assert info.value.result is MissionResult.NO_SPACE
    assert "still holds its previous mission (0 items)" in str(info.value)
    assert info.value.outcome.previous_intact


def test_clear_and_set_current(px4):
    fence = tuple(MissionItem(command=5001, frame=5, param1=3, x=x, y=y) for x, y in ((0, 0), (10, 0), (0, 10)))
    rally = (MissionItem(command=5100, frame=6, x=5, y=5, z=30.0),)
    with connect(px4) as b:
        b.upload(Mission(items=mission(6), fence=fence, rally=rally, firmware=Firmware.PX4), verify=False)
        assert [len(px4.vehicle.stored[mt]) for mt in (0, 1, 2)] == [6, 3, 1]  # something to clear, of every type
        b.set_current(4)
        assert px4.vehicle.current == 4
        b.clear()
        assert px4.vehicle.stored == {0: [], 1: [], 2: []}


def test_arm_is_a_confirmed_command(px4):
    with connect(px4) as b:
        b.arm()
        assert b.armed
        assert px4.commands[-1].command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM


def test_signed_link_both_ways(tmp_path):
    keyfile = tmp_path / "key.txt"
    keyfile.write_text(KEY.hex()[:32] + "\n  " + KEY.hex()[32:] + "\n")
    v = UdpVehicle(FakeVehicle(), signing_key=KEY)
    try:
        with connect(v, signing_key=keyfile) as b:
            assert b.upload(Mission(items=mission(5), firmware=Firmware.PX4)).verified
    finally:
        v.close()


def test_signed_bridge_ignores_an_unsigned_vehicle(px4):
    with pytest.raises(LinkError, match="no HEARTBEAT"):
        Bridge.connect(px4.url, timeout_s=0.5, signing_key=KEY)


@pytest.mark.parametrize("text", ["abc", "zz" * 32, "00" * 33])
def test_malformed_signing_key_names_the_file(tmp_path, text):
    path = tmp_path / "bad.key"
    path.write_text(text)
    with pytest.raises(ConfigError, match="bad.key"):
        load_signing_key(path)


def test_missing_signing_key_names_the_file(tmp_path):
    with pytest.raises(ConfigError, match="nope.key"):
        load_signing_key(tmp_path / "nope.key")


# -- the read-back comparison ---------------------------------------------------------

WP = MissionItem(command=16, frame=6, param1=2.0, x=473977123, y=85455123, z=42.37)


@pytest.mark.parametrize(
    "got, ok",
    [
        (dataclasses.replace(WP, z=42.37 + 0.004), False),  # kept as sent: exact
        (dataclasses.replace(WP, z=42.38 + 0.001), False),
        (dataclasses.replace(WP, x=WP.x + 1), False),  # lat/lon ints are exact
        (dataclasses.replace(WP, frame=3), True),  # GLOBAL_RELATIVE_ALT_INT -> float twin
        (dataclasses.replace(WP, frame=0), False),
        (dataclasses.replace(WP, current=True), True),
        (dataclasses.replace(WP, param2=1.0), False),
        (dataclasses.replace(WP, command=17), False),
    ],
    ids=["alt-cm", "alt-2cm", "lat", "frame-twin", "frame", "current", "param2", "command"],
)
def test_item_differences(got, ok):
    assert (item_differences(WP, got) == []) is ok


def test_ardupilot_keeps_altitude_in_centimetres():
    assert item_differences(WP, dataclasses.replace(WP, z=42.37 + 0.004), ardupilot=True) == []
    assert item_differences(WP, dataclasses.replace(WP, z=42.38 + 0.001), ardupilot=True) != []


def test_ardupilot_waypoint_keeps_only_whole_seconds():
    sent = dataclasses.replace(WP, param1=2.7, param2=5.0)
    got = dataclasses.replace(WP, param1=2.0, param2=0.0)
    assert item_differences(sent, got, ardupilot=True) == []
    assert item_differences(sent, got) != []


def test_ardupilot_home_content_is_skipped():
    home_sent = MissionItem(command=16, frame=0)
    home_got = dataclasses.replace(home_sent, x=1, y=2, z=3.0)
    assert mission_differences([home_sent, WP], [home_got, WP], ardupilot=True) == []
    assert mission_differences([home_sent, WP], [home_got, WP]) != []
    assert mission_differences([WP], [WP, WP]) == ["1 items sent, 2 on the vehicle"]


def test_fly_and_monitor_until_disarmed():
    v = UdpVehicle(FakeVehicle(), autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)
    events = []
    try:
        with connect(v) as b:
            plan = Mission(items=mission(4), firmware=Firmware.ARDUPILOT)
            b.upload(plan)
            b.arm()
            b.start_mission()
            assert b.mode == "AUTO"
            report = b.monitor(timeout_s=10.0, on_event=events.append, mission=plan)
    finally:
        v.close()
    assert report.waypoints_reached == (0, 1, 2, 3)
    assert report.mission_completed and report.disarmed and report.landed
    assert report.landed_by == "EXTENDED_SYS_STATE" and report.flight_time_s == pytest.approx(4.0)
    assert not report.timed_out
    assert len(report.track) == 5 and report.distance_m > 0
    assert [e.seq for e in events if isinstance(e, ItemReached)] == [0, 1, 2, 3]
    assert any(isinstance(e, Position) for e in events)
    # The vehicle's last words, after the heartbeat that showed the disarm, are in the report.
    assert "Disarming motors" in [t.text for t in report.status_texts]


def test_monitor_times_out(px4):
    with connect(px4) as b:
        report = b.monitor(timeout_s=0.3)
    assert report.timed_out and not report.mission_completed


def test_arm_asks_for_the_monitors_streams_first(px4):
    with connect(px4) as b:
        b.arm()
        asked = [int(c.param1) for c in px4.commands if c.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL]
        assert mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT in asked and mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE in asked
        assert b.telemetry is not None and b.telemetry.refused == () and px4.data_streams == []


@pytest.mark.parametrize("answer", [mavlink.MAV_RESULT_FAILED, None], ids=["refused", "unanswered"])
def test_refused_stream_intervals_fall_back_to_request_data_stream(answer):
    v = UdpVehicle(FakeVehicle(), autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, interval_result=answer)
    try:
        with connect(v) as b:
            request = b.request_telemetry()
            time.sleep(0.1)
    finally:
        v.close()
    assert "GLOBAL_POSITION_INT" in request.refused and request.accepted == ()
    streams = {stream: rate for stream, rate, start in v.data_streams if start == 1}
    assert streams[mavlink.MAV_DATA_STREAM_POSITION] == 4 and mavlink.MAV_DATA_STREAM_EXTENDED_STATUS in streams
    asked = [c for c in v.commands if c.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL]
    if answer is None:  # a vehicle that does not know the command is not asked five times over
        assert len({c.param1 for c in asked}) == 1


def test_arm_waits_while_the_vehicle_is_not_ready_and_shows_why(monkeypatch):
    monkeypatch.setattr(action_module, "ARM_RETRY_S", 0.05)
    v = UdpVehicle(FakeVehicle(), autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, arm_refusals=3)
    events = []
    try:
        with connect(v) as b:
            b.arm(armable_timeout_s=5.0, on_event=events.append)
            assert b.armed
    finally:
        v.close()
    reasons = [e.text for e in events if isinstance(e, StatusText)]
    assert reasons.count("PreArm: Need 3D Fix") == 3


def test_arm_gives_up_after_the_armable_timeout_with_the_vehicles_reason(monkeypatch):
    monkeypatch.setattr(action_module, "ARM_RETRY_S", 0.05)
    v = UdpVehicle(FakeVehicle(), autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, arm_refusals=1000)
    try:
        with connect(v) as b, pytest.raises(LinkError) as info:
            b.arm(armable_timeout_s=0.5)
        assert not b.armed
    finally:
        v.close()
    assert "refused to arm" in str(info.value) and "PreArm: Need 3D Fix" in str(info.value)
    assert info.value.exit_code == 4


def test_arm_without_an_armable_timeout_fails_at_once(monkeypatch):
    v = UdpVehicle(FakeVehicle(), autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, arm_refusals=1)
    try:
        with connect(v) as b, pytest.raises(LinkError, match="PreArm: Need 3D Fix"):
            b.arm()
    finally:
        v.close()


def test_uploads_wait_until_a_just_booted_ardupilot_is_past_its_first_seconds():
    v = UdpVehicle(FakeVehicle(), autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, clock_speedup=20)
    try:
        with connect(v) as b:
            b.wait_until_booted(timeout_s=10.0)
            assert b._boot_s is not None and b._boot_s >= b.telemetry_profile.ready_after_boot_s
    finally:
        v.close()


def test_a_vehicle_without_a_clock_is_taken_as_booted():
    v = UdpVehicle(FakeVehicle(), autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)
    try:
        with connect(v) as b:
            b.wait_until_booted(timeout_s=10.0, no_clock_s=0.3)
            assert b._boot_s is None
    finally:
        v.close()
