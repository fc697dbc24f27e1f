"""Third-party ground stations against the simulator: MAVProxy and MAVSDK, offline on loopback."""

from __future__ import annotations

import dataclasses
import math
import os
import queue
import shutil
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from sim_helpers import HOME, fence_items, item, square_mission

from sim import MissionType, Simulator, SimulatorConfig

M = mavlink


def _mavproxy() -> str | None:
    beside = Path(sys.executable).parent / "mavproxy.py"
    return shutil.which("mavproxy.py") or (str(beside) if beside.exists() else None)


WAYPOINTS = """QGC WPL 110
0\t0\t0\t16\t0.000000\t0.000000\t0.000000\t0.000000\t{lat:.6f}\t{lon:.6f}\t{alt:.6f}\t1
1\t0\t3\t22\t0.000000\t0.000000\t0.000000\t0.000000\t0.000000\t0.000000\t20.000000\t1
2\t0\t3\t16\t0.000000\t2.000000\t0.000000\t0.000000\t-35.362262\t149.165237\t20.000000\t1
3\t0\t3\t16\t3.000000\t0.000000\t0.000000\t0.000000\t-35.362262\t149.166237\t25.500000\t1
4\t0\t3\t178\t1.000000\t8.000000\t-1.000000\t0.000000\t0.000000\t0.000000\t0.000000\t1
5\t0\t3\t19\t5.000000\t0.000000\t0.000000\t0.000000\t-35.362762\t149.165737\t30.000000\t1
6\t0\t3\t20\t0.000000\t0.000000\t0.000000\t0.000000\t0.000000\t0.000000\t0.000000\t1
"""


