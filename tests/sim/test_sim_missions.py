"""The vehicle side of the mission protocol, driven by hand: no sockets, a fake clock.

The failure table follows ArduPilot's autotest (GCSMission, GCSFence, GCSRally)
and QGroundControl MockLink's failure modes, seen from the vehicle.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from sim_helpers import (
    GCS,
    HOME,
    OTHER_GCS,
    count_msg,
    download,
    fence_items,
    item,
    of_type,
    square_mission,
    to_msg,
    upload,
    wire,
)

from sim.firmware import TransferPolicy
from sim.items import Firmware, MissionItem, MissionType, Outgoing
from sim.missions import MissionServer, UploadPhase

M = mavlink
HOME_ITEM = item(0, HOME[0], HOME[1], HOME[2], frame=M.MAV_FRAME_GLOBAL)


def server(firmware: Firmware = Firmware.PX4, max_items: int = 50) -> MissionServer:
    """A mission server; PX4 unless asked: it follows the mission page's rules (atomic uploads,
    retries) that most tests here are about. ArduPilot's rules have their own tests below."""
    return MissionServer(firmware, max_items=max_items, home=lambda: HOME_ITEM)


def rally_items() -> list[MissionItem]:
    return [
        item(i, HOME[0] + 0.001 * i, HOME[1], 30.0, command=M.MAV_CMD_NAV_RALLY_POINT, mission_type=MissionType.RALLY)
        for i in range(3)
    ]


def triangle(lat: float = HOME[0] + 0.001, lon: float = HOME[1]) -> list[tuple[float, float]]:
    return [(lat, lon), (lat + 0.0005, lon), (lat, lon + 0.0005)]


# --------------------------------------------------------------------- happy paths


@pytest.mark.parametrize("firmware", list(Firmware))
def test_mission_round_trip(firmware: Firmware) -> None:
    srv = server(firmware)
    items = square_mission(home_item=firmware is Firmware.ARDUPILOT)
    ack, _ = upload(srv, items)
    assert ack.type == M.MAV_MISSION_ACCEPTED
    got = download(srv)
    if firmware is Firmware.ARDUPILOT:
        # home at seq 0; *_INT frames come back plain, RTL's MISSION frame as 0 (SITL)
        assert got[0] == HOME_ITEM
        assert [it.frame for it in got[1:]] == [M.MAV_FRAME_GLOBAL_RELATIVE_ALT] * (len(items) - 2) + [0]
        assert [(it.command, it.x, it.y, it.z) for it in got[1:]] == [(it.command, it.x, it.y, it.z) for it in items[1:]]
    else:
        assert got == items


def test_ardupilot_seq0_is_replaced_by_home() -> None:
    srv = server(Firmware.ARDUPILOT)
    items = square_mission()
    items[0] = item(0, 10.0, 10.0, 999.0)
    upload(srv, items)
    assert download(srv)[0] == HOME_ITEM


def test_ardupilot_home_is_zero_until_set_and_readable_without_a_mission() -> None:
    home: list[MissionItem | None] = [None]
    srv = MissionServer(Firmware.ARDUPILOT, home=lambda: home[0])
    out = srv.receive(wire(M.MAVLink_mission_request_int_message(1, 1, 0, 0)), GCS, 0.0)
    (zero,) = of_type(out, "MISSION_ITEM_INT")
    assert (zero.x, zero.y, zero.z, zero.command) == (0, 0, 0.0, M.MAV_CMD_NAV_WAYPOINT)
    home[0] = HOME_ITEM
    out = srv.receive(wire(M.MAVLink_mission_request_int_message(1, 1, 0, 0)), GCS, 0.0)
    assert of_type(out, "MISSION_ITEM_INT")[0].x == HOME_ITEM.x


@pytest.mark.parametrize("firmware, expected", [(Firmware.ARDUPILOT, 0), (Firmware.PX4, 0)])
def test_clear_all(firmware: Firmware, expected: int) -> None:
    """After a clear ArduPilot reports count 0 (not 1: no home either)."""
    srv = server(firmware)
    upload(srv, square_mission(home_item=firmware is Firmware.ARDUPILOT))
    out = srv.receive(wire(M.MAVLink_mission_clear_all_message(1, 1, 0)), GCS, 0.0)
    assert of_type(out, "MISSION_ACK")[0].type == M.MAV_MISSION_ACCEPTED
    assert len(download(srv)) == expected
    assert srv.opaque_id(MissionType.MISSION) == 0


