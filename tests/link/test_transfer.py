"""The transfer state machines, driven by hand and against a fake vehicle on a fake clock.

The first group follows MAVSDK's mission transfer client tests (resends count,
resends items, gives up after retries, ACK too early, NACKs handled, random
messages, no duplicates on download, cancel); the rest are the behaviours of
real vehicles listed in PEERS.md.
"""

from __future__ import annotations

import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from link_fakes import FakeVehicle, Link, mission, wp
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from bcaca_mav.errors import MissionTransferError
from bcaca_mav.link.results import MissionResult
from bcaca_mav.link.transfer import (
    LOST_AFTER_S,
    REPEATS_PER_RETRY,
    TRANSITIONS,
    Done,
    Failed,
    LocalProtocolError,
    MissionClearer,
    MissionDownloader,
    MissionUploader,
    Progress,
    SetCurrent,
    State,
)
from bcaca_mav.mission.items import MissionType

MT = MissionType.MISSION


def request(seq, mt=0, legacy=False):
    cls = mavlink.MAVLink_mission_request_message if legacy else mavlink.MAVLink_mission_request_int_message
    return cls(255, 190, seq, mt)


def ack(result, mt=0):
    return mavlink.MAVLink_mission_ack_message(255, 190, result, mt)


def count(n, mt=0):
    return mavlink.MAVLink_mission_count_message(255, 190, n, mt)


def item(seq, mt=0, it=None):
    it = it or wp(seq)
    return mavlink.MAVLink_mission_item_int_message(255, 190, seq, it.frame, it.command, 0, 1, 0, 0, 0, 0, it.x, it.y, it.z, mt)


def events(machine):
    out = []
    while (e := machine.next_event()) is not None:
        out.append(e)
    return out


def types(msgs):
    return [m.get_type() for m in msgs]


def only(msgs):
    assert len(msgs) == 1, types(msgs)
    return msgs[0]


def failed(machine) -> MissionTransferError:
    evs = [e for e in events(machine) if isinstance(e, Failed)]
    assert len(evs) == 1 and machine.state is State.FAILED
    return evs[0].error


def uploader(n=2, **kw):
    return MissionUploader(mission(n), MT, 1, 1, **kw)


# -- upload: MAVSDK's checklist ---------------------------------------------------


@pytest.mark.parametrize("mt", list(MissionType), ids=lambda t: t.name)
def test_upload_sends_count(mt):
    up = MissionUploader(mission(3), mt, 7, 1)
    msg = only(up.start(0.0))
    assert msg.get_type() == "MISSION_COUNT"
    assert (msg.target_system, msg.target_component, msg.count, msg.mission_type) == (7, 1, 3, mt)
    assert up.state is State.AWAIT_REQUEST


def test_upload_resends_count():
    up = uploader()
    up.start(0.0)
    assert up.poll(1.4) == []
    assert types(up.poll(1.5)) == ["MISSION_COUNT"]
    assert up.deadline == pytest.approx(3.0)


def test_upload_gives_up_on_count_after_retries():
    up = uploader(retries=5)
    sent = up.start(0.0)
    t = 0.0
    while not up.finished:
        t += 1.5
        sent += up.poll(t)
    assert types(sent) == ["MISSION_COUNT"] * 6 + ["MISSION_ACK"]
    assert sent[-1].type == mavlink.MAV_MISSION_OPERATION_CANCELLED
    err = failed(up)
    assert err.result is MissionResult.TIMEOUT and err.phase == "count"
    assert "did not accept" in str(err)


def test_upload_sends_items():
    up = uploader(2)
    up.start(0.0)
    first = only(up.receive(request(0), 0.01))
    second = only(up.receive(request(1), 0.02))
    assert (first.get_type(), first.seq, second.seq) == ("MISSION_ITEM_INT", 0, 1)
    assert (first.x, first.y, first.z) == (wp(0).x, wp(0).y, wp(0).z)
    assert up.state is State.AWAIT_ACK
    assert up.receive(ack(0), 0.03) == []
    assert events(up) == [Progress(1, 2), Progress(2, 2), Done()]
    assert up.result is MissionResult.ACCEPTED and up.deadline is None


