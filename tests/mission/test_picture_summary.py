"""PNG pictures and the readable summary behind `bcaca-mav show`."""

from __future__ import annotations

import math
import sys
from dataclasses import replace

import pytest

from bcaca_mav.errors import ConfigError, FormatError
from bcaca_mav.mission.build import build_mission
from bcaca_mav.mission.formats.plan import write_plan
from bcaca_mav.mission.formats.wpl import write_wpl
from bcaca_mav.mission.picture import convergence_path, draw_plan
from bcaca_mav.mission.summary import format_summary, read_mission_file, summarize
from bcaca_mav.planning.result import PlanResult

from .support import bundled

PNG = b"\x89PNG\r\n\x1a\n"


def test_draw_plan_writes_the_map_and_the_convergence_figures(tmp_path):
    config, result = bundled("paper_concave")
    mission = build_mission(config, result)
    colony = PlanResult(planner="bcaca", success=True, path=result.path, length_cells=result.length_cells,
                        turns=result.turns, max_turn_deg=result.max_turn_deg, ants_per_round=5,
                        ants_lost_per_round=(3, 1, 0), best_length_per_round=(math.inf, 40.0, 35.5))
    out = draw_plan(tmp_path / "plan.png", config.grid, colony, mission)
    assert out == [tmp_path / "plan.png", tmp_path / "plan-convergence.png"]
    for path in out:
        assert path.read_bytes()[:8] == PNG and path.stat().st_size > 5000
    assert convergence_path("a/b.png").as_posix() == "a/b-convergence.png"


def test_draw_plan_without_a_path_or_rounds(tmp_path):
    config, _ = bundled("paper_concave")
    failed = PlanResult(planner="exact", success=False, path=(), length_cells=math.inf, turns=0, max_turn_deg=0)
    out = draw_plan(tmp_path / "none.png", config.grid, failed, start=config.start, goal=config.goal)
    assert all(p.read_bytes()[:8] == PNG for p in out)


def test_without_matplotlib_the_error_says_how_to_get_it(tmp_path, monkeypatch):
    config, result = bundled("paper_concave")
    monkeypatch.setitem(sys.modules, "matplotlib.figure", None)
    with pytest.raises(ConfigError, match=r"needs matplotlib: pip install 'bcaca-mav\[plot\]'"):
        draw_plan(tmp_path / "x.png", config.grid, result)


def test_summary_of_a_plan_file(tmp_path):
    config, result = bundled("paper_concave", end_action="RTL")
    mission = build_mission(replace(config, any_angle=False), result, fence=True)  # legs along the grid path
    write_plan(mission, tmp_path / "m.plan")
    summary = summarize(read_mission_file(tmp_path / "m.plan"))
    # Legs: takeoff point -> each waypoint, then home after RTL; 10 m cells.
    cells = [leg.length_m / 10.0 for leg in summary.legs]
    assert sum(cells[:-1]) == pytest.approx(result.length_cells, abs=5e-3)  # ints round to ~1 cm
    assert summary.legs[-1].to_seq is None  # RTL flies home
    assert summary.max_turn_deg == pytest.approx(result.max_turn_deg, abs=0.2)
    assert summary.flight_time_s == pytest.approx(summary.total_length_m / 10.0)
    assert (summary.fence_polygons, summary.fence_circles) == (4, 0)
    text = format_summary(summary, "m.plan")
    assert text.splitlines()[0] == ("m.plan: ArduPilot mission, 7 items (item 0 is home); "
                                    "fence: 4 polygons (20 items); rally points: 1")
    for fragment in ("NAV_TAKEOFF", "DO_CHANGE_SPEED", "NAV_RETURN_TO_LAUNCH", "legs:", "turns:",
                     "total length:", "estimated flight time:", "back home after RTL"):
        assert fragment in text


def test_summary_without_speed_or_legs():
    config, result = bundled("paper_concave", cruise_speed_m_s=None, end_action="LAND", firmware="px4")
    summary = summarize(build_mission(config, result))
    assert summary.flight_time_s is None
    assert "unknown (the mission sets no speed)" in format_summary(summary)
    assert all(leg.to_seq is not None for leg in summary.legs)


def test_read_mission_file_by_suffix(tmp_path):
    config, result = bundled("paper_concave")
    mission = build_mission(config, result)
    write_wpl(mission, tmp_path / "m.waypoints")
    assert read_mission_file(tmp_path / "m.waypoints") == mission
    with pytest.raises(FormatError, match=r"m.kml: unknown mission file type '.kml'; expected one of .plan"):
        read_mission_file(tmp_path / "m.kml")


def test_summary_of_a_mission_that_stays_put():
    from bcaca_mav.config import VehicleConfig

    from .support import rows_config
    from .test_build import result_of

    config = rows_config(["...."], (0, 1), (0, 1), vehicle=VehicleConfig(end_action="LAND"))
    summary = summarize(build_mission(config, result_of([(0, 1)])))
    assert (summary.legs, summary.total_length_m, summary.flight_time_s) == ((), 0.0, 0.0)
    assert format_summary(summary).endswith("estimated flight time: 0 s (no horizontal legs)")
