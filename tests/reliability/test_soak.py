"""The reduced soak: bench/soak.py's whole path (random plans, lossy relay, clean read-back
by a second bridge, classification), tens of uploads in seconds."""

from __future__ import annotations

import importlib.util
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from lossy_relay import Faults, LossyRelay

from bcaca_mav.mission.items import MissionItem, MissionType

SOAK_PATH = Path(__file__).resolve().parents[2] / "bench" / "soak.py"


def _load_soak():
    spec = importlib.util.spec_from_file_location("bench_soak", SOAK_PATH)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


soak = _load_soak()


def test_reduced_soak_is_never_corrupt_and_verified_up_to_20_percent() -> None:
    # Each rate in two parts side by side, each part with its own simulator process and relay
    # (bench/soak.py --jobs 8 --split 2): the uploads mostly wait on the spec's timeouts, so
    # they overlap well even on two cores. About 15 s: 64 uploads, 16 of them at 30 % loss,
    # each classified by a second bridge; the one test of the whole path under loss.
    results = soak.soak_parallel(16, [0.0, 0.1, 0.2, 0.3], seed=11, options=soak.SoakOptions(max_items=20), jobs=8, split=2)
    table = soak.table(results)
    for r in results:
        bad = r.count(soak.CORRUPT) + r.count(soak.SILENT)
        assert bad == 0, table + "\n".join(o.detail for o in r.outcomes if o.detail)
        if r.drop <= 0.2:
            assert r.count(soak.VERIFIED) == len(r.outcomes), table
    assert sum(o.retries for r in results for o in r.outcomes if r.drop > 0) > 0  # the link really was lossy


def test_random_plans_are_deterministic_per_seed_and_within_range() -> None:
    a = [soak.random_plan(np.random.default_rng(5)) for _ in range(3)]
    b = [soak.random_plan(np.random.default_rng(5)) for _ in range(3)]
    assert a == b
    rng = np.random.default_rng(1)
    for _ in range(30):
        mission_type, items = soak.random_plan(rng, 50)
        assert 1 <= len(items) <= 50
        for it in items:
            assert -900_000_000 <= it.x <= 900_000_000 and -1_800_000_000 <= it.y <= 1_800_000_000
            if mission_type is MissionType.FENCE and it.command in (5001, 5002):
                assert it.param1 >= 3


OLD = (MissionItem(command=16, frame=0), MissionItem(command=16, frame=6, x=1, y=1, z=10.0))
NEW = (MissionItem(command=16, frame=0), MissionItem(command=16, frame=6, x=2, y=2, z=10.0))


def _failed(holding_now, action="", after=None):
    from bcaca_mav.link.bridge import UploadFailed
    from bcaca_mav.link.recovery import Classification, FailureOutcome, Holding
    from bcaca_mav.link.results import MissionResult

    now = Classification(Holding[holding_now], 2, first=1)
    outcome = FailureOutcome(MissionType.MISSION, after or now, now, action)
    return UploadFailed("x", result=MissionResult.TIMEOUT, mission_type=MissionType.MISSION, outcome=outcome)


@pytest.mark.parametrize(
    "error, after, verdict",
    [
        (None, "new", soak.VERIFIED),
        (None, "old", soak.SILENT),
        ("intact", "old", soak.INTACT),
        ("restored", "old", soak.RESTORED),
        ("landed", "new", soak.LANDED),
        ("intact", "new", soak.CORRUPT),  # the bridge's account is wrong
        ("mix-left", "other", soak.CORRUPT),
        ("intact", "other", soak.CORRUPT),
        ("unnamed", "old", soak.CORRUPT),
    ],
    ids=["verified", "silent", "previous-intact", "restored", "new-landed", "wrong-account", "mix-left",
         "half-written", "unnamed-error"],
)
def test_classification(error, after, verdict) -> None:
    from bcaca_mav.link.recovery import Classification, Holding

    mix = Classification(Holding.MIX, 2, "item 1 from the new one", first=1)
    exc = {
        None: None,
        "intact": _failed("PREVIOUS"),
        "restored": _failed("PREVIOUS", "restored", after=mix),
        "landed": _failed("NEW"),
        "mix-left": _failed("MIX"),
        "unnamed": KeyError("x"),
    }[error]
    held = {"new": NEW, "old": OLD, "other": OLD[:1]}[after]
    assert soak.classify(MissionType.MISSION, NEW, OLD, held, exc)[0] == verdict


def test_relay_drops_duplicates_and_counts_resends_each_way() -> None:
    import socket

    echo = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    echo.bind(("127.0.0.1", 0))
    echo.settimeout(0.05)
    with LossyRelay(echo.getsockname(), up=Faults(drop=0.5, duplicate=0.5), seed=3) as relay:
        gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        gcs.bind(("127.0.0.1", 0))
        port = int(relay.url.rsplit(":", 1)[1])
        from pymavlink.dialects.v20 import ardupilotmega as mavlink

        packet = mavlink.MAVLink_mission_request_int_message(1, 1, 7, 0).pack(mavlink.MAVLink(None, 255, 190))
        for _ in range(200):
            gcs.sendto(packet, ("127.0.0.1", port))
        # Wait for the relay to have taken and passed on everything (no fixed sleep:
        # a loaded machine may run its thread late), then for every delivered copy.
        end = time.monotonic() + 30.0
        while relay.up.sent < 200 and time.monotonic() < end:
            time.sleep(0.01)
        assert relay.drain(timeout_s=30.0)
        got = 0
        echo.settimeout(5.0)
        while got < relay.up.delivered:
            echo.recvfrom(100)
            got += 1
        echo.settimeout(0.05)
        with pytest.raises(TimeoutError):  # and nothing more
            echo.recvfrom(100)
        gcs.close()
        assert relay.up.sent == 200 and relay.mark() == 199  # the same request again and again
        assert 60 < relay.up.dropped < 140 and relay.up.duplicated > 20
        assert got == relay.up.delivered == 200 - relay.up.dropped + relay.up.duplicated
    echo.close()
