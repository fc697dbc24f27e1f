"""The SITL fixture itself: an instance starts on its own ports, speaks MAVLink 2 and stops."""

from __future__ import annotations

import time

from pymavlink import mavutil


def test_an_instance_sends_heartbeats_and_stops(sitl_factory):
    instance = sitl_factory(speedup=10)
    conn = mavutil.mavlink_connection(instance.url, source_system=255, source_component=190, autoreconnect=False)
    try:
        msg = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=30)
        assert msg is not None, "no HEARTBEAT from SITL within 30 s"
        assert msg.autopilot == mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        assert msg.get_srcSystem() == 1
    finally:
        conn.close()
    instance.stop()
    deadline = time.monotonic() + 5
    while instance.alive() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not instance.alive()
