"""Reproduce the paper's comparisons: traditional ACA vs BCACA on the two
paper-style maps, with the exact planner as the floor: the paper's BCACA as
written, the default colony (which uses only what the paper gives an ant)
and the colony guided by the exact cost-to-go, side by side.

The paper runs 300 UAVs (10 rounds of 30), r = 0.05, RR = 3, alphas 1/3, and
counts lost ants over 50 simulations. `run_comparison` does that for every
planner and map with recorded seeds (run i of every planner uses seed
base_seed + i), `markdown_table` summarises it, and `write_figures` draws the
pictures (needs matplotlib, the ``plot`` extra). `write_report` does all three
into a folder, with ``results.json`` holding every run so that any figure can
be regenerated exactly.
"""

from __future__ import annotations

import json
import math
import statistics
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from bcaca_mav.config import MissionConfig, load_mission
from bcaca_mav.errors import ConfigError
from bcaca_mav.planning import plan
from bcaca_mav.planning.params import AcaParams, BcacaParams, ColonyParams, ExactParams
from bcaca_mav.planning.result import PlanResult

#: The paper's setting: 10 rounds of 30 UAVs, r = 0.05, RR = 3, alphas 1/3.
PAPER_BCACA = BcacaParams(ants=30, rounds=10, r=0.05, rr=3.0, alphas=(1 / 3, 1 / 3, 1 / 3))
PAPER_PLANNERS: dict[str, object] = {
    "aca": AcaParams(ants=30, rounds=10),
    "bcaca-paper": replace(PAPER_BCACA, mode="paper", local_search=False),
    "bcaca": ColonyParams(ants=30, rounds=10, r=0.05, rr=3.0, alphas=(1 / 3, 1 / 3, 1 / 3)),
    "bcaca-guided": replace(PAPER_BCACA, mode="guided"),
    "exact": ExactParams(),
}
#: The colony planners, in the order the figures show them.
COLONY_PLANNERS = ("aca", "bcaca-paper", "bcaca", "bcaca-guided")
PAPER_MAPS = ("paper_concave", "paper_same_side")


@dataclass(frozen=True)
class RunRecord:
    """One planner run on one map, enough to redraw every figure."""

    map_name: str
    planner: str
    run: int
    seed: int
    success: bool
    path: tuple[tuple[int, int], ...]
    length_cells: float
    colony_best_length_cells: float
    ants_per_round: int
    ants_lost_per_round: tuple[int, ...]
    best_length_per_round: tuple[float, ...]
    time_s: float
    trapped_trajectory: tuple[tuple[int, int], ...] | None = None

    @property
    def ants_lost(self) -> int:
        return sum(self.ants_lost_per_round)

    @property
    def ants_total(self) -> int:
        return self.ants_per_round * len(self.ants_lost_per_round)

    @classmethod
    def of(cls, map_name: str, run: int, seed: int, result: PlanResult) -> RunRecord:
        trapped = result.extra.get("trapped_trajectory")
        return cls(map_name=map_name, planner=result.planner, run=run, seed=seed, success=result.success,
                   path=tuple(result.path), length_cells=result.length_cells,
                   colony_best_length_cells=result.colony_best_length_cells,
                   ants_per_round=result.ants_per_round, ants_lost_per_round=tuple(result.ants_lost_per_round),
                   best_length_per_round=tuple(result.best_length_per_round), time_s=result.time_s,
                   trapped_trajectory=tuple(map(tuple, trapped)) if trapped else None)  # type: ignore[arg-type]


@dataclass(frozen=True)
class Comparison:
    """All runs of all planners on all maps, plus the maps themselves."""

    missions: dict[str, MissionConfig]
    records: tuple[RunRecord, ...]
    base_seed: int
    optimum: dict[str, float] = field(default_factory=dict)

    def runs(self, map_name: str, planner: str) -> list[RunRecord]:
        return [r for r in self.records if r.map_name == map_name and r.planner == planner]


