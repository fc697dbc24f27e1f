"""The fault catalogue: how an upload or download ends for each known way a link or a peer fails.

Two tables, one parametrised test each; the test ids name the case, so
``pytest tests/reliability/test_catalogue.py -v`` is the readable index.

GROUND: the bridge against a scripted misbehaving vehicle (scripted_vehicle.py),
one QGC MockLink failure mode or ArduPilot autotest (GCSMission, GCSFence,
GCSRally) case a row. Each row states how the bridge must end (a result, or
success), what the vehicle must hold afterwards (the old plan or the new one:
nothing lost, nothing half-written), and a time budget derived from the
bridge's timeouts. The test allows a multiple of the budget (no hang, even on a
loaded machine); ``python bench/catalogue.py`` times every row against the
budget itself.

VEHICLE: a raw pymavlink ground station against the bundled simulator. Cases
the simulator's own tests already prove are listed with the test that does
(``covered_by``) and checked to still exist there, so that each case is proven
once and this table stays the index.
"""

from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from scripted_vehicle import NEVER, Script, ScriptedVehicle

from bcaca_mav.errors import MissionTransferError
from bcaca_mav.link.bridge import READBACK_PATIENCE, Bridge
from bcaca_mav.link.results import MissionResult
from bcaca_mav.link.transfer import HEARD_RETRY_FACTOR
from bcaca_mav.mission.items import MissionItem, MissionType

M = mavlink
TESTS = Path(__file__).resolve().parents[1]

# Short timeouts keep the catalogue fast; every budget below is derived from them.
TIMEOUT_S, ITEM_TIMEOUT_S, RETRIES = 0.3, 0.1, 3
# The spec's timing (fast_recovery=False): the budgets count its fixed waits, and a row
# such as request-1-never-sent is the spec's case (with send-ahead, the default on an
# ArduPilot heartbeat, the item the vehicle never asks for reaches it anyway).
OPTIONS = dict(transfer_timeout_s=TIMEOUT_S, item_timeout_s=ITEM_TIMEOUT_S, retries=RETRIES, fast_recovery=False)
# The scripted vehicle heartbeats: a vehicle still heard is given HEARD_RETRY_FACTOR times the retries.
COUNT_GIVE_UP_S = (RETRIES * HEARD_RETRY_FACTOR + 1) * TIMEOUT_S  # no answer to MISSION_COUNT / REQUEST_LIST at all
ITEM_GIVE_UP_S = (RETRIES * HEARD_RETRY_FACTOR + 1) * ITEM_TIMEOUT_S  # no answer while items flow
HANG_FACTOR = 5  # the tests' limit, as a multiple of a row's budget (the budget itself is benchmarked)


def wp(i: int, alt_m: float = 30.0) -> MissionItem:
    return MissionItem(command=16, frame=6, x=-353632620 + 100 * i, y=1491652370 + 100 * i, z=alt_m)


OLD = [wp(0, 0.0), wp(1), wp(2)]  # seq 0 is home (ArduPilot)
NEW = [wp(0, 0.0)] + [wp(10 + i, 40.0) for i in range(4)]


@dataclass(frozen=True)
class GroundCase:
    id: str
    source: str  # where the case comes from
    script: Script
    op: str = "upload"  # or "download"
    result: MissionResult | None = None  # None: success
    holds: str = "old"  # what the vehicle holds after an upload: "old" or "new"
    budget_s: float = 1.0  # what the bridge's timeouts allow, plus scheduling; no hang beyond
    note: str = ""


