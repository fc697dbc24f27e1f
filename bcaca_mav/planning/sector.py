"""The prediction sector of the paper (eq. 5) and its obstacle terms (eqs. 7-8).

What an ant senses: the cells within RR of a candidate W_i that lie at most
80 degrees off the move into W_i. Every colony planner that models the paper's
UAV senses through this module, so that they all see the same sector. The
terms are computed for every (cell, move) at once, compiled: a cache of
local sensing, not a search (each value depends only on cells within RR).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from bcaca_mav.grid import GridMap
from bcaca_mav.planning.moves import DIR_COL, DIR_ROW, DIRECTIONS

_DR, _DC = DIR_ROW.copy(), DIR_COL.copy()  # constants of the compiled kernel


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
    that move k enters from (r, c). 1 where the candidate is off the map (it is
    no candidate) or its sector holds no obstacle."""
    sectors = [sector_offsets(k, rr, half_angle_deg) for k in range(8)]
    width = max(1, max(len(cells) for cells in sectors))
    offsets = np.zeros((8, width, 2), dtype=np.int64)
    dists = np.zeros((8, width))
    sizes = np.array([len(cells) for cells in sectors], dtype=np.int64)
    for k, cells in enumerate(sectors):
        for j, (orow, ocol, dist) in enumerate(cells):
            offsets[k, j] = orow, ocol
            dists[k, j] = dist
    pad = int(math.floor(rr)) + 1
    rows, cols = grid.shape
    blocked = np.ones((rows + 2 * pad, cols + 2 * pad), dtype=bool)  # the map's outside counts as obstacle
    blocked[pad : pad + rows, pad : pad + cols] = ~grid.free
    f2, f3 = np.empty((rows, cols, 8)), np.empty((rows, cols, 8))
    _obstacle_kernel(blocked, pad, offsets, dists, sizes, d0_cells, f2, f3)
    return f2, f3


@numba.njit(cache=True, error_model="numpy")
def _obstacle_kernel(blocked, pad, offsets, dists, sizes, d0_cells, f2, f3):  # pragma: no cover - compiled
    rows, cols = f2.shape[0], f2.shape[1]
    for k in range(8):  # one sector shape at a time: the map is read in order
        for r in range(rows):
            for c in range(cols):
                wr, wc = r + _DR[k], c + _DC[k]  # the candidate
                num, nearest = 0, np.inf
                if 0 <= wr < rows and 0 <= wc < cols:
                    for j in range(sizes[k]):
                        if blocked[pad + wr + offsets[k, j, 0], pad + wc + offsets[k, j, 1]]:
                            num += 1
                            nearest = min(nearest, dists[k, j])
                f2[r, c, k] = 1.0 if num == 0 else 1.0 / num
                f3[r, c, k] = 1.0 if num == 0 else min(nearest / d0_cells, 1.0)