def test_upload_resends_items_when_asked_again():
    up = uploader(2)
    up.start(0.0)
    assert only(up.receive(request(0), 0.01)).seq == 0
    assert only(up.receive(request(0), 0.30)).seq == 0  # the vehicle missed it
    assert only(up.receive(request(1), 0.31)).seq == 1
    up.receive(ack(0), 0.32)
    assert up.state is State.DONE


def test_upload_resends_item_when_the_next_request_is_late():
    up = uploader(3)
    up.start(0.0)
    up.receive(request(0), 0.0)
    assert up.poll(0.2) == []
    assert only(up.poll(0.25)).seq == 0


def test_upload_gives_up_after_retries_of_one_item():
    up = uploader(2, retries=5)
    up.start(0.0)
    answers = []
    asked = 5 * REPEATS_PER_RETRY + 2  # a vehicle asking again is answering: more patience than silence
    for k in range(asked):
        answers += up.receive(request(0), 0.3 * k)
    assert types(answers) == ["MISSION_ITEM_INT"] * (asked - 1) + ["MISSION_ACK"]
    err = failed(up)
    assert (err.result, err.phase, err.stopped_at) == (MissionResult.TIMEOUT, "items", 0)


def test_upload_timeout_not_triggered_while_items_flow():
    up = uploader(3)
    up.start(0.0)
    t = 0.0
    for seq in range(3):
        t += 0.2  # just under the item timeout each time
        assert up.poll(t) == []
        up.receive(request(seq), t)
    up.receive(ack(0), t + 0.2)
    assert up.state is State.DONE


def test_upload_ack_too_early_is_an_error():
    up = uploader(3)
    up.start(0.0)
    up.receive(request(0), 0.01)
    up.receive(ack(mavlink.MAV_MISSION_ACCEPTED), 0.02)
    err = failed(up)
    assert err.result is MissionResult.PROTOCOL_ERROR
    assert "1 of 3" in str(err) and "item 1" in str(err)


def test_upload_ignores_a_late_accepted_of_the_previous_upload():
    up = uploader(2)
    up.start(0.0)
    assert up.receive(ack(0), 0.001) == [] and up.state is State.AWAIT_REQUEST
    up.receive(request(0), 0.01)
    up.receive(request(1), 0.02)
    up.receive(ack(0), 0.03)
    assert up.state is State.DONE


TERMINAL_NACKS = [r for r in MissionResult if r.on_wire and r not in (MissionResult.ACCEPTED, MissionResult.INVALID_SEQUENCE)]


@pytest.mark.parametrize("result", TERMINAL_NACKS, ids=lambda r: r.name)
def test_upload_nacks_are_handled(result):
    up = uploader(2)
    up.start(0.0)
    up.receive(request(0), 0.01)
    assert up.receive(ack(int(result)), 0.02) == []
    err = failed(up)
    assert err.result is result and up.result is result
    assert err.mission_type is MT and err.stopped_at == 0
    assert result.name in str(err) or "cancelled" in str(err)
    assert "\n" not in str(err)


def test_every_wire_result_is_named():
    names = {
        e.name.removeprefix("MAV_MISSION_")
        for v, e in mavlink.enums["MAV_MISSION_RESULT"].items()
        if not e.name.endswith("ENUM_END")
    }
    assert names == {r.name for r in MissionResult if r.on_wire}


def test_upload_invalid_sequence_nack_is_not_terminal():
    """ArduPilot NACKs an out-of-order item with INVALID_SEQUENCE and carries on."""
    up = uploader(2)
    up.start(0.0)
    up.receive(request(0), 0.01)
    up.receive(ack(mavlink.MAV_MISSION_INVALID_SEQUENCE), 0.02)
    assert up.state is State.SENDING
    up.receive(request(1), 0.03)
    up.receive(ack(0), 0.04)
    assert up.state is State.DONE


def test_upload_names_the_last_nack_when_it_times_out():
    up = uploader(2, retries=0)
    up.start(0.0)
    up.receive(request(0), 0.0)
    up.receive(ack(mavlink.MAV_MISSION_INVALID_SEQUENCE), 0.01)
    up.poll(1.0)
    assert "INVALID_SEQUENCE" in str(failed(up))


