"""Shared by the planning tests: which planners exist, small parameters that
keep them fast, the data files, and failure messages that show the map."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

from bcaca_mav.config import default_params
from bcaca_mav.grid import Cell, GridMap
from bcaca_mav.planning.result import PlanResult

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "tests" / "data" / "maps"
MISSIONS = sorted((REPO / "missions").glob("*.yaml"))
BUNDLED_MAPS = REPO / "missions" / "maps"

# Every planner the package must have. A planner whose module is missing or
# fails to import fails the tests (it is never skipped).
PLANNER_NAMES = sorted(("bcaca", "bcaca-guided", "bcaca-paper", "aca", "exact"))

def available_planners() -> dict:
    """bcaca_mav.planning.planners(): raises when a planner module does not import."""
    from bcaca_mav.planning import planners

    return planners()



def small_params(name: str, ants: int = 6, rounds: int = 3):
    """The planner's defaults (as a mission file would give them) with a small colony."""
    params = default_params(name)
    if hasattr(params, "ants"):
        params = dataclasses.replace(params, ants=ants, rounds=rounds)
    return params


def picture(grid: GridMap, start: Cell, goal: Cell, result: PlanResult | None = None, path=None) -> str:
    """The map with the path (if any) for an assertion message."""
    cells = tuple(path) if path is not None else (result.path if result is not None else ())
    head = ""
    if result is not None:
        head = f"{result.planner}: success={result.success} length={result.length_cells:.4f} lost={result.ants_lost_per_round}\n"
    return f"\n{head}{start} -> {goal}\n{grid.to_ascii(cells, start=start, goal=goal)}"


def without_time(result: PlanResult) -> PlanResult:
    """The result with wall time zeroed: what must repeat for one seed."""
    return dataclasses.replace(result, time_s=0.0)


def read_scen(path: Path) -> list[tuple[Cell, Cell, float]]:
    """Moving AI .scen rows as ((row, col) start, (row, col) goal, optimal length);
    the file's x is the column and y the row."""
    lines = path.read_text().splitlines()
    assert lines[0].strip().startswith("version"), f"{path}: no version line"
    out = []
    for line in lines[1:]:
        if not line.strip():
            continue
        f = line.split("\t")
        sx, sy, gx, gy = (int(v) for v in f[4:8])
        out.append(((sy, sx), (gy, gx), float(f[8])))
    return out


def assert_record_consistent(result: PlanResult, shown: str) -> None:
    """A colony's per-round record: lost ants within the round's ants, the
    best-so-far curve never rising, finite at the end exactly when it succeeded."""
    lost, curve = result.ants_lost_per_round, result.best_length_per_round
    assert len(curve) == len(lost), shown
    assert all(0 <= n <= result.ants_per_round for n in lost), shown
    assert all(b <= a for a, b in zip(curve, curve[1:])), shown
    assert math.isfinite(curve[-1]) == result.success, shown
    if result.success:
        assert result.length_cells <= result.colony_best_length_cells + 1e-9, shown


def room_rules(draw, st, base: dict) -> dict:
    """Random flyability rules (moves.MoveRules' room fields) drawn with the
    hypothesis ``draw`` and strategies ``st``, added to ``base``: small enough
    that a 6..12-cell map often still has a path, and now and then none."""
    if not draw(st.booleans()):
        return base
    rooms = sorted(draw(st.lists(st.floats(0.0, 2.5), min_size=4, max_size=4)))
    if draw(st.booleans()):
        rooms[3] = math.inf  # no U-turn at all, as for a plane
    headings = draw(st.one_of(st.none(), st.frozensets(st.integers(0, 7), min_size=1)))
    return {**base, "turn_room_cells": tuple(rooms), "start_room_cells": draw(st.sampled_from([0.0, 0.0, 1.0, 2.5])),
            "goal_room_cells": draw(st.sampled_from([0.0, 0.0, 1.5, 3.0])), "goal_headings": headings,
            "clearance_cells": draw(st.sampled_from([0.0, 0.0, 0.3]))}
