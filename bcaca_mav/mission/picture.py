"""PNG pictures of a plan (matplotlib, the ``plot`` extra).

:func:`draw_plan` writes two files: ``FILE`` with the grid (obstacles dark),
the cell path, the waypoints numbered by their mission item seq (or 1, 2, ...
without a mission), start and goal; and ``FILE-convergence.png`` (beside it,
same stem) with the colony's best length per round and the ants lost per
round. Planners without rounds (exact) get a note in that figure instead of
curves. The figures are drawn in cell coordinates (row 0 at the top, as the
map file reads), not rotated onto the Earth.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np

from bcaca_mav.errors import ConfigError
from bcaca_mav.grid import GridMap
from bcaca_mav.mission.build import waypoints_from_path
from bcaca_mav.mission.items import Firmware, Mission
from bcaca_mav.planning.result import PlanResult

log = logging.getLogger(__name__)


def _figure_class():
    # Figures made directly (not through pyplot) render with Agg and leave the
    # caller's pyplot state and backend alone; nothing is shown.
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        raise ConfigError("drawing PNG pictures needs matplotlib: pip install 'bcaca-mav[plot]'") from None

    def new_figure(**kw):
        fig = Figure(**kw)
        FigureCanvasAgg(fig)
        return fig

    return new_figure


def convergence_path(path_png: str | Path) -> Path:
    """FILE.png -> FILE-convergence.png."""
    path = Path(path_png)
    return path.with_name(f"{path.stem}-convergence{path.suffix or '.png'}")


def _waypoint_labels(cells: tuple, mission: Mission | None) -> list[str]:
    """Labels for the waypoints after the start: mission item seqs of the NAV_WAYPOINTs if known."""
    if mission is not None:
        first = 1 if mission.firmware is Firmware.ARDUPILOT else 0
        seqs = [seq for seq, item in enumerate(mission.items) if item.command == 16 and seq >= first]
        landing = [item.command for item in mission.items[-3:]] == [189, 16, 21]  # DO_LAND_START, approach, NAV_LAND
        if landing and seqs and seqs[-1] == len(mission.items) - 2:
            # A plane's landing: the goal is the NAV_LAND, after the approach waypoint.
            seqs[-1] = len(mission.items) - 1
        if len(seqs) == len(cells) - 1:
            return [str(s) for s in seqs]
        log.warning("the mission has %d waypoints, the path %d turn points; numbering 1..n",
                    len(seqs), len(cells) - 1)
    return [str(k) for k in range(1, len(cells))]


def draw_plan(path_png: str | Path, grid: GridMap, result: PlanResult,
              mission: Mission | None = None, *, start: tuple[int, int] | None = None,
              goal: tuple[int, int] | None = None, dpi: int = 120, waypoints: tuple | None = None,
              track_cells: np.ndarray | None = None, flown_cells: np.ndarray | None = None) -> list[Path]:
    """Write the map picture and the convergence picture; the two paths.
    ``start``/``goal`` default to the path's ends (give them to mark a failed plan's).
    ``waypoints`` (cells) are the legs flown, by default the path's turn cells;
    ``track_cells`` / ``flown_cells`` ((n, 2) fractional row, col) draw the
    predicted and the flown track."""
    new_figure = _figure_class()
    out = Path(path_png)
    conv = convergence_path(out)
    rows, cols = grid.shape
    scale = max(4.0, min(10.0, 0.3 * max(rows, cols)))
    fig = new_figure(figsize=(scale * cols / max(rows, cols) + 1.5, scale * rows / max(rows, cols) + 0.8))
    ax = fig.subplots()
    ax.imshow(np.where(grid.free, 1.0, 0.25), cmap="gray", vmin=0, vmax=1, origin="upper",
              extent=(-0.5, cols - 0.5, rows - 0.5, -0.5), interpolation="nearest")
    if result.path:
        pr, pc = np.asarray(result.path, dtype=float).T
        ax.plot(pc, pr, "-", color="tab:blue", lw=1.5, alpha=0.6, label="cell path")
        ax.plot(pc, pr, ".", color="tab:blue", ms=3)
        cells = tuple(waypoints) if waypoints is not None else waypoints_from_path(result.path)
        wr, wc = np.asarray(cells, dtype=float).T
        ax.plot(wc, wr, "-", color="tab:orange", lw=2, label="waypoint legs")
        ax.plot(wc[1:], wr[1:], "o", color="tab:orange", ms=6, mec="black", mew=0.5)
        for label, r, c in zip(_waypoint_labels(cells, mission), wr[1:], wc[1:]):
            ax.annotate(label, (c, r), xytext=(4, 4), textcoords="offset points", fontsize=8,
                        color="black", bbox={"boxstyle": "round,pad=0.15", "fc": "white", "alpha": 0.8})
        start = start or result.path[0]
        goal = goal or result.path[-1]
    if track_cells is not None and len(track_cells):
        ax.plot(track_cells[:, 1], track_cells[:, 0], "--", color="tab:purple", lw=1.5, label="predicted track")
    if flown_cells is not None and len(flown_cells):
        ax.plot(flown_cells[:, 1], flown_cells[:, 0], "-", color="tab:red", lw=1.0, alpha=0.8, label="flown track")
    if start is not None:
        ax.plot(start[1], start[0], "s", color="tab:green", ms=10, mec="black", label="start")
    if goal is not None:
        ax.plot(goal[1], goal[0], "*", color="tab:red", ms=14, mec="black", label="goal")
    ax.set_xlim(-0.5, cols - 0.5)
    ax.set_ylim(rows - 0.5, -0.5)
    ax.set_xlabel("col")
    ax.set_ylabel("row")
    title = f"{grid.name or 'map'}: {result.planner}"
    if result.success:
        title += f", {result.length_cells:.2f} cells, {result.turns} turns"
    else:
        title += ", no path"
    ax.set_title(title)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    fig.tight_layout()
    _save(fig, out, dpi)
    _draw_convergence(new_figure, conv, result, dpi)
    return [out, conv]


def _draw_convergence(new_figure, path: Path, result: PlanResult, dpi: int) -> None:
    fig = new_figure(figsize=(6, 5))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    best = np.array([x if math.isfinite(x) else np.nan for x in result.best_length_per_round])
    lost = np.asarray(result.ants_lost_per_round, dtype=float)
    if best.size:
        rounds = np.arange(1, best.size + 1)
        ax1.plot(rounds, best, "o-", color="tab:blue", label="colony best so far")
        if np.all(np.isnan(best)):
            ax1.text(0.5, 0.5, "no ant reached the goal", ha="center", va="center", transform=ax1.transAxes)
        if math.isfinite(result.length_cells) and result.success:
            ax1.axhline(result.length_cells, color="tab:orange", ls="--", label="final path")
        ax1.legend(fontsize=8)
        ax2.bar(np.arange(1, lost.size + 1), lost, color="tab:red")
        ax2.set_ylim(0, max(1.0, float(lost.max(initial=0.0))) * 1.1)
        ax2.yaxis.get_major_locator().set_params(integer=True)
        ax2.set_xlabel("round")
    else:
        for ax in (ax1, ax2):
            ax.text(0.5, 0.5, f"{result.planner}: no rounds to show", ha="center", va="center",
                    transform=ax.transAxes)
    ax1.set_ylabel("best length (cells)")
    ax2.set_ylabel("ants lost")
    ax1.set_title(f"convergence: {result.planner}")
    fig.tight_layout()
    _save(fig, path, dpi)


def _save(fig, path: Path, dpi: int) -> None:
    try:
        # "tight" keeps the legend, which sits outside the axes, in the picture.
        fig.savefig(path, dpi=dpi, bbox_inches="tight")
    except OSError as e:
        raise ConfigError(f"{path}: cannot write ({e.strerror or e})") from None
