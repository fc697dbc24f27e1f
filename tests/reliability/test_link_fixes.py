"""Failures the soak and the catalogue found in the bridge, each pinned where it was fixed."""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink
from scripted_vehicle import Script, ScriptedVehicle

from bcaca_mav.errors import MissionTransferError
from bcaca_mav.link.bridge import READBACK_PATIENCE, Bridge
from bcaca_mav.link.results import MissionResult
from bcaca_mav.link.transfer import (
    DEFAULT_ITEM_TIMEOUT_S,
    HEARD_RETRY_FACTOR,
    MIN_FAST_TIMEOUT_S,
    MissionDownloader,
    MissionUploader,
    State,
)
from bcaca_mav.link.verify import item_differences
from bcaca_mav.mission.items import MissionItem, MissionType

M = mavlink
OPTIONS = dict(transfer_timeout_s=0.3, item_timeout_s=0.1, retries=3)


def _wp(param1: float) -> MissionItem:
    return MissionItem(command=16, frame=6, param1=param1, x=1, y=2, z=30.0)


def test_read_back_accepts_a_hold_time_kept_as_sent() -> None:
    """Soak, 0 % loss: a vehicle that keeps a waypoint's param1 as sent (PX4) was reported as
    MISMATCH. Now each firmware's profile says what it keeps: ArduCopter whole seconds
    (AP_Mission's uint16), PX4 the float."""
    from bcaca_mav.link.firmware import PX4

    sent = _wp(869.0885620117188)
    assert item_differences(sent, _wp(869.0885620117188), profile=PX4) == []
    assert item_differences(sent, _wp(869.0), ardupilot=True) == []  # a copter's whole seconds
    assert item_differences(sent, _wp(868.0), ardupilot=True) == ["param1: 869.0 -> 868.0"]
    assert item_differences(_wp(math.nan), _wp(math.nan), profile=PX4) == []


def _count(n: int):
    return M.MAVLink_mission_count_message(255, 190, n, 0)


def _item(seq: int):
    return M.MAVLink_mission_item_int_message(255, 190, seq, 6, 16, 0, 1, 0, 0, 0, 0, seq, seq, 10.0, 0)


def test_download_recovers_a_loss_within_a_round_trip_with_fast_recovery() -> None:
    """Soak, 30 % loss: read-backs waited 250 ms for every lost request and often gave up,
    after the vehicle had accepted the upload. Downloads now recover as uploads do."""
    for fast, first_resend_by_s in ((True, MIN_FAST_TIMEOUT_S), (False, DEFAULT_ITEM_TIMEOUT_S)):
        down = MissionDownloader(MissionType.MISSION, fast_recovery=fast, rtt=(0.003, 0.001))
        down.start(0.0)
        assert [m.get_type() for m in down.receive(_count(3), 0.003)] == ["MISSION_REQUEST_INT"]
        assert down.poll(0.003 + first_resend_by_s - 1e-3) == []
        (again,) = down.poll(0.003 + first_resend_by_s)
        assert again.get_type() == "MISSION_REQUEST_INT" and again.seq == 0


def test_fast_recovery_only_spends_a_retry_at_the_capped_wait() -> None:
    down = MissionDownloader(MissionType.MISSION, fast_recovery=True, rtt=(0.003, 0.001), retries=0)
    down.start(0.0)
    down.receive(_count(1), 0.0)
    t = 0.0
    while not down.finished:
        t = down.deadline
        down.poll(t)
    # Resends after 10, 20, 40, 80, 160 ms cost nothing; the first wait at the 250 ms cap ends it.
    assert 0.31 + 0.25 - 0.02 <= t <= 0.31 + 0.25 + 0.02
    assert down.error.result is MissionResult.TIMEOUT