# --------------------------------------------------------------------- ArduPilot's rules


def ap_server(max_items: int = 650) -> MissionServer:
    return MissionServer(Firmware.ARDUPILOT, max_items=max_items, home=lambda: HOME_ITEM)


def numbered(n: int, base: int) -> list[MissionItem]:
    """Home and n - 1 waypoints told apart by their hold time, base + seq."""
    return [HOME_ITEM] + [item(i, params=(base + i, 0, 0, 0)) for i in range(1, n)]


def start(srv: MissionServer, items: list[MissionItem], sent: int, src: Any = GCS, now: float = 0.0) -> list[Outgoing]:
    """Start an upload and answer the first ``sent`` requests; returns the last output."""
    out = srv.receive(wire(count_msg(len(items)), src), src, now)
    for seq in range(sent):
        out = srv.receive(wire(to_msg(items[seq]), src), src, now)
    return out


def hold_times(srv: MissionServer) -> list[float]:
    return [it.param1 for it in download(srv)[1:]]


@pytest.mark.parametrize(
    "old, new, sent, expected",
    [
        # the case, observed on SITL: 10 items, then 20 abandoned after 5
        (10, 20, 5, [101, 102, 103, 104, 5, 6, 7, 8, 9]),
        # a shorter upload cuts the mission to its count at once
        (10, 5, 2, [201, 2, 3, 4]),
        # a longer one appends past the old end
        (10, 20, 14, [301 + i for i in range(13)]),
    ],
)
def test_ardupilot_writes_items_through_as_they_arrive(old: int, new: int, sent: int, expected: list[int]) -> None:
    srv = ap_server()
    upload(srv, numbered(old, 0))
    base = {5: 200, 20: 100 if sent == 5 else 300}[new]
    start(srv, numbered(new, base), sent)
    assert srv.upload_phase(MissionType.MISSION) is UploadPhase.RECEIVING
    out = srv.poll(100.0)  # the station is gone: cancelled, what was written stays
    assert of_type(out, "MISSION_ACK")[0].type == M.MAV_MISSION_OPERATION_CANCELLED
    assert [t.text for t in of_type(out, "STATUSTEXT")] == ["Mission upload timeout"]
    assert hold_times(srv) == [float(v) for v in expected]


def test_ardupilot_refused_item_leaves_the_items_written_before_it() -> None:
    srv = ap_server()
    upload(srv, numbered(6, 0))
    items = numbered(6, 50)
    items[3] = item(3, 91.0)
    ack, _ = upload(srv, items)
    assert ack.type == M.MAV_MISSION_INVALID_PARAM5_X
    assert hold_times(srv) == [51.0, 52.0, 3.0, 4.0, 5.0]


def test_ardupilot_resends_each_second_and_cancels_eight_seconds_after_the_last_item() -> None:
    srv = ap_server()
    items = numbered(4, 0)
    start(srv, items, 1, now=0.0)
    requests, t, cancelled = [], 0.0, []
    while not cancelled and t < 20:
        t = round(t + 0.05, 2)
        out = srv.poll(t)
        requests += [(t, r.seq) for r in of_type(out, "MISSION_REQUEST")]
        cancelled = of_type(out, "MISSION_ACK")
    assert [seq for _, seq in requests] == [1] * 7 and requests[0][0] == pytest.approx(1.0, abs=0.06)
    assert t == pytest.approx(8.0, abs=0.06) and cancelled[0].type == M.MAV_MISSION_OPERATION_CANCELLED


