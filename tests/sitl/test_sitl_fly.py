"""`fly --connect` against ArduCopter SITL: every bundled copter mission, flown to
its landing from a SITL started at the mission's start cell (a copter takes off
where it stands; from anywhere else its first leg would cross the map).

The upload's read-back is off here (--no-verify, verify=False): ArduPilot keeps
some fields differently from what is sent (DO_CHANGE_SPEED's frame, NAV_LAND's
param4), and the read-back comparison that knows this is built beside this work.
Turn it on once that comparison is in.
"""

# Slow by nature, 10-25 s a test: ArduPilot SITL boots, settles its EKF and flies in
# its own time (SPEEDUP 10); the simulator-only tests cover the same ground in seconds.

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest
import yaml
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from bcaca_mav import cli
from bcaca_mav.config import load_mission
from bcaca_mav.errors import LinkError
from bcaca_mav.link.bridge import Bridge, StatusText
from bcaca_mav.link.telemetry import IntervalRequest
from bcaca_mav.workflow import build_from_config

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


def _is_copter(path: Path) -> bool:
    vehicle = (yaml.safe_load(path.read_text()) or {}).get("vehicle") or {}
    return vehicle.get("type", "copter") == "copter"


COPTER_MISSIONS = [p for p in sorted(MISSIONS.glob("*.yaml")) if _is_copter(p)]


def _sitl_at_start(path: Path, sitl_factory, monkeypatch):
    """A fresh SITL whose home is the mission's start cell (SITL_HOME of start.sh)."""
    _, mission = build_from_config(load_mission(path))
    assert mission.home is not None
    lat, lon, alt = mission.home
    monkeypatch.setenv("SITL_HOME", f"{lat:.7f},{lon:.7f},{alt:g},0")
    return sitl_factory(speedup=10)


def test_there_are_bundled_copter_missions():
    assert len(COPTER_MISSIONS) >= 4


@pytest.mark.parametrize("path", COPTER_MISSIONS, ids=lambda p: p.stem)
def test_fly_a_bundled_copter_mission_to_its_landing(path, sitl_factory, monkeypatch, capsys):
    # 15-25 s each: SITL boots, its EKF settles, and the whole mission is flown at SPEEDUP 10.
    sitl = _sitl_at_start(path, sitl_factory, monkeypatch)
    reports = []
    real_fly = cli.fly
    monkeypatch.setattr(cli, "fly", lambda *a, **kw: reports.append(real_fly(*a, **kw)) or reports[-1])
    code = cli.main(["fly", str(path), "--connect", sitl.url, "--no-verify", "--arm-timeout-s", "120",
                     "--flight-timeout-s", "400"])
    captured = capsys.readouterr()
    out = captured.out
    assert code == 0, out + captured.err
    report = reports[0]
    flight = report.flight
    # Landing and completion as the vehicle itself says them.
    assert flight.landed and flight.landed_by == "EXTENDED_SYS_STATE", out
    assert flight.mission_completed and flight.disarmed and not flight.timed_out, out
    # A real track, checked against the map, that stayed out of the obstacles.
    assert report.track_checked and report.stayed_clear, out
    planned_m = report.result.length_cells * load_mission(path).geo.cell_size_m
    assert len(flight.track) > 100 and flight.distance_m > 0.9 * planned_m
    # Airborne time on the vehicle's clock: at least the planned path at cruise
    # speed (10 m/s), plus the climb and the descent of at least 20 m each.
    assert flight.flight_time_s is not None and flight.flight_time_s > planned_m / 10.0 + 10.0
    assert flight.flight_time_s < 600.0
    # A fresh SITL refuses to arm while it boots: fly waited and said why.
    assert "vehicle: Arm: " in out or "vehicle: PreArm: " in out, out
    assert "vehicle: Disarming motors" in out


def test_arm_during_boot_is_refused_with_the_vehicles_reason_then_waited_for(sitl_factory):
    sitl = sitl_factory(speedup=10)
    with Bridge.connect(sitl.url, timeout_s=30.0) as bridge:
        request = bridge.request_telemetry()
        assert {"GLOBAL_POSITION_INT", "EXTENDED_SYS_STATE", "MISSION_CURRENT"} <= set(request.accepted)
        with pytest.raises(LinkError) as info:
            bridge.arm()  # at once: SITL has no position yet
        assert "refused to arm" in str(info.value)
        assert "Arm: " in str(info.value) or "PreArm: " in str(info.value)
        events = []
        bridge.arm(armable_timeout_s=120.0, on_event=events.append)
        assert bridge.armed and bridge.mode == "GUIDED"
        assert any(isinstance(e, StatusText) and e.text == "Arming motors" for e in events)
        # Streams come as asked, on a link that had only HEARTBEAT, SYS_STATUS and TIMESYNC.
        assert bridge.latest("GLOBAL_POSITION_INT") is not None and bridge.latest("EXTENDED_SYS_STATE") is not None
        bridge.disarm()
        # No ap_message for STATUSTEXT: it is refused, and comes anyway.
        result = bridge.command_result(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, (mavlink.MAVLINK_MSG_ID_STATUSTEXT, 1e6))
        assert result in ("DENIED", "FAILED")


def test_request_data_stream_is_the_fallback_for_a_refused_interval(sitl_factory):
    """A message the interval command is refused for (here STATUSTEXT, which has no
    ap_message) is asked for by its stream; SITL then streams the stream's messages."""
    sitl = sitl_factory(speedup=10)
    with Bridge.connect(sitl.url, timeout_s=30.0) as bridge:
        assert bridge.latest("GLOBAL_POSITION_INT") is None
        refused = IntervalRequest(mavlink.MAVLINK_MSG_ID_STATUSTEXT, 0.25, mavlink.MAV_DATA_STREAM_POSITION)
        bridge.telemetry_profile = replace(bridge.telemetry_profile, intervals=(refused,))
        request = bridge.request_telemetry()
        assert request.refused == ("STATUSTEXT",) and request.data_streams == (mavlink.MAV_DATA_STREAM_POSITION,)
        bridge._pump(2.0)
        assert bridge.latest("GLOBAL_POSITION_INT") is not None
