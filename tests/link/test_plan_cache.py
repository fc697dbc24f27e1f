"""The default timing per firmware, its fall-back, and the plan cache by opaque id.

Sans-IO where timing is involved (a fake clock: the times passed in); loopback
against the bundled simulator for the cache, which fills opaque_id.
"""

from __future__ import annotations

import json
from dataclasses import replace
from types import SimpleNamespace

import pytest
from link_fakes import mission, wp
from pymavlink.dialects.v20 import ardupilotmega as mavlink

import sim
from bcaca_mav.errors import MissionTransferError
from bcaca_mav.link.bridge import Bridge, UploadFailed
from bcaca_mav.link.firmware import ARDUCOPTER, ARDUPLANE, GENERIC, PX4
from bcaca_mav.link.plan_cache import PlanCache
from bcaca_mav.link.plugins.mission_raw import UPLOAD_ATTEMPTS, MissionRaw
from bcaca_mav.link.results import MissionResult
from bcaca_mav.link.transfer import Done, MissionDownloader, MissionUploader, opaque_id, opaque_ids
from bcaca_mav.mission.items import MissionItem, MissionType
from sim.codec import MissionAckMessage, MissionCountMessage

MT = MissionType.MISSION


def _wire(msg):
    """msg as it arrives: packed by the simulator's codec, parsed by pymavlink."""
    sender = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    return mavlink.MAVLink(None).parse_buffer(msg.pack(sender))[0]


# -- opaque ids off the wire -----------------------------------------------------------


def test_opaque_id_is_read_from_the_extension_bytes_pymavlink_drops():
    assert opaque_id(_wire(MissionCountMessage(255, 190, 7, 0, 0xDEADBEEF))) == 0xDEADBEEF
    assert opaque_id(_wire(MissionAckMessage(255, 190, 0, 0, 12345))) == 12345
    # Trimmed before the id (ArduPilot 4.8 on SITL): none.
    assert opaque_id(_wire(mavlink.MAVLink_mission_count_message(255, 190, 7, 0))) == 0
    assert opaque_id(_wire(mavlink.MAVLink_mission_ack_message(255, 190, 0, 0))) == 0
    assert opaque_ids(_wire(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))) == ()


def test_mission_current_carries_three_ids():
    cur = sim.codec.MissionCurrentMessage(0, 3, 2, 0, 11, 22, 33)
    assert opaque_ids(_wire(cur)) == (11, 22, 33)


# -- a download that knows the plan stops at the count (sans-IO) ---------------------


def test_download_stops_at_a_count_carrying_the_known_id():
    down = MissionDownloader(MT, 1, 1)
    down.known_opaque_id = 99
    down.start(0.0)
    out = down.receive(_wire(MissionCountMessage(255, 190, 5, 0, 99)), 0.01)
    assert [m.get_type() for m in out] == ["MISSION_ACK"]  # ends the vehicle's side too
    event = down.next_event()
    assert isinstance(event, Done) and event.unchanged and event.items is None and event.opaque_id == 99


def test_download_reads_on_when_the_id_differs_or_is_absent():
    for msg in (MissionCountMessage(255, 190, 5, 0, 98), mavlink.MAVLink_mission_count_message(255, 190, 5, 0)):
        down = MissionDownloader(MT, 1, 1)
        down.known_opaque_id = 99
        down.start(0.0)
        out = down.receive(_wire(msg), 0.01)
        assert [(m.get_type(), m.seq) for m in out] == [("MISSION_REQUEST_INT", 0)]
        assert down.next_event() is None


# -- timing per firmware ---------------------------------------------------------------


def _loop(profile):
    return SimpleNamespace(profile=profile, target_system=1, target_component=1, latest=lambda kind: None)


