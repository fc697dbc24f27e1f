"""The flight monitor fed message by message, no socket and no clock: time is the
vehicle's (time_boot_ms). The ArduPilot sequences are what ArduCopter 4.8.0-dev SITL
sent during a mission ending in LAND (see bcaca_mav/link/monitor.py)."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from bcaca_mav.link.monitor import FenceBreach, FlightReport, FlightTracker, ItemReached, LandedState, StatusText
from bcaca_mav.link.telemetry import PROFILES
from bcaca_mav.mission.items import Firmware

M = mavlink
ARDUPILOT, PX4 = PROFILES[Firmware.ARDUPILOT], PROFILES[Firmware.PX4]
AUTO = 3  # ArduCopter
ARMED = M.MAV_MODE_FLAG_SAFETY_ARMED | M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
DISARMED = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED

_sender = M.MAVLink(None, srcSystem=1, srcComponent=1)
_receiver = M.MAVLink(None)


def wire(msg):
    """The message as the bridge gets it: from system 1 component 1, with a wall
    timestamp that has nothing to do with the flight's time."""
    out = _receiver.parse_buffer(msg.pack(_sender))
    assert out and len(out) == 1
    out[0]._timestamp = 1e9
    return out[0]


def heartbeat(armed: bool, status: int = M.MAV_STATE_STANDBY, mode: int = AUTO):
    return wire(M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                            ARMED if armed else DISARMED, mode, status, 3))


def position(t_s: float, alt_m: float = 0.0, north_m: float = 0.0):
    lat = -353632610 + round(north_m / 0.0111)
    return wire(M.MAVLink_global_position_int_message(round(t_s * 1000), lat, 1491652300, 584000 + round(alt_m * 1000),
                                                      round(alt_m * 1000), 0, 0, 0, 0))


def landed_state(state: int):
    return wire(M.MAVLink_extended_sys_state_message(M.MAV_VTOL_STATE_MC, state))


def current(seq: int, total: int, state: int = M.MISSION_STATE_ACTIVE):
    return wire(M.MAVLink_mission_current_message(seq, total, state, 1))


def reached(seq: int):
    return wire(M.MAVLink_mission_item_reached_message(seq))


def text(s: str, severity: int = M.MAV_SEVERITY_INFO, chunk_id: int = 0, chunk_seq: int = 0):
    return wire(M.MAVLink_statustext_message(severity, s.encode(), chunk_id, chunk_seq))


def feed(tracker: FlightTracker, msgs) -> list:
    events = []
    for msg in msgs:
        events += tracker.feed(msg)
    return events


def ardupilot_land_mission(*, with_landed_state: bool = True, t0: float = 300.0) -> list:
    """Take-off at t0 + 2, 12 items reached, the LAND item (13) current, touch-down at
    t0 + 60, disarm; then ArduCopter resets the mission to item 1."""
    ext = (lambda s: [landed_state(s)]) if with_landed_state else (lambda s: [])
    msgs = [*ext(M.MAV_LANDED_STATE_ON_GROUND), heartbeat(True), position(t0), reached(65535), current(1, 13)]
    msgs += [position(t0 + 2, 0.6), *ext(M.MAV_LANDED_STATE_TAKEOFF), heartbeat(True, M.MAV_STATE_ACTIVE)]
    for seq in range(2, 14):
        t = t0 + 2 + 4 * (seq - 1)
        msgs += [reached(seq - 1), text(f"Reached command #{seq - 1}"), current(seq, 13), position(t, 30, north_m=seq)]
        msgs += [*ext(M.MAV_LANDED_STATE_IN_AIR)]
    for t in range(round(t0) + 51, round(t0) + 60):
        msgs += [position(t, 60 - (t - t0)), *ext(M.MAV_LANDED_STATE_LANDING)]
    msgs += [position(t0 + 60, 0.0), *ext(M.MAV_LANDED_STATE_ON_GROUND), heartbeat(True, M.MAV_STATE_STANDBY)]
    msgs += [text("Disarming motors"), heartbeat(False), current(1, 13)]
    return msgs


