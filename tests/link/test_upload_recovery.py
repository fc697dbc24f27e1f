"""What the bridge reports after an upload, and what it does after a failed one.

Against the fake vehicle of link_fakes over UDP: written through as ArduPilot's
AP_Mission does (a failed upload leaves a mix) or atomic as PX4 is; the
classification itself as pure functions.
"""

from __future__ import annotations

import dataclasses

import pytest
from link_fakes import FakeVehicle, wp
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from test_bridge import UdpVehicle, connect

from bcaca_mav.errors import MissionTransferError
from bcaca_mav.link.bridge import UploadFailed
from bcaca_mav.link.firmware import ARDUCOPTER, PX4
from bcaca_mav.link.recovery import Classification, FailureOutcome, Holding, classify
from bcaca_mav.link.results import MissionResult
from bcaca_mav.link.verify import mission_differences
from bcaca_mav.mission.items import Firmware, Mission, MissionItem, MissionType

AP = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
HOME = MissionItem(command=16, frame=0)
OLD = [HOME] + [wp(i, 30.0) for i in range(1, 10)]  # 10 items, home at seq 0
NEW = [HOME] + [wp(100 + i, 40.0) for i in range(1, 20)]  # 20 items
BAD_SEQ = 5


def reject_item_5(msg):
    """The new plan's item 5 only (the restore of the old one goes through)."""
    return mavlink.MAV_MISSION_INVALID_PARAM5_X if (msg.seq, msg.x) == (BAD_SEQ, NEW[BAD_SEQ].x) else None


@pytest.fixture
def ardupilot():
    """Written through, and the new plan's item 5 refused (as ArduPilot refuses latitude 91)."""
    vehicle = FakeVehicle(write_through=True, legacy_requests=True, nack_out_of_sequence=True)
    v = UdpVehicle(vehicle, autopilot=AP)
    vehicle.stored[0] = list(OLD)
    yield v
    v.close()


def test_a_failed_upload_that_left_a_mix_is_restored(ardupilot):
    ardupilot.vehicle.reject = reject_item_5
    with connect(ardupilot) as b, pytest.raises(UploadFailed) as info:
        b.upload_items(MissionType.MISSION, NEW)
    outcome = info.value.outcome
    assert info.value.result is MissionResult.INVALID_PARAM5_X and info.value.exit_code == 4
    assert outcome.after_failure.holding is Holding.MIX and outcome.action == "restored" and outcome.recovered
    assert "items 1-4 from the new one, items 5-9 from the previous one" in str(info.value)
    assert "restored the previous one, read back: the vehicle still holds its previous mission (9 items)" in str(info.value)
    assert "\n" not in str(info.value)
    # Altitudes go back in the middle of their centimetre, so that ArduPilot keeps them as they were.
    assert mission_differences(OLD, ardupilot.vehicle.stored[0], profile=ARDUCOPTER) == []


def test_a_mix_is_cleared_when_asked(ardupilot):
    ardupilot.vehicle.reject = reject_item_5
    with connect(ardupilot) as b, pytest.raises(UploadFailed) as info:
        b.upload(Mission(items=tuple(NEW), firmware=Firmware.ARDUPILOT), on_failure="clear")
    assert info.value.outcome.action == "cleared" and info.value.outcome.recovered
    assert ardupilot.vehicle.stored[0] == []


def test_a_mix_left_as_asked_is_said_to_be_one(ardupilot):
    ardupilot.vehicle.reject = reject_item_5
    with connect(ardupilot) as b, pytest.raises(UploadFailed) as info:
        b.upload_items(MissionType.MISSION, NEW, on_failure="leave")
    outcome = info.value.outcome
    assert outcome.corrupt and not outcome.action and outcome.now.holding is Holding.MIX
    assert str(info.value).endswith(
        "the vehicle holds a mixed mission of 9 items: items 1-4 from the new one, items 5-9 from the previous one"
    )
    assert ardupilot.vehicle.stored[0][1:5] == NEW[1:5] and ardupilot.vehicle.stored[0][5:] == OLD[5:]


def test_an_atomic_vehicle_keeps_its_previous_plan_and_the_bridge_checks():
    vehicle = FakeVehicle(reject=lambda msg: mavlink.MAV_MISSION_INVALID_PARAM5_X if msg.seq == 4 else None)
    vehicle.stored[0] = list(OLD[1:])
    v = UdpVehicle(vehicle)  # PX4: atomic, no home item
    try:
        with connect(v) as b, pytest.raises(UploadFailed) as info:
            b.upload_items(MissionType.MISSION, NEW[1:])
    finally:
        v.close()
    assert info.value.outcome.previous_intact and not info.value.outcome.action
    assert "the vehicle still holds its previous mission (9 items)" in str(info.value)


