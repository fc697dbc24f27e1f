"""The planners, all behind one signature:

    planner(grid, start, goal, rules, params, rng) -> PlanResult

``plan(name, ...)`` picks one by name: bcaca (the default colony), bcaca-guided
(the colony the exact cost-to-go guides), bcaca-paper, aca, exact.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

import numpy as np

from bcaca_mav.grid import Cell, GridMap
from bcaca_mav.planning.moves import MoveRules
from bcaca_mav.planning.result import PlanResult

Planner = Callable[[GridMap, Cell, Cell, MoveRules, object, np.random.Generator], PlanResult]


#: name -> (module, function): each planner is imported when it is asked for,
#: so that a plan loads the code (and the compiled kernels) of its planner only.
_ENTRY_POINTS = {
    "bcaca": ("bcaca_mav.planning.colony", "plan_bcaca"),
    "bcaca-guided": ("bcaca_mav.planning.bcaca", "plan_bcaca_guided"),
    "bcaca-paper": ("bcaca_mav.planning.bcaca", "plan_bcaca_paper"),
    "aca": ("bcaca_mav.planning.aca", "plan_aca"),
    "exact": ("bcaca_mav.planning.exact", "plan_exact"),
}


def planner(name: str) -> Planner:
    """The planner of that name (KeyError for an unknown one), imported on demand."""
    module, function = _ENTRY_POINTS[name]
    return getattr(importlib.import_module(module), function)


def planners() -> dict[str, Planner]:
    return {name: planner(name) for name in _ENTRY_POINTS}


def plan(name: str, grid: GridMap, start: Cell, goal: Cell, rules: MoveRules,
         params: object, rng: np.random.Generator) -> PlanResult:
    return planner(name)(grid, start, goal, rules, params, rng)


__all__ = ["MoveRules", "PlanResult", "plan", "planner", "planners"]
