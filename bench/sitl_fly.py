"""`fly` against ArduCopter SITL: every bundled copter mission, one fresh SITL each,
started at the mission's start cell. Prints one Markdown table.

    BCACA_ARDUPILOT_DIR=../shared/ardupilot python bench/sitl_fly.py [--instance 31] [--speedup 10]

"airborne s" is the vehicle's clock from take-off to touch-down; "armed after s"
the wall time from connecting to the vehicle's "Arming motors" (the wait through
its PreArm refusals); "wall s" the whole fly job. The upload is not read back
(the firmware-aware comparison is built elsewhere); turn verify on once it is in.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import yaml  # noqa: E402

from bcaca_mav.config import load_mission  # noqa: E402
from bcaca_mav.link.monitor import StatusText  # noqa: E402
from bcaca_mav.link.options import LinkOptions  # noqa: E402
from bcaca_mav.workflow import FlightOptions, build_from_config, fly  # noqa: E402

ARDUPILOT_DIR = Path(os.environ.get("BCACA_ARDUPILOT_DIR", REPO.parent / "shared" / "ardupilot"))


def copter_missions() -> list[Path]:
    paths = sorted((REPO / "missions").glob("*.yaml"))
    return [p for p in paths if ((yaml.safe_load(p.read_text()) or {}).get("vehicle") or {}).get("type", "copter") == "copter"]


def fly_one(path: Path, instance: int, speedup: float) -> str:
    config = load_mission(path)
    result, mission = build_from_config(config)
    assert mission.home is not None and config.geo is not None
    lat, lon, alt = mission.home
    env = dict(os.environ, SPEEDUP=f"{speedup:g}", SITL_HOME=f"{lat:.7f},{lon:.7f},{alt:g},0")
    started = subprocess.run(["bash", str(ARDUPILOT_DIR / "start.sh"), str(instance)], env=env, capture_output=True,
                             text=True, check=True)
    pid = int(started.stdout.split()[-1])
    events: list[tuple[float, object]] = []
    t0 = time.monotonic()
    try:
        report = fly(config, LinkOptions(connect_url=f"tcp:127.0.0.1:{5760 + 10 * instance}"),
                     FlightOptions(verify=False, arm_timeout_s=120, timeout_s=400),
                     on_flight=lambda e: events.append((time.monotonic(), e)), result=result, mission=mission)
    finally:
        os.kill(pid, signal.SIGTERM)
        time.sleep(1.0)
    wall = time.monotonic() - t0
    armed_at = next((t for t, e in events if isinstance(e, StatusText) and e.text == "Arming motors"), t0) - t0
    refusals = sum(1 for _, e in events if isinstance(e, StatusText) and e.is_arming_check)
    f = report.flight
    airborne = "?" if f.flight_time_s is None else f"{f.flight_time_s:.1f}"
    gap = "-" if f.largest_track_gap_s is None else f"{f.largest_track_gap_s:.2f}"
    verdict = "stayed clear" if report.stayed_clear else ("NOT checked" if not report.track_checked else "ENTERED")
    return (f"| {path.stem} | {len(mission.items)} | {result.length_cells * config.geo.cell_size_m:.0f} | {airborne} | "
            f"{f.distance_m:.0f} | {len(f.track)} | {gap} | {f.completed_by or 'NOT completed'} | "
            f"{f.landed_by or 'NOT landed'} | {verdict} | {refusals} | {armed_at:.1f} | {wall:.1f} |")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--instance", type=int, default=31, help="SITL INSTANCE number (ports 5760 + 10 n)")
    parser.add_argument("--speedup", type=float, default=10.0)
    args = parser.parse_args()
    if not (ARDUPILOT_DIR / "arducopter").exists():
        print(f"ArduPilot SITL not found in {ARDUPILOT_DIR}", file=sys.stderr)
        return 2
    print("| mission | items | planned m | airborne s (vehicle) | track m | positions | largest gap s | completed by "
          "| landed by | obstacle cells | arm refusals | armed after s (wall) | wall s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for path in copter_missions():
        print(fly_one(path, args.instance, args.speedup), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