# fmt: off
GROUND = [
    # -- upload -------------------------------------------------------------------------
    GroundCase("count-first-response-lost", "MockLink FailWriteMissionCountFirstResponse",
               Script(ignore_counts=1), result=None, holds="new", budget_s=TIMEOUT_S + 0.3),
    GroundCase("count-never-answered", "MockLink FailWriteMissionCountNoResponse",
               Script(ignore_counts=NEVER), result=MissionResult.TIMEOUT, budget_s=COUNT_GIVE_UP_S + 0.3),
    GroundCase("count-denied-second-gcs", "ArduPilot GCSMission: another GCS is uploading (DENIED)",
               Script(count_reply=M.MAV_MISSION_DENIED), result=MissionResult.DENIED, budget_s=0.3),
    GroundCase("count-over-capacity", "ArduPilot GCSMission: count over capacity (NO_SPACE)",
               Script(capacity=3), result=MissionResult.NO_SPACE, budget_s=0.3),
    GroundCase("request-0-nack", "MockLink FailWriteRequest0ErrorAck",
               Script(nack_instead_of_request=(0, M.MAV_MISSION_ERROR)), result=MissionResult.ERROR, budget_s=0.3),
    GroundCase("request-1-nack", "MockLink FailWriteRequest1ErrorAck",
               Script(nack_instead_of_request=(1, M.MAV_MISSION_INVALID)), result=MissionResult.INVALID, budget_s=0.3),
    GroundCase("vehicle-cancels-mid-upload", "ArduPilot GCSMission: the vehicle gives up (OPERATION_CANCELLED)",
               Script(nack_instead_of_request=(2, M.MAV_MISSION_OPERATION_CANCELLED)),
               result=MissionResult.OPERATION_CANCELLED, budget_s=0.3),
    GroundCase("request-1-never-sent", "MockLink FailWriteRequest1NoResponse",
               Script(last_request=0, retries=10**6), result=MissionResult.TIMEOUT, budget_s=ITEM_GIVE_UP_S + 0.3),
    GroundCase("request-0-wrong-seq", "MockLink FailWriteRequest0IncorrectSequence",
               Script(wrong_request_seq={0: 1}, retries=10**6), result=MissionResult.TIMEOUT,
               budget_s=ITEM_GIVE_UP_S + 0.3),
    GroundCase("request-past-count", "issue: request for a seq past the count",
               Script(wrong_request_seq={1: len(NEW)}, retries=10**6), result=MissionResult.TIMEOUT,
               budget_s=ITEM_GIVE_UP_S + 0.3, note="the bridge cannot answer it and keeps waiting for a valid request"),
    GroundCase("requests-of-another-mission-type", "issue: wrong mission_type",
               Script(request_mission_type=MissionType.FENCE, retries=10**6), result=MissionResult.TIMEOUT,
               budget_s=COUNT_GIVE_UP_S + 0.3),
    GroundCase("item-lat-rejected", "ArduPilot GCSMission: latitude 91 (INVALID_PARAM5_X)",
               Script(reject_item=(2, M.MAV_MISSION_INVALID_PARAM5_X)), result=MissionResult.INVALID_PARAM5_X),
    GroundCase("item-lon-rejected", "ArduPilot GCSMission: longitude 181 (INVALID_PARAM6_Y)",
               Script(reject_item=(2, M.MAV_MISSION_INVALID_PARAM6_Y)), result=MissionResult.INVALID_PARAM6_Y),
    GroundCase("item-alt-rejected", "ArduPilot GCSMission: NaN altitude (INVALID_PARAM7)",
               Script(reject_item=(2, M.MAV_MISSION_INVALID_PARAM7)), result=MissionResult.INVALID_PARAM7),
    GroundCase("final-ack-lost", "MockLink FailWriteFinalAckNoResponse",
               Script(final_ack="none"), result=None, holds="new", budget_s=ITEM_GIVE_UP_S + 0.5,
               note="the bridge reads back, finds the new items and says so"),
    GroundCase("final-ack-error", "MockLink FailWriteFinalAckErrorAck",
               Script(final_ack="error", final_ack_result=M.MAV_MISSION_ERROR), result=MissionResult.ERROR),
    GroundCase("final-ack-before-all-items", "MockLink FailWriteFinalAckMissingRequests",
               Script(final_ack="early"), result=MissionResult.PROTOCOL_ERROR),
    GroundCase("unexpected-ack-item-request", "MockLink sendUnexpectedMissionAck/Item/Request",
               Script(unexpected_on_connect=True), result=None, holds="new"),
    GroundCase("traffic-from-another-system", "issue: item from the wrong system id",
               Script(foreign_noise=True), result=None, holds="new", budget_s=1.5),
    GroundCase("vehicle-reboots-mid-upload", "issue: vehicle reboot (heartbeat stops) mid-transfer",
               Script(reboot_after_item=1, reboot_s=1.0), result=MissionResult.TIMEOUT,
               budget_s=ITEM_GIVE_UP_S + COUNT_GIVE_UP_S + 0.3,
               note="times out, then reads back after the reboot: the old plan"),
    # -- download -----------------------------------------------------------------------
    GroundCase("list-first-response-lost", "MockLink FailReadRequestListFirstResponse",
               Script(ignore_request_lists=1), op="download", budget_s=TIMEOUT_S + 0.3),
    GroundCase("list-never-answered", "MockLink FailReadRequestListNoResponse",
               Script(ignore_request_lists=NEVER), op="download", result=MissionResult.TIMEOUT,
               budget_s=COUNT_GIVE_UP_S + 0.3),
    GroundCase("read-0-never-answered", "MockLink FailReadRequest0NoResponse",
               Script(ignore_reads={0: NEVER}), op="download", result=MissionResult.TIMEOUT, budget_s=ITEM_GIVE_UP_S + 0.3),
    GroundCase("read-1-never-answered", "MockLink FailReadRequest1NoResponse",
               Script(ignore_reads={1: NEVER}), op="download", result=MissionResult.TIMEOUT, budget_s=ITEM_GIVE_UP_S + 0.3),
    GroundCase("read-1-first-response-lost", "MockLink FailReadRequest1FirstResponse",
               Script(ignore_reads={1: 1}), op="download", budget_s=ITEM_TIMEOUT_S + 0.3),
    GroundCase("read-0-wrong-seq", "MockLink FailReadRequest0IncorrectSequence",
               Script(wrong_read_seq=frozenset({0})), op="download", result=MissionResult.TIMEOUT,
               budget_s=ITEM_GIVE_UP_S + 0.3),
    GroundCase("read-1-wrong-seq", "MockLink FailReadRequest1IncorrectSequence",
               Script(wrong_read_seq=frozenset({1})), op="download", result=MissionResult.TIMEOUT,
               budget_s=ITEM_GIVE_UP_S + 0.3),
    GroundCase("read-0-nack", "MockLink FailReadRequest0ErrorAck",
               Script(read_nack=(0, M.MAV_MISSION_ERROR)), op="download", result=MissionResult.ERROR, budget_s=0.3),
    GroundCase("read-1-nack", "MockLink FailReadRequest1ErrorAck",
               Script(read_nack=(1, M.MAV_MISSION_DENIED)), op="download", result=MissionResult.DENIED, budget_s=0.3),
    GroundCase("read-1-invalid-sequence", "MockLink FailReadRequest1ErrorAck with INVALID_SEQUENCE",
               Script(read_nack=(1, M.MAV_MISSION_INVALID_SEQUENCE)), op="download", result=MissionResult.TIMEOUT,
               budget_s=ITEM_GIVE_UP_S + 0.3,
               note="ArduPilot's INVALID_SEQUENCE NACKs of an upload can arrive during the read-back that follows: "
                    "a download takes it for a stale NACK and keeps asking"),
]
# fmt: on


