"""Planner parameters: one frozen dataclass per planner, defaults from the paper."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PaperSetting:
    """What every Bayesian cellular colony shares. Defaults: the paper's
    simulation (10 rounds of 30 ants, r = 0.05, RR = 3, 80-degree sector
    half-angle, alphas 1/3, Q = m). d0_cells: the safety distance D0 of eq. 8.
    q: pheromone deposit Q; None means m (ants per round), as the paper sets.
    local_search: post-process the ants' best path (each colony says how).
    max_moves: an ant's move budget, fixed; None gives the paper's 1000, or 5 moves
    per cell of the map's longer side where that is more (a path across a 1024 x
    1024 map needs well over 1000 moves, and every ant would be lost), and the
    default colony (colony.py) a budget from there that follows what it learns
    (move_budget_of).
    """

    ants: int = 30
    rounds: int = 10
    r: float = 0.05
    rr: float = 3.0
    half_angle_deg: float = 80.0
    alphas: tuple[float, float, float] = (1 / 3, 1 / 3, 1 / 3)
    d0_cells: float = 2.0
    q: float | None = None
    max_moves: int | None = None
    local_search: bool = True


PAPER_MAX_MOVES = 1000
MOVES_PER_SIDE_CELL = 5


def move_budget(params: PaperSetting, shape: tuple[int, int]) -> int:
    """An ant's move budget on a map of ``shape`` (see PaperSetting.max_moves),
    for the colonies of bcaca.py."""
    if params.max_moves is not None:
        return params.max_moves
    return max(PAPER_MAX_MOVES, MOVES_PER_SIDE_CELL * max(shape))


#: The default colony's budget (colony.py), where max_moves is not given: once
#: an ant has arrived, this many moves per cell of the best length found (or
#: move_budget's, where more) ...
MOVES_PER_BEST_CELL = 3.0
#: ... plus this many for each state the ant is the first to set an estimate
#: of (a depth-first walk with turning back makes about two moves per state).
MOVES_PER_LEARNED_STATE = 4.0
#: ... up to this many moves per (cell, heading) state of the map's free cells.
MOVES_PER_STATE_CAP = 2.0


def move_budget_of(params: PaperSetting, shape: tuple[int, int], free_cells: int) -> np.ndarray:
    """float (5,): the default colony's budget as colony.budget_moves reads it:
    (max_moves or 0, the least budget, moves per best cell, moves per state the
    ant learns first or cell it raises an estimate by, the cap). With max_moves
    given, that fixed budget; else a budget that grows with what the colony has
    learned, never below move_budget's, up to MOVES_PER_STATE_CAP moves per
    (cell, heading) state of the free cells: a route has at most one move per state."""
    if params.max_moves is not None:
        return np.array([float(params.max_moves), 0.0, 0.0, 0.0, float(params.max_moves)])
    base = float(move_budget(params, shape))
    cap = max(base, MOVES_PER_STATE_CAP * 9.0 * free_cells)
    return np.array([0.0, base, MOVES_PER_BEST_CELL, MOVES_PER_LEARNED_STATE, cap])


@dataclass(frozen=True)
class BcacaParams(PaperSetting):
    """The paper's colony (bcaca.py). mode "paper" runs DESIGN's transcription
    literally; "guided" the colony that the exact cost-to-go guides."""

    mode: str = "guided"


@dataclass(frozen=True)
class AcaParams:
    """Traditional ACA (Dorigo's Ant System on the grid): transition
    probability ~ tau^alpha * (1/d)^beta, evaporation rho, deposit Q/L.
    tabu: ants never re-enter a cell they visited (the usual grid code);
    with tabu an ant with no candidate left is lost."""

    ants: int = 30
    rounds: int = 10
    alpha: float = 1.0
    beta: float = 7.0
    rho: float = 0.3
    q: float = 1.0
    max_moves: int = 1000
    tabu: bool = True


@dataclass(frozen=True)
class ExactParams:
    """The exact planner takes no parameters."""


@dataclass(frozen=True)
class ColonyParams(PaperSetting):
    """The default BCACA (colony.py): the paper's ants, with nothing but what
    the paper gives them, in the paper's setting (PaperSetting).

    Each switch below is one change to the paper's colony (all but ``sample``
    on by default), measured on and off in bench/planners.py --ablation:

    learn: ants raise a shared estimate of the distance still to go at the
    cell they stand on, from their Moore neighbourhood (LRTA*'s rule), where
    the straight line to the goal promised too little.
    dead_ends: a (cell, heading) with no live move is marked dead for the colony.
    backtrack: an ant at a dead end turns back along its own track instead of dying.
    sample: draw the move from the posterior; off (the default): the paper's
    argmax (eq. 12), which the ablation measured better once the ants learn.
    pheromone_bounds: max-min bounds on tau (off: evaporation and deposit only).
    loop_erasure: an ant that comes back to a (cell, heading) of its own path
    drops the loop from its path.
    local_search: the final path takes shortcuts between cells of the ants'
    own best paths (line of sight over free cells, under the move rules).
    expendable_cells: without a turn limit, an ant that stands on a cell its
    Moore neighbourhood shows the colony can do without (expendable.py) marks
    it, and no ant enters it again.
    goal_temperature_cells: width of the goal term, in cells of detour.
    """

    learn: bool = True
    dead_ends: bool = True
    backtrack: bool = True
    sample: bool = False
    pheromone_bounds: bool = True
    loop_erasure: bool = True
    expendable_cells: bool = True
    goal_temperature_cells: float = 1 / 6
