"""`fly-batch --connect` against ArduCopter SITL: a fleet of one on a SITL link.

A SITL instance is one vehicle (one SYSID_THISMAV) on its own ports; several behind
one link would need a router (MAVProxy's --out), which is not ours to build. What
must hold is that fly-batch flies a fleet of one on a single SITL as fly does, and
that a fleet larger than the vehicles on the link is refused before any upload.
The read-back is off (--no-verify) for the reason tests/sitl/test_sitl_fly.py gives.
"""

# Slow by nature, 10-25 s a test: ArduPilot SITL boots, settles its EKF and flies in
# its own time (SPEEDUP 10); the simulator-only tests cover the same ground in seconds.

from __future__ import annotations

import json
from pathlib import Path

from bcaca_mav import cli
from bcaca_mav.config import load_fleet
from bcaca_mav.workflow import build_from_config

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


def _fleet(tmp_path: Path, names: list[str]) -> Path:
    path = tmp_path / "fleet.yaml"
    path.write_text(json.dumps({"base": str(MISSIONS / "classic_g20.yaml"), "missions": [{"name": n} for n in names]}))
    return path


def _sitl_at_home(path: Path, sitl_factory, monkeypatch):
    _, mission = build_from_config(load_fleet(path)[0].config)
    lat, lon, alt = mission.home
    monkeypatch.setenv("SITL_HOME", f"{lat:.7f},{lon:.7f},{alt:g},0")
    return sitl_factory(speedup=10)


def test_a_fleet_of_one_flies_on_a_single_sitl(tmp_path, sitl_factory, monkeypatch, capsys):
    # About 17 s: a SITL boot and a whole flight at SPEEDUP 10.
    path = _fleet(tmp_path, ["solo"])
    sitl = _sitl_at_home(path, sitl_factory, monkeypatch)
    code = cli.main(
        [
            "fly-batch",
            str(path),
            "--connect",
            sitl.url,
            "--no-verify",
            "--workers",
            "1",
            "--arm-timeout-s",
            "120",
            "--flight-timeout-s",
            "400",
            "--heartbeat-timeout-s",
            "30",
        ]
    )
    out, err = capsys.readouterr()
    assert code == 0, out + err
    assert "solo (system 1): uploaded" in out
    line = [line for line in out.splitlines() if line.startswith("solo (system 1): ")][-1]  # the report, after progress
    assert line.startswith("solo (system 1): ok: mission completed; landed;") and "track clear of obstacles" in line, out
    assert "1 of 1 vehicles flew their mission to the end" in out


def test_a_fleet_of_two_on_a_single_sitl_is_refused_before_any_upload(tmp_path, sitl_factory, capsys):
    sitl = sitl_factory(speedup=10)
    # The whole heartbeat timeout is waited for the second vehicle that never comes: 10 s,
    # enough for SITL's first HEARTBEAT once its SERIAL0 listens (about 1 s here).
    code = cli.main(
        ["fly-batch", str(_fleet(tmp_path, ["a", "b"])), "--connect", sitl.url, "--workers", "1", "--heartbeat-timeout-s", "10"]
    )
    out, err = capsys.readouterr()
    assert code == 4
    assert "the fleet has 2 missions and 1 vehicles answered (systems 1)" in err and "no vehicle for b" in err
    assert "uploaded" not in out
