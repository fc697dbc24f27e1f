"""The vehicle on the link decides, against ArduPilot SITL: its parameters, where it
stands and the pre-arm rules its mission trips, before anything is uploaded.

- ArduPlane with its default parameters (RTL_AUTOLAND 0) flies every bundled plane
  mission clear: the mission goes up without the DO_LAND_START it would refuse to
  arm with.
- ArduPlane at AIRSPEED_CRUISE 30 and ROLL_LIMIT_DEG 25 (planned for 22 m/s and
  65 deg): each bundled plane mission is refused before upload (exit 3), naming the
  turn or leg and the parameters, and the vehicle keeps the mission it had.
- ArduCopter booted 25 m from the start cell is refused before arming (exit 4) and
  flies clear with --from-vehicle.
- `params` and `check` on both.
"""

# Slow by nature, 10-25 s a test: ArduPilot SITL boots, settles its EKF and flies in
# its own time (SPEEDUP 10); the simulator-only tests cover the same ground in seconds.

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest
import yaml

from bcaca_mav import cli
from bcaca_mav.config import load_mission
from bcaca_mav.link.bridge import Bridge
from bcaca_mav.workflow import build_from_config, runway_heading_deg

REPO = Path(__file__).resolve().parents[2]
ARDUPILOT_DIR = Path(os.environ.get("BCACA_ARDUPILOT_DIR", REPO.parent / "shared" / "ardupilot"))

MISSIONS = REPO / "missions"
PLANE_MISSIONS = [p for p in sorted(MISSIONS.glob("*.yaml"))
                  if ((yaml.safe_load(p.read_text()) or {}).get("vehicle") or {}).get("type") == "plane"]

needs_plane = pytest.mark.skipif(not (ARDUPILOT_DIR / "arduplane").exists(),
                                 reason=f"ArduPlane SITL not found: {ARDUPILOT_DIR / 'arduplane'} does not exist")


def _home(path: Path, east_m: float = 0.0) -> str:
    """SITL_HOME at the mission's start cell (``east_m`` east of it), facing its runway."""
    _, mission = build_from_config(load_mission(path))
    lat, lon, alt = mission.home
    lon += east_m / (111_320.0 * math.cos(math.radians(lat)))
    return f"{lat:.7f},{lon:.7f},{alt:g},{runway_heading_deg(mission):g}"


def _fly(path: Path, url: str, capsys, *extra: str) -> tuple[int, str]:
    code = cli.main(["fly", str(path), "--connect", url, "--arm-timeout-s", "120", "--flight-timeout-s", "400",
                     *extra])
    captured = capsys.readouterr()
    return code, captured.out + captured.err


def test_there_are_bundled_plane_missions():
    assert len(PLANE_MISSIONS) == 3


@needs_plane
@pytest.mark.parametrize("path", PLANE_MISSIONS, ids=lambda p: p.stem)
def test_a_plane_as_it_comes_flies_every_bundled_plane_mission_clear(path, sitl_factory, capsys):
    sitl = sitl_factory(vehicle="plane", home=_home(path))
    code, out = _fly(path, sitl.url, capsys)
    assert code == 0, out
    assert "RTL_AUTOLAND is 0" in out and "goes up without it" in out, out
    assert "AIRSPEED_CRUISE 22 m/s" in out and "ROLL_LIMIT_DEG 65 deg" in out, out
    assert "the flown track stayed out of every obstacle cell" in out, out
    assert "DO_LAND_START set" not in out, out


@needs_plane
def test_rtl_autoland_set_on_the_vehicle_keeps_the_landing_sequence(sitl_factory, capsys):
    path = MISSIONS / "plane_field.yaml"
    sitl = sitl_factory(vehicle="plane", home=_home(path))
    code, out = _fly(path, sitl.url, capsys, "--set-param", "RTL_AUTOLAND=2")
    assert code == 0, out
    assert "RTL_AUTOLAND set from 0 to 2 (read back)" in out, out
    assert "goes up without it" not in out, out
    with Bridge.connect(sitl.url, timeout_s=20.0) as bridge:
        assert bridge.param.get(["RTL_AUTOLAND"]).values["RTL_AUTOLAND"].value == 2
        assert any(item.command == 189 for item in bridge.download_items())  # DO_LAND_START kept