def test_ardupilot_land_mission_completes_lands_and_times_on_the_vehicle_clock():
    tracker = FlightTracker(1, armed=False, profile=ARDUPILOT)
    tracker.mission_mode = AUTO
    events = feed(tracker, ardupilot_land_mission())
    report = tracker.report(timed_out=False)
    assert tracker.ended and report.disarmed and not report.timed_out
    assert report.landed and report.landed_by == "EXTENDED_SYS_STATE"
    # No MISSION_ITEM_REACHED for the LAND item, and the mission is reset to 1 after
    # the disarm: completion comes from landing with the last item current.
    assert report.waypoints_reached == tuple(range(1, 13))
    assert report.mission_completed and report.completed_by == "landed with the last item current"
    assert report.flight_time_s == pytest.approx(58.0)  # take-off at 302 s, touch-down at 360 s
    assert (report.takeoff_s, report.landing_s) == (302.0, 360.0)
    assert [e.state for e in events if isinstance(e, LandedState)] == ["taking off", "on the ground"]
    assert "Disarming motors" in [t.text for t in report.status_texts]
    assert not any(isinstance(e, ItemReached) and e.seq == 65535 for e in events)


def test_without_extended_sys_state_the_heartbeat_says_when_ardupilot_landed():
    tracker = FlightTracker(1, armed=False, profile=ARDUPILOT)
    tracker.mission_mode = AUTO
    feed(tracker, ardupilot_land_mission(with_landed_state=False))
    report = tracker.report(timed_out=False)
    assert report.landed and report.landed_by == "HEARTBEAT system_status"
    assert report.mission_completed
    assert report.flight_time_s == pytest.approx(58.0)


def test_disarmed_is_not_landed():
    """The old monitor called a disarmed vehicle with an empty track landed."""
    tracker = FlightTracker(1, armed=False, profile=PX4)
    feed(tracker, [heartbeat(True, M.MAV_STATE_ACTIVE), heartbeat(False, M.MAV_STATE_STANDBY)])
    report = tracker.report(timed_out=False)
    assert report.disarmed and not report.landed and report.landed_by == ""
    assert report.track == () and report.largest_track_gap_s is None


def test_a_disarm_in_the_air_is_not_a_landing():
    tracker = FlightTracker(1, armed=True, profile=ARDUPILOT)
    feed(tracker, [position(10, 0), landed_state(M.MAV_LANDED_STATE_IN_AIR), position(11, 20), heartbeat(False)])
    report = tracker.report(timed_out=False)
    assert report.disarmed and not report.landed and not report.mission_completed


def test_mission_not_completed_when_it_landed_out_of_the_mission_mode():
    tracker = FlightTracker(1, armed=False, profile=ARDUPILOT)
    tracker.mission_mode = AUTO
    msgs = ardupilot_land_mission()
    i = next(i for i, m in enumerate(msgs) if m.get_type() == "MISSION_CURRENT" and m.seq == 13)
    # A failsafe switched to LAND mode (9) while the last item was current.
    msgs.insert(i + 1, heartbeat(True, M.MAV_STATE_ACTIVE, mode=9))
    msgs = [heartbeat(m.base_mode & 128, m.system_status, mode=9) if m.get_type() == "HEARTBEAT" and j > i else m
            for j, m in enumerate(msgs)]
    feed(tracker, msgs)
    report = tracker.report(timed_out=False)
    assert report.landed and not report.mission_completed


def test_last_item_reached_completes():
    tracker = FlightTracker(1, armed=True, profile=PX4)
    tracker.last_seq = 3
    feed(tracker, [reached(1), reached(2), reached(2), reached(3)])
    report = tracker.report(timed_out=False)
    assert report.waypoints_reached == (1, 2, 3)
    assert report.completed_by == "MISSION_ITEM_REACHED of the last item"


@pytest.mark.parametrize("profile, total, done", [(ARDUPILOT, 13, True), (PX4, 13, False), (PX4, 14, True)],
                         ids=["ardupilot-total-excludes-home", "px4-total-is-a-count", "px4-last"])
def test_without_the_uploaded_mission_mission_current_total_says_which_item_is_last(profile, total, done):
    tracker = FlightTracker(1, armed=True, profile=profile)
    feed(tracker, [current(1, total), reached(13)])
    assert tracker.report(timed_out=False).mission_completed is done


def test_mission_state_complete_counts_only_after_the_mission_ran():
    stale = FlightTracker(1, armed=False, profile=PX4)
    feed(stale, [current(5, 6, M.MISSION_STATE_COMPLETE), heartbeat(True)])  # left from an earlier flight
    assert not stale.report(timed_out=False).mission_completed
    ran = FlightTracker(1, armed=True, profile=PX4)
    feed(ran, [current(1, 6, M.MISSION_STATE_ACTIVE), current(5, 6, M.MISSION_STATE_COMPLETE)])
    assert ran.report(timed_out=False).completed_by == "MISSION_CURRENT mission_state COMPLETE"