def load_paper_missions(missions_dir: Path, names: Sequence[str] = PAPER_MAPS) -> dict[str, MissionConfig]:
    missions = {}
    for name in names:
        path = missions_dir / f"{name}.yaml"
        if not path.exists():
            raise ConfigError(f"{path}: no such mission; the paper comparison needs {', '.join(names)}")
        missions[name] = load_mission(path)
    return missions


def run_comparison(missions: dict[str, MissionConfig], runs: int, *, base_seed: int = 0,
                   planners: dict[str, object] | None = None,
                   progress: Callable[[int, int], None] | None = None) -> Comparison:
    """Run every planner ``runs`` times on every map (exact once: it is
    deterministic). ``progress(done, total)`` is called after each run."""
    if runs <= 0:
        raise ConfigError(f"--runs must be > 0, got {runs}")
    planners = dict(planners or PAPER_PLANNERS)
    plan_runs = [(name, p, 1 if name == "exact" else runs) for name, p in planners.items()]
    total = len(missions) * sum(n for _, _, n in plan_runs)
    done = 0
    records: list[RunRecord] = []
    optimum: dict[str, float] = {}
    for map_name, mission in missions.items():
        for name, params, n in plan_runs:
            for run in range(n):
                seed = base_seed + run
                result = plan(name, mission.grid, mission.start, mission.goal, mission.rules, params,
                              np.random.default_rng(seed))
                records.append(RunRecord.of(map_name, run, seed, result))
                if name == "exact":
                    optimum[map_name] = result.length_cells
                done += 1
                if progress:
                    progress(done, total)
    return Comparison(missions=missions, records=tuple(records), base_seed=base_seed, optimum=optimum)


@dataclass(frozen=True)
class Summary:
    map_name: str
    planner: str
    runs: int
    success_rate: float
    ants_lost_mean: float
    ants_lost_pct: float
    best_length_mean: float
    best_length_min: float
    ratio_to_optimum: float
    colony_ratio_to_optimum: float
    time_per_run_s: float


def summarise(comparison: Comparison) -> list[Summary]:
    out = []
    for map_name in comparison.missions:
        opt = comparison.optimum.get(map_name, math.nan)
        planners = dict.fromkeys(r.planner for r in comparison.records if r.map_name == map_name)
        for planner in planners:
            runs = comparison.runs(map_name, planner)
            ok = [r for r in runs if r.success]
            lengths = [r.length_cells for r in ok]
            colony = [r.colony_best_length_cells for r in ok]
            ants = sum(r.ants_total for r in runs)
            lost = sum(r.ants_lost for r in runs)
            out.append(Summary(
                map_name=map_name, planner=planner, runs=len(runs), success_rate=len(ok) / len(runs),
                ants_lost_mean=lost / len(runs), ants_lost_pct=100.0 * lost / ants if ants else 0.0,
                best_length_mean=statistics.fmean(lengths) if lengths else math.nan,
                best_length_min=min(lengths) if lengths else math.nan,
                ratio_to_optimum=statistics.fmean(lengths) / opt if lengths else math.nan,
                colony_ratio_to_optimum=statistics.fmean(colony) / opt if colony else math.nan,
                time_per_run_s=statistics.fmean(r.time_s for r in runs),
            ))
    return out


