"""`bcaca-mav export` and `bcaca-mav show`: files, golden output, one-line errors.

Golden files (tests/data/golden) hold the bundled paper_concave mission planned
with the exact planner, geofence included. The test regenerates and compares
them byte for byte; after an intended change, rewrite them with
``BCACA_UPDATE_GOLDEN=1 pytest tests/mission/test_cli_export_show.py``.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest

from bcaca_mav import cli
from bcaca_mav.cli import main
from bcaca_mav.mission.formats.plan import read_plan
from bcaca_mav.mission.formats.wpl import read_wpl

from .support import MISSIONS

GOLDEN = Path(__file__).resolve().parents[1] / "data" / "golden"
MISSION = str(MISSIONS / "paper_concave.yaml")
GOLDEN_FILES = {
    "plan": ["paper_concave.plan"],
    "waypoints": ["paper_concave.waypoints", "paper_concave.fence.waypoints", "paper_concave.rally.waypoints"],
    "geojson": ["paper_concave.geojson"],
}


def run(capsys, *argv) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("fmt", sorted(GOLDEN_FILES))
def test_export_matches_the_golden_files(fmt, tmp_path, capsys):
    suffix = {"plan": ".plan", "waypoints": ".waypoints", "geojson": ".geojson"}[fmt]
    code, out, err = run(capsys, "export", MISSION, "--format", fmt, "-o", str(tmp_path / f"paper_concave{suffix}"),
                         "--planner", "exact", "--fence")
    assert (code, err) == (0, "")
    names = GOLDEN_FILES[fmt]
    assert out.splitlines() == [f"wrote {tmp_path / n}" for n in names] + [cli.OFFLINE_NOTE]
    for name in names:
        if os.environ.get("BCACA_UPDATE_GOLDEN"):
            GOLDEN.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(tmp_path / name, GOLDEN / name)
        assert (tmp_path / name).read_text() == (GOLDEN / name).read_text(), f"{name} differs from its golden file"


def test_golden_files_read_back_the_same_mission():
    plan = read_plan(GOLDEN / "paper_concave.plan")
    wpl = read_wpl(GOLDEN / "paper_concave.waypoints", fence=GOLDEN / "paper_concave.fence.waypoints",
                   rally=GOLDEN / "paper_concave.rally.waypoints")
    assert plan == wpl


def test_export_png_from_the_suffix(tmp_path, capsys):
    code, out, _ = run(capsys, "export", MISSION, "-o", str(tmp_path / "p.png"), "--planner", "exact")
    assert code == 0 and out.splitlines() == [f"wrote {tmp_path / 'p.png'}", f"wrote {tmp_path / 'p-convergence.png'}",
                                              cli.OFFLINE_NOTE]


def test_show_prints_items_legs_turns_length_and_time(capsys):
    for name in ("paper_concave.plan", "paper_concave.waypoints"):
        code, out, err = run(capsys, "show", str(GOLDEN / name))
        assert (code, err) == (0, "")
        lines = out.splitlines()
        assert lines[0].startswith(f"{GOLDEN / name}: ArduPilot mission, 7 items (item 0 is home); "
                                   "fence: 4 polygons (20 items); rally points: 1")
        assert "legs:" in lines and any(line.startswith("turns: ") for line in lines)
        assert lines[-2].startswith("total length: ") and lines[-1].startswith("estimated flight time: ")


def _one_line_error(capsys, argv, message):
    code, out, err = run(capsys, *argv)
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith("bcaca-mav: ") and message in err, err


@pytest.mark.parametrize("text, message", [
    ("{not json", ":1: not valid JSON"),
    (json.dumps({"fileType": "Mission", "version": 1}), "fileType must be 'Plan'"),
    (json.dumps({"fileType": "Plan", "version": 3}), "version must be 1, got 3"),
], ids=["malformed", "file type", "version"])
def test_show_bad_plan_files(text, message, tmp_path, capsys):
    path = tmp_path / "bad.plan"
    path.write_text(text)
    _one_line_error(capsys, ["show", str(path)], f"{path}{message}" if message.startswith(":") else message)


HOME = "0\t0\t0\t16\t0\t0\t0\t0\t-35.0\t149.0\t584.0\t1\n"


@pytest.mark.parametrize("line, message", [
    ("1\t0\t3\t16\t0\t0\t0\t0\t-35.0\t149.0\t30.0\n", ":3: expected 12 tab-separated fields"),
    ("1\t0\t3\t16\t0\t0\t0\t0\tnorth\t149.0\t30.0\t1\n", ":3: field LAT must be a number, got 'north'"),
    ("1\t0\t3\t16\t0\t0\t0\t0\t-95.0\t149.0\t30.0\t1\n", ":3: field LAT must be a number in [-90, 90]"),
    ("1\t0\t3\t16\t0\t0\t0\t0\t-35.0\t149.0\tNaN\t1\n", ":3: field ALT must be a number >= 0"),
    ("1\t0\t3\t16\t0\t0\t0\t0\t-35.0\t149.0\t-1\t1\n", ":3: field ALT must be a number >= 0"),
], ids=["few fields", "not a number", "latitude", "nan altitude", "negative altitude"])
def test_show_bad_waypoints_files(line, message, tmp_path, capsys):
    path = tmp_path / "bad.waypoints"
    path.write_text("QGC WPL 110\n" + HOME + line)
    _one_line_error(capsys, ["show", str(path)], f"{path}{message}")


def _mission_without(tmp_path, section: str, extra: str = "") -> str:
    lines = Path(MISSION).read_text().splitlines()
    out, skipping = [], False
    for line in lines:
        if line.startswith(f"{section}:"):
            skipping = True
            continue
        if skipping and line.startswith("  "):
            continue
        skipping = False
        out.append(line)
    path = tmp_path / "m.yaml"
    path.write_text("\n".join(out).replace("maps/", str(MISSIONS / "maps") + "/") + "\n" + extra)
    return str(path)


def test_export_without_geo_section(tmp_path, capsys):
    mission = _mission_without(tmp_path, "geo")
    _one_line_error(capsys, ["export", mission, "-o", str(tmp_path / "m.plan"), "--planner", "exact"],
                    f"{mission}: geo is missing")


def test_export_refuses_a_path_that_breaks_the_vehicle_turn_limit(tmp_path, capsys):
    mission = _mission_without(tmp_path, "vehicle", "vehicle: {max_turn_deg: 30}\n")
    _one_line_error(capsys, ["export", mission, "-o", str(tmp_path / "m.plan"), "--planner", "exact"],
                    "turns 45.0 degrees, more than the vehicle's limit of 30 (vehicle.max_turn_deg)")
    assert not (tmp_path / "m.plan").exists()


def test_export_needs_a_known_format(tmp_path, capsys):
    _one_line_error(capsys, ["export", MISSION, "-o", str(tmp_path / "m.kml")], "cannot tell the format")