RANDOM_MESSAGES = [
    mavlink.MAVLink_heartbeat_message(2, 3, 0, 0, 4, 3),
    mavlink.MAVLink_command_ack_message(400, 0),
    ack(0, mt=1),  # another mission type's ACK
    request(0, mt=2),
    count(5),
    item(0),
    mavlink.MAVLink_mission_current_message(3),
    mavlink.MAVLink_statustext_message(6, b"hello"),
    request(99),  # beyond the count
]


@given(st.lists(st.sampled_from(RANDOM_MESSAGES), max_size=12), st.randoms())
@settings(max_examples=60, deadline=None)
def test_upload_does_not_crash_on_random_messages(noise, rnd):
    up = uploader(3)
    script = [request(0), request(1), request(2), ack(0)]
    for msg in noise:
        script.insert(rnd.randint(0, len(script) - 1), msg)
    up.start(0.0)
    for k, msg in enumerate(script):
        up.receive(msg, 0.001 * k)
    assert up.state is State.DONE


def test_random_messages_before_start_or_after_end_raise():
    up = uploader(1)
    with pytest.raises(LocalProtocolError):
        up.receive(request(0), 0.0)
    assert up.state is State.IDLE


def test_upload_can_be_cancelled():
    up = uploader(2)
    up.start(0.0)
    up.receive(request(0), 0.01)
    msg = only(up.cancel(0.02))
    assert msg.get_type() == "MISSION_ACK"
    assert (msg.type, msg.mission_type) == (mavlink.MAV_MISSION_OPERATION_CANCELLED, 0)
    err = failed(up)
    assert err.result is MissionResult.CANCELLED
    assert up.poll(10.0) == [] and up.deadline is None


# -- upload: how real vehicles behave ---------------------------------------------


def test_upload_answers_legacy_mission_request_with_item_int():
    up = uploader(1)
    up.start(0.0)
    assert only(up.receive(request(0, legacy=True), 0.01)).get_type() == "MISSION_ITEM_INT"


def test_upload_answers_requests_out_of_order():
    up = uploader(3)
    up.start(0.0)
    assert [only(up.receive(request(s), 0.01 * s)).seq for s in (0, 2, 1)] == [0, 2, 1]
    up.receive(ack(0), 0.1)
    assert up.state is State.DONE


def test_upload_link_duplicate_of_a_request_is_answered_once():
    up = uploader(2)
    up.start(0.0)
    assert len(up.receive(request(0), 0.0)) == 1
    assert up.receive(request(0), 0.001) == []
    assert len(up.receive(request(0), 0.2)) == 1  # a real re-request


def test_upload_late_ack_after_vehicle_timeout_is_not_success():
    """PX4 before #28738: a vehicle that timed out ACCEPTs a late copy of an item."""
    vehicle = FakeVehicle(ack_late_items_when_idle=True, retries=0, retry_s=0.1)
    up = uploader(4, item_timeout_s=0.25)
    dropped = {2}

    def fault(direction, n, msg):  # lose the request for item 2 and the vehicle's CANCEL
        if direction == "down" and msg.get_type() == "MISSION_REQUEST_INT" and msg.seq in dropped:
            return []
        if direction == "down" and msg.get_type() == "MISSION_ACK" and msg.type == 15:
            return []
        return [0.0]

    Link(up, vehicle, fault=fault).run()
    err = failed(up)
    assert err.result is MissionResult.PROTOCOL_ERROR
    assert vehicle.stored[0] == []


def test_empty_upload_is_accepted():
    up = uploader(0)
    assert only(up.start(0.0)).count == 0
    up.receive(ack(0), 0.01)
    assert events(up) == [Done()]


def test_upload_fails_when_the_vehicle_has_no_space():
    up = Link(uploader(20), FakeVehicle(capacity=10)).run()
    err = failed(up)
    assert err.result is MissionResult.NO_SPACE and err.phase == "count"
    assert "NO_SPACE" in str(err)


# -- illegal calls leave the state alone ----------------------------------------------


def test_start_twice_raises_and_keeps_state():
    up = uploader()
    up.start(0.0)
    with pytest.raises(LocalProtocolError):
        up.start(0.1)
    assert up.state is State.AWAIT_REQUEST


