"""Mission upload speed: bcaca-mav's bridge, MAVSDK (MissionRaw) and MAVProxy (`wp load`),
side by side against the bundled simulator, in the same run, on the same missions.

Loopback: items per second for 10, 100, 500 and 1000-item missions (median of
``--repeats`` uploads, each tool with a fresh simulator). Radio: the simulator's
emulated 57600-baud link with 5 % loss; the rate is also given as a fraction of
the link-limited rate, i.e. the time the upload's own bytes (MISSION_COUNT,
each MISSION_REQUEST_INT and MISSION_ITEM_INT once, the MISSION_ACK; both
directions, as a half-duplex radio carries them) need at 10 bits per byte.

    python bench/upload.py [--sizes 10 100 500 1000] [--repeats 3] [--radio-sizes 100 500] [--radio-repeats 3]

Prints one Markdown table. Tools that are not installed are left out, with a note.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from bcaca_mav.link.bridge import Bridge
from bcaca_mav.mission.items import Firmware, Mission, MissionItem

HOME = (47.397742, 8.545594, 488.0)
RADIO_BAUD = 57600
RADIO_LOSS = 0.05


def make_mission(n: int) -> Mission:
    """n items: home (seq 0, ArduPilot flavour), takeoff, then waypoints on a lawnmower."""
    lat0, lon0, _ = HOME
    items = [MissionItem(command=16, frame=0, x=round(lat0 * 1e7), y=round(lon0 * 1e7), z=0.0)]
    if n > 1:
        items.append(MissionItem(command=22, frame=3, x=items[0].x, y=items[0].y, z=30.0))
    for i in range(2, n):
        row, col = divmod(i, 20)
        col = col if row % 2 == 0 else 19 - col
        items.append(
            MissionItem(
                command=16,
                frame=3,
                x=round((lat0 + row * 2e-4) * 1e7),
                y=round((lon0 + col * 3e-4) * 1e7),
                z=30.0 + (i % 7) * 0.5,
            )
        )
    return Mission(items=tuple(items), firmware=Firmware.ARDUPILOT, home=HOME)


class SimProcess:
    """The bundled simulator in its own process (`python -m sim`), so that no tool
    shares an interpreter lock with it; port 0, read back from its first line."""

    def __init__(self, **faults) -> None:
        args = [
            sys.executable,
            "-m",
            "sim",
            "--listen",
            "udpin:127.0.0.1:0",
            "--firmware",
            "ardupilot",
            "--home",
            ",".join(str(v) for v in HOME),
            "--max-items",
            "2000",
            "--seed",
            "1",
            "--log-level",
            "WARNING",
        ]
        for name, value in faults.items():
            args += [f"--{name.replace('_', '-')}", str(value)]
        self.proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        line = self.proc.stdout.readline()
        found = re.search(r"connect with (\S+)", line)
        if not found:
            self.stop()
            raise RuntimeError(f"the simulator did not start: {line.strip()}")
        self.connect_url = found.group(1)
        # The ArduPilot flavour answers NO_SPACE ("Only 0 items") for its first seconds, as
        # ArduPilot does: no tool is timed before the vehicle takes uploads.
        with Bridge.connect(self.connect_url, timeout_s=10.0, source_system=254) as bridge:
            bridge.wait_until_booted()

    def stored(self) -> int:
        with Bridge.connect(self.connect_url, timeout_s=10.0, source_system=254) as bridge:
            return len(bridge.download_items())

    def stop(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(5)
        except subprocess.TimeoutExpired:
            self.proc.kill()


# -- the three uploaders: each returns seconds for one upload of `mission` -------------


def ours(url: str, missions: list[Mission], **options) -> list[float]:
    times = []
    with Bridge.connect(url, timeout_s=10.0, **options) as bridge:
        for mission in missions:
            t0 = time.perf_counter()
            bridge.upload(mission, verify=False)
            times.append(time.perf_counter() - t0)
    return times


def mavsdk_upload(url: str, missions: list[Mission], timeout_s: float = 60.0) -> list[float]:
    """(MAVSDK keeps its own timeouts; ``timeout_s`` is accepted for the same call as the others.)"""
    from mavsdk import Configuration, Mavsdk
    from mavsdk.component_type import ComponentType
    from mavsdk.plugins.mission_raw import MissionItem as RawItem
    from mavsdk.plugins.mission_raw import MissionRaw

    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        sdk.add_any_connection(url.replace("udpout:", "udpout://"))
        system = sdk.first_autopilot(10.0)
        if system is None:
            raise RuntimeError("MAVSDK found no autopilot")
        raw = MissionRaw(system)
        times = []
        for mission in missions:
            items = [
                RawItem(
                    seq,
                    it.frame,
                    it.command,
                    int(seq == 0),
                    int(it.autocontinue),
                    it.param1,
                    it.param2,
                    it.param3,
                    it.param4,
                    it.x,
                    it.y,
                    it.z,
                    0,
                )
                for seq, it in enumerate(mission.items)
            ]
            t0 = time.perf_counter()
            raw.upload_mission(items)
            times.append(time.perf_counter() - t0)
        return times
    finally:
        sdk.destroy()


def mavproxy_upload(url: str, missions: list[Mission], timeout_s: float = 60.0) -> list[float]:
    exe = shutil.which("mavproxy.py") or str(Path(sys.executable).with_name("mavproxy.py"))
    with tempfile.TemporaryDirectory() as tmp:
        files = []
        for k, mission in enumerate(missions):
            path = Path(tmp, f"m{k}.waypoints")
            path.write_text(_wpl(mission))
            files.append(path)
        proc = subprocess.Popen(
            [
                sys.executable,
                exe,
                f"--master={url}",
                "--source-system=255",
                "--source-component=190",
                "--default-modules=wp,log",
                f"--state-basedir={tmp}",
                "--nodtr",
                "--mav20",
            ],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
            cwd=tmp,
        )
        lines = _Lines(proc.stdout)
        try:
            lines.wait(lambda s: "Detected vehicle" in s, 30.0)
            times = []
            for path in files:
                t0 = time.perf_counter()
                proc.stdin.write(f"wp load {path}\n")
                proc.stdin.flush()
                ack = lines.wait(lambda s: "Got MISSION_ACK: TYPE_MISSION:" in s, timeout_s)
                if "ACCEPTED" not in ack:
                    raise RuntimeError(f"MAVProxy: {ack.strip()}")
                times.append(time.perf_counter() - t0)
            return times
        finally:
            proc.stdin.write("exit\n")
            proc.stdin.flush()
            try:
                proc.wait(5)
            except subprocess.TimeoutExpired:
                proc.kill()


class _Lines:
    """MAVProxy's output, read by a thread; wait() for a line that matches."""

    def __init__(self, stream) -> None:
        self._lines: list[str] = []
        self._seen = 0
        self._cond = threading.Condition()
        threading.Thread(target=self._read, args=(stream,), daemon=True).start()

    def _read(self, stream) -> None:
        for line in stream:
            with self._cond:
                self._lines.append(line)
                self._cond.notify_all()

    def wait(self, match: Callable[[str], bool], timeout_s: float) -> str:
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while True:
                while self._seen < len(self._lines):
                    line = self._lines[self._seen]
                    self._seen += 1
                    if match(line):
                        return line
                left = deadline - time.monotonic()
                if left <= 0:
                    last = self._lines[-1].strip() if self._lines else "nothing"
                    raise TimeoutError(f"MAVProxy: no matching line in {timeout_s:.0f} s; its last: {last}")
                self._cond.wait(left)


