"""The firmware profiles: what each autopilot keeps of an item, and the read-back built on them.

The ArduCopter rows are checked against SITL in tests/sitl/test_sitl_missions.py
(every row uploaded and read back); here, the packings and the comparison rules."""

from __future__ import annotations

import dataclasses
import math

import pytest

from bcaca_mav.link.firmware import (
    ARDUCOPTER,
    ARDUCOPTER_MISSION,
    ARDUPLANE,
    GENERIC,
    PX4,
    profile_for,
    profile_for_vehicle,
)
from bcaca_mav.link.verify import compare, item_differences
from bcaca_mav.mission.items import MissionItem, MissionType

MISSION, FENCE, RALLY = MissionType.MISSION, MissionType.FENCE, MissionType.RALLY
WP = MissionItem(command=16, frame=6, param1=3.7, param2=30.4, param3=-2.6, param4=45.5, x=-353632610, y=1491652300, z=12.345)


def stored(profile, item, mt=MISSION):
    return profile.stored(mt, item).item


def test_ardupilot_keeps_whole_centimetres_and_the_plain_frames():
    got = stored(ARDUCOPTER, WP)
    # SITL: z 12.345 -> 12.34000015 (1234 * 0.01f), frame 6 -> 3.
    assert (got.frame, got.z, got.x, got.y) == (3, 12.34000015258789, WP.x, WP.y)
    assert stored(ARDUCOPTER, dataclasses.replace(WP, z=15.345)).z == 15.339999198913574
    assert stored(ARDUCOPTER, dataclasses.replace(WP, frame=2)).frame == 0  # MAV_FRAME_MISSION: AMSL
    assert stored(ARDUCOPTER, dataclasses.replace(WP, frame=11)).frame == 10


def test_the_copter_and_the_plane_keep_other_params_of_a_waypoint():
    # PEERS: [3, 30, 0, 45] -> copter [3, 0, 0, 0], plane [0, 30, 0, 0].
    sent = dataclasses.replace(WP, param1=3.0, param2=30.0, param3=0.0, param4=45.0)
    copter, plane = stored(ARDUCOPTER, sent), stored(ARDUPLANE, sent)
    assert (copter.param1, copter.param2, copter.param3, copter.param4) == (3.0, 0.0, 0.0, 0.0)
    assert (plane.param1, plane.param2, plane.param3, plane.param4) == (0.0, 30.0, 0.0, 0.0)
    assert stored(ARDUPLANE, dataclasses.replace(sent, param2=300.0)).param2 == 255.0  # a byte, held at 255


@pytest.mark.parametrize(
    "command, params, kept",
    [
        (17, (3.7, 30.4, -2.6, 45.5), (0, 0, -2, 0)),  # loiter radius: whole metres and a direction
        (18, (3.7, 30.4, -2.6, 45.5), (3, 0, -2, 1)),  # turns in a byte; radius; crosstrack flag
        (19, (3.7, 30.4, -2.6, 45.5), (3, 0, -1, 1)),  # direction only
        (21, (3.7, 30.4, -2.6, 0.0), (3, 0, 0, 1)),  # NAV_LAND param4 0 reads back as 1
        (21, (0.0, 0.0, 0.0, -3.0), (0, 0, 0, -1)),
        (93, (3.7, 30.4, -2.6, 45.5), (3.7, 30, -2, 45)),
        (115, (1, 300.7, 7.2, -3), (1, 300.7, 7, 253)),
        (178, (3.7, 30.4, -2.6, 45.5), (3, 30.4, -2.6, 0)),
        (206, (3.7, 30.4, -2.6, 45.5), (3.7, 0, 254, 0)),
        (2000, (3.7, 30.4, -2.6, 45.5), (3, 30.4, 65534, 45)),
    ],
    ids=[
        "loiter-unlim",
        "loiter-turns",
        "loiter-time",
        "land",
        "land-ccw",
        "nav-delay",
        "condition-yaw",
        "change-speed",
        "cam-trigg-dist",
        "image-start-capture",
    ],
)
def test_arducopter_packs_params_as_sitl_gives_them_back(command, params, kept):
    item = MissionItem(
        command=command, frame=6, param1=params[0], param2=params[1], param3=params[2], param4=params[3], x=WP.x, y=WP.y, z=5.0
    )
    got = stored(ARDUCOPTER, item)
    assert [got.param1, got.param2, got.param3, got.param4] == pytest.approx(kept, abs=1e-4)


def test_commands_without_a_position_come_back_in_frame_0_with_no_coordinates():
    got = stored(ARDUCOPTER, MissionItem(command=20, frame=2, x=1, y=2, z=3.0))
    assert (got.frame, got.x, got.y, got.z) == (0, 0, 0, 0.0)