class Console:
    """MAVProxy on a pipe: send a command once the previous step has printed what it waits for."""

    def __init__(self, url: str, state_dir: Path, modules: str = "wp,log") -> None:
        exe = _mavproxy()
        assert exe is not None
        self.proc = subprocess.Popen(
            [
                exe,
                f"--master={url}",
                "--source-system=255",
                "--source-component=190",
                f"--default-modules={modules}",
                f"--state-basedir={state_dir}",
                "--nodtr",
                "--mav20",
            ],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            cwd=state_dir,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )
        self._chars: queue.Queue[str] = queue.Queue()
        self.output = ""
        assert self.proc.stdout is not None
        stdout = self.proc.stdout
        threading.Thread(target=lambda: [self._chars.put(c) for c in iter(lambda: stdout.read(1), "")], daemon=True).start()
        self._seen = 0

    def expect(self, text: str, timeout: float = 20.0) -> None:
        if not self.wait_for(text, timeout):
            raise AssertionError(f"MAVProxy never printed {text!r}; it said:\n{self.output[-2000:]}")

    def wait_for(self, text: str, timeout: float) -> bool:
        """True once MAVProxy has printed ``text`` (after what earlier waits consumed)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                self.output += self._chars.get(timeout=0.1)
            except queue.Empty:
                continue
            at = self.output.find(text, self._seen)
            if at >= 0:
                self._seen = at + len(text)
                return True
        return False

    def send(self, line: str) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()

    def close(self) -> None:
        # MAVProxy knows "exit" only with requireexit set; end of input stops it too.
        try:
            self.send("exit")
            assert self.proc.stdin is not None
            self.proc.stdin.close()
            self.proc.wait(10)
        except (OSError, subprocess.TimeoutExpired):
            self.proc.terminate()
            self.proc.wait(5)


@pytest.mark.skipif(_mavproxy() is None, reason="MAVProxy is not installed")
@pytest.mark.parametrize("firmware", ["ardupilot", "px4"])
def test_mavproxy_loads_a_mission_and_lists_it_back_identical(tmp_path: Path, firmware: str) -> None:
    source = tmp_path / "mission.waypoints"
    source.write_text(WAYPOINTS.format(lat=HOME[0], lon=HOME[1], alt=HOME[2]))
    out = tmp_path / "out.waypoints"
    config = SimulatorConfig(listen="udpin:127.0.0.1:0", home=HOME, firmware=firmware)
    with Simulator(config) as sim:
        _wait_booted(sim)  # as a user would: an ArduPilot just started takes no mission yet
        console = Console(sim.connect_url, tmp_path)
        try:
            console.expect("Detected vehicle")
            console.send(f"wp load {source}")
            console.expect("Sent all 7 waypoints")
            console.expect("Got MISSION_ACK: TYPE_MISSION: ACCEPTED")
            console.send(f"wp save {out}")
            console.expect(f"Saved 7 waypoints to {out}")
        finally:
            console.close()
        stored = sim.vehicle().mission()
    if firmware == "px4":
        assert out.read_text() == source.read_text()
    else:
        # ArduPilot lists back what it keeps (AP_Mission): home at seq 0 is its own, frames
        # and params of some commands differ. Every item's command, position and altitude
        # come back as sent.
        def columns(text: str) -> list[list[str]]:
            return [[row[i] for i in (0, 3, 8, 9, 10)] for row in (line.split("\t") for line in text.splitlines()[2:])]

        assert columns(out.read_text()) == columns(source.read_text())
    assert len(stored) == 7 and stored[3].z == 25.5 and stored[5].command == 19


def _wait_booted(sim: Simulator, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while sim.vehicle().booting:
        assert time.monotonic() < deadline, "the simulator did not boot"
        time.sleep(0.05)


def _wpl(items: list) -> str:
    """QGC WPL 110, as MAVProxy reads it."""
    lines = ["QGC WPL 110"]
    for it in items:
        x, y = (it.x / 1e7, it.y / 1e7) if it.frame not in (M.MAV_FRAME_MISSION,) else (0.0, 0.0)
        cells = [it.seq, int(it.seq == 0), it.frame, it.command, it.param1, it.param2, it.param3, it.param4, x, y, it.z, 1]
        lines.append("\t".join(str(c) if isinstance(c, int) else f"{c:.7f}" for c in cells))
    return "\n".join(lines) + "\n"


@pytest.mark.skipif(_mavproxy() is None, reason="MAVProxy is not installed")
def test_mavproxy_flies_a_mission_to_landing(tmp_path: Path) -> None:
    """As a MAVProxy user flies an ArduCopter: load, GUIDED, arm (again while the
    vehicle refuses, as during its boot), take off, AUTO, and wait for the landing."""
    items = square_mission(4, side_m=60.0)
    source = tmp_path / "square.waypoints"
    source.write_text(_wpl(items))
    # The simulator boots once MAVProxy waits for it, without a GPS fix for its
    # first 60 simulated seconds (3 s here): arms sent before that are refused.
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    console = Console(f"udpout:127.0.0.1:{port}", tmp_path, modules="wp,log,mode,arm,cmdlong")
    console.expect("Waiting for heartbeat")
    config = SimulatorConfig(listen=f"udpin:127.0.0.1:{port}", home=HOME, speedup=20, ready_after_s=60.0)
    with Simulator(config) as sim:
        v = sim.vehicle()
        try:
            console.expect("Detected vehicle")
            _wait_booted(sim)
            console.send(f"wp load {source}")
            console.expect(f"Sent all {len(items)} waypoints")
            console.expect("Got MISSION_ACK: TYPE_MISSION: ACCEPTED")
            console.send("mode guided")
            console.expect("Mode GUIDED")
            for _ in range(30):  # a vehicle that is still booting refuses to arm: try again, as a user does
                console.send("arm throttle")
                if console.wait_for("\nARMED", timeout=2.0):
                    break
            else:
                raise AssertionError(f"MAVProxy never reported the vehicle armed; it said:\n{console.output[-2000:]}")
            console.send("takeoff 20")
            console.expect("Got COMMAND_ACK: NAV_TAKEOFF: ACCEPTED")
            console.send("mode auto")
            console.expect("Mode AUTO")
            console.expect("DISARMED", timeout=120.0)
        finally:
            console.close()
        track, landed, armed, complete = v.track, v.landed, v.armed, v.mission_complete
    assert landed and not armed and complete
    assert max(p.alt_m for p in track) == pytest.approx(20.0, abs=3.0)
    for it in items[2:-1]:  # every waypoint was flown over, within a few metres
        assert min(math.hypot((p.lat_deg - it.x / 1e7) * 111e3, (p.lon_deg - it.y / 1e7) * 91e3) for p in track) < 5.0
    end = track[-1]
    assert math.hypot((end.lat_deg - HOME[0]) * 111e3, (end.lon_deg - HOME[1]) * 91e3) < 5.0 and end.alt_m < 1.0


@pytest.mark.parametrize("firmware", ["ardupilot", "px4"])
def test_mavsdk_uploads_downloads_arms_and_flies(firmware: str) -> None:
    pytest.importorskip("mavsdk")
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.action import Action, ActionError
    from mavsdk.plugins.mission_raw import MissionItem as RawItem
    from mavsdk.plugins.mission_raw import MissionRaw

    def raw(it: object, current: bool) -> RawItem:
        return RawItem(
            it.seq,
            it.frame,
            it.command,
            int(current),
            it.autocontinue,  # type: ignore[attr-defined]
            it.param1,
            it.param2,
            it.param3,
            it.param4,  # type: ignore[attr-defined]
            it.x,
            it.y,
            it.z,
            it.mission_type,
        )  # type: ignore[attr-defined]

    items = square_mission(4, side_m=60.0, home_item=firmware == "ardupilot")
    box = [(HOME[0] + 0.002, HOME[1]), (HOME[0] + 0.003, HOME[1]), (HOME[0] + 0.003, HOME[1] + 0.001)]
    fence = fence_items([box])
    rally = [item(0, HOME[0] + 0.0005, HOME[1], 30.0, command=M.MAV_CMD_NAV_RALLY_POINT, mission_type=MissionType.RALLY)]
    # No GPS fix for the first 50 simulated seconds (1 s here): an early arm is refused.
    config = SimulatorConfig(listen="udpin:127.0.0.1:0", home=HOME, firmware=firmware, speedup=50, ready_after_s=50.0)
    with Simulator(config) as sim:
        sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        try:
            host, port = sim.address
            sdk.add_any_connection(f"udpout://{host}:{port}")
            system = sdk.first_autopilot(10.0)
            assert system is not None
            mission_raw, action = MissionRaw(system), Action(system)
            progress: list[tuple[int, int]] = []
            mission_raw.subscribe_mission_progress(lambda p, _: progress.append((p.current, p.total)))
            # ArduPilot answers NO_SPACE ("Only 0 items") for its first seconds; MAVSDK does not retry.
            _wait_booted(sim)

            mission_raw.upload_mission([raw(it, it.seq == 0) for it in items])
            mission_raw.upload_geofence([raw(it, False) for it in fence])
            mission_raw.upload_rally_points([raw(it, False) for it in rally])
            v = sim.vehicle()
            if firmware == "ardupilot":
                # as ArduPilot stores them (SITL): autocontinue 0, the rally point's INT frame plain
                fence = [dataclasses.replace(f, autocontinue=0) for f in fence]
                rally = [dataclasses.replace(r, autocontinue=0, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT) for r in rally]
            assert v.mission(MissionType.FENCE) == fence
            assert v.mission(MissionType.RALLY) == rally
            back = mission_raw.download_mission()
            assert [(b.seq, b.command, b.x, b.y, b.z) for b in back][1:] == [(i.seq, i.command, i.x, i.y, i.z) for i in items][1:]

            end = time.monotonic() + 60
            while True:  # a vehicle that is still booting refuses to arm: try again, as a user does
                try:
                    action.arm()
                    break
                except ActionError:
                    if time.monotonic() > end:
                        raise
                    time.sleep(0.5)
            mission_raw.start_mission()
            end = time.monotonic() + 30
            while not mission_raw.is_mission_finished() and time.monotonic() < end:
                time.sleep(0.05)
            assert mission_raw.is_mission_finished()
            assert progress[-1] == (len(items), len(items))
            while v.armed and time.monotonic() < end:
                time.sleep(0.05)
            assert not v.armed and v.landed and v.mission_complete
        finally:
            sdk.destroy()
