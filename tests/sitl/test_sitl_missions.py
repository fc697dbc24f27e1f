"""Missions, fences and rally points against ArduCopter SITL (../shared/ardupilot).

What the bridge assumes of ArduPilot, checked on the real autopilot: every row of
the ArduCopter profile reads back as predicted; upload, verify, download and
clear through the bridge and through the CLI; set current; a half-written
(abandoned) upload and a failed bcaca-mav upload that the bridge restores;
MAVLink 2 signing set up with SETUP_SIGNING; several instances at once.
"""

# Slow by nature, 10-25 s a test: ArduPilot SITL boots, settles its EKF and flies in
# its own time (SPEEDUP 10); the simulator-only tests cover the same ground in seconds.

from __future__ import annotations

import dataclasses
import importlib.util
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from bcaca_mav.cli import main
from bcaca_mav.errors import MissionTransferError
from bcaca_mav.link.bridge import Bridge, UploadFailed
from bcaca_mav.link.firmware import ARDUCOPTER, ARDUCOPTER_MISSION, ARDUPILOT_FENCE
from bcaca_mav.link.recovery import Holding, classify
from bcaca_mav.link.results import MissionResult
from bcaca_mav.link.verify import compare
from bcaca_mav.mission.items import Firmware, Mission, MissionItem, MissionType

REPO = Path(__file__).resolve().parents[2]
COPTER_MISSIONS = sorted(p.name for p in (REPO / "missions").glob("*.yaml") if "type: plane" not in p.read_text())
LAT, LON = -353632610, 1491652300
HOME = MissionItem(command=16, frame=0, x=LAT, y=LON, z=584.0)
KEY = bytes(range(1, 33))