@pytest.mark.parametrize("call", ["receive", "cancel"])
def test_calls_after_the_end_raise_and_keep_state(call):
    up = uploader(1)
    up.start(0.0)
    up.receive(request(0), 0.0)
    up.receive(ack(0), 0.0)
    with pytest.raises(LocalProtocolError):
        up.receive(ack(0), 0.1) if call == "receive" else up.cancel(0.1)
    assert up.state is State.DONE and up.result is MissionResult.ACCEPTED


def test_cancel_before_start_raises():
    with pytest.raises(LocalProtocolError):
        MissionDownloader().cancel(0.0)


def test_every_state_is_in_the_table():
    assert set(TRANSITIONS) == set(State)


# -- download ------------------------------------------------------------------


def downloader(**kw):
    return MissionDownloader(MT, 1, 1, **kw)


def test_download_sends_and_resends_request_list():
    down = downloader()
    assert types(down.start(0.0)) == ["MISSION_REQUEST_LIST"]
    assert types(down.poll(1.5)) == ["MISSION_REQUEST_LIST"]


def test_download_gives_up_on_request_list_after_retries():
    down = downloader(retries=2)
    sent = down.start(0.0)
    for k in range(1, 4):
        sent += down.poll(1.5 * k)
    assert types(sent) == ["MISSION_REQUEST_LIST"] * 3 + ["MISSION_ACK"]
    assert failed(down).result is MissionResult.TIMEOUT


def test_download_sends_requests_and_ack():
    down = downloader()
    down.start(0.0)
    assert only(down.receive(count(3), 0.01)).seq == 0
    assert only(down.receive(item(0), 0.02)).seq == 1
    assert only(down.receive(item(1), 0.03)).seq == 2
    final = only(down.receive(item(2), 0.04))
    assert (final.get_type(), final.type) == ("MISSION_ACK", mavlink.MAV_MISSION_ACCEPTED)
    evs = events(down)
    assert evs[:3] == [Progress(1, 3), Progress(2, 3), Progress(3, 3)]
    assert evs[3].items == mission(3) == down.items


def test_download_does_not_have_duplicates():
    down = downloader()
    down.start(0.0)
    down.receive(count(3), 0.0)
    down.receive(item(0), 0.0)
    down.receive(item(1), 0.0)
    for _ in range(3):
        assert down.receive(item(1), 0.0) == []
        assert down.receive(item(0), 0.0) == []
    down.receive(item(2), 0.0)
    assert down.items == mission(3)


def test_download_late_item_after_timeout_is_stored_once():
    down = downloader()
    down.start(0.0)
    down.receive(count(2), 0.0)
    assert only(down.poll(0.25)).seq == 0  # item 0 is late: ask again
    assert only(down.receive(item(0), 0.26)).seq == 1  # the late copy
    assert down.receive(item(0), 0.27) == []  # the answer to the second request
    down.receive(item(1), 0.28)
    assert down.items == mission(2)


def test_download_ignores_items_out_of_order():
    down = downloader()
    down.start(0.0)
    down.receive(count(3), 0.0)
    assert down.receive(item(2), 0.0) == [] and down.items == ()


def test_download_resends_request_and_times_out_eventually():
    down = downloader(retries=5)
    down.start(0.0)
    down.receive(count(2), 0.0)
    sent = []
    t = 0.0
    while not down.finished:
        t += 0.25
        sent += down.poll(t)
    # The 5 retries, and on until the vehicle has been silent for LOST_AFTER_S (at 0.25 s each).
    assert types(sent) == ["MISSION_REQUEST_INT"] * (round(LOST_AFTER_S / 0.25) - 1) + ["MISSION_ACK"]
    err = failed(down)
    assert (err.result, err.phase, err.stopped_at) == (MissionResult.TIMEOUT, "items", 0)


def test_download_retry_budget_is_per_item():
    down = downloader(retries=2)
    down.start(0.0)
    down.receive(count(2), 0.0)
    down.poll(0.25), down.poll(0.5)  # two resends of request 0
    down.receive(item(0), 0.6)
    assert len(down.poll(0.85)) == 1 and not down.finished  # item 1 has its own budget