def test_ardupilot_wrong_seq_is_nacked_and_the_upload_goes_on() -> None:
    srv = ap_server()
    items = numbered(4, 0)
    start(srv, items, 2)
    for wrong in (1, 3):  # a duplicate, and one ahead
        out = srv.receive(wire(to_msg(items[wrong])), GCS, 0.0)
        assert [a.type for a in of_type(out, "MISSION_ACK")] == [M.MAV_MISSION_INVALID_SEQUENCE]
    # neither a cancel ACK from the uploader nor a download stops it; the download is DENIED
    assert srv.receive(wire(M.MAVLink_mission_ack_message(1, 1, 15, 0)), GCS, 0.0) == []
    out = srv.receive(wire(M.MAVLink_mission_request_list_message(1, 1, 0)), GCS, 0.0)
    assert of_type(out, "MISSION_ACK")[0].type == M.MAV_MISSION_DENIED
    out = srv.receive(wire(to_msg(items[2])), GCS, 0.0)
    assert of_type(out, "MISSION_REQUEST")[0].seq == 3


def test_ardupilot_second_station_is_denied_on_the_uploaders_link() -> None:
    srv = ap_server()
    items = numbered(4, 0)
    start(srv, items, 1)
    out = srv.receive(wire(to_msg(items[1]), OTHER_GCS), OTHER_GCS, 0.0)
    (ack,) = out
    assert ack.to == GCS.peer and ack.msg.type == M.MAV_MISSION_DENIED and ack.msg.target_system == OTHER_GCS.sysid
    out = srv.receive(wire(M.MAVLink_mission_clear_all_message(1, 1, 0), OTHER_GCS), OTHER_GCS, 0.0)
    assert [a.type for a in of_type(out, "MISSION_ACK")] == [M.MAV_MISSION_DENIED, M.MAV_MISSION_ERROR]
    # the uploader's own clear ends its upload
    out = srv.receive(wire(M.MAVLink_mission_clear_all_message(1, 1, 0)), GCS, 0.0)
    assert of_type(out, "MISSION_ACK")[0].type == M.MAV_MISSION_ACCEPTED
    out = srv.receive(wire(to_msg(items[1])), GCS, 0.0)
    assert of_type(out, "MISSION_ACK")[0].type == M.MAV_MISSION_ERROR  # no upload any more


def test_ardupilot_download_past_the_end_tells_the_count_and_legacy_request_gets_a_float_item() -> None:
    srv = ap_server()
    upload(srv, numbered(3, 0))
    out = srv.receive(wire(M.MAVLink_mission_request_int_message(1, 1, 7, 0)), GCS, 0.0)
    assert [o.msg.get_type() for o in out] == ["MISSION_COUNT", "MISSION_ACK"]
    assert of_type(out, "MISSION_COUNT")[0].count == 3
    assert of_type(out, "MISSION_ACK")[0].type == M.MAV_MISSION_INVALID_SEQUENCE
    out = srv.receive(wire(M.MAVLink_mission_request_message(1, 1, 1, 0)), GCS, 0.0)
    (legacy,) = of_type(out, "MISSION_ITEM")
    assert legacy.x == pytest.approx(HOME[0], abs=1e-6)


@pytest.mark.parametrize("mission_type, capacity", [(MissionType.MISSION, 650), (MissionType.FENCE, 70), (MissionType.RALLY, 46)])
def test_ardupilot_capacities(mission_type: MissionType, capacity: int) -> None:
    srv = ap_server()
    for count, result in ((capacity + 1, M.MAV_MISSION_NO_SPACE), (capacity, None)):
        out = srv.receive(wire(count_msg(count, mission_type)), GCS, 0.0)
        acks = of_type(out, "MISSION_ACK")
        assert (acks[0].type if acks else None) == result
    assert f"Only {capacity} items" in of_type(srv.receive(wire(count_msg(999, mission_type)), GCS, 0.0), "STATUSTEXT")[0].text


def test_ardupilot_refuses_uploads_in_the_first_seconds_of_boot() -> None:
    clock = [0.0]
    srv = MissionServer(Firmware.ARDUPILOT, home=lambda: HOME_ITEM, booting=lambda w: clock[0] < w)
    out = srv.receive(wire(count_msg(3)), GCS, 0.0)
    assert of_type(out, "MISSION_ACK")[0].type == M.MAV_MISSION_NO_SPACE
    assert "Only 0 items" in of_type(out, "STATUSTEXT")[0].text
    clock[0] = 2.0
    assert upload(srv, numbered(3, 0))[0].type == M.MAV_MISSION_ACCEPTED