def _wpl(mission: Mission) -> str:
    rows = ["QGC WPL 110"]
    for seq, it in enumerate(mission.items):
        rows.append(
            "\t".join(
                str(v)
                for v in (
                    seq,
                    int(seq == 0),
                    it.frame,
                    it.command,
                    it.param1,
                    it.param2,
                    it.param3,
                    it.param4,
                    f"{it.x / 1e7:.7f}",
                    f"{it.y / 1e7:.7f}",
                    f"{it.z:.6f}",
                    int(it.autocontinue),
                )
            )
        )
    return "\n".join(rows) + "\n"


# -- the link-limited rate ------------------------------------------------------------


def wire_bytes_per_upload(n: int) -> int:
    """Bytes of one clean upload of n items, both directions (MAVLink 2, unsigned)."""
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    item = mavlink.MAVLink_mission_item_int_message(1, 1, 1, 3, 16, 0, 1, 0, 0, 0, 0, 473977420, 85455940, 30.0, 0)
    request = mavlink.MAVLink_mission_request_int_message(255, 190, 1, 0)
    count = mavlink.MAVLink_mission_count_message(1, 1, n, 0)
    ack = mavlink.MAVLink_mission_ack_message(255, 190, 0, 0)
    per_item = len(item.pack(mav)) + len(request.pack(mav))
    return n * per_item + len(count.pack(mav)) + len(ack.pack(mav))