def _load_soak():
    spec = importlib.util.spec_from_file_location("bench_soak_for_sitl", REPO / "bench" / "soak.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


# ArduPilot answers every MISSION_COUNT with NO_SPACE for about 2 s after boot: wait until it takes one.
wait_ready = _load_soak().wait_until_uploads_accepted


@pytest.fixture(scope="module")
def copter(sitl):
    with Bridge.connect(sitl.url, timeout_s=30.0) as bridge:
        wait_ready(bridge)
        yield bridge


def waypoints(n: int, alt_m: float = 30.0, dx: int = 1000) -> tuple[MissionItem, ...]:
    return (HOME,) + tuple(MissionItem(command=16, frame=3, x=LAT + dx * i, y=LON + dx * i, z=alt_m) for i in range(1, n))


# -- the profile, row by row -----------------------------------------------------------


@pytest.mark.parametrize("frame", [6, 3, 2])
def test_every_mission_row_reads_back_as_the_profile_predicts(copter, frame):
    params = dict(param1=3.7, param2=30.4, param3=-2.6, param4=45.5)
    sent = (HOME,) + tuple(
        MissionItem(command=c, frame=frame, x=LAT + i, y=LON - i, z=12.345 + i, **params)
        for i, c in enumerate(ARDUCOPTER_MISSION)
        if c != 177
    )  # DO_JUMP needs a target
    copter.upload_items(MissionType.MISSION, sent, verify=False)
    got = copter.download_items(MissionType.MISSION)
    wrong = [
        (s.command, ARDUCOPTER.stored(MissionType.MISSION, s).item, g)
        for s, g in zip(sent[1:], got[1:])
        if ARDUCOPTER.stored(MissionType.MISSION, s).item != g
    ]
    assert len(got) == len(sent) and wrong == []


def test_fence_and_rally_rows_read_back_as_the_profile_predicts(copter):
    fence = tuple(
        MissionItem(command=5001, frame=f, param1=4, param2=7, z=5.5, x=LAT + 1000 * i, y=LON) for i, f in enumerate((0, 5, 3, 6))
    )
    fence += tuple(MissionItem(command=5002, frame=6, param1=3, param3=1, x=LAT + 100 * i, y=LON + 50 * i) for i in range(3))
    fence += (
        MissionItem(command=5003, frame=0, param1=50.5, x=LAT, y=LON),
        MissionItem(command=5004, frame=0, param1=20.25, x=LAT, y=LON),
        MissionItem(command=5000, frame=0, param1=1, x=LAT, y=LON, z=3.0),
    )
    rally = tuple(MissionItem(command=5100, frame=f, param1=2, x=LAT, y=LON, z=z) for f, z in ((3, 15.75), (6, -3.5), (0, 12.0)))
    for mt, items in ((MissionType.FENCE, fence), (MissionType.RALLY, rally)):
        copter.upload_items(mt, items, verify=False)
        got = copter.download_items(mt)
        assert list(got) == [ARDUCOPTER.stored(mt, it).item for it in items], mt
    assert set(ARDUPILOT_FENCE) == {it.command for it in fence}


# -- upload, verify, download, clear ------------------------------------------------


def test_upload_verify_download_and_clear_every_type(copter):
    fence = tuple(
        MissionItem(command=5001, frame=0, param1=4, x=LAT + d, y=LON + e)
        for d, e in ((0, 0), (5000, 0), (5000, 5000), (0, 5000))
    )
    rally = (MissionItem(command=5100, frame=3, x=LAT + 100, y=LON + 100, z=20.0),)
    plan = Mission(items=waypoints(6), fence=fence, rally=rally, firmware=Firmware.ARDUPILOT)
    report = copter.upload(plan)
    assert report.verified and report.counts == {MissionType.MISSION: 6, MissionType.FENCE: 4, MissionType.RALLY: 1}
    assert report.compared == {MissionType.MISSION: {16: 5}, MissionType.FENCE: {5001: 4}, MissionType.RALLY: {5100: 1}}
    back = copter.download()
    for mt in MissionType:
        assert compare(plan.of_type(mt), back.of_type(mt), ARDUCOPTER, mt).matches, mt
    copter.clear()
    back = copter.download()
    assert (back.items, back.fence, back.rally) == ((), (), ())  # SITL: a cleared mission has no home item either


def test_set_current(copter):
    copter.upload_items(MissionType.MISSION, waypoints(6))
    copter.set_current(3)
    copter.set_current(1)


@pytest.mark.parametrize("name", COPTER_MISSIONS)
def test_cli_upload_of_every_bundled_copter_mission(sitl, copter, name, capsys, tmp_path):
    copter.clear()
    # The module's bridge holds SERIAL0 (one client per TCP port): the CLI goes through SERIAL1.
    code = main(["upload", str(REPO / "missions" / name), "--connect", sitl.serial1_url])
    out = capsys.readouterr().out
    assert code == 0 and "(ArduCopter)" in out and "items match what the vehicle keeps" in out, out
    code = main(["download", "--connect", sitl.serial1_url, "-o", str(tmp_path / "back.plan")])
    assert code == 0
    code = main(["clear", "--connect", sitl.serial1_url, "--target-system", "1", "--target-component", "1"])
    assert code == 0 and "none left" in capsys.readouterr().out


def test_python_dash_m_upload(sitl, copter):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "bcaca_mav",
            "upload",
            str(REPO / "missions" / COPTER_MISSIONS[0]),
            "--connect",
            sitl.serial1_url,
            "--fence",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert "fence" in proc.stdout and "match what the vehicle keeps" in proc.stdout


def test_another_target_system_is_not_answered(sitl):
    code = main(["clear", "--connect", sitl.serial1_url, "--target-system", "7", "--heartbeat-timeout-s", "1.5"])
    assert code == 4


# -- half-written missions ---------------------------------------------------------


def _abandon_upload(url: str, items: tuple[MissionItem, ...], after: int) -> None:
    """A ground station that starts an upload of ``items`` and goes away after ``after`` of them."""
    conn = mavutil.mavlink_connection(url, source_system=200, source_component=190)
    try:
        conn.wait_heartbeat(timeout=10)
        conn.mav.mission_count_send(1, 1, len(items), 0)
        sent = 0
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            msg = conn.recv_match(type=["MISSION_REQUEST", "MISSION_REQUEST_INT"], blocking=True, timeout=1)
            if msg is None or msg.seq != sent:
                continue
            if sent == after:
                break  # the vehicle has stored the last one and asks for the next: walk away
            it = items[sent]
            conn.mav.mission_item_int_send(
                1, 1, sent, it.frame, it.command, 0, 1, it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z, 0
            )
            sent += 1
    finally:
        conn.close()


def _download_once_free(bridge: Bridge, timeout_s: float = 30.0) -> tuple[MissionItem, ...]:
    """ArduPilot DENIES other transfers until it has given up on the abandoned one (8 s of
    its clock, after its last request)."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return bridge.download_items(MissionType.MISSION)
        except MissionTransferError as err:
            if err.result is not MissionResult.DENIED or time.monotonic() > deadline:
                raise
            time.sleep(0.2)  # the vehicle's own timer, not ours: nothing to wait on but time


def test_an_abandoned_upload_leaves_a_mix_and_a_failed_one_is_restored(sitl, copter):
    old, new = waypoints(10, 30.0), waypoints(20, 40.0, dx=2000)
    copter.upload_items(MissionType.MISSION, old)
    before = copter.download_items(MissionType.MISSION)
    _abandon_upload(sitl.serial1_url, new, after=5)
    mixed = _download_once_free(copter)
    c = classify(before, new, mixed, ARDUCOPTER, MissionType.MISSION)
    assert (c.holding, c.detail) == (Holding.MIX, "items 1-4 from the new one, items 5-9 from the previous one")

    copter.upload_items(MissionType.MISSION, old)
    bad = tuple(dataclasses.replace(it, x=910_000_000) if seq == 5 else it for seq, it in enumerate(new))  # latitude 91
    with pytest.raises(UploadFailed) as info:
        copter.upload_items(MissionType.MISSION, bad)
    outcome = info.value.outcome
    assert info.value.result is MissionResult.INVALID_PARAM5_X
    assert outcome.after_failure.holding is Holding.MIX and outcome.action == "restored" and outcome.recovered, str(info.value)
    assert compare(old, copter.download_items(MissionType.MISSION), ARDUCOPTER).matches


# -- signing ---------------------------------------------------------------------


def test_signing_set_up_with_setup_signing(sitl_factory):
    vehicle = sitl_factory()
    with Bridge.connect(vehicle.url, timeout_s=30.0) as plain:
        wait_ready(plain)
    # SETUP_SIGNING (256) on SERIAL0, ArduPilot's channel 0: it takes unsigned traffic there
    # always (GCS_Signing.cpp, accept_unsigned_callback), and signs and checks the others.
    setup = mavutil.mavlink_connection(vehicle.url, source_system=255, source_component=190)
    try:
        setup.wait_heartbeat(timeout=10)
        stamp = int((time.time() - 1420070400) * 1e5)
        setup.mav.send(mavlink.MAVLink_setup_signing_message(1, 1, KEY, stamp))
        time.sleep(0.2)  # a one-way message: let it leave before the link closes
    finally:
        setup.close()
    with Bridge.connect(vehicle.serial1_url, timeout_s=10.0, signing_key=KEY) as signed:
        signed.upload_items(MissionType.MISSION, waypoints(5))
        assert len(signed.download_items(MissionType.MISSION)) == 5
    with Bridge.connect(vehicle.serial1_url, timeout_s=10.0, transfer_timeout_s=0.2, item_timeout_s=0.1, retries=1) as unsigned:
        with pytest.raises(MissionTransferError) as info:
            unsigned.download_items(MissionType.MISSION)
        assert info.value.result is MissionResult.TIMEOUT  # its requests are dropped unread
        with pytest.raises(MissionTransferError):
            unsigned.clear()
    with Bridge.connect(vehicle.serial1_url, timeout_s=10.0, signing_key=KEY) as signed:
        assert len(signed.download_items(MissionType.MISSION)) == 5  # the unsigned clear did nothing


# -- several vehicles at once ---------------------------------------------------------------


def test_several_instances_at_once(sitl_factory):
    vehicles = [sitl_factory(), sitl_factory()]
    errors: list[BaseException] = []
    counts: dict[int, int] = {}

    def fly_plan(k: int) -> None:
        try:
            with Bridge.connect(vehicles[k].url, timeout_s=30.0) as b:
                wait_ready(b)
                b.upload_items(MissionType.MISSION, waypoints(4 + 3 * k))
                counts[k] = len(b.download_items(MissionType.MISSION))
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=fly_plan, args=(k,)) for k in range(len(vehicles))]
    for t in threads:
        t.start()
    for t in threads:
        t.join(120)
    assert errors == [] and counts == {0: 4, 1: 7}
