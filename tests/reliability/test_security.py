"""Security: MAVLink 2 signing between the bridge and the simulator, end to end, and loopback by default.

The simulator's own refusal of unsigned, wrong-key and replayed frames from a raw
station is proven in tests/sim/test_sim_network.py; here the peer is the bridge,
and frames forged on the vehicle's side of a running session are injected onto its
socket: each test runs signed and, as a control that the injection does reach the
bridge, unsigned.
"""

from __future__ import annotations

import logging
import socket
import struct
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from bcaca_mav.errors import ConfigError, LinkError
from bcaca_mav.link import bridge as bridge_module
from bcaca_mav.link import connection as connection_module
from bcaca_mav.link.bridge import Bridge, parse_link_url
from bcaca_mav.link.connection import local_address_for, open_connection
from bcaca_mav.mission.items import MissionItem, MissionType
from sim import Simulator, SimulatorConfig

M = mavlink
KEY = bytes(range(32))
OTHER_KEY = bytes(32)
FAST = dict(transfer_timeout_s=0.2, item_timeout_s=0.1, retries=2)
RALLY = [MissionItem(command=5100, frame=3, x=-353632620, y=1491652370, z=30.0)]


def _sim(**kw) -> Simulator:
    # Booted and ready: these tests are about signing, not about a vehicle's first seconds.
    return Simulator(SimulatorConfig(listen="udpin:127.0.0.1:0", **{"ready_after_s": 0.0, **kw}))


def test_same_key_on_both_sides_works_and_every_frame_is_signed() -> None:
    with _sim(signing_key=KEY) as sim, Bridge.connect(sim.connect_url, timeout_s=3.0, signing_key=KEY) as bridge:
        bridge.upload_items(MissionType.RALLY, RALLY)
        assert bridge._heartbeat.get_msgbuf()[2] & M.MAVLINK_IFLAG_SIGNED
        stats = sim.signing_stats
        assert stats.accepted > 0 and stats.refused == 0


def test_an_unsigned_bridge_is_refused_and_counted() -> None:
    with _sim(signing_key=KEY) as sim:
        # The vehicle does not even talk to a station it has not heard a signed frame from.
        with pytest.raises(LinkError, match="no HEARTBEAT"):
            Bridge.connect(sim.connect_url, timeout_s=1.0)
        assert sim.signing_stats.unsigned > 0 and sim.signing_stats.accepted == 0


def test_a_wrong_key_is_refused_both_ways_and_counted(tmp_path) -> None:
    key_file = tmp_path / "other.key"
    key_file.write_text(OTHER_KEY.hex() + "\n")
    with _sim(signing_key=KEY) as sim:
        with pytest.raises(LinkError, match="no HEARTBEAT"):
            Bridge.connect(sim.connect_url, timeout_s=1.0, signing_key=str(key_file))
        assert sim.signing_stats.bad_signature > 0 and sim.signing_stats.accepted == 0


def test_a_replayed_bridge_frame_is_refused_and_counted() -> None:
    with _sim(signing_key=KEY) as sim, Bridge.connect(sim.connect_url, timeout_s=3.0, signing_key=KEY) as bridge:
        bridge.upload_items(MissionType.RALLY, RALLY)
        accepted = sim.signing_stats.accepted
        clear = M.MAVLink_mission_clear_all_message(1, 1, MissionType.RALLY)
        codec = M.MAVLink(None, 255, 190)
        codec.signing.secret_key, codec.signing.sign_outgoing, codec.signing.link_id = KEY, True, 7
        codec.signing.timestamp = int((time.time() - 1420070400) * 100_000)
        frame = bytes(clear.pack(codec))
        host, port = sim.address
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            s.sendto(frame, (host, port))  # genuine, once: the clear goes through
            _wait(lambda: sim.vehicle().mission(MissionType.RALLY) == [])
            bridge.upload_items(MissionType.RALLY, RALLY)
            s.sendto(frame, (host, port))  # the very same frame again
            time.sleep(0.3)
        assert len(sim.vehicle().mission(MissionType.RALLY)) == 1
        assert sim.signing_stats.replayed >= 1 and sim.signing_stats.accepted > accepted


def test_a_signed_bridge_ignores_an_unsigned_vehicle() -> None:
    with _sim() as sim:
        with pytest.raises(LinkError, match="no HEARTBEAT"):
            Bridge.connect(sim.connect_url, timeout_s=1.0, signing_key=KEY)