def test_ardupilot_fence_is_atomic_and_rally_written_through() -> None:
    srv = ap_server()
    poly = fence_items([[(HOME[0], HOME[1]), (HOME[0] + 0.001, HOME[1]), (HOME[0], HOME[1] + 0.001)]])
    upload(srv, poly, MissionType.FENCE)
    start(srv, poly[:1] + poly[:1], 1)  # (a mission upload meanwhile does not matter)
    out = srv.receive(wire(count_msg(3, MissionType.FENCE)), GCS, 0.0)
    srv.receive(wire(to_msg(dataclasses.replace(poly[0], x=poly[0].x + 5))), GCS, 0.0)
    srv.poll(100.0)
    assert [it.x for it in download(srv, MissionType.FENCE)] == [it.x for it in poly]
    rally = rally_items()
    upload(srv, rally, MissionType.RALLY)
    moved = [dataclasses.replace(r, z=r.z + 7.8) for r in rally]
    srv.receive(wire(count_msg(3, MissionType.RALLY)), GCS, 0.0)
    srv.receive(wire(to_msg(moved[0])), GCS, 0.0)
    srv.poll(200.0)
    assert [it.z for it in download(srv, MissionType.RALLY)] == [37.0, 30.0, 30.0]  # int16 metres
    assert out


def test_clear_all_types_at_once() -> None:
    srv = server()
    upload(srv, square_mission())
    upload(srv, rally_items(), MissionType.RALLY)
    out = srv.receive(wire(M.MAVLink_mission_clear_all_message(1, 1, 255)), GCS, 0.0)
    assert of_type(out, "MISSION_ACK")[0].type == M.MAV_MISSION_ACCEPTED
    assert srv.items(MissionType.RALLY) == () and srv.stored(MissionType.MISSION) == ()


def test_empty_upload_clears() -> None:
    srv = server(Firmware.PX4)
    upload(srv, square_mission(home_item=False))
    ack, _ = upload(srv, [])
    assert ack.type == M.MAV_MISSION_ACCEPTED and srv.items(MissionType.MISSION) == ()


def test_max_items_exactly_fits() -> None:
    srv = server(Firmware.PX4, max_items=3)
    ack, _ = upload(srv, [item(i) for i in range(3)])
    assert ack.type == M.MAV_MISSION_ACCEPTED


# --------------------------------------------------------------------- failures


def _bad(field: str, value: object, **kw: object) -> list[MissionItem]:
    items = square_mission()
    good = items[2]
    items[2] = MissionItem(**{**good.__dict__, field: value, **kw})
    return items


