"""Planner benchmark: every planner on the bundled missions, the reference
maps and seeded maps with concave obstacles (bench/mapgen.py), many seeds;
prints Markdown tables: planners side by side, the default colony's targets,
and (with --ablation) each change of the default colony flipped in turn.
python-pathfinding's A* is the speed reference for `exact` when installed.

    python bench/planners.py [--seeds N] [--gen-seeds N] [--maps NAME ...] [--planners ...] [--quick]
    python bench/planners.py --ablation [--gen-seeds N]
    python bench/planners.py --scale [--sizes 256,1024,4096] [--runs ...] [--timeout-s S] [--memory-gb G]

Columns: success rate over all runs (seeds x problems), ants lost as a share
of all ants flown, the median length of the successful paths, the median
ratio of that length to `exact`'s, the same ratio for the best path the ants
themselves walked (before any post-processing: this is what the colony
contributes), and the median wall and processor time of one run (the machine
is shared: processor time is what the run itself costs). Every planner runs
with its defaults (the paper's 10 rounds of 30 ants, r = 0.05, RR = 3).
Each planner is run once before timing, so that numba's cache load (the
default colony's, once per process) is not in a run's time; it is reported
apart.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import platform
import statistics
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from mapgen import concave_map  # noqa: E402

from bcaca_mav.config import default_params, load_mission  # noqa: E402
from bcaca_mav.errors import NoPathError  # noqa: E402
from bcaca_mav.grid import Cell, GridMap, load_movingai  # noqa: E402
from bcaca_mav.planning import planners  # noqa: E402
from bcaca_mav.planning.exact import shortest_path  # noqa: E402
from bcaca_mav.planning.moves import MoveRules, path_length  # noqa: E402
from bcaca_mav.planning.params import ColonyParams  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SHARED_MAPS = REPO.parent / "shared" / "data" / "maps"
TEST_MAPS = REPO / "tests" / "data" / "maps"  # the same arena files, for a checkout without shared/
PAPER_MAPS = ("paper_concave", "paper_same_side")
#: The default colony's switches, each flipped in turn by --ablation.
ABLATION = (
    ("learn", "shared remaining-length estimates (LRTA*)"),
    ("dead_ends", "dead-end marks"),
    ("backtrack", "turning back at dead ends"),
    ("sample", "posterior sampling instead of argmax"),
    ("pheromone_bounds", "max-min pheromone bounds"),
    ("loop_erasure", "loop erasure on the walk"),
    ("expendable_cells", "expendable cells (no turn limit only)"),
    ("local_search", "shortcuts along the ants' paths"),
)


@dataclass(frozen=True)
class Problem:
    grid: GridMap
    start: Cell
    goal: Cell
    optimum: float


@dataclass(frozen=True)
class Case:
    """One or more (map, start, goal) problems under one set of move rules.
    seeds: runs per problem (None: the command line's --seeds)."""

    name: str
    rules: MoveRules
    problems: tuple[Problem, ...]
    seeds: int | None = None
    size: int = 0


def data_file(name: str) -> Path:
    for folder in (SHARED_MAPS, TEST_MAPS, REPO / "missions" / "maps"):
        if (folder / name).exists():
            return folder / name
    raise SystemExit(f"bench: {name} not found in {SHARED_MAPS}, {TEST_MAPS} or missions/maps")


def read_scen(path: Path) -> list[tuple[Cell, Cell, float]]:
    """Moving AI .scen rows -> ((row, col), (row, col), optimal); x is the column."""
    rows = []
    for line in path.read_text().splitlines()[1:]:
        f = line.split("\t")
        if len(f) >= 9:
            sx, sy, gx, gy = (int(v) for v in f[4:8])
            rows.append(((sy, sx), (gy, gx), float(f[8])))
    return rows


def arena_sample(k: int) -> list[tuple[Cell, Cell, float]]:
    """k queries spread over the .scen file's length buckets (it is sorted by
    bucket), the longest included."""
    rows = read_scen(data_file("arena.map.scen"))
    picks = np.unique(np.linspace(len(rows) - 1, 0, k).round().astype(int))
    return [rows[i] for i in sorted(picks)]


def problem(grid: GridMap, start: Cell, goal: Cell, rules: MoveRules) -> Problem:
    return Problem(grid, start, goal, shortest_path(grid, start, goal, rules)[1])


def random_case(size: int = 256, density: float = 0.2, seed: int = 7) -> Case:
    """A seeded random map, start and goal near opposite corners on free
    cells that the exact planner connects under a 90-degree turn limit."""
    rules = MoveRules(max_turn_deg=90)
    rng = np.random.default_rng(seed)
    while True:
        free = rng.random((size, size)) >= density
        grid = GridMap(free, name=f"random{size}")
        cells = np.argwhere(free)
        start = tuple(int(v) for v in cells[np.argmin(cells.sum(axis=1))])
        goal = tuple(int(v) for v in cells[np.argmax(cells.sum(axis=1))])
        try:
            return Case(f"random{size} ({density:.0%}, turn 90)", rules, (problem(grid, start, goal, rules),), size=size)
        except NoPathError:
            continue


def concave_case(size: int, count: int, seeds: int | None) -> Case:
    rules = MoveRules(max_turn_deg=90)
    maps = [concave_map(size, i, rules) for i in range(count)]
    return Case(
        f"concave{size} x{count} (turn 90)",
        rules,
        tuple(Problem(m.grid, m.start, m.goal, m.optimum_cells) for m in maps),
        seeds=seeds,
        size=size,
    )


def bundled_cases() -> list[Case]:
    out = []
    for path in sorted((REPO / "missions").glob("*.yaml")):
        cfg = load_mission(path)
        out.append(
            Case(
                f"{path.stem} (turn {cfg.rules.max_turn_deg})",
                cfg.rules,
                (problem(cfg.grid, cfg.start, cfg.goal, cfg.rules),),
                size=max(cfg.grid.shape),
            )
        )
    # The missions already fly these two maps at 90 degrees; the data maps are
    # run at 45, the limit at which classic_g20's optimum changes.
    for name in ("classic_g20", "turnpenalty_g20"):
        grid = load_movingai(data_file(f"{name}.map"))
        rules = MoveRules(max_turn_deg=45)
        out.append(Case(f"{name} (turn 45)", rules, (problem(grid, (0, 0), (19, 19), rules),), size=20))
    return out


def cases(quick: bool, gen_seeds: int) -> list[Case]:
    out = bundled_cases()
    arena = load_movingai(data_file("arena.map"))
    rules = MoveRules(max_turn_deg=180)
    queries = tuple(problem(arena, s, g, rules) for s, g, _ in arena_sample(4 if quick else 8))
    out.append(Case(f"arena x{len(queries)} (no turn limit)", rules, queries, size=max(arena.shape)))
    count = 5 if quick else 20
    out.append(concave_case(20, count, gen_seeds))
    out.append(concave_case(64, count, gen_seeds))
    out.append(random_case(64 if quick else 256))
    out.append(concave_case(64 if quick else 256, 1, None))
    return out


@dataclass
class Tally:
    runs: int = 0
    ok: int = 0
    ants: int = 0
    lost: int = 0
    lengths: list[float] = field(default_factory=list)
    ratios: list[float] = field(default_factory=list)
    colony_ratios: list[float] = field(default_factory=list)
    times: list[float] = field(default_factory=list)
    cpu: list[float] = field(default_factory=list)
    # (problem index, seed) -> ants lost; and ants lost in the last round.
    lost_by_run: dict[tuple[int, int], int] = field(default_factory=dict)
    last_round_lost: int = 0


def run_case(case: Case, name: str, seeds: int, params: object | None = None) -> Tally:
    planner = planners()[name]
    params = default_params(name) if params is None else params
    tally = Tally()
    n_seeds = case.seeds or seeds
    for index, p in enumerate(case.problems):
        for seed in range(n_seeds):
            t0, c0 = time.perf_counter(), time.process_time()
            try:
                result = planner(p.grid, p.start, p.goal, case.rules, params, np.random.default_rng(seed))
            except NoPathError:
                result = None
            tally.times.append(time.perf_counter() - t0)
            tally.cpu.append(time.process_time() - c0)
            tally.runs += 1
            if result is None:
                continue
            tally.ants += result.ants_total
            tally.lost += result.ants_lost
            tally.lost_by_run[(index, seed)] = result.ants_lost
            if result.ants_lost_per_round:
                tally.last_round_lost += result.ants_lost_per_round[-1]
            if result.success:
                tally.ok += 1
                tally.lengths.append(result.length_cells)
                tally.ratios.append(result.length_cells / p.optimum if p.optimum else 1.0)
                if math.isfinite(result.colony_best_length_cells):
                    tally.colony_ratios.append(result.colony_best_length_cells / p.optimum if p.optimum else 1.0)
    return tally


def median(values: list[float], fmt: str) -> str:
    return format(statistics.median(values), fmt) if values else "—"


def row(name: str, case: Case, t: Tally) -> str:
    lost = f"{100 * t.lost / t.ants:.2f}" if t.ants else "—"
    colony = median(t.colony_ratios, ".3f") if t.ants else "—"
    return (
        f"| {name} | {case.name} | {t.ok}/{t.runs} | {lost} | {median(t.lengths, '.2f')} "
        f"| {median(t.ratios, '.3f')} | {colony} | {1000 * statistics.median(t.times):.1f} "
        f"| {1000 * statistics.median(t.cpu):.1f} |"
    )


TABLE_HEAD = (
    "| planner | map | success | ants lost % | best length (median) | ratio to exact (median) "
    "| colony's own best / exact (median) | wall ms (median) | CPU ms (median) |\n"
    "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"
)


def targets(chosen: list[Case], tallies: dict[tuple[str, str], Tally]) -> list[str]:
    """The default colony's targets (issue 13), measured on this run."""
    lines = ["| target | measured | met |", "| --- | --- | --- |"]
    if not all((c.name, "bcaca") in tallies for c in chosen):
        return []
    pairs = worse = aca_zero = 0
    for c in chosen:
        mine, aca = tallies[(c.name, "bcaca")], tallies.get((c.name, "aca"))
        if aca is None:
            continue
        for key, lost in mine.lost_by_run.items():
            if key not in aca.lost_by_run:
                continue
            theirs = aca.lost_by_run[key]
            pairs += 1
            if theirs == 0 and lost == 0:
                aca_zero += 1
            elif lost >= theirs:
                worse += 1
    lines.append(
        f"| fewer ants lost than ACA in every run | {pairs - worse - aca_zero} of {pairs} runs fewer, "
        f"{worse} not fewer, {aca_zero} both lost none | {'yes' if worse == 0 else 'no'} |"
    )
    scope = [c for c in chosen if c.size <= 64 and not c.name.startswith(("random", "arena"))]
    ants = sum(tallies[(c.name, "bcaca")].ants for c in scope)
    lost = sum(tallies[(c.name, "bcaca")].lost for c in scope)
    share = 100 * lost / ants if ants else math.nan
    lines.append(
        f"| at most 2% of all ants lost (bundled and 20/64 concave maps) | {share:.2f}% ({lost} of {ants}) "
        f"| {'yes' if share <= 2 else 'no'} |"
    )
    paper = [c for c in chosen if c.name.split(" ")[0] in PAPER_MAPS]
    if paper:
        last = sum(tallies[(c.name, "bcaca")].last_round_lost for c in paper)
        lines.append(f"| no ant lost in the last round on the paper maps | {last} | {'yes' if last == 0 else 'no'} |")
    else:
        lines.append("| no ant lost in the last round on the paper maps | not run (no paper map chosen) | — |")
    for size, limit in ((20, 1.05), (64, 1.10)):
        ratios = [
            r for c in chosen if c.size == size and not c.name.startswith("random") for r in tallies[(c.name, "bcaca")].ratios
        ]
        colony_r = [
            r
            for c in chosen
            if c.size == size and not c.name.startswith("random")
            for r in tallies[(c.name, "bcaca")].colony_ratios
        ]
        if ratios:
            m, own = statistics.median(ratios), statistics.median(colony_r)
            lines.append(
                f"| median best / exact <= {limit} on {size}x{size} | {m:.3f} (ants' own {own:.3f}; "
                f"worst {max(ratios):.3f}) | {'yes' if m <= limit else 'no'} |"
            )
    for size, limit_ms in ((20, 50), (256, 2000)):
        wall = [t for c in chosen if c.size == size for t in tallies[(c.name, "bcaca")].times]
        cpu = [t for c in chosen if c.size == size for t in tallies[(c.name, "bcaca")].cpu]
        if wall:
            w, p = 1000 * statistics.median(wall), 1000 * statistics.median(cpu)
            lines.append(
                f"| at most {limit_ms} ms per run on {size}x{size} | wall {w:.1f} ms, CPU {p:.1f} ms (median; "
                f"worst wall {1000 * max(wall):.0f} ms) | processor time {'yes' if p <= limit_ms else 'no'}, "
                f"wall time {'yes' if w <= limit_ms else 'no'} |"
            )
    return lines


def ablation(gen_seeds: int, seeds: int) -> list[str]:
    """Each switch of the default colony flipped in turn, on the bundled maps and
    the 20 + 20 concave maps: lost %, mean ratio to exact (final and ants'
    own; the medians are 1.000 for nearly every variant), worst ratio, time."""
    chosen = bundled_cases() + [concave_case(20, 20, gen_seeds), concave_case(64, 20, gen_seeds)]
    default = ColonyParams()
    variants = [("default", default)] + [
        (
            f"{'without' if getattr(default, key) else 'with'} {why}",
            dataclasses.replace(default, **{key: not getattr(default, key)}),
        )
        for key, why in ABLATION
    ]
    lines = [
        "| colony | ants lost % | lost in last round | ratio 20x20: mean (ants' own) "
        "| ratio 64x64: mean (ants' own) | worst 64x64 | CPU ms 20x20 | CPU ms 64x64 |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for label, params in variants:
        tallies = [(c, run_case(c, "bcaca", seeds, params)) for c in chosen]
        ants = sum(t.ants for _, t in tallies)
        lost = sum(t.lost for _, t in tallies)
        last = sum(t.last_round_lost for _, t in tallies)
        cells = [f"| {label} | {100 * lost / ants:.2f} | {last}"]
        for size in (20, 64):
            ratios = [r for c, t in tallies if c.size == size for r in t.ratios]
            own = [r for c, t in tallies if c.size == size for r in t.colony_ratios]
            cells.append(f"{statistics.fmean(ratios):.4f} ({statistics.fmean(own):.4f})" if ratios else "—")
        cells.append(f"{max(r for c, t in tallies if c.size == 64 for r in t.ratios):.3f}")
        for size in (20, 64):
            cpu = [x for c, t in tallies if c.size == size for x in t.cpu]
            cells.append(f"{1000 * statistics.median(cpu):.1f}")
        lines.append(" | ".join(cells) + " |")
        print(lines[-1], file=sys.stderr, flush=True)
    return lines


def astar_reference(quick: bool) -> list[str]:
    """python-pathfinding's A* against `exact` on the arena queries, both
    without a turn limit and without corner cutting."""
    try:
        from pathfinding.core.diagonal_movement import DiagonalMovement
        from pathfinding.core.grid import Grid
        from pathfinding.finder.a_star import AStarFinder
    except ImportError:
        return ["(python-pathfinding is not installed: pip install 'bcaca-mav[bench]' for the A* reference)"]

    arena = load_movingai(data_file("arena.map"))
    queries = read_scen(data_file("arena.map.scen"))
    if quick:
        queries = queries[::5]
    rules = MoveRules(max_turn_deg=180)
    pf_grid = Grid(matrix=arena.free.astype(int).tolist())
    finder = AStarFinder(diagonal_movement=DiagonalMovement.only_when_no_obstacle)
    timings: dict[str, list[float]] = {"exact (bcaca_mav)": [], "A* (python-pathfinding)": []}
    optimal = {"exact (bcaca_mav)": 0, "A* (python-pathfinding)": 0}
    for start, goal, best in queries:
        t0 = time.perf_counter()
        _, length = shortest_path(arena, start, goal, rules)
        timings["exact (bcaca_mav)"].append(time.perf_counter() - t0)
        optimal["exact (bcaca_mav)"] += abs(length - best) < 1e-6
        t0 = time.perf_counter()
        pf_grid.cleanup()
        path, _ = finder.find_path(pf_grid.node(start[1], start[0]), pf_grid.node(goal[1], goal[0]), pf_grid)
        timings["A* (python-pathfinding)"].append(time.perf_counter() - t0)
        cells = [(node.y, node.x) for node in path]
        optimal["A* (python-pathfinding)"] += abs(path_length(cells) - best) < 1e-6
    lines = ["| finder | arena queries | optimal | total ms | median ms |", "| --- | --- | --- | --- | --- |"]
    for name, ts in timings.items():
        lines.append(
            f"| {name} | {len(queries)} | {optimal[name]}/{len(queries)} "
            f"| {1000 * sum(ts):.1f} | {1000 * statistics.median(ts):.2f} |"
        )
    return lines


def machine() -> str:
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    return (
        f"Machine: {platform.platform()}, {os.cpu_count()} CPUs "
        f"({platform.processor() or platform.machine()}), Python "
        f"{platform.python_version()}, numpy {np.__version__}; load average {load:.1f} at the start"
    )


def warm_up(names: list[str]) -> float:
    """Run each planner once on a tiny map; returns the seconds the first
    run of the default colony took (numba's cache load, once per process)."""
    grid = GridMap(np.ones((4, 4), dtype=bool))
    first = 0.0
    for name in names:
        t0 = time.perf_counter()
        planners()[name](grid, (0, 0), (3, 3), MoveRules(), default_params(name), np.random.default_rng(0))
        if name == "bcaca":
            first = time.perf_counter() - t0
    return first


def add_scale_arguments(ap: argparse.ArgumentParser) -> None:
    import scale

    ap.add_argument(
        "--scale", action="store_true", help="only the scale table: 256 to 4096 cells a side, against pyastar2d (bench/scale.py)"
    )
    scale.add_arguments(ap)


def scale_table(args: argparse.Namespace) -> list[str]:
    """Planners on large random maps, each run in its own process: time, peak memory, ratio to pyastar2d."""
    import scale

    return scale.from_arguments(args)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20, help="seeds per problem on the bundled and reference maps (default 20)")
    ap.add_argument("--gen-seeds", type=int, default=5, help="seeds per generated concave map (default 5)")
    ap.add_argument(
        "--maps", nargs="*", default=None, help="only the maps whose name starts with one of these (e.g. arena concave20)"
    )
    ap.add_argument("--planners", nargs="*", default=None, help="only these planners")
    ap.add_argument(
        "--quick", action="store_true", help="3 seeds, 4 arena queries, 5 maps per concave size, 64x64 instead of 256x256"
    )
    ap.add_argument("--ablation", action="store_true", help="only the ablation table of the default colony")
    add_scale_arguments(ap)
    args = ap.parse_args(argv)
    if args.scale:
        print("\n".join(scale_table(args)))
        return 0
    seeds = 3 if args.quick and args.seeds == 20 else args.seeds
    gen_seeds = 2 if args.quick and args.gen_seeds == 5 else args.gen_seeds
    print(machine())
    names = args.planners or list(planners())
    first = warm_up(names if not args.ablation else ["bcaca"])
    print(f"First run of the default colony in this process (numba cache load): {1000 * first:.0f} ms.\n")
    if args.ablation:
        print(
            f"Ablation: the default colony with each change flipped in turn; bundled maps x {seeds} seeds, "
            f"20 + 20 concave maps x {gen_seeds} seeds.\n"
        )
        print("\n".join(ablation(gen_seeds, seeds)))
        return 0
    chosen = cases(args.quick, gen_seeds)
    if args.maps:
        chosen = [c for c in chosen if any(c.name.startswith(m) for m in args.maps)]
    print(f"Seeds per problem: {seeds} (generated concave maps: {gen_seeds}); planner defaults (10 rounds of 30 ants).\n")
    print(TABLE_HEAD)
    t0 = time.perf_counter()
    tallies: dict[tuple[str, str], Tally] = {}
    for case in chosen:
        for name in names:
            tallies[(case.name, name)] = t = run_case(case, name, seeds)
            print(row(name, case, t), flush=True)
    print(f"\nPlanner table: {time.perf_counter() - t0:.0f} s.\n")
    lines = targets(chosen, tallies)
    if lines:
        print("Targets of the default colony (`bcaca`):\n")
        print("\n".join(lines) + "\n")
    if not args.maps or any(m.startswith("arena") for m in args.maps):
        print("\n".join(astar_reference(args.quick)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
