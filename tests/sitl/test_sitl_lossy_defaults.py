"""ArduCopter and ArduPlane SITL take the default timing through a lossy relay: items
sent ahead of their requests (each NACKs what it did not expect, INVALID_SEQUENCE, and
goes on), every upload read back whole, no fall-back to the spec's timing; and neither
fills the mission's opaque_id, so the previous plan is read before each upload."""

# Slow by nature, 10-25 s a test: ArduPilot SITL boots, settles its EKF and flies in
# its own time (SPEEDUP 10); the simulator-only tests cover the same ground in seconds.

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(TESTS / "reliability"))
from lossy_relay import Faults, LossyRelay  # noqa: E402

from bcaca_mav.link.bridge import Bridge  # noqa: E402
from bcaca_mav.mission.items import MissionItem, MissionType  # noqa: E402

FAULTS = Faults(drop=0.2, duplicate=0.05, reorder=0.05, delay_ms=1.0)
LAT, LON = -353632620, 1491652370


def _soak():
    """bench/soak.py, for its free port and its wait for a booted ArduPilot."""
    spec = importlib.util.spec_from_file_location("bench_soak", TESTS.parent / "bench" / "soak.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("vehicle", ["copter", "plane"])
def test_default_timing_sends_ahead_and_lands_through_the_relay(sitl_factory, vehicle):
    soak = _soak()
    port = soak._free_udp_port()
    sitl = sitl_factory(extra_args=("--serial1", f"udpclient:127.0.0.1:{port}"), vehicle=vehicle)
    with Bridge.connect(sitl.url, timeout_s=30.0, source_system=253) as clean:
        soak.wait_until_uploads_accepted(clean)
    with LossyRelay(None, up=FAULTS, down=FAULTS, seed=5, vehicle_port=port) as relay, \
            Bridge.connect(relay.url, timeout_s=30.0) as bridge:
        raw = bridge.mission_raw
        uploaders, downloads = [], []
        make, fetch = raw._uploader, raw._download

        def spy_up(mission_type, items):
            uploaders.append(make(mission_type, items))
            return uploaders[-1]

        def spy_down(mission_type, on_progress, patience, known):
            downloads.append(fetch(mission_type, on_progress, patience, known))
            return downloads[-1]

        raw._uploader, raw._download = spy_up, spy_down
        for n in (40, 30):
            items = (MissionItem(command=16, frame=0, x=LAT, y=LON),) + tuple(
                bridge.profile.sendable(MissionType.MISSION, MissionItem(command=16, frame=3, x=LAT + 500 * k, y=LON,
                                                                         z=40.0)) for k in range(1, n))
            report = bridge.upload_items(MissionType.MISSION, items)
            assert report == 0  # ArduPilot 4.8 fills no opaque id
        assert raw.timing == (True, True) and not raw.fallback
        assert sum(up.sent_ahead for up in uploaders) > 0
        assert all(not d.unchanged and d.opaque_id == 0 for d in downloads)  # every previous plan read
