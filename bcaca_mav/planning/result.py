"""What every planner returns."""

from __future__ import annotations

from dataclasses import dataclass, field

from bcaca_mav.grid import Cell


@dataclass(frozen=True)
class PlanResult:
    """The outcome of one planner run.

    path: cells (row, col) from start to goal, empty when unsuccessful.
    length_cells: path length, 1 per straight and sqrt(2) per diagonal move.
    turns / max_turn_deg: heading changes along the path and the sharpest one.
    ants_lost_per_round / best_length_per_round: the colony's record per round
    (empty for non-colony planners); best_length_per_round is the best ant
    length found so far after each round (inf before any ant arrived).
    colony_best_length_cells: the best path the ants themselves walked, before
    any post-processing; equal to length_cells when there is none.
    """

    planner: str
    success: bool
    path: tuple[Cell, ...]
    length_cells: float
    turns: int
    max_turn_deg: int
    ants_lost_per_round: tuple[int, ...] = ()
    best_length_per_round: tuple[float, ...] = ()
    time_s: float = 0.0
    ants_per_round: int = 0
    colony_best_length_cells: float = float("nan")
    seed: int | None = None
    extra: dict[str, object] = field(default_factory=dict, compare=False, hash=False)

    @property
    def ants_lost(self) -> int:
        return sum(self.ants_lost_per_round)

    @property
    def ants_total(self) -> int:
        return self.ants_per_round * len(self.ants_lost_per_round)

    @property
    def ants_lost_note(self) -> str:
        """" (3 of 300 ants lost)" for a colony, "" for a planner without ants."""
        return f" ({self.ants_lost} of {self.ants_total} ants lost)" if self.ants_total else ""