FAILURES = [
    # (id, mission type, items, expected MAV_MISSION_RESULT)
    ("no-space", MissionType.MISSION, [item(i) for i in range(51)], M.MAV_MISSION_NO_SPACE),
    ("lat-91", MissionType.MISSION, _bad("x", 91 * 10**7), M.MAV_MISSION_INVALID_PARAM5_X),
    ("lat-minus-91", MissionType.MISSION, _bad("x", -91 * 10**7), M.MAV_MISSION_INVALID_PARAM5_X),
    ("lon-181", MissionType.MISSION, _bad("y", 181 * 10**7), M.MAV_MISSION_INVALID_PARAM6_Y),
    ("alt-nan", MissionType.MISSION, _bad("z", math.nan), M.MAV_MISSION_INVALID_PARAM7),
    ("alt-absurd", MissionType.MISSION, _bad("z", 1e9), M.MAV_MISSION_INVALID_PARAM7),
    ("alt-inf", MissionType.MISSION, _bad("z", -math.inf), M.MAV_MISSION_INVALID_PARAM7),
    ("unknown-command", MissionType.MISSION, _bad("command", 31999), M.MAV_MISSION_UNSUPPORTED),
    (
        "fence-command-in-mission",
        MissionType.MISSION,
        _bad("command", M.MAV_CMD_NAV_FENCE_RETURN_POINT),
        M.MAV_MISSION_UNSUPPORTED,
    ),
    ("local-frame", MissionType.MISSION, _bad("frame", M.MAV_FRAME_LOCAL_NED), M.MAV_MISSION_UNSUPPORTED_FRAME),
    ("frame-past-enum", MissionType.MISSION, _bad("frame", 99), M.MAV_MISSION_UNSUPPORTED_FRAME),
    (
        "jump-past-end",
        MissionType.MISSION,
        _bad("command", M.MAV_CMD_DO_JUMP, param1=40.0, frame=M.MAV_FRAME_MISSION),
        M.MAV_MISSION_ERROR,
    ),
    ("fence-polygon-short", MissionType.FENCE, fence_items([triangle()], stated=4), M.MAV_MISSION_ERROR),
    ("fence-polygon-two-vertices", MissionType.FENCE, fence_items([triangle()[:2]]), M.MAV_MISSION_ERROR),
    (
        "fence-polygon-mixed",
        MissionType.FENCE,
        fence_items([triangle()])[:2] + fence_items([triangle()], command=M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION)[2:],
        M.MAV_MISSION_ERROR,
    ),
    (
        "fence-circle-radius-0",
        MissionType.FENCE,
        [item(0, command=M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, mission_type=MissionType.FENCE)],
        M.MAV_MISSION_INVALID_PARAM1,
    ),
    (
        "fence-local-frame",
        MissionType.FENCE,
        [MissionItem(**{**fence_items([triangle()])[0].__dict__, "frame": 1})],
        M.MAV_MISSION_UNSUPPORTED_FRAME,
    ),
    (
        "rally-lat-91",
        MissionType.RALLY,
        [item(0, 91.0, 0.0, 30, command=M.MAV_CMD_NAV_RALLY_POINT, mission_type=MissionType.RALLY)],
        M.MAV_MISSION_INVALID_PARAM5_X,
    ),
    ("rally-waypoint", MissionType.RALLY, [item(0, mission_type=MissionType.RALLY)], M.MAV_MISSION_UNSUPPORTED),
]


@pytest.mark.parametrize("mission_type, items, expected", [f[1:] for f in FAILURES], ids=[f[0] for f in FAILURES])
def test_failed_upload_leaves_previous_plan(mission_type: MissionType, items: list, expected: int) -> None:
    srv = server()
    previous = {
        MissionType.MISSION: square_mission(3),
        MissionType.FENCE: fence_items([triangle()]),
        MissionType.RALLY: rally_items(),
    }
    for t, its in previous.items():
        upload(srv, its, t)
    before = {t: srv.items(t) for t in MissionType}
    ids = {t: srv.opaque_id(t) for t in MissionType}
    ack, _ = upload(srv, items, mission_type)
    assert ack.type == expected
    assert ack.mission_type == mission_type
    assert {t: srv.items(t) for t in MissionType} == before
    assert {t: srv.opaque_id(t) for t in MissionType} == ids
    assert srv.upload_phase(mission_type) is UploadPhase.IDLE


@pytest.mark.parametrize(
    "msg",
    [
        count_msg(3, mission_type=7),
        M.MAVLink_mission_request_list_message(1, 1, 9),
        M.MAVLink_mission_request_int_message(1, 1, 0, 3),
        M.MAVLink_mission_clear_all_message(1, 1, 4),
    ],
    ids=["count", "request-list", "request", "clear"],
)
def test_unknown_mission_type_is_unsupported(msg: object) -> None:
    out = server().receive(wire(msg), GCS, 0.0)
    assert of_type(out, "MISSION_ACK")[0].type == M.MAV_MISSION_UNSUPPORTED


def test_second_station_is_denied_while_first_uploads() -> None:
    srv = server()
    items = square_mission()
    srv.receive(wire(count_msg(len(items))), GCS, 0.0)
    srv.receive(wire(to_msg(items[0])), GCS, 0.0)
    for msg in (count_msg(2), to_msg(items[1]), M.MAVLink_mission_clear_all_message(1, 1, 0)):
        out = srv.receive(wire(msg, OTHER_GCS), OTHER_GCS, 0.0)
        (ack,) = of_type(out, "MISSION_ACK")
        assert ack.type == M.MAV_MISSION_DENIED and ack.target_system == OTHER_GCS.sysid
        assert all(o.to == OTHER_GCS.peer for o in out)
    # the first station is undisturbed
    for it in items[1:]:
        out = srv.receive(wire(to_msg(it)), GCS, 0.0)
    assert of_type(out, "MISSION_ACK")[0].type == M.MAV_MISSION_ACCEPTED
    assert srv.items(MissionType.MISSION)[1:] == tuple(items[1:])