def test_download_empty_list():
    down = downloader()
    down.start(0.0)
    assert only(down.receive(count(0), 0.0)).type == mavlink.MAV_MISSION_ACCEPTED
    assert events(down) == [Done(items=())]
    assert down.poll(100.0) == []


def test_download_ignores_a_second_count():
    down = downloader()
    down.start(0.0)
    down.receive(count(2), 0.0)
    assert down.receive(count(2), 0.01) == []
    assert down.state is State.RECEIVING


def test_download_can_be_cancelled():
    down = downloader()
    down.start(0.0)
    down.receive(count(3), 0.0)
    down.receive(item(0), 0.0)
    assert only(down.cancel(0.1)).type == mavlink.MAV_MISSION_OPERATION_CANCELLED
    assert failed(down).result is MissionResult.CANCELLED


def test_download_error_ack_ends_it():
    down = downloader()
    down.start(0.0)
    down.receive(ack(mavlink.MAV_MISSION_UNSUPPORTED), 0.0)
    assert failed(down).result is MissionResult.UNSUPPORTED


def test_download_accepts_legacy_float_items():
    down = downloader()
    down.start(0.0)
    down.receive(count(1), 0.0)
    legacy = mavlink.MAVLink_mission_item_message(255, 190, 0, 3, 16, 0, 1, 0, 0, 0, 0, 47.3977, 8.5455, 50.0, 0)
    down.receive(legacy, 0.0)
    got = down.items[0]
    assert (got.x, got.y, got.frame) == (473977000, 85455000, 3)


def test_download_timeout_not_triggered_while_items_flow():
    down = downloader()
    down.start(0.0)
    t = 1.4
    down.receive(count(3), t)
    for seq in range(3):
        t += 0.24
        assert down.poll(t) == []
        down.receive(item(seq), t)
    assert down.state is State.DONE


# -- clear and set current ---------------------------------------------------------


def test_clear_sends_resends_and_finishes():
    clear = MissionClearer(MissionType.FENCE, 1, 1)
    msg = only(clear.start(0.0))
    assert (msg.get_type(), msg.mission_type) == ("MISSION_CLEAR_ALL", 1)
    assert types(clear.poll(1.5)) == ["MISSION_CLEAR_ALL"]
    clear.receive(ack(0, mt=0), 1.6)  # the mission's ACK, not the fence's
    assert clear.state is State.AWAIT_ACK
    clear.receive(ack(0, mt=1), 1.7)
    assert events(clear) == [Done()]


def test_clear_denied():
    clear = MissionClearer()
    clear.start(0.0)
    clear.receive(ack(mavlink.MAV_MISSION_DENIED), 0.0)
    assert failed(clear).result is MissionResult.DENIED


def test_set_current_sends_and_waits_for_mission_current():
    sc = SetCurrent(2, 1, 1)
    msg = only(sc.start(0.0))
    assert (msg.get_type(), msg.seq) == ("MISSION_SET_CURRENT", 2)
    sc.receive(mavlink.MAVLink_mission_current_message(1), 0.1)  # streamed, stale
    assert sc.state is State.AWAIT_CURRENT
    sc.receive(mavlink.MAVLink_mission_current_message(2), 0.2)
    assert sc.state is State.DONE


def test_set_current_with_retransmission_and_timeout():
    sc = SetCurrent(2, retries=5)
    sent = sc.start(0.0)
    t = 0.0
    while not sc.finished:
        t += 1.5
        sent += sc.poll(t)
    assert types(sent) == ["MISSION_SET_CURRENT"] * 6
    assert failed(sc).result is MissionResult.TIMEOUT


def test_arguments_are_checked():
    with pytest.raises(ValueError, match="retries"):
        uploader(retries=-1)
    with pytest.raises(ValueError, match="timeout"):
        downloader(timeout_s=0)
    with pytest.raises(ValueError, match="seq"):
        SetCurrent(-1)


# -- pumped against the fake vehicle --------------------------------------------------


def roundtrip(vehicle, n=25, mt=MT, fault=None):
    kw = {"fault": fault} if fault else {}
    up = Link(MissionUploader(mission(n), mt, 1, 1), vehicle, **kw).run()
    assert up.state is State.DONE, up.error
    down = Link(MissionDownloader(mt, 1, 1), vehicle, **kw).run()
    assert down.state is State.DONE, down.error
    return down.items