def test_the_round_trip_carries_over_to_the_next_transfer() -> None:
    """Each transfer used to start blind: the first losses of every upload and read-back
    cost item_timeout_s (or the full COUNT timeout) although the link was already measured."""
    blind = MissionUploader([_wp(0)], fast_recovery=True)
    blind.start(0.0)
    assert blind.deadline == DEFAULT_ITEM_TIMEOUT_S
    measured = MissionDownloader(MissionType.MISSION, fast_recovery=True, rtt=(0.003, 0.001))
    measured.start(0.0)
    assert measured.deadline <= 0.011
    # But MISSION_COUNT: ArduPilot restarts an upload at every copy, and one the link held
    # back past the upload's end left it busy for 8 s (soak), so never sooner than the spec's.
    counted = MissionUploader([_wp(0)], fast_recovery=True, rtt=(0.003, 0.001))
    counted.start(0.0)
    assert counted.deadline == DEFAULT_ITEM_TIMEOUT_S
    with ScriptedVehicle() as vehicle, Bridge.connect(vehicle.url, timeout_s=3.0, fast_recovery=True) as bridge:
        bridge.upload_items(MissionType.MISSION, [_wp(0), _wp(1)])
        assert bridge.mission_raw._rtt is not None and bridge.mission_raw._rtt[0] < 0.05


def test_read_back_after_an_accepted_upload_is_more_patient_than_a_download() -> None:
    """An accepted upload whose read-back timed out left the user told "failed" while the
    vehicle held the new items; the read-back now gets READBACK_PATIENCE times the retries."""
    # More than a download tolerates (the vehicle heartbeats: HEARD_RETRY_FACTOR times its
    # retries), fewer than a read-back.
    lost = OPTIONS["retries"] * HEARD_RETRY_FACTOR + 2
    assert lost <= OPTIONS["retries"] * READBACK_PATIENCE
    items = [_wp(0), _wp(1), _wp(2)]
    # The spec's timing, whose every resend is a retry (round-trip timing spends one only at its cap).
    with ScriptedVehicle(Script(ignore_reads={1: lost})) as vehicle, \
            Bridge.connect(vehicle.url, timeout_s=3.0, fast_recovery=False, **OPTIONS) as bridge:
        bridge.upload_items(MissionType.MISSION, items)
        assert vehicle.plan(0) == items
    with ScriptedVehicle(Script(ignore_reads={1: lost}), plans={0: items}) as vehicle, \
            Bridge.connect(vehicle.url, timeout_s=3.0, fast_recovery=False, **OPTIONS) as bridge:
        try:
            bridge.download_items(MissionType.MISSION)
        except MissionTransferError as err:
            assert err.result is MissionResult.TIMEOUT
        else:
            raise AssertionError("a plain download should have given up")


def test_upload_items_leaves_the_other_types_alone() -> None:
    fence = [MissionItem(command=5003, frame=0, param1=100.0, x=5, y=5)]
    with ScriptedVehicle(plans={1: fence}) as vehicle, Bridge.connect(vehicle.url, timeout_s=3.0) as bridge:
        bridge.upload_items(MissionType.RALLY, [MissionItem(command=5100, frame=3, x=1, y=1, z=20.0)])
        assert vehicle.plan(1) == fence and len(vehicle.plan(2)) == 1 and vehicle.plan(0) == []


def _request(seq: int):
    return M.MAVLink_mission_request_int_message(255, 190, seq, 0)


def test_a_late_copy_of_an_older_request_does_not_move_the_upload_back() -> None:
    """Soak, 5-10 % loss: a delayed copy of the request for item n-1 arrived after the
    request for n. The upload went back to n-1: on the next timeouts it resent only
    n-1, which the vehicle no longer wanted, while the last item, sent ahead, had
    completed the upload and only its final ACK was lost."""
    up = MissionUploader([_wp(i) for i in range(4)], fast_recovery=True, rtt=(0.003, 0.001))
    up.start(0.0)
    for seq in range(3):
        assert [m.seq for m in up.receive(_request(seq), 0.01 * (seq + 1))] == [seq]
    ahead = up.poll(up.deadline)
    assert [m.seq for m in ahead] == [2, 3] and up.sent_all  # the last item, behind a resend of item 2
    assert [m.seq for m in up.receive(_request(1), up.deadline - 0.001)] == [1]  # the late copy, answered
    resent = [m.seq for _ in range(3) for m in up.poll(up.deadline)]
    assert set(resent) == {2, 3}  # still where the upload stands, not at item 1
    while not up.finished:
        up.poll(up.deadline)
    assert "whether the vehicle accepted them is unknown" in str(up.error)


