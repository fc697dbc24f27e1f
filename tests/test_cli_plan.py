"""`bcaca-mav plan`: output, exit codes, one-line errors."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from bcaca_mav.cli import main

REPO = Path(__file__).resolve().parents[1]
MISSION = str(REPO / "missions" / "classic_g20.yaml")
MAP = str(REPO / "missions" / "maps" / "classic_g20.map")


def test_plan_mission_text(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plan", MISSION, "--seed", "2"]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") > 20 and "S" in out and "G" in out and "*" in out
    assert "length:" in out and "ants lost: 0 of 300" in out


def test_plan_json_has_the_promised_keys(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plan", MISSION, "--planner", "exact", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    for key in ("planner", "success", "path", "length_cells", "turns", "max_turn_deg",
                "ants_lost_per_round", "best_length_per_round", "time_s"):
        assert key in data
    assert data["planner"] == "exact" and data["success"] is True
    assert data["path"][0] == [0, 0] and data["path"][-1] == [19, 19]
    assert data["length_cells"] == pytest.approx(37.8995, abs=1e-4)


def test_plan_direct_form(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["plan", "--map", MAP, "--start", "0,0", "--goal", "19,19", "--max-turn-deg", "45",
                 "--planner", "exact", "--json"])
    assert code == 0
    assert json.loads(capsys.readouterr().out)["length_cells"] == pytest.approx(39.5563, abs=1e-4)


def test_no_path_exits_3(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "walled.yaml"
    path.write_text('map: {rows: ["..#..", "..#..", "..#.."]}\nstart: [0, 0]\ngoal: [0, 4]\n')
    assert main(["plan", str(path)]) == 3
    err = capsys.readouterr().err
    assert "no path" in err and err.count("\n") == 1


@pytest.mark.parametrize("argv,expected", [
    (["plan"], "give a mission file"),
    (["plan", "missing.yaml"], "missing.yaml: no such file"),
    (["plan", "--map", MAP, "--start", "0,0"], "--map needs --start ROW,COL and --goal ROW,COL"),
    (["plan", "--map", MAP, "--start", "a,b", "--goal", "19,19"], "--start: 'a,b' is not a cell"),
    (["plan", "--map", MAP, "--start", "0,0", "--goal", "40,40"], "--goal [40, 40] is outside the map"),
    (["plan", "--map", MAP, "--start", "0,6", "--goal", "19,19"], "--start [0, 6] is on an obstacle"),
    (["plan", MISSION, "--max-turn-deg", "30"], "--max-turn-deg must be a multiple of 45"),
    (["plan", MISSION, "--planner", "astar"], "invalid choice: 'astar'"),
    (["plan", MISSION, "--seed", "-1"], "must be a whole number >= 0"),
    (["plan", "--bogus"], "unrecognized arguments: --bogus"),
])
def test_bad_arguments_one_line_exit_2(argv: list[str], expected: str,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert expected in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_console_entry_point_runs_without_traceback(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("start: [0, 0]\n")
    proc = subprocess.run([sys.executable, "-m", "bcaca_mav", "plan", str(bad)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.strip() == f"bcaca-mav: {bad}: map is missing"


def test_ants_lost_are_told_only_for_a_planner_with_ants():
    from bcaca_mav.planning.result import PlanResult

    exact = PlanResult(planner="exact", success=True, path=((0, 0),), length_cells=0.0, turns=0, max_turn_deg=0)
    colony = PlanResult(
        planner="bcaca", success=True, path=((0, 0),), length_cells=0.0, turns=0, max_turn_deg=0,
        ants_lost_per_round=(2, 1, 0), ants_per_round=30,
    )
    assert exact.ants_lost_note == ""  # not "(0 of 0 ants lost)"
    assert colony.ants_lost_note == " (3 of 90 ants lost)"