@pytest.mark.parametrize("mt", list(MissionType), ids=lambda t: t.name)
def test_roundtrip_through_the_codec(mt):
    assert roundtrip(FakeVehicle(), mt=mt) == mission(25)


def test_roundtrip_with_an_ardupilot_like_vehicle():
    vehicle = FakeVehicle(legacy_requests=True, nack_out_of_sequence=True, retry_s=1.0)
    assert roundtrip(vehicle) == mission(25)


def test_lost_item_is_recovered_by_our_resend():
    def fault(direction, n, msg):
        lose = direction == "up" and msg.get_type() == "MISSION_ITEM_INT" and n == 5
        return [] if lose else [0.0]

    vehicle = FakeVehicle(retry_s=5.0)  # a vehicle that is slow to ask again
    link = Link(uploader(10), vehicle, fault=fault)
    assert link.run().state is State.DONE
    assert link.now < 1.0 and vehicle.stored[0] == list(mission(10))


def test_lost_request_is_recovered():
    def fault(direction, n, msg):
        return [] if direction == "down" and n == 3 else [0.0]

    assert Link(uploader(10), FakeVehicle(), fault=fault).run().state is State.DONE


def test_duplicated_and_reordered_messages():
    def fault(direction, n, msg):
        if n % 4 == 1:
            return [0.0, 0.0]  # duplicate
        if n % 5 == 2:
            return [0.004]  # overtaken by the next message
        return [0.0]

    vehicle = FakeVehicle(nack_out_of_sequence=True)
    assert roundtrip(vehicle, fault=fault) == mission(25)


@given(st.integers(0, 2**32 - 1), st.floats(0.0, 0.25), st.floats(0.0, 0.25), st.integers(1, 30))
@settings(max_examples=40, deadline=None)
def test_lossy_link_never_yields_a_wrong_mission(seed, drop, dup, n):
    rnd = random.Random(seed)

    def fault(direction, k, msg):
        if rnd.random() < drop:
            return []
        copies = [rnd.uniform(0, 0.01)]
        if rnd.random() < dup:
            copies.append(rnd.uniform(0, 0.01))
        return copies

    vehicle = FakeVehicle(nack_out_of_sequence=rnd.random() < 0.5, retry_s=0.3)
    up = Link(MissionUploader(mission(n), MT, 1, 1), vehicle, fault=fault).run()
    if up.state is State.DONE:
        assert vehicle.stored[0] == list(mission(n))
    down = Link(MissionDownloader(MT, 1, 1), vehicle, fault=fault).run()
    if down.state is State.DONE:
        assert down.items == tuple(vehicle.stored[0])  # no duplicates, no gaps
    for machine in (up, down):
        assert machine.state in (State.DONE, State.FAILED)
        if machine.state is State.FAILED:
            assert machine.error.result in (
                MissionResult.TIMEOUT,
                MissionResult.OPERATION_CANCELLED,
            )


# -- fast recovery (an option) ----------------------------------------------------------


def flowing(fast: bool, n: int = 10, rtt_s: float = 0.002):
    up = uploader(n, fast_recovery=fast)
    up.start(0.0)
    t = 0.0
    for seq in range(4):
        up.receive(request(seq), t)
        t += rtt_s
    return up, t - rtt_s


def test_fast_recovery_is_off_by_default():
    up, t = flowing(False)
    assert up.deadline == pytest.approx(t + 0.25)


def test_fast_recovery_adapts_the_wait_to_the_round_trip():
    up, t = flowing(True)
    assert t + 0.01 <= up.deadline < t + 0.02


def test_fast_recovery_resends_the_item_with_those_the_vehicle_may_want_behind_it():
    up, t = flowing(True)
    first = up.deadline
    assert [m.seq for m in up.poll(first)] == [3, 4]  # lost item or lost request: both covered
    second = up.deadline
    # The vehicle may have taken item 4 and its request for 5 been lost: one past the furthest sent.
    assert [m.seq for m in up.poll(second)] == [3, 4, 5]
    assert up.deadline - second > second - first > first - t  # waiting longer each time
    assert [m.seq for m in up.poll(up.deadline)] == [3, 4, 5, 6]
    assert [m.seq for m in up.poll(up.deadline)] == [3, 4, 5, 6, 7]  # until the vehicle answers
    at = up.deadline - 0.2
    assert up.receive(request(5), at) == []  # item 5 has just gone out, behind 3 and 4
    assert up.deadline > at + 0.01  # its answer is waited for from when it reaches the vehicle
    assert only(up.receive(request(8), at + 0.001)).seq == 8