def test_second_station_may_download_the_stored_plan_meanwhile() -> None:
    srv = server(Firmware.PX4)
    old = square_mission(2, home_item=False)
    upload(srv, old)
    srv.receive(wire(count_msg(3)), GCS, 0.0)
    assert download(srv, src=OTHER_GCS) == old


def test_download_snapshot_survives_a_concurrent_upload() -> None:
    srv = server(Firmware.PX4)
    old = square_mission(2, home_item=False)
    upload(srv, old)
    out = srv.receive(wire(M.MAVLink_mission_request_list_message(1, 1, 0)), OTHER_GCS, 0.0)
    assert of_type(out, "MISSION_COUNT")[0].count == len(old)
    upload(srv, square_mission(6, home_item=False))  # another station commits meanwhile
    reply = srv.receive(wire(M.MAVLink_mission_request_int_message(1, 1, 1, 0), OTHER_GCS), OTHER_GCS, 0.5)
    assert MissionItem.from_message(of_type(reply, "MISSION_ITEM_INT")[0]) == old[1]


def test_download_past_the_end_is_invalid_sequence() -> None:
    srv = server(Firmware.PX4)
    upload(srv, square_mission(2, home_item=False))
    out = srv.receive(wire(M.MAVLink_mission_request_int_message(1, 1, 99, 0)), GCS, 0.0)
    assert of_type(out, "MISSION_ACK")[0].type == M.MAV_MISSION_INVALID_SEQUENCE


def test_item_past_count_is_invalid_sequence_and_changes_nothing() -> None:
    srv = server()
    upload(srv, square_mission(2))
    before = srv.items(MissionType.MISSION)
    srv.receive(wire(count_msg(3)), GCS, 0.0)
    out = srv.receive(wire(to_msg(item(5))), GCS, 0.0)
    assert of_type(out, "MISSION_ACK")[0].type == M.MAV_MISSION_INVALID_SEQUENCE
    assert srv.items(MissionType.MISSION) == before
    assert srv.upload_phase(MissionType.MISSION) is UploadPhase.IDLE


# --------------------------------------------------------------------- lossy links, by hand


def test_out_of_sequence_item_is_dropped_and_expected_requested_again() -> None:
    srv = server(Firmware.PX4)
    items = square_mission(3, home_item=False)
    srv.receive(wire(count_msg(len(items))), GCS, 0.0)
    srv.receive(wire(to_msg(items[0])), GCS, 0.0)
    out = srv.receive(wire(to_msg(items[2])), GCS, 0.0)  # item 1 was lost
    assert [r.seq for r in of_type(out, "MISSION_REQUEST_INT")] == [1]
    for it in items[1:]:
        out = srv.receive(wire(to_msg(it)), GCS, 0.0)
    assert of_type(out, "MISSION_ACK")[0].type == M.MAV_MISSION_ACCEPTED
    assert srv.items(MissionType.MISSION) == tuple(items)


def test_duplicates_are_harmless() -> None:
    srv = server(Firmware.PX4)
    items = square_mission(3, home_item=False)
    srv.receive(wire(count_msg(len(items))), GCS, 0.0)
    for it in items[:-1]:
        srv.receive(wire(to_msg(it)), GCS, 0.0)
        assert srv.receive(wire(to_msg(it)), GCS, 0.0) == []
        assert srv.receive(wire(count_msg(len(items))), GCS, 0.0)  # a late COUNT copy
    out = srv.receive(wire(to_msg(items[-1])), GCS, 0.0)
    assert of_type(out, "MISSION_ACK")[0].type == M.MAV_MISSION_ACCEPTED
    assert srv.items(MissionType.MISSION) == tuple(items)