@needs_plane
@pytest.mark.parametrize("path", PLANE_MISSIONS, ids=lambda p: p.stem)
def test_a_faster_plane_with_a_gentler_bank_is_refused_before_upload(path, sitl_factory, capsys):
    sitl = sitl_factory(vehicle="plane", home=_home(path), params={"AIRSPEED_CRUISE": 30, "ROLL_LIMIT_DEG": 25})
    code, out = _fly(path, sitl.url, capsys)
    assert code == 3, out
    line = out.strip().splitlines()[-1]
    assert "this vehicle cannot fly it" in line and "AIRSPEED_CRUISE 30 m/s" in line and "ROLL_LIMIT_DEG 25" in line
    assert "waypoint" in line or "landing" in line, line
    assert "uploaded" not in out
    with Bridge.connect(sitl.url, timeout_s=20.0) as bridge:
        assert len(bridge.download_items()) <= 1  # home only: nothing went up


@needs_plane
def test_params_and_check_on_arduplane(sitl_factory, capsys):
    path = MISSIONS / "plane_ridge.yaml"
    sitl = sitl_factory(vehicle="plane", home=_home(path))
    assert cli.main(["params", "--connect", sitl.url, "ROLL_LIMIT_DEG", "RTL_AUTOLAND"]) == 0
    out = capsys.readouterr().out.split()
    assert out == ["ROLL_LIMIT_DEG", "65", "RTL_AUTOLAND", "0"]
    assert cli.main(["params", "--connect", sitl.url, "NO_SUCH_PARAM"]) == 2
    assert "no parameter NO_SUCH_PARAM" in capsys.readouterr().err
    code = cli.main(["check", str(path), "--connect", sitl.url, "--position-timeout-s", "120"])
    out = capsys.readouterr().out
    assert code in (0, 4), out
    assert "vehicle parameters: AIRSPEED_CRUISE 22 m/s" in out
    assert "on the start cell's centre" in out
    assert "RTL_AUTOLAND is 0" in out
    assert "vehicle pre-arm checks:" in out


def test_a_copter_off_the_start_cell_is_refused_before_arming_and_flies_clear_from_where_it_stands(
        sitl_factory, capsys):
    path = MISSIONS / "classic_g20.yaml"
    sitl = sitl_factory(home=_home(path, east_m=25.0))
    code, out = _fly(path, sitl.url, capsys)
    assert code == 4, out
    assert "the vehicle stands 25.0 m E of the start cell [0, 0]'s centre" in out, out
    assert "--from-vehicle" in out and "uploaded" not in out and "Arming motors" not in out
    code = cli.main(["check", str(path), "--connect", sitl.url, "--from-vehicle"])
    out = capsys.readouterr().out
    # Just booted, SITL may still fail a PreArm check of its own ("Gyros inconsistent"): check says so.
    assert code == 0 or (code == 4 and "vehicle pre-arm checks: failing: PreArm: " in out), out
    assert "re-planned for this vehicle: from the cell it stands in" in out
    assert "vehicle parameters: WP_SPD 10 m/s" in out
    code, out = _fly(path, sitl.url, capsys, "--from-vehicle")
    assert code == 0, out
    assert "the flown track stayed out of every obstacle cell" in out, out


def test_params_on_arducopter(sitl, capsys):
    assert cli.main(["params", "--connect", sitl.url, "WP_SPD", "WP_RADIUS_M", "RTL_ALT_M"]) == 0
    assert capsys.readouterr().out.split() == ["WP_SPD", "10", "WP_RADIUS_M", "2", "RTL_ALT_M", "15"]
    assert cli.main(["params", "--connect", sitl.url]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) > 1000 and any(line.startswith("WP_SPD ") for line in lines)