@dataclass(frozen=True)
class GroundRun:
    elapsed_s: float  # wall time of the bridge's call
    error: MissionTransferError | None
    got: tuple[MissionItem, ...] | None  # what a download returned
    held: list[MissionItem]  # what the vehicle holds afterwards


def run_ground_case(case: GroundCase) -> GroundRun:
    """One row against a fresh scripted vehicle (also what bench/catalogue.py times)."""
    with ScriptedVehicle(case.script, plans={0: OLD}) as vehicle, Bridge.connect(vehicle.url, timeout_s=3.0, **OPTIONS) as bridge:
        t0 = time.monotonic()
        error: MissionTransferError | None = None
        got = None
        try:
            if case.op == "upload":
                bridge.upload_items(MissionType.MISSION, NEW)
            else:
                got = bridge.download_items(MissionType.MISSION)
        except MissionTransferError as exc:
            error = exc
        return GroundRun(time.monotonic() - t0, error, got, vehicle.plan(0))


@pytest.mark.parametrize("case", GROUND, ids=[c.id for c in GROUND])
def test_ground_side(case: GroundCase) -> None:
    run = run_ground_case(case)
    # No hang: a generous multiple of the row's budget, so that a loaded machine
    # cannot fail it; whether the budget itself is kept is measured by bench/catalogue.py.
    assert run.elapsed_s <= HANG_FACTOR * case.budget_s, f"took {run.elapsed_s:.2f} s, budget {case.budget_s:.2f} s"
    error = run.error
    if case.result is None:
        assert error is None, f"expected success, got {error}"
    else:
        assert error is not None and error.result is case.result, f"expected {case.result.name}, got {error!r}"
        assert str(error) and "\n" not in str(error)
    if case.op == "upload":
        assert run.held == (NEW if case.holds == "new" else OLD)
        if error is not None:
            # Nothing passes silently: the message says what the vehicle holds now.
            assert "the vehicle" in str(error)
    else:
        assert (run.got == tuple(OLD)) if error is None else run.got is None