def test_default_timing_follows_the_firmware_profile():
    for profile, expected in ((ARDUCOPTER, (True, True)), (ARDUPLANE, (True, True)), (PX4, (True, True)),
                              (GENERIC, (False, False))):
        assert MissionRaw(_loop(profile), fast_recovery=None).timing == expected, profile.name
    assert MissionRaw(_loop(ARDUCOPTER), fast_recovery=False).timing == (False, False)  # --spec-timing
    assert MissionRaw(_loop(GENERIC), fast_recovery=True).timing == (True, True)  # --fast-recovery forces it


def test_no_send_ahead_resends_the_item_alone():
    up = MissionUploader(mission(10), MT, 1, 1, fast_recovery=True, send_ahead=False, rtt=(0.003, 0.001))
    up.start(0.0)
    for seq, t in enumerate((0.003, 0.006, 0.009)):
        up.receive(mavlink.MAVLink_mission_request_int_message(255, 190, seq, 0), t)
    assert up.deadline < 0.009 + 0.05  # round-trip timing all the same
    assert [m.seq for m in up.poll(up.deadline)] == [2]
    assert up.sent_ahead == 0
    ahead = MissionUploader(mission(10), MT, 1, 1, fast_recovery=True, rtt=(0.003, 0.001))
    ahead.start(0.0)
    for seq, t in enumerate((0.003, 0.006, 0.009)):
        ahead.receive(mavlink.MAVLink_mission_request_int_message(255, 190, seq, 0), t)
    assert [m.seq for m in ahead.poll(ahead.deadline)] == [2, 3]
    assert ahead.sent_ahead == 1


def _rejecting_send_ahead(raw: MissionRaw, seen: list):
    """A vehicle that cancels every upload that sends it items ahead of its requests."""

    def run(machine, on_progress=None):
        seen.append(machine.send_ahead and machine.fast_recovery)
        if machine.send_ahead and machine.fast_recovery:
            machine.sent_ahead = 3
            raise MissionTransferError("cancelled", result=MissionResult.OPERATION_CANCELLED, mission_type=MT,
                                       stopped_at=len(seen))  # where the losses happened: varies
        return Done(opaque_id=7)

    raw._run = run


def test_a_vehicle_that_rejects_send_ahead_gets_the_spec_timing_and_it_is_said(caplog):
    raw = MissionRaw(_loop(ARDUCOPTER), fast_recovery=None)
    seen: list = []
    _rejecting_send_ahead(raw, seen)
    uploader, outcome = raw._upload_attempts(MT, tuple(mission(3)), None)
    assert outcome == 7
    assert seen == [True] * UPLOAD_ATTEMPTS + [False]
    assert raw.fallback and raw.timing == (False, False)
    assert "spec's timing" in raw.timing_text() and "fell back" in raw.timing_text()
    assert any("spec's timing" in r.getMessage() for r in caplog.records)
    seen.clear()
    assert raw._upload_attempts(MT, tuple(mission(3)), None)[1] == 7
    assert seen == [False]  # the rest of the session keeps it


def test_a_vehicle_that_takes_send_ahead_keeps_it_after_one_cancel():
    raw = MissionRaw(_loop(ARDUCOPTER), fast_recovery=None)
    calls = []

    def run(machine, on_progress=None):
        calls.append(machine.send_ahead)
        if len(calls) == 1:
            machine.sent_ahead = 2
            raise MissionTransferError("cancelled", result=MissionResult.OPERATION_CANCELLED, mission_type=MT)
        return Done(opaque_id=7)

    raw._run = run
    assert raw._upload_attempts(MT, tuple(mission(3)), None)[1] == 7
    assert calls == [True, True] and not raw.fallback