def test_a_failed_restore_is_reported_as_what_the_vehicle_holds(ardupilot):
    # The restore is refused at its item 2: items 0-1 back, 2-4 still new, 5-9 old.
    def reject(msg):
        if msg.seq == 2 and msg.x == OLD[2].x:
            return mavlink.MAV_MISSION_ERROR
        return reject_item_5(msg)

    ardupilot.vehicle.reject = reject
    with connect(ardupilot) as b, pytest.raises(UploadFailed) as info:
        b.upload_items(MissionType.MISSION, NEW)
    outcome = info.value.outcome
    assert outcome.action == "restored" and not outcome.recovered and outcome.corrupt
    assert "restoring it failed: the vehicle holds a mixed mission" in str(info.value)


def test_a_mismatch_after_an_accepted_upload_is_restored_too(ardupilot):
    """The vehicle acknowledges, but holds another hold time: the read-back catches it
    (a field ArduCopter keeps) and the previous plan goes back."""

    def alter_once(items):
        ardupilot.alter = None
        return [dataclasses.replace(it, param1=7.0) if i == 3 else it for i, it in enumerate(items)]

    ardupilot.vehicle.write_through = False  # the list replaced once complete: altered once
    ardupilot.alter = alter_once
    with connect(ardupilot) as b, pytest.raises(UploadFailed) as info:
        b.upload_items(MissionType.MISSION, NEW)
    assert info.value.result is MissionResult.MISMATCH and "item 3: param1: 0.0 -> 7.0" in str(info.value)
    assert info.value.outcome.recovered


# -- what the report says ---------------------------------------------------------


def test_the_report_says_what_was_compared_and_what_the_firmware_drops(ardupilot):
    radius = [HOME] + [dataclasses.replace(wp(i), param2=2.0, param4=90.0) for i in range(1, 4)]
    with connect(ardupilot) as b:
        report = b.upload(Mission(items=tuple(radius), firmware=Firmware.ARDUPILOT))
    assert report.verified and report.compared == {MissionType.MISSION: {16: 3}} and report.differences == {}
    assert [n.text for n in report.notes] == [
        "ArduCopter ignores the acceptance radius of NAV_WAYPOINT; WPNAV_RADIUS applies",
        "ArduCopter ignores the yaw of NAV_WAYPOINT; WP_YAW_BEHAVIOR applies",
    ]


def test_not_verified_when_the_read_back_did_not_run(ardupilot):
    with connect(ardupilot) as b:
        report = b.upload(Mission(items=tuple(OLD), firmware=Firmware.ARDUPILOT), verify=False)
    assert not report.verified and report.compared == {} and report.counts == {MissionType.MISSION: 10}


def test_a_corrupted_acceptance_radius_is_caught_where_the_vehicle_keeps_it():
    """PX4 keeps param2; a vehicle that changes it is caught (on ArduCopter it is dropped: a note)."""
    vehicle = FakeVehicle()
    v = UdpVehicle(vehicle, alter=lambda items: [dataclasses.replace(it, param2=9.0) for it in items])
    items = tuple(dataclasses.replace(wp(i), param2=2.0) for i in range(3))
    try:
        with connect(v) as b, pytest.raises(UploadFailed) as info:
            b.upload(Mission(items=items, firmware=Firmware.PX4))
    finally:
        v.close()
    assert "param2: 2.0 -> 9.0" in str(info.value)


# -- the classification alone -------------------------------------------------------------


def test_classify_names_each_plan():
    got = OLD[:1] + NEW[1:5] + OLD[5:]
    c = classify(OLD, NEW, got, ARDUCOPTER, MissionType.MISSION)
    assert (c.holding, c.held, c.detail) == (Holding.MIX, 10, "items 1-4 from the new one, items 5-9 from the previous one")
    assert classify(OLD, NEW, OLD, ARDUCOPTER, MissionType.MISSION).holding is Holding.PREVIOUS
    assert classify(OLD, NEW, NEW, ARDUCOPTER, MissionType.MISSION).holding is Holding.NEW
    stray = got[:3] + [wp(999)] + got[4:]
    assert "item 3 from neither" in classify(OLD, NEW, stray, ARDUCOPTER, MissionType.MISSION).detail
    # Home is the vehicle's own: another home is still the previous plan.
    moved_home = [dataclasses.replace(HOME, x=5, y=5)] + OLD[1:]
    assert classify(OLD, NEW, moved_home, ARDUCOPTER, MissionType.MISSION).holding is Holding.PREVIOUS
    # Without a home item (PX4) seq 0 counts.
    assert classify(OLD, NEW, moved_home, PX4, MissionType.MISSION).holding is Holding.MIX


def test_classify_without_the_previous_plan():
    c = classify(None, NEW, OLD, ARDUCOPTER, MissionType.MISSION)
    assert c.holding is Holding.MIX and c.detail == "items 1-9 from neither"