# -- vehicle side --------------------------------------------------------------------------


class Gcs:
    """A raw pymavlink ground station (no bcaca_mav), just enough for one exchange at a time."""

    def __init__(self, url: str, sysid: int = 255) -> None:
        self.conn = mavutil.mavlink_connection(url, source_system=sysid, source_component=190,
                                               dialect="ardupilotmega", autoreconnect=False)
        self.conn.mav = M.MAVLink(self.conn, srcSystem=sysid, srcComponent=190)
        self.conn.WIRE_PROTOCOL_VERSION = "2.0"
        self.send(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))

    def send(self, msg) -> None:
        self.conn.mav.send(msg)

    def recv(self, kind: str, timeout_s: float = 3.0, **fields):
        end = time.monotonic() + timeout_s
        while (left := end - time.monotonic()) > 0:
            msg = self.conn.recv_match(type=kind, blocking=True, timeout=min(left, 0.2))
            if msg is not None and all(getattr(msg, k) == v for k, v in fields.items()):
                return msg
        return None

    def item(self, seq: int, it: MissionItem, mission_type: int = 0):
        return M.MAVLink_mission_item_int_message(1, 1, seq, it.frame, it.command, 0, 1, it.param1, it.param2,
                                                  it.param3, it.param4, it.x, it.y, it.z, mission_type)

    def upload(self, items: list[MissionItem], *, ack_mid_upload: bool = False, resend_count: bool = False):
        self.send(M.MAVLink_mission_count_message(1, 1, len(items), 0))
        if resend_count:  # the first request is taken as lost: COUNT again, before any item
            assert self.recv(AP_REQUEST, seq=0) is not None
            self.send(M.MAVLink_mission_count_message(1, 1, len(items), 0))
        for _ in range(4 * len(items)):
            msg = self.recv([AP_REQUEST, "MISSION_ACK"])
            assert msg is not None, "the vehicle went quiet"
            if msg.get_type() == "MISSION_ACK":
                return msg
            if ack_mid_upload and msg.seq == 1:
                self.send(M.MAVLink_mission_ack_message(1, 1, M.MAV_MISSION_ACCEPTED, 0))
            self.send(self.item(msg.seq, items[msg.seq]))
        raise AssertionError("upload did not end")

    def drain(self) -> None:
        """Read away everything that has arrived so far."""
        while self.conn.recv_match(blocking=False) is not None:
            pass

    def close(self) -> None:
        self.conn.close()


# ArduPilot SITL asks for upload items with the legacy MISSION_REQUEST (and takes
# MISSION_ITEM_INT in reply), and AP_Mission keeps a waypoint's *_INT frame as the plain
# one: a GLOBAL_RELATIVE_ALT_INT (6) item reads back as GLOBAL_RELATIVE_ALT (3).
AP_REQUEST = "MISSION_REQUEST"


def _stored(items: list[MissionItem]) -> list[MissionItem]:
    """Items as ArduPilot holds them: the frames AP_Mission keeps."""
    plain = {M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_INT: M.MAV_FRAME_GLOBAL}
    return [replace(it, frame=plain.get(it.frame, it.frame)) for it in items]


def _upload_count_resent(sim, gcs: Gcs) -> None:
    # SITL: a second MISSION_COUNT from the same station restarts the upload; it asks for seq 0 again.
    ack = gcs.upload(NEW, resend_count=True)
    assert ack.type == M.MAV_MISSION_ACCEPTED
    assert _plan(sim)[1:] == _stored(NEW)[1:]