def test_an_error_at_the_last_item_with_every_item_sent_is_not_taken_for_send_ahead():
    """ArduPilot's fence check answers ERROR at the last item; with items sent ahead the
    vehicle never asked for some of them, but it had the whole plan before it."""
    raw = MissionRaw(_loop(ARDUCOPTER), fast_recovery=None)
    calls = []

    def run(machine, on_progress=None):
        calls.append(machine.send_ahead)
        machine.sent_ahead = 2
        if len(calls) % 2:  # at the last item, every item sent; then elsewhere, once
            machine._n_sent = machine.total
            stop = machine.total - 1
        else:
            stop = 1
        raise MissionTransferError("ERROR", result=MissionResult.ERROR, mission_type=MT, stopped_at=stop)

    raw._run = run
    _, outcome = raw._upload_attempts(MT, tuple(mission(5)), None)
    assert isinstance(outcome, MissionTransferError) and not raw.fallback and set(calls) == {True}


def test_forced_fast_recovery_does_not_fall_back():
    raw = MissionRaw(_loop(ARDUCOPTER), fast_recovery=True)
    seen: list = []
    _rejecting_send_ahead(raw, seen)
    _, outcome = raw._upload_attempts(MT, tuple(mission(3)), None)
    assert isinstance(outcome, MissionTransferError) and seen == [True] * UPLOAD_ATTEMPTS and not raw.fallback


# -- the cache on disk ---------------------------------------------------------------------


def test_disk_cache_round_trips_and_ignores_what_it_cannot_trust(tmp_path):
    items = (wp(0), replace(wp(1), param1=2.5, autocontinue=False))
    PlanCache(tmp_path).put("ArduCopter-sys1-comp1", MT, 42, items)
    assert PlanCache(tmp_path).get("ArduCopter-sys1-comp1", MT) == (42, items)
    assert PlanCache(tmp_path).get("ArduCopter-sys2-comp1", MT) is None
    assert PlanCache(tmp_path).get("ArduCopter-sys1-comp1", MissionType.FENCE) is None
    (path,) = tmp_path.iterdir()
    good = json.loads(path.read_text())
    for bad in ("{not json", json.dumps({**good, "opaque_id": 0}), json.dumps({**good, "vehicle": "other"}),
                json.dumps({**good, "items": [{"command": "x", "frame": 0}]}), json.dumps({**good, "format": 99}),
                json.dumps([1, 2])):
        path.write_text(bad)
        assert PlanCache(tmp_path).get("ArduCopter-sys1-comp1", MT) is None, bad
    PlanCache(tmp_path).put("ArduCopter-sys1-comp1", MT, 0, items)  # id 0: nothing kept
    assert not list(tmp_path.iterdir())


# -- loopback: the bundled simulator fills opaque_id ----------------------------------------


def _items(n: int, z: float = 30.0) -> tuple[MissionItem, ...]:
    home = MissionItem(command=16, frame=0, x=473977420, y=85455940)
    return (home,) + tuple(MissionItem(command=16, frame=3, x=473977420 + 1000 * k, y=85455940, z=z) for k in range(1, n))


def _reads(bridge: Bridge) -> list:
    """The MISSION_REQUEST_LIST exchanges and the items each one asked for."""
    asked = []
    mr = bridge.mission_raw
    original = mr._download

    def spy(mission_type, on_progress, patience, known):
        done = original(mission_type, on_progress, patience, known)
        asked.append("count only" if done.unchanged else len(done.items))
        return done

    mr._download = spy
    return asked


@pytest.fixture
def simulator():
    # At 10x the vehicle's clock passes ArduPilot's boot window (the bridge waits 5 s of
    # it before an upload) in half a second; nothing here flies.
    cfg = sim.SimulatorConfig(listen="udpin:127.0.0.1:0", firmware="ardupilot", home=(47.397742, 8.545594, 488.0),
                              speedup=10)
    with sim.Simulator(cfg) as s:
        yield s


def test_second_upload_skips_the_previous_plan_read_while_the_id_matches(simulator):
    with Bridge.connect(simulator.connect_url, timeout_s=10) as bridge:
        asked = _reads(bridge)
        bridge.upload_items(MT, _items(8))
        assert asked == [0, 8]  # the vehicle's previous plan (none yet), then the read-back
        asked.clear()
        bridge.upload_items(MT, _items(5, z=40.0))
        assert asked == ["count only", 5]