def test_fast_recovery_answers_a_vehicle_asking_again_for_the_item_it_lost():
    """Soak trace: item n lost twice; the vehicle asked for it again as soon as n+1
    arrived out of order, and that request was taken for a duplicate."""
    up, t = flowing(True)
    burst = up.deadline
    assert [m.seq for m in up.poll(burst)] == [3, 4]
    assert only(up.receive(request(3), burst + 0.0015)).seq == 3  # most of a round trip later


def test_fast_recovery_backs_off_and_keeps_the_spec_patience():
    up, t = flowing(True)
    waits, last = [], t
    while not up.finished:
        at = up.deadline
        up.poll(at)
        waits.append(at - last)
        last = at
    assert all(b >= a - 1e-9 for a, b in zip(waits, waits[1:])) and waits[-1] == pytest.approx(0.25)
    assert sum(waits) > 5 * 0.25
    assert failed(up).result is MissionResult.TIMEOUT


@pytest.mark.parametrize("lost", ["MISSION_ITEM_INT", "MISSION_REQUEST_INT"])
def test_fast_recovery_shortens_a_loss_to_a_few_round_trips(lost):
    times = {}
    for fast in (False, True):
        dropped = []

        def fault(direction, n, msg, dropped=dropped):
            if msg.get_type() == lost and msg.seq == 5 and not dropped:
                dropped.append(msg)
                return []
            return [0.0]

        vehicle = FakeVehicle(retry_s=0.25)
        link = Link(uploader(20, fast_recovery=fast), vehicle, fault=fault, latency_s=0.002)
        assert link.run().state is State.DONE
        assert vehicle.stored[0] == list(mission(20))
        times[fast] = link.now
    assert times[True] < 0.2 < times[False]


def test_fast_recovery_takes_the_first_items_round_trip_over_the_openings():
    """57600 baud: the answer to MISSION_COUNT waited behind telemetry (30 ms against
    12 for an item); averaged in, it kept the first losses waiting 90 ms."""
    up = uploader(10, fast_recovery=True)
    up.start(0.0)
    up.receive(request(0), 0.030)
    assert up.rtt == pytest.approx((0.030, 0.015))
    up.receive(request(1), 0.042)
    assert up.rtt == pytest.approx((0.012, 0.006))  # replaced, not averaged
    up.receive(request(2), 0.054)
    assert up.rtt[0] == pytest.approx(0.012)  # from here on, averaged


def test_an_item_sent_behind_others_does_not_measure_the_round_trip():
    up, _ = flowing(True)
    before = up.rtt
    burst = up.deadline
    assert [m.seq for m in up.poll(burst)] == [3, 4]
    assert up.receive(request(4), burst + 0.002) == []  # the vehicle took 3, asks for 4 (already sent)
    up.receive(request(5), burst + 0.030)  # answer to 4, which waited behind 3: not a sample
    assert up.rtt == before


# -- retrying while the vehicle is still there --------------------------------------


def _resend_until_finished(machine, step_s, heard_every_s=None, limit_s=60.0):
    """Advance the clock by step_s until the machine ends; report the vehicle heard
    (a heartbeat) every heard_every_s. The resends sent, and when it ended."""
    t, sent, next_heard = 0.0, [], heard_every_s
    while not machine.finished and t < limit_s:
        t = round(t + step_s, 6)
        if next_heard is not None and t >= next_heard:
            machine.heard(t)
            next_heard += heard_every_s
        sent += machine.poll(t)
    return sent, t