# -- the run --------------------------------------------------------------------------


def _one_line(exc: BaseException, width: int = 80) -> str:
    """An error as one short line, for a table cell."""
    return " ".join(str(exc).split())[:width].replace("|", "/")


def measure(tool: Callable, n: int, repeats: int, **faults) -> float:
    """Median seconds of `repeats` uploads of an n-item mission, fresh simulator."""
    missions = [make_mission(n) for _ in range(repeats)]
    sim = SimProcess(**faults)
    try:
        times = tool(sim.connect_url, missions)
        stored = sim.stored()
        if stored != n:
            raise RuntimeError(f"{tool.__name__}: the simulator holds {stored} items, not {n}")
        return statistics.median(times)
    finally:
        sim.stop()


def ours_fast(url: str, missions: list[Mission]) -> list[float]:
    return ours(url, missions, fast_recovery=True)


def ours_spec(url: str, missions: list[Mission]) -> list[float]:
    return ours(url, missions, fast_recovery=False)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10, 100, 500, 1000])
    parser.add_argument("--radio-sizes", type=int, nargs="+", default=[100, 500])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--radio-repeats", type=int, default=3, help="uploads per tool on the radio (median)")
    parser.add_argument(
        "--tools",
        nargs="+",
        default=["ours", "fast", "spec", "MAVSDK", "MAVProxy"],
        help="any of: ours (defaults), fast (--fast-recovery), spec (--spec-timing), MAVSDK, MAVProxy",
    )
    args = parser.parse_args(argv)

    known = {
        "ours": ("bcaca-mav (defaults)", ours),
        "fast": ("bcaca-mav --fast-recovery", ours_fast),
        "spec": ("bcaca-mav --spec-timing", ours_spec),
        "MAVSDK": ("MAVSDK", mavsdk_upload),
        "MAVProxy": ("MAVProxy", mavproxy_upload),
    }
    notes = []
    try:
        import mavsdk  # noqa: F401
    except ImportError:
        known.pop("MAVSDK")
        notes.append("MAVSDK not installed: left out")
    tools = dict(known[key] for key in args.tools if key in known)

    rows = []
    for n in args.sizes:
        for name, fn in tools.items():
            if fn in (ours_fast, ours_spec):
                continue  # the same as the defaults on a clean link
            try:
                seconds = measure(fn, n, args.repeats)
                rows.append((name, "loopback", n, seconds, n / seconds, ""))
            except Exception as exc:  # a third-party tool failing is a result too
                rows.append((name, "loopback", n, None, None, f"failed: {_one_line(exc)}"))
    radio = {"baud": RADIO_BAUD, "drop": RADIO_LOSS}
    for n in args.radio_sizes:
        limit_s = wire_bytes_per_upload(n) * 10 / RADIO_BAUD
        for name, fn in tools.items():
            try:
                seconds = measure(fn, n, args.radio_repeats, **radio)
                share = f"{limit_s / seconds:.0%} of link-limited ({n / limit_s:.0f} items/s)"
                rows.append((name, "57600 baud, 5 % loss", n, seconds, n / seconds, share))
            except Exception as exc:
                rows.append((name, "57600 baud, 5 % loss", n, None, None, f"failed: {_one_line(exc)}"))

    print(f"Mission upload to the bundled simulator ({os.cpu_count()} cores, median of {args.repeats} on loopback, "
          f"{args.radio_repeats} on the radio)\n")
    print("| tool | link | items | time (ms) | items/s | note |")
    print("| --- | --- | ---: | ---: | ---: | --- |")
    for name, link, n, seconds, rate, note in rows:
        ms = "-" if seconds is None else f"{seconds * 1000:.1f}"
        ips = "-" if rate is None else f"{rate:.0f}"
        print(f"| {name} | {link} | {n} | {ms} | {ips} | {note} |")
    for note in notes:
        print(f"\n{note}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