def test_another_stations_upload_changes_the_id_and_the_plan_is_read(simulator):
    with Bridge.connect(simulator.connect_url, timeout_s=10) as bridge, \
            Bridge.connect(simulator.connect_url, timeout_s=10, source_system=250) as other:
        bridge.upload_items(MT, _items(8))
        other.upload_items(MT, _items(6, z=50.0))
        asked = _reads(bridge)
        bridge.upload_items(MT, _items(5, z=40.0))
        assert asked == [6, 5]


def test_the_disk_cache_serves_the_next_session(simulator, tmp_path):
    with Bridge.connect(simulator.connect_url, timeout_s=10, plan_cache=PlanCache(tmp_path)) as bridge:
        bridge.upload_items(MT, _items(8))
    with Bridge.connect(simulator.connect_url, timeout_s=10, plan_cache=PlanCache(tmp_path)) as bridge:
        asked = _reads(bridge)
        bridge.upload_items(MT, _items(5, z=40.0))
        assert asked == ["count only", 5]


def test_a_failure_after_a_skipped_read_restores_the_cached_plan(simulator):
    with Bridge.connect(simulator.connect_url, timeout_s=10) as bridge:
        bridge.upload_items(MT, _items(8))
        before = bridge.download_items(MT)
        asked = _reads(bridge)
        bad = list(_items(12, z=40.0))
        bad[6] = replace(bad[6], x=910_000_000)  # latitude 91: refused half-way (write-through: a mix)
        with pytest.raises(UploadFailed) as failed:
            bridge.upload_items(MT, bad)
        assert asked[0] == "count only"
        assert failed.value.outcome.action == "restored"
        after = bridge.download_items(MT)
        assert after[1:] == before[1:]


def test_an_upload_without_read_back_is_known_as_the_firmware_keeps_it(simulator):
    with Bridge.connect(simulator.connect_url, timeout_s=10) as bridge:
        bridge.upload_items(MT, _items(8), verify=False)
        asked = _reads(bridge)
        bridge.upload_items(MT, _items(5, z=40.0))
        assert asked == ["count only", 5]


def test_an_item_refused_at_the_same_place_every_time_is_not_taken_for_send_ahead():
    """SITL soak: ArduPilot's fence check answered ERROR at the last item of every attempt."""
    raw = MissionRaw(_loop(ARDUCOPTER), fast_recovery=None)
    calls = []

    def run(machine, on_progress=None):
        calls.append(machine.send_ahead)
        machine.sent_ahead = 2
        raise MissionTransferError("rejected", result=MissionResult.ERROR, mission_type=MT, stopped_at=2)

    raw._run = run
    _, outcome = raw._upload_attempts(MT, tuple(mission(3)), None)
    assert isinstance(outcome, MissionTransferError)
    assert calls == [True] * UPLOAD_ATTEMPTS and not raw.fallback and raw.timing == (True, True)


def test_mission_count_is_never_resent_sooner_than_the_spec_item_timeout():
    """ArduPilot restarts an upload at every MISSION_COUNT: a copy held back by the link
    past the upload's end left it busy (DENIED) for its own 8 s (soak)."""
    up = MissionUploader(mission(5), MT, 1, 1, fast_recovery=True, rtt=(0.003, 0.001))
    up.start(0.0)
    assert up.deadline == pytest.approx(0.25)
    assert [m.get_type() for m in up.poll(0.25)] == ["MISSION_COUNT"]
    assert up.deadline >= 0.25 + 0.25
    down = MissionDownloader(MT, 1, 1, fast_recovery=True, rtt=(0.003, 0.001))
    down.start(0.0)
    assert down.deadline < 0.05  # a repeated MISSION_REQUEST_LIST is harmless: the round trip
