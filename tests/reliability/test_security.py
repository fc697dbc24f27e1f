"""Security: MAVLink 2 signing between the bridge and the simulator, end to end, and loopback by default.

The simulator's own refusal of unsigned, wrong-key and replayed frames from a raw
station is proven in tests/sim/test_sim_network.py; here the peer is the bridge.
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
from bcaca_mav.link.bridge import Bridge, parse_link_url
from bcaca_mav.mission.items import MissionItem, MissionType
from sim import Simulator, SimulatorConfig

M = mavlink
KEY = bytes(range(32))
OTHER_KEY = bytes(32)
FAST = dict(transfer_timeout_s=0.2, item_timeout_s=0.1, retries=2)
RALLY = [MissionItem(command=5100, frame=3, x=-353632620, y=1491652370, z=30.0)]


def _sim(**kw) -> Simulator:
    return Simulator(SimulatorConfig(listen="udpin:127.0.0.1:0", **kw))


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
    monkeypatch.setattr(bridge_module, "open_connection", lambda link, *a: opened.append(link) or _Refused())
    with pytest.raises(ConfigError, match="allow-remote"):
        Bridge.connect(url, timeout_s=0.1)
    assert opened == []  # refused before any socket exists
    with caplog.at_level(logging.WARNING, logger="bcaca_mav.link.bridge"), pytest.raises(LinkError):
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