def test_fence_and_rally_storage():
    vertex = MissionItem(command=5001, frame=5, param1=4, param2=7, x=1, y=2, z=5.5)
    got = stored(ARDUCOPTER, vertex, FENCE)
    assert (got.frame, got.param1, got.param2, got.z, got.autocontinue) == (0, 4.0, 0.0, 0.0, False)
    rally = stored(ARDUCOPTER, MissionItem(command=5100, frame=6, param1=1, x=1, y=2, z=-3.5), RALLY)
    assert (rally.frame, rally.z, rally.param1) == (3, -3.0, 0.0)  # whole metres toward zero
    assert ARDUCOPTER.atomic(FENCE) and not ARDUCOPTER.atomic(MISSION) and not ARDUCOPTER.atomic(RALLY)
    assert all(PX4.atomic(mt) for mt in MissionType)


def test_dropped_fields_are_noted_not_compared():
    sent = dataclasses.replace(WP, param1=2.0)
    back = dataclasses.replace(stored(ARDUCOPTER, sent), param2=99.0, param4=-1.0)  # whatever it says there
    assert item_differences(sent, back, profile=ARDUCOPTER) == []
    result = compare([MissionItem(command=16, frame=0), sent], [MissionItem(command=16, frame=0), back], ARDUCOPTER)
    assert result.matches and dict(result.compared) == {16: 1}
    texts = [n.text for n in result.notes]
    assert "ArduCopter ignores the acceptance radius of NAV_WAYPOINT; WPNAV_RADIUS applies" in texts
    assert "ArduCopter keeps altitudes as whole centimetres" in texts


def test_kept_fields_must_match_as_packed():
    sent = dataclasses.replace(WP, param1=2.0)
    back = stored(ARDUCOPTER, sent)
    assert item_differences(sent, dataclasses.replace(back, param1=3.0), profile=ARDUCOPTER) == ["param1: 2.0 -> 3.0"]
    assert item_differences(sent, dataclasses.replace(back, z=back.z + 0.01), profile=ARDUCOPTER) != []
    assert item_differences(sent, dataclasses.replace(back, x=back.x + 1), profile=ARDUCOPTER) != []
    land = MissionItem(command=21, frame=3, x=1, y=1)
    assert item_differences(land, land, profile=ARDUCOPTER) == ["param4: 1.0 -> 0.0"]  # it packs 0 as 1


def test_each_dropped_field_is_noted_once_per_command():
    items = [MissionItem(command=16, frame=0)] + [dataclasses.replace(WP, param1=1.0, z=10.0)] * 5
    result = compare(items, [stored(ARDUCOPTER, it) for it in items], ARDUCOPTER)
    assert len(result.notes) == len({(n.command, n.field) for n in result.notes}) == 3  # radius, pass radius, yaw


def test_px4_yaw_comes_back_within_float_error():
    sent = MissionItem(command=16, frame=3, param4=225.0, x=1, y=1, z=10.0)
    assert item_differences(sent, dataclasses.replace(sent, param4=224.99998474), profile=PX4) == []
    assert item_differences(sent, dataclasses.replace(sent, param4=224.9), profile=PX4) != []
    assert item_differences(sent, dataclasses.replace(sent, param2=1.0), profile=PX4) != []  # PX4 keeps param2


def test_sendable_items_read_back_as_sent():
    for command in ARDUCOPTER_MISSION:
        item = MissionItem(
            command=command, frame=6, param1=3.7, param2=30.4, param3=-2.6, param4=45.5, x=WP.x, y=WP.y, z=15.339999198913574
        )
        once = ARDUCOPTER.sendable(MISSION, item)
        twice = stored(ARDUCOPTER, once)
        assert item_differences(once, twice, profile=ARDUCOPTER) == []
        # A plan read back and sent again as sendable() says is kept as it was (sent as read,
        # 15.339999 would truncate to 15.33).
        assert stored(ARDUCOPTER, ARDUCOPTER.sendable(MISSION, twice)) == twice, command


def test_the_generic_profile_compares_everything_but_the_int_twin_frame():
    back = dataclasses.replace(WP, frame=3, current=True)
    assert item_differences(WP, back, profile=GENERIC) == []
    assert item_differences(WP, dataclasses.replace(WP, z=WP.z + 0.004), profile=GENERIC) != []
    assert math.isnan(stored(GENERIC, dataclasses.replace(WP, param4=math.nan)).param4)


def test_profiles_by_heartbeat_and_by_mission_file():
    assert profile_for(3, 2) is ARDUCOPTER and profile_for(3, 1) is ARDUPLANE and profile_for(3, 20) is ARDUPLANE
    assert profile_for(12, 2) is PX4 and profile_for(0, 2) is GENERIC
    assert profile_for_vehicle("ardupilot", "plane") is ARDUPLANE and profile_for_vehicle("px4", "copter") is PX4


def test_a_corrupted_acceptance_radius_is_caught_on_a_plane_and_noted_on_a_copter():
    sent = MissionItem(command=16, frame=3, param2=30.0, x=1, y=1, z=50.0)
    corrupted = dataclasses.replace(stored(ARDUPLANE, sent), param2=31.0)
    assert item_differences(sent, corrupted, profile=ARDUPLANE) == ["param2: 30.0 -> 31.0"]
    assert item_differences(sent, dataclasses.replace(stored(ARDUCOPTER, sent), param2=31.0), profile=ARDUCOPTER) == []