def test_a_forged_future_timestamp_does_not_lock_the_bridge_out() -> None:
    """pymavlink stores a stream's timestamp before it checks the signature: one forged
    frame (no key needed) with a far-future timestamp made the bridge refuse every
    genuine frame of the vehicle after it as a replay."""
    with _sim(signing_key=KEY) as sim, Bridge.connect(sim.connect_url, timeout_s=3.0, signing_key=KEY, **FAST) as bridge:
        genuine = bridge._heartbeat.get_msgbuf()
        forged = bytearray(genuine)
        forged[-12:-6] = struct.pack("<IH", 0xFFFFFFFF, 0xFFFF)  # the end of time
        forged[-6:] = b"\x00" * 6  # a signature nobody checked
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            s.sendto(bytes(forged), bridge._conn.port.getsockname())
        time.sleep(0.1)
        bridge.upload_items(MissionType.RALLY, RALLY)  # the vehicle's frames still get through
        assert len(sim.vehicle().mission(MissionType.RALLY)) == 1


def test_the_bridge_binds_loopback_when_the_vehicle_is_on_loopback() -> None:
    with _sim() as sim, Bridge.connect(sim.connect_url, timeout_s=3.0) as bridge:
        assert bridge._conn.port.getsockname()[0] == "127.0.0.1"


@pytest.mark.parametrize("url", ["udpin:0.0.0.0:14550", "udp:192.168.1.10:14550", "tcpin:0.0.0.0:5760",
                                 "udpbcast:192.168.1.255:14550"])
def test_listening_beyond_loopback_needs_allow_remote(url: str, monkeypatch, caplog) -> None:
    opened = []
    monkeypatch.setattr(connection_module, "open_connection", lambda link, *a: opened.append(link) or _Refused())
    with pytest.raises(ConfigError, match="allow-remote"):
        Bridge.connect(url, timeout_s=0.1)
    assert opened == []  # refused before any socket exists
    with caplog.at_level(logging.WARNING, logger="bcaca_mav.link.connection"), pytest.raises(LinkError):
        Bridge.connect(url, timeout_s=0.1, allow_remote=True)
    assert opened and "other machines" in caplog.text


@pytest.mark.parametrize("url", ["udpin:127.0.0.1:14550", "udpin:localhost:0", "tcpin:127.0.0.1:5760",
                                 "udpout:192.168.1.10:14550", "tcp:10.0.0.2:5760", "/dev/ttyUSB0", "COM3"])
def test_loopback_listeners_and_outgoing_links_need_no_option(url: str) -> None:
    assert not parse_link_url(url).reaches_other_machines


class _Refused:
    """Stands in for a pymavlink connection that never hears anything."""

    mav = type("mav", (), {"send": staticmethod(lambda msg: None)})()

    def recv_msg(self):
        raise LinkError("no vehicle here")

    def select(self, timeout_s):
        pass

    def close(self):
        pass


def _wait(condition, timeout_s: float = 2.0) -> None:
    end = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < end, "condition not met in time"
        time.sleep(0.02)


# -- frames injected on the vehicle's side of a running session -------------------------


def _forger(key: bytes | None) -> M.MAVLink:
    """Frames that claim to come from the vehicle (system 1, component 1)."""
    codec = M.MAVLink(None, srcSystem=1, srcComponent=1)
    if key is not None:
        codec.signing.secret_key, codec.signing.sign_outgoing, codec.signing.link_id = key, True, 0
        codec.signing.timestamp = int((time.time() - 1420070400) * 100_000) + 10_000
    return codec


def _inject(bridge: Bridge, *frames: bytes) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        for frame in frames:
            s.sendto(frame, bridge._conn.port.getsockname())
    time.sleep(0.05)  # queued on the bridge's socket before it reads again


def _session(signed: bool):
    key = KEY if signed else None
    sim = _sim(signing_key=key)
    sim.start()
    bridge = Bridge.connect(sim.connect_url, timeout_s=3.0, signing_key=key, **FAST)
    return sim, bridge