def test_outcome_lines():
    mix = Classification(Holding.MIX, 10, "items 1-4 from the new one", first=1)
    prev = Classification(Holding.PREVIOUS, 10, first=1)
    empty = Classification(Holding.PREVIOUS, 1, first=1)
    fence = Classification(Holding.PREVIOUS, 10)
    assert FailureOutcome(MissionType.FENCE, fence, fence).line() == "the vehicle still holds its previous fence (10 items)"
    restored = FailureOutcome(MissionType.MISSION, mix, prev, "restored")
    assert restored.recovered and not restored.corrupt
    cleared = FailureOutcome(MissionType.MISSION, mix, empty, "cleared")
    assert cleared.recovered
    assert cleared.line().endswith("cleared it, read back: the vehicle still holds its previous mission (0 items)")
    assert FailureOutcome(MissionType.MISSION, mix, mix).corrupt
    unknown = Classification(Holding.UNKNOWN, detail="it could not be read back")
    assert FailureOutcome(MissionType.RALLY, unknown, unknown).corrupt


@pytest.mark.parametrize(
    "result", [mavlink.MAV_MISSION_OPERATION_CANCELLED, mavlink.MAV_MISSION_ERROR], ids=["cancelled", "error"]
)
def test_an_upload_the_vehicle_ended_on_its_own_is_started_again(ardupilot, result):
    """OPERATION_CANCELLED after the vehicle's own re-requests ran out; ERROR as ArduPilot
    answers a duplicated item of an earlier upload."""
    from bcaca_mav.link.bridge import UPLOAD_ATTEMPTS

    cancels = []

    def cancel_twice(msg):
        if msg.seq == 3 and len(cancels) < 2:
            cancels.append(msg.seq)
            return result
        return None

    ardupilot.vehicle.reject = cancel_twice
    with connect(ardupilot) as b:
        assert b.upload(Mission(items=tuple(NEW), firmware=Firmware.ARDUPILOT)).verified
    assert len(cancels) == 2 < UPLOAD_ATTEMPTS and ardupilot.vehicle.stored[0] == NEW


def test_a_vehicle_that_always_cancels_is_given_up_on_and_restored(ardupilot):
    from bcaca_mav.link.bridge import UPLOAD_ATTEMPTS

    cancels = []

    def cancel(msg):
        if msg.seq == 3 and msg.x == NEW[3].x:
            cancels.append(msg.seq)
            return mavlink.MAV_MISSION_OPERATION_CANCELLED
        return None

    ardupilot.vehicle.reject = cancel
    with connect(ardupilot) as b, pytest.raises(UploadFailed) as info:
        b.upload_items(MissionType.MISSION, NEW)
    assert len(cancels) == UPLOAD_ATTEMPTS and info.value.result is MissionResult.OPERATION_CANCELLED
    assert info.value.outcome.recovered


@pytest.mark.parametrize(
    "argv, words",
    [
        (["upload", "x.plan", "--connect", "udpin:127.0.0.1:1", "--target-system", "0"], "--target-system"),
        (["clear", "--connect", "udpin:127.0.0.1:1", "--target-component", "256"], "--target-component"),
        (["fly", "m.yaml", "--on-failure", "retry"], "--on-failure"),
    ],
    ids=["system-0", "component-256", "on-failure"],
)
def test_bad_target_and_on_failure_arguments_are_one_line_errors(argv, words, capsys):
    from bcaca_mav.cli import main

    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and "\n" not in err


def test_upload_prints_each_dropped_field_once(ardupilot, tmp_path, capsys):
    from bcaca_mav.cli import main
    from bcaca_mav.mission.formats.wpl import write_wpl

    items = (HOME,) + tuple(dataclasses.replace(wp(i), param2=2.0) for i in range(1, 5))
    written = write_wpl(Mission(items=items, firmware=Firmware.ARDUPILOT), tmp_path / "r.waypoints")
    assert main(["upload", str(written[0]), "--connect", ardupilot.url]) == 0
    out = capsys.readouterr().out
    assert "read back: 4 items match what the vehicle keeps" in out
    assert out.count("note: ArduCopter ignores the acceptance radius of NAV_WAYPOINT; WPNAV_RADIUS applies") == 1


def test_a_read_back_denied_by_a_busy_vehicle_is_asked_again(ardupilot):
    denials = []
    real = ardupilot.vehicle.receive

    def busy_twice(msg, now):
        if msg.get_type() == "MISSION_REQUEST_LIST" and len(denials) < 2:
            denials.append(now)
            return [mavlink.MAVLink_mission_ack_message(255, 190, mavlink.MAV_MISSION_DENIED, 0)]
        return real(msg, now)

    ardupilot.vehicle.receive = busy_twice
    with connect(ardupilot) as b:
        b.upload_items(MissionType.MISSION, NEW)  # the previous plan read after two DENIED
        assert len(denials) == 2
        denials.clear()
        with pytest.raises(MissionTransferError):
            b.download_items(MissionType.MISSION)  # a plain download says DENIED at once
    assert ardupilot.vehicle.stored[0] == NEW