def _request_list_resent(sim, gcs: Gcs) -> None:
    gcs.send(M.MAVLink_mission_request_list_message(1, 1, 0))
    first = gcs.recv("MISSION_COUNT")
    gcs.send(M.MAVLink_mission_request_list_message(1, 1, 0))  # as if the first COUNT was lost
    again = gcs.recv("MISSION_COUNT")
    assert first is not None and again is not None and first.count == again.count == len(OLD)
    for seq in range(again.count):
        gcs.send(M.MAVLink_mission_request_int_message(1, 1, seq, 0))
        assert gcs.recv("MISSION_ITEM_INT", seq=seq) is not None


def _ack_accepted_mid_upload(sim, gcs: Gcs) -> None:
    # SITL: an ACCEPTED from the uploading station mid-upload changes nothing; it goes on asking.
    ack = gcs.upload(NEW, ack_mid_upload=True)
    assert ack.type == M.MAV_MISSION_ACCEPTED
    assert _plan(sim)[1:] == _stored(NEW)[1:]


def _unexpected_when_idle(sim, gcs: Gcs) -> None:
    before = _plan(sim)
    gcs.send(M.MAVLink_mission_ack_message(1, 1, M.MAV_MISSION_ACCEPTED, 0))
    gcs.send(gcs.item(1, NEW[1]))
    gcs.send(M.MAVLink_mission_ack_message(1, 1, M.MAV_MISSION_OPERATION_CANCELLED, 0))
    gcs.send(M.MAVLink_mission_request_int_message(1, 1, 1, 0))  # answered: downloads need no state
    assert gcs.recv("MISSION_ITEM_INT", seq=1) is not None
    assert _plan(sim) == before
    assert gcs.upload(NEW).type == M.MAV_MISSION_ACCEPTED


def _bridge_is_denied_while_another_gcs_uploads(sim, gcs: Gcs) -> None:
    # SITL: while one station uploads, another gets DENIED to MISSION_REQUEST_LIST and to
    # MISSION_COUNT alike, and the first is undisturbed.
    gcs.send(M.MAVLink_mission_count_message(1, 1, len(NEW), 0))
    assert gcs.recv(AP_REQUEST, seq=0) is not None
    with Bridge.connect(sim.connect_url, timeout_s=3.0, source_system=250, **OPTIONS) as bridge:
        with pytest.raises(MissionTransferError) as err:
            bridge.upload_items(MissionType.MISSION, OLD)
    assert err.value.result is MissionResult.DENIED and "busy" in str(err.value)
    # It could read nothing, before or after: it says so, and claims nothing about the plan.
    assert "unknown" in str(err.value)
    gcs.drain()  # its re-requests of seq 0 meanwhile (every 1 s)
    reply = M.MAVLink_mission_request_message(255, 190, 0, 0)
    while reply.get_type() == AP_REQUEST or reply.type == M.MAV_MISSION_INVALID_SEQUENCE:  # NACK of a stale request's item
        if reply.get_type() == AP_REQUEST:
            gcs.send(gcs.item(reply.seq, NEW[reply.seq]))
        reply = gcs.recv([AP_REQUEST, "MISSION_ACK"])
        assert reply is not None, "the vehicle went quiet"
    assert reply.type == M.MAV_MISSION_ACCEPTED
    assert _plan(sim)[1:] == _stored(NEW)[1:]


def _reboot_mid_upload(sim, gcs: Gcs) -> None:
    # SITL (MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN after items 0 and 1 of 5 over a 3-item mission):
    # the items written before the reboot stay, the count stays the old one, and a stray
    # item afterwards gets MISSION_ACK ERROR: no upload survives a reboot.
    gcs.send(M.MAVLink_mission_count_message(1, 1, len(NEW), 0))
    for seq in (0, 1):
        assert gcs.recv(AP_REQUEST, seq=seq) is not None
        gcs.send(gcs.item(seq, NEW[seq]))
    assert gcs.recv(AP_REQUEST, seq=2) is not None  # item 1 is written
    sim.reboot(downtime_s=REBOOT_S)  # heartbeats stop, the transfer is lost, stored plans survive
    gcs.drain()  # what the vehicle sent before it went down
    assert gcs.recv("HEARTBEAT", timeout_s=REBOOT_S / 3) is None  # silent for a third of its downtime, however late we look
    assert gcs.recv("HEARTBEAT", timeout_s=10.0) is not None
    gcs.send(gcs.item(2, NEW[2]))
    ack = gcs.recv([AP_REQUEST, "MISSION_ACK"], timeout_s=1.0)
    assert ack is not None and ack.get_type() == "MISSION_ACK" and ack.type == M.MAV_MISSION_ERROR, ack
    assert _plan(sim)[1:] == [_stored(NEW)[1], _stored(OLD)[2]]  # a mix nobody planned