@pytest.mark.parametrize("signed", [True, False], ids=["signed", "unsigned-control"])
def test_injected_unsigned_wrongly_signed_and_replayed_vehicle_frames_are_ignored_and_counted(signed, monkeypatch):
    sim, bridge = _session(signed)
    observed = []
    real_observe = bridge._observe
    monkeypatch.setattr(bridge, "_observe", lambda msg: observed.append(msg) or real_observe(msg))
    try:
        genuine = bytes(bridge._heartbeat.get_msgbuf())  # already received once
        unsigned = M.MAVLink_statustext_message(M.MAV_SEVERITY_CRITICAL, b"forged, unsigned").pack(_forger(None))
        wrong_key = M.MAVLink_statustext_message(M.MAV_SEVERITY_CRITICAL, b"forged, other key").pack(_forger(OTHER_KEY))
        armed_auto = M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, 129, 3, 4, 3)
        _inject(bridge, bytes(unsigned), bytes(wrong_key), bytes(armed_auto.pack(_forger(None))), genuine)
        bridge._pump(0.3)
        texts = [m.text for m in observed if m.get_type() == "STATUSTEXT"]
        replays = [m for m in observed if bytes(m.get_msgbuf()) == genuine]
        armed_seen = any(m.get_type() == "HEARTBEAT" and m.base_mode & 128 for m in observed)
        counters = bridge.signing_counters
    finally:
        bridge.close()
        sim.stop()
    if signed:
        assert texts == [] and replays == [] and not armed_seen
        assert (counters.unsigned, counters.bad_signature, counters.replayed) == (2, 1, 1)
        assert counters.accepted > 0
    else:  # the same frames do reach a bridge without signing: the injection is real
        assert "forged, unsigned" in texts and "forged, other key" in texts and armed_seen
        assert counters.refused == 0


@pytest.mark.parametrize("signed", [True, False], ids=["signed", "unsigned-control"])
def test_a_signed_bridge_never_acts_on_an_unsigned_mission_ack(signed, monkeypatch):
    """A forged MISSION_ACK ERROR waits on the bridge's socket as the upload starts (after
    the read-back that precedes it). ArduPilot answers ERROR to a stray item, so an
    unsigned bridge takes the forged one for the end of its upload and starts again;
    a signed one never sees it: one upload, one refusal counted."""
    sim, bridge = _session(signed)
    starts = []
    make_uploader = bridge.mission_raw._uploader

    def forged_nack_then_upload(mission_type, items):
        if not starts:
            nack = M.MAVLink_mission_ack_message(255, 190, M.MAV_MISSION_ERROR, MissionType.RALLY)
            _inject(bridge, bytes(nack.pack(_forger(None))))  # read before the vehicle's first request
        starts.append(mission_type)
        return make_uploader(mission_type, items)

    monkeypatch.setattr(bridge.mission_raw, "_uploader", forged_nack_then_upload)
    try:
        bridge.upload_items(MissionType.RALLY, RALLY)
        held = sim.vehicle().mission(MissionType.RALLY)
        counters = bridge.signing_counters
    finally:
        bridge.close()
        sim.stop()
    assert len(held) == 1
    if signed:
        assert len(starts) == 1 and counters.unsigned == 1
    else:  # the injection is real: the forged ACK ended the first attempt
        assert len(starts) == 2


@pytest.mark.parametrize("signed", [True, False], ids=["signed", "unsigned-control"])
def test_a_signed_bridge_never_acts_on_an_unsigned_command_ack(signed):
    sim, bridge = _session(signed)
    try:
        refusal = M.MAVLink_command_ack_message(M.MAV_CMD_COMPONENT_ARM_DISARM, M.MAV_RESULT_FAILED, 0, 0, 255, 190)
        _inject(bridge, bytes(refusal.pack(_forger(None))))
        result = bridge.command_result(M.MAV_CMD_COMPONENT_ARM_DISARM, (1,))
        counters = bridge.signing_counters
        if result == "ACCEPTED":
            bridge.disarm()
    finally:
        bridge.close()
        sim.stop()
    if signed:
        assert result == "ACCEPTED" and counters.unsigned == 1
    else:
        assert result == "FAILED"


def test_udpout_to_another_machine_binds_only_the_interface_that_reaches_it() -> None:
    """It bound every interface (0.0.0.0) at the first send. Opening the link sends
    nothing; 192.0.2.1 is a documentation address (RFC 5737)."""
    url = "udpout:192.0.2.1:14550"
    try:
        local = local_address_for("192.0.2.1", 14550, url)
    except LinkError:
        pytest.skip("no route to 192.0.2.1 on this machine")
    assert local not in ("0.0.0.0", "127.0.0.1")
    conn = open_connection(parse_link_url(url), url, 255, 190)
    try:
        assert conn.port.getsockname()[0] == local
    finally:
        conn.close()


@pytest.mark.parametrize("url, message", [("udpout:256.0.0.1:14550", "not an IPv4 address"),
                                          ("udpout:no-such-host.invalid:14550", "cannot resolve"),
                                          ("tcp:1.2.3:5760", "not an IPv4 address")])
def test_an_unresolvable_or_invalid_host_is_bad_input_before_any_heartbeat_wait(url: str, message: str, monkeypatch) -> None:
    waited = []
    monkeypatch.setattr(bridge_module, "wait_vehicle_heartbeat", lambda *a: waited.append(a))
    with pytest.raises(ConfigError, match=message) as info:
        Bridge.connect(url, timeout_s=60.0)
    assert info.value.exit_code == 2 and waited == []