def test_an_upload_completed_by_an_item_sent_ahead_is_found_by_the_read_back() -> None:
    """The vehicle never asks for the last item and never sends the final ACK; the item
    went out ahead of any request, so the bridge reads back instead of saying the
    vehicle did not accept the upload."""
    items = [_wp(i) for i in range(4)]
    script = Script(last_request=len(items) - 2, final_ack="none", retries=10**6)
    with ScriptedVehicle(script) as vehicle, \
            Bridge.connect(vehicle.url, timeout_s=3.0, fast_recovery=True, **OPTIONS) as bridge:
        bridge.upload_items(MissionType.MISSION, items)
        assert vehicle.plan(0) == items


def test_a_frame_torn_at_the_end_of_a_datagram_does_not_swallow_the_next() -> None:
    """Fuzz: 30 bytes of 0xFD (a frame announcing 253 bytes) in one datagram made pymavlink
    wait for the rest, eating the genuine frames of the next datagrams: 2 s of retries."""
    from bcaca_mav.link.connection import Codec as _Codec

    def frames(*msgs):
        return b"".join(m.pack(M.MAVLink(None, 1, 1)) for m in msgs)

    codec = _Codec(None, srcSystem=255, srcComponent=190)
    codec.datagrams = True
    two = frames(_request(0), _request(1))

    def drain(datagram: bytes) -> list[int]:
        out = []
        msg = codec.parse_char(datagram)
        while msg is not None:
            out.append(getattr(msg, "seq", None))
            msg = codec.parse_char(b"")
        return out

    assert drain(two + b"\xfd" * 30) == [0, 1]  # several frames in one datagram all come out
    assert drain(frames(_request(2))) == [2]  # the torn tail is gone, not waiting for 253 bytes
    stream = _Codec(None, srcSystem=255, srcComponent=190)  # a byte stream keeps a frame across reads
    data = frames(_request(3))
    assert stream.parse_char(data[:5]) is None and stream.parse_char(data[5:]).seq == 3


def test_a_legacy_item_with_an_infinite_coordinate_is_taken_not_raised() -> None:
    """A float MISSION_ITEM with x = inf raised OverflowError out of the download; it is
    now held at the int32 limit, where the read-back comparison sees it as wrong."""
    down = MissionDownloader(MissionType.MISSION)
    down.start(0.0)
    down.receive(_count(1), 0.0)
    down.receive(M.MAVLink_mission_item_message(255, 190, 0, 6, 16, 0, 1, 0, 0, 0, 0, math.inf, -1e30, 5.0, 0), 0.1)
    (item,) = down.items
    assert (item.x, item.y) == (2**31 - 1, -(2**31))


def test_a_vehicle_asking_again_is_answered_longer_than_silence_is_waited_for() -> None:
    """Soak, 20 % loss, sans-IO replay: items sent ahead (fast recovery) make the vehicle
    ask again at once for the one it lacks; five such requests ended the upload with
    "no answer after 5 retries" while the vehicle was answering every time."""
    up = MissionUploader([_wp(i) for i in range(3)], retries=5, fast_recovery=True)
    up.start(0.0)
    up.receive(_request(0), 0.01)
    for k in range(8):  # our item 1 is lost eight times in a row; the vehicle keeps asking
        assert [m.seq for m in up.receive(_request(1), 0.1 * (k + 1))] == [1]
    assert [m.seq for m in up.receive(_request(2), 1.0)] == [2]
    up.receive(M.MAVLink_mission_ack_message(255, 190, 0, 0), 1.01)
    assert up.state is State.DONE
