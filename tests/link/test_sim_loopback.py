"""End to end over UDP loopback against the bundled simulator (sim/), an independent
implementation of the vehicle side."""

from __future__ import annotations

import dataclasses

import pytest

sim = pytest.importorskip("sim")
if not hasattr(sim, "Simulator"):
    pytest.skip("the bundled simulator is not importable yet", allow_module_level=True)

from bcaca_mav.errors import MissionTransferError  # noqa: E402
from bcaca_mav.link.bridge import Bridge  # noqa: E402
from bcaca_mav.link.results import MissionResult  # noqa: E402
from bcaca_mav.link.verify import mission_differences  # noqa: E402
from bcaca_mav.mission.items import Firmware, Mission, MissionItem, MissionType  # noqa: E402

HOME = (47.397742, 8.545594, 488.0)


def waypoints(n: int, start: int = 0) -> tuple[MissionItem, ...]:
    return tuple(
        MissionItem(command=16, frame=6, x=473977420 + 90 * i, y=85455940 + 70 * i, z=20.0 + 0.37 * i)
        for i in range(start, start + n)
    )


def fence() -> tuple[MissionItem, ...]:
    corners = [(473970000, 85450000), (473990000, 85450000), (473990000, 85470000), (473970000, 85470000)]
    return tuple(MissionItem(command=5001, frame=5, param1=4, x=x, y=y) for x, y in corners)


def rally() -> tuple[MissionItem, ...]:
    return (MissionItem(command=5100, frame=6, x=473978000, y=85456000, z=30.0),)


def ardupilot_mission(n: int) -> Mission:
    home = MissionItem(command=16, frame=0, x=473977420, y=85455940, z=0.0)
    return Mission(items=(home,) + waypoints(n - 1), fence=fence(), rally=rally(), firmware=Firmware.ARDUPILOT, home=HOME)


@pytest.fixture(params=["ardupilot", "px4"])
def vehicle(request):
    # Speed-up 10: the transfers run on wall time alike, and ArduPilot's boot (NO_SPACE, then the
    # bridge's wait for 5 s of the vehicle's clock) passes in half a second instead of five.
    cfg = sim.SimulatorConfig(listen="udpin:127.0.0.1:0", sysid=1, firmware=request.param, home=HOME, seed=1, speedup=10)
    with sim.Simulator(cfg) as s:
        yield s, request.param


def test_upload_and_download_all_three_types(vehicle):
    s, firmware = vehicle
    plan = ardupilot_mission(30)
    with Bridge.connect(s.connect_url, timeout_s=10) as b:
        assert b.firmware.value == firmware
        report = b.upload(plan)
        assert report.verified
        back = b.download()
    sent = plan.items if firmware == "ardupilot" else plan.items[1:]
    assert mission_differences(sent, back.items, ardupilot=firmware == "ardupilot") == []
    assert len(back.fence) == 4 and len(back.rally) == 1
    held = s.vehicle(1).mission(int(MissionType.MISSION))
    assert len(held) == len(sent)


def test_verification_catches_a_mission_changed_on_the_vehicle(vehicle):
    s, _ = vehicle
    plan = ardupilot_mission(10)
    changed = dataclasses.replace(
        plan, items=plan.items[:4] + (dataclasses.replace(plan.items[4], x=plan.items[4].x + 5),) + plan.items[5:]
    )
    with Bridge.connect(s.connect_url, timeout_s=10) as b:
        b.upload(changed)
        with pytest.raises(MissionTransferError) as info:
            b.verify(plan)
    assert info.value.result is MissionResult.MISMATCH
    assert "x:" in str(info.value)


def test_rejected_upload_keeps_the_previous_mission(vehicle):
    s, _ = vehicle
    plan = ardupilot_mission(5)
    bad = dataclasses.replace(plan, items=plan.items[:3] + (dataclasses.replace(plan.items[3], x=910000000),), fence=(), rally=())
    with Bridge.connect(s.connect_url, timeout_s=10) as b:
        b.upload(plan)
        with pytest.raises(MissionTransferError) as info:
            b.upload(bad)
        assert info.value.result is MissionResult.INVALID_PARAM5_X
        b.verify(plan)