def test_lost_final_ack_is_sent_again_for_a_repeated_last_item() -> None:
    srv = server(Firmware.PX4)
    items = square_mission(2, home_item=False)
    ack, _ = upload(srv, items)
    out = srv.receive(wire(to_msg(items[-1])), GCS, 1.0)
    assert of_type(out, "MISSION_ACK") == [ack]
    assert srv.receive(wire(to_msg(items[-1]), OTHER_GCS), OTHER_GCS, 1.0) == []


def test_requests_again_after_timeout_then_cancels() -> None:
    timeouts = TransferPolicy()
    srv = server()
    old = square_mission(2)
    upload(srv, old)
    before = srv.items(MissionType.MISSION)
    items = square_mission(4)
    srv.receive(wire(count_msg(len(items))), GCS, 0.0)
    t = 0.0
    assert srv.poll(t + 1.4) == []  # 1500 ms for the first item
    out = srv.poll(t + 1.5)
    assert [r.seq for r in of_type(out, "MISSION_REQUEST_INT")] == [0]
    t = 1.6
    srv.receive(wire(to_msg(items[0])), GCS, t)  # items flow: 250 ms from now on
    requests = []
    cancelled = []
    while t < 5.0 and not cancelled:
        t += 0.05
        out = srv.poll(t)
        requests += of_type(out, "MISSION_REQUEST_INT")
        cancelled = of_type(out, "MISSION_ACK")
    assert [r.seq for r in requests] == [1] * timeouts.retries
    assert cancelled[0].type == M.MAV_MISSION_OPERATION_CANCELLED
    assert any("cancel" in m.text for m in of_type(out, "STATUSTEXT"))
    # each period starts when the poll saw the deadline pass: at most one poll step late
    periods = timeouts.retries + 1
    assert 1.6 + 0.25 * periods <= t + 1e-9 <= 1.6 + 0.3 * periods + 1e-9
    assert srv.items(MissionType.MISSION) == before
    assert srv.upload_phase(MissionType.MISSION) is UploadPhase.IDLE
    assert srv.next_deadline() is None


def test_progress_resets_retries() -> None:
    srv = server(Firmware.PX4)
    items = square_mission(6, home_item=False)
    srv.receive(wire(count_msg(len(items))), GCS, 0.0)
    t = 0.0
    for it in items:
        t += 0.9  # each item answers only the fourth request: slow but steady
        srv.poll(t)
        out = srv.receive(wire(to_msg(it)), GCS, t)
    assert of_type(out, "MISSION_ACK")[0].type == M.MAV_MISSION_ACCEPTED


def test_station_cancels_with_an_error_ack() -> None:
    srv = server()
    upload(srv, square_mission(2))
    before = srv.items(MissionType.MISSION)
    srv.receive(wire(count_msg(4)), GCS, 0.0)
    srv.receive(wire(to_msg(item(0))), GCS, 0.0)
    cancel = M.MAVLink_mission_ack_message(1, 1, M.MAV_MISSION_OPERATION_CANCELLED, 0)
    assert srv.receive(wire(cancel), GCS, 0.1) == []
    assert srv.upload_phase(MissionType.MISSION) is UploadPhase.IDLE
    assert srv.items(MissionType.MISSION) == before
    assert srv.poll(100.0) == []


def test_same_station_restarts_with_a_new_count() -> None:
    srv = server(Firmware.PX4)
    srv.receive(wire(count_msg(5)), GCS, 0.0)
    srv.receive(wire(to_msg(item(0))), GCS, 0.0)
    items = square_mission(2, home_item=False)
    ack, _ = upload(srv, items)
    assert ack.type == M.MAV_MISSION_ACCEPTED and srv.items(MissionType.MISSION) == tuple(items)


def test_vanished_station_frees_the_transfer_for_another() -> None:
    srv = server(Firmware.PX4)
    srv.receive(wire(count_msg(5)), GCS, 0.0)
    t = 0.0
    while srv.upload_phase(MissionType.MISSION) is UploadPhase.RECEIVING:
        t += 0.1
        srv.poll(t)
    assert t < 10.0
    ack, _ = upload(srv, square_mission(1, home_item=False), src=OTHER_GCS, now=t)
    assert ack.type == M.MAV_MISSION_ACCEPTED