def _bridge_reports_and_restores_after_a_reboot_mid_upload(sim, gcs: Gcs) -> None:
    """The bridge's side of the same reboot: it must not leave that mix unsaid."""
    gcs.close()
    with Bridge.connect(sim.connect_url, timeout_s=3.0, **OPTIONS) as bridge:
        send_all = bridge._send_all

        def reboot_before_item_2(msgs) -> None:
            if any(m.get_type() == "MISSION_ITEM_INT" and m.seq == 2 for m in msgs) and not rebooted:
                deadline = time.monotonic() + 5.0
                while _plan(sim)[1:2] != _stored(NEW)[1:2]:  # item 1 written through
                    assert time.monotonic() < deadline, "item 1 never reached the vehicle"
                    time.sleep(0.01)
                sim.reboot(downtime_s=REBOOT_S)
                rebooted.append(True)
            send_all(msgs)

        rebooted: list[bool] = []
        bridge._send_all = reboot_before_item_2
        with pytest.raises(MissionTransferError) as err:
            bridge.upload_items(MissionType.MISSION, NEW)
    assert rebooted
    message = str(err.value)
    assert "mixed mission" in message and "restored the previous one" in message, message
    assert _plan(sim)[1:] == _stored(OLD)[1:]


REBOOT_S = 1.0


def _plan(sim) -> list[MissionItem]:
    return [MissionItem(command=i.command, frame=i.frame, param1=i.param1, param2=i.param2, param3=i.param3,
                        param4=i.param4, x=i.x, y=i.y, z=i.z, autocontinue=bool(i.autocontinue))
            for i in sim.vehicle().mission(0)]


@dataclass(frozen=True)
class VehicleCase:
    id: str
    source: str
    covered_by: str = ""  # tests/...::test_name[param]: proven there
    run: object = None  # or a scenario here: run(sim, gcs)
    marks: tuple = field(default=())


