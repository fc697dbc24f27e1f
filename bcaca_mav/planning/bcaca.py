"""Bayesian cellular ant colony algorithm (BCACA): the paper's algorithm as
written (planner ``bcaca-paper``) and the oracle-guided colony (``bcaca-guided``).

After "Cellular Ant Colony Algorithm Using Bayesian Posterior Probability for
UAV Path Planning" (the paper in the project's seed material), written out in
DESIGN.md. Per move of an ant at cell n with heading h:

1. candidates: free Moore neighbours W_i within the turn limit of h;
2. prior P(W_i) = tau(W_i) / sum tau                                  (eq. 4)
3. sector of W_i: cells within RR of W_i, at most 80 deg off the move   (eq. 5)
4. f1 goal attraction, f2 obstacle count, f3 obstacle distance        (eqs. 6-8)
   f = a1 f1 + a2 f2 + a3 f3                                           (eq. 9)
5. likelihood P(n | W_i) = f(W_i) / sum f                             (eq. 10)
6. posterior P(W_i | n) ~ P(W_i) P(n | W_i)                           (eq. 11)
7. decision: argmax of the posterior                                  (eq. 12)
8. after each round, along the round's best path:
   tau = (1 - r) tau + r Q / d, Q = m                                 (eqs. 13-14)

Mode "paper" does exactly that. Mode "guided" keeps the structure (sector
prediction, obstacle terms, pheromone prior, Bayesian posterior, pheromone
update) but hands the ants an oracle: the exact cost-to-go of every
(cell, heading) state under the move rules (exact.py), computed over the
whole map before any ant walks. Dead-end pruning and the goal term come from
it, and the ants' best path goes through an exact corridor search. A greedy
walk downhill on that cost-to-go is already an optimal path, so this colony
measures the oracle more than the ants; it is kept as a reference for what
the paper's structure does with perfect knowledge. The default planner
``bcaca`` (colony.py) uses only what the paper gives an ant. Each change of
the guided mode is marked "Guided mode:" below.

What does not depend on the ant is computed once per run: per cell and
direction for the whole map (sector obstacle counts and distances, goal
terms), per (cell, heading) state the first time an ant is in it (the
likelihood and the next state). The m ants of a round then step together,
each step one table look-up and one draw.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import replace

import numba
import numpy as np

from bcaca_mav.errors import NoPathError
from bcaca_mav.grid import Cell, GridMap
from bcaca_mav.planning.exact import cost_to_go, shortest_path
from bcaca_mav.planning.moves import (
    DIR_COL,
    DIR_ROW,
    DIRECTIONS,
    NO_HEADING,
    STEP_LENGTH,
    MoveRules,
    allowed_turns,
    check_endpoints,
    move_mask,
    path_length,
    path_turns,
    path_violation,
)
from bcaca_mav.planning.params import BcacaParams, move_budget
from bcaca_mav.planning.result import PlanResult
from bcaca_mav.planning.sector import obstacle_terms, shift_to_move

logger = logging.getLogger(__name__)

#: Guided mode: width of the goal term f1 = exp(-regret / T), in cells of
#: detour. With a1 = 1/3, f1^a1 makes a move that costs one cell more than the
#: best one ~7x less likely (exp(-2)); measured on the bundled maps, a flatter
#: term (T = 0.5) loses ants to the 1000-move limit and a steeper one explores less.
GOAL_TEMPERATURE_CELLS = 1 / 6
#: Offsets of the absorbing states after the last real state.
_ARRIVED, _BACK, _STUCK = 0, 1, 2
_DR, _DC = DIR_ROW.copy(), DIR_COL.copy()  # constants of the compiled row fill
#: Rows of per-state tables at first; doubled as ants reach more states.
_FIRST_ROWS = 1 << 12
#: Guided mode: max-min pheromone bounds, as a ratio tau_max / tau_min.
PHEROMONE_RANGE = 20.0


class _Colony:
    """One planner run's tables: candidates, likelihoods, pheromone.

    What depends on a cell and a move only (the moves the map allows, the
    obstacle terms, the goal term's parts) is computed for the whole map up
    front; what depends on the heading too (the likelihood and the next state
    of each (cell, heading) state) is filled in the first time an ant is in
    that state. Those rows are nine times the map's cells times eight moves,
    most of which no ant ever visits: filled on demand, a run's memory and
    time follow the states its ants reach."""

    def __init__(self, grid: GridMap, start: Cell, goal: Cell, rules: MoveRules,
                 params: BcacaParams, rng: np.random.Generator):
        self.grid, self.start, self.goal = grid, start, goal
        self.rules, self.params, self.rng = rules, params, rng
        self.paper = params.mode == "paper"
        rows, cols = grid.shape
        cells = rows * cols
        self.n_states = n = cells * 9
        mask = move_mask(grid, rules)
        if not self.paper:
            # Guided mode: no move back into the start cell. The paper counts
            # an ant that returns to the start as lost, and no shortest path
            # revisits it; without a turn limit sampling ants otherwise step
            # back there (1% of ants on arena.map).
            mask = mask.copy()
            for k, (dr, dc) in enumerate(DIRECTIONS):
                r0, c0 = start[0] - dr, start[1] - dc
                if 0 <= r0 < rows and 0 <= c0 < cols:
                    mask[r0, c0, k] = False
        self.turn_ok = allowed_turns(rules)

        self.ctg = None
        if not self.paper:
            # Guided mode: dead-end pruning. Under a turn limit an ant can
            # enter states (a pocket it cannot turn out of) from which the goal
            # is unreachable; the paper's ants die there. The exact cost-to-go
            # says which states those are before any ant walks.
            self.ctg = cost_to_go(grid, goal, rules, mask)
            next_ctg = shift_to_move(self.ctg[:, :, :8], np.inf)  # entered by k
            mask = mask & np.isfinite(next_ctg)
        # move_ok[cell, k]: move k may leave the cell (before the turn limit).
        self.move_ok = mask.reshape(cells, 8)

        f2, f3 = obstacle_terms(grid, params.rr, params.half_angle_deg, params.d0_cells)  # eqs. 7-8
        a1, a2, a3 = params.alphas
        if self.paper:
            rr_, cc_ = np.mgrid[0:rows, 0:cols]
            f1_cell = 1.0 / np.maximum(np.hypot(rr_ - goal[0], cc_ - goal[1]), 1e-12)  # eq. 6
            f1 = shift_to_move(np.repeat(f1_cell[:, :, None], 8, axis=2), 0.0)
            self.cell_f = (a1 * f1 + a2 * f2 + a3 * f3).reshape(cells, 8)                # eq. 9
            self.through, self.here = np.empty((0, 8)), np.empty((0, 9))
        else:
            # Guided mode: a relative goal term. 1/dist(W, End) differs by a
            # few percent between neighbours and ignores obstacles, so it
            # cannot pull an ant out of a concave pocket. The regret of a
            # move (how much longer the best path through it is than the best
            # path from here, exact under the move rules) can.
            assert self.ctg is not None
            # Dead states are no candidates anyway; finite stand-ins keep inf - inf
            # out, and regret >= 0 for every move within the turn limit, so the
            # clip only touches moves the candidates mask drops.
            self.through = (STEP_LENGTH + np.where(np.isfinite(next_ctg), next_ctg, 1e9)).reshape(cells, 8)
            self.here = np.where(np.isfinite(self.ctg), self.ctg, 0.0).reshape(cells, 9)
            # Guided mode: a weighted geometric mean instead of the sum of
            # eq. 9. With the sum, f2 and f3 are ~1 in open space, so every
            # candidate gets f >= a2 + a3 and the goal term can at most
            # change odds 1.5:1: ants random-walk. As a product each term
            # can veto a move and the obstacle terms still shape the choice.
            self.cell_f = ((f2 ** a2) * (f3 ** a3)).reshape(cells, 8)
        # The cells next to the goal and the start, and the move that enters it.
        self.toward_goal = self._toward(goal)
        self.toward_start = self._toward(start)
        # Rows per state, filled the first time an ant is in the state, stored
        # compactly in the order filled: slot[state] is the row (-1 before).
        # Rows 0-2 are the absorbing states after the real ones: arrived
        # (entered the goal), back (entered the start again: lost, as the paper
        # counts it) and stuck (no candidate left: lost).
        self.slot = np.full(n + 3, -1, dtype=np.int32)
        self.slot[n:] = np.arange(3, dtype=np.int32)
        self.used = np.array([3], dtype=np.int64)
        self.likelihood = np.ones((_FIRST_ROWS, 8))  # the absorbing rows' are never used
        self.transitions = np.empty((_FIRST_ROWS, 8), dtype=np.int32)
        self.transitions[:3] = np.arange(n, n + 3, dtype=np.int32)[:, None]
        self.target_cell = np.zeros((_FIRST_ROWS, 8), dtype=np.int32)
        self.tau = np.ones((rows, cols))
        self.q = float(params.ants) if params.q is None else params.q
        self.best_path: list[Cell] | None = None
        self.best_length = math.inf

    def _toward(self, end: Cell) -> np.ndarray:
        """int (cells,): the move from each cell into ``end``, -1 where none."""
        rows, cols = self.grid.shape
        toward = np.full(rows * cols, -1, dtype=np.int64)
        for k in range(8):
            r0, c0 = end[0] - DIR_ROW[k], end[1] - DIR_COL[k]
            if 0 <= r0 < rows and 0 <= c0 < cols:
                toward[r0 * cols + c0] = k
        return toward

    def ensure(self, state: np.ndarray) -> np.ndarray:
        """The rows of the given states, filling those no ant has been in yet."""
        rows = self.slot[state]
        if rows.min() >= 0:
            return rows  # the common case once ants retrace the colony's paths
        while not _fill_rows(
            state, self.n_states, self.grid.cols, self.move_ok, self.turn_ok, self.cell_f, self.through, self.here,
            -self.params.alphas[0] / GOAL_TEMPERATURE_CELLS, self.toward_goal, self.toward_start,
            self.slot, self.used, self.likelihood, self.transitions, self.target_cell, rows,
        ):
            grown = 2 * self.likelihood.shape[0]
            self.likelihood = _grown(self.likelihood, grown)
            self.transitions = _grown(self.transitions, grown)
            self.target_cell = _grown(self.target_cell, grown)
        return rows

    def run_round(self) -> tuple[list[Cell] | None, float, int, list[Cell] | None]:
        """Fly the m ants of one round together. Returns the round's best path
        and its length (None, inf when no ant arrived), the number of ants
        lost, and one lost ant's trajectory (or None)."""
        p = self.params
        m = p.ants
        rows, cols = self.grid.shape
        n = self.n_states
        tau = self.tau.ravel()
        h0 = NO_HEADING if self.rules.start_heading is None else self.rules.start_heading
        state = np.full(m, (self.start[0] * cols + self.start[1]) * 9 + h0, dtype=np.int32)
        budget = move_budget(p, (rows, cols))
        history = np.empty((budget + 1, m), dtype=np.int32)
        history[0] = state
        steps = budget
        for step in range(1, budget + 1):
            at = self.ensure(state)
            # The posterior (eq. 11), unnormalised: P(W_i | n) ~ P(W_i) P(n | W_i)
            # with the prior P(W_i) = tau_i / sum_j tau_j over the same
            # candidates, whose denominator cancels; the draw and the argmax
            # need neither it nor the evidence. Computed only for the states
            # the ants are in, so pheromone changes cost nothing per round.
            row = self.likelihood[at] * tau[self.target_cell[at]]
            if self.paper:
                # eq. 12: the largest posterior; exact ties are broken at random
                # rather than always towards the first direction.
                top = row.max(axis=1, keepdims=True)
                k = np.argmax((row >= top * (1 - 1e-12)) * self.rng.random(row.shape), axis=1)
            else:
                # Guided mode: sample the posterior. With argmax all m ants of
                # a round walk one identical path, and an ant that argmax leads
                # into a loop stays in it until it is lost.
                cum = np.cumsum(row, axis=1)
                u = self.rng.random(m) * cum[:, 7]
                k = (cum < u[:, None]).sum(axis=1)
            state = self.transitions[at, k]
            history[step] = state
            if step % 8 == 0 and (state >= n).all():
                steps = step
                break
        history = history[: steps + 1]
        ended = history >= n
        stop = np.where(ended.any(axis=0), ended.argmax(axis=0), steps + 1)
        final = history[np.minimum(stop, steps), np.arange(m)]
        arrived = final == n + _ARRIVED
        # Lengths without a Python loop: every real state knows the move that
        # entered it; the last move into the goal is from the last real cell.
        heading = np.where(ended, NO_HEADING, history % 9)
        step_len = np.append(STEP_LENGTH, 0.0)[heading]
        step_len[0] = 0.0
        lengths = step_len.sum(axis=0)
        last_cell = history[np.maximum(stop - 1, 0), np.arange(m)] // 9
        lr, lc = np.divmod(last_cell, cols)
        lengths += np.hypot(lr - self.goal[0], lc - self.goal[1])
        best_path, best_length = None, math.inf
        if arrived.any():
            a = int(np.flatnonzero(arrived)[np.argmin(lengths[arrived])])
            best_path, best_length = self._cells(history[: stop[a], a], cols) + [self.goal], float(lengths[a])
        trapped = None
        lost = ~arrived
        if lost.any():
            a = int(np.flatnonzero(lost)[0])
            trapped = self._cells(history[: min(stop[a], steps + 1), a], cols)
            if final[a] == n + _BACK:
                trapped.append(self.start)
        return best_path, best_length, int(lost.sum()), trapped

    @staticmethod
    def _cells(states: np.ndarray, cols: int) -> list[Cell]:
        r, c = np.divmod(states // 9, cols)
        return list(zip(r.tolist(), c.tolist()))

    def update_pheromone(self, round_best: list[Cell] | None) -> None:
        p = self.params
        if self.paper:
            # eqs. 13-14 along the round's best trajectory only.
            if round_best is None:
                return
            for a, b in zip(round_best, round_best[1:]):
                d = math.hypot(b[0] - a[0], b[1] - a[1])
                self.tau[b] = (1 - p.r) * self.tau[b] + p.r * self.q / d
            return
        # Guided mode: evaporation on every cell and max-min bounds. The
        # paper's rule only raises tau along one path and never lowers it
        # elsewhere, so the first round's path locks in; evaporating all
        # cells and bounding tau keeps the prior from saturating.
        self.tau *= 1 - p.r
        for path in (round_best, self.best_path):
            if path:
                cells = np.array(path[1:])
                self.tau[cells[:, 0], cells[:, 1]] += p.r * self.q / path_length(path)
        if self.best_path:
            tau_max = self.q / path_length(self.best_path)
            np.clip(self.tau, tau_max / PHEROMONE_RANGE, tau_max, out=self.tau)


def _grown(rows: np.ndarray, size: int) -> np.ndarray:
    out = np.empty((size, *rows.shape[1:]), dtype=rows.dtype)
    out[: rows.shape[0]] = rows
    return out


@numba.njit(cache=True, error_model="numpy")
def _fill_rows(
    states, n, cols, move_ok, turn_ok, cell_f, through, here, goal_exponent, toward_goal, toward_start,
    slot, used, likelihood, transitions, target_cell, rows,
):  # pragma: no cover - compiled
    """rows[i]: the row of states[i], filled first for a state no ant has been
    in yet: the likelihood of each move (eqs. 9-10; in guided mode the goal term
    exp(-regret / T) ** a1 times the obstacle terms), the state it leads to and
    the cell it enters (clipped into the map where the move is impossible: its
    likelihood is 0 there). ``through`` empty: paper mode, cell_f holds eq. 9.
    False when the row arrays are full (the caller grows them and calls again)."""
    guided = through.shape[0] > 0
    last_cell = move_ok.shape[0] - 1
    for i in range(states.shape[0]):
        s = states[i]
        if slot[s] >= 0:
            rows[i] = slot[s]
            continue
        at = used[0]
        if at == likelihood.shape[0]:
            return False
        used[0] += 1
        slot[s] = at
        rows[i] = at
        cell, heading = s // 9, s % 9
        r, c = cell // cols, cell % cols
        into_goal, into_start = toward_goal[cell], toward_start[cell]
        for k in range(8):
            ok = move_ok[cell, k] and turn_ok[heading, k]
            f = cell_f[cell, k] if ok else 0.0
            if guided and ok:
                regret = max(through[cell, k] - here[cell, heading], 0.0)
                f = math.exp(regret * goal_exponent) * f
            likelihood[at, k] = f
            target = (r + _DR[k]) * cols + (c + _DC[k])
            if not ok:
                transitions[at, k] = n + _STUCK
            elif k == into_goal:
                transitions[at, k] = n + _ARRIVED
            elif k == into_start:
                transitions[at, k] = n + _BACK
            else:
                transitions[at, k] = target * 9 + k
            target_cell[at, k] = min(max(target, 0), last_cell)
        if into_goal >= 0 and move_ok[cell, into_goal] and turn_ok[heading, into_goal]:
            # An ant next to the goal enters it: f1 = 1/dist is infinite there.
            for k in range(8):
                likelihood[at, k] = 0.0
            likelihood[at, into_goal] = 1.0
        total = 0.0
        for k in range(8):
            total += likelihood[at, k]
        for k in range(8):
            likelihood[at, k] = likelihood[at, k] / total if total > 0 else 0.0
    return True


def corridor_search(grid: GridMap, path: list[Cell], rules: MoveRules, width: int = 2) -> list[Cell]:
    """Default mode, local search: the shortest path under the rules through
    the cells within ``width`` (Chebyshev) of the ants' best path. The ants
    sample, so their best path carries small detours and the obstacle terms
    keep it off walls; this removes the detours without leaving their route."""
    rows, cols = grid.shape
    near = np.zeros((rows, cols), dtype=bool)
    cells = np.array(path)
    for dr in range(-width, width + 1):
        for dc in range(-width, width + 1):
            rr_ = np.clip(cells[:, 0] + dr, 0, rows - 1)
            cc_ = np.clip(cells[:, 1] + dc, 0, cols - 1)
            near[rr_, cc_] = True
    mask = move_mask(grid, rules) & shift_to_move(np.repeat(near[:, :, None], 8, axis=2), False)
    mask &= near[:, :, None]
    try:
        better, length = shortest_path(grid, path[0], path[-1], rules, mask=mask)
    except NoPathError:
        return path
    return better if length < path_length(path) - 1e-9 else path


def plan_bcaca_paper(grid: GridMap, start: Cell, goal: Cell, rules: MoveRules,
                     params: BcacaParams | None = None, rng: np.random.Generator | None = None) -> PlanResult:
    """The paper's algorithm as written (planner ``bcaca-paper``). Never raises
    for a missing path: its failures are the point."""
    params = replace(params or BcacaParams(), mode="paper", local_search=False)
    return _plan(grid, start, goal, rules, params, rng)


def plan_bcaca_guided(grid: GridMap, start: Cell, goal: Cell, rules: MoveRules,
                      params: BcacaParams | None = None, rng: np.random.Generator | None = None) -> PlanResult:
    """The oracle-guided colony (planner ``bcaca-guided``); raises NoPathError."""
    params = replace(params or BcacaParams(), mode="guided")
    return _plan(grid, start, goal, rules, params, rng)


def _plan(grid: GridMap, start: Cell, goal: Cell, rules: MoveRules,
          params: BcacaParams, rng: np.random.Generator | None) -> PlanResult:
    t0 = time.perf_counter()
    rng = rng if rng is not None else np.random.default_rng()
    check_endpoints(grid, start, goal)
    if start == goal:
        return PlanResult(planner="bcaca-paper" if params.mode == "paper" else "bcaca-guided", success=True,
                          path=(start,), length_cells=0.0, turns=0, max_turn_deg=0,
                          time_s=time.perf_counter() - t0, ants_per_round=params.ants,
                          colony_best_length_cells=0.0)
    colony = _Colony(grid, start, goal, rules, params, rng)
    name = "bcaca-paper" if colony.paper else "bcaca-guided"
    h0 = NO_HEADING if rules.start_heading is None else rules.start_heading
    if colony.ctg is not None and not np.isfinite(colony.ctg[start[0], start[1], h0]):
        raise NoPathError(f"no path from {start} to {goal} with turns of at most "
                          f"{rules.max_turn_deg} degrees{'' if rules.corner_cutting else ' and no corner cutting'}")
    lost_per_round: list[int] = []
    best_per_round: list[float] = []
    trapped_example = None
    for _ in range(params.rounds):
        round_best, round_length, lost, trapped = colony.run_round()
        if trapped is not None and trapped_example is None:
            trapped_example = tuple(trapped)
        if round_best is not None and round_length < colony.best_length:
            colony.best_path, colony.best_length = round_best, round_length
        colony.update_pheromone(round_best)
        lost_per_round.append(lost)
        best_per_round.append(colony.best_length)
    ants_best = colony.best_length
    final = colony.best_path
    if final is not None and not colony.paper and params.local_search:
        final = corridor_search(grid, final, rules)
    extra = {"trapped_trajectory": trapped_example}
    if final is not None:
        # The ants walk under the turn limit only (their state is cell and
        # heading); the room rules, which the corridor search does keep, are
        # checked here, and a path that breaks them is no result.
        why = path_violation(grid, final, rules)
        if why is not None:
            logger.warning("%s: the colony's path breaks a move rule: %s", name, why)
            extra["violation"] = why
            # No round found a path under the rules.
            best_per_round = [math.inf] * len(best_per_round)
            final = None
    if final is None:
        return PlanResult(planner=name, success=False, path=(), length_cells=math.inf, turns=0,
                          max_turn_deg=0, ants_lost_per_round=tuple(lost_per_round),
                          best_length_per_round=tuple(best_per_round),
                          time_s=time.perf_counter() - t0, ants_per_round=params.ants,
                          colony_best_length_cells=math.inf, extra=extra)
    turns, max_turn = path_turns(final, rules.start_heading)
    return PlanResult(planner=name, success=True, path=tuple(final), length_cells=path_length(final),
                      turns=turns, max_turn_deg=max_turn, ants_lost_per_round=tuple(lost_per_round),
                      best_length_per_round=tuple(best_per_round), time_s=time.perf_counter() - t0,
                      ants_per_round=params.ants, colony_best_length_cells=ants_best, extra=extra)
