"""The prediction sector of the paper (eq. 5) and its obstacle terms (eqs. 7-8).

What an ant senses: the cells within RR of a candidate W_i that lie at most
80 degrees off the move into W_i. Every colony planner that models the paper's
UAV senses through this module, so that they all see the same sector. The
terms are computed for every (cell, move) at once with numpy: a cache of
local sensing, not a search (each value depends only on cells within RR).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bcaca_mav.grid import GridMap
from bcaca_mav.planning.moves import DIRECTIONS


@dataclass(frozen=True)
class SectorTerms:
    """Obstacle terms of the prediction sector, per candidate cell and move.

    count[r, c, k]: obstacle cells (the map's outside counts as obstacle) in
    the sector of a candidate at (r, c) entered by move k; nearest[r, c, k]:
    the distance to the nearest of them (inf when there is none).
    """

    count: np.ndarray
    nearest: np.ndarray


def sector_offsets(k: int, rr: float, half_angle_deg: float) -> list[tuple[int, int, float]]:
    """Cells of the prediction sector relative to the candidate, for move k:
    (d_row, d_col, distance), within rr and at most half_angle off the move."""
    dr, dc = DIRECTIONS[k]
    norm = math.hypot(dr, dc)
    reach = int(math.floor(rr))
    cos_limit = math.cos(math.radians(half_angle_deg))
    out = []
    for orow in range(-reach, reach + 1):
        for ocol in range(-reach, reach + 1):
            dist = math.hypot(orow, ocol)
            if dist == 0 or dist > rr + 1e-9:
                continue
            if (orow * dr + ocol * dc) / (dist * norm) >= cos_limit - 1e-12:
                out.append((orow, ocol, dist))
    return out


def sector_terms(grid: GridMap, rr: float, half_angle_deg: float) -> SectorTerms:
    rows, cols = grid.shape
    pad = int(math.floor(rr))
    blocked = np.ones((rows + 2 * pad, cols + 2 * pad), dtype=bool)
    blocked[pad : pad + rows, pad : pad + cols] = ~grid.free
    count = np.zeros((rows, cols, 8), dtype=np.int32)
    nearest = np.full((rows, cols, 8), np.inf)
    for k in range(8):
        for orow, ocol, dist in sector_offsets(k, rr, half_angle_deg):
            hit = blocked[pad + orow : pad + orow + rows, pad + ocol : pad + ocol + cols]
            count[:, :, k] += hit
            np.minimum(nearest[:, :, k], np.where(hit, dist, np.inf), out=nearest[:, :, k])
    return SectorTerms(count=count, nearest=nearest)


def shift_to_move(values: np.ndarray, fill: float) -> np.ndarray:
    """(rows, cols, 8) per candidate cell -> (rows, cols, 8) per origin cell:
    out[r, c, k] = values[r + dr_k, c + dc_k, k]."""
    rows, cols = values.shape[:2]
    padded = np.full((rows + 2, cols + 2, 8), fill, dtype=values.dtype)
    padded[1:-1, 1:-1] = values
    out = np.empty_like(values)
    for k, (dr, dc) in enumerate(DIRECTIONS):
        out[:, :, k] = padded[1 + dr : 1 + dr + rows, 1 + dc : 1 + dc + cols, k]
    return out


def obstacle_terms(grid: GridMap, rr: float, half_angle_deg: float, d0_cells: float) -> tuple[np.ndarray, np.ndarray]:
    """float (rows, cols, 8) twice: f2 (eq. 7) and f3 (eq. 8) of the candidate
    that move k enters from (r, c)."""
    sector = sector_terms(grid, rr, half_angle_deg)
    num = shift_to_move(sector.count.astype(float), 0.0)
    dmin = shift_to_move(sector.nearest, np.inf)
    f2 = np.where(num == 0, 1.0, 1.0 / np.maximum(num, 1.0))
    f3 = np.where(num == 0, 1.0, np.minimum(dmin / d0_cells, 1.0))
    return f2, f3