_MISSIONS = "sim/test_sim_missions.py"
_NETWORK = "sim/test_sim_network.py"
VEHICLE = [
    VehicleCase("second-gcs-denied", "ArduPilot GCSMission: a second GCS during an upload gets DENIED",
                covered_by=f"{_NETWORK}::test_second_station_denied_and_vanished_station_times_out"),
    VehicleCase("bridge-denied-as-second-gcs", "ArduPilot GCSMission, with the bridge as the second GCS",
                run=_bridge_is_denied_while_another_gcs_uploads),
    VehicleCase("upload-abandoned", "ArduPilot GCSMission: the GCS goes quiet; OPERATION_CANCELLED, old plan kept",
                covered_by=f"{_NETWORK}::test_second_station_denied_and_vanished_station_times_out"),
    VehicleCase("re-requests-then-cancels", "mavlink.io timeouts: 5 re-requests 250 ms apart, then cancelled",
                covered_by=f"{_MISSIONS}::test_requests_again_after_timeout_then_cancels"),
    VehicleCase("unknown-mission-type", "issue: wrong mission_type (UNSUPPORTED)",
                covered_by=f"{_MISSIONS}::test_unknown_mission_type_is_unsupported[count]"),
    VehicleCase("count-over-capacity", "ArduPilot GCSMission: NO_SPACE",
                covered_by=f"{_MISSIONS}::test_failed_upload_leaves_previous_plan[no-space]"),
    VehicleCase("download-past-count", "issue: request for a seq past the count (INVALID_SEQUENCE)",
                covered_by=f"{_MISSIONS}::test_download_past_the_end_is_invalid_sequence"),
    VehicleCase("item-past-count", "ArduPilot GCSMission: item seq past the count (INVALID_SEQUENCE)",
                covered_by=f"{_MISSIONS}::test_item_past_count_is_invalid_sequence_and_changes_nothing"),
    VehicleCase("item-from-another-system", "issue: item from the wrong system id (DENIED to it)",
                covered_by=f"{_MISSIONS}::test_second_station_is_denied_while_first_uploads"),
    VehicleCase("latitude-91", "ArduPilot GCSMission: INVALID_PARAM5_X",
                covered_by=f"{_MISSIONS}::test_failed_upload_leaves_previous_plan[lat-91]"),
    VehicleCase("longitude-181", "ArduPilot GCSMission: INVALID_PARAM6_Y",
                covered_by=f"{_MISSIONS}::test_failed_upload_leaves_previous_plan[lon-181]"),
    VehicleCase("altitude-nan", "ArduPilot GCSMission: INVALID_PARAM7",
                covered_by=f"{_MISSIONS}::test_failed_upload_leaves_previous_plan[alt-nan]"),
    VehicleCase("fence-vertex-count", "ArduPilot GCSFence: polygon with a wrong vertex count",
                covered_by=f"{_MISSIONS}::test_failed_upload_leaves_previous_plan[fence-polygon-short]"),
    VehicleCase("rally-not-a-rally-point", "ArduPilot GCSRally: a waypoint in the rally list",
                covered_by=f"{_MISSIONS}::test_failed_upload_leaves_previous_plan[rally-waypoint]"),
    VehicleCase("count-first-response-lost", "MockLink FailWriteMissionCountFirstResponse, vehicle side",
                run=_upload_count_resent),
    VehicleCase("request-list-first-response-lost", "MockLink FailReadRequestListFirstResponse, vehicle side",
                run=_request_list_resent),
    VehicleCase("out-of-sequence-item", "ArduPilot GCSMission: an item ahead of the one asked for",
                covered_by=f"{_MISSIONS}::test_out_of_sequence_item_is_dropped_and_expected_requested_again"),
    VehicleCase("final-ack-lost", "MockLink FailWriteFinalAckNoResponse, vehicle side: the last item again",
                covered_by=f"{_MISSIONS}::test_lost_final_ack_is_sent_again_for_a_repeated_last_item"),
    VehicleCase("gcs-ack-before-all-items", "issue: ACK sent before all items (an ACCEPTED is no cancel)",
                run=_ack_accepted_mid_upload),
    VehicleCase("gcs-cancels", "issue: ACK sent before all items (an error ACK cancels; old plan kept)",
                covered_by=f"{_MISSIONS}::test_station_cancels_with_an_error_ack"),
    VehicleCase("unexpected-ack-item-request", "MockLink sendUnexpected*: while idle, nothing changes",
                run=_unexpected_when_idle),
    VehicleCase("vehicle-reboots-mid-upload", "issue: vehicle reboot (heartbeat stops) mid-transfer; SITL reboot",
                run=_reboot_mid_upload),
    VehicleCase("bridge-sees-reboot-mid-upload", "the bridge's side of vehicle-reboots-mid-upload",
                run=_bridge_reports_and_restores_after_a_reboot_mid_upload),
]


def _proven_in(node: str) -> bool:
    path, _, rest = node.partition("::")
    name, _, param = rest.partition("[")
    text = (TESTS / path).read_text(encoding="utf-8")
    if not re.search(rf"^def {re.escape(name)}\(", text, re.M):
        return False
    return not param or f'"{param.rstrip("]")}"' in text


@pytest.mark.parametrize("case", [pytest.param(c, id=c.id, marks=c.marks) for c in VEHICLE])
def test_vehicle_side(case: VehicleCase) -> None:
    if case.covered_by:
        assert _proven_in(case.covered_by), f"{case.covered_by} no longer exists: prove {case.id} again"
        return
    from sim import Simulator, SimulatorConfig

    with Simulator(SimulatorConfig(listen="udpin:127.0.0.1:0", ready_after_s=0)) as sim:  # booted and ready
        gcs = Gcs(sim.connect_url)
        try:
            assert gcs.upload(OLD).type == M.MAV_MISSION_ACCEPTED
            case.run(sim, gcs)
        finally:
            gcs.close()


def test_every_ground_budget_is_within_the_bridge_patience() -> None:
    """No row may allow more than the bridge's own worst case, or 'no hang' would mean nothing."""
    worst_s = COUNT_GIVE_UP_S * (1 + READBACK_PATIENCE)
    assert all(c.budget_s <= worst_s for c in GROUND)
    assert not math.isinf(max(c.budget_s for c in GROUND))
