"""The planners, all behind one signature:

    planner(grid, start, goal, rules, params, rng) -> PlanResult

``plan(name, ...)`` picks one by name: bcaca (the default colony), bcaca-guided
(the colony the exact cost-to-go guides), bcaca-paper, aca, exact.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from bcaca_mav.grid import Cell, GridMap
from bcaca_mav.planning.moves import MoveRules
from bcaca_mav.planning.result import PlanResult

Planner = Callable[[GridMap, Cell, Cell, MoveRules, object, np.random.Generator], PlanResult]


def planners() -> dict[str, Planner]:
    from bcaca_mav.planning.aca import plan_aca
    from bcaca_mav.planning.bcaca import plan_bcaca_guided, plan_bcaca_paper
    from bcaca_mav.planning.colony import plan_bcaca
    from bcaca_mav.planning.exact import plan_exact

    return {"bcaca": plan_bcaca, "bcaca-guided": plan_bcaca_guided, "bcaca-paper": plan_bcaca_paper,
            "aca": plan_aca, "exact": plan_exact}


def plan(name: str, grid: GridMap, start: Cell, goal: Cell, rules: MoveRules,
         params: object, rng: np.random.Generator) -> PlanResult:
    return planners()[name](grid, start, goal, rules, params, rng)


__all__ = ["MoveRules", "PlanResult", "plan", "planners"]
