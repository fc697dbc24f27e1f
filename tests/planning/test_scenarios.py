"""Data-driven: every bundled mission, every planner, with the planner's
default parameters (the paper's 10 rounds of 30 ants)."""

from __future__ import annotations

import numpy as np
import pytest

from bcaca_mav.config import default_params, load_mission
from bcaca_mav.grid import from_rows
from bcaca_mav.planning import plan
from bcaca_mav.planning.exact import plan_exact
from bcaca_mav.planning.moves import MoveRules, path_violation

from .support import (
    MISSIONS,
    PLANNER_NAMES,
    assert_record_consistent,
    available_planners,
    picture,
    small_params,
    without_time,
)

# The baseline and the paper's literal mode lose ants by design (that is the
# paper's point); the default BCACA, the guided one and exact must always arrive.
MAY_FAIL = {"aca", "bcaca-paper"}
# Their ants walk under the turn limit only: under room rules (plane missions)
# their path may be refused, never returned.
ROOM_BLIND = {"bcaca-guided"}


def test_every_planner_is_registered():
    # A planner that is missing from the registry (or whose module does not
    # import) fails here instead of silently dropping out of every test.
    assert sorted(available_planners()) == PLANNER_NAMES == sorted(
        ["bcaca", "bcaca-guided", "bcaca-paper", "aca", "exact"])


def test_the_bundled_missions_are_there():
    assert [p.stem for p in MISSIONS] == ["classic_g20", "geojson_zones", "geotiff_dsm", "paper_concave",
                                          "paper_same_side", "plane_field", "plane_lake", "plane_ridge", "turnpenalty_g20"]


@pytest.mark.parametrize("name", PLANNER_NAMES)
@pytest.mark.parametrize("mission", MISSIONS, ids=[p.stem for p in MISSIONS])
def test_mission(mission, name):
    cfg = load_mission(mission)
    grid, start, goal, rules = cfg.grid, cfg.start, cfg.goal, cfg.rules
    exact = plan_exact(grid, start, goal, rules)
    result = available_planners()[name](grid, start, goal, rules, default_params(name),
                                        np.random.default_rng(cfg.seed))
    shown = picture(grid, start, goal, result) + f"\nexact {exact.length_cells:.4f}"
    if name not in MAY_FAIL and not (name in ROOM_BLIND and rules.needs_room):
        assert result.success, shown
    if not result.success and rules.needs_room and name in ROOM_BLIND:
        assert "violation" in result.extra, shown  # refused, saying why
    if result.success:
        assert path_violation(grid, result.path, rules) is None, shown
        assert result.length_cells >= exact.length_cells - 1e-9, shown
    if result.ants_lost_per_round:
        assert_record_consistent(result, shown)


@pytest.mark.parametrize("name", PLANNER_NAMES)
def test_mission_seed_repeats(name):
    cfg = load_mission(MISSIONS[0])
    runs = [available_planners()[name](cfg.grid, cfg.start, cfg.goal, cfg.rules,
                                       default_params(name), np.random.default_rng(7))
            for _ in range(2)]
    assert without_time(runs[0]) == without_time(runs[1])


@pytest.mark.parametrize("name", PLANNER_NAMES)
def test_registry_name_picks_the_planner(name):
    # Without params, the name alone must choose the planner (bcaca-paper once
    # ran the default mode in the tests' own registry).
    cfg = load_mission(MISSIONS[0])
    result = plan(name, cfg.grid, cfg.start, cfg.goal, cfg.rules, None, np.random.default_rng(0))
    assert result.planner == name


@pytest.mark.parametrize("name", ["bcaca", "bcaca-guided"])
def test_bcaca_on_a_long_open_strip(name):
    # A cost-to-go above ~355 cells once overflowed the guided goal term's exp
    # and lost every ant (inf * 0 = nan in the likelihoods).
    grid = from_rows(["." * 360] * 2)
    rules = MoveRules(max_turn_deg=90)
    result = available_planners()[name](grid, (0, 0), (0, 359), rules,
                                        small_params(name, ants=4, rounds=2),
                                        np.random.default_rng(0))
    assert result.success and result.length_cells == pytest.approx(359.0), \
        picture(grid, (0, 0), (0, 359), result)


@pytest.mark.parametrize("stem", ["plane_ridge", "plane_lake"])
def test_the_plane_missions_plan_with_the_default_colony(stem):
    cfg = load_mission(next(p for p in MISSIONS if p.stem == stem))
    assert cfg.rules.needs_room
    exact = plan_exact(cfg.grid, cfg.start, cfg.goal, cfg.rules)
    for seed in range(3):
        result = plan("bcaca", cfg.grid, cfg.start, cfg.goal, cfg.rules, default_params("bcaca"),
                      np.random.default_rng(seed))
        shown = picture(cfg.grid, cfg.start, cfg.goal, result) + f"\nexact {exact.length_cells:.4f}"
        assert result.success, shown
        assert path_violation(cfg.grid, result.path, cfg.rules) is None, shown
        assert result.length_cells <= 1.10 * exact.length_cells, shown
