"""The default timing through a lossy relay, per simulator flavour: every upload lands,
items go ahead of the vehicle's requests, and the firmware is not found to refuse them."""

from __future__ import annotations

import pytest
from lossy_relay import Faults, LossyRelay

import sim
from bcaca_mav.errors import MissionTransferError
from bcaca_mav.link.bridge import Bridge
from bcaca_mav.link.firmware import ARDUCOPTER, PX4
from bcaca_mav.link.results import MissionResult
from bcaca_mav.link.transfer import MissionUploader
from bcaca_mav.mission.items import MissionItem, MissionType

HOME = (47.397742, 8.545594, 488.0)
FAULTS = Faults(drop=0.2, duplicate=0.05, reorder=0.05, delay_ms=1.0)


def _items(n: int, profile) -> tuple[MissionItem, ...]:
    home = (MissionItem(command=16, frame=0, x=473977420, y=85455940),) if profile.home_at_seq0 else ()
    wps = tuple(MissionItem(command=16, frame=3, x=473977420 + 1000 * k, y=85455940, z=30.0 + k % 7)
                for k in range(1, n + 1 - len(home)))
    return tuple(profile.sendable(MissionType.MISSION, it) for it in home + wps)


def _count_ahead(bridge: Bridge) -> list:
    uploaders = []
    make = bridge.mission_raw._uploader

    def spy(mission_type, items):
        up = make(mission_type, items)
        uploaders.append(up)
        return up

    bridge.mission_raw._uploader = spy
    return uploaders


@pytest.mark.parametrize("firmware, profile", [("ardupilot", ARDUCOPTER), ("px4", PX4)])
def test_defaults_through_the_relay_send_ahead_and_land(firmware, profile):
    cfg = sim.SimulatorConfig(listen="udpin:127.0.0.1:0", firmware=firmware, home=HOME)
    with sim.Simulator(cfg) as s, LossyRelay(s.address, up=FAULTS, down=FAULTS, seed=3) as relay, \
            Bridge.connect(relay.url, timeout_s=10) as bridge:
        uploaders = _count_ahead(bridge)
        for n in (40, 25):
            items = _items(n, profile)
            bridge.upload_items(MissionType.MISSION, items)  # read back and compared, or it raises
            held = s.vehicle().mission(MissionType.MISSION)
            assert [(it.x, it.y) for it in held][len(held) - n + 1:] == [(it.x, it.y) for it in items][1:]
        assert bridge.mission_raw.timing == (True, True) and not bridge.mission_raw.fallback
        assert sum(up.sent_ahead for up in uploaders) > 0  # the firmware took items sent ahead


def test_an_accepted_upload_whose_read_back_fails_once_is_read_again():
    """Soak: ArduPilot's ERROR for an item of the upload that arrived late ended the read-back."""

    cfg = sim.SimulatorConfig(listen="udpin:127.0.0.1:0", firmware="ardupilot", home=HOME, speedup=10)  # boots in 0.5 s
    with sim.Simulator(cfg) as s, Bridge.connect(s.connect_url, timeout_s=10) as bridge:
        raw = bridge.mission_raw
        real, failures = raw.download_items, []

        def flaky(mission_type=MissionType.MISSION, **kw):
            if kw.get("patience", 1) > 1 and not failures:
                failures.append(mission_type)
                raise MissionTransferError("mission download failed at item 1: the vehicle answered ERROR",
                                           result=MissionResult.ERROR, mission_type=mission_type, phase="items")
            return real(mission_type, **kw)

        raw.download_items = flaky
        items = _items(12, ARDUCOPTER)
        raw.upload_items(MissionType.MISSION, items)  # no UploadFailed
        assert failures == [MissionType.MISSION]
        assert [(it.x, it.y) for it in s.vehicle().mission(MissionType.MISSION)][1:] == [(it.x, it.y) for it in items][1:]


def _failing_at_count(raw) -> None:
    """Every upload attempt from now on ends at MISSION_COUNT with ArduPilot's ERROR for
    a late item of the one before (soak), whatever the vehicle holds."""

    def failed_at_count(mission_type, sent, on_progress):
        err = MissionTransferError("mission upload failed (count): the vehicle rejected it: ERROR",
                                   result=MissionResult.ERROR, mission_type=mission_type, phase="count")
        return MissionUploader(sent, mission_type), err

    raw._upload_attempts = failed_at_count


def test_an_upload_whose_last_attempt_failed_but_an_earlier_landed_is_verified():
    """Soak: an attempt landed with its ACK lost; the next attempt's MISSION_COUNT got
    ArduPilot's ERROR for a late item of it. The read-back decides, whatever was sent."""
    cfg = sim.SimulatorConfig(listen="udpin:127.0.0.1:0", firmware="ardupilot", home=HOME, speedup=10)  # boots in 0.5 s
    items = _items(12, ARDUCOPTER)
    with sim.Simulator(cfg) as s, Bridge.connect(s.connect_url, timeout_s=10) as bridge:
        raw = bridge.mission_raw
        raw.upload_items(MissionType.MISSION, items)
        _failing_at_count(raw)
        raw.upload_items(MissionType.MISSION, items)  # no UploadFailed: the vehicle holds them


def test_a_failed_upload_that_landed_is_verified_when_the_first_read_fails():
    """Soak: an attempt ended at MISSION_COUNT with ERROR, the read that followed was lost
    at 20 % loss, and the vehicle held the whole new plan: a second read decides."""
    cfg = sim.SimulatorConfig(listen="udpin:127.0.0.1:0", firmware="ardupilot", home=HOME, speedup=10)  # boots in 0.5 s
    items = _items(12, ARDUCOPTER)
    with sim.Simulator(cfg) as s, Bridge.connect(s.connect_url, timeout_s=10) as bridge:
        raw = bridge.mission_raw
        raw.upload_items(MissionType.MISSION, items)
        _failing_at_count(raw)
        real, failures = raw._fetch, []

        def lost_once(mission_type, **kw):
            if not kw.get("cached") and not failures:
                failures.append(mission_type)
                raise MissionTransferError("mission download failed (count): no answer",
                                           result=None, mission_type=mission_type, phase="count")
            return real(mission_type, **kw)

        raw._fetch = lost_once
        raw.upload_items(MissionType.MISSION, items)  # no UploadFailed: the second read shows them
        assert failures == [MissionType.MISSION]