def test_replies_go_to_the_requesting_peer() -> None:
    srv = server()
    _, out = upload(srv, square_mission(1))
    assert out and all(o.to == GCS.peer for o in out)
    assert all(o.msg.target_system == GCS.sysid for o in out)


# --------------------------------------------------------------------- QGC MockLink's failure modes
#
# MockLink injects faults on the vehicle's side to test QGroundControl (no response to a
# request, an incorrect sequence number, an error ACK instead of an item, no final ACK);
# here the ground station misbehaves in the same ways and the vehicle must cope.


Answer = Callable[[int, int, list], list]


def _ignore_first(target: int) -> Answer:
    def answer(seq: int, attempt: int, items: list) -> list:
        return [] if seq == target and attempt == 1 else [to_msg(items[seq])]

    return answer


def _wrong_item_for(target: int) -> Answer:
    def answer(seq: int, attempt: int, items: list) -> list:
        if seq == target and attempt == 1:
            return [to_msg(items[seq + 1])]
        return [to_msg(items[seq])]

    return answer


def _error_ack_for(target: int) -> Answer:
    def answer(seq: int, attempt: int, items: list) -> list:
        if seq == target:
            return [M.MAVLink_mission_ack_message(1, 1, M.MAV_MISSION_ERROR, 0)]
        return [to_msg(items[seq])]

    return answer


def _silent_after(target: int) -> Answer:
    def answer(seq: int, attempt: int, items: list) -> list:
        return [] if seq >= target else [to_msg(items[seq])]

    return answer


def _twice(seq: int, attempt: int, items: list) -> list:
    return [to_msg(items[seq]), to_msg(items[seq])]


MOCKLINK_MODES = [
    # (what the station does, how it answers requests, the final ACK or None, new plan kept)
    ("skips-request-0-once", _ignore_first(0), M.MAV_MISSION_ACCEPTED, True),
    ("skips-request-1-once", _ignore_first(1), M.MAV_MISSION_ACCEPTED, True),
    ("wrong-item-for-request-1", _wrong_item_for(1), M.MAV_MISSION_ACCEPTED, True),
    ("error-ack-instead-of-item-0", _error_ack_for(0), None, False),
    ("error-ack-instead-of-item-1", _error_ack_for(1), None, False),
    ("silent-after-count", _silent_after(0), M.MAV_MISSION_OPERATION_CANCELLED, False),
    ("silent-mid-upload", _silent_after(3), M.MAV_MISSION_OPERATION_CANCELLED, False),
    ("every-item-twice", _twice, M.MAV_MISSION_ACCEPTED, True),
]


def scripted_upload(srv: MissionServer, items: list, answer: Answer, max_s: float = 20.0) -> Any:
    """A station that answers each request through `answer`; returns the final ACK or None."""
    attempts: dict[int, int] = {}
    t = 0.0
    pending = srv.receive(wire(count_msg(len(items))), GCS, t)
    while t < max_s:
        for out in pending:
            if out.msg.get_type() == "MISSION_ACK":
                return out.msg
        replies = []
        for req in of_type(pending, "MISSION_REQUEST_INT"):
            attempts[req.seq] = attempts.get(req.seq, 0) + 1
            replies += answer(req.seq, attempts[req.seq], items)
        pending = [o for r in replies for o in srv.receive(wire(r), GCS, t)]
        if not pending:
            if srv.upload_phase(MissionType.MISSION) is UploadPhase.IDLE and replies:
                return None  # the station cancelled; the vehicle says nothing more
            t += 0.05
            pending = srv.poll(t)
    raise AssertionError("the scripted upload neither finished nor timed out")


@pytest.mark.parametrize("answer, final, kept", [m[1:] for m in MOCKLINK_MODES], ids=[m[0] for m in MOCKLINK_MODES])
def test_mocklink_failure_modes(answer: Answer, final: int | None, kept: bool) -> None:
    srv = server(Firmware.PX4)
    old = square_mission(2, home_item=False)
    upload(srv, old)
    new = square_mission(4, home_item=False)
    ack = scripted_upload(srv, new, answer)
    assert (ack.type if ack is not None else None) == final
    assert srv.items(MissionType.MISSION) == tuple(new if kept else old)
    assert srv.upload_phase(MissionType.MISSION) is UploadPhase.IDLE