def test_upload_keeps_resending_an_item_while_the_vehicle_is_heard():
    up = uploader(3, retries=5)
    up.start(0.0)
    up.receive(request(0), 0.0)
    sent, ended_s = _resend_until_finished(up, 0.25, heard_every_s=1.0)
    # A silent vehicle is given up on after 5 resends; one that heartbeats gets three times that.
    assert types(sent).count("MISSION_ITEM_INT") == 5 * 3
    assert failed(up).result is MissionResult.TIMEOUT


def test_upload_gives_up_when_nothing_is_heard():
    up = uploader(3, retries=5)
    up.start(0.0)
    up.receive(request(0), 0.0)
    sent, ended_s = _resend_until_finished(up, 0.25)
    # The spec's 5 retries ran out at 1.5 s; silent for LOST_AFTER_S, the vehicle is gone.
    assert types(sent)[-1] == "MISSION_ACK" and ended_s == LOST_AFTER_S
    assert types(sent).count("MISSION_ITEM_INT") == round(LOST_AFTER_S / 0.25) - 1


def test_a_silent_vehicle_on_long_timeouts_is_given_up_on_after_the_retries():
    up = uploader(3, retries=5, timeout_s=1.5, item_timeout_s=1.0)
    up.start(0.0)
    up.receive(request(0), 0.0)
    sent, ended_s = _resend_until_finished(up, 1.0)
    assert types(sent) == ["MISSION_ITEM_INT"] * 5 + ["MISSION_ACK"] and ended_s == 6.0


def test_a_heartbeat_before_the_retries_run_out_keeps_the_count_exchange_going():
    up = uploader(3, retries=2)
    up.start(0.0)
    sent, _ = _resend_until_finished(up, 0.5, heard_every_s=2.5)
    assert types(sent).count("MISSION_COUNT") == 2 * 3


class RadioFade:
    """Every mission message towards the ground station is lost from 0.01 s to 3.3 s
    (the heartbeats still get through): longer than five item timeouts, and than
    LOST_AFTER_S."""

    def __init__(self):
        self.link = None

    def __call__(self, direction, n, msg):
        lost = direction == "down" and msg.get_type() != "HEARTBEAT" and 0.01 <= self.link.now < 3.3
        return [] if lost else [0.0]


@pytest.mark.parametrize("heartbeat_s", [0.5, None], ids=["heard", "silent"])
def test_an_upload_outlasts_a_fade_while_the_vehicle_is_heard(heartbeat_s):
    vehicle = FakeVehicle(retries=100, retry_s=0.1)  # a patient vehicle: it keeps asking
    fade = RadioFade()
    link = fade.link = Link(uploader(6, retries=5), vehicle, fault=fade, heartbeat_s=heartbeat_s)
    up = link.run(until_s=30.0)
    if heartbeat_s is None:
        assert failed(up).result is MissionResult.TIMEOUT  # nothing at all came: gone, as the spec says
    else:
        assert up.state is State.DONE and vehicle.stored[0] == list(mission(6))


def test_download_takes_an_error_before_the_count_for_a_stale_one():
    """ArduPilot answers a duplicated item of a finished upload with ERROR, which can
    reach the read-back that follows; it never answers MISSION_REQUEST_LIST so."""
    down = downloader()
    down.start(0.0)
    assert down.receive(ack(mavlink.MAV_MISSION_ERROR), 0.01) == [] and not down.finished
    down.receive(count(1), 0.02)
    down.receive(ack(mavlink.MAV_MISSION_ERROR), 0.03)
    down.receive(ack(mavlink.MAV_MISSION_ERROR), 0.04)  # asked again, the same answer: the vehicle's
    assert failed(down).result is MissionResult.ERROR


def test_download_asks_again_after_one_error_for_an_item():
    """The stale ERROR can also arrive once the count is in (soak, 20 % loss): the
    read-back failed although the vehicle held the new plan. One ERROR asks again."""
    down = downloader()
    down.start(0.0)
    down.receive(count(2), 0.01)
    assert only(down.receive(ack(mavlink.MAV_MISSION_ERROR), 0.02)).seq == 0 and not down.finished
    assert only(down.receive(item(0), 0.03)).seq == 1
    assert only(down.receive(ack(mavlink.MAV_MISSION_ERROR), 0.04)).seq == 1  # each item has its one
    down.receive(item(1), 0.05)
    assert down.state is State.DONE and down.items == mission(2)