def markdown_table(summaries: Sequence[Summary]) -> str:
    def f(x: float, fmt: str) -> str:
        return "-" if not math.isfinite(x) else format(x, fmt)

    lines = [
        "| map | planner | runs | success | ants lost (mean) | ants lost % | best length mean | best length min "
        "| ratio to optimum | ants' own ratio | time per run |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for s in summaries:
        lines.append(
            f"| {s.map_name} | {s.planner} | {s.runs} | {100 * s.success_rate:.0f}% | {s.ants_lost_mean:.2f} "
            f"| {s.ants_lost_pct:.2f}% | {f(s.best_length_mean, '.3f')} | {f(s.best_length_min, '.3f')} "
            f"| {f(s.ratio_to_optimum, '.3f')} | {f(s.colony_ratio_to_optimum, '.3f')} "
            f"| {1000 * s.time_per_run_s:.1f} ms |")
    return "\n".join(lines) + "\n"


def _json_number(x: float) -> float | None:
    return x if math.isfinite(x) else None


def records_json(comparison: Comparison) -> dict[str, object]:
    return {
        "base_seed": comparison.base_seed,
        "optimum_cells": comparison.optimum,
        "maps": {name: m.source for name, m in comparison.missions.items()},
        "runs": [
            {"map": r.map_name, "planner": r.planner, "run": r.run, "seed": r.seed, "success": r.success,
             "path": [list(c) for c in r.path], "length_cells": _json_number(r.length_cells),
             "colony_best_length_cells": _json_number(r.colony_best_length_cells),
             "ants_per_round": r.ants_per_round, "ants_lost_per_round": list(r.ants_lost_per_round),
             "best_length_per_round": [_json_number(x) for x in r.best_length_per_round],
             "time_s": r.time_s,
             "trapped_trajectory": [list(c) for c in r.trapped_trajectory] if r.trapped_trajectory else None}
            for r in comparison.records
        ],
    }


PLANNER_COLOURS = {"aca": "tab:red", "bcaca-paper": "tab:orange", "bcaca": "tab:blue", "bcaca-guided": "tab:purple",
                   "exact": "tab:green"}


def write_figures(comparison: Comparison, out_dir: Path) -> list[Path]:
    """Per map: best paths per planner, one trapped ant, lost ants per run,
    lost ants per round, convergence curves. Returns the files written."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise ConfigError("figures need matplotlib: pip install 'bcaca-mav[plot]'") from None
    written: list[Path] = []
    for map_name, mission in comparison.missions.items():
        planners = list(dict.fromkeys(r.planner for r in comparison.records if r.map_name == map_name))

        fig, axes = plt.subplots(1, len(planners), figsize=(3.2 * len(planners), 3.4))
        for ax, planner in zip(np.atleast_1d(axes), planners):
            ok = [r for r in comparison.runs(map_name, planner) if r.success]
            best = min(ok, key=lambda r: r.length_cells, default=None)
            _draw_map(ax, mission, f"{planner}: " + (f"{best.length_cells:.2f} cells" if best else "no path"))
            if best:
                rows, cols = zip(*best.path)
                ax.plot(cols, rows, "-", color=PLANNER_COLOURS.get(planner, "tab:purple"), lw=2)
        fig.suptitle(f"{map_name}: best path of each planner", fontsize=10)
        written.append(_save(fig, out_dir / f"{map_name}_paths.png", plt))

        lost_planners = [p for p in COLONY_PLANNERS if p in planners]
        fig, axes = plt.subplots(1, len(lost_planners), figsize=(3.4 * len(lost_planners), 3.6))
        for ax, planner in zip(np.atleast_1d(axes), lost_planners):
            trapped = next((r for r in comparison.runs(map_name, planner) if r.trapped_trajectory), None)
            if trapped is None or not trapped.trapped_trajectory:
                _draw_map(ax, mission, f"{planner}: no ant was lost")
                continue
            _draw_map(ax, mission, f"{planner}: a lost ant (seed {trapped.seed}), "
                                   f"{len(trapped.trapped_trajectory) - 1} moves")
            rows, cols = zip(*trapped.trapped_trajectory)
            ax.plot(cols, rows, "-", color="tab:red", lw=0.8, alpha=0.7)
            ax.plot(cols[-1], rows[-1], "x", color="tab:red", ms=9)
        written.append(_save(fig, out_dir / f"{map_name}_trapped.png", plt))

        colony = [p for p in planners if p != "exact"]
        fig, ax = plt.subplots(figsize=(6.4, 3.0))
        width = 0.8 / max(len(colony), 1)
        for i, planner in enumerate(colony):
            runs = comparison.runs(map_name, planner)
            ax.bar(np.arange(len(runs)) + i * width, [100 * r.ants_lost / max(r.ants_total, 1) for r in runs],
                   width=width, label=planner, color=PLANNER_COLOURS.get(planner))
        ax.set_xlabel("run")
        ax.set_ylabel("ants lost (%)")
        ax.set_ylim(0, 105)
        ax.legend(fontsize=8)
        ax.set_title(f"{map_name}: share of lost ants per run", fontsize=10)
        written.append(_save(fig, out_dir / f"{map_name}_lost.png", plt))

        fig, ax = plt.subplots(figsize=(6.4, 3.0))
        for i, planner in enumerate(colony):
            runs = comparison.runs(map_name, planner)
            per_round = np.array([r.ants_lost_per_round for r in runs], dtype=float)
            if per_round.size == 0:
                continue
            mean = per_round.mean(axis=0)
            rounds = np.arange(1, per_round.shape[1] + 1)
            total = sum(r.ants_total for r in runs)
            ax.bar(rounds + (i - (len(colony) - 1) / 2) * width, mean, width=width,
                   label=f"{planner}: {int(per_round.sum())} of {total} lost", color=PLANNER_COLOURS.get(planner))
        ants = max((r.ants_per_round for r in comparison.records if r.map_name == map_name), default=30)
        ax.set_xlabel("round")
        ax.set_ylabel(f"ants lost of {ants} (mean over runs)")
        ax.set_yscale("symlog", linthresh=1.0)
        ax.set_ylim(0, ants * 1.5)
        ax.set_xticks(np.arange(1, 11))
        ax.legend(fontsize=7, ncol=2)
        ax.set_title(f"{map_name}: ants lost per round", fontsize=10)
        written.append(_save(fig, out_dir / f"{map_name}_lost_per_round.png", plt))

        fig, ax = plt.subplots(figsize=(6.4, 3.0))
        for planner in colony:
            curves = np.array([r.best_length_per_round for r in comparison.runs(map_name, planner)], dtype=float)
            if curves.size == 0:
                continue
            finite = np.where(np.isfinite(curves), curves, np.nan)
            arrived = np.isfinite(finite).any(axis=0)
            if not arrived.any():
                continue  # no ant of this planner ever arrived: nothing to draw
            mean = np.full(curves.shape[1], np.nan)
            mean[arrived] = np.nanmean(finite[:, arrived], axis=0)
            ax.plot(np.arange(1, curves.shape[1] + 1), mean, "o-", ms=3, label=planner,
                    color=PLANNER_COLOURS.get(planner))
        if map_name in comparison.optimum:
            ax.axhline(comparison.optimum[map_name], color=PLANNER_COLOURS["exact"], ls="--", label="exact")
        ax.set_xlabel("round")
        ax.set_ylabel("best length so far (cells)")
        ax.legend(fontsize=8)
        ax.set_title(f"{map_name}: convergence (mean over runs that arrived)", fontsize=10)
        written.append(_save(fig, out_dir / f"{map_name}_convergence.png", plt))
    return written


def _draw_map(ax: Any, mission: MissionConfig, title: str) -> None:
    ax.imshow(~mission.grid.free, cmap="Greys", vmin=0, vmax=1.4, origin="upper")
    ax.plot(mission.start[1], mission.start[0], "s", color="black", ms=8)
    ax.plot(mission.goal[1], mission.goal[0], "*", color="gold", ms=14, mec="black")
    ax.set_title(title, fontsize=9)
    ax.set_xticks([])
    ax.set_yticks([])


def _save(fig: object, path: Path, plt: object) -> Path:
    fig.tight_layout()  # type: ignore[attr-defined]
    fig.savefig(path, dpi=80)  # type: ignore[attr-defined]
    plt.close(fig)  # type: ignore[attr-defined]
    return path


def write_report(comparison: Comparison, out_dir: Path, *, figures: bool = True) -> list[Path]:
    """table.md, results.json and (optionally) the figures into ``out_dir``."""
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ConfigError(f"{out_dir}: cannot create the output folder ({e.strerror})") from None
    table = out_dir / "table.md"
    table.write_text(markdown_table(summarise(comparison)), encoding="utf-8")
    results = out_dir / "results.json"
    results.write_text(json.dumps(records_json(comparison), indent=1), encoding="utf-8")
    written = [table, results]
    if figures:
        written += write_figures(comparison, out_dir)
    return written