@pytest.mark.parametrize("cleared", list(MissionType), ids=lambda t: t.name.lower())
def test_clear_and_set_current(vehicle, cleared):
    s, firmware = vehicle
    v = s.vehicle(1)
    with Bridge.connect(s.connect_url, timeout_s=10) as b:
        b.upload(ardupilot_mission(6))
        held = {mt: v.mission(int(mt)) for mt in MissionType}
        assert [len(held[mt]) for mt in MissionType] == [6 if firmware == "ardupilot" else 5, 4, 1]
        b.set_current(3)
        assert v.current_seq == 3 and b.latest("MISSION_CURRENT").seq == 3
        b.clear(cleared)
        back = b.download(tuple(MissionType))
    # A clear leaves nothing, home included (ArduCopter SITL reports count 0 after it).
    empty = []
    for mt in MissionType:
        assert v.mission(int(mt)) == (empty if mt is cleared else held[mt]), mt.name
    by_type = {MissionType.MISSION: back.items, MissionType.FENCE: back.fence, MissionType.RALLY: back.rally}
    assert [len(by_type[mt]) for mt in MissionType] == [len(v.mission(int(mt))) for mt in MissionType]


@pytest.mark.parametrize("firmware", ["ardupilot", "px4"])
def test_fly_the_mission_and_monitor_it(firmware):
    home = MissionItem(command=16, frame=0, x=473977420, y=85455940, z=0.0)
    takeoff = MissionItem(command=22, frame=3, x=home.x, y=home.y, z=10.0)
    legs = tuple(MissionItem(command=16, frame=3, x=home.x + 3000 * i, y=home.y + 2000 * i, z=10.0) for i in (1, 2))
    # param4 1: what ArduPilot keeps of a landing's yaw (a direction; 0 reads back as 1).
    land = MissionItem(command=21, frame=3, param4=1.0, x=legs[-1].x, y=legs[-1].y, z=0.0)
    plan = Mission(items=(home, takeoff, *legs, land), firmware=Firmware.ARDUPILOT, home=HOME)
    # fly's own settings: 20x, telemetry at its simulated-time rate (at 10 Hz of wall
    # time a sample comes every few simulated seconds and the landing goes unseen).
    cfg = sim.SimulatorConfig(listen="udpin:127.0.0.1:0", firmware=firmware, home=HOME, speedup=20,
                              telemetry_max_hz=80.0)
    events = []
    with sim.Simulator(cfg) as s, Bridge.connect(s.connect_url, timeout_s=10) as b:
        b.upload(plan)
        b.arm(armable_timeout_s=30)  # the vehicle refuses until its simulated EKF is ready
        b.start_mission()
        report = b.monitor(timeout_s=30, on_event=events.append, mission=plan)
        assert s.vehicle(1).landed and not s.vehicle(1).armed
    assert report.mission_completed and report.landed and report.disarmed and not report.timed_out
    # ArduPilot never reports its LAND item reached (SITL): the landing ends it.
    assert len(report.waypoints_reached) == (3 if firmware == "ardupilot" else 4)
    assert 60 < report.distance_m < 200
    assert any(type(e).__name__ == "ItemReached" for e in events)


def test_target_system_picks_one_vehicle_of_several_on_the_link():
    cfg = sim.SimulatorConfig(listen="udpin:127.0.0.1:0", firmware="ardupilot", home=HOME, vehicles=3, speedup=10)
    with sim.Simulator(cfg) as s:
        with Bridge.connect(s.connect_url, timeout_s=10, target_system=2, target_component=1) as b:
            assert (b.target_system, b.target_component) == (2, 1)
            report = b.upload(ardupilot_mission(5))
            assert report.verified and len(b.download_items(MissionType.MISSION)) == 5
            b.clear(MissionType.MISSION)
            b.upload(ardupilot_mission(4))
        # Only vehicle 2 heard the upload and the clear; the others hold nothing.
        assert len(s.vehicle(2).mission()) == 4
        assert s.vehicle(1).mission() == s.vehicle(3).mission() == []


def test_a_target_component_that_never_heartbeats_is_an_error():
    from bcaca_mav.errors import LinkError

    cfg = sim.SimulatorConfig(listen="udpin:127.0.0.1:0", firmware="ardupilot", home=HOME)
    with sim.Simulator(cfg) as s, pytest.raises(LinkError, match="component 42"):
        Bridge.connect(s.connect_url, timeout_s=1.0, target_component=42)