def test_flight_time_comes_from_the_vehicle_clock_not_the_wall():
    tracker = FlightTracker(1, armed=True, profile=PX4)
    msgs = [landed_state(M.MAV_LANDED_STATE_ON_GROUND), position(100.0), landed_state(M.MAV_LANDED_STATE_IN_AIR),
            position(100.5, 5), position(200.0, 5), landed_state(M.MAV_LANDED_STATE_ON_GROUND)]
    for i, msg in enumerate(msgs):
        msg._timestamp = 1e9 + i * 0.01  # all of it within 60 ms of wall time
    feed(tracker, msgs)
    report = tracker.report(timed_out=False)
    # Landed states carry no time: each is stamped with the last position's, 100 s and 200 s.
    assert report.flight_time_s == pytest.approx(100.0)


def test_no_clock_means_unknown_flight_time():
    tracker = FlightTracker(1, armed=True, profile=PX4)
    feed(tracker, [landed_state(M.MAV_LANDED_STATE_IN_AIR), heartbeat(False)])
    assert tracker.report(timed_out=False).flight_time_s is None


def test_the_largest_gap_counts_from_take_off_to_landing():
    report = FlightReport(waypoints_reached=(), flight_time_s=50.0, track=((0, 0, 0),) * 3, distance_m=0.0,
                          mission_completed=True, landed=True, disarmed=True, timed_out=False,
                          track_times_s=(20.0, 21.0, 23.5), takeoff_s=10.0, landing_s=60.0)
    assert report.largest_track_gap_s == pytest.approx(36.5)  # 23.5 s to the landing at 60 s
    tracked = FlightTracker(1, armed=True, profile=PX4)
    feed(tracked, [landed_state(M.MAV_LANDED_STATE_ON_GROUND), position(10), landed_state(M.MAV_LANDED_STATE_IN_AIR),
                   *[position(10 + 0.25 * i, 10) for i in range(1, 9)], landed_state(M.MAV_LANDED_STATE_ON_GROUND)])
    assert tracked.report(timed_out=False).largest_track_gap_s == pytest.approx(0.25)


def test_statustext_chunks_are_joined():
    tracker = FlightTracker(1, armed=False, profile=ARDUPILOT)
    first = "PreArm: " + "x" * 42  # 50 characters: more follow
    events = feed(tracker, [text(first, chunk_id=7, chunk_seq=0), text("the end", chunk_id=7, chunk_seq=1),
                            text("PreArm: Gyros inconsistent")])
    texts = [e for e in events if isinstance(e, StatusText)]
    assert [t.text for t in texts] == [first + "the end", "PreArm: Gyros inconsistent"]
    assert all(t.is_arming_check for t in texts) and texts[0].severity_name == "info"


def test_fence_breaches_from_statustext_and_fence_status():
    tracker = FlightTracker(1, armed=True, profile=ARDUPILOT)
    msgs = [wire(M.MAVLink_fence_status_message(0, 2, 0, 0)),  # two breaches before this flight
            text("Fence breach cleared"), text("Fence Breached", M.MAV_SEVERITY_CRITICAL),
            wire(M.MAVLink_fence_status_message(1, 3, M.FENCE_BREACH_BOUNDARY, 0)),
            wire(M.MAVLink_fence_status_message(1, 3, M.FENCE_BREACH_BOUNDARY, 0))]
    events = feed(tracker, msgs)
    assert [e.description for e in events if isinstance(e, FenceBreach)] == ["Fence Breached",
                                                                           "FENCE_STATUS: breach 3 (type 3)"]
    assert len(tracker.report(timed_out=False).fence_breaches) == 2


def test_other_components_heartbeats_are_not_the_vehicles():
    tracker = FlightTracker(1, armed=True, profile=ARDUPILOT)
    gimbal = M.MAVLink(None, srcSystem=1, srcComponent=154)
    hb = _receiver.parse_buffer(M.MAVLink_heartbeat_message(26, 8, 0, 0, 3, 3).pack(gimbal))[0]
    feed(tracker, [hb])
    assert not tracker.ended and tracker.armed


def test_the_track_starts_at_the_arming_and_skips_positions_without_a_fix():
    """SITL sends latitude = longitude = 0 until its EKF has an origin; fed to the
    track they made a 16,000 km flight through 700,000 off-map cells."""
    tracker = FlightTracker(1, armed=False, profile=ARDUPILOT)
    no_fix = wire(M.MAVLink_global_position_int_message(5000, 0, 0, 0, 0, 0, 0, 0, 0))
    feed(tracker, [no_fix, position(6), heartbeat(True), no_fix, position(7), position(8, 1.0)])
    report = tracker.report(timed_out=False)
    assert report.track_times_s == (7.0, 8.0) and report.distance_m < 2.0
